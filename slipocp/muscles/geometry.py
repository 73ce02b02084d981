"""Muscle-tendon lengths and moment arms as CasADi functions of the planar model's coordinates, built
from the ``.osim`` path geometry (no polynomial fit, no OpenSim at run time).

The paths are OpenSim's: every path point lives on an OpenSim body; the bodies are chained through
the file's own joints (offset frames, PinJoint rotations, CustomJoint spatial transforms with their
SimmSpline functions - :mod:`slipocp.formats.osim_muscles`), so a moving path point follows its
splines and a point on the tibia follows the knee's tibia translation splines exactly as in OpenSim.
The length is the sum of the straight segments between consecutive active points (3-D: the lateral
z offsets of the attachments count), as OpenSim's ``GeometryPath`` without wrapping; the moment arm
about coordinate j is r_j = -dL/dq_j (Sherman, Seth & Delp 2013, J. Mech. Med. Biol.; OpenSim's
``MomentArmSolver`` computes the same generalised quantity), here by CasADi's exact AD.

Two choices, stated:

* **Knee translation** (``frozen_knee_translation``): the planar skeleton freezes the knee's tibia
  translation at 0 deg (:mod:`slipocp.model.from_osim`, simplification 1); the muscle paths do not:
  by default they include the translation as a function of knee_angle, so they equal OpenSim's
  paths (checked to < 1e-6 m against OpenSim, ``tests/test_muscles.py``).  Muscles crossing the knee
  then see the tibia where OpenSim puts it, up to ~5 mm from where our rigid skeleton has it at
  60 deg of flexion (:func:`frozen_translation_difference` measures the length difference over a
  motion; the real trial: see the test).  ``True`` freezes the translation at 0 deg like the
  skeleton (like-with-like with our kinematics instead of OpenSim's).  Either way the muscle's
  generalised force -dL/dq F is conservative for its own L(q), so the plant's energy is consistent.
* **Conditional path points** are smoothed: the point's weight s(q) goes from 0 to 1 with a C^2
  quintic smoothstep over ``conditional_width_rad`` centred on each end of its range, and
  L = L_without + s (L_with - L_without); exact (= OpenSim) outside those bands, continuous and
  twice differentiable inside, where OpenSim's own length jumps by dL (the real trial's model: the
  gastrocnemius at knee_angle -45 deg, dL <= 0.67 mm over the ankle's range; the trailing knee
  passes it in the 190-ms window).  Any smooth path has a spurious moment arm there: the blend's is
  at most 1.875 dL / width (7 mm for the gastrocnemius at the 10-deg default, over +-5 deg of knee
  motion) and its length stays within dL / 2 of OpenSim's; a narrower band shrinks the region but
  raises the spurious moment arm (2 deg: 36 mm), hence 10 deg.  An end of the range at or beyond the
  coordinate's limit (``limits``; the gastrocnemius' +10 deg at the knee's +10 deg limit, the rectus'
  and vasti's -150 deg) never switches inside the model's range and is not blended.  A conditional
  point at a path end or next to another conditional point is refused.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import casadi as ca
import numpy as np

from slipocp.errors import InputError
from slipocp.formats.osim_muscles import OsimFunction, OsimJoint, OsimMuscle, PathPoint, read_muscles

#: default width of the conditional-point blend [rad] (10 deg: +-5 deg around each end of the range)
CONDITIONAL_WIDTH_RAD = np.radians(10.0)


def function_expr(f: OsimFunction, q):
    """An OpenSim function of one variable as a CasADi expression of q (piecewise cubic by nested
    if_else, linear extrapolation as OpenSim's SimmSpline)."""
    if f.kind == "constant":
        return ca.DM(f.scale * f.value_)
    if f.kind == "linear":
        return f.scale * (f.slope * q + f.intercept)
    x, y, b, c, d = (np.asarray(a, float) for a in (f.x, f.y, f.b, f.c, f.d))
    out = y[-1] + (q - x[-1]) * b[-1]
    for k in range(len(x) - 2, -1, -1):
        dx = q - x[k]
        out = ca.if_else(q <= x[k + 1], y[k] + dx * (b[k] + dx * (c[k] + dx * d[k])), out)
    out = ca.if_else(q < x[0], y[0] + (q - x[0]) * b[0], out)
    return f.scale * out


def smoothstep(x, width: float):
    """0 below -width/2, 1 above +width/2, the C^2 quintic t^3 (10 - 15 t + 6 t^2) between."""
    t = ca.fmin(1, ca.fmax(0, x / width + 0.5))
    return t * t * t * (10 - 15 * t + 6 * t * t)


def _axis_rotation(axis: np.ndarray, angle):
    """Rodrigues' formula for a numeric unit axis and a symbolic angle."""
    K = ca.DM([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * ca.mtimes(K, K)


@dataclass(frozen=True)
class Pose:
    """A body's frame in the root body's frame: p_root = t + R p_body."""

    t: object
    R: object

    def act(self, p):
        return self.t + ca.mtimes(self.R, p)

    def compose(self, other: "Pose") -> "Pose":
        return Pose(self.act(other.t), ca.mtimes(self.R, other.R))


class MuscleGeometry:
    """Path lengths L(q) (nm,) and moment arms r(q) = -dL/dq (nm, nq) of ``muscles`` for the planar
    model's q.  ``coordinate_index`` maps each OpenSim coordinate name the paths need to its index in
    q (the planar model's coordinates carry the same meaning and sign, :mod:`slipocp.model.from_osim`)."""

    def __init__(self, joints: dict[str, OsimJoint], muscles: Sequence[OsimMuscle], coordinate_index: dict[str, int],
                 nq: int, conditional_width_rad: float = CONDITIONAL_WIDTH_RAD, frozen_knee_translation: bool = False,
                 limits: Optional[tuple] = None, source: str = ""):
        self.joints, self.muscles = joints, tuple(muscles)
        self.names = tuple(m.name for m in self.muscles)
        self.coordinate_index, self.nq = dict(coordinate_index), int(nq)
        self.width = float(conditional_width_rad)
        self.frozen = bool(frozen_knee_translation)
        self.source = source
        self.limits = (np.full(nq, -np.inf), np.full(nq, np.inf)) if limits is None else \
            (np.asarray(limits[0], float), np.asarray(limits[1], float))
        if not self.width > 0:
            raise ValueError("conditional_width_rad must be > 0")
        roots = [j.child for j in joints.values() if j.parent == "ground"]
        if len(roots) != 1:
            raise InputError(f"expected one body attached to ground, found {roots}", source or None)
        self.root = roots[0]
        q = ca.SX.sym("q", self.nq)
        self._q = q
        self._poses: dict[str, Pose] = {}
        self.lengths_sx = ca.vertcat(*[self._length(m, q) for m in self.muscles])
        self.length = ca.Function("muscle_lengths", [q], [self.lengths_sx], ["q"], ["l_mt"])
        self.moment_arms_sx = -ca.jacobian(self.lengths_sx, q)
        self.moment_arm = ca.Function("muscle_moment_arms", [q], [self.moment_arms_sx], ["q"], ["r"])

    # -------------------------------------------------------------------------------- kinematics
    def _coordinate(self, name: Optional[str], where: str):
        if name is None:
            return 0.0
        if name not in self.coordinate_index:
            raise InputError(f"{where} depends on coordinate {name!r}, which the planar model does not have",
                             self.source or None)
        return self._q[self.coordinate_index[name]]

    def _joint_pose(self, j: OsimJoint) -> Pose:
        """The child body in the parent body's frame: parent offset * spatial transform * child offset^-1."""
        (pt, pr), (ct, cr) = j.parent_offset, j.child_offset
        R = ca.DM.eye(3)
        t = ca.DM.zeros(3)
        for ax in j.axes:
            where = f"joint {j.name} ({ax.kind} along {ax.axis.tolist()})"
            if ax.kind == "rotation":
                if ax.coordinate is None and ax.function.kind == "constant" and ax.function.value_ == 0:
                    continue
                R = ca.mtimes(R, _axis_rotation(ax.axis, function_expr(ax.function, self._coordinate(ax.coordinate,
                                                                                                        where))))
            else:
                arg = 0.0 if self.frozen and j.child.startswith("tibia") else self._coordinate(ax.coordinate, where)
                t = t + ca.DM(ax.axis) * function_expr(ax.function, arg)
        joint = Pose(t, R)
        parent = Pose(ca.DM(pt), ca.DM(pr))
        child_inv = Pose(-ca.mtimes(ca.DM(cr).T, ca.DM(ct)), ca.DM(cr).T)
        return parent.compose(joint).compose(child_inv)

    def _chain(self, body: str) -> list[str]:
        """The body and its ancestors up to the root."""
        out = [body]
        while out[-1] != self.root:
            j = self.joints.get(out[-1])
            if j is None or j.parent == "ground":
                raise InputError(f"body {body!r} is not on the tree of {self.root!r}", self.source or None)
            out.append(j.parent)
        return out

    def pose(self, body: str, base: Optional[str] = None) -> Pose:
        """The body's frame in the frame of ``base`` (an ancestor; default the root, the pelvis) as SX of q."""
        base = base or self.root
        key = (body, base)
        if body == base:
            return Pose(ca.DM.zeros(3), ca.DM.eye(3))
        if key not in self._poses:
            j = self.joints[self._chain(body)[0]]
            self._poses[key] = self.pose(j.parent, base).compose(self._joint_pose(j))
        return self._poses[key]

    def _common_ancestor(self, bodies) -> str:
        chains = [self._chain(b) for b in bodies]
        return next(b for b in chains[0] if all(b in c for c in chains[1:]))

    def _point(self, p: PathPoint, muscle: str, base: str):
        if p.kind == "moving":
            loc = ca.vertcat(*[function_expr(f, self._coordinate(c, f"muscle {muscle} point {p.name}"))
                               for c, f in p.moving])
        else:
            loc = ca.DM(p.location)
        return self.pose(p.body, base).act(loc)

    def _length(self, m: OsimMuscle, q):
        base = self._common_ancestor([p.body for p in m.points])  # the path in the frame of its bodies' common
        pts = [self._point(p, m.name, base) for p in m.points]     # ancestor: L depends on the crossed joints only
        kinds = [p.kind for p in m.points]
        if kinds[0] == "conditional" or kinds[-1] == "conditional":
            raise InputError(f"muscle {m.name}: a conditional path point at a path end is not supported",
                             self.source or None)
        always = [k for k, kind in enumerate(kinds) if kind != "conditional"]
        length = sum(ca.norm_2(pts[j] - pts[i]) for i, j in zip(always[:-1], always[1:]))
        for k, p in enumerate(m.points):
            if p.kind != "conditional":
                continue
            if kinds[k - 1] == "conditional" or kinds[k + 1] == "conditional":
                raise InputError(f"muscle {m.name}: adjacent conditional path points are not supported",
                                 self.source or None)
            c = self._coordinate(p.coordinate, f"muscle {m.name} point {p.name}")
            s = 1.0
            for end, sign in self._blended_ends(p):
                s = s * smoothstep(sign * (c - end), self.width)
            a, b, x = pts[k - 1], pts[k + 1], pts[k]
            length = length + s * (ca.norm_2(x - a) + ca.norm_2(b - x) - ca.norm_2(b - a))
        return length

    # ------------------------------------------------------------------------------------ queries
    def spanned(self) -> dict[str, tuple[int, ...]]:
        """Muscle -> indices of the coordinates its length depends on (the structural nonzeros of dL/dq)."""
        rows, cols = ca.jacobian(self.lengths_sx, self._q).sparsity().get_triplet()
        out: dict[str, list] = {n: [] for n in self.names}
        for r, c in zip(rows, cols):
            out[self.names[r]].append(int(c))
        return {n: tuple(sorted(v)) for n, v in out.items()}

    def _blended_ends(self, p: PathPoint) -> list[tuple[float, int]]:
        """(end, +1 lower / -1 upper) of a conditional point's range that lie inside the coordinate's limits."""
        i = self.coordinate_index[p.coordinate]
        lo, hi = self.limits[0][i], self.limits[1][i]
        return [(e, sg) for e, sg in ((p.range[0], 1), (p.range[1], -1)) if lo < e < hi]

    def in_blend(self, Q: np.ndarray) -> np.ndarray:
        """(nm, n) True where a muscle's conditional point is inside its blend band at pose Q[:, k]
        (there the smoothed length differs from OpenSim's discontinuous one)."""
        out = np.zeros((len(self.muscles), Q.shape[1]), bool)
        for k, m in enumerate(self.muscles):
            for p in m.points:
                if p.kind == "conditional":
                    c = Q[self.coordinate_index[p.coordinate]]
                    for end, _ in self._blended_ends(p):
                        out[k] |= np.abs(c - end) < self.width / 2
        return out

    def lengths_at(self, Q: np.ndarray) -> np.ndarray:
        """L (nm, n) at n poses Q (nq, n) [m]."""
        return np.asarray(self.length.map(Q.shape[1])(Q))

    def moment_arms_at(self, Q: np.ndarray) -> np.ndarray:
        """r (n, nm, nq) at n poses Q (nq, n) [m]."""
        return np.stack([np.asarray(self.moment_arm(Q[:, k])) for k in range(Q.shape[1])])


def for_model(pm, osim_file, **kw) -> "MuscleGeometry":
    """The muscles of ``osim_file`` on the planar model ``pm``: its coordinates and their limits."""
    joints, muscles = read_muscles(osim_file)
    return MuscleGeometry(joints, muscles, coordinate_index_of(pm), pm.model.nq,
                          limits=(pm.model.lowerPositionLimit, pm.model.upperPositionLimit), source=str(osim_file), **kw)


def coordinate_index_of(pm) -> dict[str, int]:
    """OpenSim coordinate name -> index in the planar model's q: the model's own names
    (``skeleton.osim_coordinates``, e.g. ``lumbar`` for ``lumbar_extension``) and ours."""
    out = {name: i for name, i in pm.idx_q.items()}
    for ours, (_, theirs) in (getattr(pm.skeleton, "osim_coordinates", None) or {}).items():
        if ours in pm.idx_q:
            out[theirs] = pm.idx_q[ours]
    return out
