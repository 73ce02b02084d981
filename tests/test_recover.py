"""Active slip recovery (slipocp/recovery/case.py, issue 16) on the real trial's coarse (15-element) dry run.

Physics asserted: above the critical mu the passive slip already meets the no-fall criterion
(dU = 0 is the least correction); just below it the passive slip breaks the criterion, and the
collocation finds a correction that an exact-contact forward run confirms.  Plus the pieces that
can be checked exactly: the effort's mass matrix and the config section's validation.
"""
from __future__ import annotations

import numpy as np
import pytest


def test_effort_mass_matrix_is_exact():
    """int u^2 dt of a piecewise-linear u equals u' M u (checked against fine quadrature)."""
    from slipocp.recovery.case import effort

    rng = np.random.default_rng(3)
    du = rng.normal(size=(2, 8)) * 50
    dt = 0.01
    t_nodes = dt * np.arange(8)
    t = np.linspace(0, t_nodes[-1], 20001)
    fine = sum(np.trapezoid(np.interp(t, t_nodes, row) ** 2, t) for row in du)
    assert effort(du, dt) == pytest.approx(fine, rel=1e-6)


def test_recovery_config_rejects_unknown_joint():
    from pydantic import ValidationError

    from slipocp.config import Recovery

    with pytest.raises(ValidationError, match="unknown corrected"):
        Recovery(joints=("hip_flexion_{leading}", "elbow_{leading}"))
    assert Recovery().joints == ("hip_flexion_{leading}", "knee_angle_{leading}")


@pytest.mark.parametrize("scheme", ["radau", "radau3"])
def test_warm_start_from_a_shorter_latency_is_the_same_trajectory_later(scheme):
    """shifted_warm: a shorter latency's solution, restricted to this cell's mesh points and dU nodes,
    is that solution at the same instants (both meshes start on the 5 ms grid); a latency off the
    grid gives None rather than a mismatched start."""
    from types import SimpleNamespace

    from slipocp.recovery.case import RecoveryCase
    from slipocp.recovery.ocp import cell_mesh, shifted_warm

    case = SimpleNamespace(t_nodes=0.01 * np.arange(31), dt=0.01, T=0.30, cfg=SimpleNamespace(mesh_step_s=0.005),
                           problem=SimpleNamespace(mesh=SimpleNamespace(scheme=scheme)), plant=SimpleNamespace(nq=3))
    case.latency_index = lambda L: RecoveryCase.latency_index(case, L)
    f = lambda t: np.vstack([np.sin(7 * t), t ** 2, np.cos(3 * t)])   # noqa: E731 - 3 "coordinates"
    m = cell_mesh(case, 5)
    t_old, di_old = m.t_points, m.dyn_idx
    nodes_old = case.t_nodes[6:]
    sol = {"q": f(t_old), "v": 2 * f(t_old), "a": f(t_old[di_old]), "du": f(nodes_old)[:2]}
    warm = shifted_warm(case, sol, 0.05, 12)
    m = cell_mesh(case, 12)
    t_new, di_new = m.t_points, m.dyn_idx
    assert np.allclose(warm["q"], f(t_new)) and np.allclose(warm["v"], 2 * f(t_new))
    assert np.allclose(warm["a"], f(t_new[di_new])) and np.allclose(warm["du"], f(case.t_nodes[13:])[:2])
    assert warm["q"].shape == (3, len(t_new)) and warm["du"].shape == (2, 30 - 12)
    case.cfg.mesh_step_s = 0.004   # 250 / 4 and 180 / 4 ms round to different interval lengths: no shared points
    m = cell_mesh(case, 5)
    t_old, di_old = m.t_points, m.dyn_idx
    sol = {"q": f(t_old), "v": f(t_old), "a": f(t_old[di_old]), "du": f(nodes_old)[:2]}
    assert shifted_warm(case, sol, 0.05, 12) is None


@pytest.fixture(scope="module")
def coarse(real_runs):
    """The 15-element dry run, its critical mu (passive sweep) and a recovery problem on a coarse mesh."""
    from slipocp.slip.sweep import load_run, run

    dry = real_runs(15)["run"]
    _, summary = run(dry, quiet=True)
    _, problem, _, _ = load_run(dry)
    # the command's own defaults (issue 25.7): 150 iterations left the cell just below the critical mu
    # 'undecided' (IPOPT at its limit, constraint violation 7e-2); 400 + one limit correction answers it
    assert problem.recovery.max_iter >= 400 and problem.recovery.retries >= 1
    return dry, summary["critical_mu"], problem


