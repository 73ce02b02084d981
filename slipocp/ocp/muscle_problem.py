"""The dry tracking problem (paper eq. 3) with the legs driven by muscles (issue 27): the same goals,
mesh, quadrature and initial state as :class:`slipocp.ocp.problem.TrackingProblem`, whose data it
reuses, but the controls are the muscles' excitations and the dynamics carry their activations.

Decision variables on the torque problem's mesh (Radau IIA, P points, Pd dynamics points):
q, v, a (the transcription's), the 7 joint-moment nodes u (lumbar: the model's own actuator;
hips/knees/ankles: reserves), the excitation nodes e (nm, 20) - piecewise linear like the paper's
moments - their values e_j at the dynamics points (tied to the nodes by linear rows, because the
activation dynamics are nonlinear in e and the point function may only take z_j nonlinearly),
activations a_m (nm, P) and their rates (nm, Pd); with a compliant tendon also F~_T (nm, P) and
dF~_T/dt (nm, Pd) (De Groote et al. 2016's implicit formulation with tendon force as the state).

Constraints at every dynamics point: inverse dynamics = r^T F + B u + non-muscle passive + contact
(:meth:`slipocp.muscles.plant.MusclePlant.residual_expr`); da/dt = f_act(e, a) (De Groote 2016); the
compliant tendon's equilibrium; -1 <= v~_M <= 1 (the force-velocity curve's domain).  Linear rows: the scheme's defects for (q, v, a), Radau's first-order
defects for a_m (and F~_T) with the same tableau, e_j = (L e)_j, and a_m(0) = e_m(0) (activations at heel
contact in equilibrium with the excitations: the window does not see the excitation history before it).

Cost = the torque problem's tracking goals + effort (1/T) int sum_m a_m^2 dt x ``effort_weight``
(Anderson & Pandy 2001) at the points, + quadratic terms in the nodes: the moment-rate regulariser
on all 7 joint moments, the reserves' size (1/T) int sum (r / scale)^2 dt x ``reserve_weight``
(:class:`slipocp.ocp.goals.MomentMagnitude`, exact), an excitation-rate regulariser.

One IPOPT solve on the final mesh, started from a converged torque-driven solution (its states, a
static optimisation of the activations - :func:`static_activations` - and the excitations that
the activation dynamics need for them): the homotopy that the torque problem needs to leave the
"flying" minimum is already behind that start.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import casadi as ca
import numpy as np
import scipy.sparse as sps
from scipy.optimize import lsq_linear

from slipocp.codegen.structured import PointwiseNLP, dm
from slipocp.config import Problem, Smoothing
from slipocp.conventions import DRY
from slipocp.model.controls import interpolate_moments, linear_interpolation_matrix
from slipocp.model.passive import double_exponential_np
from slipocp.muscles.plant import MUSCLE_PASSIVE_ROWS, MusclePlant
from slipocp.ocp import goals as G
from slipocp.ocp.problem import NLP, SCALE_RES, SCALE_U, TrackingProblem
from slipocp.ocp.transcription import SCALE_A, Transcription

#: activation rates and tendon-force rates are decision variables x this [1/s]; the activation-dynamics
#: residual is divided by it (O(1) for IPOPT)
SCALE_ADOT = 10.0
SCALE_FTDOT = 10.0
#: the normalised fibre velocity stays in the force-velocity curve's domain (OpenSim: "Domain: [-1, 1]"); the
#: compliant tendon's first solve used the curve far beyond it (v~ up to 3), which its explicit replay cannot
VT_BOUND = 1.0

_MEMO: dict = {}


@dataclass
class MuscleGuess:
    """A start of the muscle problem on its points: states q, v, a (nq, P), joint-moment nodes u (7, M),
    excitation nodes e (nm, M), activations act (nm, P), [tendon forces ft (nm, P)]."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    e: np.ndarray
    act: np.ndarray
    ft: Optional[np.ndarray] = None
    source: str = ""
    #: per-point reserves (n_reserve, Pd) of the first stage, when known
    rr: Optional[np.ndarray] = None


