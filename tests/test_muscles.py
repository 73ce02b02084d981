"""Muscles (issue 27): the .osim paths against OpenSim, the De Groote et al. (2016) curves against their
defining points and OpenSim's own implementation, the rigid and compliant tendons, the plant's forces."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from slipocp.checks.opensim import opensim_available, run_worker
from slipocp.config import Muscles, load_subject
from slipocp.errors import InputError
from slipocp.formats.osim_muscles import read_muscles, simm_spline
from slipocp.muscles import curves
from slipocp.muscles.dynamics import MuscleSet
from slipocp.muscles.geometry import for_model
from slipocp.muscles.plant import MusclePlant, non_muscle_passive

needs_opensim = pytest.mark.skipif(not opensim_available(), reason="opensim not installed (pip install 'slipocp[opensim]')")

#: the knee's x-translation SimmSpline of gait10dof18musc (before its 1.14724 scale) and OpenSim 4.6's own
#: SimmSpline::calcValue at AT, recorded from the worker (``simm_spline`` request) - test_simm_spline_live redoes it
KNEE_X = ([-2.0944, -1.74533, -1.39626, -1.0472, -0.698132, -0.349066, -0.174533, 0.197344, 0.337395, 0.490178,
           1.52146, 2.0944],
          [-0.0032, 0.00179, 0.00411, 0.0041, 0.00212, -0.001, -0.0031, -0.005227, -0.005435, -0.005574, -0.005435,
           -0.00525])
AT = [-3, -1.5, -0.3, 0, 0.1, 1, 2.5]
OPENSIM_AT = [-0.019922496143608196, 0.003675446602261016, -0.0015961244937151818, -0.004499856517536013,
              -0.004955539853074047, -0.005665277796453385, -0.0052554862030172]


def _f(x) -> np.ndarray:
    return np.asarray(ca.DM(x) if not isinstance(x, np.ndarray) else x, float).ravel()


# --------------------------------------------------------------------------------------------- splines
def test_simm_spline_is_opensims_not_a_natural_spline():
    f = simm_spline(*KNEE_X)
    np.testing.assert_allclose(f(AT), OPENSIM_AT, rtol=0, atol=1e-15)   # incl. linear extrapolation both ends
    np.testing.assert_allclose(f(KNEE_X[0]), KNEE_X[1], atol=1e-15)      # interpolates its knots
    from scipy.interpolate import CubicSpline
    natural = CubicSpline(*KNEE_X, bc_type="natural")(-1.5)
    assert abs(natural - OPENSIM_AT[1]) > 1e-5                          # a natural spline is another curve


@needs_opensim
def test_simm_spline_live():
    got = run_worker({"kind": "simm_spline", "x": KNEE_X[0], "y": KNEE_X[1], "at": AT})["values"]
    np.testing.assert_allclose(simm_spline(*KNEE_X)(AT), got, atol=1e-15)


# ---------------------------------------------------------------------------------------------- curves
def test_curves_pass_through_their_defining_points():
    assert float(curves.active_force_length(1.0)) == pytest.approx(1.0, abs=1e-12)
    # the active force-length peak is at l~ = 1 (within the fit's precision), with width ~0.5 each side
    x = np.linspace(0.5, 1.6, 2201)
    assert x[np.argmax(_f(curves.active_force_length(x)))] == pytest.approx(1.0, abs=0.03)
    assert float(curves.active_force_length(0.5)) < 0.1 and float(curves.active_force_length(1.8)) < 0.1
    assert float(curves.force_velocity(0.0)) == pytest.approx(1.0, abs=1e-12)
    assert float(curves.force_velocity(-1.0)) == pytest.approx(0.0, abs=1e-12)
    assert float(curves.force_velocity(1.0)) == pytest.approx(1.794, abs=1e-3)       # eccentric plateau (Moco's range)
    v = np.linspace(-1, 1, 41)
    assert np.all(np.diff(_f(curves.force_velocity(v))) > 0)                       # monotone
    np.testing.assert_allclose(_f(curves.force_velocity_inverse(curves.force_velocity(v))), v, atol=1e-12)
    assert float(curves.passive_force_length(0.2)) == pytest.approx(0.0, abs=1e-15)
    assert float(curves.passive_force_length(1.6)) == pytest.approx(1.0, abs=1e-12)  # e0 = 0.6: 1 at 60 % strain
    assert float(curves.tendon_force_length(1.0)) == pytest.approx(0.0, abs=1e-15)
    assert float(curves.tendon_force_length(1.049)) == pytest.approx(1.0, abs=1e-12)  # 4.9 % strain at F_max
    ft = np.linspace(0.01, 2, 20)
    np.testing.assert_allclose(_f(curves.tendon_force_length(curves.tendon_force_length_inverse(ft))), ft, atol=1e-12)
    assert curves.tendon_stiffness_factor() == pytest.approx(math.log(6) / 0.049)


def test_activation_dynamics_time_constants():
    # OpenSim 4.6 DeGrooteFregly2016Muscle's own derivative (smoothing 10), recorded: 92.3077 and -27.75 1/s
    assert float(curves.activation_rate(1.0, 0.1)) == pytest.approx(92.30769105034035, rel=1e-9)
    assert float(curves.activation_rate(0.0, 0.9)) == pytest.approx(-27.75000007131335, rel=1e-9)
    assert float(curves.activation_rate(0.4, 0.4)) == 0.0
    # full steps: rise with tau_a (0.5 + 1.5 a) from a = 0, fall with tau_d / (0.5 + 1.5 a) from a = 1
    assert float(curves.activation_rate(1.0, 0.0)) == pytest.approx(1 / (0.015 * 0.5), rel=1e-7)
    assert float(curves.activation_rate(0.0, 1.0)) == pytest.approx(-2.0 / 0.06, rel=1e-7)
    # De Groote's smoothing 0.1 blends the two constants: much slower activation than with 10
    assert float(curves.activation_rate(1.0, 0.1, smoothing=0.1)) < 0.6 * float(curves.activation_rate(1.0, 0.1))


@needs_opensim
def test_curves_equal_opensims_implementation():
    lt = np.linspace(0.3, 1.8, 16).tolist()
    vt = np.linspace(-1, 1, 11).tolist()
    fv = np.linspace(0.05, 1.75, 8).tolist()
    ltt = np.linspace(0.99, 1.06, 8).tolist()
    pairs = [[0.05, 1.0], [0.5, 0.9], [0.9, 0.01], [0.3, 0.3], [0.2, 0.05], [0.01, 0.6]]
    ref = run_worker({"kind": "degroote_curves", "fiber_length": lt, "fiber_velocity": vt, "force_velocity": fv,
                      "tendon_length": ltt, "smoothing": curves.ACTIVATION_SMOOTHING, "activation_excitation": pairs})
    np.testing.assert_allclose(_f(curves.active_force_length(np.array(lt))), ref["active_force_length"], atol=1e-12)
    np.testing.assert_allclose(_f(curves.passive_force_length(np.array(lt))), ref["passive_force_length"], atol=1e-12)
    np.testing.assert_allclose(_f(curves.force_velocity(np.array(vt))), ref["force_velocity"], atol=1e-12)
    np.testing.assert_allclose(_f(curves.force_velocity_inverse(np.array(fv))), ref["force_velocity_inverse"], atol=1e-12)
    np.testing.assert_allclose(_f(curves.tendon_force_length(np.array(ltt))), ref["tendon_force_length"], atol=1e-12)
    ours = [float(curves.activation_rate(e, a)) for a, e in pairs]
    np.testing.assert_allclose(ours, ref["activation_rate"], rtol=1e-9)
    d = ref["defaults"]   # our constants are Moco's defaults
    assert (d["activation_time_constant"], d["deactivation_time_constant"]) == (curves.TAU_ACTIVATION_S,
                                                                                 curves.TAU_DEACTIVATION_S)
    assert d["passive_fiber_strain_at_one_norm_force"] == curves.PASSIVE_STRAIN
    assert d["tendon_strain_at_one_norm_force"] == curves.TENDON_STRAIN
    assert d["min_norm_fiber_length"] == curves.MIN_FIBER_LENGTH


# ------------------------------------------------------------------------------------------- the .osim
@pytest.fixture(scope="module")
def subject(shared_data, root):
    return load_subject(root / "subjects" / "opensim_subject01.yaml")


@pytest.fixture(scope="module")
def plant(subject):
    return MusclePlant(subject, Muscles())


def test_reads_the_18_muscles_and_their_parameters(subject):
    joints, muscles = read_muscles(subject.model.osim_file)
    assert len(muscles) == 18 and {m.kind for m in muscles} == {"Millard2012EquilibriumMuscle"}
    ham = muscles[0]
    assert ham.name == "hamstrings_r"
    assert (ham.max_isometric_force, ham.optimal_fiber_length, ham.tendon_slack_length) == pytest.approx(
        (2700, 0.123631055838816, 0.369758937646367))
    assert muscles[7].name == "soleus_r" and muscles[7].pennation_angle_at_optimal == pytest.approx(0.43633231)
    kinds = {m.name: [p.kind for p in m.points] for m in muscles}
    assert kinds["vasti_r"] == ["fixed", "fixed", "conditional", "moving"]
    assert kinds["rect_fem_l"] == ["fixed", "conditional", "moving"]
    assert joints["tibia_r"].kind == "CustomJoint"


def test_wrap_objects_are_refused_in_one_line(subject, tmp_path):
    text = subject.model.osim_file.read_text()
    bad = tmp_path / "wrapped.osim"
    bad.write_text(text.replace("<PathWrapSet>\n\t\t\t\t\t\t\t<objects />",
                                "<PathWrapSet>\n\t\t\t\t\t\t\t<objects><PathWrap name='w'/></objects>", 1))
    with pytest.raises(InputError, match="hamstrings_r: wrap objects are not supported") as info:
        read_muscles(bad)
    assert "\n" not in str(info.value) and str(bad) in str(info.value)


@pytest.mark.slow
@needs_opensim
def test_paths_equal_opensims_over_the_trial(subject, plant):
    """Lengths <= 1 mm and moment arms <= 2 mm from OpenSim's at every IK frame of the trial (2.5 s, 151
    frames, both windows and the swing phases): like with like, the moving-knee paths against the file,
    the frozen-knee paths against the file with its knee translations frozen at 0 deg.  Inside a
    conditional point's blend band (the gastrocnemius at knee_angle -45 deg, a few frames) OpenSim's
    length jumps by < 0.7 mm; ours is smoothed: within 0.35 mm, with the blend's moment arm."""
    from slipocp.checks.muscle_paths import compare_both, ik_poses

    frozen = for_model(plant.pm, subject.model.osim_file, frozen_knee_translation=True)
    _, Q = ik_poses(plant.pm, subject.trial.ik_file)
    r = compare_both(plant.geometry, frozen, subject.model.osim_file, Q)
    for key in ("moving_vs_opensim", "frozen_vs_frozen_opensim"):
        res = r[key]
        assert res["samples"] == 151
        assert res["length_max_m"] <= 1e-5 and res["moment_arm_max_m"] <= 1e-5, key   # well inside 1 / 2 mm
        band = {m: v for m, v in res["muscles"].items() if v["in_band_samples"]}
        assert set(band) <= {"gastroc_r", "gastroc_l"}
        for m, v in band.items():
            assert v["in_band_samples"] <= 8
            assert v["length_max_in_band_m"] <= 0.35e-3
            # the blend's spurious moment arm: at most 1.875 x jump / width (0.67 mm / 10 deg -> 7.2 mm)
            assert v["moment_arm_max_in_band_m"] <= 1.875 * 0.67e-3 / np.radians(10.0)
    # the frozen knee moves tibia attachments by up to 14 mm of length and 19 mm of moment arm (deep swing
    # flexion): the skeleton's simplification, which the muscle paths do not share
    assert 0.005 < r["moving_minus_frozen"]["length_max_m"] < 0.02


