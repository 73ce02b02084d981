"""The dry tracking problem (paper §2, eq. 3) transcribed by direct collocation: the NLP assembly.

Decision variables at the P collocation points of the chosen scheme: q, v (states), a
(accelerations, implicit dynamics), optional pelvis residual forces r (homotopy stage 1); plus
the paper's 140 moment parameters u (7 joints x 20 nodes over 0-0.19 s, linear interpolation).

Constraints: inverse dynamics = applied forces at every dynamics point,
    rnea(q, v, a, F_contact) - B u(t) - tau_passive(q, v) [- r] = 0,
the scheme's defects (:mod:`slipocp.ocp.transcription`), and the initial state fixed to the
preliminary fit (:func:`slipocp.ocp.guess.fit_initial_state`).  Pinning the whole initial state -
pose, joint velocities and pelvis velocities - to the data is what keeps the model from walking
at half speed when only the eight rotations are tracked.

Cost = eq. 3 as the sum of the goals of :mod:`slipocp.ocp.goals`, integrated over the window by the
scheme's quadrature (the paper sums over its 20 samples; the quadrature is the same sum on a finer
grid, the data's splines giving targets at every point) and divided by the window length, so J is
a mean.  Plus a small moment-rate regulariser and, in stage 1, the residual penalty.
:class:`SampleCost` evaluates the same goals on a simulated trajectory's data samples (shooting).

Scaling is declared beside each variable (STYLE 5): angles rad ~ 1, accelerations x 10,
moments and residuals x 100 N m; dynamics residuals are divided by 100 N (m); the scheme scales
its own defects.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import casadi as ca
import numpy as np
import scipy.sparse as sps

from slipocp.codegen.structured import HESSIANS, PointwiseNLP, dm
from slipocp.config import Problem, Smoothing
from slipocp.conventions import DRY, NORMAL_ROWS, SHEAR_ROWS
from slipocp.data import Window
from slipocp.data.targets import targets_at
from slipocp.model.controls import linear_interpolation_matrix, moment_nodes
from slipocp.model.plant import Plant
from slipocp.ocp import goals as G
from slipocp.ocp import stagewise
from slipocp.ocp.guess import Guess, InitialState
from slipocp.ocp.stagewise import StagewiseTranscription
from slipocp.ocp.transcription import SCALE_A, Scheme, Transcription, get_scheme

SCALE_U = 100.0       # N m
SCALE_R = 100.0       # N
SCALE_RES = 100.0     # N, N m (dynamics residual)

#: (id(plant), tracking, smoothing) -> (plant, point, outputs): see TrackingProblem._point_functions
_POINT_MEMO: dict = {}


# ------------------------------------------------------------------------------ the NLP
@dataclass
class NLP:
    """A built NLP: CasADi nlp dict + custom derivative functions, bounds, and the transcription
    whose layout (un)packs its scaled decision vector."""

    nlp: dict
    derivatives: dict
    x0: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    layout: Transcription
    outputs: Optional[ca.Function]  # x -> (grf (4, Pd), residual (nv, Pd)) at the dynamics points
    with_residuals: bool
    info: dict = field(default_factory=dict)

    @property
    def blocks(self) -> dict:
        """block name -> (start, shape, scale) of the decision vector."""
        return self.layout.blocks

    def unpack(self, x: np.ndarray) -> dict:
        return self.layout.unpack(x)

    def pack(self, values: dict) -> np.ndarray:
        return self.layout.pack(values)


class TrackingProblem:
    """Eq. 3 for one subject's window on one mesh: builds the NLPs of the homotopy stages."""

    def __init__(self, plant: Plant, window: Window, cfg: Problem, init: InitialState,
                 intervals: Optional[int] = None):
        self.plant, self.window, self.cfg, self.init = plant, window, cfg, init
        self.scheme: Scheme = get_scheme(cfg.mesh.scheme)
        self.T = window.window_s
        self.N = intervals or cfg.mesh.intervals
        self.mesh = Transcription(self.scheme, self.T, self.N, plant.nq)
        self.t_points, self.P, self.dyn_idx, self.Pd = self.mesh.t_points, self.mesh.P, self.mesh.dyn_idx, self.mesh.Pd
        self.t_nodes = moment_nodes(self.T, cfg.controls.nodes)
        self.dt_nodes = float(self.t_nodes[1] - self.t_nodes[0])
        self.L = linear_interpolation_matrix(self.t_nodes, self.t_points)
        self.w_quad = self.mesh.w_quad
        if np.any(np.delete(self.w_quad, self.dyn_idx) != 0):
            raise ValueError("the cost must live on the dynamics points")
        self.goals = G.tracking_goals(cfg.tracking, plant.pm.idx_q, plant.total_weight())
        self.moment_rate = G.MomentRate(cfg.tracking.moment_rate_weight, cfg.tracking.moment_rate_scale_Nm_per_s,
                                        cfg.tracking.moment_rate_factors(plant.actuated, window.leading_leg))
        self.moment_size = G.MomentMagnitude(cfg.tracking.moment_weight, cfg.tracking.moment_scale_Nm)
        self.residual_goal = G.PelvisResidual(cfg.homotopy.residual_weight, cfg.homotopy.residual_scale_N)
        #: the point Lagrangian's Hessian (slipocp.codegen.structured.HESSIANS); limited-memory IPOPT ignores it
        self.hessian = cfg.ipopt.hessian if cfg.ipopt.hessian in HESSIANS else "exact"
        self._stagewise_layouts: dict = {}
        self.goal_targets = goal_targets_at(self.goals, window, self.t_points, init.offsets.get("pelvis_ty", 0.0),
                                            cop_threshold_N(cfg, plant.total_weight()))

    # ------------------------------------------------------------------------------------- per point
    def _point_functions(self, smoothing: Smoothing):
        """The point functions of :meth:`_make_point_functions`, built once per plant, goals and
        smoothing: every homotopy stage (a new TrackingProblem, same point) reuses them, and with
        them the compiled code looked up by their graph (slipocp.codegen.structured) - the SX build of an
        89-element contact model and its serialization for the cache key are paid once per solve."""
        key = (id(self.plant), self.cfg.tracking.model_dump_json(), smoothing.model_dump_json())
        hit = _POINT_MEMO.get(key)
        if hit is None or hit[0] is not self.plant:
            hit = (self.plant, *self._make_point_functions(smoothing))
            _POINT_MEMO[key] = hit
            while len(_POINT_MEMO) > 4:  # a few plants/smoothings per process (continuation, studies)
                _POINT_MEMO.pop(next(iter(_POINT_MEMO)))
        return hit[1], hit[2], hit[3]

    def _make_point_functions(self, smoothing: Smoothing):
        """point(z, w, theta) -> (dynamics residual / SCALE_RES (nv,), cost (1,)),
        outputs(z, w, theta) -> (residual [N, N m] (nv,), grf (4,), cop_x (2,) [m]) and
        lsq(z, w, theta) -> e with e' e = cost (the tracking goals' least-squares residuals).

        z = scaled (q, v, a) (3 nv,), w = scaled (interpolated moments (nu,), pelvis residuals (3,)),
        theta = (each goal's targets stacked, quadrature weight / T)."""
        pl = self.plant
        nq, nu = pl.nq, pl.nu
        sizes = [g.n_targets for g in self.goals]
        z = ca.SX.sym("z", 3 * nq)
        w = ca.SX.sym("w", nu + 3)
        th = ca.SX.sym("theta", sum(sizes) + 1)
        q, v, a = z[:nq], z[nq:2 * nq], z[2 * nq:] * SCALE_A
        u, r = w[:nu] * SCALE_U, w[nu:] * SCALE_R
        out = pl.residual_expr(q, v, a, u, ca.DM(DRY), smoothing, r)
        offsets = np.concatenate([[0], np.cumsum(sizes)])
        targets = [th[int(o):int(o) + n] for o, n in zip(offsets[:-1], sizes)]
        cost = th[-1] * G.total(self.goals, q, out["grf"], targets, out["cop_x"])
        point = ca.Function("point", [z, w, th], [out["residual"] / SCALE_RES, cost], ["z", "w", "theta"], ["g", "phi"])
        outputs = ca.Function("point_out", [z, w, th], [out["residual"], out["grf"], out["cop_x"]], ["z", "w", "theta"],
                              ["residual", "grf", "cop_x"])
        # the cost as least squares (th[-1] = quadrature weight / T >= 0): e' e = cost, for a Gauss-Newton Hessian
        e = ca.sqrt(th[-1]) * ca.vertcat(*G.residuals(self.goals, q, out["grf"], targets, out["cop_x"]))
        lsq = ca.Function("point_lsq", [z, w, th], [e], ["z", "w", "theta"], ["e"])
        return point, outputs, lsq

    def transcription(self, with_residuals: bool) -> Transcription:
        """The stage's decision vector: q, v, a (the transcription's) + the 140 moment nodes u
        [+ the pelvis residual forces r at the dynamics points]."""
        extra = [("u", (self.plant.nu, self.cfg.controls.nodes), SCALE_U)]
        if with_residuals:
            extra.append(("r", (3, self.Pd), SCALE_R))
        return Transcription(self.scheme, self.T, self.N, self.plant.nq, extra)

    def _quadratic_cost(self, tx: Transcription, with_residuals: bool):
        """Q (n_x, n_x): the moment-rate goal's and the residual goal's exact Hessian in scaled variables."""
        M = self.cfg.controls.nodes
        Hu = self.moment_rate.hessian(M, self.dt_nodes, self.T) * SCALE_U ** 2
        iu = tx.index("u")
        Q = sps.lil_matrix((tx.n_x, tx.n_x))
        factors = self.moment_rate.factors(self.plant.nu)
        Hs = self.moment_size.hessian(M, self.dt_nodes, self.T) * SCALE_U ** 2 if self.moment_size.weight > 0 else 0.0
        for m in range(self.plant.nu):
            Q[np.ix_(iu[m], iu[m])] = factors[m] * Hu + Hs
        if with_residuals:
            ir = tx.index("r")
            wr = self.residual_goal.hessian_diagonal(self.w_quad[self.dyn_idx], self.T) * SCALE_R ** 2
            for m in range(3):
                for j in range(self.Pd):
                    Q[ir[m, j], ir[m, j]] = wr[j]
        return Q.tocsr()

    def _bounds(self, tx: Transcription) -> tuple[np.ndarray, np.ndarray]:
        """Ranges of motion on q, |v| <= 50, |u| <= bound_Nm; the initial state pinned to the fit's."""
        model = self.plant.pm.model
        return (tx.bounds().set("q", model.lowerPositionLimit, model.upperPositionLimit).set("v", -50.0, 50.0)
                .set("u", -self.cfg.controls.bound_Nm, self.cfg.controls.bound_Nm)
                .pin_initial_state(self.init.q, self.init.v).arrays())

    def build(self, smoothing: Smoothing, with_residuals: bool, guess: Guess, hessian: Optional[str] = None) -> NLP:
        """The NLP of one stage, started from ``guess``; ``hessian`` overrides the problem's
        (:data:`slipocp.codegen.structured.HESSIANS`, e.g. the exact polish after Gauss-Newton); laid
        out point-wise or stage-wise as ``solver.formulation`` says."""
        if self.cfg.solver.stagewise:
            return self._build_stagewise(smoothing, with_residuals, guess, hessian or self.hessian)

        nq, Pd, di = self.plant.nq, self.Pd, self.dyn_idx
        tx = self.transcription(with_residuals)
        n_x = tx.n_x
        zidx = tx.point_states()                                           # (3 nq, Pd)
        parts = [("u", self.L[di])] + ([("r", np.eye(Pd))] if with_residuals else [])
        W = tx.point_inputs(parts, width=self.plant.nu + 3)          # the point function's (u, r) inputs
        theta = np.vstack([t[:, di] for t in self.goal_targets] + [(self.w_quad[di] / self.T)[None, :]])
        point, outputs, lsq = self._point_functions(smoothing)
        structured = PointwiseNLP(point, zidx, W, theta, tx.defect_matrix(), self._quadratic_cost(tx, with_residuals),
                                  np.zeros(n_x), n_x, hessian=hessian or self.hessian, residual=lsq)
        nlp_dict, derivatives = structured.build()

        # outputs at the dynamics points (for reports)
        x = nlp_dict["x"]
        Z = ca.reshape(x[zidx.ravel(order="F").tolist()], 3 * nq, Pd)
        Wx = ca.reshape(ca.mtimes(dm(W), x), self.plant.nu + 3, Pd)
        res_o, grf_o, cop_o = outputs.map(Pd, "serial")(Z, Wx, ca.DM(theta))
        out_fn = ca.Function("outputs", [x], [grf_o, res_o, cop_o], ["x"], ["grf", "residual", "cop_x"])

        lbx, ubx = self._bounds(tx)
        n_g = nlp_dict["g"].shape[0]
        nlp = NLP(nlp_dict, derivatives, np.zeros(n_x), lbx, ubx, np.zeros(n_g), np.zeros(n_g), tx, out_fn,
                  with_residuals)
        values = {"q": guess.q, "v": guess.v, "a": guess.a[:, di], "u": guess.u}
        if with_residuals:
            values["r"] = guess.r[:, di]
        nlp.x0 = np.clip(nlp.pack(values), lbx, ubx)
        nlp.info = {"n_x": n_x, "n_g": n_g, "points": self.P, "dynamics_points": Pd}
        return nlp

    def _build_stagewise(self, smoothing: Smoothing, with_residuals: bool, guess: Guess, hessian: str) -> NLP:
        """The same NLP laid out stage by stage (:mod:`slipocp.ocp.stagewise`): for FATROP, or IPOPT."""
        nu, M, di = self.plant.nu, self.cfg.controls.nodes, self.dyn_idx
        tx = self._stagewise_layouts.get(with_residuals)
        if tx is None:  # one per stage variant: the Gauss-Newton solve and its exact polish share it
            tx = self._stagewise_layouts[with_residuals] = StagewiseTranscription(
                self.scheme, self.T, self.N, self.plant.nq, self.t_nodes, nu, with_residuals, {"u": SCALE_U, "r": SCALE_R})
        theta = np.vstack([t[:, di] for t in self.goal_targets] + [(self.w_quad[di] / self.T)[None, :]])
        rate = self.moment_rate.segment_hessians(M, self.dt_nodes, self.T)
        size = (self.moment_size.segment_hessians(M, self.dt_nodes, self.T) if self.moment_size.weight > 0
                else np.zeros_like(rate))
        factors = self.moment_rate.factors(nu)
        segment_q = (factors[None, :, None, None] * rate[:, None] + size[:, None]) * SCALE_U ** 2
        residual_q = (self.residual_goal.hessian_diagonal(self.w_quad[di], self.T) * SCALE_R ** 2
                      if with_residuals else None)
        model = self.plant.pm.model
        bounds = {"q_lo": np.asarray(model.lowerPositionLimit, float), "q_hi": np.asarray(model.upperPositionLimit, float),
                  "u_bound": self.cfg.controls.bound_Nm, "q0": self.init.q, "v0": self.init.v}
        point, outputs, lsq = self._point_functions(smoothing)
        built = stagewise.build(tx, point, lsq, outputs, theta, segment_q, residual_q, bounds, hessian)
        nlp = NLP(built.nlp, built.derivatives, np.zeros(tx.n_x), built.lbx, built.ubx, built.lbg, built.ubg, tx,
                  built.outputs, with_residuals)
        values = {"q": guess.q, "v": guess.v, "a": guess.a[:, di], "u": guess.u}
        if with_residuals:
            values["r"] = guess.r[:, di]
        nlp.x0 = np.clip(tx.pack(values), built.lbx, built.ubx)
        nlp.info = {"n_x": tx.n_x, "n_g": built.lbg.size, "points": self.P, "dynamics_points": self.Pd,
                    "fatrop": built.structure}
        return nlp

    # ------------------------------------------------------------------------------------- results
    def grf_at_points(self, nlp: NLP, x: np.ndarray, smoothing: Smoothing) -> np.ndarray:
        """GRF (4, P) at every point; where the scheme has no dynamics at t = 0 the contact model is
        evaluated on the pinned initial state."""
        grf = np.asarray(nlp.outputs(x)[0])
        if self.Pd < self.P:
            vals = nlp.unpack(x)
            g0 = np.asarray(self.plant.contact(smoothing).forces(vals["q"][:, 0], vals["v"][:, 0], DRY)[1])
            grf = np.hstack([g0.reshape(4, 1), grf])
        return grf

    def tracking_terms(self, nlp: NLP, x: np.ndarray, vals: dict) -> dict:
        """{goal name: value} of eq. 3's tracking goals at x (``vals`` = ``nlp.unpack(x)``), quadrature at
        the dynamics points - shared by every problem built on these goals (torque- or muscle-driven)."""
        out = nlp.outputs(x)
        grf, cop = np.asarray(out[0]), np.asarray(out[2])
        di = self.dyn_idx
        w = self.w_quad[di] / self.T
        q = vals["q"][:, di]
        return {g.name: float(w @ g.integrand(q, grf, t[:, di], cop)) for g, t in zip(self.goals, self.goal_targets)}

    def cost_terms(self, nlp: NLP, x: np.ndarray) -> dict:
        """The objective's goals at x, evaluated numerically by the same goal objects (sums to the objective)."""
        vals = nlp.unpack(x)
        di = self.dyn_idx
        terms = self.tracking_terms(nlp, x, vals)
        terms["moment_rate"] = self.moment_rate.value(vals["u"], self.dt_nodes, self.T)
        if self.moment_size.weight > 0:
            terms["moment_magnitude"] = self.moment_size.value(vals["u"], self.dt_nodes, self.T)
        if "r" in vals:
            terms["residuals"] = self.residual_goal.value(vals["r"], self.w_quad[di], self.T)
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


