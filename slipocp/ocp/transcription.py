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

import functools
from abc import ABC, abstractmethod
from functools import cached_property
from typing import Optional

import casadi as ca
import numpy as np
import scipy.sparse as sps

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

    @abstractmethod
    def abscissae(self) -> np.ndarray:
        """Where the points of one interval lie, as fractions (per_interval,) of the step."""

    @abstractmethod
    def defect_rows(self, lam: np.ndarray, nq: int, N: int) -> list[np.ndarray]:
        """A vector over the defect rows (e.g. their multipliers) as one (nq, N per_interval) array
        per kind of defect (column k per_interval + i = point i of interval k): the row layout of
        :meth:`defects`, known only to the scheme."""

    @abstractmethod
    def defect_vector(self, parts: list[np.ndarray], nq: int, N: int) -> np.ndarray:
        """Inverse of :meth:`defect_rows`."""

    @abstractmethod
    def accelerations(self, t: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Accelerations (n, Pd) at the dynamics points implied by velocities v (n, P) at the points t
        (P,): the velocity defects solved for a (a solution's accelerations from its states)."""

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

    def abscissae(self) -> np.ndarray:
        return self.tableau[0]

    def defect_rows(self, lam: np.ndarray, nq: int, N: int) -> list[np.ndarray]:
        s = self.stages
        out = []
        for blk in np.split(np.asarray(lam, float), 2):        # positions, velocities: (s nq, N) column-major
            cols = blk.reshape(N, s, nq)                         # [interval, stage, coordinate]
            out.append(cols.transpose(2, 0, 1).reshape(nq, N * s))
        return out

    def defect_vector(self, parts: list[np.ndarray], nq: int, N: int) -> np.ndarray:
        s = self.stages
        return np.concatenate([np.asarray(p, float).reshape(nq, N, s).transpose(1, 2, 0).ravel() for p in parts])

    def accelerations(self, t: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Per interval (v_ki - v_k) / h = sum_j A_ij a_kj solved for a (Radau IIA has no dynamics at t = 0)."""
        _, A, _ = self.tableau
        s = self.stages
        N = (len(t) - 1) // s
        h = (t[-1] - t[0]) / N
        a = np.empty((v.shape[0], N * s))
        for k in range(N):
            r = (v[:, s * k + 1: s * k + 1 + s] - v[:, [s * k]]) / h     # (n, s)
            a[:, s * k: s * k + s] = np.linalg.solve(A, r.T).T
        return a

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


#: accelerations are decision variables x this (rad/s^2, m/s^2 ~ 10: O(1) for IPOPT, STYLE 5)
SCALE_A = 10.0


class Transcription:
    """One direct-collocation transcription of a second-order system x = (q, v) on [t0, t0 + T]:
    the mesh (N intervals of a :class:`Scheme`), the decision vector's layout, the scheme's defect
    rows, bounds, and the transfer of a solution's multipliers onto another mesh.  Problem-agnostic
    (like rockit's method class, which owns variables, constraints and the initial guess): the dry
    tracking problem (:mod:`slipocp.ocp.problem`) and the recovery NLP (:mod:`slipocp.recovery.ocp`)
    write none of this themselves.

    Layout: blocks ``q`` (nq, P) and ``v`` (nq, P) at every point, ``a`` (nq, Pd) at the dynamics
    points, then the problem's own ``extra`` blocks ``(name, shape, scale)`` (moment nodes, residual
    forces, corrections), each stored column-major and divided by its scale.  Every position in the
    decision vector is read from :meth:`index`, so another ordering (stage by stage, for a structure-
    exploiting solver) would change this class alone."""

    def __init__(self, scheme: Scheme, T: float, N: int, nq: int, extra=(), t0: float = 0.0):
        self.scheme, self.T, self.N, self.nq, self.t0 = scheme, float(T), int(N), int(nq), float(t0)
        self.h = self.T / self.N
        self.t_points = self.t0 + scheme.times(self.T, self.N)
        self.P = len(self.t_points)
        self.dyn_idx = scheme.dynamics_points(self.N)
        self.Pd = len(self.dyn_idx)
        #: quadrature weights (P,) of an integral over the window (sum T), zero off the dynamics points
        self.w_quad = scheme.quadrature(self.T, self.N)
        self.blocks, offset = {}, 0
        for name, shape, scale in (("q", (nq, self.P), 1.0), ("v", (nq, self.P), 1.0),
                                   ("a", (nq, self.Pd), SCALE_A), *extra):
            self.blocks[name] = (offset, tuple(shape), float(scale))
            offset += shape[0] * shape[1]
        self.n_x = offset

    # ------------------------------------------------------------------------------ layout
    def index(self, name: str) -> np.ndarray:
        """Positions (shape of the block) of a block's entries in the decision vector."""
        start, shape, _ = self.blocks[name]
        return start + np.arange(shape[0] * shape[1]).reshape(shape, order="F")

    def unpack(self, x: np.ndarray) -> dict:
        """Scaled decision vector -> {block: values in SI units}."""
        x = np.asarray(x, float)
        return {name: x[self.index(name)] * scale for name, (_, _, scale) in self.blocks.items()}

    def pack(self, values: dict) -> np.ndarray:
        """{block: values in SI units} -> scaled decision vector (every block required)."""
        x = np.zeros(self.n_x)
        for name, (_, shape, scale) in self.blocks.items():
            x[self.index(name)] = np.asarray(values[name], float).reshape(shape) / scale
        return x

    def raw(self, x: np.ndarray, name: str) -> np.ndarray:
        """A block of a vector over the decision variables as the solver sees it (no scaling): for
        multipliers and bound values."""
        return np.asarray(x)[self.index(name)]

    def symbolic(self, xs, name: str):
        """A block of a symbolic decision vector, in SI units (SX/MX (rows, cols))."""
        start, shape, scale = self.blocks[name]
        return ca.reshape(xs[start:start + shape[0] * shape[1]], *shape) * scale

    def point_states(self) -> np.ndarray:
        """Indices (3 nq, Pd) of each dynamics point's scaled (q, v, a)."""
        return np.vstack([self.index("q")[:, self.dyn_idx], self.index("v")[:, self.dyn_idx], self.index("a")])

    def point_inputs(self, parts, width: Optional[int] = None) -> sps.csr_matrix:
        """W (nw Pd, n_x): each dynamics point's linear inputs, stacked per point in the order of
        ``parts`` = [(block, weights (Pd, block columns)), ...] - e.g. moment nodes through the
        interpolation matrix, residual forces through the identity; ``width`` = nw when the point
        function takes more inputs than the parts fill (the rest stay zero)."""

        nw = width if width is not None else sum(self.blocks[b][1][0] for b, _ in parts)
        rows, cols, vals = [], [], []
        for j in range(self.Pd):
            r0 = j * nw
            for block, weights in parts:
                idx = self.index(block)
                for k in np.flatnonzero(weights[j]):
                    rows += list(range(r0, r0 + idx.shape[0]))
                    cols += list(idx[:, k])
                    vals += [float(weights[j, k])] * idx.shape[0]
                r0 += idx.shape[0]
        return sps.coo_matrix((vals, (rows, cols)), shape=(nw * self.Pd, self.n_x)).tocsr()

    # ------------------------------------------------------------------------------ constraints
    def defect_matrix(self) -> sps.csr_matrix:
        """D: the scheme's defects are linear in the scaled variables; their constant Jacobian (on the
        q, v, a blocks, which lead the vector: computed once per mesh, padded to this layout's size)."""
        n_qva = sum(int(np.prod(self.blocks[b][1])) for b in ("q", "v", "a"))
        D = _defect_jacobian(self.scheme, self.T, self.N, self.nq, n_qva, self.t0)
        return sps.csr_matrix((D.data, D.indices, D.indptr), shape=(D.shape[0], self.n_x))

    def bounds(self) -> "Bounds":
        return Bounds(self)

    # ------------------------------------------------------------------------------ warm starts
    def transfer_multipliers(self, new: "Transcription", lam_x: np.ndarray, lam_g: np.ndarray, n_point_rows: int,
                             carried: tuple = ()) -> tuple[np.ndarray, np.ndarray]:
        """A solution's multipliers on this mesh moved onto ``new``'s (same scheme, no dynamics at
        t = 0): per-point rows (``n_point_rows`` per dynamics point, then the defects - the layout of
        :class:`slipocp.codegen.structured.PointwiseNLP`) and the q, v, a bound multipliers
        interpolated per stage index as densities (:func:`transfer_point_values`), the pinned initial
        state's as they are, and the ``carried`` blocks (e.g. moment nodes, the same on both meshes)
        copied."""
        sc, s = self.scheme, self.scheme.per_interval
        if new.scheme is not sc or self.Pd != self.N * s or new.Pd != new.N * s:
            raise ValueError("multipliers move between meshes of one scheme with s points per interval and none at t = 0")
        c = sc.abscissae()

        def move(values):
            return transfer_point_values(values, self.h, new.h, c, new.N)

        n_dyn = n_point_rows * self.Pd
        dyn = np.asarray(lam_g[:n_dyn]).reshape(self.Pd, n_point_rows).T
        defects = sc.defect_rows(np.asarray(lam_g[n_dyn:]), self.nq, self.N)
        lam_g_new = np.concatenate([move(dyn).T.ravel(),
                                    sc.defect_vector([move(d) for d in defects], new.nq, new.N)])
        blocks = {name: np.hstack([self.raw(lam_x, name)[:, :1], move(self.raw(lam_x, name)[:, 1:])])
                  for name in ("q", "v")}
        blocks["a"] = move(self.raw(lam_x, "a"))
        blocks.update({name: self.raw(lam_x, name) for name in carried})
        lam_x_new = np.zeros(new.n_x)
        for name, values in blocks.items():
            lam_x_new[new.index(name)] = values
        return lam_x_new, lam_g_new


@functools.lru_cache(maxsize=16)
def _defect_jacobian(scheme: Scheme, T: float, N: int, nq: int, n_qva: int, t0: float) -> sps.csr_matrix:
    """The defects' Jacobian in the scaled (q, v, a) of one mesh (:meth:`Transcription.defect_matrix`)."""
    tx = Transcription(scheme, T, N, nq, t0=t0)
    assert tx.n_x == n_qva
    xs = ca.SX.sym("x", tx.n_x)
    J = ca.evalf(ca.jacobian(scheme.defects(tx.symbolic(xs, "q"), tx.symbolic(xs, "v"), tx.symbolic(xs, "a"), T, N), xs))
    r, c = J.sparsity().get_triplet()
    return sps.csr_matrix((np.asarray(J.nonzeros(), float), (r, c)), shape=J.shape)


def transfer_point_values(values: np.ndarray, h_old: float, h_new: float, c: np.ndarray, n_new: int) -> np.ndarray:
    """Values (rows, N_old s) at a mesh's stage points (abscissae ``c``, column k s + i = stage i of
    interval k) onto N_new intervals: each stage index interpolated on its own in time as a density
    (/ h), then times the new step - a multiplier of a constraint integrated over one interval scales
    with h, and stages with unequal quadrature weights (Radau) do not lie on one curve."""
    s = len(c)
    rows, n_old = values.shape[0], values.shape[1] // s
    out = np.zeros((rows, n_new * s))
    for i in range(s):
        t_old = (np.arange(n_old) + c[i]) * h_old
        t_new = (np.arange(n_new) + c[i]) * h_new
        out[:, i::s] = np.vstack([np.interp(t_new, t_old, r) for r in values[:, i::s] / h_old]) * h_new
    return out


class Bounds:
    """Simple bounds on a transcription's decision vector, set per block in SI units."""

    def __init__(self, tx: Transcription):
        self.tx = tx
        self.lbx, self.ubx = np.full(tx.n_x, -np.inf), np.full(tx.n_x, np.inf)

    def set(self, name: str, lo, hi, cols=slice(None)) -> "Bounds":
        """lo, hi: scalars or (rows,) per row of the block, on the columns ``cols`` (all by default)."""
        idx = self.tx.index(name)[:, cols]
        scale = self.tx.blocks[name][2]

        def full(x):
            return np.broadcast_to(np.reshape(x, (-1, 1)) if np.ndim(x) else x, idx.shape)

        self.lbx[idx] = full(np.asarray(lo, float)) / scale
        self.ubx[idx] = full(np.asarray(hi, float)) / scale
        return self

    def pin_initial_state(self, q0, v0) -> "Bounds":
        """The state at the first point fixed (the preliminary fit's, or the passive run's at L)."""
        return self.set("q", q0, q0, cols=slice(0, 1)).set("v", v0, v0, cols=slice(0, 1))

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return self.lbx, self.ubx
