"""OpenSim file formats at the edge of the program: ``.sto``/``.mot`` tables and ExternalLoads ``.xml``.

Why our own reader and not ``opensim`` or ``pandas``: the OpenSim Python bindings are a heavy optional
install, and a generic CSV reader silently turns a ragged row, a ``nan`` or a truncated file into a
plausible-looking array.  Here every such fault is an :class:`~slipocp.errors.InputError` with one line
that names the file and the problem, and degrees are converted to radians exactly once, at this
boundary (CONVENTIONS "Units").

Format (OpenSim ``Storage`` version 1)::

    <table name>                 optional first line
    version=1                    key=value lines (nRows, nColumns, inDegrees, ...)
    free text lines              allowed
    endheader
    time<TAB>col1<TAB>col2 ...   column names, the first one is time
    0.0<TAB>1.0<TAB>2.0 ...      numbers, one row per time
"""
from __future__ import annotations

import math
import os
import re
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable, Literal, Mapping, Optional, Sequence

import numpy as np

from ..conventions import FEET, TRANSLATIONS  # noqa: F401 (TRANSLATIONS re-exported)
from ..errors import InputError


_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_.]*$")
#: OpenSim 4 state labels: /jointset/<joint>/<coordinate>/value (also /speed, /acceleration)
_STATE_LABEL = re.compile(r"^/jointset/([^/]+)/([^/]+)/(value|speed|acceleration)$")
_YES_NO = {"yes": True, "true": True, "no": False, "false": False}
#: header keys that state the table size, in OpenSim 4 and in older (version 0) files
_ROW_KEYS = ("nRows", "datarows")
_COL_KEYS = ("nColumns", "datacolumns")


# ----------------------------------------------------------------------------------------- Table
@dataclass(frozen=True, eq=False)
class Table:
    """One OpenSim table, values exactly as stored in the file.

    time: (n,) [s], strictly increasing.  values: (n, m), column j is ``columns[j]`` (time excluded),
    in the file's units (degrees if ``in_degrees`` is True).  header: the ``key=value`` lines;
    comments: the free-text header lines.  Arrays are read-only.
    """

    time: np.ndarray
    columns: tuple[str, ...]
    values: np.ndarray
    header: dict[str, str]
    name: str
    in_degrees: Optional[bool]
    source: Optional[Path]
    comments: tuple[str, ...] = field(default=())

    def __post_init__(self):
        for key in ("time", "values"):  # own read-only copies: a frozen table stays what was read
            arr = np.array(getattr(self, key), dtype=float)
            arr.flags.writeable = False
            object.__setattr__(self, key, arr)

    def __contains__(self, name: object) -> bool:
        return name in self.columns

    def __len__(self) -> int:
        return self.time.shape[0]

    def column(self, name: str) -> np.ndarray:
        """Values of one column, (n,), read-only; :class:`InputError` naming the file if absent."""
        try:
            return self.values[:, self.columns.index(name)]
        except ValueError:
            raise InputError(f"missing column '{name}'", self.source or self.name or None) from None

    def to_radians(self, names: Iterable[str]) -> "Table":
        """A copy with the given columns converted degrees -> radians and ``in_degrees=False``.

        Refuses a table already flagged ``inDegrees=no`` so nothing is converted twice.  Columns not
        named (translations, forces) are left alone: OpenSim's flag only concerns angles.
        """
        if self.in_degrees is False:
            raise ValueError(f"{self.source}: table is already in radians (inDegrees=no)")
        values = np.array(self.values, dtype=float)
        for name in names:
            self.column(name)  # raises a clear error if missing
            j = self.columns.index(name)
            values[:, j] = np.deg2rad(values[:, j])
        return replace(self, values=values, in_degrees=False)


def coordinate_columns(table: Table) -> dict[str, str]:
    """Coordinate name -> column label of a kinematics table's coordinate *values*.

    OpenSim 3 tools label a column with the coordinate's name (``knee_angle_l``); OpenSim 4 tools
    (IK, Moco, the states of a forward simulation) with its path, ``/jointset/knee_l/knee_angle_l/value``,
    plus ``.../speed`` columns.  Coordinate names are unique within a model, so the path's coordinate
    part names the column; speeds and accelerations are ignored (we differentiate the splines).
    """
    out: dict[str, str] = {}
    for col in table.columns:
        m = _STATE_LABEL.match(col)
        if m:
            if m.group(3) == "value":
                out.setdefault(m.group(2), col)
        elif not col.startswith("/"):
            out.setdefault(col, col)
    return out


