"""The muscles of an OpenSim 4 ``.osim`` file and the joint kinematics their paths need, read as XML
(OpenSim is not needed): each muscle's parameters and path points (fixed, conditional, moving), each
joint's parent/child offset frames and spatial transform, and OpenSim's one-variable functions with
their exact coefficients (SimmSpline as OpenSim computes it, below), so that :mod:`slipocp.muscles`
can rebuild the paths as CasADi expressions.  Model-agnostic parsing: what the muscles *mean* for the
planar model is decided in :mod:`slipocp.muscles`.

OpenSim's ``SimmSpline`` is not a natural cubic spline: its coefficients come from the spline routine
of Forsythe, Malcolm & Moler (1977, *Computer Methods for Mathematical Computations*, §4.4, SPLINE),
whose end conditions match the third derivative at each end to that of the cubic through the first
(last) four knots; outside its knots it extrapolates linearly with the end slopes.  :func:`simm_spline`
transcribes that routine (OpenSim ``SimmSpline::calcCoefficients`` / ``calcValue``); the test
``tests/test_muscles.py`` checks it against OpenSim's own SimmSpline in a child process.

Not supported (one-line :class:`slipocp.errors.InputError`): wrap objects, path points whose parent is
not a body, GCV splines and other function types; rotated joint axes are allowed but must be unit
vectors.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
from scipy.interpolate import CubicSpline

from slipocp.errors import InputError
from slipocp.formats.osim import floats, frames_of, offset_frame

#: OpenSim's TINY_NUMBER guard on knot spacing in SimmSpline::calcCoefficients
_TINY = 1.0e-5


# ----------------------------------------------------------------------------------------- functions
@dataclass(frozen=True)
class OsimFunction:
    """An OpenSim function of one variable: ``constant`` (value), ``linear`` (slope, intercept) or
    ``cubic`` (piecewise cubic y_k + b_k dx + c_k dx^2 + d_k dx^3 on knots x, linear extrapolation
    with the end slopes b_0, b_{n-1}), times ``scale`` (MultiplierFunction)."""

    kind: str
    scale: float = 1.0
    value_: float = 0.0
    slope: float = 0.0
    intercept: float = 0.0
    x: tuple = ()
    y: tuple = ()
    b: tuple = ()
    c: tuple = ()
    d: tuple = ()

    def __call__(self, q) -> np.ndarray:
        """Value at q (scalar or array), numerically."""
        q = np.asarray(q, float)
        if self.kind == "constant":
            return self.scale * np.full_like(q, self.value_)
        if self.kind == "linear":
            return self.scale * (self.slope * q + self.intercept)
        x, y, b, c, d = (np.asarray(a, float) for a in (self.x, self.y, self.b, self.c, self.d))
        k = np.clip(np.searchsorted(x, q, side="right") - 1, 0, len(x) - 2)
        dx = q - x[k]
        inside = y[k] + dx * (b[k] + dx * (c[k] + dx * d[k]))
        out = np.where(q < x[0], y[0] + (q - x[0]) * b[0], np.where(q > x[-1], y[-1] + (q - x[-1]) * b[-1], inside))
        return self.scale * out


def simm_spline(xs, ys) -> OsimFunction:
    """OpenSim's SimmSpline through (xs, ys): Forsythe, Malcolm & Moler's SPLINE coefficients (see the
    module docstring), transcribed from OpenSim ``SimmSpline::calcCoefficients``."""
    x = np.asarray(xs, float)
    y = np.asarray(ys, float)
    n = len(x)
    if n < 2 or len(y) != n:
        raise ValueError("a spline needs at least 2 knots and as many values")
    b, c, d = np.zeros(n), np.zeros(n), np.zeros(n)
    if n == 2:
        t = max(_TINY, x[1] - x[0])
        b[:] = (y[1] - y[0]) / t
        return OsimFunction("cubic", x=tuple(x), y=tuple(y), b=tuple(b), c=tuple(c), d=tuple(d))
    nm1, nm2 = n - 1, n - 2
    d[0] = max(_TINY, x[1] - x[0])
    c[1] = (y[1] - y[0]) / d[0]
    for i in range(1, nm1):
        d[i] = max(_TINY, x[i + 1] - x[i])
        b[i] = 2.0 * (d[i - 1] + d[i])
        c[i + 1] = (y[i + 1] - y[i]) / d[i]
        c[i] = c[i + 1] - c[i]
    b[0] = -d[0]
    b[nm1] = -d[nm2]
    c[0] = c[nm1] = 0.0
    if n > 3:
        d31 = max(_TINY, x[3] - x[1])
        d20 = max(_TINY, x[2] - x[0])
        d1 = max(_TINY, x[nm1] - x[n - 3])
        d2 = max(_TINY, x[nm2] - x[n - 4])
        d30 = max(_TINY, x[3] - x[0])
        d3 = max(_TINY, x[nm1] - x[n - 4])
        c[0] = c[2] / d31 - c[1] / d20
        c[nm1] = c[nm2] / d1 - c[n - 3] / d2
        c[0] = c[0] * d[0] * d[0] / d30
        c[nm1] = -c[nm1] * d[nm2] * d[nm2] / d3
    for i in range(1, n):  # forward elimination
        t = d[i - 1] / b[i - 1]
        b[i] -= t * d[i - 1]
        c[i] -= t * c[i - 1]
    c[nm1] /= b[nm1]  # back substitution
    for j in range(nm1):
        i = nm2 - j
        c[i] = (c[i] - d[i] * c[i + 1]) / b[i]
    b[nm1] = (y[nm1] - y[nm2]) / d[nm2] + d[nm2] * (c[nm2] + 2.0 * c[nm1])
    for i in range(nm1):
        b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i])
        d[i] = (c[i + 1] - c[i]) / d[i]
        c[i] *= 3.0
    c[nm1] *= 3.0
    d[nm1] = d[nm2]
    return OsimFunction("cubic", x=tuple(x), y=tuple(y), b=tuple(b), c=tuple(c), d=tuple(d))


def natural_spline(xs, ys) -> OsimFunction:
    """OpenSim's NaturalCubicSpline (zero second derivative at both ends) in the same piecewise form."""
    x, y = np.asarray(xs, float), np.asarray(ys, float)
    cs = CubicSpline(x, y, bc_type="natural")
    co = cs.c  # (4, n-1): d, c, b, y per interval
    b = np.append(co[2], cs(x[-1], 1))
    c = np.append(co[1], 0.0)
    d = np.append(co[0], 0.0)
    return OsimFunction("cubic", x=tuple(x), y=tuple(y), b=tuple(b), c=tuple(c), d=tuple(d))


