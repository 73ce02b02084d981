"""The planar 10-segment, 12-DOF walking model of the paper (§2, Fig. 1) as a ``pinocchio.Model``.

Segments: HAT (``torso``), ``pelvis``, thighs (``femur_*``), shanks (``tibia_*``), rear-feet
(``calcn_*``: calcaneus with the talus merged into it) and ``toes_*``.  Coordinates, in q order::

    pelvis_tx pelvis_ty pelvis_tilt lumbar_extension
    hip_flexion_r knee_angle_r ankle_angle_r mtp_angle_r
    hip_flexion_l knee_angle_l ankle_angle_l mtp_angle_l

pelvis_tx / pelvis_ty are prismatic along x / y, every other joint is revolute about z, with the
signs of OpenSim's gait10dof18musc (CONVENTIONS.md).  Two chained massless bodies carry the pelvis
translations so each coordinate is one Pinocchio joint with its OpenSim name.

Two sources of segment parameters:

* ``anthropometric``: the generic gait2392 / gait10dof18musc segment set - the Anderson & Pandy
  (1999, 2001) inertial properties the paper itself used (§2) - for a 1.80 m, 75.16 kg subject,
  with lengths scaled by height, masses by total mass and inertias by mass x length^2.  We chose
  it over de Leva (1996) or Winter because it is the paper's own source and because OpenSim
  models built on it (like the real trial's) then share the same segment definitions.
* ``osim``: read bodies (mass, COM, inertia) and joint locations from an OpenSim model file
  parsed as XML (OpenSim is not a dependency).  Simplifications, stated in :func:`from_osim`:
  the knee's translation splines are frozen at 0 deg; the talus is merged into the rear-foot;
  a welded MTP joint becomes a revolute ``mtp_angle`` joint at the weld location.

The model is planar: every joint axis is z (or x/y translations), so z offsets (hip width) only
show in the URDF and have no effect on the sagittal dynamics.

Gravity is ``(0, -9.80665, 0)`` (y up).  URDF has no gravity element: :func:`load_urdf` restores it.
"""
from __future__ import annotations

import contextlib
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Optional

import numpy as np
import pinocchio as pin

from .conventions import COORDINATES, GRAVITY, MODEL_SIDES  # noqa: F401 (COORDINATES re-exported)
from .errors import InputError

#: the ten segments with inertia, in OpenSim names, and their role in the paper's Fig. 1
SEGMENTS = {
    "pelvis": "pelvis", "torso": "HAT (head-arms-trunk)",
    "femur_r": "right thigh", "tibia_r": "right shank", "calcn_r": "right rear-foot", "toes_r": "right toes",
    "femur_l": "left thigh", "tibia_l": "left shank", "calcn_l": "left rear-foot", "toes_l": "left toes",
}


