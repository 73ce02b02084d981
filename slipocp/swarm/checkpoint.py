"""The swarm's checkpoint: the state of a run at an iteration boundary, saved atomically, and the
fingerprint that ties a checkpoint to the run it belongs to (used by :func:`slipocp.swarm.pso.run_swarm`).

Reproducible: one seeded numpy Generator.  The run is checkpointed every ``checkpoint_every``
iterations and on Ctrl-C / SIGTERM - always as the snapshot taken at the last *iteration
boundary* (positions, velocities, personal/global bests, generator state, evaluation count,
Nelder-Mead runs, history), never the half-updated state of the iteration that was running
(its positions and generator already advanced, its bests not: resuming from that gave another
answer).  The checkpoint is one file written atomically (temporary file, fsync, os.replace) and
carries a fingerprint of everything that determines the run, so :func:`slipocp.swarm.pso.run_swarm` resumes to
exactly the result an uninterrupted run gives, and refuses (InputError) a missing checkpoint or
one of another subject / problem / seed / swarm size.
"""
from __future__ import annotations

import copy
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from slipocp.config import Problem
from slipocp.data import Window
from slipocp.errors import InputError
from slipocp.model.plant import Plant
from slipocp.ocp.guess import InitialState

CHECKPOINT_FILE = "state.npz"
CHECKPOINT_VERSION = 2
#: swarm settings that do not change the trajectory of a run: a resume may change them
_NOT_FINGERPRINTED = ("iterations", "checkpoint_every", "warm_start_iterations")
#: swarm settings added later, fingerprinted only when not at their default (so checkpoints made
#: before they existed still resume)
_NEW_DEFAULTS = {"coarse_rtol": None, "coarse_iterations": 0}


def fingerprint(cfg: Problem, init: InitialState, guess_u: np.ndarray, window: Window, plant: Plant,
                context: str = "") -> tuple[str, dict]:
    """A hash of everything that determines a swarm run (problem settings, initial state, guess,
    tracked data, model size; ``context``: e.g. the resolved subject + problem of the caller), and
    the few values a mismatch message names."""
    problem = cfg.model_dump(mode="json")
    problem["swarm"] = {k: v for k, v in problem["swarm"].items()
                        if k not in _NOT_FINGERPRINTED and not (k in _NEW_DEFAULTS and v == _NEW_DEFAULTS[k])}
    h = hashlib.sha256()
    h.update(json.dumps({"version": CHECKPOINT_VERSION, "problem": problem, "nq": plant.nq, "nu": plant.nu,
                         "mass": plant.pm.total_mass, "elements": plant.elements_per_foot(),
                         "context": context}, sort_keys=True, default=str).encode())
    arrays = [init.q, init.v, np.asarray(guess_u, float), window.times]
    arrays += [window.coordinates[k] for k in sorted(window.coordinates)]
    arrays += [np.asarray(getattr(window.grf[side], c), float) for side in sorted(window.grf) for c in ("fx", "fy")]
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, float)).tobytes())
    describe = {"seed": cfg.swarm.seed, "particles": cfg.swarm.particles, "problem": cfg.name,
                "elements_per_foot": plant.elements_per_foot(), "mass_kg": round(plant.pm.total_mass, 6)}
    return h.hexdigest(), describe


