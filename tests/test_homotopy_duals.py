"""Moving a stage's multipliers onto the final mesh (slipocp.ocp.homotopy.interpolate_duals): the layout
of the NLP's constraints and bounds, the identity on the same mesh, and exact transfer of a smooth
multiplier density (each multiplier = density(t) x h, per stage index)."""
from __future__ import annotations

import numpy as np
import pytest

from slipocp.ocp.guess import data_guess
from slipocp.ocp.homotopy import interpolate_duals
from slipocp.ocp.problem import TrackingProblem


@pytest.fixture(scope="module")
def problems(shared_data, root):
    from slipocp.tracking.prepare import prepare

    prep = prepare(root / "subjects" / "opensim_subject01.yaml",
                   ["contact.elements_per_foot=15", "contact.spacing_m=0.04"])
    out = {}
    for N in (10, 20):
        tp = TrackingProblem(prep.plant, prep.window, prep.problem, prep.init, N)
        g = data_guess(prep.plant, prep.window, tp.t_points, tp.t_nodes, prep.init, prep.problem.smoothing)
        out[N] = (tp, tp.build(prep.problem.smoothing, False, g))
    return out


def _layout(tp, nlp, dens_dyn, dens_def, h):
    """Multiplier vectors whose every entry is a density at its constraint's time x h."""
    nq, s, N = tp.plant.nq, tp.scheme.per_interval, tp.N
    t = tp.t_points[1:]                                   # the stage points, column k s + i
    dyn = np.vstack([dens_dyn(t, c) for c in range(nq)]) * h
    lam_g = [dyn.T.ravel()]
    for blk in range(2):
        vals = np.stack([dens_def(t, c + blk * nq) for c in range(nq)]) * h   # (nq, N s)
        lam_g.append(vals.reshape(nq, N, s).transpose(1, 2, 0).ravel())
    lam_x = np.zeros(nlp.x0.size)
    start, shape, _ = nlp.blocks["q"]
    q = np.hstack([np.arange(nq)[:, None] + 1.0, dyn])     # fixed initial state + per-point bounds
    lam_x[start:start + q.size] = q.reshape(-1, order="F")
    start, shape, _ = nlp.blocks["u"]
    lam_x[start:start + shape[0] * shape[1]] = np.arange(shape[0] * shape[1], dtype=float)
    return lam_x, np.concatenate(lam_g)


def test_same_mesh_is_identity(problems):
    tp, nlp = problems[20]
    rng = np.random.default_rng(0)
    lam_x, lam_g = rng.normal(size=nlp.x0.size), rng.normal(size=nlp.lbg.size)
    lx, lg = interpolate_duals(tp, nlp, lam_x, lam_g, tp, nlp)
    assert np.allclose(lg, lam_g, rtol=1e-13, atol=0)     # / h x h: rounding only
    assert np.allclose(lx, lam_x, rtol=1e-13, atol=0)


def test_smooth_density_moves_exactly(problems):
    """A density linear in time on each stage index is reproduced on the finer mesh (interior
    intervals: np.interp holds the end values), scaled by the new step; the fixed initial state's
    and the moment nodes' bound multipliers are copied."""
    (tp10, nlp10), (tp20, nlp20) = problems[10], problems[20]
    dyn = lambda t, c: 1.0 + c + 3.0 * t          # noqa: E731
    dfc = lambda t, c: 2.0 - 0.5 * c + 7.0 * t    # noqa: E731
    lx10, lg10 = _layout(tp10, nlp10, dyn, dfc, tp10.T / 10)
    lx_ref, lg_ref = _layout(tp20, nlp20, dyn, dfc, tp20.T / 20)
    lx, lg = interpolate_duals(tp10, nlp10, lx10, lg10, tp20, nlp20)
    assert lg.shape == lg_ref.shape and lx.shape == lx_ref.shape
    nq, s = tp20.plant.nq, tp20.scheme.per_interval
    interior = np.zeros((20, s), bool)
    interior[1:-1] = True                                  # intervals 1..18 lie inside the old midpoints
    mask_pts = interior.ravel()
    dyn_new, dyn_ref = lg[:nq * 40].reshape(40, nq), lg_ref[:nq * 40].reshape(40, nq)
    assert np.allclose(dyn_new[mask_pts], dyn_ref[mask_pts], rtol=1e-12, atol=1e-12)
    for blk in range(2):
        sl = slice(nq * 40 + blk * nq * 40, nq * 40 + (blk + 1) * nq * 40)
        a, b = lg[sl].reshape(20, s, nq), lg_ref[sl].reshape(20, s, nq)
        assert np.allclose(a[1:-1], b[1:-1], rtol=1e-12, atol=1e-12)
    start, shape, _ = nlp20.blocks["q"]
    q = lx[start:start + shape[0] * shape[1]].reshape(shape, order="F")
    assert np.array_equal(q[:, 0], np.arange(nq) + 1.0)
    start, shape, _ = nlp20.blocks["u"]
    assert np.array_equal(lx[start:start + shape[0] * shape[1]], np.arange(shape[0] * shape[1], dtype=float))


def test_stage_plan_and_coarse_tolerance():
    """The staged plan and homotopy.coarse_tol: looser IPOPT tolerances only before the final stage,
    never tighter than ipopt.tol, and the final stage always at ipopt.tol."""
    from slipocp.config import Problem
    from slipocp.ocp.homotopy import _stage_options, stage_plan

    cfg = Problem()
    assert [p[1:] for p in stage_plan(cfg)] == [(20, True), (20, False), (50, False)]
    assert _stage_options(cfg, final=False) is cfg.ipopt                       # default: off
    loose = cfg.model_copy(update={"homotopy": cfg.homotopy.model_copy(update={"coarse_tol": 1e-3})})
    o = _stage_options(loose, final=False)
    assert o.tol == 1e-3 and o.constr_viol_tol == 1e-3 and o.acceptable_tol == max(1e-3, cfg.ipopt.acceptable_tol)
    assert _stage_options(loose, final=True) is loose.ipopt
    tight = cfg.model_copy(update={"homotopy": cfg.homotopy.model_copy(update={"coarse_tol": 1e-9})})
    assert _stage_options(tight, final=False) is tight.ipopt
