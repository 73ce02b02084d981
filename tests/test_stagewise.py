"""Issue 26: the Gauss-Newton Hessian, the stage-wise formulation (the same NLP ordered interval by
interval, for FATROP) and the FATROP driver.  The small problems use the real trial with 15 contact
elements per foot on a coarse mesh (seconds); the default-problem iteration count rides on the
session's real-trial solve (slow)."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import scipy.sparse as sp

from slipocp.codegen.structured import PointwiseNLP, point_derivatives
from slipocp.config import Problem
from slipocp.ocp import goals as G


# ------------------------------------------------------------------------------ Gauss-Newton
def _lsq_point():
    """A point function whose cost is a least-squares sum e'e of nonlinear residuals."""
    z, w, th = ca.SX.sym("z", 3), ca.SX.sym("w", 2), ca.SX.sym("theta", 2)
    e = ca.vertcat(ca.sin(z[0]) - th[0], z[1] * z[2] - th[1], 0.5 * z[2] ** 2)
    g = ca.vertcat(z[0] * ca.cos(z[1]) + w[0], z[2] ** 3 - z[0] + 2 * w[1])
    point = ca.Function("point", [z, w, th], [g, ca.dot(e, e)], ["z", "w", "theta"], ["g", "phi"])
    lsq = ca.Function("lsq", [z, w, th], [e], ["z", "w", "theta"], ["e"])
    return point, lsq, e, z


def test_gauss_newton_hessian_is_2_jt_j_and_positive_semidefinite():
    """hess = 2 sigma J_e' J_e: no constraint curvature, no residual curvature; positive semidefinite
    for any multipliers (so IPOPT needs no inertia correction); the exact Hessian differs."""
    point, lsq, e, z = _lsq_point()
    gn = point_derivatives(point, lsq, "gauss-newton")[3]
    exact = point_derivatives(point, lsq, "exact")[3]
    J = ca.Function("J", [z], [ca.jacobian(e, z)])
    rng = np.random.default_rng(3)
    for _ in range(5):
        zz, ww, tt, lam, sig = rng.normal(size=3), rng.normal(size=2), rng.normal(size=2), rng.normal(size=2), 0.7
        H = np.asarray(ca.densify(gn(zz, ww, tt, lam, sig)))
        Jz = np.asarray(J(zz))
        assert np.allclose(H, 2 * sig * Jz.T @ Jz, atol=1e-12)
        assert np.linalg.eigvalsh(H).min() > -1e-12
        assert not np.allclose(H, np.asarray(ca.densify(exact(zz, ww, tt, lam, sig))))
    with pytest.raises(ValueError, match="residual function"):
        point_derivatives(point, None, "gauss-newton")


def test_goal_residuals_square_to_the_integrand():
    """Each goal's least-squares residuals (the Gauss-Newton input) square-sum to its integrand."""
    from slipocp.config import TrackingWeights
    from slipocp.conventions import COORDINATES

    tr = TrackingWeights(cop_weight=2.0, pelvis_translation_weight=0.5)
    idx = {n: k for k, n in enumerate(COORDINATES)}
    goals = G.tracking_goals(tr, idx, 700.0)
    assert {g.name for g in goals} == {"rotations", "grf", "pelvis_translation", "cop"}
    rng = np.random.default_rng(5)
    q = ca.SX.sym("q", len(COORDINATES))
    grf, cop = ca.SX.sym("grf", 4), ca.SX.sym("cop", 2)
    for g in goals:
        t = ca.SX.sym("t", g.n_targets)
        f = ca.Function("f", [q, grf, cop, t], [g.integrand(q, grf, t, cop),
                                                 ca.sumsqr(ca.vertcat(*g.residuals(q, grf, t, cop)))])
        targets = rng.normal(size=g.n_targets)
        if g.name == "cop":
            targets[2:] = [1.0, 0.0]    # the gates
        a, b = f(rng.normal(size=len(COORDINATES)), 300 * rng.normal(size=4), rng.normal(size=2), targets)
        assert float(a) == pytest.approx(float(b), rel=1e-12)


