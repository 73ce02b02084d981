"""``slipocp study``: a study file expanded into a graph of tasks run on Dask distributed.

Why Dask distributed: the tasks (dry solves minutes each, their sweeps, recovery cells) are
independent apart from "a sweep needs its dry run", which is exactly a task graph of futures; the
same code then runs on a :class:`distributed.LocalCluster` of this machine (default: one worker
*process* per core, one thread each - CasADi/IPOPT objects are not shared between threads) or on
an existing cluster (``--scheduler ADDRESS``; the workers need ``pip install slipocp`` and the
study folder and data files at the same paths, i.e. a shared file system).

The study folder (``--out``, default ``results/studies/<name>/``)::

    .study.lock           flock'd by the running study: two runs of one study never share a folder
    study.yaml            the study file as read;  tasks.json: the expanded graph
    runs/<subject>/<dry id>[-status]/              dry runs (slipocp/results/ RunFolder, id = task id)
    runs/<subject>/<dry id>/<sweep id>[-status]/   their sweeps
    locks/<id>.lock       per-task locks;  errors/<id>.json: tasks that raised;  retired/: retried results
    completions.log       one line per task completion (id, pid, host, time)
    table.csv [table.parquet]   one row per task;  figures/critical_mu.png;  study.json (timing)

Resuming is re-running the same command: finished tasks (a final folder of their id) are read,
not run; an interrupted task (a ``.partial``) runs again; failed ones (``failed``,
``trials_failed``, ``error``) only with ``--retry-failed``.
"""
from __future__ import annotations

import datetime as _dt
import fcntl
import logging
import os
import socket
import time
import uuid
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, Optional

from tqdm import tqdm

from slipocp.config import (
    Recovery,
    apply_overrides,
    load_run_config,
    resolved_config,
    validate,
)
from slipocp.errors import InputError
from slipocp.results import dumps, results_root
from slipocp.study.config import Study, load_study, mu_list
from slipocp.study.report import write_outputs
from slipocp.study.tasks import Task, execute, file_digest, state, task_id, to_run


# ----------------------------------------------------------------------------- expansion
def _data_digests(subject) -> dict:
    """Content hashes of every file the subject reads (trial data, .osim, ID file)."""
    out = {}
    for section in (subject.trial, subject.model):
        for name, value in section:
            if isinstance(value, Path) and value.is_file():
                out[f"{type(section).__name__}.{name}"] = file_digest(value)
    return out


def split_muscle_overrides(items: list) -> tuple[list, list]:
    """``--set`` items of a variant: (the torque-driven dry solve's, the muscle-driven run's) - ``actuation``
    and ``muscles.*`` belong to the muscle-driven run (issue 27), so a muscle variant's torque solve is the
    same task as the torque variant's with the same other settings."""
    muscle = [i for i in items if i.split("=", 1)[0].strip() == "actuation"
              or i.split("=", 1)[0].strip().startswith("muscles.")]
    return [i for i in items if i not in muscle], muscle


def _dry_task(study: Study, sf: Path, win, vname: str, vset: list, seed: int) -> Task:
    over = list(study.solve.set) + win.overrides() + list(vset) + [f"swarm.seed={seed}"]
    try:
        subject, problem = load_run_config(sf, over)
    except InputError as exc:
        raise InputError(f"subject {sf.name}, window {win.name}, variant {vname}: {exc}",
                         study.source_file, f"variants.{vname}") from None
    inputs = {"config": resolved_config(subject, problem), "data": _data_digests(subject)}
    labels = {"subject": subject.name, "window": win.name, "leg": subject.leading_leg, "variant": vname, "seed": seed}
    params = {"subject_file": str(sf), "overrides": over, "subject_name": subject.name}
    return Task(task_id("dry", inputs), "dry", labels, params, (), "runs"), problem


def _muscle_task(study: Study, sf: Path, win, vname: str, vset: list, seed: int, dry: Task,
                 muscle_set: list) -> tuple[Task, object]:
    """The muscle-driven dry run of a variant with ``actuation: muscles`` (its id: the resolved muscle
    problem and its torque run's id)."""
    over = list(study.solve.set) + win.overrides() + list(vset) + [f"swarm.seed={seed}"]
    try:
        _, problem = load_run_config(sf, over)
    except InputError as exc:
        raise InputError(f"subject {sf.name}, window {win.name}, variant {vname}: {exc}",
                         study.source_file, f"variants.{vname}") from None
    if problem.actuation != "muscles":
        raise InputError(f"variant {vname}: muscles.* overrides need actuation=muscles", study.source_file,
                         f"variants.{vname}")
    labels = {**dry.labels, "variant": vname, "actuation": "muscles"}
    tid = task_id("muscle_dry", {"dry": dry.id, "problem": problem.model_dump(mode="json")})
    return Task(tid, "muscle_dry", labels, {"overrides": muscle_set}, (dry.id,)), problem


