"""The recovery map (issue 16): :func:`slipocp.recovery.case.recovery_cell` over a mu x latency grid.

Writes ``<dry run>/recovery[-n].partial/`` and renames it (:class:`slipocp.results.PartialDir`)
once ``recovery.json`` is written: ``recovery/`` when every cell has a verdict of its own
(recovered, or fall: infeasible), ``recovery[-n]-solver_trouble/`` when some cell's verdict is
solver trouble.  The folder holds ``recovery.json`` (grid, criterion, every cell without its
trajectories), ``recovery_table.md``, ``recovery_map.png`` (heat maps of effort and peak moments,
fall cells marked), ``RECOVERY.md`` (:func:`slipocp.reports.recovery.recovery_markdown`),
``cells/`` (each cell's full JSON) and ``motions/`` (each cell's forward run as OpenSim
``_kinematics.mot`` + ``_grf.mot`` and its corrective moments ``_du.sto``).

Cells are cached in ``<dry run>/.recovery_cache/<key>/`` as they finish, so an interrupted map
resumes where it stopped.  The key is a hash of the problem configuration *and of the dry run's
content* (:func:`slipocp.recovery.case.run_fingerprint`: its moments, initial state, model), so a
run whose solution changed never reuses the old verdicts.  A cell is written atomically (temporary
file + rename) and a cell file that does not read back as one (truncated, garbled) is computed
again.  Within a latency the cells run from the largest mu down, each warm-started from the
previous one's solution.  Cells whose verdict is solver trouble get one more solve with
``recovery.refine_max_iter`` iterations from their own last iterate (:func:`refine_cells`).
"""
from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
from tqdm import tqdm

from slipocp.config import Problem
from slipocp.conventions import TRANSLATIONS
from slipocp.errors import InputError
from slipocp.formats.external_loads import grf_columns
from slipocp.formats.sto import write_sto
from slipocp.recovery.case import CRITERION_VERSION, get_case, recovery_cell, rejudge
from slipocp.results import dumps
from slipocp.results.recovery_files import write_recovery_map

BULKY = ("motion", "solution")


def swept_critical_mu(run_dir: Path) -> float:
    """The critical mu of the run's latest complete full sweep (``<run>/sweep*/sweep.json``)."""
    found = []
    for p in sorted(Path(run_dir).glob("sweep*/sweep.json")):
        try:
            s = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        if s.get("critical_mu") is not None and not (s.get("mu") or {}).get("single"):
            found.append((p.stat().st_mtime, float(s["critical_mu"])))
    if not found:
        raise InputError("no sweep with a critical mu in this run: run `slipocp sweep RUN` first, or give --mu",
                         Path(run_dir), "sweep")
    return max(found)[1]


def default_mus(run_dir: Path, problem: Problem) -> list[float]:
    """``recovery.mu_points`` values from the critical mu down to ``recovery.mu_floor`` (0.01 grid)."""
    cfg = problem.recovery
    crit = swept_critical_mu(run_dir)
    if crit < cfg.mu_floor:
        raise InputError(f"critical mu {crit} is below mu_floor {cfg.mu_floor}", field="recovery.mu_floor")
    return sorted({round(float(m), 2) for m in np.linspace(crit, cfg.mu_floor, cfg.mu_points)}, reverse=True)


def _cache_dir(run_dir: Path, case) -> Path:
    """``<run>/.recovery_cache/<key>``, created; the key covers the problem and the dry run's content."""
    h = hashlib.sha256(case.problem.model_dump_json(exclude={"source_file"}).encode())
    h.update(case.fingerprint.encode())
    path = Path(run_dir) / ".recovery_cache" / h.hexdigest()[:16]
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot keep the recovery cells here: {exc.strerror or exc}", path.parent) from None
    return path


def _tag(mu: float, latency: float) -> str:
    return f"mu_{mu:.2f}_L_{latency * 1000:03.0f}ms"


STATUSES = ("recovered", "fall", "undecided")


def read_cell(path: Path, mu: float, latency: float) -> Optional[dict]:
    """A cached cell, or None when there is none or the file is not a whole cell of this (mu, L)
    (truncated by a crash or a full disk, garbled, another cell's): it is then computed again."""
    try:
        cell = json.loads(path.read_bytes())
    except (OSError, ValueError):
        return None
    if not (isinstance(cell, dict) and cell.get("status") in STATUSES and isinstance(cell.get("passive"), dict)
            and isinstance(cell.get("du_nodes"), list) and isinstance(cell.get("mu"), (int, float))
            and isinstance(cell.get("latency_s"), (int, float))):
        return None
    if abs(cell["mu"] - mu) > 1e-9 or abs(cell["latency_s"] - latency) > 1e-9:
        return None
    return cell


