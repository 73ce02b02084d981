"""Fault injection: every failure is honest (issue 11).

* A run folder gets its final name only through ``finish(status)`` after summary.json is written;
  an exception, Ctrl-C or SIGTERM leaves ``<id>.partial`` (unit tests of RunFolder, and real
  ``slipocp solve`` subprocesses signalled at "stage 2" and at an IPOPT iteration line).
* SIGINT -> exit 130, SIGTERM -> exit 143.
* Swarm: SIGINT/SIGTERM inside the swarm (a subprocess running the swarm API, signalled when
  its progress line appears), then resume from the checkpoint: the answer equals the
  uninterrupted run with the same seed bit for bit.
* Run-folder creation is race-free: many processes started together all get unique folders.
"""
from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from slipocp import interrupt
from slipocp.errors import InputError
from slipocp.results import PARTIAL, RunFolder, open_run, read_summary

ROOT = Path(__file__).resolve().parents[1]
SHORT = ["--set", "mesh.intervals=10", "--set", "homotopy.coarse_intervals=10"]


# ----------------------------------------------------------------------------- helpers
def _signal_when(cmd: list, trigger: str | None, sig=signal.SIGINT, timeout=600) -> tuple[int, str, str]:
    """Run ``cmd`` from the project root, send ``sig`` as soon as ``trigger`` appears on its stderr
    (read in raw chunks: progress lines may end in \\r); (exit code, stderr, stdout)."""
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    buf, sent, t0 = b"", False, time.monotonic()
    try:
        while True:
            chunk = os.read(proc.stderr.fileno(), 4096)
            if not chunk:
                break
            buf += chunk
            if trigger and not sent and trigger.encode() in buf:
                proc.send_signal(sig)
                sent = True
            if time.monotonic() - t0 > timeout:
                raise TimeoutError(cmd)
        rc = proc.wait(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert trigger is None or sent, f"trigger {trigger!r} never appeared:\n{buf.decode(errors='replace')[-2000:]}"
    return rc, buf.decode(errors="replace"), proc.stdout.read().decode(errors="replace")


def _folders(results: Path) -> list[Path]:
    return sorted(p for p in results.glob("*/*") if p.is_dir())


# ----------------------------------------------------------------------------- RunFolder
def test_exception_leaves_partial(tmp_path):
    for exc in (RuntimeError("solver blew up"), KeyboardInterrupt(), OSError(28, "No space left on device")):
        with pytest.raises(type(exc)):
            with RunFolder("s", "dry", tmp_path) as run:
                run.write_json("summary.json", {"status": "converged"})   # even with a summary
                raise exc
        assert run.path.name.endswith(PARTIAL) and run.path.is_dir()
        assert not run.final.exists()
        owner = json.loads((run.path / ".owner").read_text())
        assert owner["pid"] == os.getpid()
    assert all(p.name.endswith(PARTIAL) for p in _folders(tmp_path)) and len(_folders(tmp_path)) == 3
    with pytest.raises(InputError, match="unfinished"):
        open_run(run.path)


def test_finish_names_say_the_status(tmp_path):
    names = {}
    for kind, status in (("dry", "converged"), ("dry", "failed"), ("dry", "inconsistent"), ("dry", "complete"),
                         ("compare", "complete"), ("compare", "failed"), ("dry", "Solve Failed!")):
        run = RunFolder("s", kind, tmp_path, run_id=f"20261215-001500-{kind}")
        run.write_json("summary.json", {"status": status})
        names[(kind, status)] = run.finish(status).name
        assert not (run.final / ".owner").exists() and (run.final / "summary.json").exists()
        assert run.finish(status) == run.final           # idempotent
    assert names[("dry", "converged")] == "20261215-001500-dry"
    assert names[("dry", "failed")] == "20261215-001500-dry-2-failed"
    assert names[("dry", "inconsistent")] == "20261215-001500-dry-3-inconsistent"
    assert names[("dry", "complete")] == "20261215-001500-dry-4-complete"    # a dry run is good only converged
    assert names[("compare", "complete")] == "20261215-001500-compare"
    assert names[("compare", "failed")] == "20261215-001500-compare-2-failed"
    assert names[("dry", "Solve Failed!")] == "20261215-001500-dry-5-solve_failed"
    # an id whose finished folder carries a status is taken: the next run gets a new counter
    only_failed = RunFolder("t", "dry", tmp_path, run_id="X-dry")
    only_failed.finish("failed")
    again = RunFolder("t", "dry", tmp_path, run_id="X-dry")
    assert again.run_id == "X-dry-2"
    # finished folders of any status open for sweeps; summaries keep non-finite numbers
    assert open_run(tmp_path / "s" / "20261215-001500-dry-2-failed")


def test_pending_interrupt_blocks_finish(tmp_path):
    run = RunFolder("s", "dry", tmp_path)
    run.write_json("summary.json", {"status": "converged"})
    with interrupt.guard():
        with pytest.raises(interrupt.Interrupted) as info:
            with interrupt.deferred():
                os.kill(os.getpid(), signal.SIGTERM)   # recorded, not raised, inside a C call
                time.sleep(0.05)
                assert interrupt.requested() == signal.SIGTERM
                run.finish("converged")
    assert info.value.exit_code == 143
    assert run.path.name.endswith(PARTIAL) and not run.final.exists()


def test_signal_handling_rules():
    """Outside C calls a signal raises at once; inside, it is recorded and raised on leaving; a
    second Ctrl-C while one is pending raises at once (the escape hatch); on leaving, the handler
    that was there before is back (Python's default, or SIG_IGN in a pytest-xdist worker)."""
    before = signal.getsignal(signal.SIGINT)
    with interrupt.guard():
        with pytest.raises(interrupt.Interrupted) as info:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
        assert info.value.exit_code == 130
    with interrupt.guard():
        reached = []
        with pytest.raises(interrupt.Interrupted):
            with interrupt.deferred():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)
                reached.append("after first")
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1)
                reached.append("after second")
        assert reached == ["after first"]
    assert interrupt.requested() is None and signal.getsignal(signal.SIGINT) is before


