"""The ``.osim`` XML at the edge of the program: an OpenSim 4 model file read as a neutral document
(:func:`read_osim` -> :class:`OsimDocument`: bodies, joints with their offset frames and spatial
transforms, coordinates, coordinate couplers) with its forward kinematics (:meth:`OsimDocument.poses`),
plus the smaller pieces the model builders (:mod:`slipocp.model.from_osim`, the planar skeleton) and the
checks (:mod:`slipocp.checks.opensim`) use - numbers with their sizes checked, frame orientations,
OpenSim's function types (Constant, LinearFunction, SimmSpline, NaturalCubicSpline, GCVSpline,
PiecewiseLinearFunction, PiecewiseConstantFunction, MultiplierFunction) evaluated, a joint's
parent/child offset frames.  Model-agnostic: nothing here knows what a femur is.  OpenSim is not
needed; errors are one-line :class:`slipocp.errors.InputError` naming the file and the element.

Joint kinematics follow OpenSim 4 (Seth et al. 2018, PLoS Comput Biol 14:e1006223; Simbody's
``MobilizedBody::FunctionBased``): a joint moves its child offset frame M relative to its parent offset
frame F; a CustomJoint's SpatialTransform applies rotation1-3 as a body-fixed sequence (each about its
axis in the frame the previous rotations produced) and then translation1-3 along their axes in F.
The transform of every joint type is checked against OpenSim itself in ``tests/test_osim_3d.py``.
"""
from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Optional

import numpy as np
from scipy.interpolate import CubicSpline

from slipocp.errors import InputError

#: a rigid transform: (rotation (3, 3), translation (3,)); x_in_parent = R @ x_in_child + p
Transform = tuple[np.ndarray, np.ndarray]
IDENTITY: Transform = (np.eye(3), np.zeros(3))


