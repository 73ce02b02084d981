"""The ``.osim`` model reader: a gait2392-family OpenSim model (bodies, joints, coordinate names)
parsed as XML into the planar :class:`slipocp.model.skeleton.Skeleton` (OpenSim is not needed).

Simplifications, stated in :func:`from_osim`: the knee's translation splines are frozen at 0 deg;
the talus is merged into the rear-foot; a welded MTP joint becomes a revolute ``mtp_angle`` joint
at the weld location.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from slipocp.conventions import MODEL_SIDES
from slipocp.errors import InputError
from slipocp.formats.osim import (
    floats,
    frames_of,
    function_value,
    offset_frame,
)
from slipocp.model.skeleton import GENERIC_JOINTS, Segment, Skeleton, merge_segments


def from_osim(path: str | Path) -> Skeleton:
    """Read a gait2392-family OpenSim model (e.g. gait10dof18musc) into the planar skeleton.

    Simplifications: (1) the knee's tibia translation splines are evaluated at 0 deg and frozen
    (the real tibia moves < 2 mm over the 0-20 deg of early stance); (2) the talus is merged into
    the calcaneus as the rear-foot, which is rigid at a welded subtalar joint; (3) a welded MTP joint
    becomes the revolute ``mtp_angle`` joint at the weld location; (4) joint frames are assumed
    aligned with the body frames (the family's convention; a rotated joint frame is rejected)."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"cannot read OpenSim model: {exc}", path) from None
    bodies = _read_bodies(root, path)
    jointset = root.find(".//JointSet/objects")
    if jointset is None:
        raise InputError("no JointSet found", path)
    by_child, names_of, limits = {}, {}, {}
    for j in jointset:
        cbody, entry, axes = _read_joint(j, limits, path)
        by_child[cbody] = entry
        names_of[cbody] = (j.get("name"), axes)
    return _skeleton(bodies, by_child, limits, _coordinate_names(names_of), path)


def _read_bodies(root: ET.Element, path: Path) -> dict[str, Segment]:
    """Every ``<Body>``: mass [kg], COM [m] (3,), inertia (3, 3) about the COM; the bodies of the
    planar model must all be there."""
    bodies = {}
    for b in root.iter("Body"):
        name = b.get("name")
        mass = float(b.findtext("mass", "nan"))
        com = floats(b.findtext("mass_center"), 3, f"body {name} mass_center", path)
        ixx, iyy, izz, ixy, ixz, iyz = floats(b.findtext("inertia"), 6, f"body {name} inertia", path)
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        if not (mass >= 0):
            raise InputError(f"body {name}: mass must be >= 0, got {mass}", path)
        bodies[name] = Segment(mass, com, inertia)
    needed = ["pelvis", "torso"] + [f"{b}_{s}" for s in MODEL_SIDES for b in ("femur", "tibia", "talus", "calcn", "toes")]
    missing = [b for b in needed if b not in bodies]
    if missing:
        raise InputError(f"not a gait2392-family model: bodies {missing} not found", path)
    return bodies


def _read_joint(j: ET.Element, limits: dict, path: Path) -> tuple[str, tuple, dict]:
    """One joint: (child body, (tag, parent body, location in the parent [m], coordinates), its axis
    coordinates); coordinate ranges are added to ``limits``.  The knee's translation functions are
    evaluated at 0 deg and added to its location (simplification 1 of :func:`from_osim`)."""
    parent, child = frames_of(j)
    where = f"joint {j.get('name')}"
    pbody, pt, pr = offset_frame(parent, where, path)
    cbody, ct, cr = offset_frame(child, where, path)
    if not (np.allclose(pr, np.eye(3)) and np.allclose(cr, np.eye(3))):
        raise InputError(f"{where}: rotated joint frames are not supported by the planar model", path)
    coords = [c.get("name") for c in j.iter("Coordinate")]
    for c in j.iter("Coordinate"):
        rng = c.findtext("range")
        if rng:
            limits[c.get("name")] = tuple(float(v) for v in rng.split())
    location = pt - ct  # child offset shifts the joint centre in the child frame
    if j.tag == "CustomJoint" and cbody.startswith("tibia"):
        knee_coord = coords[0] if coords else None
        trans = np.zeros(3)
        for ax in j.iter("TransformAxis"):
            if not (ax.get("name") or "").startswith("translation"):
                continue
            axis = floats(ax.findtext("axis"), 3, where + " axis", path)
            trans += axis * function_value(ax.find("*[@name='function']") or ax.find("function")
                                            or next((e for e in ax if e.tag.endswith("Function")), None),
                                            0.0, where, path)
        location = location + trans
        coords = [knee_coord]
    return cbody, (j.tag, pbody, location, coords), _axis_coordinates(j, coords)


def _skeleton(bodies: dict, by_child: dict, limits: dict, osim_coordinates: dict, path: Path) -> Skeleton:
    """The planar skeleton from the bodies and joints read: talus merged into the rear-foot, each
    joint checked to connect the expected parent, the foot's length scale against the generic model."""
    skel_segments = {"pelvis": bodies["pelvis"], "torso": bodies["torso"]}
    joints = {}
    calcn_origin = {}

    def loc_of(child, expect_parent):
        if child not in by_child:
            raise InputError(f"no joint connects {child}", path)
        tag, parent, location, coords = by_child[child]
        if parent != expect_parent:
            raise InputError(f"{child} is attached to {parent}, expected {expect_parent}", path)
        return location

    joints["lumbar_extension"] = ("pelvis", "torso", loc_of("torso", "pelvis"))
    for s in MODEL_SIDES:
        subtalar = loc_of(f"calcn_{s}", f"talus_{s}")
        skel_segments[f"femur_{s}"] = bodies[f"femur_{s}"]
        skel_segments[f"tibia_{s}"] = bodies[f"tibia_{s}"]
        skel_segments[f"calcn_{s}"] = merge_segments(bodies[f"talus_{s}"], bodies[f"calcn_{s}"], subtalar)
        skel_segments[f"toes_{s}"] = bodies[f"toes_{s}"]
        calcn_origin[s] = subtalar
        joints[f"hip_flexion_{s}"] = ("pelvis", f"femur_{s}", loc_of(f"femur_{s}", "pelvis"))
        joints[f"knee_angle_{s}"] = (f"femur_{s}", f"tibia_{s}", loc_of(f"tibia_{s}", f"femur_{s}"))
        joints[f"ankle_angle_{s}"] = (f"tibia_{s}", f"calcn_{s}", loc_of(f"talus_{s}", f"tibia_{s}"))
        joints[f"mtp_angle_{s}"] = (f"calcn_{s}", f"toes_{s}", subtalar + loc_of(f"toes_{s}", f"calcn_{s}"))
    # length scale of the foot relative to the generic model, for placing the shoe
    generic_mtp = np.linalg.norm(np.array(GENERIC_JOINTS["mtp"])[:2])
    foot_scale = float(np.linalg.norm(loc_of("toes_r", "calcn_r")[:2]) / generic_mtp)
    return Skeleton(skel_segments, joints, calcn_origin, foot_scale, limits, source=f"osim ({path.name})",
                    osim_coordinates=osim_coordinates)


#: which OpenSim coordinate of a joint is ours: (child body, TransformAxis kind, axis index)
_OUR_COORDINATE = {"pelvis_tilt": ("pelvis", "rotation", 2), "pelvis_tx": ("pelvis", "translation", 0),
                   "pelvis_ty": ("pelvis", "translation", 1), "lumbar_extension": ("torso", "rotation", 2)}
for _s in MODEL_SIDES:
    _OUR_COORDINATE.update({f"hip_flexion_{_s}": (f"femur_{_s}", "rotation", 2),
                            f"knee_angle_{_s}": (f"tibia_{_s}", "rotation", 2),
                            f"ankle_angle_{_s}": (f"talus_{_s}", "rotation", 2),
                            f"mtp_angle_{_s}": (f"toes_{_s}", "rotation", 2)})


def _axis_coordinates(joint: ET.Element, coords: list) -> dict[tuple[str, int], str]:
    """(kind, axis index) -> coordinate name of one joint: from a CustomJoint's TransformAxes
    (``rotation3`` about z -> ('rotation', 2)), else a single-coordinate joint's coordinate is its
    z rotation (PinJoint: rotation about the joint frame's z)."""
    out = {}
    for ax in joint.iter("TransformAxis"):
        coord = (ax.findtext("coordinates") or "").strip()
        kind = "rotation" if (ax.get("name") or "").startswith("rotation") else "translation"
        try:
            axis = np.array([float(v) for v in (ax.findtext("axis") or "").split()])
        except ValueError:
            continue
        if coord and axis.shape == (3,) and np.count_nonzero(np.abs(axis) > 1e-9) == 1:
            out.setdefault((kind, int(np.argmax(np.abs(axis)))), coord.split()[0])
    if not out and len(coords) == 1 and coords[0]:
        out[("rotation", 2)] = coords[0]
    return out


def _coordinate_names(names_of: dict) -> dict[str, tuple[str, str]]:
    """Our coordinate -> (joint, the model's coordinate): the model names its coordinates as it likes
    (``lumbar`` for ``lumbar_extension``); the joint a coordinate moves says which one is ours."""
    out = {}
    for ours, (child, kind, axis) in _OUR_COORDINATE.items():
        joint, axes = names_of.get(child, (None, {}))
        if (kind, axis) in axes:
            out[ours] = (joint, axes[(kind, axis)])
    return out