def expand(study: Study) -> list[Task]:
    """Subjects x variants x windows x seeds -> dry solves, each followed by its sweep (and its
    recovery cells); tasks with identical resolved inputs are one task (``labels['aliases']``).
    Dependencies come before the tasks that need them."""
    tasks: dict[str, Task] = {}

    def add(t: Task) -> None:
        if t.id in tasks:
            tasks[t.id].labels.setdefault("aliases", []).append(t.labels["variant"])
        else:
            tasks[t.id] = t

    src = str(study.source_file)
    # variant-major: a partly run study has every window of its first variants (a sensitivity table
    # needs the windows side by side more than all variants of one window)
    for sf in study.subject_files:
        for vname, vset in study.variants.items():
            for win in study.window_list():
                for seed in study.seeds:
                    torque_set, muscle_set = split_muscle_overrides(list(study.solve.set) + list(vset))
                    dry, problem = _dry_task(study, sf, win, vname, [i for i in vset if i in torque_set], seed)
                    add(dry)
                    sweep_kind, swept = "sweep", dry
                    if muscle_set:   # muscle-driven (actuation: muscles): a muscle task on the torque run
                        mdry, problem = _muscle_task(study, sf, win, vname, vset, seed, dry, muscle_set)
                        add(mdry)
                        sweep_kind, swept = "muscle_sweep", mdry
                    sw = study.sweep
                    if sw.enabled:
                        mus = mu_list(study, problem.slip, src)
                        sid = task_id(sweep_kind, {"dry": swept.id, "mu": mus, "force": sw.force})
                        add(Task(sid, sweep_kind, dict(swept.labels),
                                 {"mu": mus, "slip": {}, "force": sw.force,
                                  "critical_knee_rmse_deg": list(sw.critical_knee_rmse_deg)}, (swept.id,)))
                    if study.recover is not None:
                        _add_recover(study, dry, problem, add)
    return list(tasks.values())


def _recovery_settings(study: Study, problem) -> dict:
    """The cells' ``recovery:`` section: the dry run's (problem file + study overrides) with
    ``recover.set`` on top, validated (a bad key or value: one line naming the study field)."""
    data = apply_overrides({"recovery": problem.recovery.model_dump()}, list(study.recover.set), study.source_file)
    return validate(Recovery, data["recovery"], study.source_file, "recover.set").model_dump(mode="json")


def _add_recover(study: Study, dry: Task, problem, add: Callable[[Task], None]) -> None:
    """One ``recover`` task per mu x latency on the dry run; with ``warm_start: shorter_latency`` each
    also depends on the same mu's cell at the next shorter latency (its warm start)."""
    rc = study.recover
    recovery = _recovery_settings(study, problem)
    ids: dict = {}
    mus, lats = sorted(rc.mu, reverse=True), sorted(rc.latency_s)
    for mu in rc.mu:
        for lat in sorted(rc.latency_s):
            # the warm-start neighbour: same mu at the next shorter latency, or same latency at the next
            # larger mu (as `slipocp recover`'s map); it is expanded before this cell in either order
            near = {"shorter_latency": (mu, lats[lats.index(lat) - 1]) if lats.index(lat) else None,
                    "larger_mu": (mus[mus.index(mu) - 1], lat) if mus.index(mu) else None}.get(rc.warm_start)
            if near is not None and near not in ids:
                raise InputError("larger_mu needs the mu list from largest to smallest", study.source_file,
                                 "recover.mu")
            args = {"mu": mu, "latency_s": lat, "force": rc.force, "recovery": recovery,
                    "refine_max_iter": rc.refine_max_iter}
            deps = (dry.id,) + ((ids[near],) if near is not None else ())
            tid = task_id("recover", {"dry": dry.id, "deps": list(deps), **args})
            add(Task(tid, "recover", {**dry.labels, "mu": mu, "latency_s": lat},
                     {"args": args, "force": rc.force}, deps))
            ids[(mu, lat)] = tid


# ----------------------------------------------------------------------------- the study folder
@contextmanager
def owned(out: Path) -> Iterator[Path]:
    """Hold the study folder's lock for the duration (flock: released if the process dies).  A
    ``--out`` that is a file, or where no folder can be made, is an InputError before any work."""
    if out.exists() and not out.is_dir():
        raise InputError("is a file, expected the study folder (existing or new)", out, "--out")
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd = os.open(out / ".study.lock", os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise InputError(f"cannot make or use the study folder: {exc.strerror or exc}", out, "--out") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = (out / ".study.lock").read_text().strip() or "another process"
            raise InputError(f"the study folder is in use ({holder}); wait for it or give another --out",
                             out, "--out") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode())
        yield out
    finally:
        os.close(fd)