def floats(text: Optional[str], n: int, where: str, path: Path) -> np.ndarray:
    try:
        vals = np.array([float(t) for t in (text or "").split()])
    except ValueError:
        raise InputError(f"{where}: expected {n} numbers, got {text!r}", path) from None
    if vals.size != n:
        raise InputError(f"{where}: expected {n} numbers, got {text!r}", path)
    return vals


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` [rad] about the unit vector ``axis`` (Rodrigues)."""
    a = np.asarray(axis, float)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def body_fixed_xyz(angles: np.ndarray) -> np.ndarray:
    """OpenSim's frame orientation: body-fixed X-Y-Z rotation sequence."""
    a, b, c = angles
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    return rx @ ry @ rz


def natural_spline_at(xs: np.ndarray, ys: np.ndarray, x: float) -> float:
    return float(CubicSpline(xs, ys, bc_type="natural")(x))


def simm_spline_at(xs: np.ndarray, ys: np.ndarray, x: float) -> float:
    """OpenSim's SimmSpline at x: the cubic interpolating spline of Forsythe, Malcolm & Moler (1977,
    *Computer Methods for Mathematical Computations*, routine SPLINE) - end conditions matching the
    third derivative of the cubic through the first (last) four points - as OpenSim's
    ``SimmSpline::calcCoefficients`` computes it, extrapolated linearly with the end slope outside
    [x0, xn] (``SimmSpline::calcValue``)."""
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    n = xs.size
    if n == 1:
        return float(ys[0])
    if n == 2:
        slope = (ys[1] - ys[0]) / max(xs[1] - xs[0], 1e-12)
        return float(ys[0] + slope * (x - xs[0]))
    b, c, d = _fmm_cached(xs.tobytes(), ys.tobytes())
    if x < xs[0]:
        return float(ys[0] + (x - xs[0]) * b[0])
    if x > xs[-1]:
        return float(ys[-1] + (x - xs[-1]) * b[-1])
    k = int(min(max(np.searchsorted(xs, x, side="right") - 1, 0), n - 2))
    dx = x - xs[k]
    return float(ys[k] + dx * (b[k] + dx * (c[k] + dx * d[k])))


@functools.lru_cache(maxsize=512)
def _fmm_cached(xb: bytes, yb: bytes):
    """The coefficients once per spline (a model's knee evaluates four splines per pose)."""
    return _fmm_coefficients(np.frombuffer(xb), np.frombuffer(yb))


def _fmm_coefficients(x: np.ndarray, y: np.ndarray):
    """b, c, d of y_k + b dx + c dx^2 + d dx^3 on each interval (FMM end conditions; n >= 3)."""
    n = x.size
    b, c, d = np.zeros(n), np.zeros(n), np.zeros(n)
    d[0] = max(x[1] - x[0], 1e-12)
    c[1] = (y[1] - y[0]) / d[0]
    for i in range(1, n - 1):
        d[i] = max(x[i + 1] - x[i], 1e-12)
        b[i] = 2.0 * (d[i - 1] + d[i])
        c[i + 1] = (y[i + 1] - y[i]) / d[i]
        c[i] = c[i + 1] - c[i]
    b[0], b[-1], c[0], c[-1] = -d[0], -d[n - 2], 0.0, 0.0
    if n > 3:
        c0 = c[2] / max(x[3] - x[1], 1e-12) - c[1] / max(x[2] - x[0], 1e-12)
        cn = c[n - 2] / max(x[-1] - x[n - 3], 1e-12) - c[n - 3] / max(x[n - 2] - x[n - 4], 1e-12)
        c[0] = c0 * d[0] ** 2 / max(x[3] - x[0], 1e-12)
        c[-1] = -cn * d[n - 2] ** 2 / max(x[-1] - x[n - 4], 1e-12)
    for i in range(1, n):
        t = d[i - 1] / b[i - 1]
        b[i] -= t * d[i - 1]
        c[i] -= t * c[i - 1]
    c[-1] /= b[-1]
    for i in range(n - 2, -1, -1):
        c[i] = (c[i] - d[i] * c[i + 1]) / b[i]
    b[-1] = (y[-1] - y[n - 2]) / d[n - 2] + d[n - 2] * (c[n - 2] + 2.0 * c[-1])
    for i in range(n - 1):
        b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i])
        d[i] = (c[i + 1] - c[i]) / d[i]
        c[i] *= 3.0
    c[-1] *= 3.0
    d[-1] = d[n - 2]
    return b, c, d


def _xy(fn: ET.Element, where: str, path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        xs = np.array((fn.findtext("x") or "").split(), float)
        ys = np.array((fn.findtext("y") or "").split(), float)
    except ValueError:
        raise InputError(f"{where}: {fn.tag} x/y are not numbers", path) from None
    if xs.size == 0 or xs.size != ys.size:
        raise InputError(f"{where}: {fn.tag} needs as many x as y values (got {xs.size} and {ys.size})", path)
    return xs, ys


def function_value(fn: Optional[ET.Element], x: float, where: str, path: Path) -> float:
    """Value of an OpenSim function element (Constant, LinearFunction, SimmSpline, NaturalCubicSpline,
    GCVSpline, PiecewiseLinearFunction, PiecewiseConstantFunction, PolynomialFunction,
    MultiplierFunction) at x.  A GCVSpline is evaluated as the natural cubic spline through its points
    (OpenSim's is a quintic by default; it interpolates the same points)."""
    if fn is None:
        return 0.0
    tag = fn.tag
    if tag in ("function", "TransformAxis", "coupled_coordinates_function"):
        kids = [k for k in fn if k.tag not in ("coordinates", "axis")]
        return function_value(kids[0] if kids else None, x, where, path)
    if tag == "Constant":
        return float(fn.findtext("value", "0"))
    if tag == "LinearFunction":
        slope, icpt = floats(fn.findtext("coefficients"), 2, where, path)
        return slope * x + icpt
    if tag == "PolynomialFunction":
        coefs = np.array((fn.findtext("coefficients") or "0").split(), float)
        return float(np.polyval(coefs, x))
    if tag == "SimmSpline":
        return simm_spline_at(*_xy(fn, where, path), x)
    if tag in ("NaturalCubicSpline", "GCVSpline"):
        xs, ys = _xy(fn, where, path)
        return natural_spline_at(xs, ys, x) if xs.size > 2 else float(np.interp(x, xs, ys))
    if tag == "PiecewiseLinearFunction":
        xs, ys = _xy(fn, where, path)
        return float(np.interp(x, xs, ys))
    if tag == "PiecewiseConstantFunction":
        xs, ys = _xy(fn, where, path)
        return float(ys[int(np.clip(np.searchsorted(xs, x, side="right") - 1, 0, xs.size - 1))])
    if tag == "MultiplierFunction":
        inner = fn.find("function")
        scale = float(fn.findtext("scale", "1"))
        return scale * function_value(list(inner)[0] if inner is not None and len(inner) else None, x, where, path)
    raise InputError(f"{where}: unsupported OpenSim function type {tag!r}", path)


def function_slope(fn: Optional[ET.Element], x: float, where: str, path: Path, h: float = 1e-6) -> float:
    """d(value)/dx at x by a central difference (every function above is smooth or piecewise)."""
    return (function_value(fn, x + h, where, path) - function_value(fn, x - h, where, path)) / (2 * h)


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


# ============================================================================ the neutral document
@dataclass(frozen=True)
class OsimBody:
    """One ``<Body>``: mass [kg], COM [m] (3,) and inertia [kg m^2] (3, 3) about the COM, in the
    body's own frame."""

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class OsimCoordinate:
    """One ``<Coordinate>`` of a joint: default value, range [rad or m] and whether it is locked."""

    name: str
    joint: str
    default: float
    range: tuple[float, float]
    locked: bool


@dataclass(frozen=True, eq=False)
class TransformAxis:
    """One axis of a joint's motion: ``kind`` 'rotation' or 'translation', a unit ``axis`` (3,) in the
    joint's frame (for rotations: the frame the previous rotations produced), the coordinates its
    function takes (none: a constant) and the function element."""

    kind: str
    axis: np.ndarray
    coordinates: tuple[str, ...]
    function: Optional[ET.Element]
    #: a LinearFunction with slope 1 and intercept 0 of a single coordinate: the coordinate itself
    #: (PinJoint and friends are read as such axes)
    identity: bool = False


@dataclass(frozen=True, eq=False)
class OsimJoint:
    """One joint: type (XML tag), parent and child bodies, the offset frames F (in the parent body) and
    M (in the child body) it moves relative to each other, its coordinates and motion axes."""

    name: str
    type: str
    parent: str
    child: str
    parent_frame: Transform
    child_frame: Transform
    coordinates: tuple[str, ...]
    axes: tuple[TransformAxis, ...]


@dataclass(frozen=True, eq=False)
class Coupler:
    """A ``CoordinateCouplerConstraint``: dependent = scale * f(independent)."""

    name: str
    dependent: str
    independent: tuple[str, ...]
    function: Optional[ET.Element]
    scale: float = 1.0


@dataclass(frozen=True, eq=False)
class OsimDocument:
    """An OpenSim 4 model file as data: ``bodies`` by name, ``joints`` by name, ``coordinates`` by
    name (each knows its joint), enforced coordinate couplers; the ground body is ``'ground'``."""

    path: Path
    bodies: dict[str, OsimBody]
    joints: dict[str, OsimJoint]
    coordinates: dict[str, OsimCoordinate]
    couplers: tuple[Coupler, ...] = ()
    ground: str = "ground"
    _by_child: dict[str, str] = field(default_factory=dict, repr=False)

    def is_translation(self, coordinate: str) -> bool:
        """Whether a coordinate moves its joint only along translation axes (metres, not radians)."""
        j = self.joints[self.coordinates[coordinate].joint]
        kinds = {ax.kind for ax in j.axes if coordinate in ax.coordinates}
        return kinds == {"translation"}

    def joint_of(self, body: str) -> Optional[OsimJoint]:
        """The joint whose child is ``body`` (None for ground or an unattached body)."""
        name = self._by_child.get(body)
        return self.joints[name] if name is not None else None

    def children(self, body: str) -> list[str]:
        return [j.child for j in self.joints.values() if j.parent == body]

    def ancestors(self, body: str) -> list[str]:
        """Parent, grandparent, ... up to (not including) ground."""
        out, seen = [], {body}
        j = self.joint_of(body)
        while j is not None and j.parent != self.ground:
            if j.parent in seen:
                raise InputError(f"joint {j.name}: the bodies form a loop through {j.parent}", self.path)
            seen.add(j.parent)
            out.append(j.parent)
            j = self.joint_of(j.parent)
        return out

    def reference_values(self, values: Optional[Mapping[str, float]] = None) -> dict[str, float]:
        """Every coordinate's value: ``values`` where given, else its default; a locked coordinate at
        its default whatever is given (as OpenSim holds it); then every coupled coordinate set from
        its independent ones (the constraint the model enforces)."""
        out = {n: float(c.default) for n, c in self.coordinates.items()}
        out.update({k: float(v) for k, v in (values or {}).items()
                    if not (k in self.coordinates and self.coordinates[k].locked)})
        for cp in self.couplers:
            if len(cp.independent) == 1 and cp.independent[0] in out:
                out[cp.dependent] = cp.scale * function_value(
                    cp.function, out[cp.independent[0]], f"constraint {cp.name}", self.path)
        return out

    def joint_transform(self, joint: OsimJoint, values: Mapping[str, float]) -> Transform:
        """X_FM: the child offset frame M in the parent offset frame F at these coordinate values."""
        rot, trans = np.eye(3), np.zeros(3)
        for ax in joint.axes:
            v = self._axis_value(joint, ax, values)
            if ax.kind == "rotation":
                rot = rot @ rotation_about(ax.axis, v)
            else:
                trans = trans + ax.axis * v
        return rot, trans

    def _axis_value(self, joint: OsimJoint, ax: TransformAxis, values: Mapping[str, float]) -> float:
        if not ax.coordinates:
            return function_value(ax.function, 0.0, f"joint {joint.name}", self.path)
        if len(ax.coordinates) > 1:
            raise InputError(f"joint {joint.name}: a transform axis of several coordinates "
                             f"({' '.join(ax.coordinates)}) is not supported", self.path)
        x = float(values.get(ax.coordinates[0], 0.0))
        return x if ax.identity else function_value(ax.function, x, f"joint {joint.name}", self.path)

    def poses(self, values: Optional[Mapping[str, float]] = None) -> dict[str, Transform]:
        """Every body's frame in ground (R, p) at these coordinate values (defaults and couplers for
        the rest, :meth:`reference_values`): X_G_child = X_G_parent X_parent_F X_FM(q) X_child_M^-1."""
        vals = self.reference_values(values)
        out: dict[str, Transform] = {self.ground: IDENTITY}

        def pose(body: str) -> Transform:
            if body in out:
                return out[body]
            j = self.joint_of(body)
            if j is None:
                raise InputError(f"body {body} is attached to no joint", self.path)
            out[body] = None  # loop guard
            rp, pp = pose(j.parent)
            if rp is None:
                raise InputError(f"joint {j.name}: the bodies form a loop through {j.parent}", self.path)
            rf, pf = j.parent_frame
            rm, pm_ = self.joint_transform(j, vals)
            rc, pc = j.child_frame
            r_gf, p_gf = rp @ rf, rp @ pf + pp
            r_gm, p_gm = r_gf @ rm, r_gf @ pm_ + p_gf
            r = r_gm @ rc.T
            out[body] = (r, p_gm - r @ pc)
            return out[body]

        for b in self.bodies:
            pose(b)
        return out


def read_osim(path: str | Path) -> OsimDocument:
    """Parse an OpenSim 4 ``.osim`` file (no OpenSim needed).  Bad numbers, missing frames, an
    OpenSim 3 layout (joints inside bodies) and unknown joint types are one-line InputErrors."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"cannot read OpenSim model: {exc}", path) from None
    bodies = {}
    for b in root.iter("Body"):
        name = b.get("name")
        try:
            mass = float(b.findtext("mass", "nan"))
        except ValueError:
            mass = float("nan")
        if not (mass >= 0):
            raise InputError(f"body {name}: mass must be >= 0, got {b.findtext('mass')!r}", path)
        com = floats(b.findtext("mass_center"), 3, f"body {name} mass_center", path)
        ixx, iyy, izz, ixy, ixz, iyz = floats(b.findtext("inertia"), 6, f"body {name} inertia", path)
        bodies[name] = OsimBody(name, mass, com, np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
    ground = root.find(".//Ground")
    ground_name = ground.get("name", "ground") if ground is not None else "ground"
    jointset = root.find(".//JointSet/objects")
    if jointset is None:
        if any(b.find(".//Joint") is not None for b in root.iter("Body")):
            raise InputError("an OpenSim 3 model (joints inside bodies): open and save it in OpenSim 4 first", path)
        raise InputError("no JointSet found", path)
    joints, coordinates, by_child = {}, {}, {}
    for j in jointset:
        joint = _read_joint(j, path)
        if joint.child in by_child:
            raise InputError(f"joints {by_child[joint.child]} and {joint.name} both move body {joint.child}", path)
        joints[joint.name], by_child[joint.child] = joint, joint.name
        for c in j.iter("Coordinate"):
            coordinates[c.get("name")] = _read_coordinate(c, joint.name, path)
    for name in (*(j.parent for j in joints.values()), *(j.child for j in joints.values())):
        if name != ground_name and name not in bodies:
            raise InputError(f"a joint names body {name!r}, which is not in the BodySet", path)
    return OsimDocument(path, bodies, joints, coordinates, tuple(_read_couplers(root, coordinates, path)),
                        ground_name, by_child)


def _read_coordinate(c: ET.Element, joint: str, path: Path) -> OsimCoordinate:
    name = c.get("name")
    try:
        default = float(c.findtext("default_value", "0") or 0)
    except ValueError:
        raise InputError(f"coordinate {name}: default_value {c.findtext('default_value')!r} is not a number", path) from None
    rng = c.findtext("range")
    lo, hi = floats(rng, 2, f"coordinate {name} range", path) if rng else (-math.inf, math.inf)
    locked = (c.findtext("locked") or "false").strip().lower() == "true"
    return OsimCoordinate(name, joint, default, (float(lo), float(hi)), locked)


#: joints that are not CustomJoints, as the transform axes they amount to (OpenSim 4 docs):
#: (kind, axis) per coordinate in order
_FIXED_AXES = {
    "WeldJoint": (),
    "PinJoint": (("rotation", (0, 0, 1)),),
    "SliderJoint": (("translation", (1, 0, 0)),),
    "UniversalJoint": (("rotation", (1, 0, 0)), ("rotation", (0, 1, 0))),
    "GimbalJoint": (("rotation", (1, 0, 0)), ("rotation", (0, 1, 0)), ("rotation", (0, 0, 1))),
    "BallJoint": (("rotation", (1, 0, 0)), ("rotation", (0, 1, 0)), ("rotation", (0, 0, 1))),
    "PlanarJoint": (("rotation", (0, 0, 1)), ("translation", (1, 0, 0)), ("translation", (0, 1, 0))),
    "FreeJoint": (("rotation", (1, 0, 0)), ("rotation", (0, 1, 0)), ("rotation", (0, 0, 1)),
                  ("translation", (1, 0, 0)), ("translation", (0, 1, 0)), ("translation", (0, 0, 1))),
}


def _read_joint(j: ET.Element, path: Path) -> OsimJoint:
    name, where = j.get("name"), f"joint {j.get('name')}"
    pf, cf = frames_of(j)
    pbody, pt, pr = offset_frame(pf, where + " parent frame", path)
    cbody, ct, cr = offset_frame(cf, where + " child frame", path)
    coords = tuple(c.get("name") for c in j.iter("Coordinate"))
    if j.tag == "CustomJoint":
        axes = tuple(_read_axis(ax, where, path) for ax in j.iter("TransformAxis"))
    elif j.tag in _FIXED_AXES:
        spec = _FIXED_AXES[j.tag]
        if len(coords) != len(spec):
            raise InputError(f"{where}: a {j.tag} has {len(spec)} coordinates, found {len(coords)}", path)
        axes = tuple(TransformAxis(kind, np.array(axis, float), (c,), None, identity=True)
                     for (kind, axis), c in zip(spec, coords))
    else:
        raise InputError(f"{where}: joint type {j.tag} is not supported (CustomJoint, "
                         f"{', '.join(_FIXED_AXES)})", path)
    return OsimJoint(name, j.tag, pbody, cbody, (pr, pt), (cr, ct), coords, axes)


def _read_axis(ax: ET.Element, where: str, path: Path) -> TransformAxis:
    kind = "rotation" if (ax.get("name") or "").startswith("rotation") else "translation"
    axis = floats(ax.findtext("axis"), 3, f"{where} {ax.get('name')} axis", path)
    norm = float(np.linalg.norm(axis))
    fn = next((e for e in ax if e.tag not in ("coordinates", "axis")), None)
    coords = tuple((ax.findtext("coordinates") or "").split())
    if norm < 1e-12:
        if coords and fn is not None:
            raise InputError(f"{where} {ax.get('name')}: zero axis", path)
        axis, norm = np.array([1.0, 0, 0]), 1.0
    identity = False
    if fn is not None and fn.tag == "LinearFunction" and len(coords) == 1:
        slope, icpt = floats(fn.findtext("coefficients"), 2, where, path)
        identity = slope == 1.0 and icpt == 0.0
    return TransformAxis(kind, axis / norm, coords, fn, identity)


def _read_couplers(root: ET.Element, coordinates: dict, path: Path):
    for c in root.iter("CoordinateCouplerConstraint"):
        enforced = (c.findtext("isEnforced") or "true").strip().lower() == "true"
        if not enforced or (c.findtext("isDisabled") or "false").strip().lower() == "true":
            continue
        dep = (c.findtext("dependent_coordinate_name") or "").strip()
        ind = tuple((c.findtext("independent_coordinate_names") or "").split())
        fn = c.find("coupled_coordinates_function")
        fn = next(iter(fn), None) if fn is not None else None
        if dep not in coordinates or not all(i in coordinates for i in ind):
            raise InputError(f"constraint {c.get('name')}: couples unknown coordinates {dep} <- {' '.join(ind)}", path)
        try:
            scale = float(c.findtext("scale_factor", "1") or 1)
        except ValueError:
            scale = 1.0
        yield Coupler(c.get("name"), dep, ind, fn, scale)