def test_row_order_permutes_rows_jacobian_and_multipliers():
    """PointwiseNLP's row_order: g, its Jacobian and the Hessian's multipliers permuted together
    (the Hessian with multipliers in the new order equals the old one with them in the old order)."""
    point, lsq, _, _ = _lsq_point()
    P, nz, nw, n_x = 4, 3, 2, 14
    zidx = np.arange(nz * P).reshape(P, nz).T
    W = sp.lil_matrix((nw * P, n_x))
    for j in range(P):
        W[j * nw, 12] = 1.0 + j
        W[j * nw + 1, 13] = -1.0
    theta = np.random.default_rng(0).normal(size=(2, P))
    D = sp.random(3, n_x, density=0.5, random_state=4, format="csr")
    Q = sp.diags(np.r_[np.zeros(12), 1.0, 2.0]).tocsr()
    base = PointwiseNLP(point, zidx, W.tocsr(), theta, D, Q, np.zeros(n_x), n_x)
    order = np.random.default_rng(1).permutation(2 * P + 3)
    perm = PointwiseNLP(point, zidx, W.tocsr(), theta, D, Q, np.zeros(n_x), n_x, row_order=order)
    (n0, d0), (n1, d1) = base.build(), perm.build(lagrangian_gradient=True)
    x = np.random.default_rng(2).normal(size=n_x)
    lam = np.random.default_rng(3).normal(size=2 * P + 3)
    g0 = np.asarray(ca.Function("g", [n0["x"]], [n0["g"]])(x)).ravel()
    g1 = np.asarray(ca.Function("g", [n1["x"]], [n1["g"]])(x)).ravel()
    assert np.array_equal(g1, g0[order])
    J0 = np.asarray(ca.densify(d0["jac_g"](x, [])[1]))
    J1 = np.asarray(ca.densify(d1["jac_g"](x, [])[1]))
    assert np.array_equal(J1, J0[order])
    H0 = np.asarray(ca.densify(d0["hess_lag"](x, [], 0.3, lam)))
    H1 = np.asarray(ca.densify(d1["hess_lag"](x, [], 0.3, lam[order])))
    assert np.allclose(H0, H1, atol=1e-14)
    # FATROP's pair: the Lagrangian's gradient sigma grad f + J' lam, with the same Hessian
    grad_l, H2 = d1["hess_lag_grad"](x, [], 0.3, lam[order])
    ref = 0.3 * np.asarray(d1["grad_f"](x, [])[1]).ravel() + J1.T @ lam[order]
    assert np.allclose(np.asarray(grad_l).ravel(), ref, atol=1e-12)
    assert np.array_equal(np.asarray(ca.densify(H2)), H1)


def test_solver_section_is_validated():
    with pytest.raises(ValueError, match="stagewise"):
        Problem.model_validate({"solver": {"name": "fatrop", "formulation": "pointwise"}})
    with pytest.raises(ValueError, match="final_duals"):
        Problem.model_validate({"solver": {"formulation": "stagewise"}, "homotopy": {"final_duals": True}})
    assert Problem.model_validate({"solver": {"name": "fatrop"}}).solver.stagewise
    assert not Problem().solver.stagewise


# ------------------------------------------------------------------------------ the stage-wise NLP
@pytest.fixture(scope="module")
def small(shared_data, root):
    from slipocp.ocp.guess import data_guess
    from slipocp.ocp.problem import TrackingProblem
    from slipocp.tracking.prepare import prepare

    prep = prepare(root / "subjects" / "opensim_subject01.yaml",
                   ["contact.elements_per_foot=15", "contact.spacing_m=0.04"])
    out = {}
    for form in ("pointwise", "stagewise"):
        cfg = prep.problem.model_copy(update={"solver": prep.problem.solver.model_copy(update={"formulation": form})})
        tp = TrackingProblem(prep.plant, prep.window, cfg, prep.init, intervals=12)
        g = data_guess(prep.plant, prep.window, tp.t_points, tp.t_nodes, prep.init, cfg.smoothing)
        # the residual stage as the homotopy poses it (widths x homotopy.residual_smoothing_factor)
        out[form] = (tp, tp.build(cfg.smoothing.scaled(cfg.homotopy.residual_smoothing_factor), True, g))
    return prep, out


def test_stagewise_layout_carries_every_moment_node(small):
    """Every node is introduced once, carried while needed; every segment's rate term has a stage
    holding both nodes; FATROP's stage sizes add up to the decision vector and the rows."""
    _, out = small
    tp, nlp = out["stagewise"]
    tx = nlp.layout
    firsts = [m for k in range(tx.N) for m in tx.new[k]]
    assert sorted(firsts) == list(range(tx.M))
    for k in range(tx.N):
        held = set(tx.carried[k]) | set(tx.new[k])
        assert set(tx.carried[k + 1]) <= held
        for p in 1 + k * tx.s + np.arange(tx.s):                  # the stage's points use its own copies
            assert set(np.flatnonzero(tx.L[p])) <= held
    for m, k in enumerate(tx.segment_stage):
        assert {m, m + 1} <= set(tx.carried[k]) | set(tx.new[k])
    st = nlp.info["fatrop"]
    assert sum(st.nx) + sum(st.nu) == tx.n_x
    assert sum(st.ng) + sum(st.nx[1:]) == nlp.lbg.size
    assert st.nx[0] == 2 * tx.nq and st.nu[-1] == 0 and st.ng[-1] == 0


