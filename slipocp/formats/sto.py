"""OpenSim ``.sto``/``.mot`` tables at the edge of the program: read and write.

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

import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable, Mapping, Optional

import numpy as np

from slipocp.errors import InputError
from slipocp.formats.files import atomic_write_text

_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_.]*$")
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
    atomic_write_text(path, text, overwrite)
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
    fmt = "\t".join(["%.17g"] * matrix.shape[1])   # one format per row: the same text, ~2x faster
    rows = [fmt % tuple(row) for row in matrix.tolist()]
    return "\n".join(head + rows) + "\n"
