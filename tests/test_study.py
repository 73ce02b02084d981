"""`slipocp study` (issue 17): study files -> a Dask task graph of dry solves and sweeps, resumable.

The engine tests run studies/tiny.yaml (2 synthetic subjects x 2 variants, short meshes, 3 mu):
once against a separately started ``dask scheduler`` + 2 ``dask worker`` processes on 127.0.0.1
(the uninterrupted reference), once on a 2-worker LocalCluster killed twice mid-way (SIGTERM,
then SIGKILL) and resumed; the tables must agree and no task may complete twice.
"""
from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from slipocp.errors import InputError
from slipocp.study.config import load_study
from slipocp.study.report import VOLATILE
from slipocp.study.run import expand, owned
from slipocp.study.tasks import state, to_run

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "studies" / "tiny.yaml"
DASK = [sys.executable, "-m", "dask"]   # the `dask` console script of this Python


def _cmd(study: Path, out: Path, *extra) -> list:
    return [sys.executable, "-m", "slipocp", "study", str(study), "--out", str(out), "--quiet", *extra]


def _completions(out: Path) -> list[str]:
    log = out / "completions.log"
    return [json.loads(line)["id"] for line in log.read_text().splitlines()] if log.exists() else []


def _table(out: Path) -> list[dict]:
    with open(out / "table.csv", newline="") as fh:
        return [{k: v for k, v in row.items() if k not in VOLATILE} for row in csv.DictReader(fh)]


def _write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


# ----------------------------------------------------------------------------- the study file
SUBJ = f"subjects: [{ROOT / 'subjects' / 'subject1.yaml'}]\n"


@pytest.mark.parametrize("body, field", [
    ("name: x\n" + SUBJ + "colour: red\n", "colour"),
    ("name: x\n" + SUBJ + "sweep: {mu: [1.0, 0.5], mu_floor: 0.1}\n", "sweep"),
    ("name: x\n" + SUBJ + "sweep: {mu: [3.0]}\n", "sweep.mu.0"),
    ("name: x\nsubjects: [nosuch/*.yaml]\n", "subjects[0]"),
    ("name: x\n" + SUBJ + "windows: [{name: w, heel_contact_index: 1}]\n", "windows.0"),
    ("name: x\n" + SUBJ + "variants: {v: [nonsense]}\n", "variants"),
])
def test_bad_study_file_is_one_line_naming_the_field(tmp_path, body, field):
    path = _write(tmp_path, body)
    with pytest.raises(InputError) as exc:
        load_study(path)
    msg = str(exc.value)
    assert str(path) in msg and f"field '{field}" in msg and "\n" not in msg


