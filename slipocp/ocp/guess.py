"""Starting points of the tracking problem: the initial state at heel contact and first guesses.

* :func:`fit_initial_state` - paper §2's "preliminary optimization ... to obtain a starting
  configuration that matched the initial ground reaction forces";
* :func:`data_guess` - the data itself (kinematics from the splines, moments by inverse dynamics
  with the measured GRF), lowered so the soft contact carries the measured load;
* :func:`resample_guess`, :func:`forward_guess` - a solution moved onto another mesh, or a moment
  set (e.g. the swarm's) turned into a dynamically consistent trajectory.

Every source returns a :class:`Guess` on the collocation points (STYLE 11).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicHermiteSpline, make_smoothing_spline
from scipy.optimize import brentq, least_squares

from slipocp.config import Smoothing
from slipocp.conventions import DRY, FEET, other
from slipocp.data import Window
from slipocp.data.targets import targets_at
from slipocp.model.controls import interpolate_moments
from slipocp.model.plant import Plant
from slipocp.model.simulate import Simulator


def data_state(plant: Plant, window: Window, t, offsets: Optional[dict] = None):
    """q, v, a (nq, n) from the data splines at times t, with constant coordinate offsets."""
    t = np.atleast_1d(np.asarray(t, float))
    out = []
    for deriv in (0, 1, 2):
        c = window.coordinates_at(t, deriv)
        arr = np.zeros((plant.nq, len(t)))
        for name, vals in c.items():
            if name in plant.pm.idx_q:
                arr[plant.idx(name)] = vals
        for name, off in (offsets or {}).items():
            speed = name.startswith("speed:")
            if (deriv == 0 and not speed) or (deriv == 1 and speed):
                arr[plant.idx(name.removeprefix("speed:"))] += off
        out.append(arr)
    return out


# ------------------------------------------------------------------------------ initial state
#: bounds of the preliminary fit's offsets [m, rad; m/s, rad/s for speeds]: MTP dorsiflexion (toes
#: flat during heel-off) is allowed, toes digging into the floor is not
FIT_BOUNDS = {
    "pelvis_ty": (-0.06, 0.06), "pelvis_tx": (-0.05, 0.05), "pelvis_tilt": (-math.radians(3), math.radians(3)),
    "mtp_angle": (-math.radians(10), math.radians(30)),
    "speed:pelvis_tx": (-0.3, 0.3), "speed:pelvis_ty": (-0.3, 0.3),
}
#: scale [m/s] of the landing heel's forward velocity in the sticking pre-fit of fit_initial_state
STICK_SCALE_M_S = 0.01
FIT_SCALES = {"pelvis_ty": 0.01, "pelvis_tx": 0.01, "pelvis_tilt": math.radians(1), "speed:pelvis_tx": 0.05,
              "speed:pelvis_ty": 0.05}


def _base(name: str) -> str:
    return name.rsplit("_", 1)[0] if name.endswith(("_l", "_r")) else name


@dataclass(frozen=True)
class InitialState:
    """The fixed state at t = 0: q0, v0 (nq,); offsets added to the data's coordinates (and speeds,
    keys ``speed:<coordinate>``); the simulated and measured GRF (4,) [shear_l, normal_l, shear_r,
    normal_r] at t = 0."""

    q: np.ndarray
    v: np.ndarray
    offsets: dict
    grf_sim: np.ndarray
    grf_exp: np.ndarray

    @property
    def pose_offsets(self) -> dict:
        return {k: v for k, v in self.offsets.items() if not k.startswith("speed:")}


def fit_initial_state(plant: Plant, window: Window, smoothing: Optional[Smoothing], fit: tuple[str, ...],
                      regularization: float, leading_foot_x_scale_m: Optional[float] = None) -> InitialState:
    """Paper §2's preliminary optimisation: the state at t = 0 - offsets of the ``fit`` coordinates
    (``speed:<name>`` for a velocity) from the data - whose contact forces match the measured GRF at
    heel contact; everything else stays the data's.  The viscous friction of the elements
    (a0 a6 = 205 N s/m each) turns a 1 cm/s error of a planted foot's IK velocity into ~100 N of
    shear, so the pelvis speeds are worth fitting too.  Pelvis height is bracketed first (total
    normal force = measured), then a bounded, regularised least-squares fit of the four GRF components
    (plus, with ``leading_foot_x_scale_m``, the leading rear-foot's x against IK's: the CoP of the
    landing foot is only as right as where it lands, issue 12 item 2).  ``fit`` and ``regularization``
    have no defaults here: they are the problem file's ``initial_state`` section (config.InitialStateFit).

    (About 75 lines: one bounded least-squares problem set up in place; its steps share the data state,
    the offsets' layout and the residual, and read best in one piece; solved by _fit_with_sticking.)"""
    lead = window.leading_leg
    trail = other(lead)
    names = tuple(n.format(leading=lead, trailing=trail) for n in fit)
    unknown = [n for n in names if n.removeprefix("speed:") not in plant.pm.idx_q]
    if unknown:
        raise ValueError(f"initial_state.fit: unknown coordinates {unknown}")
    q_data, v_data, _ = (x[:, 0] for x in data_state(plant, window, [0.0]))
    exp = targets_at(window, ("pelvis_tilt",), np.array([0.0])).grf[:, 0]
    forces = plant.contact(smoothing).forces
    mu = np.asarray(DRY)
    iy = plant.idx("pelvis_ty")
    is_speed = np.array([n.startswith("speed:") for n in names])
    idx = np.array([plant.idx(n.removeprefix("speed:")) for n in names])

    def state(p):
        q, v = q_data.copy(), v_data.copy()
        q[idx[~is_speed]] += p[~is_speed]
        v[idx[is_speed]] += p[is_speed]
        return q, v

    def grf(q, v):
        return np.asarray(forces(q, v, mu)[1]).ravel()

    def total_normal_gap(dy):
        q = q_data.copy()
        q[iy] += dy
        g = grf(q, v_data)
        return g[1] + g[3] - (exp[1] + exp[3])

    lo, hi = -0.3, 0.3
    dy0 = brentq(total_normal_gap, lo, hi, xtol=1e-7) if total_normal_gap(lo) * total_normal_gap(hi) < 0 else 0.0
    scale = np.array([15.0, 25.0, 15.0, 25.0])
    reg_scale = np.array([FIT_SCALES.get(n, 0.5 if n.startswith("speed:") else math.radians(5)) for n in names])

    # pelvis height: bounded and regularised around the bracketed height (a model shorter or
    # taller than the one the IK was computed with needs a large, legitimate offset)
    centre = np.array([dy0 if n == "pelvis_ty" else 0.0 for n in names])

    foot_terms = []
    if leading_foot_x_scale_m is not None:

        model, pdata = plant.pm.model, plant.pm.model.createData()
        jid, origin = plant.pm.joint_of[f"calcn_{lead}"], np.asarray(plant.pm.calcn_origin[lead], float)

        def foot_x(q):
            pin.forwardKinematics(model, pdata, q)
            return float(pdata.oMi[jid].act(origin)[0])

        x_ik = foot_x(q_data)
        foot_terms.append(lambda q: (foot_x(q) - x_ik) / leading_foot_x_scale_m)

    def resid(p):
        q, v = state(p)
        return np.concatenate([(grf(q, v) - exp) / scale, [f(q) for f in foot_terms],
                               regularization * (p - centre) / reg_scale])

    bounds = np.array([FIT_BOUNDS.get(n, FIT_BOUNDS.get(_base(n), (-2.0, 2.0) if n.startswith("speed:")
                                                         else (-0.2, 0.2))) for n in names]).T + centre
    sol_x = _fit_with_sticking(resid, state, centre, bounds, names, is_speed, plant, lead)
    q0, v0 = state(sol_x)
    return InitialState(q0, v0, {n: float(x) for n, x in zip(names, sol_x)}, grf(q0, v0), exp)


def _fit_with_sticking(resid, state, centre: np.ndarray, bounds: np.ndarray, names, is_speed, plant: Plant,
                       lead: str) -> np.ndarray:
    """The offsets of :func:`fit_initial_state`: bounded least squares of ``resid`` from ``centre``,
    and, when ``fit`` names leading-leg speeds, the sticking fit below; returns the better one."""
    lo, hi = bounds[0] + 1e-9, bounds[1] - 1e-9

    def solve(fun, p0, free):
        """Least squares over the ``free`` offsets, the others held at p0's; -> (cost, offsets)."""
        base = np.clip(p0, lo, hi)

        def full(x):
            p = base.copy()
            p[free] = x
            return p

        r = least_squares(lambda x: fun(full(x)), base[free], bounds=(lo[free], hi[free]), method="trf",
                          xtol=1e-12, ftol=1e-12, max_nfev=2000)
        return r.cost, full(r.x)

    lead_speeds = np.array([s and n.endswith(f"_{lead}") for s, n in zip(is_speed, names)])
    cost, p = solve(resid, centre, ~lead_speeds)
    if lead_speeds.any():
        # The sticking fit.  Why: the fit's landscape is flat where a foot slides.  The data's smoothed
        # kinematics (IK through splines) blur the heel's sharp stop at contact - on the real trial the
        # landing heel still moves forward at 0.47 m/s at t = 0 - so its friction is saturated at -mu F_V,
        # its shear has no gradient with respect to the speeds, and a fit started at the data settles on a
        # compromise that hardly loads the foot (left window: 3 of the measured 22 N) or lifts it away with
        # a large hip speed; the solve then lands the foot ~10 ms late.  The measured shear at heel contact
        # is well below mu N: the heel sticks.  So the leading-leg speeds are first fitted with the landing
        # heel's forward velocity as an extra residual (scale STICK_SCALE_M_S), that fit is relaxed without
        # it, and the answer is the better of it and the fit with the data's leading-leg speeds (a point of
        # the same problem, so the costs compare).
        heel_vx = _landing_heel_vx(plant, lead)
        every = np.ones(len(names), bool)
        _, stuck = solve(lambda p: np.append(resid(p), heel_vx(*state(p)) / STICK_SCALE_M_S), centre, every)
        cost_relaxed, relaxed = solve(resid, stuck, every)
        p = relaxed if cost_relaxed < cost - 1e-12 else p
    return p


def _landing_heel_vx(plant: Plant, lead: str):
    """(q, v) -> forward velocity [m/s] of the landing foot's lowest contact point (exact contact model)."""
    contact = plant.contact(None)
    side = np.flatnonzero(contact.side_of == lead)

    def heel_vx(q, v):
        pos, vel = (np.asarray(x) for x in contact.elements(q, v, DRY)[:2])
        return float(vel[0, side[np.argmin(pos[1, side])]])

    return heel_vx


# ------------------------------------------------------------------------------ guesses
@dataclass
class Guess:
    """A trajectory on the collocation points: q, v, a (nq, P), u (nu, M) moment nodes [N m],
    r (3, P) pelvis residuals [N, N, N m] (zeros when unknown).  Any source - data, swarm, a coarser
    mesh - returns one of these (STYLE 11)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    r: np.ndarray
    source: str = "data"


def inverse_dynamics_with_measured_grf(plant: Plant, window: Window, q, v, a, t) -> np.ndarray:
    """tau (nv, n) by Pinocchio RNEA with each foot's measured GRF applied at its CoP on the floor
    to the rear-foot (as OpenSim's ExternalLoads do, to calcn).  A foot whose file has no CoP
    (``window.raw.no_cop``) gets its measured force at the contact model's CoP in the data pose - the
    best place known; x = 0 of the lab would put a ~0.5 m lever arm into every moment of the guess."""
    model = plant.pm.model
    data = model.createData()
    grf = {s: window.grf_at(s, t) for s in FEET}
    missing = window.raw.no_cop
    if missing:
        normal_model, cop_model = plant.contact_at(np.asarray(q, float), np.asarray(v, float))
        for s in missing:
            k = FEET.index(s)
            ok = (normal_model[2 * k + 1] > 1.0) & np.isfinite(cop_model[k])
            grf[s] = replace(grf[s], cop_x=np.where(ok, cop_model[k], np.nan))
    tau = np.zeros((plant.nv, len(t)))
    for k in range(len(t)):
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        pin.forwardKinematics(model, data, q[:, k])
        for s in FEET:
            g = grf[s]
            if not np.isfinite(g.cop_x[k]) or g.fy[k] <= 0:
                continue
            jid = plant.pm.joint_of[f"calcn_{s}"]
            F = np.array([g.fx[k], g.fy[k], 0.0])
            p = np.array([g.cop_x[k], plant.subject.contact.floor_height_m, 0.0])
            f_world = pin.Force(F, np.cross(p, F))
            fext[jid] = data.oMi[jid].actInv(f_world)
        tau[:, k] = pin.rnea(model, data, q[:, k], v[:, k], a[:, k], fext)
    return tau


def pelvis_height_offsets(plant: Plant, window: Window, t: np.ndarray, init: InitialState,
                          smoothing: Optional[Smoothing]) -> np.ndarray:
    """Per-time pelvis height offsets (n,) that make the data kinematics' total normal contact force
    equal the measured one (bracketed root per sample), pinned to the initial fit at t = 0.

    The soft Neptune elements need ~1-3 cm of penetration, and how much depends on how many
    elements are loaded (heel strike, flat foot, push-off on the toes), so a constant offset
    leaves the data kinematics far from the measured loads; this is the guess's fix."""
    q, v, _ = data_state(plant, window, t, init.offsets)
    forces = plant.contact(smoothing).forces
    g_exp = targets_at(window, ("pelvis_tilt",), t).grf
    iy = plant.idx("pelvis_ty")
    out = np.zeros(len(t))
    for k in range(len(t)):
        target = g_exp[1, k] + g_exp[3, k]

        def gap(dy):
            qq = q[:, k].copy()
            qq[iy] += dy
            g = np.asarray(forces(qq, v[:, k], DRY)[1]).ravel()
            return g[1] + g[3] - target

        out[k] = brentq(gap, -0.1, 0.1, xtol=1e-6) if gap(-0.1) * gap(0.1) < 0 else (out[k - 1] if k else 0.0)
    out[0] = 0.0
    return out


def data_guess(plant: Plant, window: Window, t_points: np.ndarray, t_nodes: np.ndarray,
               init: InitialState, smoothing: Optional[Smoothing] = None) -> Guess:
    """The data as a first guess: kinematics from the splines (with the initial fit's offsets and a
    smooth pelvis-height correction so the contact carries the measured load), moments and pelvis
    residuals from inverse dynamics with the measured GRF."""

    t_fine = np.linspace(0.0, window.window_s, 39)
    dy = pelvis_height_offsets(plant, window, t_fine, init, smoothing)
    spline = make_smoothing_spline(t_fine, dy, lam=1e-5)
    corr = [spline(tt) - spline(0.0) for tt in (t_points, t_nodes)]
    dcorr = [spline.derivative(d)(tt) for tt in (t_points, t_nodes) for d in (1, 2)]
    iy = plant.idx("pelvis_ty")
    q, v, a = data_state(plant, window, t_points, init.offsets)
    qn, vn, an = data_state(plant, window, t_nodes, init.offsets)
    q[iy] += corr[0]
    qn[iy] += corr[1]
    v[iy] += dcorr[0] - dcorr[0][0]
    a[iy] += dcorr[1]
    vn[iy] += dcorr[2] - dcorr[2][0]
    an[iy] += dcorr[3]
    tau_nodes = inverse_dynamics_with_measured_grf(plant, window, qn, vn, an, t_nodes)
    u = np.vstack([tau_nodes[plant.idx(j)] for j in plant.actuated])
    tau_pts = inverse_dynamics_with_measured_grf(plant, window, q, v, a, t_points)
    return Guess(t_points, q, v, a, u, tau_pts[:3].copy(), "data")


def resample_guess(guess: Guess, t_new: np.ndarray, source: str) -> Guess:
    """A guess on other collocation points (mesh refinement): cubic Hermite for q (with v) and v
    (with a), linear for a and residuals; the moment nodes do not depend on the mesh."""

    q = CubicHermiteSpline(guess.t, guess.q, guess.v, axis=1)(t_new)
    v = CubicHermiteSpline(guess.t, guess.v, guess.a, axis=1)(t_new)
    a = np.vstack([np.interp(t_new, guess.t, row) for row in guess.a])
    r = np.vstack([np.interp(t_new, guess.t, row) for row in guess.r])
    return Guess(np.asarray(t_new), q, v, a, guess.u.copy(), r, source)


def forward_guess(plant: Plant, t_points: np.ndarray, t_nodes: np.ndarray, u: np.ndarray, q0: np.ndarray,
                  v0: np.ndarray, smoothing: Optional[Smoothing], source: str) -> Guess:
    """A dynamically consistent guess: integrate the plant forward from (q0, v0) with the moment
    nodes u (the contact model the NLP uses), then sample states and accelerations at the points.
    Used to move a solution onto a finer mesh (the stiff contact makes interpolated states
    inconsistent) and to warm-start IPOPT from a swarm's best moments."""

    sim = Simulator(plant, t_nodes, smoothing, rtol=1e-7, atol=1e-9, substeps=20, jit="auto")  # cached C (issue 15)
    tr = sim.run(q0, v0, u, DRY)
    if not tr.success:
        raise RuntimeError("forward simulation for the guess failed")
    ode = plant.ode(smoothing)
    U = interpolate_moments(t_nodes, u, tr.t)
    xdot = np.asarray(ode.map(len(tr.t))(np.vstack([tr.q, tr.v]), U, np.tile(np.reshape(DRY, (2, 1)), (1, len(tr.t))))[0])
    acc = xdot[plant.nq:]

    q = CubicHermiteSpline(tr.t, tr.q, tr.v, axis=1)(t_points)
    v = CubicHermiteSpline(tr.t, tr.v, acc, axis=1)(t_points)
    a = np.vstack([np.interp(t_points, tr.t, row) for row in acc])
    return Guess(np.asarray(t_points), q, v, a, np.asarray(u, float).copy(), np.zeros((3, len(t_points))), source)
