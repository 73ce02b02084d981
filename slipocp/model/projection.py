"""A 3-D model's IK poses seen by the planar model: each frame's 3-D pose projected on the sagittal plane
and the planar coordinates fitted to it.

Why: a 3-D IK's sagittal columns (hip flexion, knee angle, ...) are angles about the joints' own axes
with the pelvis listed and rotated, the hips adducted and rotated.  Taken alone - the non-sagittal
coordinates dropped - they put the planar feet where the 3-D feet were not (the subject01 walk through
gait2354: the trailing foot's normal GRF tracked 30 N RMS instead of 12 N), while the force plates
measured where the 3-D feet were.  The planar model's segment lengths stay those of the model's default
pose (:mod:`slipocp.model.from_osim`: one model per subject); its *angles* come from the whole 3-D pose,
the non-sagittal coordinates at their IK values.

The fit, per frame: three points of every planar segment (its origin and 10 cm along its x and y
axes) are placed by the 3-D forward kinematics (:meth:`slipocp.formats.osim.OsimDocument.poses`, every
IK coordinate at its value) and projected on the x-y plane; the planar coordinates minimise the sum
of squared distances of the planar model's same points to them (Levenberg-Marquardt with the analytic
Jacobian of Pinocchio, started at the previous frame) - a planar inverse kinematics on virtual markers,
which is what a planar lab model's IK does with real ones.  A planar model (every axis about z, nothing
dropped) needs none of this: its angles are returned as they are.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from slipocp.formats.osim import OsimDocument
from slipocp.model.from_osim import chain_bodies, planar_skeleton, reference_values
from slipocp.model.planar import assemble
from slipocp.model.skeleton import Skeleton

#: the points of each segment that are fitted, in its planar frame [m]
_LOCAL_POINTS = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]]).T


@dataclass(frozen=True)
class Projected:
    """Planar coordinates (ours -> (n,) [rad, m]) of n frames, with the fit's worst and RMS point
    distance [m] and the largest change from the sign-mapped sagittal columns [rad] per coordinate."""

    coordinates: dict[str, np.ndarray]
    worst_m: float
    rms_m: float
    change_rad: dict[str, float]


def project(doc: OsimDocument, values: Mapping[str, np.ndarray], skel: Skeleton | None = None) -> Projected:
    """The planar coordinates of the 3-D poses ``values`` (the model's coordinate names -> (n,) in SI;
    absent ones at 0, locked ones at their default)."""
    skel = skel or planar_skeleton(doc)
    pm = assemble(skel)
    model, data = pm.model, pm.model.createData()
    roots = chain_bodies(doc)
    ref = reference_values(doc, roots)
    poses0 = doc.poses(ref)
    segs = list(roots)
    body_points = []  # each segment's points in its root body's frame (the body moves them in 3-D)
    for s, b in roots.items():
        r0, p0 = poses0[b]
        origin = r0 @ doc.joint_of(b).child_frame[1] + p0
        body_points.append(r0.T @ (origin[:, None] + _LOCAL_POINTS - p0[:, None]))
    jids = [pm.joint_of[s] for s in segs]
    n = len(next(iter(values.values())))
    names = [c for c in values if c in doc.coordinates]

    def planar_points(q):
        pin.forwardKinematics(model, data, q)
        return np.concatenate([(data.oMi[j].rotation @ _LOCAL_POINTS + data.oMi[j].translation[:, None])[:2].T.ravel()
                               for j in jids])

    def jacobian(q):
        """d(points' x, y)/dq: each point moves with v + w x r (r from the joint origin, world axes)."""
        pin.computeJointJacobians(model, data, q)
        rows = []
        for j in jids:
            jac = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            wx, wy, wz = jac[3], jac[4], jac[5]
            for rx, ry, rz in (data.oMi[j].rotation @ _LOCAL_POINTS).T:
                rows.append(jac[0] + wy * rz - wz * ry)
                rows.append(jac[1] + wz * rx - wx * rz)
        return np.array(rows)

    out = np.zeros((model.nq, n))
    worst, sq = 0.0, 0.0
    q = pm.q_from({ours: skel.signs.get(ours, 1.0) * float(values[c][0])
                   for ours, (_, c) in skel.osim_coordinates.items() if c in values})
    for k in range(n):
        poses = doc.poses({c: float(values[c][k]) for c in names})
        target = np.concatenate([(poses[b][0] @ pts + poses[b][1][:, None])[:2].T.ravel()
                                 for b, pts in zip(roots.values(), body_points)])
        fit = least_squares(lambda x: planar_points(x) - target, q, jac=jacobian, method="lm", xtol=1e-12, ftol=1e-12)
        q = fit.x
        out[:, k] = q
        d = np.linalg.norm(fit.fun.reshape(-1, 2), axis=1)
        worst, sq = max(worst, float(d.max())), sq + float(np.sum(d ** 2))
    coords = {c: out[pm.idx_q[c]] for c in pm.coordinate_names}
    change = {ours: float(np.max(np.abs(coords[ours] - skel.signs.get(ours, 1.0) * np.asarray(values[c], float))))
              for ours, (_, c) in skel.osim_coordinates.items() if c in values}
    return Projected(coords, worst, float(np.sqrt(sq / max(n * len(jids) * _LOCAL_POINTS.shape[1], 1))), change)
