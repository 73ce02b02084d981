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

import difflib

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Mapping, Optional

import numpy as np
from scipy.interpolate import BSpline, make_smoothing_spline
from scipy.stats import theilslopes

from .config import GrfColumns, Side, Subject, Trial
from .conventions import FEET, OPTIONAL_COORDINATES, REQUIRED_COORDINATES, SIDE_NAME
from .errors import InputError
from .formats.external_loads import read_external_loads, side_of_body
from .formats.kinematics import coordinate_columns, kinematics_to_si, select_columns
from .formats.sto import Table, read_sto

#: the IK coordinates the trial keeps, in this order (CONVENTIONS names; not the model's q order)
COORDINATES = REQUIRED_COORDINATES + OPTIONAL_COORDINATES

#: debounce of gait events: a contact (or a swing) must last at least this long [s]
MIN_PHASE_S = 0.05
#: data kept beyond each end of the window when fitting splines [s] (see module docstring)
SPLINE_PAD_S = 0.10
#: fraction of stance over which the stance foot's speed is measured (foot flat, no heel strike
#: transient, no push-off)
STANCE_FRACTION = (0.2, 0.8)

#: ``foot_x(side, coordinates, time) -> (n,)``: lab-frame x [m] of that foot's rear-foot (calcaneus)
#: origin, computed by the model's forward kinematics from coordinates name -> (n,) [rad, m].
FootX = Callable[[Side, Mapping[str, np.ndarray], np.ndarray], np.ndarray]


# ----------------------------------------------------------------------------------------- containers
@dataclass(frozen=True, eq=False)
class FootGRF:
    """Ground reaction force on one foot, all (n,): fx shear [N] (+anterior), fy normal [N] (+up),
    cop_x, cop_y centre of pressure [m] (NaN where the foot is unloaded and the CoP is undefined)."""

    fx: np.ndarray
    fy: np.ndarray
    cop_x: np.ndarray
    cop_y: np.ndarray

    def select(self, index) -> "FootGRF":
        return FootGRF(self.fx[index], self.fy[index], self.cop_x[index], self.cop_y[index])


@dataclass(frozen=True, eq=False)
class TrialData:
    """A trial in SI units and file time.

    time: (n_ik,) [s]; coordinates: name -> (n_ik,) [rad, m], every name of :data:`COORDINATES`
    (optional ones absent from the file are zeros and listed in ``zero_filled``).
    grf_time: (n_grf,) [s]; grf: side -> :class:`FootGRF` (n_grf,).
    belt_speed_m_s: the belt speed already added by :func:`to_overground` (0: the file's lab frame).
    foot_x: side -> (n_ik,) [m] rear-foot x from the model, if it was supplied (same frame as pelvis_tx).
    """

    time: np.ndarray
    coordinates: dict[str, np.ndarray]
    grf_time: np.ndarray
    grf: dict[Side, FootGRF]
    ik_file: Path
    grf_file: Path
    grf_columns: dict[Side, GrfColumns]
    zero_filled: tuple[str, ...] = ()
    belt_speed_m_s: float = 0.0
    foot_x: Optional[dict[Side, np.ndarray]] = None

    def select(self, ik_index, grf_index) -> "TrialData":
        """The same trial restricted to some IK samples and some GRF samples."""
        return replace(
            self, time=self.time[ik_index], grf_time=self.grf_time[grf_index],
            coordinates={k: v[ik_index] for k, v in self.coordinates.items()},
            grf={s: g.select(grf_index) for s, g in self.grf.items()},
            foot_x=None if self.foot_x is None else {s: x[ik_index] for s, x in self.foot_x.items()})


# ----------------------------------------------------------------------------------------- loading
def grf_mapping(trial_cfg: Trial, subject_file: Optional[Path] = None) -> dict[Side, GrfColumns]:
    """Which GRF columns belong to which foot: ``trial.grf_columns`` if given (explicit wins), else
    the ExternalLoads xml, whose forces must be expressed in ground (the lab frame)."""
    if trial_cfg.grf_columns is not None:
        mapping, source, where = dict(trial_cfg.grf_columns), subject_file, "trial.grf_columns"
    else:
        mapping, source, where = _mapping_from_xml(trial_cfg.external_loads_file), trial_cfg.external_loads_file, None
    for side in FEET:
        if side not in mapping:
            raise InputError(f"no ground reaction force for the {SIDE_NAME[side]} foot", source, where)
    if mapping["l"].force == mapping["r"].force or mapping["l"].point == mapping["r"].point:
        raise InputError("both feet map to the same GRF columns", source, where)
    return mapping


def _mapping_from_xml(xml: Path) -> dict[Side, GrfColumns]:
    mapping: dict[Side, GrfColumns] = {}
    for spec in read_external_loads(xml).values():
        if spec.disabled:
            continue
        side = side_of_body(spec.applied_to_body, xml)
        if side in mapping:
            raise InputError(f"two ExternalForces apply to the {SIDE_NAME[side]} foot", xml)
        if spec.point_identifier is None:
            raise InputError(f"ExternalForce '{spec.name}' has no <point_identifier> (CoP columns)", xml)
        for what, body in (("force", spec.force_expressed_in_body), ("point", spec.point_expressed_in_body)):
            if body != "ground":
                raise InputError(f"ExternalForce '{spec.name}': {what} expressed in '{body}', "
                                 "only 'ground' (lab frame) is supported", xml)
        mapping[side] = GrfColumns(force=spec.force_identifier, point=spec.point_identifier)
    return mapping