@pytest.mark.slow
def test_no_correction_needed_above_critical_mu(coarse):
    from slipocp.recovery.case import recovery_cell

    dry, crit, problem = coarse
    cell = recovery_cell(dry, round(crit + 0.05, 2), 0.05, problem)
    assert cell["status"] == "recovered" and cell["method"] == "passive"
    assert cell["effort_N2m2s"] == 0.0 and cell["forward"]["met"]
    assert cell["forward"]["slip_max_m"] < problem.recovery.slip_max_m


@pytest.mark.slow
def test_correction_found_and_forward_verified_below_critical_mu(coarse):
    from slipocp.recovery.case import get_case, recovery_cell

    dry, crit, problem = coarse
    mu = round(crit - 0.01, 2)
    cell = recovery_cell(dry, mu, 0.05, problem)
    assert not cell["passive"]["met"], "the passive slip just below the critical mu should break the criterion"
    assert cell["status"] == "recovered", cell["detail"]
    assert cell["method"] == "ocp" and cell["effort_N2m2s"] > 0
    # the verdict is the exact-contact forward run: rerun it independently from the returned moments
    case = get_case(dry, problem)
    fwd = case.forward(mu, np.asarray(cell["du_nodes"]))
    verdict = case.judge(fwd)
    assert verdict["met"], verdict["violations"]
    du = np.asarray(cell["du_nodes"])
    assert np.all(du[:, case.t_nodes <= 0.05 + 1e-9] == 0), "no correction before the latency"


# ----------------------------------------------------------------------------- the cell cache (issue 25.1)
@pytest.fixture(scope="module")
def quick_run(root, tmp_path_factory):
    """A run folder of subject 2 without a solve: the data guess's moments from the fitted initial
    state (a 'dry run' the recovery replays; its cells at mu 0.9 pass passively - no NLP)."""
    from slipocp.config import resolved_config
    from slipocp.ocp.guess import data_guess
    from slipocp.ocp.problem import TrackingProblem
    from slipocp.results import RunFolder
    from slipocp.tracking.prepare import prepare

    prep = prepare(root / "subjects" / "subject2.yaml", ["contact.elements_per_foot=15", "contact.spacing_m=0.04"])
    tp = TrackingProblem(prep.plant, prep.window, prep.problem, prep.init, 10)
    g = data_guess(prep.plant, prep.window, tp.t_points, tp.t_nodes, prep.init, prep.problem.smoothing)
    t_nodes = np.linspace(0.0, prep.window.window_s, prep.problem.controls.nodes)
    t = np.asarray(tp.t_points)
    with RunFolder(prep.subject.name, "dry", tmp_path_factory.mktemp("quick")) as run:
        run.write_config(resolved_config(prep.subject, prep.problem))
        np.savez(run.path / "solution.npz", method="ipopt", actuated=np.array(prep.plant.actuated),
                 t_nodes=t_nodes, u=np.asarray(g.u), q0=prep.init.q, v0=prep.init.v, t=t,
                 q=np.repeat(prep.init.q[:, None], len(t), 1), v=np.zeros((prep.plant.nq, len(t))),
                 grf=np.zeros((4, len(t))))
        run.write_json("summary.json", {"kind": "dry_tracking", "status": "converged", "note": "test fixture"})
        run.finish("converged")
    return run.final


def _counted(monkeypatch):
    from slipocp.recovery import map as recovery_map

    calls = []
    real = recovery_map.recovery_cell
    monkeypatch.setattr(recovery_map, "recovery_cell", lambda *a, **k: calls.append(a[1:3]) or real(*a, **k))
    return calls


def _cells(summary):
    return {(c["mu"], c["latency_s"]): (c["status"], c["passive"]["slip_max_m"], c["passive"]["pelvis_drop_max_m"],
                                        c["passive"]["xcom_behind_end_m"]) for c in summary["cells"]}