def test_nonfinite_json_is_explicit(tmp_path):
    run = RunFolder("s", "dry", tmp_path)
    run.write_json("summary.json", {"a": float("nan"), "b": np.inf, "c": [-np.inf, 1.5], "d": np.float64("nan")})
    text = (run.path / "summary.json").read_text()
    assert "null" not in text and "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": "nan", "b": "inf", "c": ["-inf", 1.5], "d": "nan"}
    back = read_summary(run.path)
    assert np.isnan(back["a"]) and back["b"] == np.inf and back["c"] == [-np.inf, 1.5]


def _create(args):
    root, barrier, run_id, k = args
    barrier.wait()
    run = RunFolder("race", "dry", Path(root), run_id=run_id)
    run.write_json("summary.json", {"status": "converged" if k % 2 else "failed"})
    return run.run_id, str(run.finish("converged" if k % 2 else "failed"))


def _worker(root, barrier, run_id, k, queue):
    try:
        queue.put(("ok", _create((root, barrier, run_id, k))))
    except BaseException as exc:  # noqa: BLE001 - reported to the parent
        queue.put(("error", repr(exc)))


@pytest.mark.parametrize("run_id", ["20261215-001500-dry", None])
def test_concurrent_creation_is_race_free(tmp_path, run_id):
    """16 processes released by one barrier create (and finish) folders of the same id / second."""
    n = 16
    ctx = mp.get_context("fork")
    barrier, queue = ctx.Barrier(n), ctx.Queue()
    procs = [ctx.Process(target=_worker, args=(str(tmp_path), barrier, run_id, k, queue)) for k in range(n)]
    for p in procs:
        p.start()
    results = [queue.get(timeout=120) for _ in procs]
    for p in procs:
        p.join(timeout=60)
    errors = [r for r in results if r[0] != "ok"]
    assert not errors, errors
    ids = [r[1][0] for r in results]
    finals = [r[1][1] for r in results]
    assert len(set(ids)) == n and len(set(finals)) == n
    on_disk = _folders(tmp_path)
    assert len(on_disk) == n and not any(p.name.endswith(PARTIAL) for p in on_disk)
    assert sum(p.name.endswith("-failed") for p in on_disk) == n // 2


def test_runs_lists_and_cleans_only_stale(tmp_path):
    live = RunFolder("s", "dry", tmp_path, run_id="live-dry")           # owned by this (live) process
    dead = RunFolder("s", "dry", tmp_path, run_id="dead-dry")
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    owner = json.loads((dead.path / ".owner").read_text())
    (dead.path / ".owner").write_text(json.dumps(dict(owner, pid=gone.pid)))
    done = RunFolder("s", "dry", tmp_path, run_id="done-dry")
    done.write_json("summary.json", {"kind": "dry_tracking", "status": "failed"})
    done.finish("failed")
    cmd = [sys.executable, "-m", "slipocp", "runs", "--results", str(tmp_path), "--json"]
    listed = json.loads(subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=True).stdout)
    state = {r["name"]: (r["state"], r["status"]) for r in listed["runs"]}
    assert state == {"live-dry.partial": ("running", None), "dead-dry.partial": ("stale", None),
                     "done-dry-failed": ("final", "failed")}
    assert listed["removed"] == [] and dead.path.exists()
    cleaned = json.loads(subprocess.run(cmd + ["--clean-stale"], capture_output=True, text=True, cwd=ROOT,
                                        check=True).stdout)
    assert cleaned["removed"] == [str(dead.path)]
    assert not dead.path.exists() and live.path.exists() and done.final.exists()


