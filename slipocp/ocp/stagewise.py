"""The dry tracking NLP in stage-wise form, for a structure-exploiting solver (FATROP) and IPOPT.

FATROP (Vanroye et al. 2023, IROS; CasADi's ``fatrop`` plugin) solves each Newton system by a
Riccati recursion over the mesh intervals, which needs the NLP ordered stage by stage: the
variables of interval k are a state x_k and a control u_k, interval k links only to interval k + 1
through gap-closing rows x_{k+1} = F(x_k, u_k), and every other row and cost term of stage k
depends on (x_k, u_k) alone.  The point-wise layout (:class:`slipocp.ocp.transcription.Transcription`)
breaks that twice: the Radau defects tie each stage point to the next node, and the paper's 20
moment nodes (linear interpolation over the whole window) are global variables.  This layout is
the *same NLP* written stage by stage:

* **Radau IIA explicitly.**  With the accelerations a_kj of interval k as controls, the collocation
  states are affine in (q_k, v_k, a_k.): v_ki = v_k + h sum_j A_ij a_kj and
  q_ki = q_k + h c_i v_k + h^2 sum_j (A^2)_ij a_kj - the defects of
  :class:`slipocp.ocp.transcription.RadauIIA` solved for the stage states (Hairer & Wanner 1996,
  §IV.5).  Stiffly accurate (c_s = 1), so the last stage gives the next node: the gap-closing row.
* **Moment nodes as carried states.**  A node enters as a control of the first interval that needs
  it (its points lie on one of the node's segments), is carried in the state while later intervals
  still need it, and drops out after its last - a window of the two (or three) nodes around the
  current time.  The piecewise-linear moments, the 140 parameters, the moment-rate goal and the
  bounds are the paper's; each segment's rate term sits on the first stage that holds both of its
  nodes.
* Residual forces (homotopy stage 1) are controls of their interval; the pinned initial state is
  x_0's bounds; the state bounds of the intermediate stage points become linear path rows.

Per stage: nx = 2 nq + nu |window|, nu = s nq (+ nu per new node, + 3 s residuals), path rows =
s nq dynamics residuals + 2 nq (s - 1) bounds.  The feasible set and the objective are those of the
point-wise NLP, so both layouts have the same solutions (to the solver's tolerance).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sps

from slipocp.codegen.structured import PointwiseNLP, dm
from slipocp.model.controls import linear_interpolation_matrix
from slipocp.ocp.transcription import SCALE_A, RadauIIA

#: |v| bound at every point [m/s, rad/s] (as the point-wise problem's)
V_BOUND = 50.0


@dataclass(frozen=True)
class FatropStructure:
    """The stage dimensions CasADi's fatrop plugin takes with ``structure_detection: manual``."""

    N: int
    nx: tuple
    nu: tuple
    ng: tuple


