"""`slipocp fit-shoe`: each foot's shoe placement fitted to the measured CoP in the data pose (no solve)."""
from __future__ import annotations

import json

from slipocp.conventions import FEET
from slipocp.ocp.shoefit import fit_shoe_offset
from slipocp.reports.text import fit_shoe_text
from slipocp.tracking.prepare import prepare


def fit_shoe(subject_file, overrides=None, feet: str = "leading") -> dict:
    """The `fit-shoe` job: :func:`slipocp.ocp.shoefit.fit_shoe_offset` on the subject's window, gated at
    the CoP goal's threshold (``tracking.cop_threshold_fraction_bw`` of body weight)."""
    prep = prepare(subject_file, overrides)
    thr = prep.problem.tracking.cop_threshold_fraction_bw * prep.plant.total_weight()
    sides = (prep.subject.leading_leg,) if feet == "leading" else FEET
    return fit_shoe_offset(prep.plant, prep.window, thr, feet=sides)


def main(args) -> int:
    res = fit_shoe(args.subject, args.overrides, args.feet)
    print(json.dumps(res, indent=2) if args.json else fit_shoe_text(res))
    return 0
