"""The dry tracking problem (paper §2, eq. 3) transcribed by direct collocation.

Decision variables at the P collocation points of the chosen scheme: q, v (states), a
(accelerations, implicit dynamics), optional pelvis residual forces r (homotopy stage 1); plus
the paper's 140 moment parameters u (7 joints x 20 nodes over 0-0.19 s, linear interpolation).

Constraints: inverse dynamics = applied forces at every point,
    rnea(q, v, a, F_contact) - B u(t) - tau_passive(q, v) [- r] = 0,
the scheme's defects, and the initial state fixed to the preliminary fit (paper §2: "a
preliminary optimization was performed to obtain a starting configuration that matched the
initial ground reaction forces").  Pinning the whole initial state - pose, joint velocities and
pelvis velocities - to the data is what keeps the model from walking at half speed when only the
eight rotations are tracked.

Cost = eq. 3 as a sum of goals: the eight joint rotations and four GRF components (shear, normal,
both feet), each error divided by its scale, squared, weighted and integrated over the window by
the scheme's quadrature (the paper sums over its 20 samples; the quadrature is the same sum on a
finer grid, with the data's cubic splines giving targets at every point), divided by the window
length so J is a mean.  Plus a small moment-rate regulariser and, in stage 1, the residual penalty.

Scaling is declared beside each variable (STYLE 5): angles rad ~ 1, accelerations x 10,
moments and residuals x 100 N m; dynamics residuals are divided by 100 N (m), defects carry the
units of the derivative.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import casadi as ca
import numpy as np
import pinocchio as pin
from scipy.optimize import brentq, least_squares

from .config import Problem, Smoothing
from .data import Window
from .plant import FEET, GRF_CHANNELS, Plant
from .transcription import Scheme, get_scheme, linear_interpolation_matrix

SCALE_A = 10.0        # rad/s^2, m/s^2
SCALE_U = 100.0       # N m
SCALE_R = 100.0       # N
SCALE_RES = 100.0     # N, N m (dynamics residual)
SCALE_VDEF = 10.0     # velocity defects are accelerations


# ------------------------------------------------------------------------------ data at any time
@dataclass(frozen=True)
class Targets:
    """Tracking targets at times t (P,): rotations (8, P) [rad] in the order of ``names``, grf (4, P) [N]."""

    t: np.ndarray
    names: tuple[str, ...]
    rotations: np.ndarray
    grf: np.ndarray


def targets_at(window: Window, rotations: tuple[str, ...], t: np.ndarray) -> Targets:
    coords = window.coordinates_at(t)
    rot = np.vstack([coords[name] for name in rotations])
    grf = []
    for side in FEET:
        g = window.grf_at(side, t)
        grf += [g.fx, g.fy]
    return Targets(np.asarray(t, float), tuple(rotations), rot, np.vstack(grf))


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


def fit_initial_state(plant: Plant, window: Window, smoothing: Optional[Smoothing],
                      fit: tuple[str, ...] = ("pelvis_ty", "pelvis_tilt", "mtp_angle_{trailing}",
                                              "speed:pelvis_tx", "speed:pelvis_ty", "speed:ankle_angle_{trailing}"),
                      regularization: float = 0.1) -> InitialState:
    """Paper §2's preliminary optimisation: the state at t = 0 - offsets of the ``fit`` coordinates
    (``speed:<name>`` for a velocity) from the data - whose contact forces match the measured GRF at
    heel contact; everything else stays the data's.  The viscous friction of the elements
    (a0 a6 = 205 N s/m each) turns a 1 cm/s error of a planted foot's IK velocity into ~100 N of
    shear, so the pelvis speeds are worth fitting too.  Pelvis height is bracketed first (total
    normal force = measured), then a bounded, regularised least-squares fit of the four GRF components."""
    lead = window.leading_leg
    trail = "r" if lead == "l" else "l"
    names = tuple(n.format(leading=lead, trailing=trail) for n in fit)
    unknown = [n for n in names if n.removeprefix("speed:") not in plant.pm.idx_q]
    if unknown:
        raise ValueError(f"initial_state.fit: unknown coordinates {unknown}")
    q_data, v_data, _ = (x[:, 0] for x in data_state(plant, window, [0.0]))
    exp = targets_at(window, ("pelvis_tilt",), np.array([0.0])).grf[:, 0]
    forces = plant.contact(smoothing).forces
    mu = np.ones(2)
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

    def resid(p):
        return np.concatenate([(grf(*state(p)) - exp) / scale, regularization * (p - centre) / reg_scale])

    bounds = np.array([FIT_BOUNDS.get(n, FIT_BOUNDS.get(_base(n), (-2.0, 2.0) if n.startswith("speed:")
                                                         else (-0.2, 0.2))) for n in names]).T + centre
    p0 = np.clip(centre, bounds[0] + 1e-9, bounds[1] - 1e-9)
    sol = least_squares(resid, p0, bounds=bounds, method="trf", xtol=1e-12, ftol=1e-12, max_nfev=2000)
    q0, v0 = state(sol.x)
    return InitialState(q0, v0, {n: float(x) for n, x in zip(names, sol.x)}, grf(q0, v0), exp)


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
    to the rear-foot (as OpenSim's ExternalLoads do, to calcn)."""
    model = plant.pm.model
    data = model.createData()
    grf = {s: window.grf_at(s, t) for s in FEET}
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
            g = np.asarray(forces(qq, v[:, k], np.ones(2))[1]).ravel()
            return g[1] + g[3] - target

        out[k] = brentq(gap, -0.1, 0.1, xtol=1e-6) if gap(-0.1) * gap(0.1) < 0 else (out[k - 1] if k else 0.0)
    out[0] = 0.0
    return out