class StagewiseTranscription:
    """The stage-wise decision vector of one mesh (N intervals of a Radau IIA scheme on [0, T]) with
    M moment nodes: x_k = (q_k, v_k, carried nodes), u_k = (a_k1..a_ks, new nodes, residuals r_k1..r_ks).

    Offers the point-wise layout's face - :meth:`unpack` / :meth:`pack` between the scaled vector and
    {q, v (nq, P), a (nq, Pd), u (nu, M)[, r (3, Pd)]} in SI units - plus the linear maps the NLP needs:
    each stage's (q_k, v_k, a_k.) (:meth:`stage_states`), the moments and residuals at its points
    (:meth:`stage_inputs`), the collocation states at every point (:meth:`point_state_map`), the
    gap-closing and bound rows (:meth:`linear_rows`) and the row order FATROP wants."""

    def __init__(self, scheme: RadauIIA, T: float, N: int, nq: int, t_nodes: np.ndarray, nu: int,
                 with_residuals: bool, scales: dict):
        if not isinstance(scheme, RadauIIA) or scheme.dynamics_at_start:
            raise ValueError("the stage-wise layout needs a Radau IIA scheme (no dynamics at t = 0)")
        self.scheme, self.T, self.N, self.nq, self.nu = scheme, float(T), int(N), int(nq), int(nu)
        self.s = scheme.per_interval
        self.h = self.T / self.N
        self.t_points = scheme.times(self.T, self.N)
        self.P, self.Pd = len(self.t_points), self.N * self.s
        self.dyn_idx = np.arange(1, self.P)
        self.t_nodes = np.asarray(t_nodes, float)
        self.M = len(self.t_nodes)
        self.with_residuals = bool(with_residuals)
        self.scale_u, self.scale_r = float(scales["u"]), float(scales["r"])
        c, A, _ = scheme.tableau
        self.c, self.A, self.A2 = c, A, A @ A
        self._windows()
        self._layout()
        self._radau: dict = {}
        self._rows: dict = {}

    # ------------------------------------------------------------------------------ moment windows
    def _windows(self) -> None:
        """Which moment nodes each interval needs, which it introduces (``new[k]``) and which the
        state carries into it (``carried[k]``, k = 0..N)."""
        N, s, tn = self.N, self.s, self.t_nodes
        L = linear_interpolation_matrix(tn, self.t_points)
        self.L = L
        tk = np.arange(N + 1) * self.h
        eps = 1e-12 * max(self.T, 1.0)
        needed = []
        for k in range(N):
            pts = 1 + k * s + np.arange(s)
            need = set(np.flatnonzero(np.any(L[pts] != 0.0, axis=0)).tolist())
            for m in range(self.M - 1):   # both nodes of every segment the interval overlaps (its rate term)
                if tn[m] < tk[k + 1] - eps and tn[m + 1] > tk[k] + eps:
                    need.update((m, m + 1))
            needed.append(need)
        seen: set = set()
        self.new, self.carried = [], []
        for k in range(N):
            later = set().union(*needed[k:])
            self.carried.append(sorted(seen & later))
            self.new.append(sorted(needed[k] - seen))
            seen |= needed[k]
        self.carried.append([])
        missing = set(range(self.M)) - seen
        if missing:
            raise ValueError(f"moment nodes {sorted(missing)} lie outside every mesh interval")
        # each segment's quadratic terms on the first stage holding both of its nodes
        self.segment_stage = []
        for m in range(self.M - 1):
            k = next((k for k in range(N) if {m, m + 1} <= set(self.carried[k]) | set(self.new[k])), None)
            if k is None:
                raise ValueError(f"no mesh interval holds both nodes of moment segment {m}")
            self.segment_stage.append(k)

    # ------------------------------------------------------------------------------ layout
    def _layout(self) -> None:
        nq, nu, s = self.nq, self.nu, self.s
        off = 0
        self.iq, self.iv, self.ia, self.ir, self.iu = [], [], [], [], []
        self.x_start, self.u_start, self.nx, self.nuk = [], [], [], []
        for k in range(self.N + 1):
            self.x_start.append(off)
            self.iq.append(off + np.arange(nq))
            self.iv.append(off + nq + np.arange(nq))
            off += 2 * nq
            nodes = {}
            for m in self.carried[k]:
                nodes[m] = off + np.arange(nu)
                off += nu
            self.nx.append(off - self.x_start[k])
            self.u_start.append(off)
            if k < self.N:
                self.ia.append(off + np.arange(nq * s).reshape(nq, s, order="F"))
                off += nq * s
                for m in self.new[k]:
                    nodes[m] = off + np.arange(nu)
                    off += nu
                if self.with_residuals:
                    self.ir.append(off + np.arange(3 * s).reshape(3, s, order="F"))
                    off += 3 * s
            self.iu.append(nodes)
            self.nuk.append(off - self.u_start[k])
        self.n_x = off
        #: each node's control copy (where it is introduced and bounded)
        self.node_first = np.vstack([self.iu[next(k for k in range(self.N) if m in self.new[k])][m]
                                     for m in range(self.M)]).T       # (nu, M)

    # ------------------------------------------------------------------------------ linear maps
    def _radau_rows(self, k: int, i: int) -> tuple[sps.csr_matrix, sps.csr_matrix]:
        """(Eq, Ev) (nq, n_x): q and v at stage point i of interval k from (q_k, v_k, a_k.) (scaled a)."""
        key = (k, i)
        if key not in self._radau:
            nq, h, s = self.nq, self.h, self.s
            rows = np.tile(np.arange(nq), 2 + s)
            cq = np.concatenate([self.iq[k], self.iv[k], *[self.ia[k][:, j] for j in range(s)]])
            vq = np.concatenate([np.ones(nq), np.full(nq, h * self.c[i]),
                                 *[np.full(nq, h * h * self.A2[i, j] * SCALE_A) for j in range(s)]])
            cv = np.concatenate([self.iv[k], *[self.ia[k][:, j] for j in range(s)]])
            vv = np.concatenate([np.ones(nq), *[np.full(nq, h * self.A[i, j] * SCALE_A) for j in range(s)]])
            shape = (nq, self.n_x)
            self._radau[key] = (sps.csr_matrix((vq, (rows, cq)), shape=shape),
                                sps.csr_matrix((vv, (rows[nq:], cv)), shape=shape))
        return self._radau[key]

    def point_state_map(self) -> tuple[sps.csr_matrix, sps.csr_matrix]:
        """(Eq, Ev) (nq P, n_x), point-major: q, v at every collocation point - the nodes' own
        variables at the nodes (t = 0 and every interval's end), the Radau expressions between."""
        s = self.s
        Eqs, Evs = [], []
        eye = sps.identity(self.n_x, format="csr")
        Eqs.append(eye[self.iq[0]])
        Evs.append(eye[self.iv[0]])
        for k in range(self.N):
            for i in range(s):
                if i == s - 1:
                    Eqs.append(eye[self.iq[k + 1]])
                    Evs.append(eye[self.iv[k + 1]])
                else:
                    eq, ev = self._radau_rows(k, i)
                    Eqs.append(eq)
                    Evs.append(ev)
        return sps.vstack(Eqs).tocsr(), sps.vstack(Evs).tocsr()

    def dynamics_point_map(self) -> sps.csr_matrix:
        """Z (3 nq Pd, n_x): each dynamics point's scaled (q, v, a) as the stage function sees it
        (from its own interval's variables; point-major)."""
        blocks = []
        eye = sps.identity(self.n_x, format="csr")
        for k in range(self.N):
            for i in range(self.s):
                eq, ev = self._radau_rows(k, i)
                blocks += [eq, ev, eye[self.ia[k][:, i]]]
        return sps.vstack(blocks).tocsr()

    def stage_states(self) -> np.ndarray:
        """Indices (nq (2 + s), N) of each stage's (q_k, v_k, a_k1..a_ks): the stage function's z."""
        return np.vstack([np.concatenate([self.iq[k], self.iv[k], self.ia[k].ravel(order="F")])
                          for k in range(self.N)]).T

    def stage_inputs(self, nw_point: int) -> sps.csr_matrix:
        """W (nw_point s N, n_x): at each stage point the scaled moments (the nodes' interpolation
        weights on this stage's copies) and, with residuals, the residual forces; zero-padded to
        ``nw_point`` per point."""
        rows, cols, vals = [], [], []
        nu, s = self.nu, self.s
        for k in range(self.N):
            for i in range(s):
                r0 = (k * s + i) * nw_point
                p = 1 + k * s + i
                for m in np.flatnonzero(self.L[p]):
                    rows += list(range(r0, r0 + nu))
                    cols += list(self.iu[k][m])
                    vals += [float(self.L[p, m])] * nu
                if self.with_residuals:
                    rows += list(range(r0 + nu, r0 + nu + 3))
                    cols += list(self.ir[k][:, i])
                    vals += [1.0] * 3
        return sps.coo_matrix((vals, (rows, cols)), shape=(nw_point * s * self.N, self.n_x)).tocsr()

    def linear_rows(self, q_lo: np.ndarray, q_hi: np.ndarray) -> tuple[list, list]:
        """Per stage k < N: (gap rows, bound rows), each (matrix (rows, n_x), lower, upper).
        Gap rows: x_{k+1} - F(x_k, u_k) = 0 with coefficient exactly +1 on x_{k+1} (FATROP checks
        it): the last Radau stage and the carried nodes.  Bound rows: q in the ranges of motion and
        |v| <= :data:`V_BOUND` at the intermediate stage points."""
        key = (tuple(np.asarray(q_lo, float)), tuple(np.asarray(q_hi, float)))
        if key not in self._rows:
            self._rows[key] = self._linear_rows(q_lo, q_hi)
        return self._rows[key]

    def _linear_rows(self, q_lo: np.ndarray, q_hi: np.ndarray) -> tuple[list, list]:
        nq = self.nq
        gaps, bounds = [], []
        eye = sps.identity(self.n_x, format="csr")
        for k in range(self.N):
            eq, ev = self._radau_rows(k, self.s - 1)
            parts = [eye[self.iq[k + 1]] - eq, eye[self.iv[k + 1]] - ev]
            for m in self.carried[k + 1]:
                parts.append(eye[self.iu[k + 1][m]] - eye[self.iu[k][m]])
            G = sps.vstack(parts).tocsr()
            G.eliminate_zeros()
            gaps.append((G, np.zeros(G.shape[0]), np.zeros(G.shape[0])))
            rows, lo, hi = [], [], []
            for i in range(self.s - 1):
                eq, ev = self._radau_rows(k, i)
                rows += [eq, ev]
                lo += [q_lo, np.full(nq, -V_BOUND)]
                hi += [q_hi, np.full(nq, V_BOUND)]
            B = sps.vstack(rows).tocsr() if rows else sps.csr_matrix((0, self.n_x))
            bounds.append((B, np.concatenate(lo) if lo else np.zeros(0), np.concatenate(hi) if hi else np.zeros(0)))
        return gaps, bounds

    def structure(self, n_dyn_rows: int, bound_rows: list) -> FatropStructure:
        """Stage dimensions for FATROP: path rows = the stage's dynamics rows + its bound rows."""
        ng = [n_dyn_rows + bound_rows[k][0].shape[0] for k in range(self.N)] + [0]
        return FatropStructure(self.N, tuple(self.nx), tuple(self.nuk), tuple(ng))

    # ------------------------------------------------------------------------------ values
    def unpack(self, x: np.ndarray) -> dict:
        """Scaled decision vector -> {q, v (nq, P), a (nq, Pd), u (nu, M)[, r (3, Pd)]} in SI units."""
        x = np.asarray(x, float)
        Eq, Ev = self._state_maps()
        out = {"q": (Eq @ x).reshape(self.P, self.nq).T, "v": (Ev @ x).reshape(self.P, self.nq).T,
               "a": np.hstack([x[self.ia[k]] for k in range(self.N)]) * SCALE_A,
               "u": x[self.node_first] * self.scale_u}
        if self.with_residuals:
            out["r"] = np.hstack([x[self.ir[k]] for k in range(self.N)]) * self.scale_r
        return out

    def _state_maps(self):
        if not hasattr(self, "_maps"):
            self._maps = self.point_state_map()
        return self._maps

    def pack(self, values: dict) -> np.ndarray:
        """{q, v (nq, P), a (nq, Pd), u (nu, M)[, r]} in SI units -> scaled decision vector: the nodes'
        q, v, every a, every copy of each moment node; the intermediate points' q, v are implied (a
        start that is not Radau-consistent there is projected onto the accelerations' trajectory)."""
        x = np.zeros(self.n_x)
        q, v = np.asarray(values["q"], float), np.asarray(values["v"], float)
        a, u = np.asarray(values["a"], float) / SCALE_A, np.asarray(values["u"], float) / self.scale_u
        for k in range(self.N + 1):
            x[self.iq[k]], x[self.iv[k]] = q[:, k * self.s], v[:, k * self.s]
            for m, idx in self.iu[k].items():
                x[idx] = u[:, m]
            if k < self.N:
                x[self.ia[k]] = a[:, k * self.s:(k + 1) * self.s]
                if self.with_residuals:
                    x[self.ir[k]] = np.asarray(values["r"], float)[:, k * self.s:(k + 1) * self.s] / self.scale_r
        return x

    def row_order(self, n_dyn_rows: int, gaps: list, bounds: list) -> np.ndarray:
        """The permutation of [stage dynamics rows (stage-major); gap rows and bound rows per stage]
        that puts each stage's rows together as FATROP reads them: gap-closing rows of stage k, then
        its dynamics rows, then its bound rows."""
        n_dyn = n_dyn_rows * self.N
        pos, lin = [], n_dyn
        gap_at, bnd_at = [], []
        for k in range(self.N):
            gap_at.append(lin)
            lin += gaps[k][0].shape[0]
            bnd_at.append(lin)
            lin += bounds[k][0].shape[0]
        for k in range(self.N):
            pos += list(range(gap_at[k], gap_at[k] + gaps[k][0].shape[0]))
            pos += list(range(k * n_dyn_rows, (k + 1) * n_dyn_rows))
            pos += list(range(bnd_at[k], bnd_at[k] + bounds[k][0].shape[0]))
        return np.asarray(pos, int)


