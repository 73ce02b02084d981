"""What the columns of OpenSim kinematics and inverse-dynamics tables mean.

IK columns are coordinate values, labelled by name (OpenSim 3) or by state path (OpenSim 4);
angles are converted degrees -> radians exactly once, here (CONVENTIONS "Units"), after the
``inDegrees`` flag has been checked against the angles themselves.  Inverse-dynamics tables hold
``<coordinate>_moment`` columns [N m].
"""
from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from slipocp.conventions import TRANSLATIONS
from slipocp.errors import InputError
from slipocp.formats.sto import Table, read_sto

#: OpenSim 4 state labels: /jointset/<joint>/<coordinate>/value (also /speed, /acceleration)
_STATE_LABEL = re.compile(r"^/jointset/([^/]+)/([^/]+)/(value|speed|acceleration)$")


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
