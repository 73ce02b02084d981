"""Per-subject fore-aft placement of the shoe on the rear-foot, fitted to the force plate's centre of
pressure (issue 12 item 2 (b); science review 7356ad4, section 4 and defect 3).

Why: the shoe's origin in the calcaneus frame (:attr:`slipocp.config.Shoe.heel_in_calcn_m`) is a
guess made once for the generic model.  On the real trial it puts the leading foot's CoP 4-6 cm
anterior of the measured one, a 30-36 N m lever-arm error at 600 N that shows up as a missing knee
extensor moment and a doubled hip extensor moment against OpenSim's inverse dynamics.

What the fit does, without solving any tracking problem: at every data sample (100 Hz, the window)
where a foot's measured normal force exceeds the threshold (10 % BW), put the model in the *data*
pose (IK), take that foot's contact elements for a candidate shoe x offset, and lower the foot
rigidly until the elements' elastic forces (paper eq. 1, spring term: a0 a1 depth^a2 per element,
times the row multiplicity) carry exactly the measured normal force; the model's CoP is then the
force-weighted mean x of the elements.  Lowering the foot rigidly removes the one thing IK does not
give (the exact sole penetration) and keeps what it does give (the foot's pitch and position), so
the predicted CoP is a property of the sole geometry and its placement alone.  Damping and friction
are left out: they shift the CoP by the moment of the shear about the floor, a few mm at most.
The offset minimising the pooled RMS CoP error of the chosen feet over a grid is the answer; the
whole error curve is returned, so a flat or a boundary minimum is visible.  Only the x of
``heel_in_calcn_m`` is fitted (y was set from the ankle height at foot-flat and is left alone).
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
import pinocchio as pin
from scipy.optimize import brentq

from .contact import foot_contacts
from .conventions import FEET

#: candidate shifts of heel_in_calcn_m x from the subject's value [m]
DEFAULT_SHIFTS = tuple(np.round(np.arange(-0.08, 0.0301, 0.0025), 4))


def loaded_cop(x: np.ndarray, y: np.ndarray, mult: np.ndarray, a0a1: float, a2: float, normal_N: float) -> float:
    """CoP x [m] of rigidly connected elements at world (x, y) (K,) [m] with multiplicities (K,),
    lowered together until their elastic forces sum to ``normal_N`` [N]."""
    h = y - y.min()

    def gap(d):
        depth = np.clip(d - h, 0.0, None)
        return float((a0a1 * mult * depth ** a2).sum()) - normal_N

    d = brentq(gap, 0.0, 0.5, xtol=1e-9)
    f = a0a1 * mult * np.clip(d - h, 0.0, None) ** a2
    return float((f * x).sum() / f.sum())


def _world_points(pm, feet: dict, q_cols: np.ndarray) -> dict:
    """side -> (x (n, K), y (n, K)) world positions of that foot's planar elements at poses q (nq, n)."""
    model, data = pm.model, pm.model.createData()
    xs = {s: np.empty((q_cols.shape[1], len(feet[s].joint_ids))) for s in feet}
    ys = {s: np.empty_like(xs[s]) for s in feet}
    for i in range(q_cols.shape[1]):
        pin.forwardKinematics(model, data, q_cols[:, i])
        for s, foot in feet.items():
            for k, (jid, p) in enumerate(zip(foot.joint_ids, foot.local_points.T)):
                w = data.oMi[int(jid)].act(np.asarray(p, float))
                xs[s][i, k], ys[s][i, k] = w[0], w[1]
    return {s: (xs[s], ys[s]) for s in feet}


def fit_shoe_offset(plant, window, threshold_N: float, shifts: Sequence[float] = DEFAULT_SHIFTS,
                    feet: Optional[Sequence[str]] = None) -> dict:
    """The heel_in_calcn_m x that best puts the data-pose CoP on the force plate's (module docstring).

    plant: the subject's :class:`slipocp.plant.Plant`; window: its :class:`slipocp.data.Window`;
    threshold_N: samples count where the measured normal force exceeds it; shifts [m]: candidate
    changes of heel_in_calcn_m x; feet: whose errors are pooled (default: the leading foot - the
    one the slip study loads; the trailing foot is in push-off, where the toe's shape rather than
    the shoe's placement sets the CoP).  Returns the curve (shift, per-foot RMS / mean error) and the
    best value."""
    from .guess import data_state

    pm, shoe, params = plant.pm, plant.subject.shoe, plant.contact_params
    feet = tuple(feet or (window.leading_leg,))
    q = data_state(plant, window, window.times)[0]
    exp = {s: window.grf_at(s, window.times) for s in FEET}
    loaded = {s: (exp[s].fy > threshold_N) & np.isfinite(exp[s].cop_x) for s in FEET}
    hx0, hy = shoe.heel_in_calcn_m
    a0a1 = params.a0 * params.a1
    curve = []
    for dx in shifts:
        cand = shoe.model_copy(update={"heel_in_calcn_m": (hx0 + float(dx), hy)})
        fc = foot_contacts(pm, cand, params)
        pts = _world_points(pm, fc, q)
        row = {"shift_m": float(dx), "heel_in_calcn_x_m": hx0 + float(dx)}
        pooled = []
        for s in FEET:
            idx = np.flatnonzero(loaded[s])
            if idx.size == 0:
                row[s] = None
                continue
            x, y = pts[s]
            e = np.array([loaded_cop(x[i], y[i], fc[s].multiplicity.astype(float), a0a1, params.a2, exp[s].fy[i])
                          for i in idx]) - exp[s].cop_x[idx]
            row[s] = {"rmse_m": float(np.sqrt(np.mean(e ** 2))), "mean_m": float(np.mean(e)),
                      "max_abs_m": float(np.max(np.abs(e))), "samples": int(idx.size)}
            if s in feet:
                pooled.append(e)
        row["objective_rmse_m"] = float(np.sqrt(np.mean(np.concatenate(pooled) ** 2))) if pooled else None
        curve.append(row)
    valid = [r for r in curve if r["objective_rmse_m"] is not None]
    best = min(valid, key=lambda r: r["objective_rmse_m"])
    at_edge = best is valid[0] or best is valid[-1]
    return {"feet": list(feet), "threshold_N": threshold_N, "current_heel_in_calcn_m": [hx0, hy],
            "best_heel_in_calcn_m": [round(best["heel_in_calcn_x_m"], 4), hy], "best": best,
            "current": min(curve, key=lambda r: abs(r["shift_m"])), "at_grid_edge": at_edge, "curve": curve}
