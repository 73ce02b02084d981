"""Centre of pressure (goal and error metric) and the solved moments against inverse dynamics
(issue 12 items 2 and 3).  Fast unless marked slow (the slow ones need the real trial)."""
from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from slipocp import analysis
from slipocp.errors import InputError
from slipocp.formats.kinematics import read_inverse_dynamics
from slipocp.formats.sto import write_sto
from slipocp.ocp import goals as G

BW = 712.0


def _cop_goal(weight=1.5, scale=0.01):
    return G.TrackCoP("cop", ("cop_l", "cop_r"), np.array([weight, 2 * weight]), np.full(2, scale), body_weight_N=BW)


def test_cop_goal_symbolic_equals_numeric():
    """One definition, two evaluations: the SX integrand on one point = the numpy one on samples (1e-12)."""
    goal = _cop_goal()
    rng = np.random.default_rng(3)
    n = 25
    q = rng.normal(size=(12, n))
    grf = np.vstack([rng.normal(0, 50, n), rng.uniform(0, 900, n), rng.normal(0, 50, n), rng.uniform(0, 900, n)])
    cop = rng.normal(0.5, 0.1, (2, n))
    targets = G.cop_targets(rng.normal(0.5, 0.1, (2, n)), rng.uniform(0, 300, (2, n)), 0.1 * BW)
    assert 0 < targets[2:].sum() < 2 * n          # both gated and ungated points are exercised
    qs, gs, cs, ts = ca.SX.sym("q", 12), ca.SX.sym("g", 4), ca.SX.sym("c", 2), ca.SX.sym("t", 4)
    f = ca.Function("f", [qs, gs, cs, ts], [goal.integrand(qs, gs, ts, cs)])
    sym = np.array([float(f(q[:, i], grf[:, i], cop[:, i], targets[:, i])) for i in range(n)])
    num = goal.integrand(q, grf, targets, cop)
    np.testing.assert_allclose(sym, num, rtol=1e-12, atol=1e-12)
    # and it is the documented formula: sum_k w_k g_k ((F_k / BW)(x_k - x_exp_k) / s)^2
    manual = sum(goal.weights[k] * targets[2 + k] * ((grf[2 * k + 1] / BW) * (cop[k] - targets[k]) / 0.01) ** 2
                 for k in range(2))
    np.testing.assert_allclose(num, manual, rtol=1e-12)
    parts = goal.per_channel(q, grf, targets, cop)
    np.testing.assert_allclose(parts["cop_l"] + parts["cop_r"], num, rtol=1e-12)


def test_cop_goal_gated_off_below_threshold():
    """Where the plate's normal force is below the threshold the goal is exactly zero, whatever the
    model does; above it a 5 cm offset at 1 BW costs w (5 / 1)^2 with a 1 cm scale."""
    goal = _cop_goal(weight=1.0)
    thr = 0.1 * BW
    normal_exp = np.array([[0.5 * thr, thr, 1.01 * thr, 3 * thr], [np.nan, 0.0, 2 * thr, 2 * thr]])
    cop_exp = np.array([[np.nan, 0.2, 0.3, 0.3], [np.nan, np.nan, 1.0, 1.0]])
    t = G.cop_targets(cop_exp, normal_exp, thr)
    np.testing.assert_array_equal(t[2:], [[0, 0, 1, 1], [0, 0, 1, 1]])
    assert np.all(np.isfinite(t))
    grf = np.array([[0.0] * 4, [BW] * 4, [0.0] * 4, [0.0] * 4])        # left foot at 1 BW, right unloaded
    cop = np.vstack([cop_exp[0] + 0.05, np.full(4, 7.0)])
    cop[0, :2] = 9.0                                                    # far off where gated: no cost
    val = goal.integrand(np.zeros((12, 4)), grf, t, cop)
    np.testing.assert_allclose(val, [0.0, 0.0, 25.0, 25.0], rtol=1e-12)


