"""Direct-collocation schemes for second-order systems with implicit dynamics (problem-agnostic).

A scheme lays *points* over a uniform mesh of N intervals on [0, T].  At every point j the
transcription has states q_j, v_j; at the scheme's *dynamics points* it also has an acceleration
a_j and the problem's dynamics residual (inverse dynamics = applied forces).  The scheme says
where the points are, how they are linked (the defect constraints) and how to integrate a cost
integrand over them.

* ``trapezoidal``: points at the mesh nodes; q_{k+1} - q_k = h/2 (v_k + v_{k+1}), likewise for v.
  Second order, A-stable but not L-stable (Betts 2010, §4.6.6).
* ``hermite_simpson``: separated Hermite-Simpson (Betts 2010, §4.6.7): nodes and interval midpoints;
  the midpoint state is the cubic Hermite interpolant's, x_{k+1} - x_k = h/6 (f_k + 4 f_m + f_{k+1}).
  Fourth order for smooth solutions, A-stable.
* ``radau``: Radau IIA, 2 stages (c = 1/3, 1), order 3, **L-stable** (Hairer & Wanner 1996,
  Table IV.5.5).  The foot-floor friction is extremely stiff (viscous coefficient a0*a6 = 205
  N s/m per element, time constants ~1e-4 s on the feet and toes), far below any mesh step; an
  L-stable scheme damps those modes instead of ringing, and it needs no dynamics at t = 0, where
  the pinned initial state may imply an enormous, meaningless acceleration.

Defects are scaled by 1/h so they carry the units of the derivative (velocity, acceleration).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

RADAU_C = np.array([1.0 / 3.0, 1.0])
RADAU_A = np.array([[5.0 / 12.0, -1.0 / 12.0], [3.0 / 4.0, 1.0 / 4.0]])
RADAU_B = np.array([3.0 / 4.0, 1.0 / 4.0])


@dataclass(frozen=True)
class Scheme:
    name: str
    #: points per interval excluding the interval's start node
    per_interval: int
    #: whether the first point (t = 0) carries dynamics (a and the residual)
    dynamics_at_start: bool = True

    def times(self, T: float, N: int) -> np.ndarray:
        """Point times (P,), first 0, last T."""
        h = T / N
        if self.name == "radau":
            return np.concatenate([[0.0], (np.arange(N)[:, None] * h + RADAU_C[None, :] * h).ravel()])
        return np.linspace(0.0, T, self.per_interval * N + 1)

    def n_points(self, N: int) -> int:
        return self.per_interval * N + 1

    def dynamics_points(self, N: int) -> np.ndarray:
        """Indices of the points that carry a and the dynamics residual."""
        P = self.n_points(N)
        return np.arange(P) if self.dynamics_at_start else np.arange(1, P)

    def node_index(self, N: int) -> np.ndarray:
        """Indices of the mesh nodes among the points."""
        return np.arange(N + 1) * self.per_interval

    def quadrature(self, T: float, N: int) -> np.ndarray:
        """Weights (P,) with sum = T: trapezoid, Simpson or the Radau weights (0 at t = 0)."""
        h = T / N
        w = np.zeros(self.n_points(N))
        for k in range(N):
            j = k * self.per_interval
            if self.name == "trapezoidal":
                w[j] += h / 2
                w[j + 1] += h / 2
            elif self.name == "hermite_simpson":
                w[j] += h / 6
                w[j + 1] += 4 * h / 6
                w[j + 2] += h / 6
            else:
                w[j + 1] += RADAU_B[0] * h
                w[j + 2] += RADAU_B[1] * h
        return w

    def defects(self, q, v, a, T: float, N: int) -> list:
        """Defect constraints, each scaled by 1/h: [position defects, velocity defects, ...].

        q, v: (n, P) at all points; a: (n, Pd) at the dynamics points (see :meth:`dynamics_points`)."""
        h = T / N
        out = []
        P = self.n_points(N)

        def cols(start, step=self.per_interval, n=P):
            # explicit column lists: CasADi's negative-stop slices misbehave on single-row matrices
            return list(range(start, n, step))

        if self.name == "trapezoidal":
            k, k1 = cols(0, 1, P - 1), cols(1, 1)
            out.append(ca.vec((q[:, k1] - q[:, k]) / h - (v[:, k] + v[:, k1]) / 2))
            out.append(ca.vec((v[:, k1] - v[:, k]) / h - (a[:, k] + a[:, k1]) / 2))
        elif self.name == "hermite_simpson":
            k, m, k1 = cols(0, 2, P - 1), cols(1), cols(2)
            qk, qm, qk1 = q[:, k], q[:, m], q[:, k1]
            vk, vm, vk1 = v[:, k], v[:, m], v[:, k1]
            ak, am, ak1 = a[:, k], a[:, m], a[:, k1]
            out.append(ca.vec((qm - (qk + qk1) / 2) / h - (vk - vk1) / 8))
            out.append(ca.vec((vm - (vk + vk1) / 2) / h - (ak - ak1) / 8))
            out.append(ca.vec((qk1 - qk) / h - (vk + 4 * vm + vk1) / 6))
            out.append(ca.vec((vk1 - vk) / h - (ak + 4 * am + ak1) / 6))
        else:
            k, c1, c2 = cols(0, 2, P - 1), cols(1), cols(2)
            qk, vk = q[:, k], v[:, k]
            q1, q2 = q[:, c1], q[:, c2]
            v1, v2 = v[:, c1], v[:, c2]
            Pd = P - 1
            a1, a2 = a[:, list(range(0, Pd, 2))], a[:, list(range(1, Pd, 2))]
            A = RADAU_A
            out.append(ca.vec(ca.vertcat((q1 - qk) / h - (A[0, 0] * v1 + A[0, 1] * v2),
                                         (q2 - qk) / h - (A[1, 0] * v1 + A[1, 1] * v2))))
            out.append(ca.vec(ca.vertcat((v1 - vk) / h - (A[0, 0] * a1 + A[0, 1] * a2),
                                         (v2 - vk) / h - (A[1, 0] * a1 + A[1, 1] * a2))))
        return out

    def interpolate(self, t_points: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray, t: np.ndarray):
        """The solution at times t (e.g. the data's 100 Hz samples): cubic Hermite on (q, v) and on
        (v, a) between consecutive points; a (n, P) at all points.  Returns q(t), v(t)."""
        from scipy.interpolate import CubicHermiteSpline

        qs = CubicHermiteSpline(t_points, q, v, axis=1)(t)
        vs = CubicHermiteSpline(t_points, v, a, axis=1)(t)
        return qs, vs


SCHEMES = {
    "trapezoidal": Scheme("trapezoidal", 1),
    "hermite_simpson": Scheme("hermite_simpson", 2),
    "radau": Scheme("radau", 2, dynamics_at_start=False),
}


def get_scheme(name: str) -> Scheme:
    try:
        return SCHEMES[name]
    except KeyError:
        raise ValueError(f"unknown collocation scheme {name!r}; choose from {sorted(SCHEMES)}") from None


def linear_interpolation_matrix(t_nodes: np.ndarray, t: np.ndarray) -> np.ndarray:
    """L (len(t), len(t_nodes)) with u(t) = L @ u_nodes for piecewise-linear interpolation
    (the paper's 20 moment nodes, Pandy et al. 1995); t outside the nodes is clamped."""
    L = np.zeros((len(t), len(t_nodes)))
    for i, ti in enumerate(t):
        ti = min(max(ti, t_nodes[0]), t_nodes[-1])
        k = min(np.searchsorted(t_nodes, ti, side="right") - 1, len(t_nodes) - 2)
        s = (ti - t_nodes[k]) / (t_nodes[k + 1] - t_nodes[k])
        L[i, k] = 1 - s
        L[i, k + 1] = s
    return L
