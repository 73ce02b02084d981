"""An OpenSim 4 model - planar (gait10dof18musc) or 3-D (gait2354/2392, Rajagopal 2016 and their
descendants) - reduced to the planar :class:`slipocp.model.skeleton.Skeleton` (OpenSim is not needed).

What the model must have: a sagittal chain pelvis - (lumbar) torso - hips - knees - ankles (- toes),
named as OpenSim's gait models name their bodies (``pelvis``, ``torso``, ``femur_r``, ``tibia_r``,
``talus_r`` (optional), ``calcn_r``, ``toes_r``; left likewise).  Everything else is read from the
model's own definition, read neutrally by :func:`slipocp.formats.osim.read_osim`:

* **The reference pose** is the model's default pose with every coordinate of the chain's joints at 0
  (a locked one at its default): the planar model's zero.  Non-sagittal coordinates (pelvis list and
  rotation, hip adduction/rotation, subtalar, lumbar bending/rotation, ...) are *held at zero*, not at
  their IK values: the planar model is one model for every trial of the subject, as a planar lab model
  is, and the 3-D IK's sagittal angles are defined about the joint axes at that neutral (the dropped
  angles' cosine error on a segment length is < 0.75 % for < 7 deg; ``inspect`` prints each dropped
  coordinate's IK range so a user sees what was held).  They are listed in :attr:`Skeleton.dropped`.
* **Segment frames**: each planar segment's origin is its joint centre (the joint's child-frame origin)
  in the reference pose, its axes those of ground (x anterior, y up, z lateral); joint locations are the
  differences of those 3-D centres (the sagittal lengths are their x-y projections; z is kept for the
  URDF).  Rotated joint frames (Rajagopal's ``walker_knee``) are therefore just frames.
* **Lumped bodies**: every body that is not a chain body rides with its nearest chain ancestor, rigidly
  in the reference pose (arms with their default coordinates into the torso, the patella into the femur,
  the calcaneus into the talus as the rear-foot): mass summed, COM combined, inertia rotated into the
  segment frame and moved by the parallel-axis theorem (:func:`combine`).
* **Which coordinate is ours, and its sign**: for each chain joint, the unlocked coordinate whose
  rotation (angular velocity per unit coordinate, in ground, at the reference pose) is most nearly about
  z is the planar joint's angle, and ``sign`` = the sign of that z component: our angle = sign x the
  model's (Rajagopal's knee turns about ~-z, so flexion-positive ``knee_angle_r`` maps with sign -1 onto
  our flexion-negative one).  Pelvis translations likewise by the direction of motion (x, y).  An axis
  more than 45 deg from z is not sagittal (a subtalar axis is ~83 deg): a chain joint without one is
  refused.  Ranges are mapped with the sign; a knee whose mapped range reaches > 20 deg of
  hyperextension contradicts its axis and is refused.
* **Coupled translations** (the gait models' knee, a ``walker_knee``): the tibia's translation splines
  are evaluated at 0 deg and frozen; how far the frozen knee centre is from the moving one over the
  0-30 deg of flexion of early stance is in :attr:`Skeleton.notes`.  Coupled rotations of a knee
  (Rajagopal's) are non-sagittal and dropped with it; a coordinate coupled by a constraint
  (``knee_angle_r_beta`` of the patella) is dropped with its lumped body.
* A welded or locked MTP joint becomes the revolute ``mtp_angle`` joint at its location (the planar
  model's toes have a passive spring); the IK then has no (or a constant) MTP column.
"""
from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Optional

import numpy as np

from slipocp.conventions import MODEL_SIDES
from slipocp.errors import InputError
from slipocp.formats.osim import OsimDocument, OsimJoint, Transform, read_osim
from slipocp.model.skeleton import GENERIC_JOINTS, Segment, Skeleton