def data_guess(plant: Plant, window: Window, t_points: np.ndarray, t_nodes: np.ndarray,
               init: InitialState, smoothing: Optional[Smoothing] = None) -> Guess:
    """The data as a first guess: kinematics from the splines (with the initial fit's offsets and a
    smooth pelvis-height correction so the contact carries the measured load), moments and pelvis
    residuals from inverse dynamics with the measured GRF."""
    from scipy.interpolate import make_smoothing_spline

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


# ------------------------------------------------------------------------------ the NLP
@dataclass
class NLP:
    """A built NLP: CasADi nlp dict + custom derivative functions, bounds, and how to (un)pack
    its scaled decision vector (block name -> (start, shape, scale))."""

    nlp: dict
    derivatives: dict
    x0: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    blocks: dict
    outputs: ca.Function  # x -> (grf (4, Pd), residual (nv, Pd)) at the dynamics points
    with_residuals: bool
    info: dict = field(default_factory=dict)

    def unpack(self, x: np.ndarray) -> dict:
        out = {}
        for name, (start, shape, scale) in self.blocks.items():
            n = shape[0] * shape[1]
            out[name] = np.asarray(x[start:start + n]).reshape(shape, order="F") * scale
        return out

    def pack(self, values: dict) -> np.ndarray:
        x = np.zeros(self.x0.shape)
        for name, (start, shape, scale) in self.blocks.items():
            n = shape[0] * shape[1]
            x[start:start + n] = (np.asarray(values[name], float) / scale).reshape(-1, order="F")
        return x