def mesh_times(cfg: Problem, T: float, intervals: Optional[int] = None) -> tuple[np.ndarray, np.ndarray]:
    """(collocation point times (P,), moment node times (M,)) of a stage's mesh, without building
    its problem: what a start on that mesh (a data or forward-simulated guess) needs."""
    return get_scheme(cfg.mesh.scheme).times(T, intervals or cfg.mesh.intervals), moment_nodes(T, cfg.controls.nodes)


def goal_targets_at(goals, window: Window, t: np.ndarray, pelvis_ty_offset: float = 0.0,
                    cop_threshold_N: Optional[float] = None) -> list[np.ndarray]:
    """Each goal's target rows at times t, from the data splines (pelvis height shifted by the
    initial fit's offset, so a pelvis goal tracks the same sole penetration as t = 0; the CoP goal
    gated where the measured normal force exceeds ``cop_threshold_N``)."""
    rotations = next((g.channels for g in goals if g.name == "rotations"), ())
    tg = targets_at(window, tuple(rotations), t)
    coords = window.coordinates_at(t)
    pelvis = np.vstack([coords["pelvis_tx"], coords["pelvis_ty"] + pelvis_ty_offset])
    cop = None
    if any(g.name == "cop" for g in goals):
        if cop_threshold_N is None:
            raise ValueError("the CoP goal needs cop_threshold_N")
        cop = G.cop_targets(tg.cop_x, tg.grf[NORMAL_ROWS], cop_threshold_N)
    return [G.goal_targets(g, tg.rotations, tg.grf, pelvis, cop) for g in goals]