#: an axis counts as sagittal when it is within this angle of z [deg] (the oblique MTP axis of
#: gait2392/Rajagopal is ~36 deg off, the ankle's ~12 deg, the subtalar's ~83 deg)
SAGITTAL_MAX_TILT_DEG = 45.0
#: a knee whose range, mapped to our flexion-negative sign, reaches beyond this extension [rad]
#: contradicts its own axis
KNEE_MAX_EXTENSION_RANGE = math.radians(20.0)
#: early-stance knee flexion over which the frozen knee centre is compared with the moving one [rad]
KNEE_NOTE_RANGE = math.radians(30.0)


def from_osim(path: str | Path) -> Skeleton:
    """Read an OpenSim 4 model file into the planar skeleton (module docstring: what is kept, held,
    lumped and frozen, and why).  Parsed once per file version (path, size, modification time): the
    data pipeline asks for names, signs and ranges separately."""
    path = Path(path)
    try:
        st = path.stat()
        key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    except OSError:
        return planar_skeleton(read_osim(path))  # read_osim names the missing file
    return _cached(key)


@functools.lru_cache(maxsize=8)
def _cached(key: tuple) -> Skeleton:
    return planar_skeleton(osim_document(key[0]))


def osim_document(path: str | Path) -> OsimDocument:
    """:func:`slipocp.formats.osim.read_osim`, parsed once per file version (path, size, mtime)."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError:
        return read_osim(path)
    return _document((str(path.resolve()), st.st_size, st.st_mtime_ns))


@functools.lru_cache(maxsize=8)
def _document(key: tuple) -> OsimDocument:
    return read_osim(key[0])


def planar_skeleton(doc: OsimDocument) -> Skeleton:
    """The planar skeleton of a parsed model: chain, reference pose, segment frames and inertias,
    joint locations, our coordinates with their signs, ranges and axis tilts, and what was dropped."""
    roots = chain_bodies(doc)
    segment_of = _segment_of_body(doc, roots)
    chain_joints = {s: doc.joint_of(b) for s, b in roots.items()}
    ref = reference_values(doc, roots)
    poses = doc.poses(ref)
    origin = {s: _child_frame_in_ground(poses[j.child], j) for s, j in chain_joints.items()}

    segments = {s: combine([_in_segment(doc.bodies[b], poses[b], origin[s])
                            for b in doc.bodies if segment_of.get(b) == s]) for s in roots}
    joints, calcn_origin = {}, {}
    parent_seg = {"torso": "pelvis"}
    for s in MODEL_SIDES:
        parent_seg.update({f"femur_{s}": "pelvis", f"tibia_{s}": f"femur_{s}", f"calcn_{s}": f"tibia_{s}",
                           f"toes_{s}": f"calcn_{s}"})
    for seg, ours in _COORDINATE_OF_SEGMENT.items():
        joints[ours] = (parent_seg[seg], seg, origin[seg] - origin[parent_seg[seg]])
    for s in MODEL_SIDES:
        calcn_origin[s] = poses[f"calcn_{s}"][1] - origin[f"calcn_{s}"]

    mapping, signs, limits, notes, tilts = {}, {}, {}, [], {}
    for seg, j in chain_joints.items():
        for ours, (coord, sign, tilt) in _our_coordinates(doc, j, seg, poses, ref).items():
            mapping[ours], signs[ours] = (j.name, coord), sign
            if tilt is not None:
                tilts[ours] = tilt
            lo, hi = doc.coordinates[coord].range
            if math.isfinite(lo) and math.isfinite(hi):
                limits[ours] = tuple(sorted((sign * lo, sign * hi)))
    for ours, (jname, coord) in mapping.items():
        if ours.startswith("knee_angle") and ours in limits and limits[ours][1] > KNEE_MAX_EXTENSION_RANGE:
            lo, hi = doc.coordinates[coord].range
            raise InputError(f"joint {jname}: coordinate {coord}'s range {math.degrees(lo):.0f}..{math.degrees(hi):.0f} deg "
                             f"reaches {math.degrees(limits[ours][1]):.0f} deg of knee extension with the sign its axis gives "
                             f"({signs[ours]:+.0f}): the model's knee range contradicts its joint axis", doc.path)
    dropped = _dropped(doc, roots, segment_of, chain_joints, {c for _, c in mapping.values()}, ref)
    notes += _knee_notes(doc, chain_joints, mapping, signs, ref)
    lumped = {s: tuple(b for b in doc.bodies if segment_of.get(b) == s and b != roots[s]) for s in roots}
    notes += [f"{s}: {roots[s]} + {' + '.join(bs)} lumped in the reference pose" for s, bs in lumped.items() if bs]
    outside = [b for b in doc.bodies if b not in segment_of]
    if outside:
        notes.append(f"left out (not jointed below the pelvis): {', '.join(outside)} "
                     f"({sum(doc.bodies[b].mass for b in outside):.2f} kg)")

    mtp = joints["mtp_angle_r"][2] - calcn_origin["r"]
    generic_mtp = np.linalg.norm(np.array(GENERIC_JOINTS["mtp"])[:2])
    foot_scale = float(np.linalg.norm(mtp[:2]) / generic_mtp)
    return Skeleton(segments, joints, calcn_origin, foot_scale, limits, source=f"osim ({doc.path.name})",
                    osim_coordinates=mapping, signs=signs, dropped=dropped, notes=tuple(notes), lumped=lumped,
                    axis_tilt_deg=tilts)


# ------------------------------------------------------------------------------------------ the chain
#: our coordinate moved by the joint whose child is each planar segment's root body
_COORDINATE_OF_SEGMENT = {"torso": "lumbar_extension"}
for _s in MODEL_SIDES:
    _COORDINATE_OF_SEGMENT.update({f"femur_{_s}": f"hip_flexion_{_s}", f"tibia_{_s}": f"knee_angle_{_s}",
                                   f"calcn_{_s}": f"ankle_angle_{_s}", f"toes_{_s}": f"mtp_angle_{_s}"})


def chain_bodies(doc: OsimDocument) -> dict[str, str]:
    """Planar segment -> the OpenSim body it starts at (the rear-foot starts at the talus if there is one)."""
    on_ground = [j for j in doc.joints.values() if j.parent == doc.ground]
    pelvis = next((j.child for j in on_ground if j.child == "pelvis"), None)
    if pelvis is None:
        raise InputError("not a gait model: no body 'pelvis' jointed to ground (bodies jointed to ground: "
                         f"{', '.join(j.child for j in on_ground) or 'none'})", doc.path)
    roots = {"pelvis": pelvis, "torso": _child(doc, pelvis, "torso")}
    for s in MODEL_SIDES:
        femur = _child(doc, pelvis, f"femur_{s}")
        tibia = _child(doc, femur, f"tibia_{s}")
        below = doc.children(tibia)
        if f"talus_{s}" in below:
            rear, calcn = f"talus_{s}", _child(doc, f"talus_{s}", f"calcn_{s}")
        else:
            rear = calcn = _child(doc, tibia, f"calcn_{s}")
        roots.update({f"femur_{s}": femur, f"tibia_{s}": tibia, f"calcn_{s}": rear,
                      f"toes_{s}": _child(doc, calcn, f"toes_{s}")})
    return roots


def _child(doc: OsimDocument, parent: str, name: str) -> str:
    kids = doc.children(parent)
    if name not in kids:
        raise InputError(f"not a pelvis-(lumbar)-hip-knee-ankle(-toes) model: no body {name} jointed to {parent} "
                         f"(its children: {', '.join(kids) or 'none'})", doc.path)
    return name


def _segment_of_body(doc: OsimDocument, roots: dict[str, str]) -> dict[str, str]:
    """OpenSim body -> the planar segment it rides with: itself if a root, else its nearest root ancestor."""
    seg_of_root = {b: s for s, b in roots.items()}
    out = {}
    for b in doc.bodies:
        for a in [b] + doc.ancestors(b):
            if a in seg_of_root:
                out[b] = seg_of_root[a]
                break
    return out


def reference_values(doc: OsimDocument, roots: dict) -> dict[str, float]:
    """Coordinates of the reference pose: every unlocked coordinate of a joint inside the chain (both
    bodies on the chain: pelvis, hips, knees, ankles, subtalar, mtp, lumbar) at 0, the rest (arms, a
    head) at the model's default; locked ones at their default; coupled ones from their constraint."""
    values = {}
    root_bodies = set(roots.values())
    for name, c in doc.coordinates.items():
        j = doc.joints[c.joint]
        if (j.child in root_bodies or _is_foot_joint(j, roots)) and not c.locked:
            values[name] = 0.0
    return doc.reference_values(values)


