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
* ``osim``: bodies (mass, COM, inertia) and joint locations read from an OpenSim model file by
  :func:`slipocp.model.from_osim.from_osim` (its simplifications are stated there), the masses
  scaled to ``mass_kg`` when given.

This module only builds: the skeleton description and the generic anthropometry live in
:mod:`slipocp.model.skeleton`, the ``.osim`` reader in :mod:`slipocp.model.from_osim`, the URDF writer
and loader in :mod:`slipocp.model.urdf`.

The model is planar: every joint axis is z (or x/y translations), so z offsets (hip width) only
show in the URDF and have no effect on the sagittal dynamics.

Gravity is ``(0, -conventions.GRAVITY, 0)`` (y up).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
import pinocchio as pin

from slipocp.conventions import COORDINATES, GRAVITY, MODEL_SIDES
from slipocp.errors import InputError
from slipocp.model.from_osim import from_osim
from slipocp.model.skeleton import (
    Segment,
    Skeleton,
    anthropometric_skeleton,
    scale_mass,
    stature_estimate,
)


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


_DEFAULT_LIMITS_DEG = {
    "pelvis_tilt": (-90, 90), "lumbar_extension": (-90, 90), "hip_flexion": (-40, 120),
    "knee_angle": (-120, 10), "ankle_angle": (-40, 30), "mtp_angle": (-30, 60),
}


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
    limits = solver_limits(skel)
    for i, coord in enumerate(model.names[1:]):
        if coord == "pelvis_tx":
            lower[i], upper[i] = -50.0, 50.0
        elif coord == "pelvis_ty":
            lower[i], upper[i] = -1.0, 3.0
        else:
            lower[i], upper[i] = limits[coord]
    model.lowerPositionLimit = lower
    model.upperPositionLimit = upper
    model.velocityLimit = np.full(model.nv, 100.0)
    model.effortLimit = np.full(model.nv, 1e4)

    idx_q = {model.names[j]: model.joints[j].idx_q for j in range(1, model.njoints)}
    mtp = {s: np.asarray(skel.joints[f"mtp_angle_{s}"][2], float) for s in MODEL_SIDES}
    return PlanarModel(model, skel, joint_of, idx_q, dict(skel.calcn_origin), mtp)


def coordinate_limits(skel: Skeleton) -> dict[str, tuple[float, float]]:
    """Every rotation coordinate's range [rad]: the model file's (mapped to our signs) where it has one,
    else the defaults of the generic gait model (knee -120..+10 deg, ...)."""
    out = {}
    for coord in COORDINATES:
        if coord in ("pelvis_tx", "pelvis_ty"):
            continue
        if coord in skel.limits:
            out[coord] = tuple(float(v) for v in skel.limits[coord])
        else:
            base = coord.rsplit("_", 1)[0] if coord.endswith(("_l", "_r")) else coord
            lo, hi = _DEFAULT_LIMITS_DEG.get(base, (-180, 180))
            out[coord] = (math.radians(lo), math.radians(hi))
    return out


def solver_limits(skel: Skeleton) -> dict[str, tuple[float, float]]:
    """The model's position limits (the solver's bounds on q): the model file's ranges widened to take in
    the generic gait model's (knee -120..+10 deg, hip -40..120, ...).  Why: a model that clamps tighter -
    Rajagopal's knee stops at 0 deg - would make the few degrees of extension another IK gives, or a slip
    needs, infeasible (the subject01 walk on a Rajagopal model failed its final mesh against the 0 deg
    bound); hyperextension is resisted by the passive knee stop, not by a bound."""
    out = {}
    for coord, (lo, hi) in coordinate_limits(skel).items():
        base = coord.rsplit("_", 1)[0] if coord.endswith(("_l", "_r")) else coord
        dlo, dhi = _DEFAULT_LIMITS_DEG.get(base, (-180, 180))
        out[coord] = (min(lo, math.radians(dlo)), max(hi, math.radians(dhi)))
    return out


def skeleton_of(subject) -> Skeleton:
    """The subject's skeleton from its ``model.source`` (anthropometric or osim), masses scaled to
    ``mass_kg`` for an .osim model whose total mass differs."""
    if subject.model.source == "osim":
        skel = from_osim(subject.model.osim_file)
        check_osim_anthropometry(skel, subject)
        total = sum(seg.mass for seg in skel.segments.values())
        if subject.mass_kg is not None and abs(subject.mass_kg - total) > MASS_MATCH_RTOL * total:
            skel = scale_mass(skel, subject.mass_kg)
        return skel
    return anthropometric_skeleton(subject.mass_kg, subject.height_m)


def build_model(subject) -> PlanarModel:
    """The subject's model from its ``model.source`` (anthropometric or osim)."""
    return assemble(skeleton_of(subject), name=subject.name)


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