def read_function(fn: Optional[ET.Element], where: str, path: Path, scale: float = 1.0) -> OsimFunction:
    """An OpenSim function element (Constant, LinearFunction, SimmSpline, NaturalCubicSpline,
    PiecewiseLinearFunction, MultiplierFunction, or a ``<function>`` wrapper of one)."""
    if fn is None:
        return OsimFunction("constant", scale, value_=0.0)
    tag = fn.tag
    if tag in ("function", "x_location", "y_location", "z_location"):
        kids = list(fn)
        return read_function(kids[0] if kids else None, where, path, scale)
    if tag == "Constant":
        return OsimFunction("constant", scale, value_=float(fn.findtext("value", "0")))
    if tag == "LinearFunction":
        slope, icpt = floats(fn.findtext("coefficients"), 2, where, path)
        return OsimFunction("linear", scale, slope=float(slope), intercept=float(icpt))
    if tag == "MultiplierFunction":
        inner = fn.find("function")
        s = float(fn.findtext("scale", "1"))
        return read_function(list(inner)[0] if inner is not None and len(inner) else None, where, path, scale * s)
    if tag in ("SimmSpline", "NaturalCubicSpline", "PiecewiseLinearFunction"):
        try:
            xs = np.array((fn.findtext("x") or "").split(), float)
            ys = np.array((fn.findtext("y") or "").split(), float)
        except ValueError:
            raise InputError(f"{where}: {tag} knots are not numbers", path) from None
        if xs.size < 2 or xs.size != ys.size or np.any(np.diff(xs) <= 0):
            raise InputError(f"{where}: {tag} needs >= 2 increasing x knots and as many y values", path)
        if tag == "SimmSpline":
            f = simm_spline(xs, ys)
        elif tag == "NaturalCubicSpline":
            f = natural_spline(xs, ys)
        else:
            slopes = np.diff(ys) / np.diff(xs)
            b = np.append(slopes, slopes[-1])
            f = OsimFunction("cubic", x=tuple(xs), y=tuple(ys), b=tuple(b), c=(0.0,) * xs.size, d=(0.0,) * xs.size)
        return OsimFunction(f.kind, scale, x=f.x, y=f.y, b=f.b, c=f.c, d=f.d)
    raise InputError(f"{where}: unsupported OpenSim function type {tag!r} (Constant, LinearFunction, "
                     "SimmSpline, NaturalCubicSpline, PiecewiseLinearFunction, MultiplierFunction)", path)