def _stale_partial(folder: Path, owner: str | None = None) -> Path:
    folder.mkdir(parents=True)
    (folder / "precious.txt").write_text("someone's data")
    if owner is not None:
        (folder / ".owner").write_text(owner)
    return folder


def test_clean_stale_never_follows_links_out_of_the_root(tmp_path):
    """Issue 25.4: a <results>/<subject> that is a symbolic link, or a .partial that is one, points at
    data outside the root: listed as a link, never entered or removed (was: removed with its contents)."""
    root, elsewhere = tmp_path / "results", tmp_path / "elsewhere"
    outside = _stale_partial(elsewhere / "subject2" / "20260101-000000-dry.partial")
    target = _stale_partial(tmp_path / "target.partial")
    own = _stale_partial(root / "subject1" / "20260101-000001-dry.partial")     # a real stale one, no owner
    root.joinpath("subject2").symlink_to(elsewhere / "subject2")
    root.joinpath("subject1", "20260101-000002-dry.partial").symlink_to(target)
    cmd = [sys.executable, "-m", "slipocp", "runs", "--results", str(root), "--json", "--clean-stale"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout)
    assert out["removed"] == [str(own)] and not own.exists()
    assert (outside / "precious.txt").exists() and (target / "precious.txt").exists()
    states = {r["name"]: r["state"] for r in out["runs"]}
    assert states["subject2"] == "link" and states["20260101-000002-dry.partial"] == "link"


@pytest.mark.parametrize("owner", ['{"pid": "abc", "host": "h"}', "[1, 2]", '{"pid": -1}', '{"pid": 1e30}',
                                   '{"pid": 10000000000000000000000}', "\udcff"])