def load_trial(subject: Subject, foot_x: Optional[FootX] = None) -> TrialData:
    """Read the IK and GRF files of ``subject.trial`` into SI units (file time, lab frame).

    Checks that every coordinate the model needs is in the IK file, that the GRF file has both feet's
    force and CoP columns, and that the two files overlap in time.  With ``foot_x`` (from the model's
    forward kinematics) the feet's lab-frame x is computed once and kept for belt-speed estimation.
    """
    cfg = subject.trial
    ik = read_sto(cfg.ik_file)
    ik = select_columns(ik, coordinate_columns_of(ik, subject))
    coordinates = kinematics_to_si(ik, [c for c in COORDINATES if c in ik])
    zero_filled = tuple(c for c in OPTIONAL_COORDINATES if c not in coordinates)
    coordinates.update({c: np.zeros_like(ik.time) for c in zero_filled})
    mapping = grf_mapping(cfg, subject.source_file)
    grf_table = read_sto(cfg.grf_file)
    grf = {side: _foot_grf(grf_table, cols) for side, cols in mapping.items()}
    _check_plausible(coordinates, grf, cfg)
    _check_overlap(ik.time, grf_table.time, cfg)
    trial = TrialData(time=np.array(ik.time), coordinates=coordinates, grf_time=np.array(grf_table.time),
                      grf=grf, ik_file=cfg.ik_file, grf_file=cfg.grf_file, grf_columns=mapping,
                      zero_filled=zero_filled)
    return trial if foot_x is None else replace(trial, foot_x=_foot_x(foot_x, trial))


def model_coordinate_names(subject: Subject) -> dict[str, str]:
    """Our coordinate -> the .osim model's own name for it (``lumbar`` for ``lumbar_extension``),
    read by :func:`slipocp.formats.osim.from_osim` from the joint each coordinate moves; {} without a model file."""
    if subject.model.source != "osim" or subject.model.osim_file is None:
        return {}
    from .formats.osim import from_osim  # the .osim reader owns that mapping

    return {ours: coord for ours, (_, coord) in from_osim(subject.model.osim_file).osim_coordinates.items()}


def coordinate_columns_of(ik: Table, subject: Subject) -> dict[str, str]:
    """Our coordinate name -> the IK file's column label, for every coordinate the file has.

    Order of precedence: ``trial.coordinate_map`` (explicit wins; a column label or a coordinate
    name), then the .osim model's own name for the coordinate, then ours; each matched against plain
    (OpenSim 3) and ``/jointset/<joint>/<coord>/value`` (OpenSim 4) labels.  A required coordinate
    with no column is an InputError naming the closest columns (difflib), so a renamed coordinate is
    one edit of ``trial.coordinate_map`` away.
    """
    cfg = subject.trial
    by_coord = coordinate_columns(ik)
    explicit = dict(cfg.coordinate_map or {})
    unknown = [k for k in explicit if k not in COORDINATES]
    if unknown:
        close = difflib.get_close_matches(unknown[0], COORDINATES, n=3)
        raise InputError(f"unknown coordinate '{unknown[0]}'" + (f" (did you mean {', '.join(close)}?)" if close else "")
                         + f"; ours are {' '.join(COORDINATES)}", subject.source_file, "trial.coordinate_map")
    own = model_coordinate_names(subject)
    out: dict[str, str] = {}
    for ours in COORDINATES:
        if ours in explicit:
            given = explicit[ours]
            label = given if given in ik.columns else by_coord.get(given)
            if label is None:
                raise InputError(f"'{ours}: {given}' names no column of {cfg.ik_file}"
                                 + _close_columns(given, ik.columns), subject.source_file, "trial.coordinate_map")
            out[ours] = label
            continue
        for candidate in (own.get(ours), ours):
            if candidate is not None and candidate in by_coord:
                out[ours] = by_coord[candidate]
                break
    missing = [c for c in REQUIRED_COORDINATES if c not in out]
    if missing:
        first = missing[0]
        guess = own.get(first, first)
        raise InputError(f"no column for coordinate{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
                         "(needed by the model)" + _close_columns(guess, ik.columns)
                         + f"; map it in the subject file: trial.coordinate_map: {{{first}: <column>}}", cfg.ik_file)
    return out


def _close_columns(name: str, columns) -> str:
    """' (closest columns: a, b)' by difflib on the coordinate part of each label, or ''."""
    short = {}
    for col in columns:
        if col != "time":
            short.setdefault(col.split("/")[-2] if col.startswith("/jointset/") and col.count("/") >= 3 else col, col)
    close = difflib.get_close_matches(name, list(short), n=3, cutoff=0.5)
    return f" (closest columns: {', '.join(short[c] for c in close)})" if close else ""


def _foot_grf(table: Table, cols: GrfColumns) -> FootGRF:
    """``<force>x``, ``<force>y``, ``<point>x``, ``<point>y`` of one foot (missing column -> InputError)."""
    def col(name: str) -> np.ndarray:
        return np.array(table.column(name), dtype=float)
    return FootGRF(fx=col(f"{cols.force}x"), fy=col(f"{cols.force}y"),
                   cop_x=col(f"{cols.point}x"), cop_y=col(f"{cols.point}y"))


def _check_plausible(coordinates: Mapping[str, np.ndarray], grf: Mapping[Side, FootGRF], cfg: Trial) -> None:
    """Catch unit mistakes (millimetres) that would otherwise pass as numbers."""
    for name in ("pelvis_tx", "pelvis_ty"):
        if np.max(np.abs(coordinates[name])) > 20.0:
            raise InputError(f"column '{name}' exceeds 20 m: millimetres? (expected metres)", cfg.ik_file)
    for side, g in grf.items():
        if max(np.max(np.abs(g.cop_x)), np.max(np.abs(g.cop_y))) > 20.0:
            raise InputError(f"{SIDE_NAME[side]} foot CoP exceeds 20 m: millimetres? (expected metres)",
                             cfg.grf_file)


