"""The trial files read into SI arrays in file time and the lab frame: IK coordinates (OpenSim 3/4 labels,
the model's own names), each foot's GRF and CoP from the plates the subject file or ExternalLoads maps."""
from __future__ import annotations

import difflib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Mapping, Optional

import numpy as np

from slipocp.config import GrfColumns, Side, Subject, Trial
from slipocp.conventions import (
    FEET,
    OPTIONAL_COORDINATES,
    REQUIRED_COORDINATES,
    SIDE_NAME,
)
from slipocp.errors import InputError
from slipocp.formats.external_loads import read_external_loads, side_of_body
from slipocp.formats.kinematics import (
    coordinate_columns,
    kinematics_to_si,
    select_columns,
)
from slipocp.formats.sto import Table, read_sto
from slipocp.model.from_osim import from_osim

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
    read by :func:`slipocp.model.from_osim.from_osim` from the joint each coordinate moves; {} without a model file."""
    if subject.model.source != "osim" or subject.model.osim_file is None:
        return {}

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
    """Catch unit mistakes (millimetres) that would otherwise pass as numbers."""
    for name in ("pelvis_tx", "pelvis_ty"):
        if np.max(np.abs(coordinates[name])) > 20.0:
            raise InputError(f"column '{name}' exceeds 20 m: millimetres? (expected metres)", cfg.ik_file)
    for side, g in grf.items():
        if max(np.max(np.abs(g.cop_x)), np.max(np.abs(g.cop_y))) > 20.0:
            raise InputError(f"{SIDE_NAME[side]} foot CoP exceeds 20 m: millimetres? (expected metres)",
                             cfg.grf_file)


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