@dataclass
class SwarmState:
    """Everything needed to continue a run bit-for-bit, as it stands at an iteration boundary."""

    iteration: int
    x: np.ndarray
    v: np.ndarray
    pbest: np.ndarray
    pbest_f: np.ndarray
    gbest: np.ndarray
    gbest_f: float
    gbest_worst: dict
    rng_state: dict
    evaluations: int
    elapsed_s: float
    history: list = field(default_factory=list)   # (iteration, wall time, evaluations, best cost)
    nelder_mead_runs: int = 0
    #: the global best at chosen iterations (the comparison's warm start): "K" -> gbest, gbest_f, elapsed_s
    kept: dict = field(default_factory=dict)
    fingerprint: str = ""
    describe: dict = field(default_factory=dict)
    #: the coarse-tolerance phase (``swarm.coarse_rtol``) is over: bests re-evaluated at full accuracy
    coarse_done: bool = False

    def copy(self) -> "SwarmState":
        """A deep copy: the loop updates arrays in place, a snapshot must not move with them."""
        return copy.deepcopy(self)

    def save(self, path: Path) -> Path:
        """Atomic checkpoint: one .npz (arrays + a JSON header), written to a temporary file,
        flushed to disk and moved into place, so a checkpoint is always one whole snapshot."""
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        meta = {"version": CHECKPOINT_VERSION, "iteration": self.iteration, "gbest_f": self.gbest_f,
                "gbest_worst": self.gbest_worst, "rng_state": self.rng_state, "evaluations": self.evaluations,
                "elapsed_s": self.elapsed_s, "history": self.history, "nelder_mead_runs": self.nelder_mead_runs,
                "kept": {k: {"gbest_f": d["gbest_f"], "elapsed_s": d["elapsed_s"]} for k, d in self.kept.items()},
                "fingerprint": self.fingerprint, "describe": self.describe, "coarse_done": self.coarse_done}
        arrays = {"x": self.x, "v": self.v, "pbest": self.pbest, "pbest_f": self.pbest_f, "gbest": self.gbest}
        arrays.update({f"kept_{k}": d["gbest"] for k, d in self.kept.items()})
        tmp = path / f".{CHECKPOINT_FILE}.{os.getpid()}.tmp"
        with open(tmp, "wb") as fh:
            # json keeps floats exactly (shortest repr) and writes inf as Infinity, which it reads back
            np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path / CHECKPOINT_FILE)
        return path / CHECKPOINT_FILE

    @staticmethod
    def load(path: Path) -> "SwarmState":
        """A checkpoint file, or the folder holding one (``swarm_checkpoint/`` or a compare run folder)."""
        path = Path(path)
        candidates = [path] if path.suffix == ".npz" else [path / CHECKPOINT_FILE,
                                                            path / "swarm_checkpoint" / CHECKPOINT_FILE]
        found = next((c for c in candidates if c.is_file()), None)
        if found is None:
            raise InputError(f"no swarm checkpoint ({CHECKPOINT_FILE}) here; nothing to resume", path)
        try:
            with np.load(found, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
            meta = json.loads(str(arrays.pop("meta")))
        except (OSError, ValueError, KeyError) as exc:
            raise InputError(f"unreadable swarm checkpoint: {exc}", found) from None
        if meta.get("version") != CHECKPOINT_VERSION:
            raise InputError(f"swarm checkpoint format {meta.get('version')}, expected {CHECKPOINT_VERSION}", found)
        kept = {k: {"gbest": arrays[f"kept_{k}"], **d} for k, d in meta["kept"].items()}
        return SwarmState(meta["iteration"], arrays["x"], arrays["v"], arrays["pbest"], arrays["pbest_f"],
                          arrays["gbest"], meta["gbest_f"], meta["gbest_worst"], meta["rng_state"],
                          meta["evaluations"], meta["elapsed_s"], [tuple(h) for h in meta["history"]],
                          meta["nelder_mead_runs"], kept, meta["fingerprint"], meta["describe"],
                          bool(meta.get("coarse_done", False)))


def load_checkpoint(path: Path, plant: Plant, window: Window, cfg: Problem, init: InitialState,
                    guess_u: np.ndarray, context: str = "") -> SwarmState:
    """The checkpoint to resume from, checked against this run - an InputError if it is missing
    or belongs to another run (callers check it before any long work)."""
    st = SwarmState.load(path)
    fp, describe = fingerprint(cfg, init, guess_u, window, plant, context)
    _check_foreign(st, fp, describe, Path(path), cfg.swarm.particles, plant.nu * cfg.controls.nodes)
    return st


def _check_foreign(st: SwarmState, fp: str, describe: dict, source: Path, n: int, dim: int) -> None:
    """A checkpoint of another run is an input error, never a silent fresh start or a mix."""
    if st.fingerprint == fp and st.x.shape == (n, dim):
        return
    diffs = [f"{k} {st.describe.get(k)!r} (now {v!r})" for k, v in describe.items() if st.describe.get(k) != v]
    what = "; ".join(diffs) if diffs else "the subject, problem settings, data or initial guess differ"
    raise InputError(f"swarm checkpoint belongs to another run: {what}", source)
