"""Passive joint moments (issue 12 item 1), braking-phase RCOF (item 4), slip realism (item 5).

Published values: Anderson (1999) eq. 4.4, Table G.2, in two independent transcriptions (see
slipocp/model/passive.py): (a) Falisse et al. 2019 (OpenSim gait2392 signs, as ours), (b) the Stanford
HPL scripts (knee written for flexion positive).  The rows below are typed from the sources, not
from slipocp.config, so a changed default fails here."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from slipocp import analysis
from slipocp.config import Passive, load_subject
from slipocp.model.passive import (
    double_exponential_np,
    exp_capped,
    passive_torques,
    ramp_c2,
)
from slipocp.model.planar import build_model

#: (k1, k2, k3, k4, theta1, theta2), M = k1 exp(k2 (q - theta2)) + k3 exp(k4 (q - theta1)), rad, N m
PUBLISHED = {
    "hip": (-2.44, 5.05, 1.51, -21.88, -0.47, 1.81),        # (b); (a) has theta1 = -0.6981
    "knee": (-6.09, 33.94, 11.03, -11.33, -2.40, 0.13),
    "ankle": (-2.03, 38.11, 0.18, -12.12, -0.74, 0.52),
    "lumbar": (-0.35, 30.72, 0.25, -20.36, -0.5235987755982988, 0.17),  # (a) trunk extension
}
COORD = {"hip": "hip_flexion_{s}", "knee": "knee_angle_{s}", "ankle": "ankle_angle_{s}", "lumbar": "lumbar_extension"}
#: angles [deg] inside the knee stop's free range and below the exponent cap
ANGLES = {"hip": (-35, -26, -10, 0, 20, 60, 100, 110), "knee": (-140, -120, -60, -20, 0, 1.5),
          "ankle": (-45, -40, -20, 0, 10, 28, 32), "lumbar": (-35, -30, -24, -10, 0, 8, 12)}


@pytest.fixture(scope="module")
def pm(root):
    return build_model(load_subject(root / "subjects" / "opensim_subject01.yaml"))


def _fun(pm, cfg: Passive):
    q = ca.SX.sym("q", pm.model.nq)
    v = ca.SX.sym("v", pm.model.nv)
    tau = passive_torques(pm, cfg, q, v)
    return ca.Function("tau", [q, v], [tau, ca.jacobian(tau, q), ca.jacobian(tau, v)])


def _at(pm, f, name: str, angle_rad: float, rate: float = 0.0):
    x, xd = np.zeros(pm.model.nq), np.zeros(pm.model.nv)
    i = pm.idx_q[name]
    x[i], xd[i] = angle_rad, rate
    tau, dq, dv = f(x, xd)
    return float(tau[i]), float(dq[i, i]), float(dv[i, i])


def test_defaults_are_the_published_values():
    cfg = Passive()
    assert cfg.model == "anderson1999"
    for key, row in PUBLISHED.items():
        assert getattr(cfg, key) == pytest.approx(row, abs=0, rel=0)
    assert cfg.joint_damping_Nms_per_rad == 0.1          # Falisse et al. 2019
    assert cfg.knee_stop_deg <= 2.0                       # the stop starts at 0-2 deg


@pytest.mark.parametrize("joint", list(PUBLISHED))
def test_reproduces_published_formula(pm, joint):
    """SX implementation = plain numpy eq. 4.4 with the Table G.2 row, to 1e-9, both sides."""
    f = _fun(pm, Passive())
    for side in (("l", "r") if "{s}" in COORD[joint] else ("",)):
        for deg in ANGLES[joint]:
            q = math.radians(deg)
            got = _at(pm, f, COORD[joint].format(s=side), q)[0]
            want = float(double_exponential_np(q, 0.0, PUBLISHED[joint]))
            assert got == pytest.approx(want, rel=1e-9, abs=1e-12), (joint, side, deg)


def test_table_values_at_the_onset_angles(pm):
    """What Table G.2 states directly: at q = theta2 the upper term is k1, at q = theta1 the lower
    term is k3 (the other term is negligible there)."""
    f = _fun(pm, Passive(knee_stop_stiffness_Nm_per_rad=0.0))
    for joint, (k1, k2, k3, k4, th1, th2) in PUBLISHED.items():
        name = COORD[joint].format(s="l")
        assert _at(pm, f, name, th2)[0] == pytest.approx(k1, rel=2e-3), joint
        assert _at(pm, f, name, th1)[0] == pytest.approx(k3, rel=2e-3), joint


def test_knee_matches_the_flexion_positive_transcription(pm):
    """(b) writes the knee for flexion a = -knee_angle as an OpenSim expression:
    m_flex(a) = 6.09 exp(-33.94 (a + 0.13)) - 11.03 exp(-11.33 (2.40 - a)).  Ours on knee_angle
    must be M(q) = -m_flex(-q): the sign mapping of the flexion-positive source."""
    f = _fun(pm, Passive(knee_stop_stiffness_Nm_per_rad=0.0))
    for a_deg in (-15, -10, -7.4, -3, 0, 20, 60, 120, 135, 140):
        a = math.radians(a_deg)
        m_flex = 6.09 * math.exp(-33.94 * (a + 0.13)) - 11.03 * math.exp(-11.33 * (2.40 - a))
        assert _at(pm, f, "knee_angle_r", -a)[0] == pytest.approx(-m_flex, rel=1e-9, abs=1e-12), a_deg
    # (b)'s hip expression, same convention as ours: -2.44 exp(5.05 (q - 1.81)) + 1.51 exp(-21.88 (q + 0.47))
    for q_deg in (-40, -30, -20, 0, 90, 110):
        q = math.radians(q_deg)
        m = -2.44 * math.exp(5.05 * (q - 1.81)) + 1.51 * math.exp(-21.88 * (q + 0.47))
        assert _at(pm, f, "hip_flexion_l", q)[0] == pytest.approx(m, rel=1e-9), q_deg


@pytest.mark.parametrize("name, angle_deg, sign", [
    ("knee_angle_l", 5.0, -1),      # hyperextension beyond the stop: flexing (negative on knee_angle)
    ("knee_angle_r", 12.0, -1),
    ("knee_angle_l", -145.0, +1),   # beyond full flexion: extending
    ("hip_flexion_l", -35.0, +1),   # hip hyperextension: flexing (+)
    ("hip_flexion_r", 115.0, -1),   # extreme flexion: extending
    ("ankle_angle_l", 35.0, -1),    # extreme dorsiflexion: plantarflexing
    ("ankle_angle_r", -55.0, +1),   # extreme plantarflexion: dorsiflexing
    ("lumbar_extension", 15.0, -1),  # lumbar hyperextension: flexing
    ("lumbar_extension", -35.0, +1),
])
def test_restoring_signs(pm, name, angle_deg, sign):
    tau = _at(pm, _fun(pm, Passive()), name, math.radians(angle_deg))[0]
    assert np.sign(tau) == sign and abs(tau) > 1.0, tau


def test_small_inside_the_gait_range(pm):
    """Within normal-gait angles the published moments are small (< 1 N m at these poses)."""
    f = _fun(pm, Passive())
    for name, deg in (("knee_angle_l", -20), ("knee_angle_l", 0.5), ("hip_flexion_l", 12), ("ankle_angle_l", -5),
                      ("lumbar_extension", -20)):
        assert abs(_at(pm, f, name, math.radians(deg))[0]) < 1.0


def test_numeric_inputs_agree_with_sx(pm):
    """passive_torques on plain numpy q, v (no SX) = the SX function, full vector, random states."""
    cfg = Passive()
    f = _fun(pm, cfg)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(-0.8, 0.8, pm.model.nq)
        v = rng.uniform(-5, 5, pm.model.nv)
        num = np.asarray(ca.DM(passive_torques(pm, cfg, q, v))).ravel()
        np.testing.assert_allclose(num, np.asarray(f(q, v)[0]).ravel(), rtol=1e-12, atol=1e-12)


def test_knee_stop_is_c1_and_stiff(pm):
    """Torque and stiffness are continuous at the stop onset and at the end of its transition;
    the stop is zero below its onset and reaches the stated stiffness beyond."""
    cfg = Passive()
    off = Passive(knee_stop_stiffness_Nm_per_rad=0.0, knee_stop_damping_Nms_per_rad=0.0)
    f, g = _fun(pm, cfg), _fun(pm, off)
    q0, d = math.radians(cfg.knee_stop_deg), math.radians(cfg.knee_stop_transition_deg)
    eps = 1e-9
    for edge in (q0, q0 + d):
        lo, hi = _at(pm, f, "knee_angle_l", edge - eps), _at(pm, f, "knee_angle_l", edge + eps)
        assert hi[0] == pytest.approx(lo[0], abs=1e-4)
        assert hi[1] == pytest.approx(lo[1], abs=1e-2, rel=1e-5)
    assert _at(pm, f, "knee_angle_l", q0 - 1e-3)[0] == pytest.approx(_at(pm, g, "knee_angle_l", q0 - 1e-3)[0], abs=1e-12)
    k_beyond = _at(pm, f, "knee_angle_l", q0 + 2 * d)[1] - _at(pm, g, "knee_angle_l", q0 + 2 * d)[1]
    assert k_beyond == pytest.approx(-cfg.knee_stop_stiffness_Nm_per_rad, rel=1e-9)
    # the C^2 ramp itself: value d/2 and slope 1 at x = d
    x = ca.SX.sym("x")
    r = ca.Function("r", [x], [ramp_c2(x, d), ca.jacobian(ramp_c2(x, d), x), ca.hessian(ramp_c2(x, d), x)[0]])
    a, b = r(d - 1e-10), r(d + 1e-10)
    assert float(a[0]) == pytest.approx(d / 2, rel=1e-6) and float(a[1]) == pytest.approx(1, abs=1e-6)
    assert float(a[2]) == pytest.approx(float(b[2]), abs=1e-3)


def test_exponent_guard_is_c2_and_finite():
    z = ca.SX.sym("z")
    e = exp_capped(z, 10.0)
    f = ca.Function("e", [z], [e, ca.jacobian(e, z), ca.hessian(e, z)[0]])
    lo, hi = f(10 - 1e-9), f(10 + 1e-9)
    for a, b in zip(lo, hi):
        assert float(a) == pytest.approx(float(b), rel=1e-6)
    assert float(f(5.0)[0]) == pytest.approx(math.exp(5.0), rel=1e-12)
    big = [float(x) for x in f(1e4)]
    assert all(np.isfinite(big))


def test_bounded_at_extreme_angles(pm):
    """No overflow (torque, Jacobian, Hessian finite) far outside the range, e.g. a knee at +170 deg."""
    cfg = Passive()
    q = ca.SX.sym("q", pm.model.nq)
    v = ca.SX.sym("v", pm.model.nv)
    tau = passive_torques(pm, cfg, q, v)
    h = ca.Function("h", [q, v], [tau, ca.hessian(ca.sum1(tau), q)[0]])
    x = np.full(pm.model.nq, 3.0)
    out = [np.asarray(o) for o in h(x, np.full(pm.model.nv, 50.0))]
    assert all(np.all(np.isfinite(o)) for o in out)
    out = [np.asarray(o) for o in h(-x, -np.full(pm.model.nv, 50.0))]
    assert all(np.all(np.isfinite(o)) for o in out)


def test_damping_is_dissipative(pm):
    """The velocity-dependent part never does positive work: (tau(q, v) - tau(q, 0)) . v <= 0,
    inside the range and inside the knee stop."""
    cfg = Passive()
    f = _fun(pm, cfg)
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = rng.uniform(-0.5, 0.5, pm.model.nq)
        q[pm.idx_q["knee_angle_l"]] = rng.uniform(-0.3, 0.2)
        v = rng.uniform(-10, 10, pm.model.nv)
        p = float((np.asarray(f(q, v)[0]) - np.asarray(f(q, 0 * v)[0])).ravel() @ v)
        assert p <= 1e-12
    assert _at(pm, f, "knee_angle_l", math.radians(cfg.knee_stop_deg) + 0.05, 1.0)[2] < -cfg.knee_stop_damping_Nms_per_rad + 1e-9


def test_previous_model_is_unchanged(pm):
    """model: range_limit = the old soft knee limit only: zero inside (-120, 10) deg, 1000 N m/rad beyond."""
    f = _fun(pm, Passive(model="range_limit"))
    assert _at(pm, f, "knee_angle_l", math.radians(9.0))[0] == 0.0
    assert _at(pm, f, "hip_flexion_l", math.radians(-60))[0] == 0.0
    x = math.radians(15.0) - math.radians(10.0)
    assert _at(pm, f, "knee_angle_l", math.radians(15.0))[0] == pytest.approx(-1000 * (x - math.radians(2) / 2))


def test_plant_applies_the_same_passive_moments(root, pm):
    """Dry solve and slip trials share Plant.applied_expr: with u = 0 it is passive_torques."""
    from slipocp.model.plant import Plant

    subject = load_subject(root / "subjects" / "opensim_subject01.yaml")
    plant = Plant(subject, pm=pm)
    q, v, u = ca.SX.sym("q", plant.nq), ca.SX.sym("v", plant.nv), ca.SX.sym("u", plant.nu)
    a = ca.Function("a", [q, v, u], [plant.applied_expr(q, v, u)])
    f = _fun(pm, subject.passive)
    x = np.zeros(plant.nq)
    x[pm.idx_q["knee_angle_l"]] = math.radians(6)
    x[pm.idx_q["hip_flexion_r"]] = math.radians(-30)
    xd = np.ones(plant.nv)
    np.testing.assert_allclose(np.asarray(a(x, xd, np.zeros(plant.nu))), np.asarray(f(x, xd)[0]), rtol=1e-12)
    assert subject.passive.model == "anderson1999"


# ----------------------------------------------------------------------------- braking-phase RCOF
def _synthetic_grf():
    """Analytic GRF: a contact-onset transient (anterior shear 13 N over a 60 N normal force,
    RCOF 0.217, 0-20 ms), then a 700 N stance with braking RCOF r(t) = 0.15 - 20 (t - 0.1)^2."""
    t = np.linspace(0, 0.19, 191)
    fy = np.where(t < 0.02, 60.0, 700.0)
    fx = np.where(t < 0.02, 13.0, -fy * (0.15 - 20 * (t - 0.1) ** 2))
    return t, fx, fy


def test_braking_peak_rcof_on_analytic_grf():
    t, fx, fy = _synthetic_grf()
    onset, t_on = analysis.peak_rcof(t, fx, fy, 50.0)
    assert onset == pytest.approx(13 / 60) and t_on < 0.02
    peak, t_peak = analysis.braking_peak_rcof(t, fx, fy, 0.10 * 712.0)
    assert peak == pytest.approx(0.15, abs=1e-12) and t_peak == pytest.approx(0.1, abs=1e-12)
    # the normal-force rule alone excludes the transient even if its shear were posterior
    peak2, _ = analysis.braking_peak_rcof(t, -np.abs(fx), fy, 71.2)
    assert peak2 == pytest.approx(0.15, abs=1e-12)
    # anterior shear everywhere: no braking phase
    assert all(math.isnan(x) for x in analysis.braking_peak_rcof(t, np.abs(fx), fy, 71.2))


def test_braking_threshold_is_a_trial_setting():
    from slipocp.config import Trial

    assert Trial.model_fields["rcof_braking_threshold_fraction_bw"].default == 0.10


# ----------------------------------------------------------------------------- slip realism
def test_slip_realism_flags_lift_and_hyperextension(pm):
    t = np.linspace(0, 0.19, 191)
    q = np.zeros((pm.model.nq, t.size))
    q[pm.idx_q["knee_angle_l"]] = np.radians(np.linspace(-20, 4, t.size))
    lead = 300 * np.sin(np.pi * t / 0.19) + 20
    lead[(t > 0.14) & (t < 0.16)] = 3.0                   # the leading foot unloads
    trail = np.where(t < 0.15, 400.0, 0.0)
    grf = np.vstack([np.zeros_like(t), lead, np.zeros_like(t), trail])
    m = analysis.slip_realism(t, q, grf, pm.idx_q, "l")
    assert m["leading_foot_lifted"] and m["heel_travel"] == "lift"
    assert m["leading_foot_lift_s"] == pytest.approx(0.141, abs=1e-9)
    assert m["min_total_vertical_grf_N"] == pytest.approx(3.0) and 0.15 <= m["min_total_vertical_grf_s"] < 0.16
    assert m["knee_max_extension_deg"] == pytest.approx(4.0)
    grf[1] = lead.clip(min=50)
    m = analysis.slip_realism(t, q, grf, pm.idx_q, "l")
    assert not m["leading_foot_lifted"] and m["heel_travel"] == "slip"


def test_subject_files_carry_the_published_values(root):
    for name in ("opensim_subject01", "subject1", "subject2"):
        text = (root / "subjects" / f"{name}.yaml").read_text()
        assert "Anderson (1999" in text and "Table G.2" in text, name
        cfg = load_subject(root / "subjects" / f"{name}.yaml").passive
        assert cfg.model == "anderson1999"
        for key, row in PUBLISHED.items():
            assert getattr(cfg, key) == pytest.approx(row, rel=0, abs=0), (name, key)


def test_real_trial_braking_peak_is_not_the_onset_transient(root, shared_data):
    """On the real left window the onset peak (50 N rule) is a contact transient with anterior shear;
    the braking-phase peak (posterior shear, normal > 10 % BW) comes later and is lower."""
    from slipocp.data import extract_window, load_trial
    from slipocp.model.planar import foot_x_function

    subject = load_subject(root / "subjects" / "opensim_subject01.yaml")
    pm = build_model(subject)
    fx = foot_x_function(pm)
    w = extract_window(load_trial(subject, fx), subject, fx)
    onset, t_on = w.peak_rcof("l", 50.0)
    t = np.linspace(0, w.window_s, 191)
    g = w.grf_at("l", t)
    assert g.fx[np.argmin(np.abs(t - t_on))] > 0          # onset peak: anterior shear
    bw = pm.total_mass * 9.80665
    peak, t_peak = analysis.braking_peak_rcof(t, g.fx, g.fy, 0.10 * bw)
    assert peak < onset and t_peak > t_on + 0.02
    assert g.fx[np.argmin(np.abs(t - t_peak))] < 0 and g.fy[np.argmin(np.abs(t - t_peak))] > 0.10 * bw
    print(f"onset {onset:.3f} at {t_on * 1e3:.0f} ms, braking {peak:.3f} at {t_peak * 1e3:.0f} ms")


def test_leading_normal_minimum_skips_the_loading_ramp(pm):
    """The minimum leading normal force 'after contact' is taken after the loading ramp's first peak,
    not at the ramp's first sample above the contact level."""
    t = np.linspace(0, 0.19, 191)
    q = np.zeros((pm.model.nq, t.size))
    lead = np.interp(t, [0, 0.03, 0.10, 0.14, 0.19], [0, 600, 600, 120, 700])
    grf = np.vstack([np.zeros_like(t), lead, np.zeros_like(t), np.full_like(t, 100.0)])
    m = analysis.slip_realism(t, q, grf, pm.idx_q, "l")
    assert m["leading_normal_min_after_contact_N"] == pytest.approx(120.0) and not m["leading_foot_lifted"]
