"""The terms of the tracking objective (paper §2, eq. 3), each written once.

    J = sum_i w_i^JR (sim_i^JR - exp_i^JR)^2 + sum_j w_j^GRF (sim_j^GRF - exp_j^GRF)^2      (eq. 3)

Each term is a small goal object with its weights, targets and scales.  A *tracking* goal's
integrand ``sum_k w_k ((x_k - target_k) / scale_k)^2`` is written with plain arithmetic and
indexing, so the same code evaluates

* symbolically on one collocation point (CasADi SX columns: q (nq,), grf (4,)), and
* numerically on many samples at once (numpy: q (nq, n), grf (4, n)),

which is how the collocation NLP (:mod:`slipocp.ocp.problem`), its reported objective terms, the
swarm's single-shooting cost (:class:`SampleCost`) and the reports all use one definition.
Goals that need the centre of pressure (:class:`TrackCoP`) take it as the optional ``cop``
argument: cop_x (2,) [m] per point, or (2, n) for samples, ordered (l, r).
Quadratic goals on decision variables (moment rate, pelvis residuals) give their exact Hessian
for the NLP and their value for reports.

Scales are the error sizes we aim for (the RMSE targets), so with unit weights each channel counts
the same; GRF scales may be given as a fraction of body weight so the defaults travel across
subjects (:meth:`slipocp.config.TrackingWeights.grf_scales`).
"""
from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from functools import reduce
from typing import Sequence

import casadi as ca
import numpy as np

from slipocp.conventions import GRF_CHANNELS


@dataclass(frozen=True)
class TrackingGoal:
    """sum_k w_k ((x_k - target_k) / s_k)^2 over named channels; subclasses say what x_k is."""

    name: str
    channels: tuple[str, ...]
    weights: np.ndarray
    scales: np.ndarray

    #: whether the goal needs the contact model's centre of pressure (``cop`` argument)
    needs_cop = False

    @property
    def n_targets(self) -> int:
        """Rows of target data per point (theta entries in the NLP)."""
        return len(self.channels)

    def select(self, q, grf, cop=None) -> list:
        """The tracked quantities, one row per channel (SX scalars or numpy rows)."""
        raise NotImplementedError

    def integrand(self, q, grf, targets, cop=None) -> object:
        """Weighted squared scaled error summed over channels: SX scalar for one point
        (targets indexable per channel), numpy (n,) for samples (targets (nc, n))."""
        x = self.select(q, grf, cop)
        if isinstance(q, ca.SX):  # one point: a weighted dot product (the compact SX graph IPOPT differentiates)
            e = (ca.vertcat(*x) - targets) / ca.DM(self.scales)
            return ca.dot(ca.DM(self.weights), e ** 2)
        return sum(float(w) * ((x[k] - targets[k]) / float(s)) ** 2
                   for k, (w, s) in enumerate(zip(self.weights, self.scales)))

    def residuals(self, q, grf, targets, cop=None) -> list:
        """Symbolic (one point): the least-squares residuals sqrt(w_k) (x_k - target_k) / s_k whose
        squares sum to :meth:`integrand` (a Gauss-Newton Hessian differentiates these once)."""
        x = self.select(q, grf, cop)
        return [math.sqrt(float(w)) * (x[k] - targets[k]) / float(s)
                for k, (w, s) in enumerate(zip(self.weights, self.scales))]

    def per_channel(self, q, grf, targets, cop=None) -> dict:
        """Numeric only: each channel's weighted squared scaled error (n,) (for weight tuning)."""
        x = self.select(q, grf, cop)
        return {c: float(w) * ((np.asarray(x[k]) - targets[k]) / float(s)) ** 2
                for k, (c, w, s) in enumerate(zip(self.channels, self.weights, self.scales))}