def select_columns(table: Table, names: Mapping[str, str]) -> Table:
    """A table of the columns ``names`` (new name -> existing label), renamed: the IK file's own
    labels become our coordinate names once, here at the boundary."""
    idx = [table.columns.index(label) for label in names.values()]
    return replace(table, columns=tuple(names), values=np.asarray(table.values)[:, idx])


# ----------------------------------------------------------------------------------------- reading
def read_sto(path: str | Path) -> Table:
    """Read an OpenSim ``.sto``/``.mot`` file; any fault is an :class:`InputError` (one line)."""
    path = Path(path)
    lines = _read_lines(path)
    end = _find_endheader(lines, path)
    name, header, comments = _parse_header(lines[:end], path)
    in_degrees = _in_degrees_flag(lines[:end], path)
    col_line, columns = _column_line(lines, end + 1, path)
    time, values = _parse_rows(lines, col_line + 1, columns, path)
    _check_sizes(header, time.shape[0], len(columns), path)
    return Table(time=time, columns=tuple(columns[1:]), values=values, header=header, name=name,
                 in_degrees=in_degrees, source=path, comments=tuple(comments))


def _read_lines(path: Path) -> list[str]:
    if not path.is_file():
        raise InputError("file not found" if not path.exists() else "not a file", path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError("not a text file (cannot decode as UTF-8)", path) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", path) from None
    # Lines end at \n (or \r\n) only: str.splitlines also breaks at \x0b, \x0c, \x1c-\x1e, \x85,
    # U+2028/9, so header text holding one of them was cut in two (and could fake a header line).
    lines = text.split("\n")
    return [line[:-1] if line.endswith("\r") else line for line in lines]


def _find_endheader(lines: list[str], path: Path) -> int:
    for i, line in enumerate(lines):
        if line.strip().lower() == "endheader":
            return i
    raise InputError("no 'endheader' line: not an OpenSim .sto/.mot table", path)


def _parse_header(lines: list[str], path: Path) -> tuple[str, dict[str, str], list[str]]:
    """Table name (first line unless it is key=value), key=value pairs, free-text lines."""
    name, header, comments = "", {}, []
    for i, raw in enumerate(lines):
        line = raw.strip()
        if not line:
            continue
        key, sep, value = line.partition("=")
        if sep and _KEY.match(key.strip()):
            header[key.strip()] = value.strip()
        elif i == 0:
            name = line
        else:
            comments.append(line)
    return name, header, comments


def _in_degrees_flag(lines: list[str], path: Path) -> Optional[bool]:
    """The ``inDegrees`` flag; several lines must agree (a contradiction is an error, not a guess)."""
    flags = set()
    for raw in lines:
        key, sep, value = raw.strip().partition("=")
        if sep and key.strip().lower() == "indegrees":
            word = value.strip().lower()
            if word not in _YES_NO:
                raise InputError(f"inDegrees must be 'yes' or 'no', got {value.strip()!r}", path)
            flags.add(_YES_NO[word])
    if len(flags) > 1:
        raise InputError("contradictory inDegrees lines in the header (both yes and no)", path)
    return flags.pop() if flags else None


def _column_line(lines: list[str], start: int, path: Path) -> tuple[int, list[str]]:
    for i in range(start, len(lines)):
        if lines[i].strip(" \t"):
            columns = _split(lines[i])
            if columns[0].lower() != "time":
                raise InputError(f"line {i + 1}: no 'time' column (first column is '{columns[0]}')", path)
            seen = set()
            for c in columns:
                if c in seen:
                    raise InputError(f"line {i + 1}: duplicate column name '{c}'", path)
                seen.add(c)
            return i, columns
    raise InputError("no column-name line after 'endheader'", path)


def _split(line: str) -> list[str]:
    """Fields of a line: tab separated if it has tabs (names may then hold spaces), else spaces.
    Only tabs and spaces separate: other Unicode whitespace (\x0b, \x85, ...) is part of a field."""
    if "\t" in line:
        fields = [f.strip(" ") for f in line.split("\t")]
        while fields and not fields[-1]:
            fields.pop()
        while fields and not fields[0]:
            fields.pop(0)
        return fields
    return _fields(line)


def _fields(line: str) -> list[str]:
    """Space/tab separated fields of a data row."""
    return [f for f in _SEP.split(line) if f]


_SEP = re.compile(r"[ \t]+")
#: a number as OpenSim writes it (nan/inf are parsed so that the finiteness check can name them);
#: float() alone would also take "1_000", non-ASCII digits and surrounding Unicode whitespace
_NUMBER = re.compile(r"[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|nan|inf|infinity)", re.IGNORECASE)


def _parse_rows(lines: list[str], start: int, columns: list[str], path: Path) -> tuple[np.ndarray, np.ndarray]:
    rows, line_no = [], []
    for i in range(start, len(lines)):
        if not lines[i].strip(" \t"):
            continue
        fields = _fields(lines[i])
        if len(fields) != len(columns):
            raise InputError(f"line {i + 1}: ragged row, {len(fields)} values for {len(columns)} columns", path)
        bad = next((k for k, f in enumerate(fields) if not _is_float(f)), None)
        if bad is not None:
            raise InputError(f"line {i + 1}, column '{columns[bad]}': not a number ({fields[bad][:40]!r})", path)
        rows.append([float(f) for f in fields])
        line_no.append(i + 1)
    if not rows:
        raise InputError("no data rows after the column-name line", path)
    data = np.array(rows, dtype=float)
    _check_finite(data, columns, line_no, path)
    _check_monotonic(data[:, 0], line_no, path)
    return data[:, 0], data[:, 1:]


def _is_float(text: str) -> bool:
    return _NUMBER.fullmatch(text) is not None


def _check_finite(data: np.ndarray, columns: list[str], line_no: list[int], path: Path) -> None:
    bad = ~np.isfinite(data)
    if bad.any():
        r, j = np.argwhere(bad)[0]
        t = data[r, 0]
        when = f"at time {t:g} s" if np.isfinite(t) else "in the time column"
        raise InputError(f"column '{columns[j]}' is {data[r, j]} {when} (line {line_no[r]})", path)


def _check_monotonic(time: np.ndarray, line_no: list[int], path: Path) -> None:
    step = np.diff(time)
    if (step <= 0).any():
        r = int(np.argmax(step <= 0)) + 1
        raise InputError(f"time is not increasing at line {line_no[r]}: {time[r]:g} s after {time[r - 1]:g} s", path)


def _check_sizes(header: Mapping[str, str], n_rows: int, n_cols: int, path: Path) -> None:
    """A header that states the size must agree with the data: a mismatch means a truncated file."""
    for keys, actual, what in ((_ROW_KEYS, n_rows, "data rows"), (_COL_KEYS, n_cols, "columns incl. time")):
        for key in keys:
            if key in header:
                try:
                    stated = int(header[key])
                except ValueError:
                    raise InputError(f"header {key}={header[key]!r} is not an integer", path) from None
                if stated != actual:
                    raise InputError(f"header says {key}={stated} but the file has {actual} {what}", path)


# ----------------------------------------------------------------------------------------- to SI
def kinematics_to_si(table: Table, coordinate_names: Sequence[str]) -> dict[str, np.ndarray]:
    """Coordinates of an IK table in SI: name -> (n,) [rad for angles, m for pelvis_tx/ty/tz].

    The ``inDegrees`` flag decides; without it angles cannot be told from radians, so it must be
    present.  A wrong flag would silently scale every angle by 57, so both directions are checked
    (:func:`check_angle_units`).
    """
    names = list(coordinate_names)
    for name in names:
        table.column(name)
    angles = [n for n in names if n not in TRANSLATIONS]
    if angles and table.in_degrees is None:
        raise InputError("inDegrees missing: cannot tell degrees from radians (add inDegrees=yes or no)",
                         table.source)
    check_angle_units(table, angles)
    if table.in_degrees:
        table = table.to_radians(angles)
    return {name: np.array(table.column(name), dtype=float) for name in names}


#: joints that move tens of degrees in any walking trial (hip ~40 deg, knee ~60 deg range)
_GAIT_JOINTS = ("hip_flexion_", "knee_angle_")


def check_angle_units(table: Table, angles: Sequence[str]) -> None:
    """Refuse an ``inDegrees`` flag contradicted by the angles themselves.

    * ``inDegrees=no`` with an angle beyond 2 pi: no joint angle exceeds 360 deg; degrees.
    * ``inDegrees=yes`` with every angle within +-pi "degrees" while hip or knee columns are among
      them: a gait trial's hip and knee move tens of degrees, while any joint angle in radians
      stays within +-pi; radians.  (Only with hip/knee columns: a table of, say, pelvis tilt alone
      may legitimately stay within 3 deg.)
    """
    if not angles or table.in_degrees is None:
        return
    peaks = {n: float(np.max(np.abs(table.column(n)))) for n in angles}
    if table.in_degrees is False:
        over = [n for n, p in peaks.items() if p > 2 * math.pi]
        if over:
            worst = max(over, key=peaks.get)
            raise InputError(f"inDegrees=no but {len(over)} angle column{'s' if len(over) > 1 else ''} "
                             f"({', '.join(over)}) exceed 2*pi rad ('{worst}' reaches {peaks[worst]:.4g}): "
                             "the values look like degrees; set inDegrees=yes in the header", table.source)
    elif any(n.startswith(_GAIT_JOINTS) for n in angles) and max(peaks.values()) <= math.pi:
        worst = max(peaks, key=peaks.get)
        raise InputError(f"inDegrees=yes but {'all ' if len(peaks) > 1 else ''}{len(peaks)} angle "
                         f"column{'s' if len(peaks) > 1 else ''} ({', '.join(peaks)}) stay within "
                         f"+-{peaks[worst]:.3g} (largest in '{worst}'): a walking trial's hip and knee move tens "
                         "of degrees, so the values look like radians; set inDegrees=no in the header",
                         table.source)


def read_inverse_dynamics(path: str | Path, coordinates: Sequence[str], field: str = "trial.id_file",
                          window: Optional[tuple[float, float]] = None
                          ) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, str]]:
    """Joint moments of an OpenSim inverse-dynamics ``.sto`` (``<coordinate>_moment`` columns, N m,
    file time): (time (n,) [s], coordinate -> (n,) [N m], coordinate -> why it is missing).

    A joint without a column is reported as missing rather than raised: the comparison with ID is
    a report, and an ID file of another model (no lumbar, say) should still compare the rest.  A file
    that is not a readable table, or that does not cover ``window`` (file time [s]), is an
    :class:`InputError` naming the file and ``field``."""
    try:
        table = read_sto(path)
    except InputError as exc:
        raise InputError(str(exc), None, field) from None
    if window is not None and (table.time[0] > window[0] + 1e-9 or table.time[-1] < window[1] - 1e-9):
        raise InputError(f"{path}: covers {table.time[0]:g}-{table.time[-1]:g} s, not the window "
                         f"{window[0]:g}-{window[1]:g} s (file time)", None, field)
    moments, missing = {}, {}
    for name in coordinates:
        col = f"{name}_moment"
        if col in table:
            moments[name] = np.array(table.column(col), dtype=float)
        else:
            missing[name] = f"no column '{col}' in {Path(path).name}"
    return np.array(table.time), moments, missing