@dataclass(frozen=True)
class Segment:
    """Inertial parameters in the segment's own frame. mass [kg], com [m] (3,), inertia [kg m^2]
    (3, 3) about the COM."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class Skeleton:
    """Source-independent description that :func:`assemble` turns into a ``pinocchio.Model``.

    ``joints`` maps coordinate name -> (parent segment, child segment, location of the joint in
    the parent segment frame [m] (3,)).  ``calcn_origin`` is the calcaneus origin in the rear-foot
    frame per side (the shoe is placed relative to it); ``length_scale`` scales the shoe's
    placement on the foot (1 for the generic model)."""

    segments: dict[str, Segment]
    joints: dict[str, tuple[str, str, np.ndarray]]
    calcn_origin: dict[str, np.ndarray]
    length_scale: float
    limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    source: str = ""
    #: our coordinate name -> (OpenSim joint name, the model's coordinate name), for an .osim model:
    #: how the IK file of this model names its columns (``/jointset/<joint>/<coord>/value`` in OpenSim 4)
    osim_coordinates: dict[str, tuple[str, str]] = field(default_factory=dict)


@dataclass(frozen=True)
class PlanarModel:
    """A built model plus the landmarks the contact and data modules need.

    ``joint_of[name]`` gives the Pinocchio joint index carrying segment ``name`` (or coordinate
    ``name``); ``idx_q[coordinate]`` its index in q and v; ``calcn_origin[side]`` and
    ``mtp_location[side]`` are positions [m] (3,) in the rear-foot joint frame."""

    model: pin.Model
    skeleton: Skeleton
    joint_of: dict[str, int]
    idx_q: dict[str, int]
    calcn_origin: dict[str, np.ndarray]
    mtp_location: dict[str, np.ndarray]

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return tuple(self.model.names[1:])

    @property
    def total_mass(self) -> float:
        return float(sum(self.model.inertias[i].mass for i in range(1, self.model.njoints)))

    def q_from(self, values: dict[str, float]) -> np.ndarray:
        """q (nq,) from a name -> value mapping; missing coordinates are 0."""
        q = np.zeros(self.model.nq)
        for name, val in values.items():
            q[self.idx_q[name]] = val
        return q


# ------------------------------------------------------------------------ generic anthropometry
#: gait2392 / gait10dof18musc generic model (OpenSim), Anderson & Pandy (1999) inertial properties.
GENERIC_HEIGHT_M = 1.80
GENERIC_MASS_KG = 75.1646
_GENERIC_SEGMENTS = {
    # name: (mass, com, (Ixx, Iyy, Izz))
    "pelvis": (11.777, (-0.0707, 0.0, 0.0), (0.1028, 0.0871, 0.0579)),
    "femur": (9.3014, (0.0, -0.17, 0.0), (0.1339, 0.0351, 0.1412)),
    "tibia": (3.7075, (0.0, -0.1867, 0.0), (0.0504, 0.0051, 0.0511)),
    "talus": (0.1, (0.0, 0.0, 0.0), (0.001, 0.001, 0.001)),
    "calcn": (1.25, (0.1, 0.03, 0.0), (0.0014, 0.0039, 0.0041)),
    "toes": (0.2166, (0.0346, 0.006, -0.0175), (0.0001, 0.0002, 0.0001)),
    "torso": (34.2366, (-0.03, 0.32, 0.0), (1.4745, 0.7555, 1.4314)),
}
_GENERIC_JOINTS = {
    # location in the parent frame (right side; z mirrored for the left)
    "hip": (-0.0707, -0.0661, 0.0835),
    "knee": (-0.0045, -0.3958, 0.0),     # translation splines of gait2392 evaluated at 0 deg
    "ankle": (0.0, -0.43, 0.0),
    "subtalar": (-0.04877, -0.04195, 0.00792),
    "mtp": (0.1788, -0.002, 0.00108),
    "back": (-0.1007, 0.0815, 0.0),
}
_DEFAULT_LIMITS_DEG = {
    "pelvis_tilt": (-90, 90), "lumbar_extension": (-90, 90), "hip_flexion": (-40, 120),
    "knee_angle": (-120, 10), "ankle_angle": (-40, 30), "mtp_angle": (-30, 60),
}


def _mirror(v, side: str) -> np.ndarray:
    v = np.array(v, dtype=float)
    if side == "l":
        v[2] = -v[2]
    return v


def _merge(a: Segment, b: Segment, b_origin: np.ndarray) -> Segment:
    """Rigidly merge segment ``b`` (whose frame origin sits at ``b_origin`` in ``a``'s frame,
    same orientation) into ``a``: total mass, combined COM, parallel-axis inertia."""
    m = a.mass + b.mass
    cb = b.com + b_origin
    c = (a.mass * a.com + b.mass * cb) / m

    def shift(inertia, mass, d):
        return inertia + mass * (np.dot(d, d) * np.eye(3) - np.outer(d, d))

    inertia = shift(a.inertia, a.mass, a.com - c) + shift(b.inertia, b.mass, cb - c)
    return Segment(m, c, inertia)


def anthropometric_skeleton(mass_kg: float, height_m: float) -> Skeleton:
    """Generic gait2392 segments scaled to a subject: lengths x H/1.80, masses x M/75.16,
    inertias x (M/75.16)(H/1.80)^2 (uniform geometric scaling)."""
    ls = height_m / GENERIC_HEIGHT_M
    ms = mass_kg / GENERIC_MASS_KG

    def seg(name, side="r"):
        mass, com, diag = _GENERIC_SEGMENTS[name]
        return Segment(mass * ms, _mirror(com, side) * ls, np.diag(diag) * ms * ls**2)

    segments = {"pelvis": seg("pelvis"), "torso": seg("torso")}
    joints = {"lumbar_extension": ("pelvis", "torso", np.array(_GENERIC_JOINTS["back"]) * ls)}
    calcn_origin = {}
    for s in MODEL_SIDES:
        subtalar = _mirror(_GENERIC_JOINTS["subtalar"], s) * ls
        segments[f"femur_{s}"] = seg("femur", s)
        segments[f"tibia_{s}"] = seg("tibia", s)
        segments[f"calcn_{s}"] = _merge(seg("talus", s), seg("calcn", s), subtalar)
        segments[f"toes_{s}"] = seg("toes", s)
        calcn_origin[s] = subtalar
        joints[f"hip_flexion_{s}"] = ("pelvis", f"femur_{s}", _mirror(_GENERIC_JOINTS["hip"], s) * ls)
        joints[f"knee_angle_{s}"] = (f"femur_{s}", f"tibia_{s}", _mirror(_GENERIC_JOINTS["knee"], s) * ls)
        joints[f"ankle_angle_{s}"] = (f"tibia_{s}", f"calcn_{s}", _mirror(_GENERIC_JOINTS["ankle"], s) * ls)
        joints[f"mtp_angle_{s}"] = (f"calcn_{s}", f"toes_{s}",
                                    subtalar + _mirror(_GENERIC_JOINTS["mtp"], s) * ls)
    return Skeleton(segments, joints, calcn_origin, ls, source=f"anthropometric (gait2392 generic scaled to "
                    f"{mass_kg:g} kg, {height_m:g} m)")


# ------------------------------------------------------------------------------------- .osim
def _floats(text: Optional[str], n: int, where: str, path: Path) -> np.ndarray:
    try:
        vals = np.array([float(t) for t in (text or "").split()])
    except ValueError:
        raise InputError(f"{where}: expected {n} numbers, got {text!r}", path) from None
    if vals.size != n:
        raise InputError(f"{where}: expected {n} numbers, got {text!r}", path)
    return vals


def _body_fixed_xyz(angles: np.ndarray) -> np.ndarray:
    """OpenSim's frame orientation: body-fixed X-Y-Z rotation sequence."""
    a, b, c = angles
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    return rx @ ry @ rz