def write_cell(path: Path, cell: dict) -> None:
    """Whole or not at all: a temporary file renamed onto the cell's name."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(dumps(cell))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def run_map(run_dir: Path, mus: Sequence[float], latencies: Sequence[float], problem: Optional[Problem] = None,
            force: bool = False, quiet: bool = False, log=None, resume: bool = True,
            refine_max_iter: Optional[int] = -1) -> tuple[Path, dict]:
    """All cells (cached ones reused when ``resume``), the refinement of those with solver trouble
    (``refine_max_iter`` iterations; -1: ``recovery.refine_max_iter``; None or 0: none), then the run
    folder; returns (folder, summary)."""

    log = log or (lambda m: None)
    run_dir = Path(run_dir)
    t0 = time.perf_counter()
    case = get_case(run_dir, problem, force)
    problem = case.problem
    latencies = list(dict.fromkeys(float(L) for L in latencies))
    for L in latencies:
        case.latency_index(L)
    mus = sorted({float(m) for m in mus}, reverse=True)
    cache = _cache_dir(run_dir, case)
    cells: dict = {}
    bar = tqdm(total=len(mus) * len(latencies), desc="recovery cells", unit="cell", disable=quiet)
    for L in latencies:
        warm = None
        for mu in mus:
            path = cache / f"{_tag(mu, L)}.json"
            cell = read_cell(path, mu, L) if resume else None
            if cell is None:
                cell = recovery_cell(run_dir, mu, L, problem, force, progress=not quiet, warm=warm)
                write_cell(path, cell)
            elif (cell.get("forward") or {}).get("criterion_version") != CRITERION_VERSION:
                cell = rejudge(run_dir, cell, problem, force)      # cached under an older criterion
                write_cell(path, cell)
            if cell.get("solution") and cell["status"] == "recovered":
                warm = cell["solution"]
            cells[(mu, L)] = cell
            bar.set_postfix_str(f"mu {mu:.2f} L {L * 1000:.0f} ms: {cell['status']}")
            bar.update()
    bar.close()
    refine_max_iter = case.cfg.refine_max_iter if refine_max_iter == -1 else refine_max_iter
    if refine_max_iter:
        refine_cells(run_dir, case, cells, cache, refine_max_iter, force, quiet)
    for cell in cells.values():
        slip_at_latency(case, cell)
    summary = _summary(case, run_dir, mus, latencies, cells, time.perf_counter() - t0)
    out = write_recovery_map(run_dir, "recovery", summary, lambda folder: _write_cells(folder, case, summary, cells))
    log(f"recovery map: {summary['counts']} in {summary['wall_time_s']:.0f} s -> {out}")
    return out, summary


def slip_at_latency(case, cell: dict) -> None:
    """The leading heel's extra travel (max over [0, L]) and extra velocity at L, when the reaction
    starts: from the passive run (one forward integration, identical to every correction up to L)."""
    tr = case.forward(cell["mu"], np.zeros((len(case.joints), len(case.t_nodes))))
    if not tr.success:
        return
    dev = case.deviations(case.raw(tr), case.dry_raw)
    k = int(np.argmin(np.abs(tr.t - cell["latency_s"])))
    cell["slip_at_latency_m"] = float(dev[0, :k + 1].max())
    cell["slip_velocity_at_latency_m_s"] = float(dev[2, k])


def _light(cell: dict) -> dict:
    return {k: v for k, v in cell.items() if k not in BULKY and k != "t_nodes"}


def _summary(case, run_dir: Path, mus, latencies, cells: dict, wall: float) -> dict:
    cfg = case.cfg
    rows = [_light(cells[(mu, L)]) for L in latencies for mu in mus]
    counts = cell_counts(rows)
    return {
        "kind": "recovery_map", "run": str(run_dir), "subject": case.subject.name, "leading_leg": case.leg,
        "forced_on_dry_status": case.forced, "joints": list(case.joints), "mu": list(mus),
        "latency_s": list(latencies), "horizon_s": case.T, "criterion": cfg.model_dump(),
        "critical_mu": try_critical(run_dir), "omega0_per_s": case.omega0,
        "beyond_window": f"dry moments held at their last node ({case.sol['t_nodes'][-1]:.3f} s) up to the horizon",
        "contact": {"collocation": "smoothed (problem smoothing)", "verdict": "exact, CVODES forward run"},
        "counts": counts, "wall_time_s": wall, "cells": rows,
        "status": "complete" if counts["undecided"] == 0 else "solver_trouble",
    }


def cell_counts(cells: list) -> dict:
    """recovered / fall (infeasible) / undecided (solver trouble: no proof either way) cells."""
    return {"recovered": sum(c["status"] == "recovered" for c in cells),
            "fall_infeasible": sum(c.get("reason") == "infeasible" for c in cells),
            "undecided": sum(c.get("reason") == "solver trouble" for c in cells)}


def try_critical(run_dir: Path) -> Optional[float]:
    try:
        return swept_critical_mu(run_dir)
    except InputError:
        return None


def _write_cells(out: Path, case, summary: dict, cells: dict) -> None:
    """The map folder's own part: every cell's JSON and its motions (listed in the summary)."""
    (out / "cells").mkdir()
    for (mu, L), cell in cells.items():
        (out / "cells" / f"{_tag(mu, L)}.json").write_text(dumps(cell))
    summary["motions"] = write_motions(out, case, cells)


def write_motions(out: Path, case, cells: dict) -> list:
    """Each cell's judged forward run (the passive one where no correction was solved) for OpenSim."""

    folder = out / "motions"
    folder.mkdir()
    names = case.plant.pm.coordinate_names
    angles = [n for n in names if n not in TRANSLATIONS]
    written = []
    for (mu, L), cell in cells.items():
        m = cell.get("motion")
        if not m:
            continue
        tag = _tag(mu, L)
        t, q = np.asarray(m["t"]), np.asarray(m["q"])
        note = [f"slipocp recovery of {case.subject.name}: leading ({case.leg}) foot mu = {mu:.4g}, latency "
                f"{L * 1000:.0f} ms, dry moments + corrective dU on {' '.join(case.joints)}, exact contact; "
                f"verdict {cell['status']}" + (f" ({cell['reason']})" if cell["reason"] else "")]
        write_sto(folder / f"{tag}_kinematics.mot", t, {n: q[case.plant.idx(n)] for n in names}, name=tag,
                  in_degrees=True, angle_columns=angles, comments=note)
        write_sto(folder / f"{tag}_grf.mot", t, grf_columns(np.asarray(m["grf"]), np.asarray(m["cop"]),
                                                             case.subject.contact.floor_height_m),
                  name=f"{tag}_grf", in_degrees=False, comments=note)
        du = np.asarray(cell["du_nodes"])
        write_sto(folder / f"{tag}_du.sto", np.asarray(cell["t_nodes"]),
                  {f"{j}_moment": du[k] for k, j in enumerate(case.joints)}, name=f"{tag}_du", in_degrees=False,
                  comments=note + ["corrective moments dU [N m] at the moment nodes, linear in between"])
        written.append(tag)
    return written