# ------------------------------------------------------------------------------------------ joints
@dataclass(frozen=True)
class TransformAxis:
    """One axis of a joint's spatial transform: a rotation about / translation along ``axis`` (unit,
    in the parent offset frame) by ``function(coordinate)``; ``coordinate`` None = constant."""

    kind: str                     # "rotation" | "translation"
    axis: np.ndarray
    coordinate: Optional[str]
    function: OsimFunction


@dataclass(frozen=True)
class OsimJoint:
    """A joint: parent and child bodies, the offset frames (translation [m], rotation matrix) in
    each, its coordinates and its spatial transform (rotations in order, body-fixed, then the
    translations, as OpenSim's CustomJoint; a PinJoint is one rotation about z, a WeldJoint none)."""

    name: str
    kind: str
    parent: str
    child: str
    parent_offset: tuple
    child_offset: tuple
    coordinates: tuple
    axes: tuple


def read_joints(root: ET.Element, path: Path) -> dict[str, OsimJoint]:
    """Every joint of the JointSet, keyed by its child body."""
    jointset = root.find(".//JointSet/objects")
    if jointset is None:
        raise InputError("no JointSet found", path)
    out = {}
    for j in jointset:
        where = f"joint {j.get('name')}"
        pf, cf = frames_of(j)
        pbody, pt, pr = offset_frame(pf, where + " parent frame", path)
        cbody, ct, cr = offset_frame(cf, where + " child frame", path)
        coords = tuple(c.get("name") for c in j.iter("Coordinate"))
        axes = []
        if j.tag == "CustomJoint":
            for ax in j.iter("TransformAxis"):
                kind = "rotation" if (ax.get("name") or "").startswith("rotation") else "translation"
                axis = floats(ax.findtext("axis"), 3, f"{where} {ax.get('name')} axis", path)
                if abs(np.linalg.norm(axis) - 1.0) > 1e-6:
                    raise InputError(f"{where} {ax.get('name')}: axis {axis.tolist()} is not a unit vector", path)
                names = (ax.findtext("coordinates") or "").split()
                if len(names) > 1:
                    raise InputError(f"{where} {ax.get('name')}: functions of several coordinates are not supported",
                                     path)
                fn = next((e for e in ax if e.tag not in ("coordinates", "axis")), None)
                axes.append(TransformAxis(kind, axis, names[0] if names else None,
                                          read_function(fn, f"{where} {ax.get('name')}", path)))
        elif j.tag in ("PinJoint",):
            if len(coords) != 1:
                raise InputError(f"{where}: a PinJoint needs one coordinate", path)
            axes.append(TransformAxis("rotation", np.array([0.0, 0.0, 1.0]), coords[0],
                                      OsimFunction("linear", slope=1.0, intercept=0.0)))
        elif j.tag == "SliderJoint":
            axes.append(TransformAxis("translation", np.array([1.0, 0.0, 0.0]), coords[0],
                                      OsimFunction("linear", slope=1.0, intercept=0.0)))
        elif j.tag != "WeldJoint":
            raise InputError(f"{where}: joint type {j.tag} is not supported by the muscle paths "
                             "(CustomJoint, PinJoint, SliderJoint, WeldJoint)", path)
        out[cbody] = OsimJoint(j.get("name"), j.tag, pbody, cbody, (pt, pr), (ct, cr), coords, tuple(axes))
    return out


# ------------------------------------------------------------------------------------------ muscles
@dataclass(frozen=True)
class PathPoint:
    """A path point on ``body`` at ``location`` [m] (body frame): ``fixed``; ``conditional`` (on the
    path only while ``coordinate`` lies in ``range`` [rad], inclusive); or ``moving`` (each of x, y, z
    a function of a coordinate: ``moving[axis] = (coordinate, OsimFunction)``)."""

    name: str
    body: str
    location: np.ndarray
    kind: str = "fixed"
    coordinate: Optional[str] = None
    range: tuple = ()
    moving: tuple = ()


@dataclass(frozen=True)
class OsimMuscle:
    """A muscle: its type, Hill parameters as the file states them (forces N, lengths m, angles rad,
    velocity in optimal fibre lengths per second, time constants s) and its path points."""

    name: str
    kind: str
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_angle_at_optimal: float
    max_contraction_velocity: float
    activation_time_constant: Optional[float]
    deactivation_time_constant: Optional[float]
    points: tuple = field(default=())


def _coordinate_name(socket: Optional[str]) -> Optional[str]:
    return socket.strip().split("/")[-1] if socket and socket.strip() else None