def _natural_spline_at(xs: np.ndarray, ys: np.ndarray, x: float) -> float:
    from scipy.interpolate import CubicSpline

    return float(CubicSpline(xs, ys, bc_type="natural")(x))


def _function_value(fn: Optional[ET.Element], x: float, where: str, path: Path) -> float:
    """Value of an OpenSim function element (Constant, LinearFunction, SimmSpline, NaturalCubicSpline,
    MultiplierFunction) at x."""
    if fn is None:
        return 0.0
    tag = fn.tag
    if tag in ("function", "TransformAxis"):
        kids = list(fn)
        return _function_value(kids[0] if kids else None, x, where, path)
    if tag == "Constant":
        return float(fn.findtext("value", "0"))
    if tag == "LinearFunction":
        slope, icpt = _floats(fn.findtext("coefficients"), 2, where, path)
        return slope * x + icpt
    if tag in ("SimmSpline", "NaturalCubicSpline", "GCVSpline"):
        xs = np.array(fn.findtext("x").split(), float)
        ys = np.array(fn.findtext("y").split(), float)
        return _natural_spline_at(xs, ys, x)
    if tag == "MultiplierFunction":
        inner = fn.find("function")
        scale = float(fn.findtext("scale", "1"))
        return scale * _function_value(list(inner)[0] if inner is not None else None, x, where, path)
    raise InputError(f"{where}: unsupported OpenSim function type {tag!r}", path)