# -------------------------------------------------------------------------------------------- dynamics
def test_rigid_and_compliant_tendons_agree_in_equilibrium(plant):
    ms: MuscleSet = plant.muscles
    q = np.zeros(plant.nq)
    q[plant.idx("knee_angle_l")], q[plant.idx("hip_flexion_l")] = -0.3, 0.4
    L = np.asarray(plant.geometry.length(q)).ravel()
    a = np.full(ms.n, 0.3)
    rigid = np.asarray(ms.rigid(a, L, np.zeros(ms.n))["force"]).ravel()
    cms = MuscleSet(ms.names, ms.f_max, ms.l_opt, ms.l_slack, ms.alpha_opt, ms.v_max, Muscles(tendon="compliant"))
    ft = cms.equilibrium_tendon_force(a, L, np.zeros(ms.n))
    res = np.asarray(cms.compliant_implicit(a, ft, np.zeros(ms.n), L, np.zeros(ms.n))["residual"]).ravel()
    assert np.abs(res).max() < 1e-10
    # a compliant tendon stretches, so the fibre is shorter and (on the ascending limb) weaker: less force,
    # most for the long-tendon ankle muscles; short-tendon muscles are nearly rigid
    compliant = ft * ms.f_max
    assert np.all(compliant <= rigid + 1e-6)
    soleus = ms.names.index("soleus_l")
    vasti = ms.names.index("vasti_l")
    assert compliant[soleus] < 0.97 * rigid[soleus]
    # explicit: in that equilibrium at rest the tendon force does not change
    ex = cms.compliant_explicit(a, ft, L, np.zeros(ms.n))
    assert np.abs(np.asarray(ex["ftdot"]).ravel()[vasti]) < 1e-6