class MuscleTrackingProblem(TrackingProblem):
    """Eq. 3 driven by muscles on one mesh (the torque problem's mesh, goals and targets)."""

    def __init__(self, plant: MusclePlant, window, cfg: Problem, init, intervals: Optional[int] = None):
        super().__init__(plant, window, cfg, init, intervals)
        self.mc = cfg.muscles
        self.nm = plant.nm
        self.compliant = plant.n_fibre > 0
        self.reserve_rows = [plant.actuated.index(j) for j in plant.reserve_joints]
        self.reserve_goal = G.MomentMagnitude(self.mc.reserve_weight, self.mc.reserve_scale_Nm)
        self.excitation_rate = G.MomentRate(self.mc.excitation_rate_weight, self.mc.excitation_rate_scale_per_s)

    # ------------------------------------------------------------------------------------ layout
    def transcription(self, with_residuals: bool = False) -> Transcription:
        """``with_residuals``: the first stage's per-point reserve moments ``rr`` (n_reserve, Pd) beside the
        node reserves (a homotopy device, like the torque problem's pelvis residuals: any start is then
        feasible at every point; the second stage removes them)."""
        nm, M, P, Pd = self.nm, self.cfg.controls.nodes, self.P, self.Pd
        extra = [("u", (self.plant.nu, M), SCALE_U), ("e", (nm, M), 1.0), ("act", (nm, P), 1.0),
                 ("adot", (nm, Pd), SCALE_ADOT), ("ept", (nm, Pd), 1.0)]
        if self.compliant:
            extra += [("ft", (nm, P), 1.0), ("ftdot", (nm, Pd), SCALE_FTDOT)]
        if with_residuals:
            extra.append(("rr", (len(self.reserve_rows), Pd), SCALE_U))
        return Transcription(self.scheme, self.T, self.N, self.plant.nq, extra)

    def _z_index(self, tx: Transcription) -> np.ndarray:
        di = self.dyn_idx
        rows = [tx.point_states(), tx.index("act")[:, di], tx.index("ept"), tx.index("adot")]
        if self.compliant:
            rows += [tx.index("ft")[:, di], tx.index("ftdot")]
        return np.vstack(rows)

    # ------------------------------------------------------------------------------------ point
    def _point_functions(self, smoothing: Smoothing):
        key = (id(self.plant), self.cfg.tracking.model_dump_json(), self.mc.model_dump_json(),
               smoothing.model_dump_json())
        hit = _MEMO.get(key)
        if hit is None or hit[0] is not self.plant:
            hit = (self.plant, *self._make_point_functions(smoothing))
            _MEMO[key] = hit
            while len(_MEMO) > 4:
                _MEMO.pop(next(iter(_MEMO)))
        return hit[1], hit[2]

    def _make_point_functions(self, smoothing: Smoothing):
        """point(z, w, theta) -> (residuals, cost); outputs(z, w, theta) -> (residual, grf, cop_x,
        muscle forces F (nm,), muscle moments tau (nv,)).  z = (q, v, a/10, act, e_j, adot/10
        [, F~_T, dF~_T/dt / 10]), w = (joint moments u, per-point reserves rr) / 100."""
        pl, nq, nm, nu, nr = self.plant, self.plant.nq, self.nm, self.plant.nu, len(self.reserve_rows)
        sizes = [g.n_targets for g in self.goals]
        nz = 3 * nq + 3 * nm + (2 * nm if self.compliant else 0)
        z = ca.SX.sym("z", nz)
        w = ca.SX.sym("w", nu + nr)
        th = ca.SX.sym("theta", sum(sizes) + 1)
        q, v, a = z[:nq], z[nq:2 * nq], z[2 * nq:3 * nq] * SCALE_A
        o = 3 * nq
        act, e, adot = z[o:o + nm], z[o + nm:o + 2 * nm], z[o + 2 * nm:o + 3 * nm] * SCALE_ADOT
        ft = ftdot = None
        if self.compliant:
            ft, ftdot = z[o + 3 * nm:o + 4 * nm], z[o + 4 * nm:o + 5 * nm] * SCALE_FTDOT
        Br = np.zeros((nu, nr))
        Br[self.reserve_rows, np.arange(nr)] = 1.0
        u = (w[:nu] + ca.mtimes(ca.DM(Br), w[nu:])) * SCALE_U
        out = pl.residual_expr(q, v, a, act, u, ca.DM(DRY), smoothing, ft, ftdot)
        g = [out["residual"] / SCALE_RES, (adot - pl.muscles.activation_rate(e, act)) / SCALE_ADOT]
        if self.compliant:
            g.append(out["muscle"]["residual"])
        g.append(out["muscle"]["vt"])   # inequality rows: the fibre velocity within f_V's domain [-1, 1]
        offsets = np.concatenate([[0], np.cumsum(sizes)])
        targets = [th[int(a0):int(a0) + n] for a0, n in zip(offsets[:-1], sizes)]
        cost = th[-1] * (G.total(self.goals, q, out["grf"], targets, out["cop_x"])
                         + self.mc.effort_weight * ca.sumsqr(act))
        point = ca.Function("muscle_point", [z, w, th], [ca.vertcat(*g), cost], ["z", "w", "theta"], ["g", "phi"])
        m = out["muscle"]
        outputs = ca.Function("muscle_point_out", [z, w, th],
                              [out["residual"], out["grf"], out["cop_x"], m["force"], m["tau"], m["lt"], m["vt"]],
                              ["z", "w", "theta"], ["residual", "grf", "cop_x", "F", "tau", "lt", "vt"])
        return point, outputs

    # ------------------------------------------------------------------------------ linear parts
    def _linear_rows(self, tx: Transcription) -> sps.csr_matrix:
        """The scheme's defects for (q, v, a), Radau's first-order defects for the activations (and
        tendon forces), and the excitation at each dynamics point = the nodes' interpolant."""
        xs = ca.SX.sym("x", tx.n_x)
        rows = [tx.defect_matrix()]
        pairs = [("act", "adot")] + ([("ft", "ftdot")] if self.compliant else [])
        s = self.scheme.per_interval
        for state, rate in pairs:
            y, ydot = tx.symbolic(xs, state), tx.symbolic(xs, rate)
            d = self.scheme.defects(y, y, ydot, self.T, self.N)[s * self.nm * self.N:]   # the first-order half
            J = ca.evalf(ca.jacobian(d, xs))
            r, c = J.sparsity().get_triplet()
            rows.append(sps.csr_matrix((np.asarray(J.nonzeros(), float), (r, c)), shape=J.shape))
        ie, ip = tx.index("e"), tx.index("ept")
        Ld = self.L[self.dyn_idx]
        link = sps.lil_matrix((self.nm * self.Pd, tx.n_x))
        for j in range(self.Pd):
            for m in range(self.nm):
                row = j * self.nm + m
                link[row, ip[m, j]] = 1.0
                for k in np.flatnonzero(Ld[j]):
                    link[row, ie[m, k]] = -Ld[j, k]
        rows.append(link.tocsr())
        # the activations at heel contact are in equilibrium with the excitations there (a(0) = e(0)): the
        # window cannot see the excitation history before t = 0, and a free a(0) was spent as force at no
        # excitation cost (trailing-leg antagonists at a = 1 decaying over the first 60 ms)
        start = sps.lil_matrix((self.nm, tx.n_x))
        ia = tx.index("act")
        for m in range(self.nm):
            start[m, ia[m, 0]] = 1.0
            start[m, ie[m, 0]] = -1.0
        rows.append(start.tocsr())
        return sps.vstack(rows).tocsr()

    def _quadratic(self, tx: Transcription) -> sps.csr_matrix:
        M, dt, T = self.cfg.controls.nodes, self.dt_nodes, self.T
        Q0 = self._node_quadratic(tx, M, dt, T)
        if "rr" not in tx.blocks:
            return Q0
        ir = tx.index("rr")
        wr = 2 * self.mc.reserve_weight * (self.w_quad[self.dyn_idx] / T) / self.mc.reserve_scale_Nm ** 2 * SCALE_U ** 2
        d = np.zeros(tx.n_x)
        for k in range(ir.shape[0]):
            d[ir[k]] = wr
        return (Q0 + sps.diags(d)).tocsr()

    def _node_quadratic(self, tx: Transcription, M: int, dt: float, T: float) -> sps.csr_matrix:
        Q = sps.lil_matrix((tx.n_x, tx.n_x))
        iu, ie = tx.index("u"), tx.index("e")
        Hr = self.moment_rate.hessian(M, dt, T) * SCALE_U ** 2
        factors = self.moment_rate.factors(self.plant.nu)
        Hres = self.reserve_goal.hessian(M, dt, T) * SCALE_U ** 2 if self.reserve_goal.weight > 0 else 0.0
        for k in range(self.plant.nu):
            Q[np.ix_(iu[k], iu[k])] = factors[k] * Hr + (Hres if k in self.reserve_rows else 0.0)
        if self.excitation_rate.weight > 0:
            He = self.excitation_rate.hessian(M, dt, T)
            for m in range(self.nm):
                Q[np.ix_(ie[m], ie[m])] = He
        return Q.tocsr()

    def _muscle_bounds(self, tx: Transcription) -> tuple[np.ndarray, np.ndarray]:
        model = self.plant.pm.model
        lo, hi = self.mc.min_excitation, self.mc.max_excitation
        b = (tx.bounds().set("q", model.lowerPositionLimit, model.upperPositionLimit).set("v", -50.0, 50.0)
             .set("u", -self.cfg.controls.bound_Nm, self.cfg.controls.bound_Nm)
             .set("e", lo, hi).set("ept", lo, hi).set("act", lo, hi).set("adot", -1e3, 1e3)
             .pin_initial_state(self.init.q, self.init.v))
        for k in self.reserve_rows:
            b.lbx[tx.index("u")[k]] = -self.mc.reserve_bound_Nm / SCALE_U
            b.ubx[tx.index("u")[k]] = self.mc.reserve_bound_Nm / SCALE_U
        if self.compliant:
            b.set("ft", 0.0, 5.0).set("ftdot", -200.0, 200.0)   # Moco's F~_T range [0, 5]
        if "rr" in tx.blocks:
            b.set("rr", -self.cfg.controls.bound_Nm, self.cfg.controls.bound_Nm)
        return b.arrays()

    # ------------------------------------------------------------------------------------- build
    def build(self, smoothing: Smoothing, with_residuals: bool = False, guess: Optional[MuscleGuess] = None) -> NLP:
        di = self.dyn_idx
        tx = self.transcription(with_residuals)
        zidx = self._z_index(tx)
        parts = [("u", self.L[di])] + ([("rr", np.eye(self.Pd))] if with_residuals else [])
        W = tx.point_inputs(parts, width=self.plant.nu + len(self.reserve_rows))
        theta = np.vstack([t[:, di] for t in self.goal_targets] + [(self.w_quad[di] / self.T)[None, :]])
        point, outputs = self._point_functions(smoothing)
        D = self._linear_rows(tx)
        structured = PointwiseNLP(point, zidx, W, theta, D, self._quadratic(tx), np.zeros(tx.n_x), tx.n_x)
        nlp_dict, derivatives = structured.build()
        x = nlp_dict["x"]
        Z = ca.reshape(x[zidx.ravel(order="F").tolist()], zidx.shape[0], self.Pd)
        Wx = ca.reshape(ca.mtimes(dm(W), x), self.plant.nu + len(self.reserve_rows), self.Pd)
        outs = outputs.map(self.Pd, "serial")(Z, Wx, ca.DM(theta))
        out_fn = ca.Function("outputs", [x], [outs[1], outs[0], outs[2], outs[3], outs[4], outs[5], outs[6]],
                             ["x"], ["grf", "residual", "cop_x", "F", "tau", "lt", "vt"])
        lbx, ubx = self._muscle_bounds(tx)
        n_g = nlp_dict["g"].shape[0]
        lbg, ubg = np.zeros(n_g), np.zeros(n_g)
        ng = point.size1_out(0)
        for j in range(self.Pd):   # the last nm rows of every point: -1 <= v~ <= 1 (De Groote's / Moco's domain)
            lbg[j * ng + ng - self.nm:(j + 1) * ng] = -VT_BOUND
            ubg[j * ng + ng - self.nm:(j + 1) * ng] = VT_BOUND
        nlp = NLP(nlp_dict, derivatives, np.zeros(tx.n_x), lbx, ubx, lbg, ubg, tx, out_fn, with_residuals)
        if guess is not None:
            vals = self._values(guess)
            if with_residuals:
                vals["rr"] = guess.rr if guess.rr is not None else np.zeros((len(self.reserve_rows), self.Pd))
            nlp.x0 = np.clip(nlp.pack(vals), lbx, ubx)
        nlp.info = {"n_x": tx.n_x, "n_g": n_g, "points": self.P, "dynamics_points": self.Pd, "muscles": self.nm}
        return nlp

    def _values(self, g: MuscleGuess) -> dict:
        di = self.dyn_idx
        adot = self.scheme.accelerations(self.t_points, g.act)
        vals = {"q": g.q, "v": g.v, "a": g.a[:, di], "u": g.u, "e": g.e, "act": g.act, "adot": adot,
                "ept": interpolate_moments(self.t_nodes, g.e, self.t_points[di])}
        if self.compliant:
            vals["ft"] = g.ft
            vals["ftdot"] = self.scheme.accelerations(self.t_points, g.ft)
        return vals

    # ------------------------------------------------------------------------------------ results
    def cost_terms(self, nlp: NLP, x: np.ndarray) -> dict:
        vals = nlp.unpack(x)
        di = self.dyn_idx
        w = self.w_quad[di] / self.T
        terms = self.tracking_terms(nlp, x, vals)
        terms["effort"] = float(self.mc.effort_weight * w @ (vals["act"][:, di] ** 2).sum(0))
        terms["moment_rate"] = self.moment_rate.value(vals["u"], self.dt_nodes, self.T)
        terms["reserves"] = self.reserve_goal.value(vals["u"][self.reserve_rows], self.dt_nodes, self.T)
        terms["excitation_rate"] = self.excitation_rate.value(vals["e"], self.dt_nodes, self.T)
        if "rr" in vals:
            terms["point_reserves"] = float(self.mc.reserve_weight * w @ ((vals["rr"] / self.mc.reserve_scale_Nm) ** 2).sum(0))
        return terms

    def muscle_outputs(self, nlp: NLP, x: np.ndarray) -> dict:
        """At the dynamics points: muscle forces F (nm, Pd), muscle moments tau (nv, Pd), l~, v~."""
        out = nlp.outputs(x)
        return {"F": np.asarray(out[3]), "tau": np.asarray(out[4]), "lt": np.asarray(out[5]), "vt": np.asarray(out[6])}


