"""Source-independent description of the planar skeleton (segments, joints, the foot's landmarks)
and the generic gait2392 anthropometry scaled to a subject.

:func:`slipocp.model.planar.assemble` turns a :class:`Skeleton` into the ``pinocchio.Model``; a skeleton
comes from :func:`anthropometric_skeleton` (the Anderson & Pandy (1999) segments the paper used, §2)
or from an OpenSim model file (:func:`slipocp.model.from_osim.from_osim`).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from slipocp.conventions import MODEL_SIDES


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
    #: our coordinate -> +1 or -1: our angle = sign x the model's coordinate (from its joint axis)
    signs: dict[str, float] = field(default_factory=dict)
    #: the model's coordinates the planar model does not have -> why (held at 0, locked, coupled, lumped)
    dropped: dict[str, str] = field(default_factory=dict)
    #: what else the reduction did (frozen knee translations, lumped bodies), one sentence each
    notes: tuple[str, ...] = ()
    #: planar segment -> the further OpenSim bodies lumped into it
    lumped: dict[str, tuple[str, ...]] = field(default_factory=dict)
    #: our rotation coordinate -> angle [deg] between the model's joint axis and z (0 for a planar model)
    axis_tilt_deg: dict[str, float] = field(default_factory=dict)

    @property
    def sagittal_only(self) -> bool:
        """True when the model moves in the sagittal plane only: nothing non-sagittal held at 0 and every
        mapped axis about z - its IK angles are the planar angles as they are."""
        held = any(why.startswith("not sagittal") for why in self.dropped.values())
        return not held and all(t < 1e-6 for t in self.axis_tilt_deg.values())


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
GENERIC_JOINTS = {
    # location in the parent frame (right side; z mirrored for the left)
    "hip": (-0.0707, -0.0661, 0.0835),
    "knee": (-0.0045, -0.3958, 0.0),     # translation splines of gait2392 evaluated at 0 deg
    "ankle": (0.0, -0.43, 0.0),
    "subtalar": (-0.04877, -0.04195, 0.00792),
    "mtp": (0.1788, -0.002, 0.00108),
    "back": (-0.1007, 0.0815, 0.0),
}
def _mirror(v, side: str) -> np.ndarray:
    v = np.array(v, dtype=float)
    if side == "l":
        v[2] = -v[2]
    return v


def merge_segments(a: Segment, b: Segment, b_origin: np.ndarray) -> Segment:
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
    joints = {"lumbar_extension": ("pelvis", "torso", np.array(GENERIC_JOINTS["back"]) * ls)}
    calcn_origin = {}
    for s in MODEL_SIDES:
        subtalar = _mirror(GENERIC_JOINTS["subtalar"], s) * ls
        segments[f"femur_{s}"] = seg("femur", s)
        segments[f"tibia_{s}"] = seg("tibia", s)
        segments[f"calcn_{s}"] = merge_segments(seg("talus", s), seg("calcn", s), subtalar)
        segments[f"toes_{s}"] = seg("toes", s)
        calcn_origin[s] = subtalar
        joints[f"hip_flexion_{s}"] = ("pelvis", f"femur_{s}", _mirror(GENERIC_JOINTS["hip"], s) * ls)
        joints[f"knee_angle_{s}"] = (f"femur_{s}", f"tibia_{s}", _mirror(GENERIC_JOINTS["knee"], s) * ls)
        joints[f"ankle_angle_{s}"] = (f"tibia_{s}", f"calcn_{s}", _mirror(GENERIC_JOINTS["ankle"], s) * ls)
        joints[f"mtp_angle_{s}"] = (f"calcn_{s}", f"toes_{s}",
                                    subtalar + _mirror(GENERIC_JOINTS["mtp"], s) * ls)
    return Skeleton(segments, joints, calcn_origin, ls, source=f"anthropometric (gait2392 generic scaled to "
                    f"{mass_kg:g} kg, {height_m:g} m)")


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
    generic = np.linalg.norm(GENERIC_JOINTS["knee"][:2]) + np.linalg.norm(GENERIC_JOINTS["ankle"][:2])
    return GENERIC_HEIGHT_M * leg(skel.joints) / float(generic)