def _frames_of(joint: ET.Element):
    frames = {f.get("name"): f for f in joint.iter("PhysicalOffsetFrame")}
    parent = frames.get(joint.findtext("socket_parent_frame"))
    child = frames.get(joint.findtext("socket_child_frame"))
    return parent, child


def _offset(frame: Optional[ET.Element], where: str, path: Path) -> tuple[str, np.ndarray, np.ndarray]:
    if frame is None:
        raise InputError(f"{where}: joint frames not found (only OpenSim 4 models are supported)", path)
    body = (frame.findtext("socket_parent") or "").split("/")[-1]
    t = _floats(frame.findtext("translation"), 3, where + " translation", path)
    r = _body_fixed_xyz(_floats(frame.findtext("orientation"), 3, where + " orientation", path))
    return body, t, r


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
    bodies = {}
    for b in root.iter("Body"):
        name = b.get("name")
        mass = float(b.findtext("mass", "nan"))
        com = _floats(b.findtext("mass_center"), 3, f"body {name} mass_center", path)
        ixx, iyy, izz, ixy, ixz, iyz = _floats(b.findtext("inertia"), 6, f"body {name} inertia", path)
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        if not (mass >= 0):
            raise InputError(f"body {name}: mass must be >= 0, got {mass}", path)
        bodies[name] = Segment(mass, com, inertia)
    needed = ["pelvis", "torso"] + [f"{b}_{s}" for s in MODEL_SIDES for b in ("femur", "tibia", "talus", "calcn", "toes")]
    missing = [b for b in needed if b not in bodies]
    if missing:
        raise InputError(f"not a gait2392-family model: bodies {missing} not found", path)

    jointset = root.find(".//JointSet/objects")
    if jointset is None:
        raise InputError("no JointSet found", path)
    by_child = {}
    names_of = {}
    limits = {}
    for j in jointset:
        parent, child = _frames_of(j)
        where = f"joint {j.get('name')}"
        pbody, pt, pr = _offset(parent, where, path)
        cbody, ct, cr = _offset(child, where, path)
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
                axis = _floats(ax.findtext("axis"), 3, where + " axis", path)
                trans += axis * _function_value(ax.find("*[@name='function']") or ax.find("function")
                                                or next((e for e in ax if e.tag.endswith("Function")), None),
                                                0.0, where, path)
            location = location + trans
            coords = [knee_coord]
        by_child[cbody] = (j.tag, pbody, location, coords)
        names_of[cbody] = (j.get("name"), _axis_coordinates(j, coords))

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
        skel_segments[f"calcn_{s}"] = _merge(bodies[f"talus_{s}"], bodies[f"calcn_{s}"], subtalar)
        skel_segments[f"toes_{s}"] = bodies[f"toes_{s}"]
        calcn_origin[s] = subtalar
        joints[f"hip_flexion_{s}"] = ("pelvis", f"femur_{s}", loc_of(f"femur_{s}", "pelvis"))
        joints[f"knee_angle_{s}"] = (f"femur_{s}", f"tibia_{s}", loc_of(f"tibia_{s}", f"femur_{s}"))
        joints[f"ankle_angle_{s}"] = (f"tibia_{s}", f"calcn_{s}", loc_of(f"talus_{s}", f"tibia_{s}"))
        joints[f"mtp_angle_{s}"] = (f"calcn_{s}", f"toes_{s}", subtalar + loc_of(f"toes_{s}", f"calcn_{s}"))
    # length scale of the foot relative to the generic model, for placing the shoe
    generic_mtp = np.linalg.norm(np.array(_GENERIC_JOINTS["mtp"])[:2])
    foot_scale = float(np.linalg.norm(loc_of("toes_r", "calcn_r")[:2]) / generic_mtp)
    return Skeleton(skel_segments, joints, calcn_origin, foot_scale, limits, source=f"osim ({path.name})",
                    osim_coordinates=_coordinate_names(names_of))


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