# ----------------------------------------------------------------------------------------- writing
def write_sto(path: str | Path, time: np.ndarray, columns: Mapping[str, np.ndarray], *, name: str,
              in_degrees: bool, angle_columns: Iterable[str] = (), comments: Iterable[str] = (),
              overwrite: bool = False) -> Path:
    """Write an OpenSim-readable table; values are given in SI.

    time: (n,) [s], strictly increasing; columns: name -> (n,) in SI.  With ``in_degrees=True`` the
    ``angle_columns`` are written in degrees (OpenSim's convention for IK files); other columns are
    written as given.  ``%.17g`` makes write -> read lossless.  Comment lines go between the size
    lines and ``endheader``; a comment of the form ``key=value`` is read back as a header entry.

    Header text (``name``, ``comments``) is free text - notes from a subject file among it - so it is
    made to survive the round trip: every run of whitespace, line breaks included (also \x0b, \x85,
    U+2028, which other readers treat as newlines), becomes one space, ends are stripped and empty
    comments dropped (:func:`header_line`).  Text that would change the table when read back is an
    :class:`InputError`: ``endheader``, a comment setting a size or unit key (``nRows=7``,
    ``inDegrees=no``), a key given twice, a name of the form ``key=value``, text not encodable as UTF-8.

    The file is written to a temporary file and moved into place, so a reader never sees half a
    file; an existing file is never replaced unless ``overwrite=True`` (results are never silently
    overwritten).  Returns the path written.
    """
    path, angles = Path(path), frozenset(angle_columns)
    name, comments = _header_text(name, comments, path)
    time, data = _check_write_args(time, columns, angles)
    if in_degrees:
        data = {k: (np.rad2deg(v) if k in angles else v) for k, v in data.items()}
    text = _format_table(time, data, name=name, in_degrees=in_degrees, comments=comments)
    if not path.parent.is_dir():
        raise InputError("output folder does not exist", path.parent)
    if path.exists() and not overwrite:
        raise InputError("file exists; refusing to overwrite (pass overwrite=True or choose a new name)", path)
    _atomic_write(path, text, overwrite)
    return path