def test_force_velocity_resists_lengthening(plant):
    """The preflex the issue asks about: at fixed activation a lengthening muscle pulls harder, a
    shortening one less (Hill); with force_velocity off the force does not depend on speed."""
    ms = plant.muscles
    L = np.asarray(plant.geometry.length(np.zeros(plant.nq))).ravel()
    a = np.full(ms.n, 0.5)
    vmax = ms.v_max * ms.l_opt
    F0, Fl, Fs = (np.asarray(ms.rigid(a, L, s * 0.3 * vmax)["force"]).ravel() for s in (0.0, 1.0, -1.0))
    assert np.all(Fl > 1.2 * F0 - 1e-9) and np.all(Fs < 0.8 * F0 + 1e-9)
    off = MuscleSet(ms.names, ms.f_max, ms.l_opt, ms.l_slack, ms.alpha_opt, ms.v_max, Muscles(force_velocity=False))
    np.testing.assert_allclose(np.asarray(off.rigid(a, L, 0.3 * vmax)["force"]).ravel(), F0, rtol=1e-12)


def test_plant_moments_are_moment_arms_times_forces(plant):
    rng = np.random.default_rng(3)
    q = rng.uniform(-0.3, 0.3, plant.nq)
    v = rng.uniform(-1, 1, plant.nq)
    act = rng.uniform(0.05, 0.6, plant.nm)
    out = plant.muscle_moments_at(q[:, None], v[:, None], act[:, None])
    R = np.asarray(plant.geometry.moment_arm(q))
    np.testing.assert_allclose(out["tau"][:, 0], R.T @ out["force"][:, 0], atol=1e-9)
    # lumbar, pelvis and MTP carry no muscle moment; the knees do
    for name in ("lumbar_extension", "pelvis_tx", "mtp_angle_l"):
        assert out["tau"][plant.idx(name), 0] == 0.0
    assert abs(out["tau"][plant.idx("knee_angle_l"), 0]) > 1.0
    # power balance: sum of muscle forces x shortening speeds = generalised forces . v
    v_mt = -R @ v
    assert float(-(out["force"][:, 0] @ v_mt)) == pytest.approx(float(out["tau"][:, 0] @ v), rel=1e-12)