@dataclass(frozen=True)
class TrackRotations(TrackingGoal):
    """The eight joint rotations of eq. 3 (pelvis tilt, lumbar, hips, knees, ankles) [rad]."""

    index: tuple[int, ...] = ()

    def select(self, q, grf, cop=None) -> list:
        return [q[i] for i in self.index]


@dataclass(frozen=True)
class TrackGRF(TrackingGoal):
    """Shear and normal GRF of both feet [N], in :data:`GRF_CHANNELS` order."""

    def select(self, q, grf, cop=None) -> list:
        return [grf[k] for k in range(len(GRF_CHANNELS))]


@dataclass(frozen=True)
class TrackPelvisTranslation(TrackRotations):
    """Pelvis tx, ty [m] (weight 0 by default: the initial state is pinned to the data instead); the
    same coordinate selection as :class:`TrackRotations`, in metres."""


@dataclass(frozen=True)
class TrackCoP(TrackingGoal):
    """Each foot's centre of pressure where the force plate says the foot is loaded (issue 12 item 2).

    Tracking x_cop itself is ill-conditioned: x_cop = moment / F_y, and as F_y -> 0 the ratio's
    derivatives blow up (and the contact model reports a guarded mean x there).  The goal therefore
    tracks the *moment* error of the normal force about the measured CoP,

        e_k = (F_y,k / BW) (x_cop,k - x_cop,exp,k) / scale      [BW m / m]

    which is smooth (F_y x_cop is the contact moment) and vanishes with the load, so an unloaded
    model foot is not pulled anywhere.  ``scale`` [m] is the CoP offset at one body weight that costs
    as much as one scale of any other channel.  The measured CoP exists only where the plate is
    loaded, so the goal is *gated*: its targets carry, per point and foot, a gate g_k in {0, 1}
    (1 where the measured normal force exceeds the threshold, :func:`cop_gate`), and the integrand
    is sum_k w_k g_k e_k^2.  Targets (4, n): rows (x_exp_l, x_exp_r, g_l, g_r), x_exp [m] finite
    (0 where the gate is 0)."""

    body_weight_N: float = 1.0

    needs_cop = True

    @property
    def n_targets(self) -> int:
        return 2 * len(self.channels)

    def _errors(self, grf, targets, cop) -> list:
        if cop is None:
            raise ValueError("the CoP goal needs the contact model's centre of pressure (cop)")
        return [grf[2 * k + 1] / self.body_weight_N * (cop[k] - targets[k]) for k in range(2)]

    def select(self, q, grf, cop=None) -> list:
        raise TypeError("TrackCoP tracks gated moments; use integrand / per_channel")

    def integrand(self, q, grf, targets, cop=None) -> object:
        e = self._errors(grf, targets, cop)
        return sum(float(w) * targets[2 + k] * (e[k] / float(s)) ** 2
                   for k, (w, s) in enumerate(zip(self.weights, self.scales)))

    def residuals(self, q, grf, targets, cop=None) -> list:
        e = self._errors(grf, targets, cop)  # the gate g_k in {0, 1} is its own square root
        return [math.sqrt(float(w)) * targets[2 + k] * e[k] / float(s)
                for k, (w, s) in enumerate(zip(self.weights, self.scales))]

    def per_channel(self, q, grf, targets, cop=None) -> dict:
        e = self._errors(grf, targets, cop)
        return {c: float(w) * np.asarray(targets[2 + k]) * (np.asarray(e[k]) / float(s)) ** 2
                for k, (c, w, s) in enumerate(zip(self.channels, self.weights, self.scales))}


def cop_gate(normal_exp: np.ndarray, threshold_N: float) -> np.ndarray:
    """1.0 where the measured normal force (.., n) [N] exceeds ``threshold_N``, else 0.0 (the
    per-point weight of :class:`TrackCoP`; NaN forces count as unloaded)."""
    normal_exp = np.asarray(normal_exp, float)
    return np.where(np.nan_to_num(normal_exp, nan=-np.inf) > threshold_N, 1.0, 0.0)