def _check_overlap(ik_time: np.ndarray, grf_time: np.ndarray, cfg: Trial) -> None:
    lo, hi = max(ik_time[0], grf_time[0]), min(ik_time[-1], grf_time[-1])
    if hi <= lo:
        raise InputError(f"GRF time {grf_time[0]:g}-{grf_time[-1]:g} s does not overlap the IK time "
                         f"{ik_time[0]:g}-{ik_time[-1]:g} s of {cfg.ik_file}", cfg.grf_file)


def _foot_x(foot_x: FootX, trial: TrialData) -> dict[Side, np.ndarray]:
    out = {}
    for side in FEET:
        x = np.asarray(foot_x(side, trial.coordinates, trial.time), dtype=float)
        if x.shape != trial.time.shape or not np.all(np.isfinite(x)):
            raise ValueError(f"foot_x('{side}', ...) must return {trial.time.shape} finite values, got {x.shape}")
        out[side] = x
    return out


# ----------------------------------------------------------------------------------------- gait events
def detect_heel_contacts(time: np.ndarray, fy: np.ndarray, threshold: float = 20.0, min_gap_s: float = 0.1,
                         min_phase_s: float = MIN_PHASE_S) -> np.ndarray:
    """Heel contacts [s]: rising crossings of the vertical GRF ``fy`` (n,) [N] through ``threshold``.

    The crossing time is interpolated linearly between the two samples around it.  Noise is handled
    by debouncing: loaded runs separated by less than ``min_phase_s`` are merged (a brief dropout is
    still the same contact), then loaded runs shorter than ``min_phase_s`` are discarded (a spike is
    not a contact).  A contact counts only if the foot was unloaded for ``min_phase_s`` before it and
    stays loaded ``min_phase_s`` after it, within the file; contacts closer than ``min_gap_s`` to the
    previous one are dropped.
    """
    time, fy = np.asarray(time, float), np.asarray(fy, float)
    runs = _loaded_runs(time, fy > threshold, min_phase_s)
    events = [_crossing(time, fy, threshold, start - 1) for (start, _), prev_end in zip(runs, _prev_ends(runs))
              if start > 0 and _span(time, prev_end, start) >= min_phase_s]
    return _min_gap(np.array(events), min_gap_s)


def detect_toe_offs(time: np.ndarray, fy: np.ndarray, threshold: float = 20.0, min_gap_s: float = 0.1,
                    min_phase_s: float = MIN_PHASE_S) -> np.ndarray:
    """Toe-offs [s]: falling crossings of ``fy`` through ``threshold``, debounced as
    :func:`detect_heel_contacts`; the foot must stay unloaded ``min_phase_s`` after it."""
    time, fy = np.asarray(time, float), np.asarray(fy, float)
    runs = _loaded_runs(time, fy > threshold, min_phase_s)
    starts = [s for s, _ in runs[1:]] + [len(time)]
    events = [_crossing(time, fy, threshold, end - 1) for (_, end), next_start in zip(runs, starts)
              if end < len(time) and _span(time, end, next_start) >= min_phase_s]
    return _min_gap(np.array(events), min_gap_s)