# ------------------------------------------------------------------------------- the start
def anderson_muscle_part(plant: MusclePlant, q: np.ndarray) -> np.ndarray:
    """The passive moments (nv, n) the muscle fibres replace: Anderson's double exponentials of the
    subject's passive model at hips, knees, ankles (no damping), zero where joint_passive is ``full``."""
    out = np.zeros_like(q)
    p = plant.subject.passive
    if plant.cfg.joint_passive == "full" or p.model != "anderson1999":
        return out
    for row in MUSCLE_PASSIVE_ROWS:
        pattern = {"hip": "hip_flexion_{s}", "knee": "knee_angle_{s}", "ankle": "ankle_angle_{s}"}[row]
        for s in ("l", "r"):
            i = plant.idx(pattern.format(s=s))
            out[i] = double_exponential_np(q[i], 0.0, getattr(p, row))
    return out


def static_activations(plant: MusclePlant, q: np.ndarray, v: np.ndarray, tau_needed: np.ndarray,
                       reserve_cost: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Static optimisation at each sample (columns): activations in [min, max] excitation and reserve
    moments r with r^T F(a) + r = ``tau_needed`` (nv, n) at the muscle-driven joints and the least
    sum a^2 + reserve_cost sum r^2 [1/(N m)^2] (rigid tendon, the fibres' passive force included, so the
    moment is affine in a: a bounded linear least-squares problem, the equality weighted 1e3).
    Returns (act (nm, n), reserves (n_reserve, n))."""
    nm, n, nq = plant.nm, q.shape[1], plant.nq
    lo, hi = plant.cfg.min_excitation, plant.cfg.max_excitation
    rows = [plant.idx(j) for j in plant.reserve_joints]
    nr = len(rows)
    m0 = plant.muscle_moments_at(q, v, np.zeros((nm, n)))
    m1 = plant.muscle_moments_at(q, v, np.ones((nm, n)))
    F1 = m1["force"] - m0["force"]                               # force per unit activation
    R = np.asarray(plant.geometry.moment_arm.map(n)(q))          # (nm, nq n)
    act, res = np.zeros((nm, n)), np.zeros((nr, n))
    w = 1e3
    for k in range(n):
        A = (R[:, k * nq:(k + 1) * nq].T * F1[:, k])[rows]       # d tau / d a at the muscle-driven joints
        b = tau_needed[rows, k] - m0["tau"][rows, k]
        K = np.block([[w * A, w * np.eye(nr)], [np.eye(nm), np.zeros((nm, nr))],
                      [np.zeros((nr, nm)), np.sqrt(reserve_cost) * np.eye(nr)]])
        rhs = np.concatenate([w * b, np.zeros(nm + nr)])
        sol = lsq_linear(K, rhs, bounds=(np.r_[np.full(nm, lo), np.full(nr, -np.inf)],
                                          np.r_[np.full(nm, hi), np.full(nr, np.inf)]))
        act[:, k], res[:, k] = sol.x[:nm], sol.x[nm:]
    return act, res


def excitations_for(plant: MusclePlant, t: np.ndarray, act: np.ndarray) -> np.ndarray:
    """Excitations (nm, n) whose activation dynamics give ``act`` (nm, n) at times t: per sample the
    root in e of f_act(e, a) = da/dt (da/dt by finite differences), clipped to the excitation bounds."""
    lo, hi = plant.cfg.min_excitation, plant.cfg.max_excitation
    adot = np.gradient(act, t, axis=1)
    e = ca.SX.sym("e")
    a = ca.SX.sym("a")
    r = ca.SX.sym("r")
    f = ca.Function("f", [e, a, r], [plant.muscles.activation_rate(e, a) - r])
    root = ca.rootfinder("e_of_adot", "newton", ca.Function("g", [e, ca.vertcat(a, r)], [f(e, a, r)]),
                         {"abstol": 1e-10, "max_iter": 50, "error_on_fail": False})
    out = np.empty_like(act)
    for idx in np.ndindex(act.shape):
        out[idx] = float(root(act[idx], ca.vertcat(act[idx], adot[idx])))
    return np.clip(out, lo, hi)


def activation_replay(plant: MusclePlant, t_nodes: np.ndarray, e_nodes: np.ndarray, a0: np.ndarray,
                      t_out: np.ndarray) -> np.ndarray:
    """Activations (nm, len(t_out)) of the activation dynamics from a0 under the piecewise-linear
    excitation nodes e_nodes (nm, M) (CVODES)."""
    nm, M = plant.nm, len(t_nodes)
    dt = float(t_nodes[1] - t_nodes[0])
    a, t = ca.SX.sym("a", nm), ca.SX.sym("t")
    E = ca.SX.sym("E", nm, M)
    hat = ca.vertcat(*[ca.fmax(0, 1 - ca.fabs(t - tk) / dt) for tk in t_nodes])
    f = plant.muscles.activation_rate(ca.mtimes(E, hat), a)
    out_t = np.asarray(t_out, float)
    later = out_t[out_t > 0]
    F = ca.integrator("activations", "cvodes", {"x": a, "t": t, "p": ca.vec(E), "ode": f}, 0.0, later,
                      {"abstol": 1e-10, "reltol": 1e-8})
    X = np.asarray(F(x0=a0, p=ca.vec(ca.DM(e_nodes)))["xf"])
    return np.hstack([np.asarray(a0, float).reshape(nm, 1), X]) if len(later) < len(out_t) else X


def muscle_guess(plant: MusclePlant, tp: MuscleTrackingProblem, t_points: np.ndarray, q: np.ndarray,
                 v: np.ndarray, a: np.ndarray, u_torque: np.ndarray, source: str) -> MuscleGuess:
    """A start from a torque-driven solution (states on this problem's points, moment nodes u_torque
    (7, M)) that satisfies every constraint of the first stage: the muscle-driven joints need u +
    Anderson's muscle part of the passive moments; a static optimisation gives activations, the inverse
    activation dynamics their excitations, fitted by the piecewise-linear nodes; the activations are
    then *replayed* from those nodes (consistent with their dynamics) and the per-point reserves take
    the rest of each joint's moment (the first stage drives them to zero)."""
    U = interpolate_moments(tp.t_nodes, u_torque, t_points)
    tau = np.zeros((plant.nv, len(t_points)))
    for k, j in enumerate(plant.actuated):
        tau[plant.idx(j)] = U[k]
    tau += anderson_muscle_part(plant, q)
    mc = plant.cfg
    act_so, _ = static_activations(plant, q, v, tau, mc.reserve_weight / mc.reserve_scale_Nm ** 2 /
                                   max(mc.effort_weight, 1e-9))
    e_pts = excitations_for(plant, t_points, act_so)
    Lp = linear_interpolation_matrix(tp.t_nodes, t_points)
    e = np.clip(np.linalg.lstsq(Lp, e_pts.T, rcond=None)[0].T, mc.min_excitation, mc.max_excitation)
    act = np.clip(activation_replay(plant, tp.t_nodes, e, e[:, 0], t_points), mc.min_excitation,
                  mc.max_excitation)
    u = np.array(u_torque, float, copy=True)
    for j in plant.reserve_joints:
        u[plant.actuated.index(j)] = 0.0
    ft = None
    if plant.n_fibre:
        l_mt = np.asarray(plant.geometry.length.map(q.shape[1])(q))
        v_mt = np.stack([-np.asarray(plant.geometry.moment_arm(q[:, k])) @ v[:, k] for k in range(q.shape[1])], 1)
        ft = np.stack([plant.muscles.equilibrium_tendon_force(act[:, k], l_mt[:, k], v_mt[:, k])
                       for k in range(q.shape[1])], 1)
    di = tp.dyn_idx
    m = plant.muscle_moments_at(q[:, di], v[:, di], act[:, di], None if ft is None else ft[:, di])
    rr = np.vstack([tau[plant.idx(j), di] - m["tau"][plant.idx(j)] for j in plant.reserve_joints])
    return MuscleGuess(np.asarray(t_points), q, v, a, u, e, act, ft, source, rr)


@dataclass
class MuscleSolution:
    """A muscle-driven dry solution: the solver's trajectory, the control nodes (excitations e (nm, M),
    joint moments u (7, M): lumbar actuator + reserves), the muscle states at the points and at t = 0,
    the muscle forces and moments at the dynamics points, objective terms, solver record."""

    success: bool
    status: str
    t_nodes: np.ndarray
    e: np.ndarray
    u: np.ndarray
    q0: np.ndarray
    v0: np.ndarray
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    grf: np.ndarray
    act: np.ndarray
    ft: Optional[np.ndarray]
    t_dyn: np.ndarray
    forces: np.ndarray
    tau_muscles: np.ndarray
    lt: np.ndarray
    vt: np.ndarray
    objective: float
    terms: dict
    iterations: int
    wall_time_s: float
    record: dict = field(default_factory=dict)

    @property
    def muscle_state0(self) -> np.ndarray:
        return np.concatenate([self.act[:, 0]] + ([self.ft[:, 0]] if self.ft is not None else []))

    @property
    def controls(self) -> np.ndarray:
        """The replayed control nodes (nm + 7, M): excitations, then joint moments."""
        return np.vstack([self.e, self.u])