def stage_functions(point: ca.Function, lsq: ca.Function, scheme: RadauIIA, nq: int) -> tuple[ca.Function, ca.Function]:
    """The point function of :class:`slipocp.ocp.problem.TrackingProblem` on one interval:
    stage(z, w, theta) -> (dynamics residuals of its s points, their summed cost) and
    stage_lsq(z, w, theta) -> e (e' e = cost), with z = (q_k, v_k, a_k1..a_ks scaled), w = the s points'
    inputs, theta = (the s points' parameters, h): the Radau expressions written once, the step a
    parameter so one (compiled) function serves every mesh."""
    c, A, _ = scheme.tableau
    A2 = A @ A
    s = scheme.per_interval
    nw, nth = point.size1_in(1), point.size1_in(2)
    z = ca.SX.sym("z", nq * (2 + s))
    w = ca.SX.sym("w", nw * s)
    th = ca.SX.sym("theta", nth * s + 1)
    h = th[-1]
    qk, vk = z[:nq], z[nq:2 * nq]
    a = [z[2 * nq + j * nq: 2 * nq + (j + 1) * nq] for j in range(s)]
    g, phi, e = [], 0, []
    for i in range(s):
        v_i = vk + h * sum(float(A[i, j]) * SCALE_A * a[j] for j in range(s))
        q_i = qk + h * float(c[i]) * vk + h * h * sum(float(A2[i, j]) * SCALE_A * a[j] for j in range(s))
        z_i = ca.vertcat(q_i, v_i, a[i])
        w_i, th_i = w[i * nw:(i + 1) * nw], th[i * nth:(i + 1) * nth]
        g_i, phi_i = point(z_i, w_i, th_i)
        g.append(g_i)
        phi = phi + phi_i
        e.append(lsq(z_i, w_i, th_i))
    stage = ca.Function("stage", [z, w, th], [ca.vertcat(*g), phi], ["z", "w", "theta"], ["g", "phi"])
    stage_lsq = ca.Function("stage_lsq", [z, w, th], [ca.vertcat(*e)], ["z", "w", "theta"], ["e"])
    return stage, stage_lsq