def _runs(flag: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [start, end) where ``flag`` is True."""
    edges = np.diff(np.concatenate(([0], flag.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def _span(time: np.ndarray, start: int, end: int) -> float:
    """Duration [s] of samples [start, end): up to the next sample, or the file's end."""
    return float(time[min(end, len(time) - 1)] - time[start]) if end > start else 0.0


def _loaded_runs(time: np.ndarray, loaded: np.ndarray, min_phase_s: float) -> list[tuple[int, int]]:
    """Debounced loaded runs: close interior gaps shorter than ``min_phase_s``, then drop short runs."""
    loaded = loaded.copy()
    runs = _runs(loaded)
    for (_, end), (start, _) in zip(runs[:-1], runs[1:]):
        if _span(time, end, start) < min_phase_s:
            loaded[end:start] = True
    return [(s, e) for s, e in _runs(loaded) if _span(time, s, e) >= min_phase_s]


def _prev_ends(runs: list[tuple[int, int]]) -> list[int]:
    return [0] + [end for _, end in runs[:-1]]


def _crossing(time: np.ndarray, fy: np.ndarray, threshold: float, i: int) -> float:
    """Time where the segment between samples i and i+1 crosses ``threshold`` (linear interpolation)."""
    f0, f1 = fy[i], fy[i + 1]
    frac = 0.0 if f1 == f0 else (threshold - f0) / (f1 - f0)
    return float(time[i] + np.clip(frac, 0.0, 1.0) * (time[i + 1] - time[i]))


def _min_gap(events: np.ndarray, min_gap_s: float) -> np.ndarray:
    kept: list[float] = []
    for t in events:
        if not kept or t - kept[-1] >= min_gap_s:
            kept.append(float(t))
    return np.array(kept)


# ----------------------------------------------------------------------------------------- treadmill
def estimate_belt_speed(time: np.ndarray, foot_x: np.ndarray, t_on: float, t_off: float,
                        fraction: tuple[float, float] = STANCE_FRACTION, source=None) -> float:
    """Belt speed [m/s] from the stance foot's lab-frame x, (n,) [m] at ``time`` (n,) [s].

    On a treadmill the stance foot rides the belt, so its horizontal position falls at the belt
    speed.  The slope is fit over the middle ``fraction`` of stance (t_on..t_off) - away from the
    heel-strike transient and from heel rise - with the Theil-Sen estimator (median of pairwise
    slopes), which a few marker/IK glitches cannot drag.  Positive = the belt carries the foot
    backwards; about 0 for overground walking.
    """
    time, foot_x = np.asarray(time, float), np.asarray(foot_x, float)
    if not t_off > t_on:
        raise InputError(f"stance {t_on:g}-{t_off:g} s is empty", source)
    lo, hi = t_on + fraction[0] * (t_off - t_on), t_on + fraction[1] * (t_off - t_on)
    inside = (time >= lo) & (time <= hi)
    if inside.sum() < 3:
        raise InputError(f"only {int(inside.sum())} samples in mid-stance {lo:.3f}-{hi:.3f} s: "
                         "too few to estimate the belt speed", source)
    return -float(theilslopes(foot_x[inside], time[inside]).slope)


def to_overground(trial: TrialData, belt_speed_m_s: float, t0: float) -> TrialData:
    """Treadmill lab frame -> overground frame moving with the belt: x' = x + v (t - t0).

    Why this is exact: a belt at constant speed v is an inertial frame, so the equations of motion
    are the same in it, and forces do not change between inertial frames - GRFs stay as measured.
    Positions do: every absolute horizontal position gains v (t - t0), velocities gain v,
    accelerations are unchanged.  In the planar model only ``pelvis_tx`` is an absolute horizontal
    position (all other coordinates are angles or pelvis_ty), so shifting it shifts every body; the
    CoP x and the feet's x shift the same way.  ``t0`` (heel contact) is where the frames coincide.
    Ignored: the belt's speed dips at heel strike (a few percent on most treadmills).
    """
    if trial.belt_speed_m_s != 0.0:
        raise ValueError("trial is already in an overground frame")
    if belt_speed_m_s == 0.0:
        return trial
    ik_shift, grf_shift = belt_speed_m_s * (trial.time - t0), belt_speed_m_s * (trial.grf_time - t0)
    coordinates = dict(trial.coordinates, pelvis_tx=trial.coordinates["pelvis_tx"] + ik_shift)
    grf = {s: replace(g, cop_x=g.cop_x + grf_shift) for s, g in trial.grf.items()}
    foot_x = None if trial.foot_x is None else {s: x + ik_shift for s, x in trial.foot_x.items()}
    return replace(trial, coordinates=coordinates, grf=grf, foot_x=foot_x, belt_speed_m_s=float(belt_speed_m_s))


# ----------------------------------------------------------------------------------------- RCOF
def rcof(fx: np.ndarray, fy: np.ndarray, threshold: float = 50.0) -> np.ndarray:
    """Required coefficient of friction |fx| / fy, (n,); NaN where fy <= ``threshold`` [N]
    (CONVENTIONS: a ratio of two small forces at contact onset/offset means nothing)."""
    fx, fy = np.asarray(fx, float), np.asarray(fy, float)
    out = np.full(fy.shape, np.nan)
    loaded = fy > threshold
    out[loaded] = np.abs(fx[loaded]) / fy[loaded]
    return out


def peak_rcof(time: np.ndarray, fx: np.ndarray, fy: np.ndarray, threshold: float = 50.0) -> tuple[float, float]:
    """(peak RCOF, its time [s]) over the samples given; (nan, nan) if fy never exceeds ``threshold``."""
    r = rcof(fx, fy, threshold)
    if np.all(np.isnan(r)):
        return float("nan"), float("nan")
    i = int(np.nanargmax(r))
    return float(r[i]), float(np.asarray(time)[i])


# ----------------------------------------------------------------------------------------- window
@dataclass(frozen=True, eq=False)
class Window:
    """The tracking targets of paper §2, time t [s] since heel contact of the leading leg.

    times: (n,) = 0, 1/resample_hz, ..., window_s (n = 20 for the paper's 0-0.19 s at 100 Hz).
    coordinates / velocities / accelerations: name -> (n,) [rad, m], [rad/s, m/s], [rad/s^2, m/s^2],
    overground frame.  grf: side -> :class:`FootGRF` (n,) (cop_x overground; NaN where unloaded).
    heel_contact_s: file time of t = 0.  heel_contacts / toe_offs: side -> all events in the file
    [s, file time].  raw: the samples the splines were fit to (overground, file time).
    The splines (of t since heel contact) evaluate the data anywhere in [0, truncate_s] - see
    :meth:`coordinates_at` and :meth:`grf_at`.
    """

    times: np.ndarray
    coordinates: dict[str, np.ndarray]
    velocities: dict[str, np.ndarray]
    accelerations: dict[str, np.ndarray]
    grf: dict[Side, FootGRF]
    leading_leg: Side
    heel_contact_s: float
    heel_contacts: dict[Side, np.ndarray]
    toe_offs: dict[Side, np.ndarray]
    belt_speed_m_s: float
    window_s: float
    truncate_s: float
    contact_threshold_N: float
    ik_file: Path
    grf_file: Path
    raw: TrialData
    coordinate_splines: dict[str, BSpline] = field(repr=False)
    grf_splines: dict[Side, dict[str, Optional[BSpline]]] = field(repr=False)
    #: assumptions the pipeline made (a trial starting at contact, an overground belt speed of 0):
    #: printed by inspect and kept in summary.json["warnings"]
    notes: tuple[str, ...] = ()
    #: (IK, GRF) time ranges [s] of the whole files the window was cut from
    file_ranges: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))

    def coordinates_at(self, t, derivative: int = 0) -> dict[str, np.ndarray]:
        """Coordinates (or their ``derivative``-th time derivative, 0-2) at times ``t`` [s] in
        [0, truncate_s]: name -> array shaped like t."""
        return _eval_coordinates(self.coordinate_splines, _check_times(t, self.truncate_s), derivative)

    def grf_at(self, side: Side, t) -> FootGRF:
        """Smoothed GRF of one foot at times ``t`` [s] in [0, truncate_s] (see :func:`_eval_grf`)."""
        return _eval_grf(self.grf_splines[side], _check_times(t, self.truncate_s), self.contact_threshold_N)

    def peak_rcof(self, side: Optional[Side] = None, threshold: float = 50.0,
                  hz: float = 1000.0) -> tuple[float, float]:
        """(peak RCOF, time [s]) of one foot (default: the leading one) over [0, window_s], from the
        smoothed GRF sampled at ``hz``."""
        t = np.linspace(0.0, self.window_s, int(round(self.window_s * hz)) + 1)
        g = self.grf_at(side or self.leading_leg, t)
        return peak_rcof(t, g.fx, g.fy, threshold)


