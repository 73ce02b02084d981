"""The trial files read into SI arrays in file time and the lab frame: IK coordinates (OpenSim 3/4 labels,
the model's own names), each foot's GRF and CoP from the plates the subject file or ExternalLoads maps."""
from __future__ import annotations

import difflib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Mapping, Optional

import numpy as np

from slipocp.config import CoordinateColumn, GrfColumns, Side, Subject, Trial
from slipocp.conventions import (
    FEET,
    OPTIONAL_COORDINATES,
    REQUIRED_COORDINATES,
    SIDE_NAME,
    TRANSLATIONS,
)
from slipocp.errors import InputError
from slipocp.formats.external_loads import read_external_loads, side_of_body
from slipocp.formats.kinematics import (
    coordinate_columns,
    kinematics_to_si,
    select_columns,
)
from slipocp.formats.sto import Table, read_sto
from slipocp.model.from_osim import from_osim, osim_document
from slipocp.model.planar import coordinate_limits, skeleton_of
from slipocp.model.projection import project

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
    cop_x, cop_y centre of pressure [m] (NaN where the foot is unloaded and the CoP is undefined:
    a plate's CoP is a moment divided by its vertical force, so at ~0 N it is noise - OpenSim writes
    hundreds of metres there - and :func:`load_trial` keeps it only where fy exceeds the contact
    threshold)."""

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
    no_cop: the feet whose CoP columns are (0, 0) at every loaded sample - a file without CoP; their
    cop_x / cop_y are NaN throughout, so nothing (targets, errors, figures) uses a CoP that is not there.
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
    #: our coordinate -> the sign applied to its IK column (our angle = sign x the column)
    signs: dict[str, float] = field(default_factory=dict)
    #: what loading found worth a warning (angles a little beyond the model's range), one sentence each
    notes: tuple[str, ...] = ()
    #: feet whose plate gives no CoP (all zero wherever it is loaded): no CoP target or error for them
    no_cop: tuple[Side, ...] = ()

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
        mapping, source, where = grf_columns_from_xml(trial_cfg.external_loads_file), trial_cfg.external_loads_file, None
    for side in FEET:
        if side not in mapping:
            raise InputError(f"no ground reaction force for the {SIDE_NAME[side]} foot", source, where)
    if mapping["l"].force == mapping["r"].force or mapping["l"].point == mapping["r"].point:
        raise InputError("both feet map to the same GRF columns", source, where)
    return mapping


def grf_columns_from_xml(xml: Path) -> dict[Side, GrfColumns]:
    """Each foot's GRF columns from an OpenSim ExternalLoads file (forces and points in ground)."""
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
    labels = coordinate_columns_of(ik, subject)
    ik = select_columns(ik, labels)
    coordinates = kinematics_to_si(ik, [c for c in COORDINATES if c in ik])
    signs = coordinate_signs(subject)
    for name in coordinates:
        coordinates[name] = signs.get(name, 1.0) * coordinates[name]
    notes = check_ranges(coordinates, labels, signs, subject)
    if subject.model.source == "osim" and cfg.three_d_kinematics == "project":
        coordinates, note = _projected(subject, read_sto(cfg.ik_file), coordinates, signs)
        notes += (note,) if note else ()
    zero_filled = tuple(c for c in OPTIONAL_COORDINATES if c not in coordinates)
    coordinates.update({c: np.zeros_like(ik.time) for c in zero_filled})
    mapping = grf_mapping(cfg, subject.source_file)
    grf_table = read_sto(cfg.grf_file)
    grf = {side: _foot_grf(grf_table, cols) for side, cols in mapping.items()}
    _check_plausible(coordinates, grf, cfg)
    _check_overlap(ik.time, grf_table.time, cfg)
    grf, no_cop = _cop_where_loaded(grf, cfg.contact_threshold_N)
    trial = TrialData(time=np.array(ik.time), coordinates=coordinates, grf_time=np.array(grf_table.time),
                      grf=grf, ik_file=cfg.ik_file, grf_file=cfg.grf_file, grf_columns=mapping,
                      zero_filled=zero_filled, signs={c: signs.get(c, 1.0) for c in coordinates}, notes=notes,
                      no_cop=no_cop)
    return trial if foot_x is None else replace(trial, foot_x=_foot_x(foot_x, trial))


def model_coordinate_names(subject: Subject) -> dict[str, str]:
    """Our coordinate -> the .osim model's own name for it (``lumbar`` for ``lumbar_extension``),
    read by :func:`slipocp.model.from_osim.from_osim` from the joint each coordinate moves; {} without a model file."""
    if subject.model.source != "osim" or subject.model.osim_file is None:
        return {}

    return {ours: coord for ours, (_, coord) in from_osim(subject.model.osim_file).osim_coordinates.items()}