def scale_mass(skel: Skeleton, mass_kg: float) -> Skeleton:
    """All segment masses and inertias x mass_kg / (total mass), COMs and lengths unchanged: the
    mass scaling of OpenSim's scale tool ("preserve mass distribution")."""
    total = sum(seg.mass for seg in skel.segments.values())
    k = float(mass_kg) / total
    segments = {n: Segment(seg.mass * k, seg.com, seg.inertia * k) for n, seg in skel.segments.items()}
    return replace(skel, segments=segments, source=f"{skel.source}, masses scaled x{k:.4f} to {mass_kg:g} kg")


def stature_estimate(skel: Skeleton) -> float:
    """Standing height [m] implied by the model: the generic 1.80 m scaled by thigh + shank length
    (the lengths that set standing height; the trunk of a gait model is one rigid HAT)."""
    def leg(j):
        return float(np.linalg.norm(np.asarray(j["knee_angle_r"][2])[:2]) + np.linalg.norm(np.asarray(j["ankle_angle_r"][2])[:2]))
    generic = np.linalg.norm(_GENERIC_JOINTS["knee"][:2]) + np.linalg.norm(_GENERIC_JOINTS["ankle"][:2])
    return GENERIC_HEIGHT_M * leg(skel.joints) / float(generic)


#: relative tolerance of mass_kg against an .osim model's total mass below which nothing is scaled
#: (the file's own mass, rounded) and of height_m against the model's stature estimate
MASS_MATCH_RTOL = 2e-3
HEIGHT_MATCH_RTOL = 0.10