def _check_times(t, t_max: float) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if np.any(t < -1e-9) or np.any(t > t_max + 1e-9):
        raise ValueError(f"times must lie in [0, {t_max:g}] s, the data window")
    return t


def _eval_coordinates(splines: Mapping[str, BSpline], t: np.ndarray, derivative: int = 0) -> dict[str, np.ndarray]:
    return {name: (spline.derivative(derivative) if derivative else spline)(t) for name, spline in splines.items()}


def _eval_grf(splines: Mapping[str, Optional[BSpline]], t: np.ndarray, threshold: float) -> FootGRF:
    """fy clipped at 0 (smoothing rings slightly below zero after toe-off; a plate cannot pull);
    CoP NaN where the smoothed fy is at or below the contact threshold or outside the loaded samples
    its spline was fit to (an unloaded foot has no centre of pressure)."""
    fy = np.maximum(splines["fy"](t), 0.0)
    cop = {k: _cop_eval(splines[k], t, fy > threshold) for k in ("cop_x", "cop_y")}
    return FootGRF(fx=splines["fx"](t), fy=fy, cop_x=cop["cop_x"], cop_y=cop["cop_y"])


def _cop_eval(spline: Optional[BSpline], t: np.ndarray, loaded: np.ndarray) -> np.ndarray:
    if spline is None:
        return np.full(t.shape, np.nan)
    lo, hi = spline.t[0], spline.t[-1]
    ok = loaded & (t >= lo) & (t <= hi)
    return np.where(ok, spline(t), np.nan)


def extract_window(trial: TrialData, subject: Subject, foot_x: Optional[FootX] = None, *,
                   pad_s: float = SPLINE_PAD_S) -> Window:
    """Heel contact, belt speed, truncation, smoothing splines and 100 Hz samples (paper §2).

    ``foot_x`` (or ``trial.foot_x`` from :func:`load_trial`) is needed only for
    ``belt_speed_m_s: auto``.
    """
    cfg, leg = subject.trial, subject.leading_leg
    times = _sample_times(cfg, subject.source_file)
    heel = {s: detect_heel_contacts(trial.grf_time, trial.grf[s].fy, cfg.contact_threshold_N) for s in FEET}
    toe = {s: detect_toe_offs(trial.grf_time, trial.grf[s].fy, cfg.contact_threshold_N) for s in FEET}
    notes: list[str] = []
    t_hc = _heel_contact(trial, cfg, leg, heel[leg], subject.source_file, notes)
    v = _belt_speed(trial, subject, t_hc, heel, toe, foot_x, notes)
    over = to_overground(trial, v, t_hc)
    raw = _truncate(over, t_hc - pad_s, t_hc + cfg.truncate_s + pad_s)
    q_spl = {name: _smooth(raw.time - t_hc, y, name, trial.ik_file, cfg.kinematics_cutoff_hz)
             for name, y in raw.coordinates.items()}
    grf_spl = {s: _grf_splines(raw.grf_time - t_hc, raw.grf[s], cfg.contact_threshold_N, trial.grf_file,
                               cfg.grf_cutoff_hz)
               for s in FEET}
    return Window(
        times=times, coordinates=_eval_coordinates(q_spl, times), velocities=_eval_coordinates(q_spl, times, 1),
        accelerations=_eval_coordinates(q_spl, times, 2),
        grf={s: _eval_grf(grf_spl[s], times, cfg.contact_threshold_N) for s in FEET},
        leading_leg=leg, heel_contact_s=t_hc, heel_contacts=heel, toe_offs=toe, belt_speed_m_s=v,
        window_s=cfg.window_s, truncate_s=cfg.truncate_s, contact_threshold_N=cfg.contact_threshold_N,
        ik_file=trial.ik_file, grf_file=trial.grf_file, raw=raw, coordinate_splines=q_spl, grf_splines=grf_spl,
        notes=tuple(notes), file_ranges=((float(trial.time[0]), float(trial.time[-1])),
                                         (float(trial.grf_time[0]), float(trial.grf_time[-1]))))


def _sample_times(cfg: Trial, subject_file) -> np.ndarray:
    """0, 1/hz, ..., window_s; the window must be a whole number of sample intervals."""
    steps = cfg.window_s * cfg.resample_hz
    if abs(steps - round(steps)) > 1e-6:
        raise InputError(f"window_s={cfg.window_s} s is not a multiple of 1/resample_hz "
                         f"({1 / cfg.resample_hz:g} s)", subject_file, "trial.window_s")
    return np.arange(int(round(steps)) + 1) / cfg.resample_hz