def header_line(text: str) -> str:
    """Header text as the reader will return it: one line, single spaces, no leading/trailing blanks."""
    return " ".join(str(text).split())


#: keys the writer sets itself (and the reader checks): a comment may not set them again
_RESERVED_KEYS = frozenset({"version", "nrows", "ncolumns", "indegrees", "datarows", "datacolumns"})


def _header_text(name: str, comments: Iterable[str], path: Path) -> tuple[str, tuple[str, ...]]:
    name = header_line(name)
    lines = tuple(c for c in map(header_line, comments) if c)
    seen: set[str] = set()
    for line in (name, *lines):
        try:
            line.encode("utf-8")
        except UnicodeEncodeError:
            raise InputError(f"header text {line[:60]!r} cannot be written as UTF-8", path) from None
        if line.lower() == "endheader":
            raise InputError("header text 'endheader' would end the header early", path)
    if _as_key(name) is not None:
        raise InputError(f"table name {name[:60]!r} would be read back as a header key=value line", path)
    for line in lines:
        key = _as_key(line)
        if key is None:
            continue
        if key.lower() in _RESERVED_KEYS:
            raise InputError(f"comment {line[:60]!r} would override the header's own '{key}' line", path)
        if key in seen:
            raise InputError(f"comment key '{key[:60]}' given twice; only one would be read back", path)
        seen.add(key)
    return name, lines