def test_bad_owner_is_reported_not_removed(tmp_path, owner):
    """Issue 25.4: an .owner that is no process record (a pid 'abc', -1, a list, bytes) is listed as
    'bad owner' and kept (nobody can tell whether it still runs); was a traceback."""
    folder = tmp_path / "s" / "x-dry.partial"
    folder.mkdir(parents=True)
    if owner == "\udcff":
        (folder / ".owner").write_bytes(b"\xff\xfe{")
    else:
        (folder / ".owner").write_text(owner)
    (tmp_path / "s" / "y-dry.partial").mkdir()
    (tmp_path / "s" / "y-dry.partial" / "summary.json").write_text("[1]")    # not an object: no kind/status
    proc = subprocess.run([sys.executable, "-m", "slipocp", "runs", "--results", str(tmp_path), "--json",
                           "--clean-stale"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    rows = {r["name"]: r for r in json.loads(proc.stdout)["runs"]}
    assert rows["x-dry.partial"]["state"] == "bad owner" and folder.exists()
    assert rows["y-dry.partial"]["kind"] is None


def test_a_full_disk_is_one_line_not_a_traceback(tmp_path, monkeypatch, capsys):
    """Issue 25.5: ENOSPC while writing left the .partial (good) but printed a traceback."""
    import errno

    from slipocp import cli
    from slipocp.jobs import runs

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(runs, "list_runs", full)
    assert cli.main(["runs", "--results", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "No space left on device" in err and "Traceback" not in err


# ----------------------------------------------------------------------------- slipocp solve
def _solve(results: Path, *extra) -> list:
    return [sys.executable, "-m", "slipocp", "solve", "subjects/subject2.yaml", *SHORT, *extra,
            "--results", str(results)]


@pytest.mark.parametrize("trigger, sig, code", [
    ("stage 2/2", signal.SIGINT, 130),           # between IPOPT stages (was: exit 1, final name, no summary)
    ("stage 2/2", signal.SIGTERM, 143),          # (was: killed, -15)
    ("iter   25", signal.SIGINT, 130),           # inside IPOPT (was: exit 1, saved as a complete 'failed' run)
])
def test_solve_interrupted_stays_partial(tmp_path, trigger, sig, code):
    rc, err, _ = _signal_when(_solve(tmp_path), trigger, sig)
    assert rc == code, err[-2000:]
    assert "Traceback" not in err and "SystemError" not in err
    folders = _folders(tmp_path)
    assert len(folders) == 1 and folders[0].name.endswith(PARTIAL), folders
    assert not (folders[0] / "summary.json").exists()


@pytest.mark.parametrize("sig, code, close", [
    (signal.SIGINT, 130, ("stderr",)),
    (signal.SIGTERM, 143, ("stdout", "stderr")),
])
def test_interrupted_run_exits_128_plus_signal_when_its_streams_close(tmp_path, sig, code, close):
    """Issue 25.6: Ctrl-C, then the terminal (or the `| tee` reading stderr) goes away: the message
    about the interrupt met a closed pipe and the BrokenPipeError branch returned 0 - an interrupted
    run reported success while its folder stayed .partial."""
    proc = subprocess.Popen(_solve(tmp_path), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    buf, t0 = b"", time.monotonic()
    try:
        while b"stage 2/2" not in buf and time.monotonic() - t0 < 600:
            chunk = os.read(proc.stderr.fileno(), 4096)
            if not chunk:
                break
            buf += chunk
        proc.send_signal(sig)
        for name in close:
            getattr(proc, name).close()
        rc = proc.wait(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert b"stage 2/2" in buf, buf.decode(errors="replace")[-2000:]
    assert rc == code
    folders = _folders(tmp_path)
    assert len(folders) == 1 and folders[0].name.endswith(PARTIAL), folders


def test_solve_failures_are_named(tmp_path):
    """A finished but failed solve is saved under <id>-failed with its summary (exit 1); a crash
    (an option IPOPT rejects) leaves no final name at all."""
    rc, err, out = _signal_when(_solve(tmp_path / "a", "--set", "ipopt.max_iter=5", "--quiet"), None)
    assert rc == 1, err[-2000:]
    (folder,) = _folders(tmp_path / "a")
    assert folder.name.endswith("-dry-left-failed") and read_summary(folder)["status"] == "failed"
    rc, err, _ = _signal_when(_solve(tmp_path / "b", "--set", "ipopt.linear_solver=nosuch", "--quiet"), None)
    assert rc != 0
    assert all(p.name.endswith(PARTIAL) for p in _folders(tmp_path / "b"))


# ----------------------------------------------------------------------------- the swarm
SWARM_SCRIPT = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    sys.path.insert(0, sys.argv[3])   # this worktree's slipocp, not an installed one
    from slipocp import interrupt
    from slipocp.ocp.guess import data_guess
    from slipocp.ocp.problem import TrackingProblem
    from slipocp.swarm.pso import run_swarm
    from slipocp.tracking.prepare import prepare

    ckpt, resume = Path(sys.argv[1]), sys.argv[2] == "resume"
    over = ["swarm.particles=4", "swarm.nelder_mead_every=2", "swarm.nelder_mead_particles=1",
            "swarm.nelder_mead_evals=150", "swarm.checkpoint_every=1", "swarm.seed=11"]
    prep = prepare("subjects/subject2.yaml", over)
    tp = TrackingProblem(prep.plant, prep.window, prep.problem, prep.init, 10)
    g = data_guess(prep.plant, prep.window, tp.t_points, tp.t_nodes, prep.init, prep.problem.smoothing)

    def progress(st):
        print(f"swarm iter {st.iteration}", file=sys.stderr, flush=True)

    with interrupt.guard():
        try:
            sol = run_swarm(prep.plant, prep.window, prep.problem, prep.init, g.u, iterations=3, threads=2,
                            checkpoint_dir=ckpt, resume_from=ckpt if resume else None, progress=progress,
                            stop_when_acceptable=False)
        except BaseException as exc:
            code = interrupt.exit_code(exc)
            if code is None:
                raise
            sys.exit(code)
    print(json.dumps({"cost": sol.objective.hex(), "u": [x.hex() for x in sol.u.ravel()],
                      "evaluations": sol.evaluations, "history": [c.hex() for _, c in sol.history]}))
""")


@pytest.fixture(scope="module")
def swarm_script(tmp_path_factory):
    path = tmp_path_factory.mktemp("swarm") / "swarm_job.py"
    path.write_text(SWARM_SCRIPT)
    return path


@pytest.fixture(scope="module")
def uninterrupted(swarm_script, tmp_path_factory):
    ckpt = tmp_path_factory.mktemp("full")
    rc, err, out = _signal_when(["nice", sys.executable, str(swarm_script), str(ckpt), "fresh", str(ROOT)], None)
    assert rc == 0, err[-2000:]
    return json.loads(out)


@pytest.mark.parametrize("trigger, sig, code", [
    ("swarm iter 1\n", signal.SIGINT, 130),     # during iteration 2 (PSO batch / Nelder-Mead)
    pytest.param("swarm iter 2\n", signal.SIGTERM, 143, marks=pytest.mark.slow),    # during iteration 3
])
def test_swarm_interrupt_then_resume_is_bit_exact(swarm_script, uninterrupted, tmp_path, trigger, sig, code):
    rc, err, out = _signal_when(["nice", sys.executable, str(swarm_script), str(tmp_path), "fresh", str(ROOT)], trigger, sig)
    assert rc == code, err[-2000:]
    assert "Traceback" not in err and "SystemError" not in err and not out
    rc, err, out = _signal_when(["nice", sys.executable, str(swarm_script), str(tmp_path), "resume", str(ROOT)], None)
    assert rc == 0, err[-2000:]
    assert json.loads(out) == uninterrupted          # best cost, moments, evaluations, history: exact


def test_resume_missing_or_foreign_checkpoint_exits_2(tmp_path):
    from slipocp.swarm.checkpoint import SwarmState

    def compare_resume(path):
        return subprocess.run([sys.executable, "-m", "slipocp", "compare", "subjects/subject2.yaml", *SHORT,
                               "--resume", str(path), "--results", str(tmp_path / "out")],
                              capture_output=True, text=True, cwd=ROOT)

    proc = compare_resume(tmp_path / "nothing")
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "no swarm checkpoint" in proc.stderr and "Traceback" not in proc.stderr
    z = np.zeros((30, 140))
    SwarmState(3, z, z, z, np.zeros(30), z[0], 1.0, {}, {}, 0, 0.0, fingerprint="another run",
               describe={"seed": 99, "particles": 30}).save(tmp_path / "foreign")
    proc = compare_resume(tmp_path / "foreign")
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "another run" in proc.stderr and "seed 99 (now 1)" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()     # refused before any folder or work


# ----------------------------------------------------------------------------- slipocp compare (slow)
COMPARE = ["compare", "subjects/subject2.yaml", "--swarm-iterations", "4", *SHORT, "--set", "ipopt.max_iter=30",
           "--set", "swarm.particles=4", "--set", "swarm.nelder_mead_every=2", "--set", "swarm.nelder_mead_particles=1",
           "--set", "swarm.nelder_mead_evals=150", "--set", "swarm.checkpoint_every=1", "--set", "slip.mu_floor=0.9",
           "--set", "swarm.warm_start_iterations=1",
           "--force"]   # ipopt.max_iter=30 cannot converge: the test is about interrupts, not the verdict


@pytest.mark.slow
def test_compare_interrupt_resume_equals_uninterrupted(tmp_path):
    """The CLI path: SIGINT inside the comparison's swarm, --resume the .partial folder into a new
    folder; swarm cost and moments equal the uninterrupted comparison's, the warm start is kept."""
    py = [sys.executable, "-m", "slipocp"]
    rc, err, _ = _signal_when(py + COMPARE + ["--results", str(tmp_path / "full")], None)
    assert rc == 0, err[-2000:]
    (full,) = _folders(tmp_path / "full")
    rc, err, _ = _signal_when(py + COMPARE + ["--results", str(tmp_path / "cut")], "| 1/4 [", signal.SIGINT)   # the swarm bar (tqdm) after its first iteration
    assert rc == 130, err[-2000:]
    (cut,) = _folders(tmp_path / "cut")
    assert cut.name.endswith(PARTIAL) and not (cut / "summary.json").exists()
    rc, err, _ = _signal_when(py + COMPARE + ["--results", str(tmp_path / "cut"), "--resume", str(cut)], None)
    assert rc == 0, err[-2000:]
    resumed = [p for p in _folders(tmp_path / "cut") if p != cut]
    assert len(resumed) == 1 and not resumed[0].name.endswith(PARTIAL) and cut.exists()
    a, b = read_summary(full), read_summary(resumed[0])
    assert b["swarm"]["own_objective"] == a["swarm"]["own_objective"]
    assert b["swarm"]["eq3_cost_forward"] == a["swarm"]["eq3_cost_forward"]
    assert b["swarm"]["objective_evaluations"] == a["swarm"]["objective_evaluations"]
    with np.load(full / "swarm_solution.npz") as za, np.load(resumed[0] / "swarm_solution.npz") as zb:
        assert np.array_equal(za["u"], zb["u"])
    assert "warm_start" in a and "warm_start" in b
    assert b["warm_start"]["objective"] == a["warm_start"]["objective"]
