"""Collocation schemes and the structured sparse derivatives (fast, no real data)."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import scipy.sparse as sp

from slipocp.codegen.structured import PointwiseNLP
from slipocp.model.controls import interpolate_moments, linear_interpolation_matrix
from slipocp.ocp.transcription import SCHEMES, WITHDRAWN, get_scheme


@pytest.mark.parametrize("name,order", [("radau", 3), ("radau3", 5)])
def test_scheme_converges_at_its_order(name, order):
    """Solve q'' = -q, q(0)=1, v(0)=0 over [0, 1] from the defects alone; the error at T falls
    with the mesh like h^order (within a margin) - Radau IIA with s stages is of order 2s - 1."""
    scheme = get_scheme(name)
    assert scheme.order == order
    errs = []
    for N in ((4, 8, 16) if order > 4 else (8, 16, 32)):
        P = scheme.n_points(N)
        di = scheme.dynamics_points(N)
        q = ca.SX.sym("q", 1, P)
        v = ca.SX.sym("v", 1, P)
        a = -q[:, di]                      # the dynamics, imposed at the dynamics points
        d = scheme.defects(q, v, a, 1.0, N)
        x = ca.vertcat(ca.vec(q), ca.vec(v))
        g = ca.vertcat(d, q[0] - 1, v[0])
        sol = ca.rootfinder("r", "newton", ca.Function("f", [x], [g]))(np.zeros(2 * P))
        qT = float(np.asarray(sol).ravel()[P - 1])
        errs.append(abs(qT - np.cos(1.0)))
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(rates > order - 0.5), (name, errs, rates)


def test_radau_tableau_matches_hairer_wanner():
    """The computed Butcher tableaux equal the published ones (Hairer & Wanner 1996, Table IV.5.5/5.6)."""
    c, A, b = get_scheme("radau").tableau
    assert np.allclose(c, [1 / 3, 1]) and np.allclose(A, [[5 / 12, -1 / 12], [3 / 4, 1 / 4]]) and np.allclose(b, [3 / 4, 1 / 4])
    c, A, b = get_scheme("radau3").tableau
    r6 = np.sqrt(6)
    assert np.allclose(c, [(4 - r6) / 10, (4 + r6) / 10, 1])
    assert np.allclose(A[0], [(88 - 7 * r6) / 360, (296 - 169 * r6) / 1800, (-2 + 3 * r6) / 225])
    assert np.allclose(b, [(16 - r6) / 36, (16 + r6) / 36, 1 / 9])
    for scheme in SCHEMES.values():  # the general construction agrees with the closed forms
        for x, y in zip(scheme.tableau, scheme.computed_tableau()):
            assert np.allclose(x, y, atol=1e-14)


def test_l_stability():
    """Stability function R(z) = 1 + z b^T (I - z A)^-1 1 tends to 0 as z -> -inf (stiff modes damped)
    and stays below 1 in modulus on the negative real axis."""
    for scheme in SCHEMES.values():
        _, A, b = scheme.tableau
        one = np.ones(len(b))
        for z in (-1e-2, -1.0, -1e2, -1e6):
            R = 1 + z * b @ np.linalg.solve(np.eye(len(b)) - z * A, one)
            assert abs(R) < 1
        assert abs(1 + -1e9 * b @ np.linalg.solve(np.eye(len(b)) + 1e9 * A, one)) < 1e-6


@pytest.mark.parametrize("name", sorted(WITHDRAWN))
def test_withdrawn_schemes_refused_with_reason(name):
    with pytest.raises(ValueError, match="withdrawn"):
        get_scheme(name)


def test_quadrature_weights_integrate_polynomials():
    for name in SCHEMES:
        s = get_scheme(name)
        t = s.times(0.19, 10)
        w = s.quadrature(0.19, 10)
        assert w.sum() == pytest.approx(0.19)
        assert w @ t == pytest.approx(0.19 ** 2 / 2)   # exact for linear integrands


def test_linear_interpolation_matrix():
    nodes = np.linspace(0, 0.19, 20)
    t = np.linspace(0, 0.19, 77)
    L = linear_interpolation_matrix(nodes, t)
    u = np.sin(nodes * 30)
    assert np.allclose(L @ u, np.interp(t, nodes, u))
    assert np.allclose(L.sum(1), 1)
    U = np.vstack([u, -2 * u])
    assert np.allclose(interpolate_moments(nodes, U, t), np.vstack([np.interp(t, nodes, row) for row in U]))


def test_structured_derivatives_match_casadi():
    """Custom grad_f / jac_g / hess_lag assembled from point functions equal CasADi's own
    derivatives of the same NLP (a random separable problem with linear inputs)."""
    rng = np.random.default_rng(0)
    nz, nw, nth, P, n_extra = 4, 2, 2, 6, 3
    n_x = nz * P + n_extra
    z = ca.SX.sym("z", nz)
    w = ca.SX.sym("w", nw)
    th = ca.SX.sym("th", nth)
    g = ca.vertcat(ca.sin(z[0]) * z[1] + w[0] - th[0], z[2] ** 3 - z[3] * z[0] + 2 * w[1])
    phi = th[1] * (ca.cos(z[1]) + z[3] ** 2 * z[2])
    point = ca.Function("point", [z, w, th], [g, phi])
    zidx = np.arange(nz * P).reshape(P, nz).T[[2, 0, 3, 1]]   # scattered, not contiguous
    W = sp.random(nw * P, n_x, density=0.3, random_state=1, format="lil")
    W[:, : nz * P] = 0
    W = W.tocsr()
    W.eliminate_zeros()
    theta = rng.standard_normal((nth, P))
    D = sp.random(5, n_x, density=0.4, random_state=2, format="csr")
    Qh = sp.random(n_x, n_x, density=0.1, random_state=3)
    Q = (Qh + Qh.T).tolil()
    Q[: nz * P, :] = 0
    Q[:, : nz * P] = 0
    Q = Q.tocsr()
    Q.eliminate_zeros()
    c = rng.standard_normal(n_x)
    nlp, der = PointwiseNLP(point, zidx, W, theta, D, Q, c, n_x).build()
    x, f, gg = nlp["x"], nlp["f"], nlp["g"]
    lf = ca.MX.sym("lf")
    lg = ca.MX.sym("lg", gg.shape[0])
    ref_grad = ca.Function("g", [x], [ca.gradient(f, x)])
    ref_jac = ca.Function("j", [x], [ca.jacobian(gg, x)])
    ref_hess = ca.Function("h", [x, lf, lg], [ca.triu(ca.hessian(lf * f + ca.dot(lg, gg), x)[0])])
    for _ in range(3):
        x0 = rng.standard_normal(n_x)
        l0 = rng.standard_normal(gg.shape[0])
        assert np.allclose(np.asarray(der["grad_f"](x0, [])[1]).ravel(), np.asarray(ref_grad(x0)).ravel(), atol=1e-10)
        dense = lambda m: np.asarray(ca.densify(m))  # noqa: E731
        assert np.allclose(dense(der["jac_g"](x0, [])[1]), dense(ref_jac(x0)), atol=1e-10)
        assert np.allclose(dense(der["hess_lag"](x0, [], 0.7, l0)), dense(ref_hess(x0, 0.7, l0)), atol=1e-10)