def test_bad_variant_key_names_study_variant_and_field(tmp_path):
    path = _write(tmp_path, "name: x\n" + SUBJ + "variants: {v1: [passive.knee_stopp_deg=3]}\n")
    with pytest.raises(InputError) as exc:
        expand(load_study(path))
    msg = str(exc.value)
    assert "variant v1" in msg and "passive.knee_stopp_deg" in msg and str(path) in msg
    proc = subprocess.run(_cmd(path, tmp_path / "o"), cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


def test_duplicate_variant_names_are_refused(tmp_path):
    """Issue 25.8: a second 'baseline:' replaced the first silently (YAML keeps the last key)."""
    path = _write(tmp_path, "name: x\n" + SUBJ + "variants:\n  baseline: []\n  stiff: [contact.a1=2e6]\n"
                            "  baseline: [contact.a1=3e6]\n")
    proc = subprocess.run(_cmd(path, tmp_path / "o"), cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "duplicate key 'baseline'" in proc.stderr and str(path) in proc.stderr and not (tmp_path / "o").exists()


@pytest.mark.parametrize("where", ["a file", "/proc"])
def test_study_out_that_cannot_be_a_folder(tmp_path, where):
    """Issue 25.5: --out pointing at a file was a FileExistsError traceback (and /proc another)."""
    out = tmp_path / "afile" if where == "a file" else Path("/proc/x")
    if where == "a file":
        out.write_text("keep")
    proc = subprocess.run(_cmd(TINY, out, "--workers", "1"), cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "--out" in proc.stderr and "Traceback" not in proc.stderr
    assert where != "a file" or out.read_text() == "keep"


def test_task_identity_is_a_hash_of_resolved_inputs(tmp_path):
    """Same inputs, same id (a variant that sets a default is the same task); any change, a new id;
    a sweep's id follows its dry run's."""
    path = _write(tmp_path, "name: x\n" + SUBJ + textwrap.dedent("""\
        windows: [{name: a, leg: l}, {name: b, leg: l, heel_contact_index: 0}]
        variants: {base: [], same: [passive.knee_stop_deg=2.0], stiff: [contact.a1=2000000]}
        sweep: {mu: [1.0, 0.4]}
        """))
    tasks = expand(load_study(path))
    again = expand(load_study(path))
    assert [t.id for t in tasks] == [t.id for t in again]
    dry = [t for t in tasks if t.kind == "dry"]
    # windows a and b are different inputs; 'same' resolves like 'base' -> aliased, not duplicated
    assert len(dry) == 4 and all(t.labels.get("aliases") == ["same"] for t in dry if t.labels["variant"] == "base")
    sweeps = [t for t in tasks if t.kind == "sweep"]
    assert len(sweeps) == 4 and {s.deps[0] for s in sweeps} == {d.id for d in dry}
    assert len({t.id for t in tasks}) == len(tasks)


def test_study_folder_is_owned(tmp_path):
    with owned(tmp_path / "s"):
        with pytest.raises(InputError, match="in use"):
            with owned(tmp_path / "s"):
                pass
    with owned(tmp_path / "s"):   # released when the owner leaves
        pass


def test_errors_are_recorded_and_retried_only_on_request(tmp_path):
    """A task that raises (here: a heel contact that is not one, refused by the data pipeline
    before any solve) is status 'error' with errors/<id>.json; a re-run leaves it alone, a re-run
    with --retry-failed runs it again."""
    path = _write(tmp_path, "name: bad\n" + SUBJ + textwrap.dedent("""\
        windows: [{name: nowhere, leg: l, heel_contact_s: 0.033}]
        sweep: {mu: [1.0]}
        """))
    out = tmp_path / "o"
    proc = subprocess.run(_cmd(path, out, "--workers", "1"), cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1, proc.stderr
    rows = {r["kind"]: r for r in _table(out)}
    assert rows["dry"]["status"] == "error" and "heel_contact_s" in rows["dry"]["note"]
    assert rows["sweep"]["status"] == "blocked"
    err = next((out / "errors").glob("dry-*.json"))
    first = json.loads(err.read_text())["started"], err.stat().st_mtime_ns
    tasks = expand(load_study(path))
    assert to_run(tasks, state(tasks, out), retry_failed=False) == []
    assert [t.kind for t in to_run(tasks, state(tasks, out), retry_failed=True)] == ["dry", "sweep"]
    proc = subprocess.run(_cmd(path, out, "--workers", "1", "--retry-failed"), cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 1 and err.stat().st_mtime_ns != first[1]


# ----------------------------------------------------------------------------- the engine
@pytest.fixture(scope="module")
def external_run(tmp_path_factory):
    """The tiny study against a separately started scheduler + 2 workers (loopback only)."""
    tmp = tmp_path_factory.mktemp("external")
    sched_file = tmp / "scheduler.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([*DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sched_file)], cwd=ROOT, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        t0 = time.monotonic()
        while not sched_file.exists() and time.monotonic() - t0 < 60:
            time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            procs.append(subprocess.Popen([*DASK, "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                                           "--nworkers", "1", "--no-dashboard", "--memory-limit", "0"],
                                          cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        _wait_workers(address, 2)
        out = tmp / "study"
        proc = subprocess.run(_cmd(TINY, out, "--scheduler", address), cwd=ROOT, capture_output=True, text=True,
                              timeout=1800)
        yield out, proc, address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


def _wait_workers(address: str, n: int) -> None:
    from distributed import Client

    with Client(address, timeout="30s") as c:
        c.wait_for_workers(n, timeout=120)


@pytest.mark.slow
def test_study_on_an_existing_cluster(external_run):
    out, proc, address = external_run
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    info = json.loads((out / "study.json").read_text())
    assert info["scheduler"] == address and info["workers_seen"] == 2 and info["ran"] == 8
    rows = _table(out)
    assert len(rows) == 8 and {r["kind"] for r in rows} == {"dry", "sweep"}
    assert all(r["status"] in ("converged", "inconsistent", "failed", "complete") for r in rows), rows
    sweeps = [r for r in rows if r["kind"] == "sweep"]
    assert all(r["status"] == "complete" and r["n_trials"] == "3" for r in sweeps)
    # the figures are read from the run files: the mu = 1 trial is the dry replay itself
    for r in sweeps:
        sw = json.loads((out / r["folder"] / "sweep.json").read_text())
        assert sw["mu"]["list"] == [1.0, 0.5, 0.2] and sw["trials"][0]["knee_rmse_deg"] < 1e-6
        assert float(r["critical_mu_3deg"] or 0) >= float(r["critical_mu_7deg"] or 0)
    assert sorted(_completions(out)) == sorted(r["task_id"] for r in rows)
    assert (out / "figures" / "critical_mu.png").stat().st_size > 10_000


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (from /proc), so a test can wait for a killed study's workers."""
    parents = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                parents[int(d.name)] = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                pass
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parents.items() if pp == p]
        out += kids
        todo += kids
    return out


def _alive(pid: int) -> bool:
    try:   # a zombie (state Z, never reaped in some containers) has finished
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def _wait_gone(pids: list[int], timeout: float) -> None:
    t0 = time.monotonic()
    while any(_alive(p) for p in pids) and time.monotonic() - t0 < timeout:
        time.sleep(0.2)


def _run_until(cmd: list, out: Path, completions: int, sig) -> int:
    """Start ``cmd``, send ``sig`` once ``completions`` tasks completed (completions.log)."""
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        t0 = time.monotonic()
        while len(_completions(out)) < completions:
            assert proc.poll() is None, f"finished before the kill: {proc.stderr.read().decode()[-2000:]}"
            assert time.monotonic() - t0 < 900
            time.sleep(0.2)
        children = _descendants(proc.pid)
        proc.send_signal(sig)
        code = proc.wait(timeout=120)
        _wait_gone(children, 120)   # a SIGKILLed study's orphaned workers may finish a task first
        return code
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.slow
def test_killed_study_resumes_to_the_same_table(tmp_path, external_run):
    """SIGTERM after the first completion, SIGKILL after the next, then a resumed run: the table
    equals the uninterrupted run's, and every task completed exactly once (completions.log)."""
    ref_out, _, _ = external_run
    out = tmp_path / "study"
    cmd = _cmd(TINY, out, "--workers", "2")
    assert _run_until(cmd, out, 1, signal.SIGTERM) == 143
    done_first = len(_completions(out))
    assert done_first < 8
    assert _run_until(cmd, out, done_first + 1, signal.SIGKILL) == -signal.SIGKILL
    time.sleep(3)                                  # its worker processes exit with it
    done_second = len(_completions(out))
    assert done_second < 8
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=1800)
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    info = json.loads((out / "study.json").read_text())
    assert info["ran"] == 8 - done_second          # only what was not finished before
    ids = _completions(out)
    assert len(ids) == len(set(ids)) == 8, ids     # no task ran twice to completion
    assert _table(out) == _table(ref_out)
    # the resumed folder holds one final folder per task, and nothing half-written
    assert not list(out.glob("runs/**/*.partial"))
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert json.loads((out / "study.json").read_text())["ran"] == 0 and _completions(out) == ids, again.stderr


def test_worker_side_runs_once_skips_and_respects_locks(tmp_path):
    """`execute` on a task kind made from a pure function (as a recovery cell would be): the first
    call runs it (folder through .partial, completion logged), the second finds the result, a held
    lock makes it 'busy', and a stale .partial of a dead run is replaced."""
    from slipocp.results import dumps
    from slipocp.study.tasks import KINDS, Task, cell_kind, execute, register, task_lock

    calls = []

    def probe(dry: Path, scale: float) -> dict:
        calls.append(scale)
        status = json.loads((dry / "summary.json").read_text())["status"]
        return {"status": "complete", "value": scale * 2, "dry_status": status}

    register(cell_kind("probe", probe, lambda res: {"value": res["value"]}))
    try:
        out = tmp_path / "study"
        dry = out / "runs" / "s" / "dry-000000000000"
        dry.mkdir(parents=True)
        (dry / "summary.json").write_text(dumps({"status": "converged"}))
        dep = {"id": "dry-000000000000", "kind": "dry", "status": "converged", "folder": "runs/s/dry-000000000000"}
        task = Task("probe-123456789abc", "probe", {"subject": "s"}, {"args": {"scale": 1.5}, "force": False},
                    (dep["id"],))
        (dry / f"{task.id}.partial").mkdir()            # the remains of a killed run
        first = execute(task.as_dict(), dep, out=str(out))
        assert first["status"] == "complete" and first["ran"] and calls == [1.5]
        folder = out / first["folder"]
        assert folder == dry / task.id and json.loads((folder / "result.json").read_text())["value"] == 3.0
        assert not (dry / f"{task.id}.partial").exists()
        second = execute(task.as_dict(), dep, out=str(out))
        assert second["status"] == "complete" and second["ran"] is False and calls == [1.5]
        with task_lock(out, task.id) as mine:
            assert mine
            assert execute(task.as_dict(), dep, out=str(out))["status"] == "busy"
        assert _completions(out) == [task.id]
        assert KINDS["probe"].figures(folder, task) == {"value": 3.0}
        blocked = execute(Task("probe-000000000001", "probe", {}, {"args": {"scale": 1.0}, "force": False},
                               (dep["id"],)).as_dict(), {**dep, "status": "failed"}, out=str(out))
        assert blocked["status"] == "blocked" and "not 'converged'" in blocked["note"]
    finally:
        KINDS.pop("probe", None)


# ----------------------------------------------------------------------------- recovery cells
RECOVER_STUDY = """\
    name: rec
    subjects: [{subject}]
    solve:
      set: [mesh.intervals=10, homotopy.coarse_intervals=0, homotopy.rescue_swarm_iterations=0,
            contact.elements_per_foot=15, contact.spacing_m=0.04, ipopt.max_iter=25, slip.jit=false,
            ipopt.hessian=exact, homotopy.residual_smoothing_factor=1, ipopt.mumps_scaling=true]
    sweep: {{enabled: false}}
    recover:
      mu: [0.4, 0.15]         # this quick dry run passes the no-fall criterion passively at 0.4 (down to 0.2), not at 0.15
      latency_s: [0.05]
      force: true             # its 25-iteration dry solve is 'failed' (an engine test, not a result; the
                              # solver options before issue 26 pin that iterate, which the mu values fit)
      set: [recovery.max_iter=45, recovery.mesh_step_s=0.01, recovery.retries=0]
    """


@pytest.mark.slow
def test_recover_cells_through_a_study(tmp_path):
    """The recover kind end to end on a 2-cell study (a 15-element, 10-interval dry run): one table row
    per cell read from its result.json, the passive cell needs dU = 0, the other runs the collocation
    with the study's recovery budget, a re-run runs nothing, the study's cell equals
    recover.recovery_cell on the same dry folder, and the study draws the heat map."""
    from slipocp.config import Problem, apply_overrides, validate
    from slipocp.recovery.case import recovery_cell
    from slipocp.results.load import load_run
    from slipocp.study.run import run

    path = _write(tmp_path, RECOVER_STUDY.format(subject=ROOT / "subjects" / "subject1.yaml"))
    out = tmp_path / "o"
    first = run(path, workers=1, out=out, progress=False)
    assert first["info"]["ran"] == 3, first["records"]
    rows = [r for r in _table(out) if r["kind"] == "recover"]
    assert len(rows) == 2 and {float(r["mu"]) for r in rows} == {0.4, 0.15}
    for r in rows:   # status and effort come from the cell's own files
        res = json.loads((out / r["folder"] / "result.json").read_text())
        assert r["status"] == r["recover_status"] == res["status"]
        assert float(r["effort_N2m2s"]) == res["effort_N2m2s"]
        assert list((out / r["folder"] / "motions").glob("*_kinematics.mot"))
    passive = next(r for r in rows if float(r["mu"]) == 0.4)
    assert passive["status"] == "recovered" and passive["recover_method"] == "passive"
    assert float(passive["effort_N2m2s"]) == 0.0
    below = next(r for r in rows if float(r["mu"]) == 0.15)
    res = json.loads((out / below["folder"] / "result.json").read_text())
    assert res["method"] == "ocp" and not res["passive"]["met"]
    # the study's recovery budget (45, not the default 60) reached the cell
    assert res["ipopt"]["iterations"] == 45 or res["ipopt"]["status"] == "Solve_Succeeded"
    assert res["ipopt"]["iterations"] <= 45
    again = run(path, workers=1, out=out, progress=False)
    assert again["info"]["to_run"] == 0 and again["info"]["ran"] == 0
    # the same cell computed directly, with the problem built independently from the dry run's config
    dry = out / next(r for r in _table(out) if r["kind"] == "dry")["folder"]
    _, problem, _, _ = load_run(dry)
    data = apply_overrides(problem.model_dump(exclude={"source_file"}),
                           ["recovery.max_iter=45", "recovery.mesh_step_s=0.01", "recovery.retries=0"], path)
    direct = recovery_cell(dry, 0.15, 0.05, validate(Problem, data, path), force=True)
    assert direct["status"] == res["status"] and direct["effort_N2m2s"] == pytest.approx(res["effort_N2m2s"], rel=1e-9)
    assert direct["ipopt"]["iterations"] == res["ipopt"]["iterations"]
    summary = json.loads(next((out / "recovery").glob("*/recovery.json")).read_text())
    assert summary["counts"]["recovered"] + summary["counts"]["undecided"] + summary["counts"]["fall_infeasible"] == 2
    assert next((out / "recovery").glob("*/recovery_map.png")).stat().st_size > 1000


def test_recover_settings_reach_the_cells_and_the_ids(tmp_path):
    """recover.set overrides change the cells' recovery settings and ids, not the dry solve's; a
    non-recovery key is refused naming the field; warm_start chains the latencies of one mu."""
    base = RECOVER_STUDY.format(subject=ROOT / "subjects" / "subject1.yaml")
    a = expand(load_study(_write(tmp_path, base, "a.yaml")))
    b = expand(load_study(_write(tmp_path, base.replace("max_iter=45", "max_iter=46"), "b.yaml")))
    assert [t.id for t in a if t.kind == "dry"] == [t.id for t in b if t.kind == "dry"]
    ra, rb = ([t for t in ts if t.kind == "recover"] for ts in (a, b))
    assert ra[0].params["args"]["recovery"]["max_iter"] == 45 and rb[0].params["args"]["recovery"]["max_iter"] == 46
    assert {t.id for t in ra}.isdisjoint(t.id for t in rb)
    with pytest.raises(InputError) as exc:
        load_study(_write(tmp_path, base.replace("recovery.retries=0", "mesh.intervals=5"), "c.yaml"))
    assert "field 'recover.set" in str(exc.value)
    warm = expand(load_study(_write(tmp_path, base.replace("latency_s: [0.05]", "latency_s: [0.1, 0.05]\n      "
                                                             "warm_start: shorter_latency"), "d.yaml")))
    cells = {(t.labels["mu"], t.labels["latency_s"]): t for t in warm if t.kind == "recover"}
    assert cells[(0.15, 0.1)].deps[1] == cells[(0.15, 0.05)].id and len(cells[(0.15, 0.05)].deps) == 1
    warm = expand(load_study(_write(tmp_path, base.replace("latency_s: [0.05]", "latency_s: [0.1, 0.05]\n      "
                                                             "warm_start: larger_mu"), "e.yaml")))
    cells = {(t.labels["mu"], t.labels["latency_s"]): t for t in warm if t.kind == "recover"}
    assert cells[(0.15, 0.1)].deps[1] == cells[(0.4, 0.1)].id and len(cells[(0.4, 0.1)].deps) == 1
    assert cells[(0.15, 0.05)].deps[1] == cells[(0.4, 0.05)].id
    with pytest.raises(InputError, match="largest to smallest"):
        expand(load_study(_write(tmp_path, base.replace("mu: [0.4, 0.15]", "mu: [0.15, 0.4]").replace(
            "latency_s: [0.05]", "latency_s: [0.05]\n      warm_start: larger_mu"), "f.yaml")))


def test_submission_priorities_follow_the_study_order(tmp_path):
    """Dask breaks ties between equal priorities of one burst of submits arbitrarily (a recovery map
    started at its last cell): every dependent task outranks every root, each class in study order."""
    from types import SimpleNamespace

    from slipocp.study.run import submit_all

    path = _write(tmp_path, RECOVER_STUDY.format(subject=ROOT / "subjects" / "subject1.yaml").replace(
        "latency_s: [0.05]", "latency_s: [0.05, 0.1]"))
    tasks = expand(load_study(path))
    seen = []

    class Client:
        def submit(self, fn, task, *args, key, priority, **kw):
            seen.append((task["kind"], priority))
            return SimpleNamespace(key=key)

    submit_all(Client(), tasks, state(tasks, tmp_path / "o"), tmp_path / "o", False)
    assert [k for k, _ in seen] == ["dry"] + ["recover"] * 4
    pri = [p for _, p in seen]
    assert min(pri[1:]) > pri[0] and pri[1:] == sorted(pri[1:], reverse=True) and len(set(pri)) == len(pri)