def _is_foot_joint(j: OsimJoint, roots: dict) -> bool:
    """The subtalar joint: between the talus and the calcaneus, both in the rear-foot."""
    return any(j.parent == roots.get(f"calcn_{s}") and j.child == f"calcn_{s}" for s in MODEL_SIDES)


def _child_frame_in_ground(pose: Transform, joint: OsimJoint) -> np.ndarray:
    """The joint centre: the child offset frame's origin in ground."""
    r, p = pose
    return r @ joint.child_frame[1] + p


def _dropped(doc: OsimDocument, roots: dict, segment_of: dict, chain_joints: dict, used: set, ref: dict) -> dict:
    """The model's coordinates the planar model has not -> why: coupled by a constraint, locked, not
    sagittal (a chain joint's other axes, the subtalar joint: held at 0), or moving a lumped body."""
    coupled = {cp.dependent: cp for cp in doc.couplers}
    chain = {j.name for j in chain_joints.values()}
    out = {}
    for name, c in doc.coordinates.items():
        if name in used:
            continue
        joint = doc.joints[c.joint]
        if name in coupled:
            out[name] = f"coupled to {' '.join(coupled[name].independent)} by {coupled[name].name}"
        elif c.locked:
            out[name] = f"locked at {c.default:g} in the model"
        elif joint.name in chain or _is_foot_joint(joint, roots):
            out[name] = "not sagittal: held at 0"
        else:
            out[name] = f"moves {joint.child}, lumped into {segment_of.get(joint.child)} at {ref.get(name, 0.0):g}"
    return out