def refine_cells(run_dir: Path, case, cells: dict, cache: Path, max_iter: int, force: bool = False,
                 quiet: bool = False) -> list:
    """Second pass over the cells whose verdict is solver trouble: each is solved again with
    ``max_iter`` iterations per attempt, warm-started from its own last iterate, and its cache entry
    replaced by the new verdict with ``refined`` = {max_iter, the previous status/reason/detail}.
    A cell refined once (with at least this budget) is not refined again.  Returns the tags refined.
    (A first pass with ``recovery.max_iter`` answers the typical cell; the hard ones get the larger
    budget here, so a map fits a deadline on a loaded machine.)"""
    more = case.problem.model_copy(update={"recovery": case.cfg.model_copy(update={"max_iter": max_iter})})
    todo = [(mu, L) for (mu, L), cell in cells.items() if cell.get("reason") == "solver trouble"
            and (cell.get("refined") or {}).get("max_iter", 0) < max_iter]
    done = []
    for mu, L in tqdm(todo, desc="refine cells", unit="cell", disable=quiet):
        cell = cells[(mu, L)]
        new = recovery_cell(run_dir, mu, L, more, force, progress=not quiet, warm=cell.get("solution"))
        new["refined"] = {"max_iter": max_iter, "previous": {k: cell.get(k) for k in ("status", "reason", "detail")}}
        write_cell(cache / f"{_tag(mu, L)}.json", new)
        cells[(mu, L)] = new
        done.append(_tag(mu, L))
    return done