class TrackingProblem:
    """Eq. 3 for one subject's window: build NLPs for the homotopy stages."""

    def __init__(self, plant: Plant, window: Window, cfg: Problem, init: InitialState,
                 intervals: Optional[int] = None):
        self.plant, self.window, self.cfg, self.init = plant, window, cfg, init
        self.scheme: Scheme = get_scheme(cfg.mesh.scheme)
        self.T = window.window_s
        self.N = intervals or cfg.mesh.intervals
        self.t_points = self.scheme.times(self.T, self.N)
        self.P = len(self.t_points)
        self.dyn_idx = self.scheme.dynamics_points(self.N)
        self.Pd = len(self.dyn_idx)
        self.t_nodes = np.linspace(0.0, self.T, cfg.controls.nodes)
        self.L = linear_interpolation_matrix(self.t_nodes, self.t_points)
        tr = cfg.tracking
        self.rotations = tuple(tr.rotations)
        self.targets = targets_at(window, self.rotations, self.t_points)
        self.w_quad = self.scheme.quadrature(self.T, self.N)
        if np.any(np.delete(self.w_quad, self.dyn_idx) != 0):
            raise ValueError("the cost must live on the dynamics points")
        self.rot_weights = np.array([tr.rotation_weight.get(n, 1.0) for n in self.rotations])
        self.grf_weights = np.array([tr.grf_weight.get(c, 1.0) for c in GRF_CHANNELS])
        self.grf_scales = np.array([tr.shear_scale_N, tr.normal_scale_N] * 2)
        self.rot_scale = math.radians(tr.rotation_scale_deg)
        coords = window.coordinates_at(self.t_points)
        self.pelvis_targets = np.vstack([coords["pelvis_tx"], coords["pelvis_ty"] + init.offsets.get("pelvis_ty", 0.0)])

    # ------------------------------------------------------------------------------------- per point
    def _point_functions(self, smoothing: Smoothing):
        """point(z, w, theta) -> (dynamics residual / SCALE_RES (nv,), cost (1,)) and
        outputs(z, w, theta) -> (residual [N, N m] (nv,), grf (4,)).

        z = scaled (q, v, a) (3 nv,), w = scaled (interpolated moments (nu,), pelvis residuals (3,)),
        theta = (rotation targets (8,), GRF targets (4,), pelvis translation targets (2,), weight)."""
        pl, tr = self.plant, self.cfg.tracking
        nq, nu, nr = pl.nq, pl.nu, len(self.rotations)
        z = ca.SX.sym("z", 3 * nq)
        w = ca.SX.sym("w", nu + 3)
        th = ca.SX.sym("theta", nr + 4 + 2 + 1)
        q, v, a = z[:nq], z[nq:2 * nq], z[2 * nq:] * SCALE_A
        u, r = w[:nu] * SCALE_U, w[nu:] * SCALE_R
        out = pl.residual_expr(q, v, a, u, ca.DM.ones(2), smoothing, r)
        idx = [pl.idx(n) for n in self.rotations]
        e_rot = (q[idx] - th[:nr]) / self.rot_scale
        e_grf = (out["grf"] - th[nr:nr + 4]) / ca.DM(self.grf_scales)
        cost = ca.dot(ca.DM(self.rot_weights), e_rot ** 2) + ca.dot(ca.DM(self.grf_weights), e_grf ** 2)
        if tr.pelvis_translation_weight > 0:
            e_p = (q[[pl.idx("pelvis_tx"), pl.idx("pelvis_ty")]] - th[nr + 4:nr + 6]) / tr.pelvis_translation_scale_m
            cost = cost + tr.pelvis_translation_weight * ca.sumsqr(e_p)
        cost = th[-1] * cost
        point = ca.Function("point", [z, w, th], [out["residual"] / SCALE_RES, cost], ["z", "w", "theta"], ["g", "phi"])
        outputs = ca.Function("point_out", [z, w, th], [out["residual"], out["grf"]], ["z", "w", "theta"],
                              ["residual", "grf"])
        return point, outputs

    def _layout(self, with_residuals: bool) -> dict:
        nq, nu, P, Pd, M = self.plant.nq, self.plant.nu, self.P, self.Pd, self.cfg.controls.nodes
        blocks, offset = {}, 0
        for name, shape, scale in (("q", (nq, P), 1.0), ("v", (nq, P), 1.0), ("a", (nq, Pd), SCALE_A),
                                   ("u", (nu, M), SCALE_U)) + ((("r", (3, Pd), SCALE_R),) if with_residuals else ()):
            blocks[name] = (offset, shape, scale)
            offset += shape[0] * shape[1]
        return blocks

    @staticmethod
    def _index(blocks: dict, name: str) -> np.ndarray:
        start, shape, _ = blocks[name]
        return start + np.arange(shape[0] * shape[1]).reshape(shape, order="F")

    def build(self, smoothing: Smoothing, with_residuals: bool, guess: Guess) -> NLP:
        import scipy.sparse as sps

        from .structured import PointwiseNLP

        pl, P, Pd, di = self.plant, self.P, self.Pd, self.dyn_idx
        nq, nu, M = pl.nq, pl.nu, self.cfg.controls.nodes
        blocks = self._layout(with_residuals)
        n_x = sum(shape[0] * shape[1] for _, shape, _ in blocks.values())
        iq, iv, ia, iu = (self._index(blocks, b) for b in ("q", "v", "a", "u"))
        zidx = np.vstack([iq[:, di], iv[:, di], ia])                       # (3 nq, Pd)

        # linear inputs: interpolated moments (scaled like u) and residuals
        rows, cols, vals = [], [], []
        nw = nu + 3
        for j, pj in enumerate(di):
            for k in np.flatnonzero(self.L[pj]):
                for m in range(nu):
                    rows.append(j * nw + m)
                    cols.append(iu[m, k])
                    vals.append(self.L[pj, k])
            if with_residuals:
                ir = self._index(blocks, "r")
                for m in range(3):
                    rows.append(j * nw + nu + m)
                    cols.append(ir[m, j])
                    vals.append(1.0)
        W = sps.coo_matrix((vals, (rows, cols)), shape=(nw * Pd, n_x))

        theta = np.vstack([self.targets.rotations[:, di], self.targets.grf[:, di], self.pelvis_targets[:, di],
                           (self.w_quad[di] / self.T)[None, :]])

        # linear constraints: the scheme's defects, from an SX evaluation (exactly linear)
        xs = ca.SX.sym("x", n_x)

        def blk(name):
            start, shape, scale = blocks[name]
            return ca.reshape(xs[start:start + shape[0] * shape[1]], *shape) * scale

        dfx = self.scheme.defects(blk("q"), blk("v"), blk("a"), self.T, self.N)
        scales = [1.0, SCALE_VDEF] * (len(dfx) // 2)
        defects = ca.vertcat(*[d / s for d, s in zip(dfx, scales)])
        D = _sx_to_sparse(ca.jacobian(defects, xs))

        # quadratic cost: moment rate and (stage 1) residual penalty, in scaled variables
        tr, hz = self.cfg.tracking, self.cfg.homotopy
        dt = self.t_nodes[1] - self.t_nodes[0]
        Dr = sps.diags([-np.ones(M - 1), np.ones(M - 1)], [0, 1], shape=(M - 1, M))
        coef = 2 * tr.moment_rate_weight * dt / self.T * (SCALE_U / (dt * tr.moment_rate_scale_Nm_per_s)) ** 2
        Qu = coef * (Dr.T @ Dr)
        Q = sps.lil_matrix((n_x, n_x))
        for m in range(nu):
            cols_m = iu[m]
            Q[np.ix_(cols_m, cols_m)] = Qu.toarray()
        if with_residuals:
            ir = self._index(blocks, "r")
            wr = 2 * hz.residual_weight * (self.w_quad[di] / self.T) * (SCALE_R / hz.residual_scale_N) ** 2
            for m in range(3):
                for j in range(Pd):
                    Q[ir[m, j], ir[m, j]] = wr[j]
        point, outputs = self._point_functions(smoothing)
        structured = PointwiseNLP(point, zidx, W.tocsr(), theta, D, Q.tocsr(), np.zeros(n_x), n_x)
        nlp_dict, derivatives = structured.build()

        # outputs at the dynamics points (for reports)
        x = nlp_dict["x"]
        Z = ca.reshape(x[zidx.ravel(order="F").tolist()], 3 * nq, Pd)
        from .structured import _dm

        Wx = ca.reshape(ca.mtimes(_dm(W), x), nw, Pd)
        res_o, grf_o = outputs.map(Pd, "serial")(Z, Wx, ca.DM(theta))
        out_fn = ca.Function("outputs", [x], [grf_o, res_o], ["x"], ["grf", "residual"])

        lbx, ubx = np.full(n_x, -np.inf), np.full(n_x, np.inf)
        model = pl.pm.model

        def set_bounds(name, lo, hi, cols=slice(None)):
            idx = self._index(blocks, name)[:, cols]
            scale = blocks[name][2]
            lo_arr = np.broadcast_to(np.asarray(lo, float).reshape(-1, 1) if np.ndim(lo) else lo, idx.shape)
            hi_arr = np.broadcast_to(np.asarray(hi, float).reshape(-1, 1) if np.ndim(hi) else hi, idx.shape)
            lbx[idx] = lo_arr / scale
            ubx[idx] = hi_arr / scale

        set_bounds("q", model.lowerPositionLimit, model.upperPositionLimit)
        set_bounds("v", -50.0, 50.0)
        set_bounds("u", -self.cfg.controls.bound_Nm, self.cfg.controls.bound_Nm)
        set_bounds("q", self.init.q, self.init.q, cols=slice(0, 1))
        set_bounds("v", self.init.v, self.init.v, cols=slice(0, 1))
        n_g = nlp_dict["g"].shape[0]
        nlp = NLP(nlp_dict, derivatives, np.zeros(n_x), lbx, ubx, np.zeros(n_g), np.zeros(n_g), blocks, out_fn,
                  with_residuals)
        values = {"q": guess.q, "v": guess.v, "a": guess.a[:, di], "u": guess.u}
        if with_residuals:
            values["r"] = guess.r[:, di]
        nlp.x0 = np.clip(nlp.pack(values), lbx, ubx)
        nlp.info = {"n_x": n_x, "n_g": n_g, "points": P, "dynamics_points": Pd}
        return nlp

    # -------------------------------------------------------------------------------------
    def cost_terms(self, nlp: NLP, x: np.ndarray) -> dict:
        """The objective's goals at x, evaluated in numpy from the solution (sums to the objective)."""
        vals = nlp.unpack(x)
        grf = np.asarray(nlp.outputs(x)[0])
        di, tr, hz = self.dyn_idx, self.cfg.tracking, self.cfg.homotopy
        w = self.w_quad[di] / self.T
        idx = [self.plant.idx(n) for n in self.rotations]
        e_rot = (vals["q"][idx][:, di] - self.targets.rotations[:, di]) / self.rot_scale
        e_grf = (grf - self.targets.grf[:, di]) / self.grf_scales[:, None]
        terms = {"rotations": float(w @ (self.rot_weights @ e_rot ** 2)),
                 "grf": float(w @ (self.grf_weights @ e_grf ** 2))}
        if tr.pelvis_translation_weight > 0:
            e_p = (vals["q"][[self.plant.idx("pelvis_tx"), self.plant.idx("pelvis_ty")]][:, di]
                   - self.pelvis_targets[:, di]) / tr.pelvis_translation_scale_m
            terms["pelvis_translation"] = float(tr.pelvis_translation_weight * w @ (e_p ** 2).sum(0))
        dt = self.t_nodes[1] - self.t_nodes[0]
        rate = np.diff(vals["u"], axis=1) / dt / tr.moment_rate_scale_Nm_per_s
        terms["moment_rate"] = float(tr.moment_rate_weight * (rate ** 2).sum() * dt / self.T)
        if "r" in vals:
            terms["residuals"] = float(hz.residual_weight * w @ ((vals["r"] / hz.residual_scale_N) ** 2).sum(0))
        return terms

    def guess_from_solution(self, nlp: NLP, x: np.ndarray, source: str) -> Guess:
        vals = nlp.unpack(x)
        a = np.zeros((self.plant.nq, self.P))
        a[:, self.dyn_idx] = vals["a"]
        if self.Pd < self.P:
            a[:, 0] = vals["a"][:, 0]
        r = np.zeros((3, self.P))
        if "r" in vals:
            r[:, self.dyn_idx] = vals["r"]
        return Guess(self.t_points, vals["q"], vals["v"], a, vals["u"], r, source)


def resample_guess(guess: Guess, t_new: np.ndarray, source: str) -> Guess:
    """A guess on other collocation points (mesh refinement): cubic Hermite for q (with v) and v
    (with a), linear for a and residuals; the moment nodes do not depend on the mesh."""
    from scipy.interpolate import CubicHermiteSpline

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
    from .simulate import Simulator

    sim = Simulator(plant, t_nodes, smoothing, rtol=1e-7, atol=1e-9, substeps=20)
    tr = sim.run(q0, v0, u, (1.0, 1.0))
    if not tr.success:
        raise RuntimeError("forward simulation for the guess failed")
    ode = plant.ode(smoothing)
    U = np.vstack([np.interp(tr.t, t_nodes, row) for row in u])
    xdot = np.asarray(ode.map(len(tr.t))(np.vstack([tr.q, tr.v]), U, np.ones((2, len(tr.t))))[0])
    acc = xdot[plant.nq:]
    from scipy.interpolate import CubicHermiteSpline

    q = CubicHermiteSpline(tr.t, tr.q, tr.v, axis=1)(t_points)
    v = CubicHermiteSpline(tr.t, tr.v, acc, axis=1)(t_points)
    a = np.vstack([np.interp(t_points, tr.t, row) for row in acc])
    return Guess(np.asarray(t_points), q, v, a, np.asarray(u, float).copy(), np.zeros((3, len(t_points))), source)


def _sx_to_sparse(J: ca.SX):
    """A constant SX matrix as a scipy sparse matrix."""
    import scipy.sparse as sps

    Jd = ca.evalf(J)
    r, c = Jd.sparsity().get_triplet()
    return sps.csr_matrix((np.asarray(Jd.nonzeros(), float), (r, c)), shape=Jd.shape)


class SampleCost:
    """Eq. 3 on the data samples of a simulated trajectory - the paper's own objective (§2: squared
    errors at the 20 resampled points over 0-0.19 s) with this problem's weights and scales, as a
    mean over the samples so its size matches the collocation objective's tracking terms.

    Used by the swarm (single shooting) and to judge IPOPT and swarm solutions by one yardstick."""

    def __init__(self, plant: Plant, window: Window, cfg: Problem):
        tr = cfg.tracking
        self.plant = plant
        self.t = window.times
        self.rotations = tuple(tr.rotations)
        tg = targets_at(window, self.rotations, self.t)
        self.rot_target, self.grf_target = tg.rotations, tg.grf
        self.idx = [plant.idx(n) for n in self.rotations]
        self.rot_w = np.array([tr.rotation_weight.get(n, 1.0) for n in self.rotations])
        self.grf_w = np.array([tr.grf_weight.get(c, 1.0) for c in GRF_CHANNELS])
        self.grf_s = np.array([tr.shear_scale_N, tr.normal_scale_N] * 2)
        self.rot_s = math.radians(tr.rotation_scale_deg)

    def __call__(self, q: np.ndarray, grf: np.ndarray) -> tuple[float, dict]:
        """q (nq, 20) [rad], grf (4, 20) [N] at the samples -> (cost, max |error| per group)."""
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(grf))):
            return float("inf"), {"rotation_deg": float("inf"), "shear_N": float("inf"), "normal_N": float("inf")}
        e_rot = q[self.idx] - self.rot_target
        e_grf = grf - self.grf_target
        cost = float(np.mean(self.rot_w @ (e_rot / self.rot_s) ** 2) + np.mean(self.grf_w @ (e_grf / self.grf_s[:, None]) ** 2))
        worst = {"rotation_deg": float(np.degrees(np.abs(e_rot).max())),
                 "shear_N": float(np.abs(e_grf[[0, 2]]).max()), "normal_N": float(np.abs(e_grf[[1, 3]]).max())}
        return cost, worst
