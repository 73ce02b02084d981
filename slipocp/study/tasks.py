"""The tasks of a study: kinds, identity, where each one's run folder lives, and how a worker runs one.

A task is plain data (:class:`Task`, picklable, sent to Dask workers) whose id is a hash of its
*resolved inputs* - the fully validated subject and problem configuration (after every override),
the contents of the data files it reads, its own parameters, the ids of the tasks it depends on and
the code version - so the same inputs always give the same id (a re-run finds the result) and any
change gives a new one (a stale result is never reused).

Each kind (:data:`KINDS`) says how to run a task and where its folder is; a worker:

1. takes the task's lock (``<study>/locks/<id>.lock``, ``fcntl.flock``: released by the kernel when
   the process dies, so a killed study leaves no stale lock), else the task is ``busy`` elsewhere;
2. returns the existing result if a finished folder of the id is already there (never runs twice);
3. removes a stale ``<id>.partial`` (its owner is gone: we hold the lock), runs the job, whose
   :class:`slipocp.results.PartialDir` gets the final name only when complete;
4. appends one line to ``<study>/completions.log`` (task id, pid, host, time) and writes
   ``study_task.json`` into the task's folder.

Adding a kind (e.g. recovery cells) = a function ``run(task, deps, out) -> final folder``, a
``figures(folder) -> dict`` for the table, one :class:`Kind` entry, and its expansion in
:mod:`slipocp.study.run`; :func:`cell_kind` builds all but the expansion from a pure function
``f(dry_run_folder, **params) -> dict``.
"""
from __future__ import annotations

import datetime as _dt
import fcntl
import hashlib
import json
import os
import re
import shutil
import socket
import time
import traceback
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Iterator, Optional

from slipocp.analysis import critical_mu_of_trials
from slipocp.config import Recovery
from slipocp.pipelines import solve_dry
from slipocp.pipelines.muscles import solve_muscle_dry
from slipocp.recovery.case import get_case, recovery_cell
from slipocp.recovery.map import slip_at_latency, write_motions
from slipocp.results import PARTIAL, PartialDir, dumps, partial_state, read_summary
from slipocp.results.load import load_run
from slipocp.slip.muscle_sweep import run_muscle_sweep
from slipocp.slip.sweep import run
from slipocp.version import __version__

#: final statuses that --retry-failed runs again (a crash / exception is "error")
RETRY_STATUS = {"failed", "trials_failed", "error"}


@dataclass(frozen=True)
class Task:
    """One unit of work.  ``labels``: the study coordinates (subject, window, variant, seed) for
    the table; ``params``: what the kind needs to run (JSON data); ``deps``: ids of its inputs."""

    id: str
    kind: str
    labels: dict
    params: dict
    deps: tuple[str, ...] = ()
    base: str = ""          # folder (relative to the study) that holds the dry run folders

    def as_dict(self) -> dict:
        return asdict(self)


def digest(data) -> str:
    """sha256 of canonical JSON (sorted keys): the task identity."""
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()


