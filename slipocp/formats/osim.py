"""The ``.osim`` XML at the edge of the program: the pieces of an OpenSim 4 model file that the model
builders read (:mod:`slipocp.model.from_osim`, the planar skeleton) and the checks compare against
(:mod:`slipocp.checks.opensim`) - numbers with their sizes checked, frame orientations, OpenSim's
function types (Constant, LinearFunction, SimmSpline, NaturalCubicSpline, GCVSpline,
MultiplierFunction) evaluated, a joint's parent/child offset frames.  OpenSim is not needed; errors
are one-line :class:`slipocp.errors.InputError` naming the file and the element.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Optional

import numpy as np
from scipy.interpolate import CubicSpline

from slipocp.errors import InputError


def floats(text: Optional[str], n: int, where: str, path: Path) -> np.ndarray:
    try:
        vals = np.array([float(t) for t in (text or "").split()])
    except ValueError:
        raise InputError(f"{where}: expected {n} numbers, got {text!r}", path) from None
    if vals.size != n:
        raise InputError(f"{where}: expected {n} numbers, got {text!r}", path)
    return vals


def body_fixed_xyz(angles: np.ndarray) -> np.ndarray:
    """OpenSim's frame orientation: body-fixed X-Y-Z rotation sequence."""
    a, b, c = angles
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    return rx @ ry @ rz


def natural_spline_at(xs: np.ndarray, ys: np.ndarray, x: float) -> float:

    return float(CubicSpline(xs, ys, bc_type="natural")(x))


def function_value(fn: Optional[ET.Element], x: float, where: str, path: Path) -> float:
    """Value of an OpenSim function element (Constant, LinearFunction, SimmSpline, NaturalCubicSpline,
    MultiplierFunction) at x."""
    if fn is None:
        return 0.0
    tag = fn.tag
    if tag in ("function", "TransformAxis"):
        kids = list(fn)
        return function_value(kids[0] if kids else None, x, where, path)
    if tag == "Constant":
        return float(fn.findtext("value", "0"))
    if tag == "LinearFunction":
        slope, icpt = floats(fn.findtext("coefficients"), 2, where, path)
        return slope * x + icpt
    if tag in ("SimmSpline", "NaturalCubicSpline", "GCVSpline"):
        xs = np.array(fn.findtext("x").split(), float)
        ys = np.array(fn.findtext("y").split(), float)
        return natural_spline_at(xs, ys, x)
    if tag == "MultiplierFunction":
        inner = fn.find("function")
        scale = float(fn.findtext("scale", "1"))
        return scale * function_value(list(inner)[0] if inner is not None else None, x, where, path)
    raise InputError(f"{where}: unsupported OpenSim function type {tag!r}", path)


def frames_of(joint: ET.Element):
    frames = {f.get("name"): f for f in joint.iter("PhysicalOffsetFrame")}
    parent = frames.get(joint.findtext("socket_parent_frame"))
    child = frames.get(joint.findtext("socket_child_frame"))
    return parent, child


def offset_frame(frame: Optional[ET.Element], where: str, path: Path) -> tuple[str, np.ndarray, np.ndarray]:
    if frame is None:
        raise InputError(f"{where}: joint frames not found (only OpenSim 4 models are supported)", path)
    body = (frame.findtext("socket_parent") or "").split("/")[-1]
    t = floats(frame.findtext("translation"), 3, where + " translation", path)
    r = body_fixed_xyz(floats(frame.findtext("orientation"), 3, where + " orientation", path))
    return body, t, r