def test_cop_goal_is_smooth_at_zero_force():
    """The moment form has finite derivatives at F_y = 0 (a ratio form would not) and no pull there."""
    goal = _cop_goal()
    gs, cs, ts = ca.SX.sym("g", 4), ca.SX.sym("c", 2), ca.SX.sym("t", 4)
    J = ca.Function("J", [gs, cs, ts], [ca.gradient(goal.integrand(ca.SX.sym("q", 12), gs, ts, cs), cs)])
    grad = np.asarray(J([0, 0, 0, 500], [0.4, 0.9], [0.3, 0.8, 1, 1])).ravel()
    assert grad[0] == 0.0 and np.isfinite(grad).all() and grad[1] > 0


def test_cop_errors_analytic():
    """RMS / max / mean of a known offset, counted only where the plate is above the threshold."""
    thr = 71.2
    normal = np.array([[10.0, 100, 200, 300, 400], [500, 500, 50, 0, 0]])
    exp = np.array([[np.nan, 0.10, 0.12, 0.14, 0.16], [1.0, 1.01, 1.02, np.nan, np.nan]])
    sim = exp + np.array([[0.5, 0.03, -0.04, 0.03, 0.04], [0.01, 0.01, 0.3, 0.0, 0.0]])
    sim[0, 0] = 0.9
    sim[1, 3:] = 2.0
    e = analysis.cop_errors(sim, exp, normal, thr)
    assert e["l"]["samples"] == 4 and e["r"]["samples"] == 2
    assert e["l"]["rmse_m"] == pytest.approx(np.sqrt((0.03 ** 2 * 2 + 0.04 ** 2 * 2) / 4))
    assert e["l"]["max_abs_m"] == pytest.approx(0.04)
    assert e["l"]["mean_m"] == pytest.approx(0.015)
    assert e["r"]["rmse_m"] == pytest.approx(0.01) and e["r"]["max_abs_m"] == pytest.approx(0.01)
    none = analysis.cop_errors(sim, exp, np.zeros_like(normal), thr)
    assert none["l"] == {"rmse_m": None, "max_abs_m": None, "mean_m": None, "samples": 0}


def _moment_set(t):
    return {"hip_flexion_l": -40 * np.sin(np.pi * t / 0.19), "knee_angle_l": 30 * np.sin(2 * np.pi * t / 0.19),
            "ankle_angle_l": 10 + 5 * t, "hip_flexion_r": 15 + 0 * t, "knee_angle_r": -50 * t,
            "ankle_angle_r": -100 - 10 * t, "lumbar_extension": 30 + t}


def test_moments_vs_id_known_answers():
    t = np.linspace(0, 0.19, 20)
    m = _moment_set(t)
    same = analysis.moments_vs_id(t, m, m, "l")
    assert set(same["joints"]) == {r for r, _ in analysis.ID_JOINTS} and not same["skipped"]
    for j in same["joints"].values():
        assert j["rmse_Nm"] == 0.0 and j["peak_sim_Nm"] == j["peak_id_Nm"]
    assert same["joints"]["leading_knee"]["r"] == pytest.approx(1.0)
    shifted = {k: v + 7.0 for k, v in m.items()}
    d = analysis.moments_vs_id(t, shifted, m, "l")
    assert d["joints"]["leading_hip"]["rmse_Nm"] == pytest.approx(7.0)
    assert d["joints"]["leading_hip"]["r"] == pytest.approx(1.0)           # same shape
    hip = m["hip_flexion_l"]
    assert d["joints"]["leading_hip"]["peak_id_Nm"] == pytest.approx(hip.min())          # extensor peak
    assert d["joints"]["leading_hip"]["peak_sim_Nm"] == pytest.approx(hip.min() + 7.0)
    # roles follow the leading leg: with the right leg leading, the left hip is the trailing hip
    r = analysis.moments_vs_id(t, shifted, {k: v for k, v in m.items() if k != "hip_flexion_l"}, "r")
    assert r["joints"]["leading_hip"]["coordinate"] == "hip_flexion_r"
    assert "trailing_hip" in r["skipped"] and "trailing_hip" not in r["joints"]