def _body_name(socket: Optional[str], where: str, path: Path) -> str:
    """``/bodyset/<body>`` (OpenSim 4) or a bare body name -> the body's name."""
    text = (socket or "").strip()
    parts = [s for s in text.split("/") if s]
    if len(parts) == 2 and parts[0] == "bodyset" or len(parts) == 1 and "/" not in text.strip("/"):
        return parts[-1]
    raise InputError(f"{where}: parent frame {text!r} is not a body (only body-fixed path points are supported)", path)


def _path_point(p: ET.Element, muscle: str, path: Path) -> PathPoint:
    where = f"muscle {muscle} path point {p.get('name')}"
    body = _body_name(p.findtext("socket_parent_frame") or p.findtext("body"), where, path)
    if p.tag == "MovingPathPoint":
        moving = []
        for k, axis in enumerate("xyz"):
            coord = _coordinate_name(p.findtext(f"socket_{axis}_coordinate"))
            fn = p.find(f"{axis}_location")
            moving.append((coord, read_function(fn, f"{where} {axis}_location", path)))
        return PathPoint(p.get("name"), body, np.zeros(3), "moving", moving=tuple(moving))
    loc = floats(p.findtext("location"), 3, where + " location", path)
    if p.tag == "ConditionalPathPoint":
        coord = _coordinate_name(p.findtext("socket_coordinate"))
        rng = tuple(float(v) for v in floats(p.findtext("range"), 2, where + " range", path))
        if coord is None or not rng[0] <= rng[1]:
            raise InputError(f"{where}: needs a coordinate and a range lo <= hi", path)
        return PathPoint(p.get("name"), body, loc, "conditional", coord, rng)
    if p.tag != "PathPoint":
        raise InputError(f"{where}: path point type {p.tag} is not supported", path)
    return PathPoint(p.get("name"), body, loc)


def _number(m: ET.Element, tag: str, where: str, path: Path, default: Optional[float] = None,
            positive: bool = True) -> Optional[float]:
    text = m.findtext(tag)
    if text is None:
        if default is None:
            raise InputError(f"{where}: no <{tag}>", path)
        return default
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{where}: <{tag}> is not a number: {text!r}", path) from None
    if not np.isfinite(value) or (positive and value <= 0) or value < 0:
        raise InputError(f"{where}: <{tag}> must be {'> 0' if positive else '>= 0'}, got {value}", path)
    return value


def _optional(m: ET.Element, tag: str, where: str, path: Path) -> Optional[float]:
    return None if m.find(tag) is None else _number(m, tag, where, path)


def read_muscles(path: str | Path) -> tuple[dict[str, OsimJoint], tuple[OsimMuscle, ...]]:
    """(joints by child body, muscles in file order) of an ``.osim`` file; muscles switched off
    (``appliesForce`` false) are skipped.  Bad or unsupported content: InputError naming the muscle."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"cannot read OpenSim model: {exc}", path) from None
    joints = read_joints(root, path)
    forceset = root.find(".//ForceSet/objects")
    muscles = []
    for m in (forceset if forceset is not None else []):
        gp = m.find("GeometryPath")
        if gp is None or not m.tag.endswith("Muscle"):
            continue
        if (m.findtext("appliesForce") or "true").strip().lower() == "false":
            continue
        name = m.get("name")
        where = f"muscle {name}"
        wraps = gp.find("PathWrapSet/objects")
        if wraps is not None and len(wraps):
            raise InputError(f"{where}: wrap objects are not supported by the muscle paths", path)
        pts = gp.find("PathPointSet/objects")
        points = tuple(_path_point(p, name, path) for p in (pts if pts is not None else []))
        if len(points) < 2:
            raise InputError(f"{where}: a path needs at least 2 points", path)
        alpha = _number(m, "pennation_angle_at_optimal", where, path, 0.0, positive=False)
        if alpha >= np.pi / 2:
            raise InputError(f"{where}: pennation_angle_at_optimal must be < pi/2, got {alpha}", path)
        muscles.append(OsimMuscle(
            name, m.tag, _number(m, "max_isometric_force", where, path), _number(m, "optimal_fiber_length", where, path),
            _number(m, "tendon_slack_length", where, path), alpha,
            _number(m, "max_contraction_velocity", where, path, 10.0),
            _optional(m, "activation_time_constant", where, path),
            _optional(m, "deactivation_time_constant", where, path), points))
    bodies = {j.child for j in joints.values()} | {j.parent for j in joints.values()}
    for mu in muscles:
        for p in mu.points:
            if p.body not in bodies:
                raise InputError(f"muscle {mu.name} path point {p.name}: body {p.body!r} is not in the JointSet", path)
    return joints, tuple(muscles)
