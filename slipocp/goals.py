"""The terms of the tracking objective (paper §2, eq. 3), each written once.

    J = sum_i w_i^JR (sim_i^JR - exp_i^JR)^2 + sum_j w_j^GRF (sim_j^GRF - exp_j^GRF)^2      (eq. 3)

Each term is a small goal object with its weights, targets and scales.  A *tracking* goal's
integrand ``sum_k w_k ((x_k - target_k) / scale_k)^2`` is written with plain arithmetic and
indexing, so the same code evaluates

* symbolically on one collocation point (CasADi SX columns: q (nq,), grf (4,)), and
* numerically on many samples at once (numpy: q (nq, n), grf (4, n)),

which is how the collocation NLP (:mod:`slipocp.problem`), its reported objective terms, the
swarm's single-shooting cost (:class:`SampleCost`) and the reports all use one definition.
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

from .conventions import GRF_CHANNELS


@dataclass(frozen=True)
class TrackingGoal:
    """sum_k w_k ((x_k - target_k) / s_k)^2 over named channels; subclasses say what x_k is."""

    name: str
    channels: tuple[str, ...]
    weights: np.ndarray
    scales: np.ndarray

    def select(self, q, grf) -> list:
        """The tracked quantities, one row per channel (SX scalars or numpy rows)."""
        raise NotImplementedError

    def integrand(self, q, grf, targets) -> object:
        """Weighted squared scaled error summed over channels: SX scalar for one point
        (targets indexable per channel), numpy (n,) for samples (targets (nc, n))."""
        x = self.select(q, grf)
        if isinstance(q, ca.SX):  # one point: a weighted dot product (the compact SX graph IPOPT differentiates)
            e = (ca.vertcat(*x) - targets) / ca.DM(self.scales)
            return ca.dot(ca.DM(self.weights), e ** 2)
        return sum(float(w) * ((x[k] - targets[k]) / float(s)) ** 2
                   for k, (w, s) in enumerate(zip(self.weights, self.scales)))

    def per_channel(self, q, grf, targets) -> dict:
        """Numeric only: each channel's weighted squared scaled error (n,) (for weight tuning)."""
        x = self.select(q, grf)
        return {c: float(w) * ((np.asarray(x[k]) - targets[k]) / float(s)) ** 2
                for k, (c, w, s) in enumerate(zip(self.channels, self.weights, self.scales))}


@dataclass(frozen=True)
class TrackRotations(TrackingGoal):
    """The eight joint rotations of eq. 3 (pelvis tilt, lumbar, hips, knees, ankles) [rad]."""

    index: tuple[int, ...] = ()

    def select(self, q, grf) -> list:
        return [q[i] for i in self.index]


@dataclass(frozen=True)
class TrackGRF(TrackingGoal):
    """Shear and normal GRF of both feet [N], in :data:`GRF_CHANNELS` order."""

    def select(self, q, grf) -> list:
        return [grf[k] for k in range(len(GRF_CHANNELS))]


@dataclass(frozen=True)
class TrackPelvisTranslation(TrackingGoal):
    """Pelvis tx, ty [m] (weight 0 by default: the initial state is pinned to the data instead)."""

    index: tuple[int, ...] = ()

    def select(self, q, grf) -> list:
        return [q[i] for i in self.index]


@dataclass(frozen=True)
class MomentRate:
    """weight * (1/T) sum_k dt ((u_{k+1} - u_k) / dt / scale)^2 over the moment nodes: a small
    regulariser of dM/dt that keeps the 140 parameters smooth (the paper's Fig. 7 moments were
    jagged, which it blamed on the stochastic optimiser)."""

    weight: float
    scale: float            # [N m / s]

    def value(self, u: np.ndarray, dt: float, T: float) -> float:
        rate = np.diff(np.asarray(u, float), axis=1) / dt / self.scale
        return float(self.weight * (rate ** 2).sum() * dt / T)

    def hessian(self, M: int, dt: float, T: float) -> np.ndarray:
        """d^2/du^2 of :meth:`value` for one joint's M nodes (M, M) [1/(N m)^2]."""
        D = np.diff(np.eye(M), axis=0)
        return 2 * self.weight * dt / T / (dt * self.scale) ** 2 * (D.T @ D)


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
    return tuple(goals)


def goal_targets(goal: TrackingGoal, rotations: np.ndarray, grf: np.ndarray, pelvis: np.ndarray) -> np.ndarray:
    """The target rows (nc, n) a goal tracks, from the data's rotations (8, n), GRF (4, n) and pelvis
    translations (2, n)."""
    return {"rotations": rotations, "grf": grf, "pelvis_translation": pelvis}[goal.name]


def total(goals: Sequence[TrackingGoal], q, grf, targets: Sequence) -> object:
    """Sum of the goals' integrands (targets: one array per goal)."""
    return reduce(operator.add, (g.integrand(q, grf, t) for g, t in zip(goals, targets)))