def cop_targets(cop_exp: np.ndarray, normal_exp: np.ndarray, threshold_N: float) -> np.ndarray:
    """TrackCoP's target rows (4, n) from the measured CoP x (2, n) [m] (NaN where unloaded) and
    normal force (2, n) [N]: (x_l, x_r, gate_l, gate_r), x set to 0 where gated off - also where the
    measured CoP is undefined (NaN: a file without CoP is no target at x = 0)."""
    gate = cop_gate(normal_exp, threshold_N) * np.isfinite(np.asarray(cop_exp, float))
    x = np.where(gate > 0, np.nan_to_num(np.asarray(cop_exp, float), nan=0.0), 0.0)
    return np.vstack([x, gate])


@dataclass(frozen=True)
class MomentRate:
    """weight * (1/T) sum_k dt ((u_{k+1} - u_k) / dt / scale)^2 over the moment nodes: a small
    regulariser of dM/dt that keeps the 140 parameters smooth (the paper's Fig. 7 moments were
    jagged, which it blamed on the stochastic optimiser)."""

    weight: float
    scale: float            # [N m / s]
    #: per-joint factors on ``weight`` (one per actuated joint, in order; empty = all 1)
    joint_factors: tuple = ()

    def factors(self, nu: int) -> np.ndarray:
        return np.asarray(self.joint_factors, float) if self.joint_factors else np.ones(nu)

    def value(self, u: np.ndarray, dt: float, T: float) -> float:
        rate = np.diff(np.asarray(u, float), axis=1) / dt / self.scale
        return float(self.weight * (self.factors(rate.shape[0]) @ (rate ** 2).sum(1)) * dt / T)

    def hessian(self, M: int, dt: float, T: float) -> np.ndarray:
        """d^2/du^2 of :meth:`value` for one joint's M nodes (M, M) [1/(N m)^2]."""
        D = np.diff(np.eye(M), axis=0)
        return 2 * self.weight * dt / T / (dt * self.scale) ** 2 * (D.T @ D)

    def segment_hessians(self, M: int, dt: float, T: float) -> np.ndarray:
        """(M - 1, 2, 2): segment k's share of :meth:`hessian` on nodes (k, k + 1); they sum to it
        (a stage-wise layout puts each on the stage that holds both nodes)."""
        c = 2 * self.weight * dt / T / (dt * self.scale) ** 2
        return np.tile(c * np.array([[1.0, -1.0], [-1.0, 1.0]]), (M - 1, 1, 1))


@dataclass(frozen=True)
class MomentMagnitude:
    """weight * (1/T) integral sum_j (u_j(t) / scale)^2 dt of the piecewise-linear moments (exact:
    per segment dt/3 (u_k^2 + u_k u_k+1 + u_k+1^2)).  Optional (``tracking.moment_weight``, 0 = off):
    the net moments of a consistent trajectory are fixed by its motion and contact forces (rnea,
    slipocp/checks/inverse_dynamics.py), so this term can only act through the motion - it prefers the
    trajectories within the tracking tolerance that need smaller moments (e.g. less ringing after
    heel contact), a test of whether the moments' distance from inverse dynamics is bought cheaply."""

    weight: float
    scale: float            # [N m]

    def value(self, u: np.ndarray, dt: float, T: float) -> float:
        u = np.asarray(u, float) / self.scale
        seg = (u[:, :-1] ** 2 + u[:, :-1] * u[:, 1:] + u[:, 1:] ** 2).sum() * dt / 3
        return float(self.weight * seg / T)

    def hessian(self, M: int, dt: float, T: float) -> np.ndarray:
        """d^2/du^2 of :meth:`value` for one joint's M nodes (M, M) [1/(N m)^2]: the linear
        elements' mass matrix dt/6 [[2, 1], [1, 2]] assembled, times 2 weight / (T scale^2)."""
        mass = np.zeros((M, M))
        for k in range(M - 1):
            mass[k:k + 2, k:k + 2] += dt / 6 * np.array([[2.0, 1.0], [1.0, 2.0]])
        return 2 * self.weight / T / self.scale ** 2 * mass

    def segment_hessians(self, M: int, dt: float, T: float) -> np.ndarray:
        """(M - 1, 2, 2): segment k's share of :meth:`hessian` (its linear element's mass matrix)."""
        return np.tile(2 * self.weight / T / self.scale ** 2 * dt / 6 * np.array([[2.0, 1.0], [1.0, 2.0]]),
                       (M - 1, 1, 1))