def _write_id(path: Path, columns: dict, t):
    write_sto(path, t, {f"{k}_moment": v for k, v in columns.items()}, name="Inverse Dynamics Generalized Forces",
              in_degrees=False)


def test_read_inverse_dynamics_missing_column_is_skipped(tmp_path):
    t = np.linspace(0.0, 2.5, 151)
    cols = {k: v for k, v in _moment_set(t).items() if k != "lumbar_extension"}
    path = tmp_path / "id.sto"
    _write_id(path, cols, t)
    time, moments, missing = read_inverse_dynamics(path, list(_moment_set(t)), window=(1.2, 1.4))
    np.testing.assert_allclose(time, t)
    assert set(moments) == set(cols) and list(missing) == ["lumbar_extension"]
    np.testing.assert_allclose(moments["knee_angle_l"], cols["knee_angle_l"], rtol=1e-6, atol=1e-6)
    skipped = {"lumbar": missing["lumbar_extension"]}
    res = analysis.moments_vs_id(t, _moment_set(t), moments, "l", skipped)
    assert "lumbar" not in res["joints"] and "lumbar_extension_moment" in res["skipped"]["lumbar"]


def test_read_inverse_dynamics_bad_file(tmp_path):
    bad = tmp_path / "bad.sto"
    bad.write_text("not a table\n1 2 3\n")
    with pytest.raises(InputError) as exc:
        read_inverse_dynamics(bad, ["hip_flexion_l"])
    msg = str(exc.value)
    assert "bad.sto" in msg and "trial.id_file" in msg and "\n" not in msg
    t = np.linspace(0.0, 1.0, 11)
    short = tmp_path / "short.sto"
    _write_id(short, {"hip_flexion_l": t}, t)
    with pytest.raises(InputError, match="not the window"):
        read_inverse_dynamics(short, ["hip_flexion_l"], window=(1.2, 1.4))


def test_real_id_file_configured(shared_data, root):
    from slipocp.config import load_subject

    s = load_subject(root / "subjects" / "opensim_subject01.yaml")
    assert s.trial.id_file is not None and s.trial.id_file.name == "subject01_walk_ID.sto" and s.trial.id_file.exists()
    _, moments, missing = read_inverse_dynamics(s.trial.id_file, ["hip_flexion_l", "knee_angle_l", "mtp_angle_l"])
    assert set(moments) == {"hip_flexion_l", "knee_angle_l"} and "mtp_angle_l" in missing


# ------------------------------------------------------------------------------------ shoe fit
def test_loaded_cop_hand_cases():
    """Flat, equal elements: the CoP is their mean x; a raised element carries nothing until the
    lowered foot reaches it; compressing elements carry more (damping), pulling the CoP to them."""
    from slipocp.config import ContactParams
    from slipocp.ocp.shoefit import loaded_cop

    p = ContactParams(a1=1.5e6)
    x = np.array([0.0, 0.1, 0.2, 0.3])
    flat = np.zeros(4)
    assert loaded_cop(x, flat, np.ones(4), p, 600.0) == pytest.approx(0.15, abs=1e-12)
    assert loaded_cop(x, flat, np.array([3.0, 1, 1, 1]), p, 600.0) == pytest.approx(0.6 / 6, abs=1e-12)
    raised = np.array([0.0, 0.0, 0.5, 0.5])                     # 0.5 m up: never reached at 600 N
    assert loaded_cop(x, raised, np.ones(4), p, 600.0) == pytest.approx(0.05, abs=1e-12)
    ydot = np.array([0.0, 0.0, 0.0, -0.5])                     # the front element is compressing
    assert loaded_cop(x, flat, np.ones(4), p, 600.0, ydot) > 0.155