def _data_range(trial: TrialData) -> tuple[float, float]:
    return max(trial.time[0], trial.grf_time[0]), min(trial.time[-1], trial.grf_time[-1])


#: a trial whose leading foot is already loaded at its first sample is taken to start at heel
#: contact only while that load is below this fraction of the stance's peak vertical force and rising
#: (the first ~10 ms of loading response); a higher load means contact was earlier, outside the file
STARTED_LOADED_MAX_FRACTION = 0.25
#: a given heel_contact_s must lie within this many GRF samples of a rising threshold crossing of
#: the leading leg's vertical force
HEEL_CONTACT_TOLERANCE_SAMPLES = 3


def _contact_rule(cfg: Trial) -> str:
    return (f"a heel contact is a rise of the vertical GRF above {cfg.contact_threshold_N:g} N after at least "
            f"{MIN_PHASE_S * 1000:.0f} ms below it, staying above for {MIN_PHASE_S * 1000:.0f} ms, "
            f"with {cfg.truncate_s:g} s of data after it")


def _rising_crossings(time: np.ndarray, fy: np.ndarray, threshold: float) -> np.ndarray:
    """Every rising crossing of ``threshold`` [s], without debouncing (to check a given time)."""
    idx = np.flatnonzero((fy[:-1] <= threshold) & (fy[1:] > threshold))
    return np.array([_crossing(time, fy, threshold, int(i)) for i in idx])


def started_loaded(trial: TrialData, cfg: Trial, leg: Side) -> Optional[dict]:
    """If the leading foot is loaded at the first common sample: its force there, the peak of that
    stance, whether it is still rising, and whether the start is plausibly heel contact; else None."""
    lo, _ = _data_range(trial)
    t, fy = trial.grf_time, trial.grf[leg].fy
    k = int(np.searchsorted(t, lo))
    if k >= len(t) or fy[k] <= cfg.contact_threshold_N:
        return None
    below = np.flatnonzero(fy[k:] <= cfg.contact_threshold_N)
    end = k + (int(below[0]) if below.size else len(fy) - k)
    peak = float(np.max(fy[k:end]))
    nxt = fy[min(k + 2, len(fy) - 1)]
    rising = bool(nxt > fy[k])
    ok = rising and fy[k] <= STARTED_LOADED_MAX_FRACTION * peak
    return {"time_s": float(t[k]), "force_N": float(fy[k]), "stance_peak_N": peak, "rising": rising, "plausible": ok}


def _heel_contact(trial: TrialData, cfg: Trial, leg: Side, contacts: np.ndarray, subject_file,
                  notes: Optional[list] = None) -> float:
    """t = 0 in file time: the configured value (checked against the leading leg's force rise), the
    ``trial.heel_contact`` pick (leg, index), or the first detected contact with truncate_s of data
    after it; a trial that starts during the loading response starts at its first sample (noted)."""
    lo, hi = _data_range(trial)
    fy = trial.grf[leg].fy
    if cfg.heel_contact_s != "auto":
        t = float(cfg.heel_contact_s)
        if not lo <= t <= hi - cfg.truncate_s:
            raise InputError(f"heel contact {t:g} s must lie in the data, {lo:g}-{hi - cfg.truncate_s:g} s "
                             f"(the files cover {lo:g}-{hi:g} s and {cfg.truncate_s:g} s are needed after it)",
                             subject_file, "trial.heel_contact_s")
        _check_given_contact(trial, cfg, leg, t, subject_file)
        return t
    usable = contacts[(contacts >= lo) & (contacts <= hi - cfg.truncate_s)]
    start = started_loaded(trial, cfg, leg)
    candidates = list(usable)
    if not candidates and start is not None and start["plausible"] and start["time_s"] <= hi - cfg.truncate_s:
        candidates = [start["time_s"]]  # only when no contact is detected: a detected one is surer
    if cfg.heel_contact is not None:
        i = cfg.heel_contact.index
        if i >= len(candidates):
            listed = ", ".join(f"{x:.3f}" for x in candidates) or "none"
            raise InputError(f"heel contact index {i} of the {SIDE_NAME[leg]} foot does not exist: its usable "
                             f"contacts are [{listed}] s (index from 0; {_contact_rule(cfg)}; a trial that starts "
                             "during loading response counts its first sample only when no contact is detected)",
                             subject_file, "trial.heel_contact")
        t = float(candidates[i])
    elif candidates:
        t = float(candidates[0])
    else:
        loaded = ""
        if start is not None:
            loaded = (f"; the {SIDE_NAME[leg]} foot is already loaded ({start['force_N']:.0f} N, "
                      f"{100 * start['force_N'] / start['stance_peak_N']:.0f} % of its stance peak) at the first "
                      f"sample {start['time_s']:g} s, too late in stance to take as heel contact")
        raise InputError(f"no heel contact of the {SIDE_NAME[leg]} foot above {cfg.contact_threshold_N:g} N in "
                         f"{trial.grf_file} with {cfg.truncate_s:g} s of data after it ({_contact_rule(cfg)}){loaded}; "
                         "give trial.heel_contact_s if the contact is in the file", subject_file)
    if start is not None and start["plausible"] and t == start["time_s"] and notes is not None:
        notes.append(f"the {SIDE_NAME[leg]} foot is already loaded at the first sample ({start['force_N']:.0f} N, "
                     f"{100 * start['force_N'] / start['stance_peak_N']:.0f} % of its stance peak, rising): "
                     f"assumed t = 0 at the first sample {t:g} s, i.e. heel contact at most one sample earlier; "
                     "no data before t = 0 for the splines")
    return t