# ----------------------------------------------------------------------------- running
@contextmanager
def dask_client(scheduler: Optional[str], workers: Optional[int]) -> Iterator:
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"cannot reach the Dask scheduler: {exc}", field="--scheduler") from None
        try:
            yield client
        finally:
            client.close()
        return
    import dask

    n = workers or os.cpu_count() or 1
    # each worker's threaded point evaluations get their share of the cores: n workers x every core
    # oversubscribes the machine (casadi's thread maps then fight for the cores)
    threads = str(max(1, (os.cpu_count() or 1) // n))
    # one task per worker at a time (no pre-assigned queue), so a sweep whose dry run just finished
    # overtakes the next dry solve (its priority is higher)
    with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0",
                               host="127.0.0.1", memory_limit=0, silence_logs=logging.ERROR,
                               env={"SLIPOCP_THREADS": threads})
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def submit_all(client, todo: list[Task], recs: dict, out: Path, retry_failed: bool) -> dict:
    """One future per task; a dependency still to run is passed as its future (Dask orders them)."""
    nonce = uuid.uuid4().hex[:8]   # keys unique to this run: two studies on one cluster never share
    futures = {}
    n = len(todo)
    for i, t in enumerate(todo):
        args = [futures[d] if d in futures else recs[d] for d in t.deps]
        # tasks that consume a finished input go first (results arrive per dry run, not all at the end);
        # within each class the study file's order (Dask breaks ties of a burst of submits arbitrarily)
        futures[t.id] = client.submit(execute, t.as_dict(), *args, out=str(out), retry_failed=retry_failed,
                                      key=f"{t.id}-{nonce}", pure=False, priority=(2 * n if t.deps else n) - i)
    return futures


def collect(futures: dict, got: dict, progress: bool) -> dict:
    """Records into ``got`` as the futures complete (filled in place: an interrupt keeps what came)."""
    from distributed import as_completed
    by_future = {f.key: tid for tid, f in futures.items()}
    bar = tqdm(total=len(futures), desc="study tasks", unit="task", disable=not progress)
    try:
        for fut in as_completed(list(futures.values())):
            tid = by_future[fut.key]
            if fut.status == "error":
                exc = fut.exception()
                got[tid] = {"id": tid, "status": "error", "note": f"{type(exc).__name__}: {exc}"[:300]}
            else:
                got[tid] = fut.result()
            bar.set_postfix_str(f"{tid} {got[tid]['status']}", refresh=False)
            bar.update()
    finally:
        bar.close()
    return got


def run(study_file, scheduler: Optional[str] = None, workers: Optional[int] = None, retry_failed: bool = False,
        out: Optional[Path] = None, progress: bool = True, log: Callable[[str], None] = lambda m: None) -> dict:
    """The `study` job: expand, skip what is done, run the rest on Dask, write table and figures."""
    if workers is not None and workers < 1:
        raise InputError(f"must be >= 1, got {workers}", field="--workers")
    study = load_study(study_file)
    tasks = expand(study)
    out = Path(out) if out else results_root() / "studies" / study.name
    t0 = time.perf_counter()
    with owned(out):
        (out / "study.yaml").write_text(Path(study_file).read_text())
        (out / "tasks.json").write_text(dumps({"study": study.name, "tasks": [t.as_dict() for t in tasks]}))
        recs = state(tasks, out)
        todo = to_run(tasks, recs, retry_failed)
        log(f"{study.name}: {len(tasks)} tasks, {len(tasks) - len(todo)} already done or not to run, "
            f"{len(todo)} to run -> {out}")
        info = {"study": study.name, "tasks": len(tasks), "to_run": len(todo), "scheduler": scheduler,
                "workers": None if scheduler else (workers or os.cpu_count()), "host": socket.gethostname(),
                "started": _dt.datetime.now().isoformat(timespec="seconds")}
        results = {}
        try:
            if todo:
                with dask_client(scheduler, workers) as client:
                    info["workers_seen"] = len(client.scheduler_info().get("workers", {}))
                    collect(submit_all(client, todo, recs, out, retry_failed), results, progress)
        finally:
            info["wall_s"] = time.perf_counter() - t0
            info["ran"] = sum(1 for r in results.values() if r.get("ran"))
            info["task_wall_s_sum"] = sum(r.get("wall_s", 0.0) for r in results.values() if r.get("ran"))
            final = state(tasks, out)
            for tid, r in results.items():   # what only the run knows: busy, an exception that escaped
                if final[tid]["status"] == "pending" and r["status"] in ("busy", "error"):
                    final[tid] = {**final[tid], "status": r["status"], "note": r.get("note")}
            info["finished"] = _dt.datetime.now().isoformat(timespec="seconds")
            info["statuses"] = {s: sum(1 for r in final.values() if r["status"] == s) for s in
                                sorted({r["status"] for r in final.values()})}
            paths = write_outputs(tasks, final, out, info)
    return {"out": out, "info": info, "records": final, "paths": paths}