def test_fit_shoe_recovers_the_synthetic_subjects_shoe(root):
    """Known answer: subject 2's trial was generated by the model with its own shoe
    (heel_in_calcn_m x = -0.03), so the fit must find that placement back (within one 2.5 mm step)
    and the error must grow on both sides of it."""
    from slipocp.ocp.shoefit import fit_shoe_offset
    from slipocp.tracking.prepare import prepare

    prep = prepare(root / "subjects" / "subject2.yaml")
    shifts = (-0.015, -0.0075, -0.0025, 0.0, 0.0025, 0.0075, 0.015)
    res = fit_shoe_offset(prep.plant, prep.window, 0.1 * prep.plant.total_weight(), shifts)
    assert abs(res["best"]["shift_m"]) <= 0.0025 and not res["at_grid_edge"]
    obj = {r["shift_m"]: r["objective_rmse_m"] for r in res["curve"]}
    assert obj[-0.015] > obj[0.0] + 0.002 and obj[0.015] > obj[0.0] + 0.002
    assert res["best"]["length_m"] == pytest.approx(prep.subject.shoe.length_m - res["best"]["shift_m"])


@pytest.mark.slow
def test_real_run_reports_cop_and_moments_vs_id(real_runs):
    """A real-trial run folder carries both new reports and their figures, with sane numbers."""
    r = real_runs(89)
    s = json.loads((r["run"] / "summary.json").read_text())
    lead = s["leading_leg"]
    assert s["cop_error"][lead]["samples"] >= 15 and 0 <= s["cop_error"][lead]["rmse_m"] < 0.1
    mid = s["moments_vs_id"]
    assert mid["id_file"].endswith("subject01_walk_ID.sto") and mid["samples"] == 20
    assert {"leading_hip", "leading_knee", "leading_ankle", "trailing_hip", "lumbar"} <= set(mid["joints"])
    assert all(0 <= j["rmse_Nm"] < 200 for j in mid["joints"].values())
    assert (r["run"] / "figures" / "cop.png").stat().st_size > 0
    assert (r["run"] / "figures" / "moments_vs_id.png").stat().st_size > 0


def test_initial_fit_holds_the_leading_foot(root):
    """initial_state.leading_foot_x_scale_m keeps the landing rear-foot at its IK x (within a few mm),
    pelvis_tx taking up the shift, while the fit still matches the measured normal forces."""
    import pinocchio as pin

    from slipocp.ocp.guess import data_state
    from slipocp.tracking.prepare import prepare

    fit = ('initial_state.fit=[pelvis_ty, pelvis_tilt, pelvis_tx, "mtp_angle_{trailing}", "speed:pelvis_tx", '
           '"speed:pelvis_ty", "speed:ankle_angle_{trailing}"]')
    prep = prepare(root / "subjects" / "subject2.yaml", [fit, "initial_state.leading_foot_x_scale_m=0.001"])
    pl, lead = prep.plant, prep.subject.leading_leg
    model, data = pl.pm.model, pl.pm.model.createData()
    jid, origin = pl.pm.joint_of[f"calcn_{lead}"], pl.pm.calcn_origin[lead]

    def foot_x(q):
        pin.forwardKinematics(model, data, q)
        return data.oMi[jid].act(np.asarray(origin, float))[0]

    q_ik = data_state(pl, prep.window, [0.0])[0][:, 0]
    assert abs(foot_x(prep.init.q) - foot_x(q_ik)) < 0.003
    assert "pelvis_tx" in prep.init.offsets
    np.testing.assert_allclose(prep.init.grf_sim[[1, 3]], prep.init.grf_exp[[1, 3]], atol=15.0)


