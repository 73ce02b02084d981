"""The subject's planar model as an OpenSim 4 ``.osim`` file, so a run folder opens in OpenSim.

Why: biomechanists look at results in the OpenSim GUI, and the anthropometric subjects have no
``.osim`` of their own.  The file is written with the standard library (``xml.etree``); the
``opensim`` package is needed only to *check* it (``tests/test_osim_export.py``,
:mod:`slipocp.checks.opensim`).

Same bodies, joints, coordinate names and signs as the Pinocchio model (CONVENTIONS.md), laid out
like OpenSim's gait10dof18musc (the model family :func:`slipocp.model.planar.from_osim` reads, so the
export reads back into the same Pinocchio model):

* ``ground_pelvis`` CustomJoint: rotation1 = pelvis_tilt about z, translation1/2 = pelvis_tx/ty
  along ground x/y (OpenSim applies the translation in the parent frame, as our PX -> PY -> RZ chain);
* ``back``, ``hip_*``, ``knee_*``, ``ankle_*``, ``mtp_*``: PinJoints about z (lumbar_extension,
  hip_flexion, knee_angle - negative in flexion -, ankle_angle, mtp_angle);
* the rear-foot of the planar model is exported as gait10dof18musc's two bodies: a massless
  ``talus_*`` at the ankle joint and ``calcn_*`` welded to it at the calcaneus origin
  (``subtalar_*`` WeldJoint), carrying the merged talus + calcaneus inertia.  ``grf.xml`` applies
  the GRF to ``calcn_*``, so the files of a run load unchanged;
* the knee is a plain pin: the tibia translation splines of gait2392 are frozen at 0 deg in our
  model (:func:`slipocp.model.planar.from_osim`), so the export has none either.

Each body carries the gait2392 bone meshes (found by the GUI in its Geometry folder, scaled by
the segment's length relative to the generic model), and each foot's contact elements are
markers (``contact_<side>_<k>``) on ``calcn_*`` / ``toes_*``, so the sole shows in the GUI.
"""
from __future__ import annotations

import contextlib
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Optional

import numpy as np

from slipocp.conventions import MODEL_SIDES as SIDES
from slipocp.errors import InputError
from slipocp.model.planar import PlanarModel
from slipocp.model.skeleton import GENERIC_JOINTS as _GENERIC_JOINTS

#: gait2392 bone meshes per body (OpenSim's Geometry folder); left-side names where they differ
_MESHES = {
    "pelvis": ("sacrum.vtp", "pelvis.vtp", "l_pelvis.vtp"),
    "torso": ("hat_spine.vtp", "hat_jaw.vtp", "hat_skull.vtp", "hat_ribs.vtp"),
    "femur_r": ("femur_r.vtp",), "femur_l": ("femur_l.vtp",),
    "tibia_r": ("tibia_r.vtp", "fibula.vtp"), "tibia_l": ("tibia_l.vtp", "l_fibula.vtp"),
    "talus_r": ("talus.vtp",), "talus_l": ("l_talus.vtp",),
    "calcn_r": ("foot.vtp",), "calcn_l": ("l_foot.vtp",),
    "toes_r": ("bofoot.vtp",), "toes_l": ("l_bofoot.vtp",),
}
#: height of the ankle joint above the floor in the default pose [m] (only where the GUI first shows it)
_ANKLE_HEIGHT_M = 0.08


def _num(x) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def _sub(parent: ET.Element, tag: str, text: Optional[str] = None, **attrib) -> ET.Element:
    el = ET.SubElement(parent, tag, attrib)
    if text is not None:
        el.text = text
    return el


def _scale_of(pm: PlanarModel, body: str) -> float:
    """Length of a segment relative to the generic gait2392 one: the scale of its bone mesh."""
    j = pm.skeleton.joints

    def ratio(ours, generic) -> float:
        g = float(np.linalg.norm(np.asarray(generic)[:2]))
        return float(np.linalg.norm(np.asarray(ours)[:2])) / g if g > 0 else 1.0

    side = body[-1]
    if body == "pelvis":
        return ratio(j["hip_flexion_r"][2], _GENERIC_JOINTS["hip"])
    if body == "torso":
        return ratio(j["lumbar_extension"][2], _GENERIC_JOINTS["back"])
    if body.startswith("femur"):
        return ratio(j[f"knee_angle_{side}"][2], _GENERIC_JOINTS["knee"])
    if body.startswith("tibia"):
        return ratio(j[f"ankle_angle_{side}"][2], _GENERIC_JOINTS["ankle"])
    return ratio(pm.mtp_location[side] - pm.calcn_origin[side], _GENERIC_JOINTS["mtp"])