# ------------------------------------------------------------------------------------------ inertia
def _in_segment(body, pose: Transform, origin: np.ndarray) -> Segment:
    """A body's mass, COM and inertia in a segment frame with ground's axes at ``origin``."""
    r, p = pose
    return Segment(body.mass, r @ body.com + p - origin, r @ body.inertia @ r.T)


def combine(parts: list[Segment]) -> Segment:
    """Rigid bodies in one frame as one: total mass, mass-weighted COM, inertia about the combined COM
    by the parallel-axis theorem, I = sum(I_i + m_i (|d_i|^2 E - d_i d_i^T))."""
    m = sum(p.mass for p in parts)
    if m <= 0:
        c = np.zeros(3)
    else:
        c = sum(p.mass * np.asarray(p.com, float) for p in parts) / m
    inertia = np.zeros((3, 3))
    for p in parts:
        d = np.asarray(p.com, float) - c
        inertia = inertia + np.asarray(p.inertia, float) + p.mass * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    return Segment(float(m), c, inertia)


# ------------------------------------------------------------------------------------------ coordinates
def _velocity_of(doc: OsimDocument, j: OsimJoint, coord: str, ref: dict, r_gf: np.ndarray,
                 h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """(angular velocity, velocity of the child frame's origin) in ground per unit of ``coord`` at the
    reference pose, by central differences of the joint transform X_FM."""
    up, down = dict(ref), dict(ref)
    up[coord] = ref[coord] + h
    down[coord] = ref[coord] - h
    (r1, t1), (r0, t0) = doc.joint_transform(j, up), doc.joint_transform(j, down)
    r = doc.joint_transform(j, ref)[0]
    w = (r1 - r0) / (2 * h) @ r.T
    omega = np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]]) / 2
    return r_gf @ omega, r_gf @ ((t1 - t0) / (2 * h))


