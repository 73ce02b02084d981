"""`slipocp inspect`: what the data pipeline finds in a trial, so it can be checked before a long solve."""
from __future__ import annotations

import json

import numpy as np

from slipocp.conventions import FEET, GRF_CHANNELS
from slipocp.data import vertical_impulse
from slipocp.reports.text import inspect_text
from slipocp.tracking.prepare import model_reduction, prepare, warnings_of


def inspect(subject_file, overrides=None) -> dict:
    """What the data pipeline found, so a trial can be checked before a long solve."""
    prep = prepare(subject_file, overrides)
    s, w, pl = prep.subject, prep.window, prep.plant
    lead = s.leading_leg
    peak, t_peak = w.peak_rcof(lead, s.trial.rcof_threshold_N)
    peak_trail, t_peak_trail = w.peak_rcof(s.trailing_leg, s.trial.rcof_threshold_N)
    raw, t_raw = w.peak_rcof_raw(lead, s.trial.rcof_threshold_N)
    raw_trail, t_raw_trail = w.peak_rcof_raw(s.trailing_leg, s.trial.rcof_threshold_N)
    total_fy = w.grf["l"].fy + w.grf["r"].fy
    return {
        "subject": s.name,
        "ik_file": str(w.ik_file),
        "grf_file": str(w.grf_file),
        "leading_leg": lead,
        "heel_contacts_s": {side: [round(float(x), 4) for x in w.heel_contacts[side]] for side in FEET},
        "toe_offs_s": {side: [round(float(x), 4) for x in w.toe_offs[side]] for side in FEET},
        "window": {"t0_file_s": w.heel_contact_s, "window_s": w.window_s, "truncate_s": w.truncate_s,
                   "samples": len(w.times), "resample_hz": s.trial.resample_hz},
        "belt_speed_m_s": w.belt_speed_m_s,
        "peak_rcof_experimental": {"leading": peak, "leading_time_s": t_peak,
                                   "trailing": peak_trail, "trailing_time_s": t_peak_trail},
        "peak_rcof_experimental_raw": {"leading": raw, "leading_time_s": t_raw,
                                       "trailing": raw_trail, "trailing_time_s": t_raw_trail},
        "elements_per_foot": pl.elements_per_foot(),
        "planar_element_groups_per_foot": {side: int(len(pl.feet[side].joint_ids)) for side in FEET},
        "body_weight_N": pl.total_weight(),
        "mean_vertical_grf_N": float(np.mean(total_fy)),
        "vertical_impulse": vertical_impulse(w, pl.total_weight(), pl.pm.total_mass),
        "mass_kg": pl.pm.total_mass,
        "model_source": pl.pm.skeleton.source,
        "model_reduction": model_reduction(prep),
        "t0_is": _t0_is(w),
        "warnings": warnings_of(prep),
        "initial_state_fit": {"offsets": prep.init.offsets,
                              "grf_sim_N": dict(zip(GRF_CHANNELS, prep.init.grf_sim.tolist())),
                              "grf_exp_N": dict(zip(GRF_CHANNELS, prep.init.grf_exp.tolist()))},
        "note": s.trial.note.strip(),
    }


def _t0_is(w) -> str:
    """What t = 0 is: 'heel contact' (a detected one of the leading leg), 'first sample' (the file
    starts during loading response) or 'given' (trial.heel_contact_s, near a rise of the force)."""
    if any(abs(float(x) - w.heel_contact_s) < 1e-9 for x in w.heel_contacts[w.leading_leg]):
        return "heel contact"
    if any("already loaded at the first sample" in n for n in w.notes):
        return "first sample"
    return "given"


def main(args) -> int:
    info = inspect(args.subject, args.overrides)
    print(json.dumps(info, indent=2) if args.json else inspect_text(info))
    return 0