def _inertia_of(pm: PlanarModel, body: str):
    """(mass, COM in the exported body frame, inertia about the COM) of one exported body."""
    if body.startswith("talus"):
        return 0.0, np.zeros(3), np.zeros((3, 3))
    seg = pm.skeleton.segments[body]
    com = np.asarray(seg.com, float)
    if body.startswith("calcn"):  # the merged rear-foot lives in the ankle frame; calcn's frame is offset
        com = com - np.asarray(pm.calcn_origin[body[-1]], float)
    return float(seg.mass), com, np.asarray(seg.inertia, float)


def _body(bodyset: ET.Element, pm: PlanarModel, name: str) -> None:
    b = _sub(bodyset, "Body", name=name)
    geoms = _sub(b, "attached_geometry")
    s = _scale_of(pm, name)
    for k, mesh in enumerate(_MESHES.get(name, ())):
        m = _sub(geoms, "Mesh", name=f"{name}_geom_{k + 1}")
        _sub(m, "socket_frame", "..")
        _sub(m, "scale_factors", _vec((s, s, s)))
        _sub(m, "mesh_file", mesh)
    mass, com, inertia = _inertia_of(pm, name)
    _sub(b, "mass", _num(mass))
    _sub(b, "mass_center", _vec(com))
    _sub(b, "inertia", _vec((inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2],
                             inertia[1, 2])))


def _coordinate(parent: ET.Element, name: str, lo: float, hi: float, default: float = 0.0) -> None:
    c = _sub(parent, "Coordinate", name=name)
    _sub(c, "default_value", _num(default))
    _sub(c, "default_speed_value", "0")
    _sub(c, "range", _vec((lo, hi)))
    _sub(c, "clamped", "false")
    _sub(c, "locked", "false")


def _offset_frame(frames: ET.Element, name: str, socket_parent: str, translation) -> None:
    f = _sub(frames, "PhysicalOffsetFrame", name=name)
    _sub(f, "socket_parent", socket_parent)
    _sub(f, "translation", _vec(translation))
    _sub(f, "orientation", "0 0 0")


def _joint(jointset: ET.Element, tag: str, name: str, parent: str, child: str, location, coords) -> ET.Element:
    """A joint whose parent frame sits at ``location`` in ``parent`` and whose child frame is the
    child body's origin (the layout :func:`slipocp.model.planar.from_osim` reads); ``coords`` are
    (name, lower, upper, default) tuples."""
    j = _sub(jointset, tag, name=name)
    pframe, cframe = f"{parent}_offset", f"{child}_offset"
    _sub(j, "socket_parent_frame", pframe)
    _sub(j, "socket_child_frame", cframe)
    if coords:
        cs = _sub(j, "coordinates")
        for c in coords:
            _coordinate(cs, *c)
    frames = _sub(j, "frames")
    _offset_frame(frames, pframe, "/ground" if parent == "ground" else f"/bodyset/{parent}", location)
    _offset_frame(frames, cframe, f"/bodyset/{child}", (0.0, 0.0, 0.0))
    return j


def _transform_axis(st: ET.Element, name: str, coordinate: str, axis) -> None:
    ax = _sub(st, "TransformAxis", name=name)
    _sub(ax, "coordinates", coordinate)
    _sub(ax, "axis", _vec(axis))
    if coordinate:
        f = _sub(ax, "LinearFunction", name="function")
        _sub(f, "coefficients", "1 0")
    else:
        f = _sub(ax, "Constant", name="function")
        _sub(f, "value", "0")


def _ground_pelvis(jointset: ET.Element, limits: dict, default_ty: float) -> None:
    j = _joint(jointset, "CustomJoint", "ground_pelvis", "ground", "pelvis", (0.0, 0.0, 0.0),
               [("pelvis_tilt", *limits["pelvis_tilt"]), ("pelvis_tx", *limits["pelvis_tx"]),
                ("pelvis_ty", *limits["pelvis_ty"], default_ty)])
    st = _sub(j, "SpatialTransform")
    for name, coord, axis in (("rotation1", "pelvis_tilt", (0, 0, 1)), ("rotation2", "", (1, 0, 0)),
                              ("rotation3", "", (0, 1, 0)), ("translation1", "pelvis_tx", (1, 0, 0)),
                              ("translation2", "pelvis_ty", (0, 1, 0)), ("translation3", "", (0, 0, 1))):
        _transform_axis(st, name, coord, axis)


def _markers(model_el: ET.Element, pm: PlanarModel, feet: dict) -> None:
    """Each planar contact element as a marker on the body that carries it (rear-foot elements are
    stored in the ankle frame; calcn's frame is at the calcaneus origin)."""
    ms = _sub(_sub(model_el, "MarkerSet", name="markerset"), "objects")
    for side, foot in feet.items():
        origin = np.asarray(pm.calcn_origin[side], float)
        for k, (body, p) in enumerate(zip(foot.body_names, np.asarray(foot.local_points).T)):
            m = _sub(ms, "Marker", name=f"contact_{side}_{k:02d}")
            _sub(m, "socket_parent_frame", f"/bodyset/{body}")
            _sub(m, "location", _vec(p - origin if body.startswith("calcn") else p))
            _sub(m, "fixed", "true")