def test_non_muscle_passive_keeps_only_what_no_muscle_represents(subject):
    p = non_muscle_passive(subject.passive, "non_muscle")
    for row in ("hip", "knee", "ankle"):
        assert getattr(p, row)[0] == 0.0 and getattr(p, row)[2] == 0.0
    assert p.lumbar == subject.passive.lumbar and p.knee_stop_stiffness_Nm_per_rad == subject.passive.knee_stop_stiffness_Nm_per_rad
    assert p.joint_damping_Nms_per_rad == subject.passive.joint_damping_Nms_per_rad
    assert non_muscle_passive(subject.passive, "full") == subject.passive


def test_muscle_actuation_needs_an_osim_model(root):
    s = load_subject(root / "subjects" / "subject1.yaml")
    with pytest.raises(InputError, match="model.source: osim"):
        MusclePlant(s, Muscles())


def test_activation_replay_and_its_inverse(plant):
    """The start of the muscle solve: activations replayed from excitation nodes (CVODES) and the
    excitations recovered from activations by inverting the activation dynamics agree."""
    from slipocp.model.controls import interpolate_moments
    from slipocp.ocp.muscle_problem import activation_replay, excitations_for

    t_nodes = np.linspace(0.0, 0.19, 20)
    phase = np.linspace(0, np.pi, plant.nm)[:, None]
    e = 0.35 + 0.3 * np.sin(2 * np.pi * t_nodes[None, :] / 0.19 + phase)
    t = np.linspace(0.0, 0.19, 381)
    act = activation_replay(plant, t_nodes, e, e[:, 0], t)
    assert act.shape == (plant.nm, t.size) and np.all((act > 0.0) & (act < 1.0))
    back = excitations_for(plant, t, act)
    ref = interpolate_moments(t_nodes, e, t)
    inner = slice(20, -20)   # finite-difference ends and the nodes' kinks
    assert np.median(np.abs(back[:, inner] - ref[:, inner])) < 0.01
