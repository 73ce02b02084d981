"""The recovery NLP (see :mod:`slipocp.recovery.case` for the problem): direct collocation on [L, T].

Decision variables (scaled like :mod:`slipocp.ocp.problem`): q, v at the scheme's points, a at its
dynamics points, and the corrective moments dU at the moment nodes after L (dU(L) = 0 is fixed).
Per dynamics point j (:class:`slipocp.codegen.structured.PointwiseNLP`, the dry solve's machinery):

    rnea(q, v, a, F_contact,smoothed(mu)) - B (u_dry(t_j) + S dU(t_j)) - tau_passive = 0
    heel_x - heel_x,dry <= m slip_max ;  pelvis_y,dry - pelvis_y <= m drop_max      (path)
    heel_vx - heel_vx,dry <= m v_max ;  XcoM_rel,dry - XcoM_rel <= m xcom_margin     (last point only)

with m = ``collocation_margin``; u_dry(t_j), mu and the dry replay's values enter as per-point
parameters.  The scheme's defects are linear (constant Jacobian), the effort int sum dU^2 dt is an
exact quadratic (mass matrix), so the point cost is zero and IPOPT sees the dynamics' curvature only
through the constraints.  The initial state is pinned to the exact passive run's state at L.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sps

from slipocp.codegen.structured import PointwiseNLP
from slipocp.conventions import mu_vector
from slipocp.model.controls import interpolate_moments, linear_interpolation_matrix
from slipocp.ocp import ipopt as ip
from slipocp.ocp.problem import NLP, SCALE_A, SCALE_RES, SCALE_U, _sx_to_sparse
from slipocp.ocp.transcription import get_scheme

#: the effort's normalisation in the NLP objective: (100 N m)^2 over 0.1 s costs one unit
EFFORT_SCALE = SCALE_U ** 2 * 0.1


def _point_function(case, smoothing):
    """point(z, w, theta) -> (g, 0): dynamics residual / SCALE_RES and the 4 criterion deviations.
    z = scaled (q, v, a); w = scaled dU (nj,); theta = (u_dry (nu,), mu (2,), dry raw values (4,))."""
    pl = case.plant
    nq, nu, nj = pl.nq, pl.nu, len(case.joints)
    z, w, th = ca.SX.sym("z", 3 * nq), ca.SX.sym("w", nj), ca.SX.sym("theta", nu + 6)
    q, v, a = z[:nq], z[nq:2 * nq], z[2 * nq:] * SCALE_A
    u = th[:nu] + ca.mtimes(ca.DM(case.S), w * SCALE_U)
    res = pl.residual_expr(q, v, a, u, th[nu:nu + 2], smoothing)["residual"]
    raw, ref = case.raw_fn(q, v), th[nu + 2:]
    dev = ca.vertcat(raw[0] - ref[0], ref[1] - raw[1], raw[2] - ref[2], ref[3] - raw[3])
    return ca.Function("recovery_point", [z, w, th], [ca.vertcat(res / SCALE_RES, dev), ca.SX(0)],
                       ["z", "w", "theta"], ["g", "phi"])


#: IPOPT options of the recovery NLP beyond the problem's ``ipopt`` section.  The effort optimum is
#: flat (many corrections are nearly as cheap): stop at an acceptable point (dual infeasibility
#: 1e-3 for 5 iterations) but only with the constraints met to 1e-6 (IPOPT's default 1e-2 is not a
#: solution of the dynamics).  Passed through the NLP's option dict, which ipopt.solve merges.
EXTRA_IPOPT = {"ipopt.acceptable_tol": 1e-3, "ipopt.acceptable_iter": 5, "ipopt.acceptable_constr_viol_tol": 1e-6}


def solve_correction(case, mu: float, k_lat: int, passive, progress: bool = False, warm: dict | None = None,
                     offsets: np.ndarray | None = None):
    """IPOPT on the recovery NLP of one cell -> (SolveResult, dU nodes (nj, M) over [0, T], report dict,
    the solution's variables (for a warm start of a neighbouring cell with the same latency)).
    ``warm``: variables of a solved cell of the same latency (its q, v, a, du), else the passive run.
    ``offsets`` (4,): shift each criterion limit of the collocation by this (the forward run's excess
    over the collocation's on a previous attempt, see :func:`slipocp.recovery.case.recovery_cell`)."""
    cfg, pl = case.cfg, case.plant
    nq, nj = pl.nq, len(case.joints)
    L, To, N, scheme, t_pts, di = _grid(case, k_lat)
    P = len(t_pts)
    Pd = len(di)
    nodes = case.t_nodes[k_lat:]
    K = len(nodes) - 1                                       # free dU nodes (after L)
    Lm = linear_interpolation_matrix(nodes, t_pts)[:, 1:]    # (P, K): dU(L) = 0
    blocks, n_x = _layout(nq, nj, P, Pd, K)

    def index(name):
        start, shape, _ = blocks[name]
        return start + np.arange(shape[0] * shape[1]).reshape(shape, order="F")

    iq, iv, ia, idu = (index(b) for b in ("q", "v", "a", "du"))
    zidx = np.vstack([iq[:, di], iv[:, di], ia])
    W = _du_interpolation(Lm, di, idu, n_x)
    u_dry = interpolate_moments(case.t_nodes, case.u_dry, t_pts[di])
    ref = np.vstack([np.interp(t_pts[di], case.dry.t, r) for r in case.dry_raw])
    theta = np.vstack([u_dry, np.repeat(np.asarray(mu_vector(case.leg, mu), float).reshape(2, 1), Pd, 1), ref])
    D = _defects(scheme, blocks, n_x, To, N)
    Q = _effort_hessian(_free_mass(K, case.dt), idu, n_x)
    point = _point_function(case, case.smoothing)
    nlp_dict, derivs = PointwiseNLP(point, zidx, W, theta, D, Q, np.zeros(n_x), n_x).build()
    lbx, ubx = _bounds(case, blocks, index, passive, k_lat, n_x)
    lbg, ubg = _constraint_bounds(case, Pd, D.shape[0], np.zeros(4) if offsets is None else offsets)
    nlp = NLP(nlp_dict, {**derivs, **EXTRA_IPOPT}, np.zeros(n_x), lbx, ubx, lbg, ubg, blocks, None, False)
    start = _guess(passive, t_pts, di, nj, K)
    if warm is not None and "solution" in warm:        # a shorter latency's solution
        warm = shifted_warm(case, warm["solution"], warm["latency_s"], k_lat)
    warm_used = warm is not None and all(np.shape(warm.get(k)) == np.shape(start[k]) for k in start)
    if warm_used:
        start = {k: np.asarray(warm[k], float) for k in start}
    nlp.x0 = np.clip(nlp.pack(start), lbx, ubx)
    opts = case.problem.ipopt.model_copy(update={"max_iter": case.cfg.max_iter})
    res = ip.solve(nlp, opts, label=f"recover mu={mu:.2f} L={L * 1000:.0f}ms", progress=progress)
    vals = nlp.unpack(res.x)
    du = np.zeros((nj, len(case.t_nodes)))
    du[:, k_lat + 1:] = vals["du"]
    dev_end = _deviation_at_end(case, vals, theta)
    report = {"intervals": N, "points": P, "n_x": n_x, "scheme": scheme.name,
              "effort_N2m2s": float(res.objective * EFFORT_SCALE), "end_deviations": dev_end,
              "margin": cfg.collocation_margin, "warm_start": warm_used}
    return res, du, report, vals



def _grid(case, k_lat: int):
    """(L, T - L, intervals N, scheme, point times (P,), dynamics-point indices) of a cell's mesh:
    ``recovery.mesh_step_s`` intervals from L to the horizon."""
    L = float(case.t_nodes[k_lat])
    To = case.T - L
    N = max(2, int(round(To / case.cfg.mesh_step_s)))
    scheme = get_scheme(case.problem.mesh.scheme)
    return L, To, N, scheme, L + scheme.times(To, N), scheme.dynamics_points(N)


def shifted_warm(case, solution: dict, latency: float, k_lat: int) -> dict | None:
    """A solution of the same mu at a shorter latency as the start of this cell: its q, v, a and dU at
    the points / nodes of this cell's mesh (which are a subset of the shorter latency's when both
    latencies fall on the mesh grid), else None.  The state at L is then re-pinned to the passive
    run's by the bounds (the neighbour's correction was already acting there)."""
    _, _, _, _, t_new, di_new = _grid(case, k_lat)
    _, _, _, _, t_old, di_old = _grid(case, case.latency_index(latency))

    def pick(t_from, t_to):
        k = np.searchsorted(t_from, t_to - 1e-9)
        ok = np.all(k < len(t_from)) and np.allclose(t_from[np.minimum(k, len(t_from) - 1)], t_to, atol=1e-9)
        return k if ok else None

    kp, ka = pick(t_old, t_new), pick(t_old[di_old], t_new[di_new])
    kn = pick(case.t_nodes[case.latency_index(latency) + 1:], case.t_nodes[k_lat + 1:])
    try:
        q, v, a, du = (np.asarray(solution[k], float) for k in ("q", "v", "a", "du"))
    except KeyError:
        return None
    if kp is None or ka is None or kn is None or q.shape[1] != len(t_old) or du.shape[1] <= int(kn.max()):
        return None
    return {"q": q[:, kp], "v": v[:, kp], "a": a[:, ka], "du": du[:, kn]}


def _layout(nq: int, nj: int, P: int, Pd: int, K: int) -> tuple[dict, int]:
    """The decision vector's blocks ``name -> (offset, shape, scale)``: q and v at every point, a at
    the dynamics points, the K free dU nodes; and its length."""
    blocks, off = {}, 0
    for name, shape, scale in (("q", (nq, P), 1.0), ("v", (nq, P), 1.0), ("a", (nq, Pd), SCALE_A),
                               ("du", (nj, K), SCALE_U)):
        blocks[name] = (off, shape, scale)
        off += shape[0] * shape[1]
    return blocks, off


def _du_interpolation(Lm: np.ndarray, di: np.ndarray, idu: np.ndarray, n_x: int) -> sps.csr_matrix:
    """W (nj * Pd, n_x): dU at each dynamics point, linear in the free dU nodes (rows ``Lm``)."""
    nj = idu.shape[0]
    rows, cols, vals = [], [], []
    for j, pj in enumerate(di):
        for k in np.flatnonzero(Lm[pj]):
            rows += [j * nj + m for m in range(nj)]
            cols += list(idu[:, k])
            vals += [Lm[pj, k]] * nj
    return sps.coo_matrix((vals, (rows, cols)), shape=(nj * len(di), n_x)).tocsr()


def _effort_hessian(Mk: np.ndarray, idu: np.ndarray, n_x: int) -> sps.csr_matrix:
    """Hessian (n_x, n_x) of the scaled effort: 2 Mk per joint on its dU nodes."""
    Q = sps.lil_matrix((n_x, n_x))
    for m in range(idu.shape[0]):
        Q[np.ix_(idu[m], idu[m])] = 2.0 * Mk * SCALE_U ** 2 / EFFORT_SCALE
    return Q.tocsr()

def mass_matrix(K: int, dt: float) -> np.ndarray:
    """M (K, K) with int u(t)^2 dt = u' M u for u piecewise linear on K evenly spaced nodes."""
    M = np.diag(np.full(K, 4.0)) + np.diag(np.ones(K - 1), 1) + np.diag(np.ones(K - 1), -1)
    M[0, 0] = M[-1, -1] = 2.0
    return M * dt / 6.0


def _free_mass(K: int, dt: float) -> np.ndarray:
    """Mass matrix of the K free nodes after L (dU(L) = 0 drops the first row/column)."""
    return mass_matrix(K + 1, dt)[1:, 1:]


def _defects(scheme, blocks: dict, n_x: int, T: float, N: int):
    xs = ca.SX.sym("x", n_x)

    def blk(name):
        start, shape, scale = blocks[name]
        return ca.reshape(xs[start:start + shape[0] * shape[1]], *shape) * scale

    return _sx_to_sparse(ca.jacobian(scheme.defects(blk("q"), blk("v"), blk("a"), T, N), xs))


def _bounds(case, blocks, index, passive, k_lat: int, n_x: int):
    """Ranges of motion on q, |v| <= 50, |dU| <= bound_Nm; the state at L pinned to the passive run's."""
    lbx, ubx = np.full(n_x, -np.inf), np.full(n_x, np.inf)
    model = case.plant.pm.model
    i_L = int(np.argmin(np.abs(passive.t - case.t_nodes[k_lat])))

    def put(name, lo, hi, cols=slice(None)):
        idx = index(name)[:, cols]
        scale = blocks[name][2]
        lbx[idx] = np.broadcast_to(np.reshape(lo, (-1, 1)) if np.ndim(lo) else lo, idx.shape) / scale
        ubx[idx] = np.broadcast_to(np.reshape(hi, (-1, 1)) if np.ndim(hi) else hi, idx.shape) / scale

    put("q", model.lowerPositionLimit, model.upperPositionLimit)
    put("v", -50.0, 50.0)
    put("du", -case.cfg.bound_Nm, case.cfg.bound_Nm)
    put("q", passive.q[:, i_L], passive.q[:, i_L], cols=slice(0, 1))
    put("v", passive.v[:, i_L], passive.v[:, i_L], cols=slice(0, 1))
    return lbx, ubx


def _constraint_bounds(case, Pd: int, n_lin: int, offsets: np.ndarray):
    """Per dynamics point: nv residuals = 0, then the 4 deviations (path rows everywhere, terminal rows
    at the last point only, both at collocation_margin x the limit, shifted by ``offsets``); linear
    defects = 0.  The slip-velocity row is one-sided (a heel drawn back is not a slip)."""
    nv = case.plant.nv
    m = case.cfg.collocation_margin
    lim = case.limits() * m - offsets
    ng = nv + 4
    lb, ub = np.zeros((ng, Pd)), np.zeros((ng, Pd))
    lb[nv:], ub[nv:] = -np.inf, np.inf
    ub[nv + 0], ub[nv + 1] = lim[0], lim[1]
    ub[nv + 2, -1] = lim[2]
    ub[nv + 3, -1] = lim[3]
    return (np.concatenate([lb.ravel(order="F"), np.zeros(n_lin)]),
            np.concatenate([ub.ravel(order="F"), np.zeros(n_lin)]))


def _guess(passive, t_pts, di, nj: int, K: int) -> dict:
    """The passive run (dU = 0) at the collocation points: q, v interpolated, a = dv/dt."""
    q = np.vstack([np.interp(t_pts, passive.t, r) for r in passive.q])
    v = np.vstack([np.interp(t_pts, passive.t, r) for r in passive.v])
    acc = np.gradient(passive.v, passive.t, axis=1)
    a = np.vstack([np.interp(t_pts[di], passive.t, r) for r in acc])
    return {"q": q, "v": v, "a": a, "du": np.zeros((nj, K))}


def _deviation_at_end(case, vals, theta) -> dict:
    """The collocation's own criterion values: path maxima over the points and terminal values at T,
    in the keys of :meth:`slipocp.recovery.case.RecoveryCase.judge` (to compare with the forward run's)."""
    q, v = vals["q"][:, 1:], vals["v"][:, 1:]          # the dynamics points (Radau: all but t = L)
    raw = np.asarray(case.raw_fn.map(q.shape[1])(q, v))
    dev = case.deviations(raw, theta[-4:])
    return {"slip_max_m": float(dev[0].max()), "pelvis_drop_max_m": float(dev[1].max()),
            "slip_velocity_end_m_s": float(dev[2, -1]), "xcom_behind_end_m": float(dev[3, -1])}