def file_digest(path: Path, _cache: dict = {}) -> str:
    """Content hash of an input data file (cached by path, size and mtime)."""
    p = Path(path)
    st = p.stat()
    key = (str(p), st.st_size, st.st_mtime_ns)
    if key not in _cache:
        h = hashlib.sha256()
        with open(p, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        _cache[key] = h.hexdigest()
    return _cache[key]


def task_id(kind: str, inputs: dict) -> str:

    return f"{kind}-{digest({'kind': kind, 'code_version': __version__, **inputs})[:12]}"


# ----------------------------------------------------------------------------- folders
def finished_folder(base: Path, name: str) -> Optional[Path]:
    """The finished folder of a task in ``base``: ``<name>`` or ``<name>-<status>``."""
    base = Path(base)
    if (base / name).is_dir():
        return base / name
    if not base.is_dir():
        return None
    pat = re.compile(re.escape(name) + r"-[a-z][a-z_]*")
    hits = sorted(p for p in base.iterdir() if p.is_dir() and pat.fullmatch(p.name))
    return hits[0] if hits else None


def folder_status(folder: Path) -> str:
    for name in ("summary.json", "sweep.json", "result.json"):
        if (folder / name).is_file():
            return str(read_summary(folder, name).get("status"))
    return "unknown"


@dataclass(frozen=True)
class Kind:
    """How a kind runs and where its folder is.  ``base(task, deps, out)``: the folder that holds
    the task's run folder; ``run(task, deps, out)``: do the work, return the final folder;
    ``figures(folder, task)``: the key numbers of the table; ``ready(deps)``: None when the inputs
    allow running, else why not (the task is then ``blocked``)."""

    name: str
    base: Callable[[Task, dict, Path], Optional[Path]]
    run: Callable[[Task, dict, Path], Path]
    figures: Callable[[Path, Task], dict]
    ready: Callable[[Task, dict], Optional[str]] = lambda task, deps: None
    #: how many leading deps are inputs (None: all); the others only help (a warm start) and a
    #: failed one does not block the task
    required: Optional[int] = None

    def required_deps(self, task: Task) -> tuple[str, ...]:
        return task.deps if self.required is None else task.deps[:self.required]


KINDS: dict[str, Kind] = {}


def register(kind: Kind) -> Kind:
    KINDS[kind.name] = kind
    return kind


def locate(task: Task, deps: dict, out: Path) -> Optional[Path]:
    base = KINDS[task.kind].base(task, deps, Path(out))
    return None if base is None else finished_folder(base, task.id)


# ----------------------------------------------------------------------------- a study's state
def state(tasks: list[Task], out: Path) -> dict[str, dict]:
    """Every task's record from the file system alone (topological order): finished folder and
    status, or ``error`` (errors/<id>.json), ``interrupted`` (a .partial whose process is gone) or
    ``running`` (alive), ``blocked`` (an input failed or forbids it), ``pending`` (not run yet)."""
    recs: dict[str, dict] = {}
    for t in tasks:
        deps = {d: recs[d] for d in t.deps}
        needed = KINDS[t.kind].required_deps(t)
        missing = [deps[d] for d in needed if not deps[d].get("folder")]
        # an optional input (a warm start) still to come is waited for; a failed one is not needed
        missing += [r for d, r in deps.items() if d not in needed and not r.get("folder")
                    and r["status"] in ("pending", "interrupted", "running")]
        if missing:
            m = missing[0]
            waits = m["status"] in ("pending", "interrupted", "running")
            recs[t.id] = record(t, "pending" if waits else "blocked", None, out,
                                note=f"{'waits for' if waits else 'input'} {m['id']} ({m['status']})")
            continue
        folder = locate(t, deps, out)
        if folder is not None:
            recs[t.id] = record(t, folder_status(folder), folder, out)
            continue
        why = KINDS[t.kind].ready(t, deps)
        base = KINDS[t.kind].base(t, deps, out)
        if why:
            recs[t.id] = record(t, "blocked", None, out, note=why)
        elif (out / "errors" / f"{t.id}.json").is_file():
            note = json.loads((out / "errors" / f"{t.id}.json").read_text()).get("error")
            recs[t.id] = record(t, "error", None, out, note=note)
        elif base is not None and (base / f"{t.id}{PARTIAL}").exists():
            live = partial_state(base / f"{t.id}{PARTIAL}") == "running"   # a worker of a live study
            recs[t.id] = record(t, "running" if live else "interrupted", None, out)
        else:
            recs[t.id] = record(t, "pending", None, out)
    return recs


def to_run(tasks: list[Task], recs: dict, retry_failed: bool) -> list[Task]:
    """Tasks without a result (never run, or interrupted), failed ones only on request, and
    everything downstream of a task that runs.  A task blocked by a finished input (a sweep of a
    dry run that is not `converged`) is not run: that would not change."""
    chosen: set[str] = set()
    for t in tasks:
        st = recs[t.id]["status"]
        if (any(d in chosen for d in t.deps) or st in ("pending", "interrupted", "running")
                or (retry_failed and st in RETRY_STATUS)):
            chosen.add(t.id)
    return [t for t in tasks if t.id in chosen]


# ----------------------------------------------------------------------------- the worker side
@contextmanager
def task_lock(out: Path, tid: str) -> Iterator[bool]:
    """Hold ``<out>/locks/<tid>.lock`` (non-blocking flock); yields False if another process has it."""
    d = Path(out) / "locks"
    d.mkdir(parents=True, exist_ok=True)
    fd = os.open(d / f"{tid}.lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()} {socket.gethostname()}\n".encode())
        try:
            yield True
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def _retire(folder: Path, out: Path) -> None:
    """Move a failed result aside (``<out>/retired/``) before --retry-failed runs the task again."""
    dest = Path(out) / "retired"
    dest.mkdir(exist_ok=True)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    os.rename(folder, dest / f"{folder.name}.{stamp}.{os.getpid()}")


def record(task: Task, status: str, folder: Optional[Path], out: Path, **extra) -> dict:
    rel = None if folder is None else os.path.relpath(folder, out)
    return {"id": task.id, "kind": task.kind, "status": status, "folder": rel, **extra}


def dep_records(task: Task, deps: tuple) -> dict:
    return {r["id"]: r for r in deps if isinstance(r, dict)}


def execute(task_data: dict, *deps, out: str, retry_failed: bool = False) -> dict:
    """Run one task on a worker (see the module docstring); returns its record (plain data).

    Every exception becomes status ``error`` with ``<out>/errors/<id>.json`` (message, traceback):
    one bad task must not stop the study."""
    task = Task(**{**task_data, "deps": tuple(task_data["deps"])})
    out_p = Path(out)
    kind = KINDS[task.kind]
    drec = dep_records(task, deps)
    with task_lock(out_p, task.id) as mine:
        if not mine:
            return record(task, "busy", None, out_p, note="another process holds the task's lock")
        done = locate(task, drec, out_p)
        if done is not None:
            st = folder_status(done)
            if not (retry_failed and st in RETRY_STATUS):
                return record(task, st, done, out_p, ran=False)
            _retire(done, out_p)
        why = kind.ready(task, drec)
        if why:
            return record(task, "blocked", None, out_p, note=why)
        base = kind.base(task, drec, out_p)
        if base is not None:
            stale = base / f"{task.id}{PARTIAL}"
            if stale.exists():
                shutil.rmtree(stale)   # we hold the lock: its writer is gone
        err = out_p / "errors" / f"{task.id}.json"
        err.unlink(missing_ok=True)
        t0, started = time.perf_counter(), _dt.datetime.now().isoformat(timespec="seconds")
        try:
            folder = kind.run(task, drec, out_p)
        except Exception as exc:  # noqa: BLE001 - recorded, reported in the table, retried on request
            err.parent.mkdir(exist_ok=True)
            err.write_text(dumps({"id": task.id, "error": f"{type(exc).__name__}: {exc}",
                                  "traceback": traceback.format_exc()[-4000:], "pid": os.getpid(),
                                  "host": socket.gethostname(), "started": started}))
            return record(task, "error", None, out_p, note=f"{type(exc).__name__}: {exc}"[:300])
        wall = time.perf_counter() - t0
        info = {"id": task.id, "kind": task.kind, "labels": task.labels, "params": task.params, "deps": task.deps,
                "pid": os.getpid(), "host": socket.gethostname(), "started": started,
                "finished": _dt.datetime.now().isoformat(timespec="seconds"), "wall_s": wall}
        (folder / "study_task.json").write_text(dumps(info))
        with open(out_p / "completions.log", "a") as fh:   # one short O_APPEND write per completion
            fh.write(json.dumps({k: info[k] for k in ("id", "pid", "host", "finished", "wall_s")}) + "\n")
        return record(task, folder_status(folder), folder, out_p, ran=True, wall_s=wall)


# ----------------------------------------------------------------------------- dry solves
def _dry_base(task: Task, deps: dict, out: Path) -> Path:
    return out / task.base / task.params["subject_name"]


def _dry_run(task: Task, deps: dict, out: Path) -> Path:

    return solve_dry(task.params["subject_file"], list(task.params["overrides"]), results_root=out / task.base,
                     run_id=task.id).folder


def _dry_figures(folder: Path, task: Task) -> dict:
    s = read_summary(folder)
    out = {"dry_status": s.get("status"), "iterations": s.get("iterations"), "solve_wall_s": s.get("wall_time_s"),
           "elements_per_foot": (s.get("elements_per_foot") or {}).get(s.get("leading_leg"))}
    for name, e in ((s.get("errors") or {}).get("channels") or {}).items():
        out[f"rmse_{name}"] = e.get("rmse")   # against the raw files (issue 28), the smoothed targets beside
    for name, e in ((s.get("errors_smoothed_targets") or {}).get("channels") or {}).items():
        out[f"rmse_smoothed_{name}"] = e.get("rmse")
    lead = (s.get("cop_error") or {}).get(s.get("leading_leg")) or {}
    out["cop_rmse_leading_m"] = lead.get("rmse_m")
    pr = s.get("peak_rcof") or {}
    out.update({"peak_rcof_exp": pr.get("experimental"), "peak_rcof_sim": pr.get("simulated"),
                "braking_rcof_exp": pr.get("experimental_braking"), "braking_rcof_sim": pr.get("simulated_braking")})
    out["consistency_worst"] = (s.get("dynamic_consistency") or {}).get("worst")
    return out


register(Kind("dry", _dry_base, _dry_run, _dry_figures))


# ----------------------------------------------------------------------------- slip sweeps
def _dep_folder(task: Task, deps: dict, out: Path) -> Optional[Path]:
    rec = deps.get(task.deps[0]) if task.deps else None
    return None if not rec or not rec.get("folder") else out / rec["folder"]


def _sweep_ready(task: Task, deps: dict) -> Optional[str]:
    rec = deps.get(task.deps[0])
    if rec is None or not rec.get("folder"):
        return f"its dry solve did not finish ({(rec or {}).get('status', 'missing')})"
    if rec["status"] != "converged" and not task.params["force"]:
        return f"its dry solve is '{rec['status']}', not 'converged' (sweep.force: true sweeps it anyway)"
    return None


def _sweep_run(task: Task, deps: dict, out: Path) -> Path:

    p = task.params
    folder, _ = run(_dep_folder(task, deps, out), dict(p["slip"]), quiet=True, force=p["force"],
                    mus=p["mu"], folder_name=task.id)
    return folder


def _sweep_figures(folder: Path, task: Task) -> dict:

    s = read_summary(folder, "sweep.json")
    ok = [r for r in s.get("trials", []) if r.get("success")]
    crit = s.get("critical_mu")
    out = {"sweep_status": s.get("status"), "n_trials": s["mu"]["n_trials"], "forced": s.get("forced_on_dry_status"),
           "critical_mu": crit, "critical_knee_rmse_deg": s["criterion"]["critical_knee_rmse_deg"],
           "critical_minus_braking_rcof_exp": s.get("critical_minus_peak_rcof_exp_braking"),
           "failed_trials": len(s.get("failed_trials") or [])}
    slip_m = s["criterion"].get("critical_heel_slip_m", 0.0)   # sweeps before issue 28: the knee alone
    for thr in task.params.get("critical_knee_rmse_deg", []):
        out[f"critical_mu_{thr:g}deg"] = critical_mu_of_trials(ok, thr, slip_m)
    real = s.get("realism") or {}
    out.update({"knee_max_extension_deg": real.get("knee_max_extension_deg"),
                "knee_max_extension_mu": real.get("knee_max_extension_mu"),
                "min_total_vertical_grf_N": real.get("min_total_vertical_grf_N"),
                "lifted_trials": len(real.get("lifted_trials_mu") or [])})
    probes = {"crit_minus_0.02": None if crit is None else crit - 0.02, "mu_0.05": 0.05}
    for tag, mu in probes.items():
        r = min(ok, key=lambda r: abs(r["mu"] - mu)) if ok and mu is not None else {}
        out[f"mu_at_{tag}"] = r.get("mu")
        for key in ("hip_diff_end_deg", "knee_diff_end_deg", "heel_slip_max_m", "knee_rmse_deg"):
            out[f"{key}_at_{tag}"] = r.get(key)
    return out


register(Kind("sweep", _dep_folder, _sweep_run, _sweep_figures, _sweep_ready))


# ----------------------------------------------------------------------------- muscle-driven runs
def _muscle_run(task: Task, deps: dict, out: Path) -> Path:
    """The muscle-driven dry run (issue 27) of the task's torque-driven dry run, in ``<dry>/<id>``."""
    over = [i for i in task.params["overrides"] if i.split("=", 1)[0].strip() != "actuation"]
    return solve_muscle_dry(_dep_folder(task, deps, out), over, name=task.id, force=True).folder


def _muscle_figures(folder: Path, task: Task) -> dict:
    s = read_summary(folder)
    c = s.get("comparison_with_torque_driven") or {}
    res = [v.get("reserve_rms_fraction_of_peak") for v in (c.get("joints") or {}).values()
           if "reserve_rms_Nm" in v]
    out = {"dry_status": s.get("status"), "iterations": s.get("iterations"),
           "solve_wall_s": (s.get("timing") or {}).get("solve_s"),
           "tracking_worst_ratio_vs_torques": c.get("worst_ratio"),
           "reserve_rms_max_fraction": max(res) if res else None,
           "consistency_worst": (s.get("verdict") or {}).get("worst")}
    for name, e in ((s.get("errors") or {}).get("channels") or {}).items():
        out[f"rmse_{name}"] = e.get("rmse")
    return out


def _muscle_ready(task: Task, deps: dict) -> Optional[str]:
    rec = deps.get(task.deps[0])
    if rec is None or not rec.get("folder"):
        return f"its torque-driven dry solve did not finish ({(rec or {}).get('status', 'missing')})"
    if rec["status"] != "converged":
        return f"its torque-driven dry solve is '{rec['status']}', not 'converged'"
    return None


def _muscle_sweep_run(task: Task, deps: dict, out: Path) -> Path:
    p = task.params
    folder, _ = run_muscle_sweep(_dep_folder(task, deps, out), dict(p["slip"]), mus=p["mu"], quiet=True,
                                 force=p["force"], folder_name=task.id)
    return folder


register(Kind("muscle_dry", _dep_folder, _muscle_run, _muscle_figures, _muscle_ready))
register(Kind("muscle_sweep", _dep_folder, _muscle_sweep_run, _sweep_figures, _sweep_ready))


# ----------------------------------------------------------------------------- pure cells
def cell_kind(name: str, func: Callable[..., dict], figures: Optional[Callable[[dict], dict]] = None) -> Kind:
    """A kind from a pure function ``func(dry_run_folder, **task.params["args"]) -> dict`` (e.g. one
    cell of a recovery map): its dict is written as ``result.json`` in ``<dry run>/<id>/`` through
    the ``.partial`` mechanism; ``figures(result) -> dict`` picks the table's columns."""

    def run(task: Task, deps: dict, out: Path) -> Path:
        dry = _dep_folder(task, deps, out)
        res = func(dry, **task.params["args"])
        folder = PartialDir(dry, task.id)
        folder.write_json("result.json", {"kind": name, "status": res.get("status", "complete"), **res})
        return folder.finish(res.get("status", "complete"))

    def table(folder: Path, task: Task) -> dict:
        res = read_summary(folder, "result.json")
        return figures(res) if figures else {"result_status": res.get("status")}

    return Kind(name, _dep_folder, run, table, _sweep_ready)


# ----------------------------------------------------------------------------- recovery cells
def recover_problem(dry: Path, recovery: dict):
    """The dry run's problem with the cell's ``recovery:`` section (the study's resolved settings)."""

    _, problem, _, _ = load_run(dry)
    return problem.model_copy(update={"recovery": Recovery.model_validate(recovery)})


def _warm(task: Task, deps: dict, out: Path) -> tuple[Optional[dict], Optional[str]]:
    """The warm start of a cell: the solution of its shorter-latency neighbour (``task.deps[1]``)
    when that cell was recovered by a correction; (solution, its task id) or (None, None)."""
    rec = deps.get(task.deps[1]) if len(task.deps) > 1 else None
    if not rec or not rec.get("folder") or rec.get("status") != "recovered":
        return None, None
    res = read_summary(out / rec["folder"], "result.json")
    if res.get("method") != "ocp" or not res.get("solution"):
        return None, None
    return {"solution": res["solution"], "latency_s": res["latency_s"]}, rec["id"]


def recover_cell(dry: Path, mu: float, latency_s: float, force: bool, recovery: dict,
                 refine_max_iter: Optional[int] = None, warm: Optional[dict] = None) -> dict:
    """One recovery cell as a study runs it: :func:`slipocp.recovery.case.recovery_cell` with the study's
    recovery settings, then (``refine_max_iter``) one refinement of a solver-trouble verdict, warm-
    started from the cell's own last iterate, exactly as :func:`slipocp.recovery.map.refine`."""

    problem = recover_problem(dry, recovery)
    res = recovery_cell(dry, mu, latency_s, problem, force=force, warm=warm)
    if refine_max_iter and res.get("reason") == "solver trouble":
        more = problem.model_copy(update={"recovery": problem.recovery.model_copy(update={"max_iter": refine_max_iter})})
        new = recovery_cell(dry, mu, latency_s, more, force=force, warm=res.get("solution"))
        new["refined"] = {"max_iter": refine_max_iter,
                          "previous": {k: res.get(k) for k in ("status", "reason", "detail", "ipopt")}}
        res = new
    slip_at_latency(get_case(dry, problem, force), res)
    return res


def _recover_run(task: Task, deps: dict, out: Path) -> Path:
    dry = _dep_folder(task, deps, out)
    warm, warm_id = _warm(task, deps, out)

    args = task.params["args"]
    res = recover_cell(dry, **args, warm=warm)
    res["warm_start_from"] = warm_id
    folder = PartialDir(dry, task.id)
    case = get_case(dry, recover_problem(dry, args["recovery"]), args["force"])
    res["motions"] = write_motions(folder.path, case, {(res["mu"], res["latency_s"]): res})
    # the cell without its trajectory (motion): the study table and maps need the verdict, effort,
    # peaks, dU and the solution (the warm start of the next cell)
    folder.write_json("result.json", {"kind": "recover", **{k: v for k, v in res.items() if k != "motion"}})
    return folder.finish(res["status"])


def _recover_figures(folder: Path, task: Task) -> dict:
    res = read_summary(folder, "result.json")
    peaks = res.get("peaks") or {}
    out = {"recover_status": res.get("status"), "recover_reason": res.get("reason"),
           "effort_N2m2s": res.get("effort_N2m2s"), "effort_upper_bound": res.get("effort_upper_bound"),
           "recover_method": res.get("method"), "ipopt_status": (res.get("ipopt") or {}).get("status"),
           "ipopt_iterations": (res.get("ipopt") or {}).get("iterations"),
           "refined": bool(res.get("refined")), "warm_start_from": res.get("warm_start_from") or ""}
    for j, p in peaks.items():
        out[f"peak_{j}_Nm"] = p.get("peak_abs_Nm") * (p.get("sign_at_peak") or 0) if p.get("peak_abs_Nm") else 0.0
    return out


register(Kind("recover", _dep_folder, _recover_run, _recover_figures, _sweep_ready, required=1))
