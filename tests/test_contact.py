"""Foot-floor contact (paper eqs. 1-2, Fig. 2): force law by hand, smoothing, element placement,
quiet standing (units), contact forces against Pinocchio, and energy dissipation of a dropped foot.

Shoes: subject 1 (1.70 m, male) 0.29 m long, subject 2 (1.60 m, female) 0.26 m - the outsole
lengths of a men's US 9 / women's US 8.5 hard-sole shoe.  The paper scaled ONE scanned shoe to
each subject's shoe length, so element counts at a fixed spacing scale with area, i.e. length^2:
89 x (0.26 / 0.29)^2 = 71.5, the paper's 72 for subject 2 - which supports these two lengths.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from slipocp.config import ContactParams, Shoe, Smoothing
from slipocp.conventions import GRAVITY
from slipocp.model.contact import (
    FEET,
    ContactModel,
    element_forces,
    element_law,
    foot_contacts,
)
from slipocp.model.dynamics import SymbolicDynamics
from slipocp.model.planar import assemble
from slipocp.model.skeleton import anthropometric_skeleton
from slipocp.model.sole import element_rows, sole_elements, sole_height

#: the smoothing widths these checks were written for (the code defaults before they were made equal to
#: problems/paper_tracking.yaml's 0.5 N / 5 N): kept, so the numbers stay the same
OLD_DEFAULT_WIDTHS = {"force_width_N": 0.05, "friction_width_N": 0.5}

PAPER = dict(a0=0.0684, a1=1.44e6, a2=2.2, a3=-16000.0, a4=0.8, a5=1.5, a6=3000.0)
SHOE_1 = Shoe(length_m=0.29, ball_width_m=0.100, heel_width_m=0.070)
SHOE_2 = Shoe(length_m=0.26, ball_width_m=0.092, heel_width_m=0.064)


def _params(n=None, spacing=0.02, **kw):
    return ContactParams(**{**PAPER, **kw}, elements_per_foot=n, spacing_m=spacing)


@pytest.fixture(scope="module")
def model():
    pm = assemble(anthropometric_skeleton(69.0, 1.70))
    return pm, SymbolicDynamics(pm.model)


def _num(x):
    return np.asarray(x, float).squeeze()


# ---------------------------------------------------------------------------------- force law
def test_single_element_matches_hand_computation():
    p = _params()
    law = element_law(p)
    # depth 1 cm, compressing at 0.5 m/s, sliding 1 cm/s:
    # F_V = 0.0684 (1.44e6 * 0.01^2.2 - 16000 * 0.01^0.8 * (-(0.5^1.5)))
    #     = 0.0684 (57.3274 + 142.0966) = 13.6406 N;  F_H = -0.0684 * 3000 * 0.01 = -2.052 N
    fv, fh = (float(x) for x in law(0.01, -0.5, 0.01, 1.0))
    assert fv == pytest.approx(13.6406, abs=2e-4)
    assert fh == pytest.approx(-2.052, abs=1e-9)
    # at rest only the spring: 0.0684 * 57.3274 = 3.9212 N
    assert float(law(0.01, 0.0, 0.0, 1.0)[0]) == pytest.approx(3.9212, abs=1e-4)
    # rebounding at 0.5 m/s the damping subtracts, and the clamp keeps the floor from pulling
    assert float(law(0.01, 0.5, 0.0, 1.0)[0]) == 0.0
    assert float(law(0.01, 0.05, 0.0, 1.0)[0]) == pytest.approx(
        0.0684 * (1.44e6 * 0.01**2.2 - 16000 * 0.01**0.8 * 0.05**1.5), rel=1e-12)


@pytest.mark.parametrize("smooth", [None, Smoothing(**OLD_DEFAULT_WIDTHS)], ids=["exact", "smooth"])
def test_friction_opposes_sliding_and_saturates_at_mu_fv(smooth):
    law = element_law(_params(), smooth)
    for xdot in (0.002, 0.05, 0.5, -0.002, -0.05, -0.5):
        for mu in (0.1, 0.5, 1.0):
            fv, fh = (float(x) for x in law(0.01, 0.0, xdot, mu))
            assert np.sign(fh) == -np.sign(xdot)
            assert abs(fh) <= mu * fv + 1e-9
            if abs(0.0684 * 3000 * xdot) > 3 * mu * fv:        # well into sliding
                assert abs(fh) == pytest.approx(mu * fv, rel=0.02 if smooth else 1e-12)
    # mu = 0: no shear at all
    assert float(law(0.01, 0.0, 0.3, 0.0)[1]) == 0.0


@pytest.mark.parametrize("smooth", [None, Smoothing(**OLD_DEFAULT_WIDTHS), Smoothing(**OLD_DEFAULT_WIDTHS).scaled(10.0)], ids=["exact", "smooth", "wide"])
def test_exactly_zero_out_of_contact(smooth):
    law = element_law(_params(), smooth).map(2000)
    rng = np.random.default_rng(1)
    depth = -rng.uniform(0, 0.05, 2000)
    depth[:10] = 0.0
    fv, fh = law(depth, rng.normal(0, 2, 2000), rng.normal(0, 2, 2000), rng.uniform(0, 1.2, 2000))
    assert np.abs(_num(fv)).max() <= 1e-6 and np.abs(_num(fh)).max() <= 1e-6


def test_smoothed_converges_to_exact_as_widths_shrink():
    p = _params()
    exact = element_law(p)
    grid = np.array(np.meshgrid(np.linspace(-0.002, 0.02, 45), np.linspace(-1.0, 1.0, 41),
                                np.linspace(-0.1, 0.1, 41), [0.2, 1.0], indexing="ij")).reshape(4, -1)
    n = grid.shape[1]
    fv0, fh0 = (_num(x) for x in exact.map(n)(*grid))
    errors = []
    for factor in (3.0, 1.0, 0.3, 0.1, 0.03, 0.01):
        fv, fh = (_num(x) for x in element_law(p, Smoothing(**OLD_DEFAULT_WIDTHS).scaled(factor)).map(n)(*grid))
        errors.append(max(np.abs(fv - fv0).max(), np.abs(fh - fh0).max()))
    print("max |smooth - exact| per element [N] for width factors 3..0.01:", np.round(errors, 5))
    assert all(b < a for a, b in zip(errors, errors[1:])), errors
    assert errors[-1] < 0.01 * errors[0] + 1e-3


def test_smoothed_is_c1_where_exact_is_not():
    """Gradients of the smoothed law are finite and continuous across v = 0, ydot = 0, F_V = 0 and
    the friction kink; the exact one has an unbounded depth slope at v -> 0+ (v^0.8)."""
    p, sm = _params(), Smoothing(**OLD_DEFAULT_WIDTHS)
    d, yd, xd, mu = (ca.SX.sym(s) for s in ("d", "yd", "xd", "mu"))
    fv, fh = element_forces(d, yd, xd, mu, p, sm)
    grad = ca.Function("g", [d, yd, xd, mu], [ca.gradient(fv, ca.vertcat(d, yd)), ca.gradient(fh, ca.vertcat(d, xd))])
    hess = ca.Function("h", [d, yd, xd, mu], [ca.hessian(fv, ca.vertcat(d, yd))[0]])
    for base in ([0.0, -0.5, 0.01, 1.0], [0.003, 0.0, 0.0, 1.0], [5e-4, -0.5, 0.05, 0.5]):
        for k, h in ((0, 1e-7), (1, 1e-7), (2, 1e-7)):
            lo, hi = list(base), list(base)
            lo[k] -= h
            hi[k] += h
            g_lo = np.concatenate([_num(g) for g in grad(*lo)])
            g_hi = np.concatenate([_num(g) for g in grad(*hi)])
            assert np.all(np.isfinite(g_lo)) and np.all(np.isfinite(g_hi))
            assert np.abs(g_hi - g_lo).max() < 1e-2 * (1 + np.abs(g_lo).max())
        assert np.all(np.isfinite(_num(hess(*base))))
    dfv_exact = ca.Function("ge", [d, yd], [ca.gradient(element_forces(d, yd, 0, 1, p)[0], d)])
    assert float(dfv_exact(1e-15, -0.5)) > 50 * float(dfv_exact(1e-5, -0.5))   # v^0.8: slope ~ v^-0.2, unbounded


# ---------------------------------------------------------------------------------- placement
@pytest.mark.parametrize("shoe,n,spacing", [(SHOE_1, 89, 0.02), (SHOE_2, 72, 0.02), (SHOE_1, 15, 0.04),
                                            (SHOE_2, 16, 0.04)], ids=["s1_89", "s2_72", "s1_15", "s2_16"])
def test_element_counts_are_exact_and_split_plausibly(model, shoe, n, spacing):
    pm, _ = model
    params = _params(n, spacing)
    feet = foot_contacts(pm, shoe, params)
    pts, rows = sole_elements(shoe, params)
    assert pts.shape == (3, n)
    xs, _ = element_rows(shoe, params)
    assert np.allclose(np.diff(xs), spacing)                 # rows along the length at the spacing
    for side, f in feet.items():
        assert f.n_elements == n == int(f.multiplicity.sum())
        assert f.local_points.shape == (3, len(f.joint_ids)) and np.all(f.multiplicity >= 1)
        rear = np.array([b == f"calcn_{side}" for b in f.body_names])
        assert set(f.joint_ids[rear]) == {pm.joint_of[f"calcn_{side}"]}
        assert set(f.joint_ids[~rear]) == {pm.joint_of[f"toes_{side}"]}
        # rear-foot part behind the MTP, toe part in front of it (toe-frame x >= 0)
        assert np.all(f.local_points[0, rear] < pm.mtp_location[side][0])
        assert np.all(f.local_points[0, ~rear] >= 0)
        assert 0.55 <= f.n_rear / n <= 0.85, (f.n_rear, f.n_toes)
    # deterministic
    again = foot_contacts(pm, shoe, params)
    assert all(np.array_equal(again[s].local_points, feet[s].local_points) for s in feet)


def test_sole_is_flat_below_the_ankle_at_standing(model):
    pm, _ = model
    f = foot_contacts(pm, SHOE_1, _params(89))["l"]
    # world coordinates at zero angles = rear-foot frame coordinates (+ MTP offset for the toes)
    y = np.where([b.startswith("toes") for b in f.body_names], f.local_points[1] + pm.mtp_location["l"][1],
                 f.local_points[1])
    flat = (f.shoe_x > SHOE_1.heel_radius_m) & (f.shoe_x < SHOE_1.toe_spring_start * SHOE_1.length_m)
    below = -y.min()
    print(f"sole {below * 100:.1f} cm below the ankle joint; flat part spans {np.ptp(y[flat]) * 1000:.1f} mm")
    assert 0.06 <= below <= 0.10
    assert np.ptp(y[flat]) <= SHOE_1.heel_drop_m + 1e-9          # only the heel-to-ball drop
    assert sole_height(SHOE_1, 0.0) == pytest.approx(SHOE_1.heel_radius_m)   # heel rounding
    assert sole_height(SHOE_1, SHOE_1.length_m) == pytest.approx(SHOE_1.heel_drop_m + SHOE_1.toe_spring_m)


# ---------------------------------------------------------------------------------- the model
def _standing(pm, ce, mu=(1.0, 1.0)):
    """Pelvis height where the total vertical GRF equals body weight (zero angles and velocity)."""
    v = np.zeros(pm.model.nv)
    weight = pm.total_mass * GRAVITY
    touch = -float(_num(ce.elements(pm.q_from({}), v, mu)[0])[1].min())   # pelvis height at first touch

    def excess(h):
        g = _num(ce.forces(pm.q_from({"pelvis_ty": h}), v, mu)[1])
        return g[1] + g[3] - weight

    h = brentq(excess, touch - 0.2, touch, xtol=1e-12)
    return pm.q_from({"pelvis_ty": h}), v, touch - h


@pytest.mark.parametrize("n,spacing", [(15, 0.04), (89, 0.02)])
def test_quiet_standing_penetration_and_smoothing_error(model, n, spacing):
    """Units check: with v in metres and N per element, body weight on 2 x n paper elements sinks
    the sole mm-cm (not um, not m)."""
    pm, dyn = model
    params = _params(n, spacing)
    exact = ContactModel(pm, dyn, SHOE_1, params)
    smooth = ContactModel(pm, dyn, SHOE_1, params, Smoothing(**OLD_DEFAULT_WIDTHS))
    q, v, sink = _standing(pm, exact)
    depth = _num(exact.elements(q, v, [1, 1])[3])
    print(f"\nN = {n}: quiet standing, max penetration {depth.max() * 1000:.1f} mm "
          f"(pelvis {sink * 1000:.1f} mm below first touch), {np.mean(depth > 0) * 100:.0f}% of planar elements loaded")
    assert 0.002 <= depth.max() <= 0.05
    ge, gs = _num(exact.forces(q, v, [1, 1])[1]), _num(smooth.forces(q, v, [1, 1])[1])
    assert ge[1] == pytest.approx(ge[3]) and ge[1] + ge[3] == pytest.approx(pm.total_mass * GRAVITY, rel=1e-9)
    assert np.abs(gs - ge).max() <= 1.0                       # per-foot totals, N
    assert np.abs(ge[[0, 2]]).max() < 1e-9                    # no shear at rest
    # the planar grouping with multiplicities = all n 3-D elements one by one (zero angles: every
    # body frame is parallel to the world, so a 3-D element sits at ankle + shoe origin + shoe point)
    data = pm.model.createData()
    pin.forwardKinematics(pm.model, data, q)
    law = element_law(params).map(n)
    for k, side in enumerate(FEET):
        foot = exact.feet[side]
        ankle = data.oMi[pm.joint_of[f"calcn_{side}"]].translation
        y3d = ankle[1] + foot.shoe_origin[1] + foot.shoe_points[1]
        fv3d = _num(law(params.floor_height_m - y3d, 0, 0, 1)[0])
        assert fv3d.sum() == pytest.approx(ge[2 * k + 1], rel=1e-9)


@pytest.mark.parametrize("smooth", [None, Smoothing(**OLD_DEFAULT_WIDTHS)], ids=["exact", "smooth"])
def test_lifted_foot_carries_exactly_nothing(model, smooth):
    """89 elements per foot, standing on the right foot with the left one lifted 0.5-46 mm and moving
    fast: every left element <= 1e-6 N (a spike once lost 44 N per foot to smoothing residue)."""
    pm, dyn = model
    ce = ContactModel(pm, dyn, SHOE_1, _params(89), smooth)
    rng = np.random.default_rng(5)
    left = ce.side_of == "l"
    q0, _, _ = _standing(pm, ce)
    for th in np.linspace(0.2, 0.4, 20):           # flex hip and knee, keep the foot flat: lift 0.5-46 mm
        q = q0 + pm.q_from({"hip_flexion_l": th, "knee_angle_l": -2 * th, "ankle_angle_l": th})
        lowest = float(_num(ce.elements(q, np.zeros(dyn.nv), [1, 1])[0])[1, left].min())
        assert lowest > 0
        v = rng.normal(0, 2.0, dyn.nv)
        _, _, force, depth = (_num(x) for x in ce.elements(q, v, [1.0, 1.0]))
        assert depth[~left].max() > 0.005                 # the right foot stands on the floor
        per_element = np.abs(force[:, left]) / ce.multiplicity[left]
        assert per_element.max() <= 1e-6
        grf = _num(ce.forces(q, v, [1.0, 1.0])[1])
        assert abs(grf[0]) <= 89e-6 and abs(grf[1]) <= 89e-6


def test_forces_match_pinocchio_and_jacobian_transpose(model):
    """fext drives pinocchio.rnea like the point forces J^T F (J from point velocities), and the
    GRF/CoP outputs are the sums / moment balance of the element forces."""
    pm, dyn = model
    ce = ContactModel(pm, dyn, SHOE_1, _params(15, 0.04), Smoothing(**OLD_DEFAULT_WIDTHS))
    q0, _, _ = _standing(pm, ce)
    rng = np.random.default_rng(3)
    qs, vs = ca.SX.sym("q", dyn.nq), ca.SX.sym("v", dyn.nv)
    _, vel = dyn.points_expr(qs, vs, ce.joint_ids, ce.local_points)
    jac = ca.Function("J", [qs, vs], [ca.jacobian(ca.vec(vel), vs)])
    data = pm.model.createData()
    for _ in range(5):
        q = q0 + rng.normal(0, 0.05, dyn.nq)
        v = rng.normal(0, 0.3, dyn.nv)
        mu = rng.uniform(0.2, 1.0, 2)
        fext, grf, cop = (_num(x) for x in ce.forces(q, v, mu))
        pos, _, force, _ = (_num(x) for x in ce.elements(q, v, mu))
        tau_points = _num(jac(q, v)).T @ force.T.ravel()
        forces = [pin.Force.Zero()] + [pin.Force(fext[:, i]) for i in range(dyn.nj - 1)]
        zero = np.zeros(dyn.nv)
        tau_pin = pin.rnea(pm.model, data, q, zero, zero, forces) - pin.rnea(pm.model, data, q, zero, zero)
        assert np.allclose(-tau_pin, tau_points, atol=1e-8)
        for k, s in enumerate(FEET):
            sel = ce.side_of == s
            assert grf[2 * k] == pytest.approx(force[0, sel].sum(), abs=1e-9)
            assert grf[2 * k + 1] == pytest.approx(force[1, sel].sum(), abs=1e-9)
            if grf[2 * k + 1] > 1.0:
                moment = (pos[0, sel] - cop[k]) * force[1, sel] - pos[1, sel] * force[0, sel]
                assert abs(moment.sum()) < 1e-6 * grf[2 * k + 1]


def test_mu_is_an_input_per_foot_ordered_l_r(model):
    pm, dyn = model
    ce = ContactModel(pm, dyn, SHOE_1, _params(89))
    q, v, _ = _standing(pm, ce)
    v = v.copy()
    v[pm.idx_q["pelvis_tx"]] = 0.5                          # everything slides forward
    grf = _num(ce.forces(q, v, [0.3, 0.8])[1])
    assert grf[0] == pytest.approx(-0.3 * grf[1], rel=1e-9)
    assert grf[2] == pytest.approx(-0.8 * grf[3], rel=1e-9)
    grf = _num(ce.forces(q, v, [0.8, 0.3])[1])
    assert grf[0] == pytest.approx(-0.8 * grf[1], rel=1e-9)


# ---------------------------------------------------------------------------------- dropped foot
def _foot_alone(pm, foot: "object"):
    """A free planar rigid foot (PX, PY, RZ) with the rear-foot inertia x 8 (~ a leg's share of mass)
    and all of ``foot``'s elements moved onto it (toes rigid at mtp = 0)."""
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, -GRAVITY, 0.0, 0.0, 0.0, 0.0]))
    j = 0
    for name, jm in (("tx", pin.JointModelPX()), ("ty", pin.JointModelPY())):
        j = model.addJoint(j, jm, pin.SE3.Identity(), name)
        model.appendBodyToJoint(j, pin.Inertia.Zero(), pin.SE3.Identity())
    j = model.addJoint(j, pin.JointModelRZ(), pin.SE3.Identity(), "rz")
    rear = pm.model.inertias[pm.joint_of[f"calcn_{foot.side}"]]
    model.appendBodyToJoint(j, pin.Inertia(8 * rear.mass, rear.lever, 8 * rear.inertia), pin.SE3.Identity())
    toes = np.array([b.startswith("toes") for b in foot.body_names])
    local = foot.local_points.copy()
    local[:, toes] += np.asarray(pm.mtp_location[foot.side], float)[:, None]
    from dataclasses import replace
    return model, replace(foot, joint_ids=np.full(len(foot.joint_ids), j), local_points=local)


