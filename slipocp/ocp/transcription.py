"""Direct-collocation schemes for second-order systems with implicit dynamics (problem-agnostic).

A scheme lays *points* over a uniform mesh of N intervals on [0, T].  At every point j the
transcription has states q_j, v_j; at the scheme's *dynamics points* it also has an acceleration
a_j and the problem's dynamics residual (inverse dynamics = applied forces).  Each scheme is one
class (like rockit's one file per method) that owns:

* where its points are (:meth:`Scheme.times`) and which carry dynamics (its rule at t = 0),
* its defect constraints, already scaled to O(1) (:meth:`Scheme.defects`),
* its quadrature for the cost integrand (:meth:`Scheme.quadrature`).

The tracking problem never branches on a scheme's name; a new scheme is a new subclass added to
:data:`SCHEMES`.

Offered: **Radau IIA** with 2 stages (``radau``, order 3, the default) and 3 stages (``radau3``,
order 5), both **L-stable** (Hairer & Wanner 1996, §IV.5, Table 5.5/5.6).  The foot-floor friction
is extremely stiff - the viscous coefficient a0 a6 = 205 N s/m per element puts time constants
of ~1e-4 s on the feet and toes, far below any mesh step - and an L-stable scheme damps those
modes instead of letting them ring; Radau also needs no dynamics at t = 0, where the pinned
initial state may imply an enormous, meaningless acceleration.

Withdrawn: trapezoidal and Hermite-Simpson collocation (A-stable, not L-stable: the stiff modes'
amplification factor tends to -1).  On subject 2 they returned "optimal" NLP solutions whose
forward simulation was 6.5-19.6 deg away (normal-GRF RMSE 117-324 N): the defects were satisfied
by oscillating foot velocities that no integrator of the true dynamics produces.  See
:data:`WITHDRAWN`.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from functools import cached_property

import casadi as ca
import numpy as np

from slipocp.conventions import COLLOCATION_SCHEMES, WITHDRAWN_SCHEMES

#: position defects carry velocity units (~1 m/s, rad/s); velocity defects carry acceleration
#: units and are divided by this so both are O(1) for IPOPT (STYLE 5: scaling beside the variable)
VELOCITY_DEFECT_SCALE = 10.0

#: schemes withdrawn from problem files, with the reason (defined in conventions so config can refuse them)
WITHDRAWN = WITHDRAWN_SCHEMES


class Scheme(ABC):
    """A collocation scheme on a uniform mesh of N intervals: points, defects, quadrature."""

    #: name used in problem files (``mesh.scheme``)
    name: str
    #: points per interval, excluding the interval's start node
    per_interval: int
    #: whether the first point (t = 0) carries dynamics (an acceleration and the residual)
    dynamics_at_start: bool
    #: order of accuracy for smooth solutions (checked by tests/test_transcription.py)
    order: int

    @abstractmethod
    def times(self, T: float, N: int) -> np.ndarray:
        """Point times (P,), first 0, last T."""

    @abstractmethod
    def quadrature(self, T: float, N: int) -> np.ndarray:
        """Weights (P,) with sum = T, nonzero only on dynamics points."""

    @abstractmethod
    def defects(self, q, v, a, T: float, N: int):
        """All defect constraints as one scaled column (SX/MX).

        q, v: (n, P) at all points; a: (n, Pd) at the dynamics points (see :meth:`dynamics_points`)."""

    def n_points(self, N: int) -> int:
        return self.per_interval * N + 1

    def dynamics_points(self, N: int) -> np.ndarray:
        """Indices of the points that carry a and the dynamics residual."""
        P = self.n_points(N)
        return np.arange(P) if self.dynamics_at_start else np.arange(1, P)


class RadauIIA(Scheme):
    """Radau IIA collocation with s stages per interval (order 2s - 1, L-stable, stiffly accurate).

    Stage abscissae c_i are the zeros of d^(s-1)/dx^(s-1) [x^(s-1) (x - 1)^s] (c_s = 1), and
    A_ij = integral_0^{c_i} l_j(tau) d tau with l_j the Lagrange basis on c; b = last row of A
    (Hairer & Wanner 1996, §IV.5).  Per interval k with step h and stages i:
        (q_ki - q_k) / h = sum_j A_ij v_kj,   (v_ki - v_k) / h = sum_j A_ij a_kj,
    and the last stage is the next mesh node.  No dynamics at t = 0."""

    dynamics_at_start = False

    def __init__(self, stages: int, name: str):
        if stages < 1:
            raise ValueError("Radau IIA needs at least one stage")
        self.stages = self.per_interval = stages
        self.name = name
        self.order = 2 * stages - 1

    @cached_property
    def tableau(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(c, A, b) of the Butcher tableau: the published closed forms where we have them (exact to
        the last bit, so results do not move with rounding), else :meth:`computed_tableau`."""
        if self.stages in _CLOSED_FORM:
            c, A = (np.array(x, float) for x in _CLOSED_FORM[self.stages])
            return c, A, A[-1].copy()
        return self.computed_tableau()

    def computed_tableau(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(c, A, b) from the collocation conditions (any number of stages)."""
        s = self.stages
        p = np.polynomial.polynomial
        poly = p.polymul(p.polypow([0.0, 1.0], s - 1), p.polypow([-1.0, 1.0], s))
        c = np.sort(np.real(p.polyroots(p.polyder(poly, s - 1)))) if s > 1 else np.array([1.0])
        c[-1] = 1.0
        A = np.zeros((s, s))
        for j in range(s):
            lj = np.array([1.0])
            for m in range(s):
                if m != j:
                    lj = p.polymul(lj, np.array([-c[m], 1.0]) / (c[j] - c[m]))
            Lj = p.polyint(lj)
            A[:, j] = p.polyval(c, Lj)
        return c, A, A[-1].copy()

    def times(self, T: float, N: int) -> np.ndarray:
        c = self.tableau[0]
        h = T / N
        return np.concatenate([[0.0], (np.arange(N)[:, None] * h + c[None, :] * h).ravel()])

    def quadrature(self, T: float, N: int) -> np.ndarray:
        b = self.tableau[2]
        w = np.zeros(self.n_points(N))
        w[1:] = np.tile(b * (T / N), N)
        return w

    def defects(self, q, v, a, T: float, N: int):
        _, A, _ = self.tableau
        s, h = self.stages, T / N
        P = self.n_points(N)
        start = list(range(0, P - 1, s))                          # the interval start nodes
        stage_cols = [list(range(1 + i, P, s)) for i in range(s)]  # stage i of every interval
        a_cols = [list(range(i, P - 1, s)) for i in range(s)]      # a lives on points 1..P-1
        qk, vk = q[:, start], v[:, start]
        pos, vel = [], []
        for i in range(s):
            vsum = sum(A[i, j] * v[:, stage_cols[j]] for j in range(s))
            asum = sum(A[i, j] * a[:, a_cols[j]] for j in range(s))
            pos.append((q[:, stage_cols[i]] - qk) / h - vsum)
            vel.append(((v[:, stage_cols[i]] - vk) / h - asum) / VELOCITY_DEFECT_SCALE)
        return ca.vertcat(ca.vec(ca.vertcat(*pos)), ca.vec(ca.vertcat(*vel)))


_R6 = 6 ** 0.5
#: Radau IIA tableaux (c, A) in closed form, Hairer & Wanner (1996) Table IV.5.5 (s = 2) and 5.6 (s = 3)
_CLOSED_FORM = {
    1: ([1.0], [[1.0]]),
    2: ([1 / 3, 1.0], [[5 / 12, -1 / 12], [3 / 4, 1 / 4]]),
    3: ([(4 - _R6) / 10, (4 + _R6) / 10, 1.0],
        [[(88 - 7 * _R6) / 360, (296 - 169 * _R6) / 1800, (-2 + 3 * _R6) / 225],
         [(296 + 169 * _R6) / 1800, (88 + 7 * _R6) / 360, (-2 - 3 * _R6) / 225],
         [(16 - _R6) / 36, (16 + _R6) / 36, 1 / 9]]),
}

#: every offered scheme, one instance per name of :data:`slipocp.conventions.COLLOCATION_SCHEMES`
SCHEMES: dict[str, Scheme] = {name: RadauIIA(stages, name) for name, stages in COLLOCATION_SCHEMES.items()}


def get_scheme(name: str) -> Scheme:
    if name in WITHDRAWN:
        raise ValueError(WITHDRAWN[name])
    try:
        return SCHEMES[name]
    except KeyError:
        raise ValueError(f"unknown collocation scheme {name!r}; choose from {sorted(SCHEMES)}") from None