# ------------------------------------------------------------------------------------ assembly
def assemble(skel: Skeleton, name: str = "slipocp") -> PlanarModel:
    """Build the ``pinocchio.Model``: pelvis_tx (PX) -> pelvis_ty (PY) -> pelvis_tilt (RZ) -> pelvis,
    then every joint of ``skel.joints`` as a revolute-z joint in depth-first order."""
    model = pin.Model()
    model.name = name
    model.gravity = pin.Motion(np.array([0.0, -GRAVITY, 0.0, 0.0, 0.0, 0.0]))
    joint_of: dict[str, int] = {}

    def inertia(seg: Segment) -> pin.Inertia:
        return pin.Inertia(float(seg.mass), np.asarray(seg.com, float), np.asarray(seg.inertia, float))

    def add(parent: int, jmodel, placement: pin.SE3, jname: str, seg_name: Optional[str]) -> int:
        jid = model.addJoint(parent, jmodel, placement, jname)
        joint_of[jname] = jid
        if seg_name is None:
            model.appendBodyToJoint(jid, pin.Inertia.Zero(), pin.SE3.Identity())
        else:
            model.appendBodyToJoint(jid, inertia(skel.segments[seg_name]), pin.SE3.Identity())
            joint_of[seg_name] = jid
        frame_parent = model.getFrameId(model.names[parent]) if parent > 0 else 0
        model.addJointFrame(jid, frame_parent)
        if seg_name is not None:
            model.addBodyFrame(seg_name, jid, pin.SE3.Identity(), model.getFrameId(jname))
        return jid

    root = 0
    tx = add(root, pin.JointModelPX(), pin.SE3.Identity(), "pelvis_tx", None)
    ty = add(tx, pin.JointModelPY(), pin.SE3.Identity(), "pelvis_ty", None)
    add(ty, pin.JointModelRZ(), pin.SE3.Identity(), "pelvis_tilt", "pelvis")

    order = ["lumbar_extension"] + [f"{j}_{s}" for s in MODEL_SIDES for j in ("hip_flexion", "knee_angle", "ankle_angle", "mtp_angle")]
    for coord in order:
        parent_seg, child_seg, location = skel.joints[coord]
        placement = pin.SE3(np.eye(3), np.asarray(location, float))
        add(joint_of[parent_seg], pin.JointModelRZ(), placement, coord, child_seg)

    lower = np.full(model.nq, -math.pi)
    upper = np.full(model.nq, math.pi)
    for i, coord in enumerate(model.names[1:]):
        if coord == "pelvis_tx":
            lower[i], upper[i] = -50.0, 50.0
        elif coord == "pelvis_ty":
            lower[i], upper[i] = -1.0, 3.0
        elif coord in skel.limits:
            lower[i], upper[i] = skel.limits[coord]
        else:
            base = coord.rsplit("_", 1)[0] if coord.endswith(("_l", "_r")) else coord
            lo, hi = _DEFAULT_LIMITS_DEG.get(base, (-180, 180))
            lower[i], upper[i] = math.radians(lo), math.radians(hi)
    model.lowerPositionLimit = lower
    model.upperPositionLimit = upper
    model.velocityLimit = np.full(model.nv, 100.0)
    model.effortLimit = np.full(model.nv, 1e4)

    idx_q = {model.names[j]: model.joints[j].idx_q for j in range(1, model.njoints)}
    mtp = {s: np.asarray(skel.joints[f"mtp_angle_{s}"][2], float) for s in MODEL_SIDES}
    return PlanarModel(model, skel, joint_of, idx_q, dict(skel.calcn_origin), mtp)


def build_model(subject) -> PlanarModel:
    """The subject's model from its ``model.source`` (anthropometric or osim)."""
    if subject.model.source == "osim":
        skel = from_osim(subject.model.osim_file)
        check_osim_anthropometry(skel, subject)
        total = sum(seg.mass for seg in skel.segments.values())
        if subject.mass_kg is not None and abs(subject.mass_kg - total) > MASS_MATCH_RTOL * total:
            skel = scale_mass(skel, subject.mass_kg)
    else:
        skel = anthropometric_skeleton(subject.mass_kg, subject.height_m)
    return assemble(skel, name=subject.name)


def check_osim_anthropometry(skel: Skeleton, subject) -> None:
    """An .osim model's lengths are the subject's: a height_m more than 10 % from the stature they
    imply is a mistake (another subject's file?), refused rather than silently ignored."""
    if subject.height_m is None:
        return
    h = stature_estimate(skel)
    if abs(subject.height_m - h) > HEIGHT_MATCH_RTOL * h:
        raise InputError(f"height_m {subject.height_m:g} m disagrees with the .osim model's segment lengths "
                         f"(stature ~{h:.2f} m from thigh + shank; the model is not rescaled by height): "
                         "remove height_m or fix it", subject.source_file, "height_m")


# ------------------------------------------------------------------------------------ URDF
def _f(x) -> str:
    return repr(float(x))


def _xyz(v) -> str:
    return " ".join(_f(x) for x in v)