def _projected(subject: Subject, ik: Table, coordinates: dict, signs: Mapping[str, float]) -> tuple[dict, str]:
    """A 3-D model's poses projected on the sagittal plane (:mod:`slipocp.model.projection`): every
    coordinate of the model the IK file has, at its value (ours through their sign), goes into the 3-D
    pose; the planar coordinates are fitted to it.  A planar model's coordinates come back as they are."""
    skel = from_osim(subject.model.osim_file)
    if skel.sagittal_only:
        return coordinates, ""
    doc = osim_document(subject.model.osim_file)
    by_coord = coordinate_columns(ik)
    others = {n: by_coord[n] for n in doc.coordinates if n in by_coord}
    table = select_columns(ik, others)
    if table.in_degrees:
        table = table.to_radians([n for n in others if not doc.is_translation(n)])
    values = {n: np.array(table.column(n), float) for n in others}
    for ours, (_, coord) in skel.osim_coordinates.items():
        if ours in coordinates:  # the model's value of our (signed) coordinate
            values[coord] = coordinates[ours] * skel.signs.get(ours, 1.0)
    proj = project(doc, values, skel)
    out = dict(coordinates)
    out.update({c: v for c, v in proj.coordinates.items() if c in coordinates or c in OPTIONAL_COORDINATES})
    changed = sorted(proj.change_rad.items(), key=lambda kv: -kv[1])[:3]
    note = ("3-D IK projected on the sagittal plane (trial.three_d_kinematics: project): the planar angles differ "
            "from the sagittal columns by up to " + ", ".join(f"{np.degrees(v):.1f} deg ({c})" for c, v in changed
                                                                if c not in TRANSLATIONS)
            + f"; fit residual {proj.rms_m * 1000:.1f} mm RMS, {proj.worst_m * 1000:.1f} mm worst")
    return out, note


def coordinate_signs(subject: Subject) -> dict[str, float]:
    """Our coordinate -> the sign of its IK column: ``trial.coordinate_map``'s ``sign`` where given,
    else the .osim model's (from the axis its joint turns about: :attr:`Skeleton.signs`), else +1."""
    out: dict[str, float] = {}
    if subject.model.source == "osim" and subject.model.osim_file is not None:
        out.update(from_osim(subject.model.osim_file).signs)
    for ours, given in (subject.trial.coordinate_map or {}).items():
        if isinstance(given, CoordinateColumn) and given.sign is not None:
            out[ours] = float(given.sign)
    return out


#: an IK angle this far beyond the model's range [rad] is refused (a flipped sign, a wrong column or
#: model); beyond by more than RANGE_NOTE_RAD it is a warning
RANGE_REFUSE_RAD = np.deg2rad(10.0)
RANGE_NOTE_RAD = np.deg2rad(1.0)


def check_ranges(coordinates: Mapping[str, np.ndarray], labels: Mapping[str, str], signs: Mapping[str, float],
                 subject: Subject) -> tuple[str, ...]:
    """IK angles (our sign) against the model's coordinate ranges over the whole file: > 10 deg beyond
    is an InputError naming the coordinate, its column and - when the other sign would fit - the
    ``sign`` to give in ``trial.coordinate_map``; 1-10 deg beyond is returned as a warning.  Why: a
    flexion-positive knee read as ours is 60-70 deg of hyperextension, which the pipeline would
    otherwise turn into a belt speed and a t = 0 pose without a word (issue 28)."""
    limits = coordinate_limits(skeleton_of(subject))
    notes = []
    for name, v in coordinates.items():
        if name in TRANSLATIONS or name not in limits or v.size == 0:
            continue
        lo, hi = limits[name]
        vmin, vmax = float(np.min(v)), float(np.max(v))
        beyond = max(lo - vmin, vmax - hi, 0.0)
        if beyond <= RANGE_NOTE_RAD:
            continue
        extreme = vmax if vmax - hi >= lo - vmin else vmin
        what = (f"{name} (column '{labels.get(name, name)}' of {Path(subject.trial.ik_file).name}, sign "
                f"{signs.get(name, 1.0):+.0f}) reaches "
                f"{np.degrees(extreme):+.1f} deg, {np.degrees(beyond):.1f} deg beyond the model's range "
                f"{np.degrees(lo):+.0f}..{np.degrees(hi):+.0f} deg")
        if beyond > RANGE_REFUSE_RAD:
            flipped = max(lo + vmax, -vmin - hi, 0.0) <= RANGE_REFUSE_RAD
            fix = (f"; the sign looks flipped: trial.coordinate_map: {{{name}: {{name: {labels.get(name, name)}, "
                   f"sign: {-int(signs.get(name, 1.0)):d}}}}}" if flipped
                   else "; a wrong column, model or unit?")
            raise InputError(what + fix, subject.source_file, "trial.coordinate_map")
        notes.append(what)
    return tuple(notes)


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
            given = explicit[ours].name if isinstance(explicit[ours], CoordinateColumn) else explicit[ours]
            label = given if given in ik.columns else by_coord.get(given)
            if label is None:
                raise InputError(f"'{ours}: {given}' names no column of {cfg.ik_file}"
                                 + close_columns(given, ik.columns), subject.source_file, "trial.coordinate_map")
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
                         "(needed by the model)" + close_columns(guess, ik.columns)
                         + f"; map it in the subject file: trial.coordinate_map: {{{first}: <column>}}", cfg.ik_file)
    return out


