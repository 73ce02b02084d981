"""Per-subject fore-aft placement of the shoe on the rear-foot, fitted to the force plate's centre of
pressure (issue 12 item 2 (b); science review 7356ad4, section 4 and defect 3).

Why: the shoe's origin in the calcaneus frame (:attr:`slipocp.config.Shoe.heel_in_calcn_m`) is a
guess made once for the generic model.  On the real trial it puts the leading foot's CoP 4-6 cm
anterior of the measured one, a 30-36 N m lever-arm error at 600 N that shows up as a missing knee
extensor moment and a doubled hip extensor moment against OpenSim's inverse dynamics.

What the fit does, without solving any tracking problem: at every data sample (100 Hz, the window)
where a foot's measured normal force exceeds the threshold (10 % BW), put the model in the *data*
pose and velocity (IK), take that foot's contact elements for a candidate shoe x offset, and lower
the foot rigidly until the elements' normal forces (paper eq. 1 with each element's IK vertical
velocity, times the row multiplicity) carry exactly the measured normal force; the model's CoP is
then the force-weighted mean x of the elements.  Lowering the foot rigidly removes the one thing IK
does not give (the exact sole penetration) and keeps what it does give (the foot's pitch, position
and motion), so the predicted CoP is a property of the sole geometry and its placement.  The damping
term matters: while the forefoot slaps down after heel strike its elements compress fast and carry
more than their elastic share, which moves the CoP forward (``damping=False`` gives the elastic-only
answer).  Friction is left out: its moment about the floor shifts the CoP by a few mm at most.
The offset minimising the pooled RMS CoP error of the chosen feet over a grid is the answer; the
whole error curve is returned, so a flat or a boundary minimum is visible.  The answer is the
foot's :attr:`slipocp.config.Shoe.heel_shift_m` (an x shift of the shoe origin on that rear-foot,
metres; y was set from the ankle height at foot-flat and is left alone), and the toe tip stays
where it is (``keep_toe``: length_m - shift; ``keep_toe=False`` moves heel_in_calcn_m instead): in the window the
trailing foot is in push-off on its toes, and a shoe moved back as a whole shortens the forefoot
under it (measured on the real trial: heel x -0.0625 m at the old length gave 3.8 deg rotation and
52 N normal-force RMSE, the trailing CoP off by up to 12 cm).
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
import pinocchio as pin
from scipy.optimize import brentq

from slipocp.conventions import FEET
from slipocp.model.contact import foot_contacts
from slipocp.ocp.guess import data_state

#: candidate changes of the heel shift from the subject's value [m]
DEFAULT_SHIFTS = tuple(np.round(np.arange(-0.08, 0.0301, 0.0025), 4))


def loaded_cop(x: np.ndarray, y: np.ndarray, mult: np.ndarray, params, normal_N: float,
               ydot: Optional[np.ndarray] = None) -> float:
    """CoP x [m] of rigidly connected elements at world (x, y) (K,) [m] with multiplicities (K,),
    lowered together until their normal forces (paper eq. 1; elastic only when ``ydot`` (K,) [m/s],
    the elements' vertical velocities, is None) sum to ``normal_N`` [N]."""
    p = params
    h = y - y.min()
    spow = 0.0 if ydot is None else np.sign(ydot) * np.abs(ydot) ** p.a5

    def forces(d):
        depth = np.clip(d - h, 0.0, None)
        return mult * np.clip(p.a0 * (p.a1 * depth ** p.a2 + p.a3 * depth ** p.a4 * spow), 0.0, None)

    d = brentq(lambda d: float(forces(d).sum()) - normal_N, 0.0, 0.5, xtol=1e-9)
    f = forces(d)
    return float((f * x).sum() / f.sum())


def _world_points(pm, feet: dict, q_cols: np.ndarray, v_cols: np.ndarray) -> dict:
    """side -> (x, y, ydot) (n, K) world positions [m] and vertical velocities [m/s] of that foot's
    planar elements at states q, v (nq, n)."""
    model, data = pm.model, pm.model.createData()
    out = {s: np.empty((3, q_cols.shape[1], len(feet[s].joint_ids))) for s in feet}
    for i in range(q_cols.shape[1]):
        pin.forwardKinematics(model, data, q_cols[:, i], v_cols[:, i])
        for s, foot in feet.items():
            for k, (jid, p) in enumerate(zip(foot.joint_ids, foot.local_points.T)):
                M, vel = data.oMi[int(jid)], data.v[int(jid)]
                p = np.asarray(p, float)
                w = M.act(p)
                wd = M.rotation @ (vel.linear + np.cross(vel.angular, p))
                out[s][:, i, k] = w[0], w[1], wd[1]
    return out


def fit_shoe_offset(plant, window, threshold_N: float, shifts: Sequence[float] = DEFAULT_SHIFTS,
                    feet: Optional[Sequence[str]] = None, damping: bool = True, keep_toe: bool = True) -> dict:
    """The heel shift that best puts the data-pose CoP on the force plate's (module docstring).

    plant: the subject's :class:`slipocp.model.plant.Plant`; window: its :class:`slipocp.data.Window`;
    threshold_N: samples count where the measured normal force exceeds it; shifts [m]: candidate
    changes of the heel shift (of every foot alike; the answer is for ``feet``); feet: whose errors are pooled (default: the leading foot - the
    one the slip study loads; the trailing foot is in push-off, where the toe's shape rather than
    the shoe's placement sets the CoP).  Returns the curve (shift, per-foot RMS / mean error) and the
    best value."""

    pm, shoe, params = plant.pm, plant.subject.shoe, plant.contact_params
    feet = tuple(feet or (window.leading_leg,))
    q, v, _ = data_state(plant, window, window.times)
    exp = {s: window.grf_at(s, window.times) for s in FEET}
    loaded = {s: (exp[s].fy > threshold_N) & np.isfinite(exp[s].cop_x) for s in FEET}
    hx0, hy = shoe.heel_in_calcn_m
    curve = []
    for dx in shifts:
        shift = {s: float(shoe.heel_shift_m.get(s, 0.0)) + float(dx) for s in FEET}
        cand = shoe.model_copy(update={"heel_shift_m": shift} if keep_toe else
                               {"heel_in_calcn_m": (hx0 + float(dx) / pm.skeleton.length_scale, hy)})
        length = cand.for_side(feet[0]).length_m
        fc = foot_contacts(pm, cand, params)
        pts = _world_points(pm, fc, q, v)
        row = {"shift_m": float(dx), "heel_shift_m": shift[feet[0]], "length_m": length}
        pooled = []
        for s in FEET:
            idx = np.flatnonzero(loaded[s])
            if idx.size == 0:
                row[s] = None
                continue
            x, y, yd = pts[s]
            e = np.array([loaded_cop(x[i], y[i], fc[s].multiplicity.astype(float), params, exp[s].fy[i],
                                     yd[i] if damping else None) for i in idx]) - exp[s].cop_x[idx]
            row[s] = {"rmse_m": float(np.sqrt(np.mean(e ** 2))), "mean_m": float(np.mean(e)),
                      "max_abs_m": float(np.max(np.abs(e))), "samples": int(idx.size)}
            if s in feet:
                pooled.append(e)
        row["objective_rmse_m"] = float(np.sqrt(np.mean(np.concatenate(pooled) ** 2))) if pooled else None
        curve.append(row)
    valid = [r for r in curve if r["objective_rmse_m"] is not None]
    best = min(valid, key=lambda r: r["objective_rmse_m"])
    at_edge = best is valid[0] or best is valid[-1]
    return {"feet": list(feet), "damping": damping, "keep_toe": keep_toe, "threshold_N": threshold_N,
            "current_heel_shift_m": dict(shoe.heel_shift_m), "best_heel_shift_m": round(best["heel_shift_m"], 4),
            "best_length_m": round(best["length_m"], 4), "best": best,
            "current": min(curve, key=lambda r: abs(r["shift_m"])), "at_grid_edge": at_edge, "curve": curve}