def _our_coordinates(doc: OsimDocument, j: OsimJoint, seg: str, poses: dict, ref: dict) -> dict[str, tuple]:
    """Our coordinate(s) of a chain joint -> (the model's coordinate, sign, tilt of its axis from z [deg]
    or None for a translation): the rotation most nearly about z (and for the pelvis the translations
    most nearly along x and y), sign from the direction."""
    rp, pp = poses[j.parent]
    r_gf = rp @ j.parent_frame[0]
    free = [c for c in j.coordinates if not doc.coordinates[c].locked]
    motion = {c: _velocity_of(doc, j, c, ref, r_gf) for c in free}
    targets = [(_COORDINATE_OF_SEGMENT.get(seg), 0, 2)] if seg != "pelvis" else \
        [("pelvis_tilt", 0, 2), ("pelvis_tx", 1, 0), ("pelvis_ty", 1, 1)]
    out = {}
    for ours, kind, axis in targets:
        best, score = None, 0.0
        for c, vel in motion.items():
            v = vel[kind]
            n = float(np.linalg.norm(v))
            if n < 1e-9 or (kind == 0 and float(np.linalg.norm(vel[1])) > 10 * n):
                continue
            if abs(v[axis]) / n >= math.cos(math.radians(SAGITTAL_MAX_TILT_DEG)) and abs(v[axis]) > score:
                best, score = c, abs(v[axis])
                sign = 1.0 if v[axis] > 0 else -1.0
                tilt = math.degrees(math.acos(min(abs(v[axis]) / n, 1.0))) if kind == 0 else None
        if best is None:
            if ours.startswith("mtp_angle"):
                continue  # a welded or locked MTP: the planar toes joint still exists (module docstring)
            what = "rotation about z" if kind == 0 else f"translation along {'xyz'[axis]}"
            raise InputError(f"joint {j.name}: no unlocked coordinate gives a sagittal {what} for {ours} "
                             f"(coordinates: {', '.join(j.coordinates) or 'none'}; an axis must be within "
                             f"{SAGITTAL_MAX_TILT_DEG:g} deg of z)", doc.path)
        out[ours] = (best, sign, tilt)
    return out


def _knee_notes(doc: OsimDocument, chain_joints: dict, mapping: dict, signs: dict, ref: dict) -> list[str]:
    """How far the frozen knee centre is from the model's moving one over 0-30 deg of flexion."""
    notes = []
    for s in MODEL_SIDES:
        ours = f"knee_angle_{s}"
        if ours not in mapping:
            continue
        j = chain_joints[f"tibia_{s}"]
        coord = mapping[ours][1]
        if not any(ax.kind == "translation" and coord in ax.coordinates for ax in j.axes):
            continue
        flex = np.linspace(0.0, KNEE_NOTE_RANGE, 7)
        sign = -signs[ours]  # our flexion is negative: the model's is -sign x ours
        t0 = doc.joint_transform(j, ref)[1]
        drift = max(float(np.linalg.norm(doc.joint_transform(j, {**ref, coord: sign * f})[1] - t0)) for f in flex)
        notes.append(f"{j.name}: coupled translations frozen at {coord} = 0 (the model's knee centre moves "
                     f"{drift * 1000:.1f} mm over 0-{math.degrees(KNEE_NOTE_RANGE):.0f} deg of flexion)")
    return notes


def sign_of(skel: Skeleton, ours: str) -> float:
    """Our coordinate = sign x the model's (1 without a model file or for an unmapped coordinate)."""
    return float(skel.signs.get(ours, 1.0))


def dropped_text(skel: Skeleton) -> Optional[str]:
    """``'pelvis_list (not sagittal: held at 0), ...'`` or None."""
    if not skel.dropped:
        return None
    return ", ".join(f"{c} ({why})" for c, why in skel.dropped.items())