def to_urdf(pm: PlanarModel) -> str:
    """URDF text of the model.  ``pinocchio.buildModelFromUrdf`` reads it back with the same joints,
    inertias and placements (prismatic / revolute joints, massless links for the pelvis
    translations).  Gravity is not part of URDF: use :func:`load_urdf`, or set
    ``model.gravity.linear = (0, -9.80665, 0)`` after loading."""
    m = pm.model
    lines = ['<?xml version="1.0"?>', f'<robot name="{m.name}">', '  <link name="ground"/>']
    link_of = {0: "ground"}
    for j in range(1, m.njoints):
        jname = m.names[j]
        body = next((n for n, jid in pm.joint_of.items() if jid == j and n not in COORDINATES), None)
        link = body or f"{jname}_link"
        link_of[j] = link
        inert = m.inertias[j]
        lines.append(f'  <link name="{link}">')
        if inert.mass > 0:
            c = inert.lever
            I = inert.inertia
            lines += [
                "    <inertial>",
                f'      <origin xyz="{_xyz(c)}" rpy="0 0 0"/>',
                f'      <mass value="{_f(inert.mass)}"/>',
                f'      <inertia ixx="{_f(I[0, 0])}" ixy="{_f(I[0, 1])}" ixz="{_f(I[0, 2])}" '
                f'iyy="{_f(I[1, 1])}" iyz="{_f(I[1, 2])}" izz="{_f(I[2, 2])}"/>',
                "    </inertial>",
            ]
        lines.append("  </link>")
    for j in range(1, m.njoints):
        jm = m.joints[j]
        short = jm.shortname()
        kind = "prismatic" if short.startswith("JointModelP") else "revolute"
        axis = {"X": (1, 0, 0), "Y": (0, 1, 0), "Z": (0, 0, 1)}[short[-1]]
        placement = m.jointPlacements[j]
        rpy = pin.rpy.matrixToRpy(placement.rotation)
        iq = jm.idx_q
        lines += [
            f'  <joint name="{m.names[j]}" type="{kind}">',
            f'    <parent link="{link_of[m.parents[j]]}"/>',
            f'    <child link="{link_of[j]}"/>',
            f'    <origin xyz="{_xyz(placement.translation)}" rpy="{_xyz(rpy)}"/>',
            f'    <axis xyz="{_xyz(axis)}"/>',
            f'    <limit lower="{_f(m.lowerPositionLimit[iq])}" upper="{_f(m.upperPositionLimit[iq])}" '
            f'effort="{_f(m.effortLimit[iq])}" velocity="{_f(m.velocityLimit[iq])}"/>',
            "  </joint>",
        ]
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def write_urdf(pm: PlanarModel, path: str | Path, overwrite: bool = False) -> Path:
    path = Path(path)
    if path.is_dir():
        raise InputError("is a folder, expected a file name for the URDF", path)
    if path.exists() and not overwrite:
        raise InputError("exists; refusing to overwrite (pass --force)", path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(to_urdf(pm))
        tmp.replace(path)
    except OSError as exc:  # an unwritable place (/proc, a read-only mount, a file as folder) is bad input
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise InputError(f"cannot write the URDF: {exc.strerror or exc}", path) from None
    return path


def load_urdf(path: str | Path) -> pin.Model:
    """``pinocchio.buildModelFromUrdf`` plus the y-up gravity URDF cannot store."""
    model = pin.buildModelFromUrdf(str(path))
    model.gravity = pin.Motion(np.array([0.0, -GRAVITY, 0.0, 0.0, 0.0, 0.0]))
    return model


def foot_x_function(pm: PlanarModel):
    """``foot_x(side, coordinates, time) -> (n,)``: x [m] of each sample's rear-foot (calcaneus) origin,
    by Pinocchio forward kinematics.  The data module uses it to estimate a treadmill's belt speed
    from the stance foot's drift."""
    model = pm.model
    data = model.createData()

    def foot_x(side: str, coordinates, time) -> np.ndarray:
        n = len(np.asarray(time))
        jid = pm.joint_of[f"calcn_{side}"]
        origin = pm.calcn_origin[side]
        out = np.empty(n)
        for k in range(n):
            q = pm.q_from({name: float(np.asarray(vals)[k]) for name, vals in coordinates.items()
                           if name in pm.idx_q})
            pin.forwardKinematics(model, data, q)
            out[k] = data.oMi[jid].act(origin)[0]
        return out

    return foot_x