def _as_key(line: str) -> Optional[str]:
    """The key if the reader takes ``line`` as a ``key=value`` header entry, else None."""
    key, sep, _ = line.partition("=")
    return key.strip() if sep and _KEY.match(key.strip()) else None


def _check_write_args(time, columns, angle_columns) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Programming errors (not user input) raise ValueError: the file would not read back."""
    time = np.asarray(time, dtype=float)
    if time.ndim != 1 or time.size == 0 or not np.all(np.isfinite(time)) or np.any(np.diff(time) <= 0):
        raise ValueError("time must be a non-empty, finite, strictly increasing 1-D array")
    data = {}
    for key, values in columns.items():
        values = np.asarray(values, dtype=float)
        if values.shape != time.shape:
            raise ValueError(f"column '{key}' has shape {values.shape}, time has {time.shape}")
        if not np.all(np.isfinite(values)):
            raise ValueError(f"column '{key}' holds NaN/inf; the file would not read back")
        if (not isinstance(key, str) or not key or key.lower() == "time" or any(ch.isspace() for ch in key)
                or not key.isprintable() or key.encode("utf-8", "replace").decode() != key):
            raise ValueError(f"bad column name {key!r}")
        data[key] = values
    missing = set(angle_columns) - set(data)
    if missing:
        raise ValueError(f"angle_columns not among the columns: {sorted(missing)}")
    return time, data


def _format_table(time: np.ndarray, data: Mapping[str, np.ndarray], *, name: str, in_degrees: bool,
                  comments: Iterable[str]) -> str:
    head = [name, "version=1", f"nRows={time.size}", f"nColumns={len(data) + 1}",
            f"inDegrees={'yes' if in_degrees else 'no'}", *comments, "endheader",
            "\t".join(["time", *data])]
    matrix = np.column_stack([time, *data.values()])
    rows = ["\t".join("%.17g" % x for x in row) for row in matrix]
    return "\n".join(head + rows) + "\n"


def _atomic_write(path: Path, text: str, overwrite: bool) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        if overwrite:
            os.replace(tmp, path)
        else:
            _link_no_clobber(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _link_no_clobber(tmp: str, path: Path) -> None:
    """Move ``tmp`` to ``path`` only if ``path`` does not exist, without a check-then-write race."""
    try:
        os.link(tmp, path)  # atomic, fails if path exists
    except FileExistsError:
        raise InputError("file exists; refusing to overwrite", path) from None
    except OSError:  # file system without hard links: fall back to check + replace
        if path.exists():
            raise InputError("file exists; refusing to overwrite", path) from None
        os.replace(tmp, path)


# ----------------------------------------------------------------------------------------- ExternalLoads
@dataclass(frozen=True)
class ExternalForceSpec:
    """One ``<ExternalForce>`` of an OpenSim ExternalLoads file.

    The identifiers are column prefixes: ``force_identifier`` + ``x``/``y``/``z`` names the force
    columns [N], ``point_identifier`` + ``x``/``y``/``z`` the point of application (CoP) [m].
    ``datafile`` is the ExternalLoads-level data file, resolved against the xml's folder (None if
    the file names none).
    """

    name: str
    applied_to_body: str
    force_identifier: str
    point_identifier: Optional[str]
    torque_identifier: Optional[str]
    force_expressed_in_body: str
    point_expressed_in_body: str
    datafile: Optional[Path]
    disabled: bool = False


def read_external_loads(path: str | Path) -> dict[str, ExternalForceSpec]:
    """Parse an OpenSim ExternalLoads ``.xml``: force name -> :class:`ExternalForceSpec`."""
    path = Path(path)
    if not path.is_file():
        raise InputError("file not found", path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputError(f"not valid XML: {exc}", path) from None
    loads = root if root.tag == "ExternalLoads" else root.find(".//ExternalLoads")
    if loads is None:
        raise InputError("no <ExternalLoads> element: not an OpenSim ExternalLoads file", path)
    datafile = _text(loads, "datafile")
    datafile_path = (path.parent / datafile).resolve() if datafile else None
    specs: dict[str, ExternalForceSpec] = {}
    for elem in loads.iter("ExternalForce"):
        spec = _force_spec(elem, datafile_path, path)
        if spec.name in specs:
            raise InputError(f"duplicate ExternalForce name '{spec.name}'", path)
        specs[spec.name] = spec
    if not specs:
        raise InputError("no <ExternalForce> entries", path)
    return specs


def _force_spec(elem: ET.Element, datafile: Optional[Path], path: Path) -> ExternalForceSpec:
    name = elem.get("name") or ""
    body, force = _text(elem, "applied_to_body"), _text(elem, "force_identifier")
    for tag, value in (("applied_to_body", body), ("force_identifier", force)):
        if not value:
            raise InputError(f"ExternalForce '{name}' has no <{tag}>", path)
    disabled = (_text(elem, "isDisabled") or "false").lower() == "true"
    return ExternalForceSpec(
        name=name, applied_to_body=body, force_identifier=force,
        point_identifier=_text(elem, "point_identifier"), torque_identifier=_text(elem, "torque_identifier"),
        force_expressed_in_body=_text(elem, "force_expressed_in_body") or "ground",
        point_expressed_in_body=_text(elem, "point_expressed_in_body") or "ground",
        datafile=datafile, disabled=disabled)


def _text(elem: ET.Element, tag: str) -> Optional[str]:
    child = elem.find(tag)
    if child is None or child.text is None or not child.text.strip():
        return None
    return child.text.strip()


def side_of_body(body: str, source: str | Path | None = None) -> Literal["l", "r"]:
    """``'l'``/``'r'`` for an OpenSim body named ``..._l``/``..._r`` (e.g. ``calcn_l``)."""
    if body.endswith("_l"):
        return "l"
    if body.endswith("_r"):
        return "r"
    raise InputError(f"cannot tell the side of body '{body}' (expected a name ending in _l or _r)", source)


def grf_columns(grf: np.ndarray, cop: np.ndarray, floor: float) -> dict:
    """GRF (4, n) [shear_l, normal_l, shear_r, normal_r] and CoP x (2, n) [l, r] as the columns of an
    OpenSim GRF .mot (right: ground_force_*, left: 1_ground_force_*), forces on the floor plane."""
    cols = {}
    for side, prefix in (("r", ""), ("l", "1_")):
        k = FEET.index(side)
        n = grf.shape[1]
        cols.update({f"{prefix}ground_force_vx": grf[2 * k], f"{prefix}ground_force_vy": grf[2 * k + 1],
                     f"{prefix}ground_force_vz": np.zeros(n), f"{prefix}ground_force_px": cop[k],
                     f"{prefix}ground_force_py": np.full(n, floor), f"{prefix}ground_force_pz": np.zeros(n)})
    for side, prefix in (("r", ""), ("l", "1_")):
        n = grf.shape[1]
        cols.update({f"{prefix}ground_torque_x": np.zeros(n), f"{prefix}ground_torque_y": np.zeros(n),
                     f"{prefix}ground_torque_z": np.zeros(n)})
    return cols