def _check_given_contact(trial: TrialData, cfg: Trial, leg: Side, t: float, subject_file) -> None:
    """A heel_contact_s must be where the leading leg's vertical force rises through the threshold
    (within a few samples), else the window starts mid-stance or at the other foot's contact - and
    the belt speed, the initial state and the whole solve follow from that wrong t = 0."""
    tg = trial.grf_time
    dt = float(np.median(np.diff(tg)))
    tol = HEEL_CONTACT_TOLERANCE_SAMPLES * dt
    rises = _rising_crossings(tg, trial.grf[leg].fy, cfg.contact_threshold_N)
    start = started_loaded(trial, cfg, leg)
    if start is not None and start["plausible"]:
        rises = np.concatenate(([start["time_s"]], rises))
    if rises.size and np.min(np.abs(rises - t)) <= tol:
        return
    other: Side = "r" if leg == "l" else "l"
    other_rises = _rising_crossings(tg, trial.grf[other].fy, cfg.contact_threshold_N)
    hint = ""
    if other_rises.size and np.min(np.abs(other_rises - t)) <= tol:
        hint = f" ({t:g} s is the {SIDE_NAME[other]} foot's contact: set leading_leg: {other}?)"
    k = int(np.clip(np.searchsorted(tg, t), 0, len(tg) - 1))
    listed = ", ".join(f"{x:.3f}" for x in rises[:8]) or "none"
    raise InputError(f"{t:g} s is not a heel contact of the leading ({SIDE_NAME[leg]}) foot: its vertical GRF is "
                     f"{trial.grf[leg].fy[k]:.0f} N there and rises through {cfg.contact_threshold_N:g} N at "
                     f"[{listed}] s (tolerance {HEEL_CONTACT_TOLERANCE_SAMPLES} samples = {tol * 1000:.1f} ms){hint}",
                     subject_file, "trial.heel_contact_s")


#: a stance foot slower than this in the lab frame [m/s] is standing still: an overground trial
#: (belt speed 0); walking on a belt slower than this is not a treadmill trial we can tell apart
OVERGROUND_SPEED_M_S = 0.05


def _belt_speed(trial: TrialData, subject: Subject, t_hc: float, heel, toe, foot_x: Optional[FootX],
                notes: Optional[list] = None) -> float:
    """The belt speed: the given number, or ('auto') the stance foot's backward speed in the lab.

    A stance foot that stands still (slower than :data:`OVERGROUND_SPEED_M_S`) means an overground
    trial: 0, noted.  Overground files often hold no complete stance (one force plate, the file ends
    mid-stance), so without one the leading foot's loaded part after heel contact is measured: a
    still foot is overground, a moving one is refused (a partial stance cannot give a belt speed)."""
    cfg = subject.trial
    if cfg.belt_speed_m_s != "auto":
        return float(cfg.belt_speed_m_s)
    if foot_x is not None:
        trial = replace(trial, foot_x=_foot_x(foot_x, trial))
    if trial.foot_x is None:
        raise InputError("belt_speed_m_s 'auto' needs the feet's positions from the model (foot_x); "
                         "give a number instead", subject.source_file, "trial.belt_speed_m_s")
    stance = _stance_near(t_hc, subject.leading_leg, heel, toe)
    if stance is None:
        side, t_on, t_off = _partial_stance(trial, subject, t_hc)
        try:
            v = estimate_belt_speed(trial.time, trial.foot_x[side], t_on, t_off, source=trial.ik_file)
        except InputError:
            v = float("nan")
        if abs(v) < OVERGROUND_SPEED_M_S:
            if notes is not None:
                notes.append(f"no complete stance phase: the {SIDE_NAME[side]} foot stands still in its partial stance "
                             f"{t_on:.3f}-{t_off:.3f} s ({v:+.3f} m/s in the lab): overground, belt speed 0")
            return 0.0
        raise InputError("belt_speed_m_s 'auto' needs a complete stance phase around heel contact "
                         f"{t_hc:g} s (none in {trial.grf_file}), and in the partial stance "
                         f"{t_on:.3f}-{t_off:.3f} s the {SIDE_NAME[side]} foot moves at {-v:+.3f} m/s: set "
                         "trial.belt_speed_m_s (0 for overground walking)", subject.source_file, "trial.belt_speed_m_s")
    side, t_on, t_off = stance
    v = estimate_belt_speed(trial.time, trial.foot_x[side], t_on, t_off, source=trial.ik_file)
    if not -0.1 <= v <= 5.0:
        raise InputError(f"estimated belt speed {v:.3f} m/s is implausible (the {SIDE_NAME[side]} foot moves "
                         f"{'forwards' if v < 0 else 'backwards'} in stance); set trial.belt_speed_m_s",
                         subject.source_file, "trial.belt_speed_m_s")
    if abs(v) < OVERGROUND_SPEED_M_S:
        if notes is not None:
            notes.append(f"the {SIDE_NAME[side]} stance foot stands still in the lab ({v:+.3f} m/s, "
                         f"{t_on:.3f}-{t_off:.3f} s): overground, belt speed 0")
        return 0.0
    return v


def _stance_near(t_hc: float, leg: Side, heel, toe) -> Optional[tuple[Side, float, float]]:
    """A complete stance phase: the leading foot's from t_hc, else the trailing foot's around t_hc."""
    after = toe[leg][toe[leg] > t_hc]
    if after.size:
        return leg, t_hc, float(after[0])
    other: Side = "r" if leg == "l" else "l"
    on, off = heel[other][heel[other] < t_hc], toe[other][toe[other] > t_hc]
    if on.size and off.size:
        return other, float(on[-1]), float(off[0])
    return None