def limits_of(pm: PlanarModel) -> dict[str, tuple[float, float]]:
    """Coordinate -> (lower, upper) [rad, m] of the Pinocchio model."""
    m = pm.model
    return {n: (float(m.lowerPositionLimit[pm.idx_q[n]]), float(m.upperPositionLimit[pm.idx_q[n]]))
            for n in pm.coordinate_names}


def to_osim(pm: PlanarModel, feet: Optional[dict] = None, name: Optional[str] = None) -> ET.ElementTree:
    """The OpenSim 4 document of ``pm`` (a :class:`slipocp.model.planar.PlanarModel`); ``feet`` (side ->
    :class:`slipocp.model.contact.FootContact`, e.g. ``Plant.feet``) adds the contact elements as markers."""
    doc = ET.Element("OpenSimDocument", Version="40000")
    model_el = _sub(doc, "Model", name=name or pm.model.name or "slipocp")
    _sub(model_el, "credits", f"slipocp planar 12-DOF model: {pm.skeleton.source}. Knee translation splines "
                              "frozen at 0 deg; talus massless, merged inertia on calcn.")
    _sub(model_el, "gravity", _vec(pm.model.gravity.linear))
    _sub(model_el, "length_units", "meters")
    _sub(model_el, "force_units", "N")
    bodies = ["pelvis", "torso"] + [f"{b}_{s}" for s in SIDES for b in ("femur", "tibia", "talus", "calcn", "toes")]
    bodyset = _sub(_sub(model_el, "BodySet", name="bodyset"), "objects")
    for b in bodies:
        _body(bodyset, pm, b)
    lim = limits_of(pm)
    j = pm.skeleton.joints
    leg = -sum(float(j[f"{c}_r"][2][1]) for c in ("hip_flexion", "knee_angle", "ankle_angle"))
    jointset = _sub(_sub(model_el, "JointSet", name="jointset"), "objects")
    _ground_pelvis(jointset, lim, leg + _ANKLE_HEIGHT_M)
    for s in SIDES:
        _joint(jointset, "PinJoint", f"hip_{s}", "pelvis", f"femur_{s}", j[f"hip_flexion_{s}"][2],
               [(f"hip_flexion_{s}", *lim[f"hip_flexion_{s}"])])
        _joint(jointset, "PinJoint", f"knee_{s}", f"femur_{s}", f"tibia_{s}", j[f"knee_angle_{s}"][2],
               [(f"knee_angle_{s}", *lim[f"knee_angle_{s}"])])
        _joint(jointset, "PinJoint", f"ankle_{s}", f"tibia_{s}", f"talus_{s}", j[f"ankle_angle_{s}"][2],
               [(f"ankle_angle_{s}", *lim[f"ankle_angle_{s}"])])
        _joint(jointset, "WeldJoint", f"subtalar_{s}", f"talus_{s}", f"calcn_{s}", pm.calcn_origin[s], [])
        _joint(jointset, "PinJoint", f"mtp_{s}", f"calcn_{s}", f"toes_{s}", pm.mtp_location[s] - pm.calcn_origin[s],
               [(f"mtp_angle_{s}", *lim[f"mtp_angle_{s}"])])
    _joint(jointset, "PinJoint", "back", "pelvis", "torso", j["lumbar_extension"][2],
           [("lumbar_extension", *lim["lumbar_extension"])])
    if feet:
        _markers(model_el, pm, feet)
    ET.indent(doc, space="\t")
    return ET.ElementTree(doc)


def osim_text(pm: PlanarModel, feet: Optional[dict] = None, name: Optional[str] = None) -> str:
    tree = to_osim(pm, feet, name)
    return '<?xml version="1.0" encoding="UTF-8" ?>\n' + ET.tostring(tree.getroot(), encoding="unicode") + "\n"


def write_osim(pm: PlanarModel, path: str | Path, feet: Optional[dict] = None, overwrite: bool = False,
               name: Optional[str] = None) -> Path:
    """Write the ``.osim`` atomically; an existing file is refused unless ``overwrite``."""
    path = Path(path)
    if path.suffix.lower() != ".osim":
        raise InputError(f"unknown extension {path.suffix!r}, expected .osim", path, "--osim")
    if path.is_dir():
        raise InputError("is a folder, expected a file name for the .osim model", path, "--osim")
    if path.exists() and not overwrite:
        raise InputError("exists; refusing to overwrite (pass --force)", path, "--osim")
    tmp = path.with_suffix(path.suffix + ".tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(osim_text(pm, feet, name))
        tmp.replace(path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise InputError(f"cannot write the .osim model: {exc.strerror or exc}", path, "--osim") from None
    return path
