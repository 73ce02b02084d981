"""OpenSim ExternalLoads ``.xml``: which GRF columns act on which foot - read, write, and the
column layout of the GRF ``.mot`` that slipocp writes for it (right ``ground_force_*``, left
``1_ground_force_*``, as OpenSim's example data)."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Optional

import numpy as np

from slipocp.conventions import FEET, grf_rows
from slipocp.errors import InputError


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
        k, (shear, normal) = FEET.index(side), grf_rows(side)
        n = grf.shape[1]
        cols.update({f"{prefix}ground_force_vx": grf[shear], f"{prefix}ground_force_vy": grf[normal],
                     f"{prefix}ground_force_vz": np.zeros(n), f"{prefix}ground_force_px": cop[k],
                     f"{prefix}ground_force_py": np.full(n, floor), f"{prefix}ground_force_pz": np.zeros(n)})
    for side, prefix in (("r", ""), ("l", "1_")):
        n = grf.shape[1]
        cols.update({f"{prefix}ground_torque_x": np.zeros(n), f"{prefix}ground_torque_y": np.zeros(n),
                     f"{prefix}ground_torque_z": np.zeros(n)})
    return cols


def external_loads_xml(datafile: str) -> str:
    """An ExternalLoads document that applies the GRF ``.mot`` of :func:`grf_columns` (``datafile``,
    relative to the xml) to the calcanei: right ``ground_force_*``, left ``1_ground_force_*``, forces
    and points expressed in ground - the layout :func:`read_external_loads` reads back."""
    forces = []
    for name, body, prefix in (("right", "calcn_r", ""), ("left", "calcn_l", "1_")):
        forces.append(f"""\t\t\t<ExternalForce name="{name}">
\t\t\t\t<applied_to_body>{body}</applied_to_body>
\t\t\t\t<force_expressed_in_body>ground</force_expressed_in_body>
\t\t\t\t<point_expressed_in_body>ground</point_expressed_in_body>
\t\t\t\t<force_identifier>{prefix}ground_force_v</force_identifier>
\t\t\t\t<point_identifier>{prefix}ground_force_p</point_identifier>
\t\t\t\t<torque_identifier>{prefix}ground_torque_</torque_identifier>
\t\t\t</ExternalForce>""")
    body = "\n".join(forces)
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="30000">
\t<ExternalLoads name="slipocp_grf">
\t\t<objects>
{body}
\t\t</objects>
\t\t<datafile>{datafile}</datafile>
\t</ExternalLoads>
</OpenSimDocument>
"""
