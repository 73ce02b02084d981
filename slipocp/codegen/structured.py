"""Sparse NLP derivatives assembled from per-point functions (problem-agnostic).

A collocation NLP is separable: every nonlinear term lives at one point j and depends only on
that point's variables z_j (here q_j, v_j, a_j).  Instead of expanding the whole problem into
one SX graph and asking CasADi for its Hessian - which took ~20 s of construction at 50 intervals
- we differentiate the *point* function once (a small SX graph), map the derivative functions
over the points, and place their nonzeros into the global sparse Jacobian / Hessian with one
nonzero permutation each.  Construction drops to a second and evaluation stays VM-fast.

The NLP handled here (x: scaled decision vector, n_x):

    f(x) = sum_j phi(z_j, w_j, theta_j) + 1/2 x' Q x + c' x
    g(x) = [ gpt(z_j, w_j, theta_j) for every point j ;  D x ]

with z_j = x[zidx[:, j]] (disjoint across points), w_j = W_j x linear inputs that the point
function must use affinely (e.g. interpolated joint moments, residual forces), theta_j numeric
per-point parameters (targets, quadrature weights).  Custom ``grad_f``, ``jac_g`` and
``hess_lag`` are given to ``nlpsol`` (CasADi's documented custom-derivative options).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import casadi as ca
import numpy as np
import scipy.sparse as sp

from slipocp.codegen import compiled

#: names the recipe of :func:`point_derivatives` in the compile cache key (change with the recipe)
DERIVATIVES = "pointwise-derivatives-1"

#: Hessians of the point Lagrangian sigma phi + lam' g that :func:`point_derivatives` offers:
#: ``exact``, or ``gauss-newton`` = the cost's Gauss-Newton part 2 sigma J_e' J_e alone (phi = e' e,
#: from the point's residual function; the constraints' curvature lam' g'' dropped): positive
#: semidefinite, so IPOPT needs no inertia correction - the generalised Gauss-Newton method (Bock 1983;
#: Messerer, Baumgaertner & Diehl 2021, ESAIM: COCV 27:68), linearly convergent near a solution.
#: (Keeping the constraints' exact curvature with the cost's Gauss-Newton part was tried: indefinite
#: as the exact Hessian, 817 iterations on the real trial's 20-interval stage against 214 exact.)
HESSIANS = ("exact", "gauss-newton")


def point_derivatives(pt: ca.Function, residual: Optional[ca.Function] = None,
                      hessian: str = "exact") -> list[ca.Function]:
    """The point function's derivatives: [point, dg/dz, dphi/dz, Hessian of the point Lagrangian in z
    (sigma phi + lam' g, or its Gauss-Newton variant of :data:`HESSIANS`), dg/dw (constant)], after
    checking the structure the assembly relies on.  ``residual(z, w, theta) -> e`` with e' e = phi is
    needed by the Gauss-Newton Hessians."""
    if hessian not in HESSIANS:
        raise ValueError(f"unknown Hessian {hessian!r}; choose from {HESSIANS}")
    z = ca.SX.sym("z", pt.size1_in(0))
    w = ca.SX.sym("w", pt.size1_in(1))
    th = ca.SX.sym("theta", pt.size1_in(2))
    lam = ca.SX.sym("lam", pt.size1_out(0))
    sig = ca.SX.sym("sigma")
    gp, phi = pt(z, w, th)
    Jw = ca.jacobian(gp, w)
    if ca.depends_on(Jw, ca.vertcat(z, w, th)):
        raise ValueError("the point function must be affine in its linear inputs w with constant slope")
    if ca.depends_on(phi, w):
        raise ValueError("the point cost must not depend on the linear inputs w (keeps the Hessian in z)")
    if hessian == "exact":
        Hfull = ca.hessian(sig * phi + ca.dot(lam, gp), z)[0]
    else:
        if residual is None:
            raise ValueError(f"the {hessian} Hessian needs the point's least-squares residual function")
        Je = ca.jacobian(residual(z, w, th), z)
        Hfull = 2 * sig * ca.mtimes(Je.T, Je)
    return [ca.Function("pt_f", [z, w, th], [gp, phi]),
            ca.Function("pt_jac", [z, w, th], [ca.jacobian(gp, z)]),
            ca.Function("pt_grad", [z, w, th], [ca.gradient(phi, z)]),
            ca.Function("pt_hess", [z, w, th, lam, sig], [Hfull]),
            ca.Function("pt_jw", [z, w, th], [ca.densify(Jw)])]


def _csc_order(n_rows: int, n_cols: int, rows: np.ndarray, cols: np.ndarray):
    """Sparsity (CCS) of the given entries and, for each entry, its position among the nonzeros."""
    rows, cols = np.asarray(rows, int), np.asarray(cols, int)
    key = cols.astype(np.int64) * n_rows + rows
    if len(np.unique(key)) != len(key):
        raise ValueError("overlapping contributions in the sparse assembly")
    order = np.argsort(key, kind="stable")
    position = np.empty(len(key), int)
    position[order] = np.arange(len(key))
    sparsity = ca.Sparsity.triplet(n_rows, n_cols, rows.tolist(), cols.tolist())
    return sparsity, position


def _place(sparsity: ca.Sparsity, position: np.ndarray, values: ca.MX) -> ca.MX:
    """MX matrix with the given sparsity whose nonzeros are ``values`` permuted into CCS order."""
    inverse = np.empty_like(position)
    inverse[position] = np.arange(len(position))
    return ca.MX(sparsity, values[inverse.tolist()])


@dataclass
class PointwiseNLP:
    """Inputs: ``point(z, w, theta) -> (g (ng,), phi (1,))`` SX Function; ``zidx`` (nz, P) int;
    ``W`` scipy sparse (nw * P, n_x) stacking every point's linear inputs; ``theta`` (ntheta, P);
    ``D`` scipy sparse (n_lin, n_x); ``Q`` scipy sparse (n_x, n_x) symmetric; ``c`` (n_x,)."""

    point: ca.Function
    zidx: np.ndarray
    W: sp.spmatrix
    theta: np.ndarray
    D: sp.spmatrix
    Q: sp.spmatrix
    c: np.ndarray
    n_x: int
    #: threads of the mapped point evaluations (None: every core, ``$SLIPOCP_THREADS``)
    threads: Optional[int] = None
    #: the Hessian of the point Lagrangian (:data:`HESSIANS`); the Gauss-Newton ones need ``residual``
    hessian: str = "exact"
    #: residual(z, w, theta) -> e with e' e = phi (the point cost as a least-squares sum)
    residual: Optional[ca.Function] = None
    #: the constraint rows in this order: g = [point rows; D x][row_order] (None: as they come); a
    #: stage-wise solver wants each stage's rows together (slipocp.ocp.stagewise)
    row_order: Optional[np.ndarray] = None

    def build(self, lagrangian_gradient: bool = False) -> tuple[dict, dict]:
        """(nlp dict for nlpsol, options with the custom derivative functions: IPOPT's grad_f, jac_g,
        hess_lag; with ``lagrangian_gradient`` also hess_lag_grad = (the Lagrangian's gradient, its
        Hessian), which FATROP asks for - not an IPOPT option)."""
        pt = self.point
        nz, P = self.zidx.shape
        nw = pt.size1_in(1)
        ng = pt.size1_out(0)
        n_lin = self.D.shape[0]
        n_g = ng * P + n_lin

        # ---- per-point derivatives (small SX graphs), compiled to C and cached by the point's graph
        f_point, f_jac, f_grad, f_hess, f_jw = _derivatives_of(pt, self.residual, self.hessian)
        Jw_const = np.asarray(f_jw(np.zeros(nz), np.zeros(nw), np.zeros(pt.size1_in(2))))
        nt = min(self.threads or compiled.threads(), P)
        par = ("thread", nt) if nt > 1 else ("serial",)

        # ---- MX wiring
        x = ca.MX.sym("x", self.n_x)
        p = ca.MX.sym("p", 0)
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", n_g)
        Z = ca.reshape(x[self.zidx.ravel(order="F").tolist()], nz, P)
        Wx = ca.reshape(ca.mtimes(dm(self.W), x), nw, P)
        TH = ca.DM(self.theta)
        G_pts, PHI = f_point.map(P, *par)(Z, Wx, TH)
        Dm = dm(self.D)
        Qm = dm(self.Q)
        cm = ca.DM(self.c)
        f_expr = ca.sum2(PHI) + 0.5 * ca.dot(x, ca.mtimes(Qm, x)) + ca.dot(cm, x)
        g_expr = ca.vertcat(ca.vec(G_pts), ca.mtimes(Dm, x))
        # where each internal row (point rows, then D's) sits in the output
        order = np.arange(n_g) if self.row_order is None else np.asarray(self.row_order, int)
        if sorted(order.tolist()) != list(range(n_g)):
            raise ValueError("row_order must be a permutation of the constraint rows")
        position = np.empty(n_g, int)
        position[order] = np.arange(n_g)
        if self.row_order is not None:
            g_expr = g_expr[order.tolist()]

        # gradient: point gradients placed at zidx, plus Q x + c
        GZ = f_grad.map(P, *par)(Z, Wx, TH)
        grad = ca.MX.zeros(self.n_x)
        grad = grad + _scatter(self.n_x, self.zidx, GZ) + ca.mtimes(Qm, x) + cm

        # Jacobian: per-point nonlinear part, constant linear-input part, linear constraints
        JZ = f_jac.map(P, *par)(Z, Wx, TH)
        rows_j, cols_j, cv = self._jacobian_triplets(f_jac.sparsity_out(0), Jw_const, ng, nw)
        sp_J, pos_J = _csc_order(n_g, self.n_x, position[rows_j], cols_j)
        jac_vals = ca.vertcat(JZ.nz[:] if JZ.nnz() else ca.MX(0, 1), ca.DM(cv))
        jac = _place(sp_J, pos_J, jac_vals)

        # Hessian of the Lagrangian, upper triangle: per-point blocks + sigma * Q
        LAM = ca.reshape(lam_g[: ng * P] if self.row_order is None else lam_g[position[: ng * P].tolist()], ng, P)
        HZ = f_hess.map(P, *par)(Z, Wx, TH, LAM, ca.repmat(lam_f, 1, P))
        rows_h, cols_h, keep_idx, Qu = self._hessian_triplets(f_hess.sparsity_out(0))
        sp_Hg, pos_H = _csc_order(self.n_x, self.n_x, rows_h, cols_h)
        hvals = ca.vertcat(HZ.nz[:][keep_idx] if len(keep_idx) else ca.MX(0, 1), lam_f * ca.DM(Qu.data))
        hess = _place(sp_Hg, pos_H, hvals)

        nlp = {"x": x, "f": f_expr, "g": g_expr}
        opts = {
            "grad_f": ca.Function("nlp_grad_f", [x, p], [f_expr, grad], ["x", "p"], ["f", "grad"]),
            "jac_g": ca.Function("nlp_jac_g", [x, p], [g_expr, jac], ["x", "p"], ["g", "jac"]),
            "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [hess],
                                    ["x", "p", "lam_f", "lam_g"], ["hess"]),
        }
        if lagrangian_gradient:
            # the Lagrangian's gradient beside its Hessian (FATROP asks for both in one call): per point
            # sigma grad phi + J_z' lam by one reverse sweep, plus sigma (Q x + c) and the constant rows' J' lam
            lgrad = _lagrangian_gradient(pt).map(P, *par)(Z, Wx, TH, LAM, ca.repmat(lam_f, 1, P))
            n_nl = len(rows_j) - len(cv)
            J_const = sp.csr_matrix((cv, (position[rows_j[n_nl:]], cols_j[n_nl:])), shape=(n_g, self.n_x))
            grad_l = (_scatter(self.n_x, self.zidx, lgrad) + lam_f * (ca.mtimes(Qm, x) + cm)
                      + ca.mtimes(dm(J_const.T), lam_g))
            opts["hess_lag_grad"] = ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [grad_l, hess],
                                                ["x", "p", "lam_f", "lam_g"], ["grad_gamma_x", "hess_gamma_x_x"])
        return nlp, opts

    def _jacobian_triplets(self, sp_Jz: ca.Sparsity, Jw_const: np.ndarray, ng: int,
                           nw: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows and columns of the constraint Jacobian's nonzeros - every point's nonlinear block
        (pattern ``sp_Jz`` placed at zidx), then the constant parts (the linear inputs' ``Jw_const W_j``
        per point, then D) - and the constant parts' values."""
        P = self.zidx.shape[1]
        jr, jc = sp_Jz.get_triplet()
        jr, jc = np.array(jr, int), np.array(jc, int)
        rows_nl = (np.arange(P)[:, None] * ng + jr[None, :]).ravel()
        cols_nl = self.zidx[jc[None, :].repeat(P, 0), np.arange(P)[:, None]].ravel()
        # every point's Jw_const W_j at once: blockdiag(Jw_const, ..., Jw_const) W (rows j ng + r)
        block = sp.coo_matrix(sp.kron(sp.identity(P, format="csr"), sp.csr_matrix(Jw_const), format="csr")
                              @ self.W.tocsr())
        block.eliminate_zeros()
        const_rows, const_cols, const_vals = [block.row], [block.col], [block.data]
        Dc = sp.coo_matrix(self.D)
        const_rows.append(Dc.row + ng * P)
        const_cols.append(Dc.col)
        const_vals.append(Dc.data)
        return (np.concatenate([rows_nl, np.concatenate(const_rows)]),
                np.concatenate([cols_nl, np.concatenate(const_cols)]), np.concatenate(const_vals))

    def _hessian_triplets(self, sp_H: ca.Sparsity) -> tuple[np.ndarray, np.ndarray, list, sp.coo_matrix]:
        """Upper-triangle rows and columns of the Lagrangian Hessian: the per-point blocks (pattern
        ``sp_H`` placed at zidx; ``keep_idx`` their kept nonzeros), then Q's upper triangle ``Qu``."""
        P = self.zidx.shape[1]
        hr, hc = sp_H.get_triplet()
        hr, hc = np.array(hr, int), np.array(hc, int)
        grow = self.zidx[hr[None, :].repeat(P, 0), np.arange(P)[:, None]].ravel()
        gcol = self.zidx[hc[None, :].repeat(P, 0), np.arange(P)[:, None]].ravel()
        keep = grow <= gcol
        Qu = sp.triu(sp.coo_matrix(self.Q)).tocoo()
        rows_h = np.concatenate([grow[keep], Qu.row])
        cols_h = np.concatenate([gcol[keep], Qu.col])
        return rows_h, cols_h, np.flatnonzero(keep).tolist(), Qu


#: id(point) -> (point, its derivative functions, the compile mode they were made under)
_DERIVATIVE_MEMO: dict = {}


def _derivatives_of(pt: ca.Function, residual: Optional[ca.Function] = None, hessian: str = "exact") -> list:
    """:func:`point_derivatives` through the compile cache, memoized per point Function object and
    Hessian: a cache lookup serializes and hashes the point's whole graph (seconds for 2 x 89 contact
    elements), and the homotopy stages build their NLPs from one point function."""
    mode = (compiled.mode("nlp"), compiled.cache_dir())
    memo_key = (id(pt), hessian)
    hit = _DERIVATIVE_MEMO.get(memo_key)
    if hit is not None and hit[0] is pt and hit[2] == mode:
        return list(hit[1])
    # the exact recipe keeps its key (libraries cached before the Gauss-Newton option stay valid)
    keyed, tag = ([pt], DERIVATIVES) if hessian == "exact" else ([pt, residual], f"{DERIVATIVES}-{hessian}")
    fns = compiled.cached(keyed, lambda: point_derivatives(pt, residual, hessian), tag, with_jacobian=["pt_f"])
    if mode[0] == "background" and not fns[0].is_a("External"):
        return list(fns)  # compiling: ask the cache again next time (it swaps in the library when ready)
    _DERIVATIVE_MEMO[memo_key] = (pt, fns, mode)
    while len(_DERIVATIVE_MEMO) > 8:
        _DERIVATIVE_MEMO.pop(next(iter(_DERIVATIVE_MEMO)))
    return list(fns)


def _lagrangian_gradient(pt: ca.Function) -> ca.Function:
    """(z, w, theta, lam, sigma) -> sigma dphi/dz + (dg/dz)' lam of one point (VM; one reverse sweep)."""
    z = ca.SX.sym("z", pt.size1_in(0))
    w = ca.SX.sym("w", pt.size1_in(1))
    th = ca.SX.sym("theta", pt.size1_in(2))
    lam = ca.SX.sym("lam", pt.size1_out(0))
    sig = ca.SX.sym("sigma")
    gp, phi = pt(z, w, th)
    return ca.Function("pt_lgrad", [z, w, th, lam, sig], [ca.gradient(sig * phi + ca.dot(lam, gp), z)])


def dm(M: sp.spmatrix) -> ca.DM:
    """scipy sparse -> CasADi DM with the same sparsity (CCS, so nonzeros keep their order)."""
    M = sp.csc_matrix(M)
    M.sort_indices()
    sparsity = ca.Sparsity(M.shape[0], M.shape[1], M.indptr.tolist(), M.indices.tolist())
    return ca.DM(sparsity, M.data.astype(float))


def _scatter(n: int, zidx: np.ndarray, values: ca.MX) -> ca.MX:
    """Vector (n,) with values (nz, P) placed at zidx (disjoint), zeros elsewhere."""
    nz, P = zidx.shape
    rows = zidx.ravel(order="F")
    sparsity, position = _csc_order(n, 1, rows, np.zeros(len(rows), int))
    return ca.densify(_place(sparsity, position, ca.vec(values)))
