"""Warnings about a trial that loads but may not be what it seems: vertical impulse vs the pelvis's motion,
RCOF above the dry mu, an all-zero CoP, files that barely overlap."""
from __future__ import annotations

import numpy as np

from slipocp.conventions import SIDE_NAME
from slipocp.data.trial import MIN_OVERLAP_FRACTION
from slipocp.data.window import Window

# ----------------------------------------------------------------------------------------- plausibility
#: the COM's vertical velocity change implied by the GRF impulse and the pelvis's from IK may differ
#: by this much [m/s] before the trial is flagged (the pelvis is not the COM: ~0.1 m/s is normal)
MAX_VERTICAL_VELOCITY_MISMATCH_M_S = 0.25


def vertical_impulse(window: Window, body_weight_N: float, mass_kg: float) -> dict:
    """Why the mean vertical GRF over the window exceeds body weight, in numbers a reader can check.

    The 0-190 ms window is the loading response: both feet load while the COM's downward velocity is
    arrested, so the mean vertical force exceeds body weight by the impulse that does that.  Newton:
    the impulse above BW, J = int (Fy_l + Fy_r - BW) dt, changes the COM's vertical velocity by J / m.
    The pelvis's vertical velocity change from IK (the pelvis moves with the COM to first order) is
    the independent check: agreement says forces and body weight belong together; a large mismatch
    points at a wrong mass, a force-plate scale or a missing foot.
    """
    t = np.linspace(0.0, window.window_s, int(round(window.window_s * 1000)) + 1)
    total = window.grf_at("l", t).fy + window.grf_at("r", t).fy
    excess = total - body_weight_N
    impulse = float(np.sum(0.5 * (excess[1:] + excess[:-1]) * np.diff(t)))  # trapezoid rule
    vy = window.coordinates_at(np.array([0.0, window.window_s]), 1)["pelvis_ty"]
    return {"mean_vertical_grf_N": float(np.mean(total)), "body_weight_N": float(body_weight_N),
            "ratio_to_bw": float(np.mean(total) / body_weight_N),
            "impulse_above_bw_Ns": impulse, "com_dvy_from_grf_m_s": impulse / mass_kg,
            "pelvis_dvy_from_ik_m_s": float(vy[1] - vy[0])}


def trial_warnings(window: Window, body_weight_N: float, mass_kg: float, rcof_threshold_N: float = 50.0,
                   dry_mu: float = 1.0) -> list[str]:
    """Plausibility checks a solve cannot fix, one sentence each (inspect prints them, a solve keeps
    them in summary.json["warnings"]): the pipeline's own assumptions (``window.notes``), an
    experimental RCOF above the dry floor's mu, an all-zero CoP, files that barely overlap in time,
    and vertical forces that do not match body weight and the pelvis's motion.  A foot that leaves
    the floor in a slip is flagged by the sweep (slipocp.slip.sweep, ``leading_foot_lifted``)."""
    out = list(window.notes)
    leg = window.leading_leg
    peak, t_peak = window.peak_rcof(leg, rcof_threshold_N)
    raw, t_raw = window.peak_rcof_raw(leg, rcof_threshold_N)
    if (np.isfinite(peak) and peak > dry_mu) or (np.isfinite(raw) and raw > dry_mu):
        if not (np.isfinite(peak) and peak > dry_mu):
            peak, t_peak = raw, t_raw
        out.append(f"experimental peak RCOF of the leading foot {peak:.2f} at {t_peak * 1000:.0f} ms (smoothed; raw "
                   f"plate samples {raw:.2f} at {t_raw * 1000:.0f} ms) exceeds the dry "
                   f"floor's mu {dry_mu:g}: the dry model cannot hold that shear without sliding (heel-strike "
                   "transient, a wrong CoP/force column or a wrong t = 0?); the tracking cannot meet it")
    missing = window.raw.no_cop
    if missing:
        feet = "both feet" if len(missing) == 2 else f"the {SIDE_NAME[missing[0]]} foot"
        out.append(f"{window.grf_file.name} has no centre of pressure for {feet} (CoP columns (0, 0) at every loaded "
                   "sample): no CoP target, no CoP error, no plate CoP in figures/cop.png; the initial guess applies "
                   "the measured force at the contact model's CoP")
    ik_t, grf_t = window.file_ranges
    lo, hi = max(ik_t[0], grf_t[0]), min(ik_t[1], grf_t[1])
    shorter = min(ik_t[1] - ik_t[0], grf_t[1] - grf_t[0])
    if shorter > 0 and (hi - lo) < MIN_OVERLAP_FRACTION * shorter:
        out.append(f"IK ({ik_t[0]:g}-{ik_t[1]:g} s) and GRF ({grf_t[0]:g}-{grf_t[1]:g} s) overlap only "
                   f"{max(hi - lo, 0):.3f} s ({100 * max(hi - lo, 0) / shorter:.0f} % of the shorter): different "
                   "trials or a time offset?")
    imp = vertical_impulse(window, body_weight_N, mass_kg)
    if abs(imp["com_dvy_from_grf_m_s"] - imp["pelvis_dvy_from_ik_m_s"]) > MAX_VERTICAL_VELOCITY_MISMATCH_M_S:
        out.append(f"mean vertical GRF over the window is {imp['ratio_to_bw']:.2f} BW; its impulse above body weight "
                   f"({imp['impulse_above_bw_Ns']:+.1f} N s) would change the COM's vertical velocity by "
                   f"{imp['com_dvy_from_grf_m_s']:+.2f} m/s, but the pelvis's changes by "
                   f"{imp['pelvis_dvy_from_ik_m_s']:+.2f} m/s: mass_kg, force-plate scaling or a missing foot?")
    return out