def _partial_stance(trial: TrialData, subject: Subject, t_hc: float) -> tuple[Side, float, float]:
    """The leading foot's loaded stretch from t_hc to its unloading or the end of the data."""
    leg, cfg = subject.leading_leg, subject.trial
    _, hi = _data_range(trial)
    tg, fy = trial.grf_time, trial.grf[leg].fy
    after = (tg > t_hc) & (fy <= cfg.contact_threshold_N)
    end = float(tg[np.flatnonzero(after)[0]]) if after.any() else hi
    return leg, t_hc, min(end, hi)


def _truncate(trial: TrialData, lo: float, hi: float) -> TrialData:
    """Samples covering [lo, hi], including the samples just outside it where the file has them."""
    return trial.select(_bracket(trial.time, lo, hi), _bracket(trial.grf_time, lo, hi))


def _bracket(time: np.ndarray, lo: float, hi: float) -> slice:
    start = max(int(np.searchsorted(time, lo, side="right")) - 1, 0)
    stop = min(int(np.searchsorted(time, hi, side="left")) + 1, len(time))
    return slice(start, stop)


def _smooth(t: np.ndarray, y: np.ndarray, name: str, source: Path, cutoff_hz="gcv") -> BSpline:
    """Cubic smoothing spline of y(t) with an effective cutoff frequency (or GCV, see module docstring).

    scipy minimises sum (y_i - f(t_i))^2 + lam * int f''^2; for samples dt apart the gain is
    1 / (1 + lam dt (2 pi f)^4), so lam = 1 / (dt (2 pi fc)^4) halves the amplitude at fc
    (checked numerically on sines at 120 and 600 Hz)."""
    if t.size < 5:
        raise InputError(f"only {t.size} samples of '{name}' in the window: too few for a smoothing spline", source)
    if np.ptp(y) == 0.0:  # a constant (e.g. a zero-filled mtp angle): nothing to smooth, skip GCV
        return make_smoothing_spline(t, y, lam=1.0)
    if cutoff_hz == "gcv":
        return make_smoothing_spline(t, y)
    dt = float(np.median(np.diff(t)))
    return make_smoothing_spline(t, y, lam=1.0 / (dt * (2 * np.pi * float(cutoff_hz)) ** 4))


def _grf_splines(t: np.ndarray, g: FootGRF, threshold: float, source: Path,
                 cutoff_hz="gcv") -> dict[str, Optional[BSpline]]:
    """Splines of fx, fy and - fit to loaded samples only, where it is defined - the CoP, all with the
    same cutoff.  (The CoP once used GCV, which on the real trial's left stance collapsed to a straight
    line: 1.7 cm behind the plate at 15 ms, where the CoP runs forward fastest - the CoP goal and error
    need its shape.)"""
    out: dict[str, Optional[BSpline]] = {"fx": _smooth(t, g.fx, "fx", source, cutoff_hz),
                                         "fy": _smooth(t, g.fy, "fy", source, cutoff_hz)}
    loaded = g.fy > threshold
    for key in ("cop_x", "cop_y"):
        out[key] = (_smooth(t[loaded], getattr(g, key)[loaded], key, source, cutoff_hz) if loaded.sum() >= 5
                    else None)
    return out


def scale_grf(window: Window, factor: float) -> Window:
    """The same window with every force scaled by ``factor`` (CoP unchanged): used to carry a
    trial's loads over to a lighter or heavier model (forces scale with body weight)."""
    def scaled(spline: Optional[BSpline]) -> Optional[BSpline]:
        return None if spline is None else BSpline(spline.t, spline.c * factor, spline.k)

    splines = {s: {k: (scaled(v) if k in ("fx", "fy") else v) for k, v in d.items()}
               for s, d in window.grf_splines.items()}
    grf = {s: replace(g, fx=g.fx * factor, fy=g.fy * factor) for s, g in window.grf.items()}
    return replace(window, grf=grf, grf_splines=splines)


# ----------------------------------------------------------------------------------------- plausibility
#: GRF and IK files should share at least this fraction of the shorter file's time range
MIN_OVERLAP_FRACTION = 0.8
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
    the floor in a slip is flagged by the sweep (slipocp.sweep, ``leading_foot_lifted``)."""
    out = list(window.notes)
    leg = window.leading_leg
    peak, t_peak = window.peak_rcof(leg, rcof_threshold_N)
    if np.isfinite(peak) and peak > dry_mu:
        out.append(f"experimental peak RCOF of the leading foot {peak:.2f} at {t_peak * 1000:.0f} ms exceeds the dry "
                   f"floor's mu {dry_mu:g}: the dry model cannot hold that shear without sliding (heel-strike "
                   "transient, a wrong CoP/force column or a wrong t = 0?); the tracking cannot meet it")
    raw = window.raw
    for side in FEET:
        g = raw.grf[side]
        loaded = g.fy > window.contact_threshold_N
        lab_x = g.cop_x - window.belt_speed_m_s * (raw.grf_time - window.heel_contact_s)  # as in the file
        if loaded.sum() >= 3 and np.all(np.abs(lab_x[loaded]) < 1e-9) and np.all(np.abs(g.cop_y[loaded]) < 1e-9):
            out.append(f"{SIDE_NAME[side]} foot's centre of pressure is (0, 0) at every loaded sample in "
                       f"{window.grf_file.name}: no CoP in the file? (the contact model is then placed without it)")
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