def cop_threshold_N(cfg: Problem, body_weight_N: float) -> float:
    """The CoP goal's gate [N]: ``tracking.cop_threshold_fraction_bw`` of body weight."""
    return cfg.tracking.cop_threshold_fraction_bw * body_weight_N


class SampleCost:
    """Eq. 3 on the data samples of a simulated trajectory - the paper's own objective (§2: squared
    errors at the 20 resampled points over 0-0.19 s) with this problem's goals, as a mean over the
    samples so its size matches the collocation objective's tracking terms.

    Used by the swarm (single shooting) and to judge IPOPT and swarm solutions by one yardstick.
    The CoP goal (``tracking.cop_weight`` > 0) counts only when the caller passes the trajectory's
    CoP (``cop``); callers that pass q and GRF alone (the swarm) get the other goals."""

    def __init__(self, plant: Plant, window: Window, cfg: Problem, init: Optional[InitialState] = None):
        self.plant = plant
        self.t = window.times
        self.goals = G.tracking_goals(cfg.tracking, plant.pm.idx_q, plant.total_weight())
        dy = init.offsets.get("pelvis_ty", 0.0) if init is not None else 0.0
        self.targets = goal_targets_at(self.goals, window, self.t, dy, cop_threshold_N(cfg, plant.total_weight()))
        self.rot_idx = list(next(g for g in self.goals if g.name == "rotations").index)
        self.rot_target, self.grf_target = self.targets[0], self.targets[1]

    def __call__(self, q: np.ndarray, grf: np.ndarray, cop: Optional[np.ndarray] = None) -> tuple[float, dict]:
        """q (nq, 20) [rad], grf (4, 20) [N] (cop (2, 20) [m]) at the samples -> (cost, max |error| per group)."""
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(grf))):
            return float("inf"), {"rotation_deg": float("inf"), "shear_N": float("inf"), "normal_N": float("inf")}
        used = [(g, t) for g, t in zip(self.goals, self.targets) if cop is not None or not g.needs_cop]
        cost = float(np.mean(G.total([g for g, _ in used], q, grf, [t for _, t in used], cop)))
        e_rot = q[self.rot_idx] - self.rot_target
        e_grf = grf - self.grf_target
        worst = {"rotation_deg": float(np.degrees(np.abs(e_rot).max())),
                 "shear_N": float(np.abs(e_grf[SHEAR_ROWS]).max()), "normal_N": float(np.abs(e_grf[NORMAL_ROWS]).max())}
        return cost, worst