@pytest.mark.parametrize("smooth", [None, Smoothing(**OLD_DEFAULT_WIDTHS)], ids=["exact", "smooth"])
def test_dropped_foot_dissipates_energy(model, smooth):
    pm, _ = model
    params = _params(15, 0.04)
    fmodel, foot = _foot_alone(pm, foot_contacts(pm, SHOE_1, params, sides=("l",))["l"])
    dyn = SymbolicDynamics(fmodel)
    ce = ContactModel(None, dyn, SHOE_1, params, smooth, feet={"l": foot})
    x = ca.SX.sym("x", 6)
    fext = ce.forces(x[:3], x[3:], ca.DM([0.8, 0.8]))[0]
    xdot = ca.vertcat(x[3:], dyn.aba(x[:3], x[3:], ca.DM.zeros(3), fext))
    f = ca.Function("rhs", [x], [xdot])
    jac = ca.Function("rhs_jac", [x], [ca.jacobian(xdot, x)])
    T, V = dyn.energy(x[:3], x[3:])
    energy = ca.Function("E", [x], [T + V + ce.spring_energy(x[:3])])

    pitch = math.radians(12.0)                                 # heel first
    q0 = np.array([0.0, 0.0, pitch])
    lowest = _num(ce.elements(q0, np.zeros(3), [1, 1])[0])[1].min()
    q0[1] = 0.03 - lowest                                      # lowest element 3 cm above the floor
    x0 = np.concatenate([q0, [0.4, 0.0, 0.0]])                 # moving forward at 0.4 m/s
    sol = solve_ivp(lambda t, s: _num(f(s)), (0.0, 0.5), x0, method="Radau", jac=lambda t, s: _num(jac(s)),
                    rtol=1e-8, atol=1e-10, max_step=2e-3)
    assert sol.success, sol.message
    E = np.array([float(energy(s)) for s in sol.y.T])
    rises = np.diff(E)
    fall = fmodel.inertias[3].mass * GRAVITY * 0.03
    print(f"\ndrop ({'exact' if smooth is None else 'smooth'}): E {E[0]:.4f} -> {E[-1]:.4f} J "
          f"(fall energy {fall:.3f} J), largest rise between samples {rises.max():.2e} J")
    assert E[0] - E[-1] > 0.5 * fall                  # clearly lower after the impact
    assert rises.max() <= 1e-4                         # never gains energy (T + V + springs)
    # it landed and stays on the floor (a rigid foot on weakly damped springs may still rock)
    assert _num(ce.elements(sol.y[:3, -1], sol.y[3:, -1], [1, 1])[3]).max() > 0
