"""URDF export of the built model, and its loader.

URDF has no gravity element: :func:`load_urdf` (``pinocchio.buildModelFromUrdf`` + y-up gravity)
restores it; a plain ``buildModelFromUrdf`` needs ``model.gravity.linear = (0, -9.80665, 0)``.
"""
from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
import pinocchio as pin

from slipocp.conventions import COORDINATES, GRAVITY
from slipocp.errors import InputError
from slipocp.model.planar import PlanarModel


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