def test_cache_never_serves_cells_of_changed_moments(quick_run, tmp_path, monkeypatch):
    """Fault injection: the run's moments change (u x 1.05) after a map; a rerun used to take every
    cell from the cache (the key covered the problem only) and wrote old verdicts with new slip
    values.  Now the key covers the run's content: the cells are computed again."""
    import shutil

    from slipocp.recovery.map import run_map

    run = tmp_path / quick_run.parent.name / quick_run.name
    shutil.copytree(quick_run, run)
    _, first = run_map(run, [0.9], [0.05], quiet=True)
    assert first["cells"][0]["method"] == "passive"
    calls = _counted(monkeypatch)
    _, same = run_map(run, [0.9], [0.05], quiet=True)
    assert calls == [] and _cells(same) == _cells(first)            # unchanged run: from the cache
    z = dict(np.load(run / "solution.npz"))
    np.savez(run / "solution.npz", **{**z, "u": z["u"] * 1.05})
    _, resumed = run_map(run, [0.9], [0.05], quiet=True)
    assert calls == [(0.9, 0.05)], "the changed run's cell is computed, not read"
    _, fresh = run_map(run, [0.9], [0.05], quiet=True, resume=False)
    assert _cells(resumed) == _cells(fresh) != _cells(first)


@pytest.mark.parametrize("damage", ["truncated", "empty", "a list", "binary", "another cell"])
def test_damaged_cached_cell_is_recomputed(quick_run, tmp_path, monkeypatch, damage):
    """Fault injection: a cell file cut short (a crash or a full disk while writing) was a
    JSONDecodeError traceback.  Cells are written atomically, and one that does not read back as
    this cell is computed again."""
    import json
    import shutil

    from slipocp.recovery.map import run_map

    run = tmp_path / quick_run.parent.name / quick_run.name
    shutil.copytree(quick_run, run)
    _, first = run_map(run, [0.9, 0.8], [0.05], quiet=True)
    (cell,) = [p for p in (run / ".recovery_cache").rglob("*.json") if "mu_0.90" in p.name]
    other = cell.with_name(cell.name.replace("mu_0.90", "mu_0.80"))
    text = cell.read_text()
    cell.write_bytes({"truncated": text[:len(text) // 2].encode(), "empty": b"", "a list": b"[1, 2]",
                      "binary": b"\xff\xfe\x00" * 30, "another cell": other.read_bytes()}[damage])
    calls = _counted(monkeypatch)
    _, again = run_map(run, [0.9, 0.8], [0.05], quiet=True)
    assert calls == [(0.9, 0.05)] and _cells(again) == _cells(first)
    assert json.loads(cell.read_text())["mu"] == 0.9                  # the cache holds the whole cell again
    assert not [p for p in cell.parent.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("args, words", [
    (["--latency", "nan"], ["--latency", "finite"]), (["--latency", "inf"], ["--latency"]),
    (["--latency", "-0.05"], ["--latency"]), (["--horizon", "nan"], ["--horizon"]),
    (["--horizon", "1e300"], ["--horizon", "<= 1"]), (["--refine-iterations", "-1"], ["--refine-iterations"]),
    (["--set", "recovery.max_iter=abc"], ["--set recovery.max_iter=abc", "valid integer"]),
])
def test_recover_flags_are_checked(quick_run, root, args, words):
    """Issue 25.5 / 25.8: --latency nan|inf were tracebacks, --refine-iterations -1 was accepted, a bad
    --set value was reported against the run's (fine) config.yaml."""
    import subprocess
    import sys

    base = {"--latency": ["--mu", "0.9"], "--horizon": ["--mu", "0.9", "--latency", "0.05"]}.get(args[0],
                                                                                           ["--mu", "0.9", "--latency", "0.05"])
    proc = subprocess.run([sys.executable, "-m", "slipocp", "recover", str(quick_run), *base, *args, "--quiet"],
                          capture_output=True, text=True, cwd=root)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert all(w in proc.stderr for w in words) and "config.yaml" not in proc.stderr, proc.stderr


def test_sweep_step_too_small_is_refused_through_the_cli(quick_run, root):
    """sweep --mu-step 1e-300 (1e300 trials) is refused by the trial cap of config.SlipSweep."""
    import subprocess
    import sys

    from slipocp.config.problem import MAX_SLIP_TRIALS

    proc = subprocess.run([sys.executable, "-m", "slipocp", "sweep", str(quick_run), "--mu-step", "1e-300", "--quiet"],
                          capture_output=True, text=True, cwd=root, timeout=120)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert f"at most {MAX_SLIP_TRIALS}" in proc.stderr
