"""The dry trial, from files to the tracking targets (paper §2).

Paper §2: the measured joint angles and ground reaction forces were "truncated from heel contact of
the leading leg to 200 ms after heel contact. Cubic splines were then fit to the data for smoothing
and resampling (100 Hz), resulting in 20 discretized points evenly spaced in time" (0-0.19 s).

Pipeline, one function each::

    load_trial       IK + GRF files -> TrialData (SI, file time, lab frame)
    detect_*         gait events from the vertical GRF (threshold crossings)
    to_overground    treadmill lab frame -> overground frame (belt speed)
    extract_window   heel contact, truncation, smoothing splines, 100 Hz samples -> Window
    rcof, peak_rcof  required coefficient of friction (CONVENTIONS)

Smoothing: ``scipy.interpolate.make_smoothing_spline``, a cubic smoothing spline whose smoothing
parameter is chosen by generalised cross-validation (GCV).  Why this one: it is SciPy's
re-implementation of Woltring's GCVSPL, the smoothing spline biomechanics has used for marker and
force data since 1986, and GCV picks the amount of smoothing from the data themselves.  That matters
here because the two signals need very different smoothing - GRF sampled at 600-1080 Hz carries
force-plate noise, IK angles at 60-120 Hz are already smooth and need only light smoothing - and
``UnivariateSpline``'s smoothing factor ``s`` would need a noise level per channel that we would have
to guess.  It is a cubic spline, as in the paper, and returns a ``BSpline`` with exact derivatives.

Boundary handling: a smoothing spline has natural end conditions (zero curvature at its ends), so a
spline that ends exactly at heel contact has a wrong second derivative there - and the initial
velocities and accelerations at t=0 seed the optimiser.  The splines are therefore fit to the data
from ``pad_s`` (default 0.1 s) before heel contact to ``pad_s`` after truncation, where the file has
them, and evaluated only inside [0, truncate_s].  ``pad_s=0`` is the paper's literal truncation.
"""

from __future__ import annotations

from slipocp.conventions import FEET, OPTIONAL_COORDINATES, REQUIRED_COORDINATES, SIDE_NAME
from slipocp.data.events import (
    detect_heel_contacts,
    detect_toe_offs,
    estimate_belt_speed,
    loading_follows_foot,
    loading_mismatch,
    peak_rcof,
    rcof,
    to_overground,
)
from slipocp.data.plausibility import MAX_VERTICAL_VELOCITY_MISMATCH_M_S, trial_warnings, vertical_impulse
from slipocp.data.trial import (
    COORDINATES,
    MIN_OVERLAP_FRACTION,
    MIN_PHASE_S,
    SPLINE_PAD_S,
    STANCE_FRACTION,
    FootGRF,
    FootX,
    TrialData,
    close_columns,
    check_ranges,
    coordinate_columns_of,
    coordinate_signs,
    dropped_ranges,
    grf_columns_from_xml,
    grf_mapping,
    load_trial,
    model_coordinate_names,
)
from slipocp.data.window import (
    HEEL_CONTACT_TOLERANCE_SAMPLES,
    OVERGROUND_SPEED_M_S,
    STARTED_LOADED_MAX_FRACTION,
    Window,
    extract_window,
    scale_grf,
    started_loaded,
)

__all__ = [
    "COORDINATES",
    "FEET",
    "FootGRF",
    "FootX",
    "HEEL_CONTACT_TOLERANCE_SAMPLES",
    "MAX_VERTICAL_VELOCITY_MISMATCH_M_S",
    "MIN_OVERLAP_FRACTION",
    "MIN_PHASE_S",
    "OPTIONAL_COORDINATES",
    "OVERGROUND_SPEED_M_S",
    "REQUIRED_COORDINATES",
    "SIDE_NAME",
    "SPLINE_PAD_S",
    "STANCE_FRACTION",
    "STARTED_LOADED_MAX_FRACTION",
    "TrialData",
    "Window",
    "close_columns",
    "check_ranges",
    "coordinate_columns_of",
    "coordinate_signs",
    "dropped_ranges",
    "detect_heel_contacts",
    "detect_toe_offs",
    "estimate_belt_speed",
    "extract_window",
    "grf_columns_from_xml",
    "grf_mapping",
    "load_trial",
    "loading_follows_foot",
    "loading_mismatch",
    "model_coordinate_names",
    "peak_rcof",
    "rcof",
    "scale_grf",
    "started_loaded",
    "to_overground",
    "trial_warnings",
    "vertical_impulse",
]