def close_columns(name: str, columns) -> str:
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
    """Catch unit mistakes (millimetres) that would otherwise pass as numbers.  The CoP is checked
    only where its plate carries more than the contact threshold: elsewhere it is M / F of a force
    near zero (OpenSim writes hundreds of metres there), not a position in any unit."""
    for name in ("pelvis_tx", "pelvis_ty"):
        if np.max(np.abs(coordinates[name])) > 20.0:
            raise InputError(f"column '{name}' exceeds 20 m: millimetres? (expected metres)", cfg.ik_file)
    for side, g in grf.items():
        loaded = g.fy > cfg.contact_threshold_N
        if not loaded.any():
            continue
        worst = max(np.max(np.abs(g.cop_x[loaded])), np.max(np.abs(g.cop_y[loaded])))
        if not np.isfinite(worst) or worst > 20.0:
            k = int(np.flatnonzero(loaded & ~((np.abs(g.cop_x) <= 20.0) & (np.abs(g.cop_y) <= 20.0)))[0])
            raise InputError(f"{SIDE_NAME[side]} foot CoP ({g.cop_x[k]:.4g}, {g.cop_y[k]:.4g}) exceeds 20 m at a loaded "
                             f"sample ({g.fy[k]:.0f} N > {cfg.contact_threshold_N:g} N, sample {k}): millimetres? "
                             "(expected metres)", cfg.grf_file)


def _cop_where_loaded(grf: Mapping[Side, FootGRF], threshold_N: float) -> tuple[dict[Side, FootGRF], tuple[Side, ...]]:
    """Each foot's CoP kept only where its vertical force exceeds ``threshold_N`` (NaN elsewhere), and
    the feet whose file has no CoP at all - (0, 0) at every loaded sample - whose CoP is NaN throughout."""
    out, none = {}, []
    for side, g in grf.items():
        loaded = g.fy > threshold_N
        if loaded.sum() >= 3 and np.all(np.abs(g.cop_x[loaded]) < 1e-9) and np.all(np.abs(g.cop_y[loaded]) < 1e-9):
            none.append(side)
            loaded = np.zeros_like(loaded)
        out[side] = replace(g, cop_x=np.where(loaded, g.cop_x, np.nan), cop_y=np.where(loaded, g.cop_y, np.nan))
    return out, tuple(s for s in FEET if s in none)


#: one file's time range longer than the other's by this factor is another unit (ms vs s), not a longer recording
TIME_UNIT_RATIO = 50.0


def _check_overlap(ik_time: np.ndarray, grf_time: np.ndarray, cfg: Trial) -> None:
    ik_span, grf_span = float(ik_time[-1] - ik_time[0]), float(grf_time[-1] - grf_time[0])
    for span, other, name, path, other_path in ((grf_span, ik_span, "GRF", cfg.grf_file, cfg.ik_file),
                                                (ik_span, grf_span, "IK", cfg.ik_file, cfg.grf_file)):
        if other > 0 and span > TIME_UNIT_RATIO * other:
            raise InputError(f"{name} time runs {span:g} s, {span / other:.0f} times the {other:g} s of "
                             f"{Path(other_path).name}: milliseconds? (expected seconds)", path, "time")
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


#: GRF and IK files should share at least this fraction of the shorter file's time range
MIN_OVERLAP_FRACTION = 0.8


def dropped_ranges(subject: Subject, names, t0: float, t1: float) -> dict[str, tuple[float, float]]:
    """The IK file's range (min, max) [rad or m] over file time [t0, t1] of model coordinates the planar
    model does not have (``names``: the model's own names) - what was held at 0, in numbers.  Names the
    file lacks are left out."""
    ik = read_sto(subject.trial.ik_file)
    by_coord = coordinate_columns(ik)
    have = {n: by_coord[n] for n in names if n in by_coord}
    if not have:
        return {}
    values = kinematics_to_si(select_columns(ik, have), list(have))
    t = np.asarray(ik.time)
    keep = (t >= t0) & (t <= t1)
    if not keep.any():
        return {}
    return {n: (float(np.min(v[keep])), float(np.max(v[keep]))) for n, v in values.items()}
