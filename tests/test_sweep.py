"""Passive slip trials (issue: slip sweep) on the real trial's dry solution (N = 89)."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from slipocp import analysis
from slipocp.config import SlipSweep
from slipocp.errors import InputError
from slipocp.results.load import load_run
from slipocp.slip.sweep import check_mu, mu_values
from slipocp.slip.trials import SlipStudy


def test_mu_values_default_sweep():
    mus = mu_values(SlipSweep())
    assert len(mus) == 96 and mus[0] == 1.0 and mus[-1] == pytest.approx(0.05)
    assert np.allclose(np.diff(mus), -0.01)


@pytest.mark.parametrize("bad", [0.0, -0.1, 2.5, float("nan")])
def test_bad_single_mu(bad):
    with pytest.raises(InputError):
        check_mu(bad)


def test_floor_above_start_is_rejected():
    with pytest.raises(Exception):
        SlipSweep(mu_start=0.3, mu_floor=0.5)


@pytest.mark.parametrize("args", [["--mu", "0"], ["--mu", "3"], ["--mu", "nan"], ["--mu-floor", "-1"],
                                  ["--mu-start", "0.2", "--mu-floor", "0.5"]])
def test_cli_bad_mu_exits_2(tmp_path, args, real_runs):
    run = real_runs(89)["run"]
    proc = subprocess.run([sys.executable, "-m", "slipocp", "sweep", str(run), "--quiet", *args],
                          capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def sweep(real_runs):
    from slipocp.slip.sweep import run

    folder, summary = run(real_runs(89)["run"], quiet=True)
    return folder, summary


@pytest.mark.slow
def test_mu1_reproduces_dry_collocation(sweep):
    """At mu = 1 the slip trial (exact contact) reproduces the dry collocation within 1 deg RMS."""
    _, s = sweep
    assert max(s["dry_replay_vs_collocation_rms_deg"].values()) < 1.0
    first = s["trials"][0]
    assert first["mu"] == 1.0 and first["knee_rmse_deg"] < 1e-6


@pytest.mark.slow
def test_deviation_grows_as_mu_falls(sweep):
    _, s = sweep
    assert s["spearman_mu_vs_knee_rmse"] <= -0.9
    assert not s["failed_trials"]


@pytest.mark.slow
def test_critical_mu_near_peak_rcof(sweep):
    """Critical mu beside the simulated peak RCOF: within 0.05 (the paper: 0.18 vs 0.19)."""
    _, s = sweep
    assert s["critical_mu"] is not None and s["peak_rcof_simulated"] is not None
    gap = s["critical_mu"] - s["peak_rcof_simulated"]
    print(f"critical mu {s['critical_mu']:.2f}, peak RCOF sim {s['peak_rcof_simulated']:.3f} "
          f"exp {s['peak_rcof_experimental']:.3f}, gap {gap:+.3f}")
    assert abs(gap) <= 0.05


@pytest.mark.slow
def test_knee_onset_reported_and_outputs_written(sweep):
    folder, s = sweep
    kf = s["knee_diverges_before_hip"]
    assert kf["trials"] > 0 and all("knee" in o and "hip" in o for o in kf["onsets_s"])
    for name in ("sweep.csv", "sweep.json", "table1.md", "table1.csv", "fig5_slip_family.png", "heel_slip.png"):
        assert (folder / name).exists(), name
    assert "skipped" in s["fig6"]
    # every trial's motion is saved and reads back as the simulated trajectory (degrees on disk, radians back)
    from slipocp.formats.sto import read_sto

    assert len(s["motions"]["mu"]) == 96
    kin = read_sto(folder / "motions" / "mu_0.05_kinematics.mot")
    grf = read_sto(folder / "motions" / "mu_0.05_grf.mot")
    knee_deg = kin.column(f"knee_angle_{s['leading_leg']}")
    assert kin.in_degrees and len(kin.time) == len(grf.time) > 100
    assert knee_deg.max() <= 5.0 + 1e-6   # the knee stop holds in the saved motion too (issue 12)
    assert np.all(np.asarray(grf.column("1_ground_force_vy" if s["leading_leg"] == "l" else "ground_force_vy")) >= 0)
    tab = s["table1"]
    assert tab["n_above"] + tab["n_below"] == 96
    knee = tab["below"][f"knee_angle_{s['leading_leg']}"]
    assert knee["rmse_deg"] > s["criterion"]["critical_knee_rmse_deg"]


@pytest.mark.slow
def test_slip_realism_and_braking_rcof_reported(sweep):
    """Issue 12: per-trial realism flags in sweep.json/csv/Table 1; with the default passive joint
    moments the leading knee never hyperextends beyond +5 deg; critical mu beside the braking RCOF."""
    folder, s = sweep
    ok = [r for r in s["trials"] if r.get("success")]
    for key in ("knee_max_extension_deg", "min_total_vertical_grf_N", "leading_foot_lifted", "heel_travel",
                "hip_diff_end_deg", "knee_diff_end_deg"):
        assert all(key in r for r in ok), key
    assert "knee_max_extension_deg" in (folder / "sweep.csv").read_text().splitlines()[0]
    assert "Slip realism" in (folder / "table1.md").read_text()
    real = s["realism"]
    assert real["knee_max_extension_deg"] <= 5.0, real
    assert s["peak_rcof_experimental_braking"] is not None
    assert s["peak_rcof_experimental_braking"] < s["peak_rcof_experimental"]
    assert s["critical_minus_peak_rcof_exp_braking"] == pytest.approx(
        s["critical_mu"] - s["peak_rcof_experimental_braking"])
    # the slip onset (heel > 1 cm beyond dry) is at or above the critical mu: the heel slides before the knee's
    # RMSE reaches its threshold; above the onset no successful trial slides that far
    onset = s["slip_onset_mu"]
    assert onset is not None and onset >= s["critical_mu"]
    assert all(r["heel_slip_max_m"] <= s["slip_onset_threshold_m"] for r in ok if r["mu"] > onset + 1e-9)
    assert s["slip_onset_minus_peak_rcof_exp_braking"] == pytest.approx(onset - s["peak_rcof_experimental_braking"])


def test_slip_onset_mu_hand_cases():
    """analysis.slip_onset_mu: the largest mu sliding > threshold beyond dry; lifts and failures left out."""
    from slipocp.analysis import slip_onset_mu

    def r(mu, slip, lifted=False, success=True):
        return {"mu": mu, "heel_slip_max_m": slip, "leading_foot_lifted": lifted, "success": success}
    assert slip_onset_mu([r(0.3, 0.0), r(0.2, 0.005), r(0.15, 0.02), r(0.1, 0.2)]) == 0.15
    assert slip_onset_mu([r(0.3, 0.05, success=False), r(0.2, 0.05, lifted=True), r(0.1, 0.2)]) == 0.1
    assert slip_onset_mu([r(0.3, 0.0), r(0.2, 0.009)]) is None
    assert slip_onset_mu([r(0.2, 0.009)], threshold_m=0.005) == 0.2


@pytest.mark.slow
def test_tolerance_is_converged(real_runs):
    """Halving the integrator tolerance changes joint angles by < 0.05 deg (at mu = 1 and 0.1)."""
    subject, problem, sol, _ = load_run(real_runs(89)["run"])
    from slipocp.model.plant import Plant

    plant = Plant(subject, tuple(str(j) for j in sol["actuated"]))
    cfg = problem.slip
    half = cfg.model_copy(update={"rtol": cfg.rtol / 2, "atol": cfg.atol / 2})
    a = SlipStudy(plant, sol, subject.leading_leg, cfg, threads=1)
    b = SlipStudy(plant, sol, subject.leading_leg, half, threads=1)
    for mu in (1.0, 0.1):
        qa, qb = a.trial(mu).q, b.trial(mu).q
        assert math.degrees(np.abs(qa[2:] - qb[2:]).max()) < 0.05


def test_critical_mu_rule():
    mus = [1.0, 0.5, 0.2, 0.19, 0.18, 0.17]
    knee = [0.0, 0.5, 2.0, 4.0, 6.0, 9.0]
    assert analysis.critical_mu(mus, knee, 5.0) == 0.18
    assert analysis.critical_mu(mus, knee, 50.0) is None
