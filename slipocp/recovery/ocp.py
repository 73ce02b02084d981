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
from slipocp.ocp.problem import NLP, SCALE_RES, SCALE_U
from slipocp.ocp.transcription import SCALE_A, Transcription, get_scheme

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
    cfg = case.cfg
    nj = len(case.joints)
    nodes = case.t_nodes[k_lat:]
    K = len(nodes) - 1                                       # free dU nodes (after L)
    tx = cell_mesh(case, k_lat, extra=[("du", (nj, K), SCALE_U)])
    L, N, t_pts, di, P, Pd, n_x = tx.t0, tx.N, tx.t_points, tx.dyn_idx, tx.P, tx.Pd, tx.n_x
    Lm = linear_interpolation_matrix(nodes, t_pts)[:, 1:]    # (P, K): dU(L) = 0
    zidx = tx.point_states()
    W = tx.point_inputs([("du", Lm[di])])
    u_dry = interpolate_moments(case.t_nodes, case.u_dry, t_pts[di])
    ref = np.vstack([np.interp(t_pts[di], case.dry.t, r) for r in case.dry_raw])
    theta = np.vstack([u_dry, np.repeat(np.asarray(mu_vector(case.leg, mu), float).reshape(2, 1), Pd, 1), ref])
    D = tx.defect_matrix()
    Q = _effort_hessian(_free_mass(K, case.dt), tx.index("du"), n_x)
    point = _point_function(case, case.smoothing)
    nlp_dict, derivs = PointwiseNLP(point, zidx, W, theta, D, Q, np.zeros(n_x), n_x).build()
    lbx, ubx = _bounds(case, tx, passive, k_lat)
    lbg, ubg = _constraint_bounds(case, Pd, D.shape[0], np.zeros(4) if offsets is None else offsets)
    nlp = NLP(nlp_dict, {**derivs, **EXTRA_IPOPT}, np.zeros(n_x), lbx, ubx, lbg, ubg, tx, None, False)
    start = _guess(passive, t_pts, di, nj, K)
    if warm is not None and "solution" in warm:        # a shorter latency's solution
        warm = shifted_warm(case, warm["solution"], warm["latency_s"], k_lat)
    warm_used = warm is not None and all(np.shape(warm.get(k)) == np.shape(start[k]) for k in start)
    if warm_used:
        start = {k: np.asarray(warm[k], float) for k in start}
    nlp.x0 = np.clip(nlp.pack(start), lbx, ubx)
    # exact Hessian (the recovery NLP's own); MUMPS' scaling kept as before issue 26 (measured only on the dry solve)
    opts = case.problem.ipopt.model_copy(update={"max_iter": case.cfg.max_iter, "mumps_scaling": True})
    res = ip.solve(nlp, opts, label=f"recover mu={mu:.2f} L={L * 1000:.0f}ms", progress=progress)
    vals = nlp.unpack(res.x)
    du = np.zeros((nj, len(case.t_nodes)))
    du[:, k_lat + 1:] = vals["du"]
    dev_end = _deviation_at_end(case, vals, theta)
    report = {"intervals": N, "points": P, "n_x": n_x, "scheme": tx.scheme.name,
              "effort_N2m2s": float(res.objective * EFFORT_SCALE), "end_deviations": dev_end,
              "margin": cfg.collocation_margin, "warm_start": warm_used}
    return res, du, report, vals



def cell_mesh(case, k_lat: int, extra=()) -> Transcription:
    """A cell's transcription: ``recovery.mesh_step_s`` intervals of the problem's scheme from the
    latency L = t_nodes[k_lat] to the horizon, with the problem's ``extra`` blocks."""
    L = float(case.t_nodes[k_lat])
    N = max(2, int(round((case.T - L) / case.cfg.mesh_step_s)))
    return Transcription(get_scheme(case.problem.mesh.scheme), case.T - L, N, case.plant.nq, extra, t0=L)


def shifted_warm(case, solution: dict, latency: float, k_lat: int) -> dict | None:
    """A solution of the same mu at a shorter latency as the start of this cell: its q, v, a and dU at
    the points / nodes of this cell's mesh (which are a subset of the shorter latency's when both
    latencies fall on the mesh grid), else None.  The state at L is then re-pinned to the passive
    run's by the bounds (the neighbour's correction was already acting there)."""
    new, old = cell_mesh(case, k_lat), cell_mesh(case, case.latency_index(latency))
    t_new, di_new, t_old, di_old = new.t_points, new.dyn_idx, old.t_points, old.dyn_idx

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


def _bounds(case, tx: Transcription, passive, k_lat: int):
    """Ranges of motion on q, |v| <= 50, |dU| <= bound_Nm; the state at L pinned to the passive run's."""
    model = case.plant.pm.model
    i_L = int(np.argmin(np.abs(passive.t - case.t_nodes[k_lat])))
    return (tx.bounds().set("q", model.lowerPositionLimit, model.upperPositionLimit).set("v", -50.0, 50.0)
            .set("du", -case.cfg.bound_Nm, case.cfg.bound_Nm).pin_initial_state(passive.q[:, i_L], passive.v[:, i_L])
            .arrays())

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