@dataclass(frozen=True)
class PelvisResidual:
    """weight * (1/T) integral ((r / scale)^2) dt of the pelvis residual forces of homotopy stage 1."""

    weight: float
    scale: float            # [N]

    def value(self, r: np.ndarray, w_quad: np.ndarray, T: float) -> float:
        return float(self.weight * (w_quad / T) @ ((np.asarray(r) / self.scale) ** 2).sum(0))

    def hessian_diagonal(self, w_quad: np.ndarray, T: float) -> np.ndarray:
        """Per-point second derivative w.r.t. each residual component [1/N^2]."""
        return 2 * self.weight * (w_quad / T) / self.scale ** 2


def tracking_goals(tracking, coordinate_index: dict, body_weight_N: float) -> tuple[TrackingGoal, ...]:
    """The tracking goals of a problem file's ``tracking`` section for one model."""
    rot = tuple(tracking.rotations)
    goals: list[TrackingGoal] = [
        TrackRotations("rotations", rot, np.array([tracking.rotation_weight.get(n, 1.0) for n in rot]),
                       np.full(len(rot), math.radians(tracking.rotation_scale_deg)),
                       index=tuple(coordinate_index[n] for n in rot)),
        TrackGRF("grf", GRF_CHANNELS, np.array([tracking.grf_weight.get(c, 1.0) for c in GRF_CHANNELS]),
                 np.asarray(tracking.grf_scales(body_weight_N), float)),
    ]
    if tracking.pelvis_translation_weight > 0:
        goals.append(TrackPelvisTranslation(
            "pelvis_translation", ("pelvis_tx", "pelvis_ty"), np.full(2, tracking.pelvis_translation_weight),
            np.full(2, tracking.pelvis_translation_scale_m),
            index=(coordinate_index["pelvis_tx"], coordinate_index["pelvis_ty"])))
    if tracking.cop_weight > 0:
        goals.append(TrackCoP("cop", ("cop_l", "cop_r"), np.full(2, tracking.cop_weight),
                              np.full(2, tracking.cop_scale_m), body_weight_N=float(body_weight_N)))
    return tuple(goals)


def goal_targets(goal: TrackingGoal, rotations: np.ndarray, grf: np.ndarray, pelvis: np.ndarray,
                 cop: np.ndarray | None = None) -> np.ndarray:
    """The target rows (n_targets, n) a goal tracks, from the data's rotations (8, n), GRF (4, n),
    pelvis translations (2, n) and the CoP goal's rows (4, n) (:func:`cop_targets`)."""
    return {"rotations": rotations, "grf": grf, "pelvis_translation": pelvis, "cop": cop}[goal.name]


def total(goals: Sequence[TrackingGoal], q, grf, targets: Sequence, cop=None) -> object:
    """Sum of the goals' integrands (targets: one array per goal; cop for goals that need it)."""
    return reduce(operator.add, (g.integrand(q, grf, t, cop) for g, t in zip(goals, targets)))


def residuals(goals: Sequence[TrackingGoal], q, grf, targets: Sequence, cop=None) -> list:
    """Every goal's least-squares residuals in order: their squares sum to :func:`total` (symbolic)."""
    return [e for g, t in zip(goals, targets) for e in g.residuals(q, grf, t, cop)]