def test_heel_shift_moves_one_heel_and_keeps_the_toe(root):
    """shoe.heel_shift_m {l: dx}: the left sole starts dx further along the rear-foot x axis and is
    dx longer (toe tip fixed, same element count); the right foot is untouched."""
    from slipocp.config import load_subject
    from slipocp.model.contact import foot_contacts
    from slipocp.model.planar import build_model

    s = load_subject(root / "subjects" / "subject2.yaml")
    pm = build_model(s)
    base = foot_contacts(pm, s.shoe, s.contact)
    shifted = foot_contacts(pm, s.shoe.model_copy(update={"heel_shift_m": {"l": -0.03}}), s.contact)
    assert shifted["l"].shoe_origin[0] == pytest.approx(base["l"].shoe_origin[0] - 0.03)
    assert shifted["l"].shoe_points[0].max() == pytest.approx(base["l"].shoe_points[0].max() + 0.03, abs=0.011)
    assert shifted["l"].n_elements == base["l"].n_elements
    np.testing.assert_array_equal(shifted["r"].local_points, base["r"].local_points)
    # toe-tip x in the rear-foot frame: origin + sole length, the same before and after
    toe = lambda f, L: f.shoe_origin[0] + L
    assert toe(shifted["l"], s.shoe.length_m + 0.03) == pytest.approx(toe(base["l"], s.shoe.length_m))


def test_initial_fit_sticks_the_landing_heel(root, shared_data):
    """Real trial, left window: the data's smoothed heel still slides forward at heel contact, so a
    fit of the data's leg speeds saturates friction and barely loads the landing foot (~3 of 22 N).
    With the leading hip/knee speeds and the sticking pre-fit (guess.fit_initial_state) all four GRF
    components match at t = 0 and, moved ballistically by 10 ms, the normal force is the measured one
    then (~53 N): the landing foot loads on time."""
    from slipocp.tracking.prepare import prepare

    base = ('pelvis_ty, pelvis_tilt, pelvis_tx, "mtp_angle_{trailing}", "speed:pelvis_tx", "speed:pelvis_ty", '
            '"speed:ankle_angle_{trailing}"')
    subject = root / "subjects" / "opensim_subject01.yaml"
    prep = prepare(subject, [f'initial_state.fit=[{base}, "speed:hip_flexion_{{leading}}", '
                             f'"speed:knee_angle_{{leading}}"]'])
    init, pl = prep.init, prep.plant
    assert prep.subject.leading_leg == "l"
    np.testing.assert_allclose(init.grf_sim, init.grf_exp, atol=2.0)        # shear_l, normal_l, shear_r, normal_r
    forces = pl.contact(prep.problem.smoothing).forces
    ballistic = np.asarray(forces(init.q + 0.01 * init.v, init.v, np.ones(2))[1]).ravel()
    measured = float(prep.window.grf_at("l", np.array([0.01])).fy[0])
    assert abs(ballistic[1] - measured) < 0.15 * measured
    assert init.offsets["speed:hip_flexion_l"] < -0.1                     # the thigh's swing is slowed

    sliding = prepare(subject, [f"initial_state.fit=[{base}]"]).init
    assert sliding.grf_sim[1] < 8.0 < init.grf_exp[1]                     # the trap the leading speeds avoid
    assert abs(sliding.grf_sim[0] + sliding.grf_sim[1]) < 0.5             # friction saturated: shear = -mu N


def test_initial_fit_never_worse_than_the_data_speeds(root, shared_data):
    """The 15-element, 4 cm layout (paper Fig. 8): a fit started at the data drifts to a leading hip
    speed at its bound that lifts the foot away; the answer is never costlier than the fit that keeps
    the data's leading-leg speeds (a point of the same problem), and here it is the sticking one."""
    from slipocp.tracking.prepare import prepare

    init = prepare(root / "subjects" / "opensim_subject01.yaml",
                   ["contact.elements_per_foot=15", "contact.spacing_m=0.04"]).init
    assert init.grf_sim[1] > 10.0                                         # the landing foot is loaded
    assert abs(init.grf_sim[0] - init.grf_exp[0]) < 2.0                   # and its heel sticks (shear as measured)