def test_stagewise_is_the_same_nlp(small):
    """On a trajectory that satisfies the Radau defects, the stage-wise NLP's objective and
    dynamics residuals equal the point-wise NLP's, and its gap-closing rows vanish; the FATROP
    pattern holds (gap rows: +1 on the next state, nothing of earlier stages)."""
    _, out = small
    (tp, pw), (_, sw) = out["pointwise"], out["stagewise"]
    tx = sw.layout
    x = tx.pack(pw.unpack(pw.x0))
    for k in range(tx.N):                                        # close the gaps: the Radau end state
        eq, ev = tx._radau_rows(k, tx.s - 1)
        x[tx.iq[k + 1]], x[tx.iv[k + 1]] = eq @ x, ev @ x
        for m in tx.carried[k + 1]:
            x[tx.iu[k + 1][m]] = x[tx.iu[k][m]]
    vals = tx.unpack(x)
    x_pw = pw.pack(vals)
    f_pw, g_pw = (np.asarray(v).ravel() for v in ca.Function("f", [pw.nlp["x"]], [pw.nlp["f"], pw.nlp["g"]])(x_pw))
    f_sw, g_sw = (np.asarray(v).ravel() for v in ca.Function("f", [sw.nlp["x"]], [sw.nlp["f"], sw.nlp["g"]])(x))
    assert f_sw[0] == pytest.approx(f_pw[0], rel=1e-10)
    n_dyn = tp.plant.nq * tp.Pd
    assert np.abs(g_pw[n_dyn:]).max() < 1e-9                      # the point-wise defects hold
    stage_rows = tx.nq * tx.s
    st = sw.info["fatrop"]
    dyn_sw, r = [], 0
    for k in range(tx.N):
        assert np.abs(g_sw[r:r + st.nx[k + 1]]).max() < 1e-9      # gap-closing rows
        dyn_sw.append(g_sw[r + st.nx[k + 1]: r + st.nx[k + 1] + stage_rows])
        r += st.nx[k + 1] + st.ng[k]
    assert np.allclose(np.concatenate(dyn_sw), g_pw[:n_dyn], atol=1e-9 * max(1.0, np.abs(g_pw[:n_dyn]).max()))
    J = sw.derivatives["jac_g"](x, [])[1]
    r = 0
    for k in range(tx.N):
        block = np.asarray(ca.densify(J[r:r + st.nx[k + 1], :]))
        nxt = tx.x_start[k + 1]
        assert np.array_equal(block[:, nxt:nxt + st.nx[k + 1]], np.eye(st.nx[k + 1]))
        assert not block[:, :tx.x_start[k]].any() and not block[:, nxt + st.nx[k + 1]:].any()
        r += st.nx[k + 1] + st.ng[k]


@pytest.mark.slow
def test_fatrop_and_ipopt_stay_at_the_default_optimum(real_runs):
    """The default (point-wise) solution of the real trial is the stage-wise NLP's optimum too: IPOPT
    and FATROP on the stage-wise layout, started from it with the exact Hessian, stop there within a
    few iterations at the same objective (the issue's bar is 1e-4 relative).  (From the data the two
    layouts take different paths; on a coarse 15-element variant they reached different local minima.)"""
    from slipocp.ocp import fatrop
    from slipocp.ocp.ipopt import solve
    from slipocp.ocp.problem import TrackingProblem

    r = real_runs(89)
    prep, sol = r["prep"], r["sol"]
    cfg = prep.problem.model_copy(update={"solver": prep.problem.solver.model_copy(update={"formulation": "stagewise"})})
    tp = TrackingProblem(prep.plant, prep.window, cfg, prep.init)
    nlp = tp.build(cfg.smoothing, False, sol.guess, hessian="exact")
    opts = cfg.ipopt.model_copy(update={"hessian": "exact", "max_iter": 50})
    for solver in (solve, fatrop.solve):
        res = solver(nlp, opts, progress=False, good_guess=True)
        assert res.success, res.return_status
        assert res.iterations <= 20
        assert res.objective == pytest.approx(sol.objective, rel=1e-6)


@pytest.mark.slow
def test_default_solve_takes_at_most_150_iterations(real_runs):
    """Issue 26 item 1: the default solve of the real trial within 150 solver iterations in total,
    converged (f3ecc54: 430 iterations, 277 + 5 + 148)."""
    r = real_runs(89)
    assert r["sol"].success and r["sol"].iterations <= 150, [s["iterations"] for s in r["sol"].stages]
    assert r["ev"]["dynamic_consistency"]["ok"]


def test_fatrop_failure_falls_back_to_ipopt(root):
    """solver.name: fatrop with an iteration limit FATROP cannot meet: IPOPT solves the stage again
    from the same start, both calls are recorded (solver, status), and the run is not called a success."""
    from slipocp.ocp.homotopy import solve_tracking
    from slipocp.tracking.prepare import prepare

    prep = prepare(root / "subjects" / "subject1.yaml",
                   ["solver.name=fatrop", "ipopt.max_iter=8", "contact.elements_per_foot=15", "contact.spacing_m=0.04",
                    "mesh.intervals=10", "homotopy.coarse_intervals=10"])
    sol = solve_tracking(prep.plant, prep.window, prep.problem, prep.init, progress=False)
    assert [s["solver"] for s in sol.stages] == ["fatrop", "ipopt"]
    assert not sol.stages[0]["success"] and sol.stages[0]["status"].startswith("fatrop:")
    assert sol.stages[1]["status"] == "Maximum_Iterations_Exceeded" and not sol.success
    assert sol.iterations == sum(s["iterations"] for s in sol.stages)