@dataclass
class StagewiseNLP:
    """A built stage-wise NLP: what :class:`slipocp.ocp.problem.NLP` holds, and FATROP's structure."""

    nlp: dict
    derivatives: dict
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    outputs: ca.Function
    structure: FatropStructure


def build(tx: StagewiseTranscription, point: ca.Function, lsq: ca.Function, outputs: ca.Function,
          theta: np.ndarray, segment_q: np.ndarray, residual_q, bounds: dict, hessian: str) -> StagewiseNLP:
    """The stage-wise NLP from the point functions of the tracking problem.

    ``theta`` (nth, Pd): every dynamics point's parameters; ``segment_q`` (M - 1, nu, 2, 2): each moment
    segment's quadratic cost per joint on its two nodes (scaled variables); ``residual_q`` (Pd,) the
    residual penalty's diagonal per point (scaled) or None; ``bounds``: q_lo, q_hi (nq,), u_bound, q0,
    v0.  The Hessian is the upper triangle (IPOPT's form; :mod:`slipocp.ocp.fatrop` mirrors it)."""
    nq, s, N = tx.nq, tx.s, tx.N
    stage, stage_lsq = stage_functions(point, lsq, tx.scheme, nq)
    nw = point.size1_in(1)
    ng_stage = stage.size1_out(0)
    th = _stage_theta(theta, tx)
    Q = sps.lil_matrix((tx.n_x, tx.n_x))
    for m, k in enumerate(tx.segment_stage):
        i0, i1 = tx.iu[k][m], tx.iu[k][m + 1]
        for j in range(tx.nu):
            idx = [i0[j], i1[j]]
            Q[np.ix_(idx, idx)] = Q[np.ix_(idx, idx)].toarray() + segment_q[m, j]
    if residual_q is not None:
        for k in range(N):
            for i in range(s):
                for c in range(3):
                    Q[tx.ir[k][c, i], tx.ir[k][c, i]] = residual_q[k * s + i]
    gaps, brows = tx.linear_rows(bounds["q_lo"], bounds["q_hi"])
    D = sps.vstack([m for k in range(N) for m in (gaps[k][0], brows[k][0])]).tocsr()
    lo_lin = np.concatenate([v for k in range(N) for v in (gaps[k][1], brows[k][1])])
    hi_lin = np.concatenate([v for k in range(N) for v in (gaps[k][2], brows[k][2])])
    order = tx.row_order(ng_stage, gaps, brows)
    structured = PointwiseNLP(stage, tx.stage_states(), tx.stage_inputs(nw), th, D, Q.tocsr(), np.zeros(tx.n_x),
                              tx.n_x, hessian=hessian, residual=stage_lsq, row_order=order)
    nlp_dict, derivatives = structured.build(lagrangian_gradient=True)
    lbg = np.concatenate([np.zeros(ng_stage * N), lo_lin])[order]
    ubg = np.concatenate([np.zeros(ng_stage * N), hi_lin])[order]

    lbx, ubx = np.full(tx.n_x, -np.inf), np.full(tx.n_x, np.inf)
    for k in range(N + 1):
        lbx[tx.iq[k]], ubx[tx.iq[k]] = bounds["q_lo"], bounds["q_hi"]
        lbx[tx.iv[k]], ubx[tx.iv[k]] = -V_BOUND, V_BOUND
    lbx[tx.iq[0]] = ubx[tx.iq[0]] = bounds["q0"]
    lbx[tx.iv[0]] = ubx[tx.iv[0]] = bounds["v0"]
    ub = bounds["u_bound"] / tx.scale_u
    lbx[tx.node_first.ravel()], ubx[tx.node_first.ravel()] = -ub, ub

    x = nlp_dict["x"]
    Z = ca.reshape(ca.mtimes(dm(tx.dynamics_point_map()), x), 3 * nq, tx.Pd)
    Wx = ca.reshape(ca.mtimes(dm(tx.stage_inputs(nw)), x), nw, tx.Pd)
    res_o, grf_o, cop_o = outputs.map(tx.Pd, "serial")(Z, Wx, ca.DM(theta))
    out_fn = ca.Function("outputs", [x], [grf_o, res_o, cop_o], ["x"], ["grf", "residual", "cop_x"])
    return StagewiseNLP(nlp_dict, derivatives, lbx, ubx, lbg, ubg, out_fn, tx.structure(ng_stage, brows))


def _stage_theta(theta: np.ndarray, tx: StagewiseTranscription) -> np.ndarray:
    """(nth s + 1, N): each stage's points' parameters stacked point by point, then the step h."""
    nth = theta.shape[0]
    per_stage = theta.T.reshape(tx.N, tx.s * nth).T     # column k = points k s .. k s + s - 1, point-major
    return np.vstack([per_stage, np.full((1, tx.N), tx.h)])
