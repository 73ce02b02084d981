"""Named CasADi functions for the rigid-body dynamics of any ``pinocchio.Model`` built from 1-DOF
revolute / prismatic joints (any axis).

The PyPI ``pin`` wheel ships without ``pinocchio.casadi``, so :class:`SymbolicDynamics`
transcribes Pinocchio's own recursive algorithms into CasADi SX by walking the model's
``parents``, ``jointPlacements`` and ``inertias``:

* RNEA  - Featherstone (2008) Table 5.1 / Pinocchio ``rnea.hxx``; external forces per joint in the
  joint's local frame, exactly as ``pinocchio.rnea(model, data, q, v, a, fext)``;
* ABA   - Featherstone (2008) Table 7.1 / Pinocchio ``aba.hxx``, O(n) forward dynamics;
* CRBA  - Featherstone (2008) Table 6.2 / Pinocchio ``crba.hxx``, the joint-space mass matrix;
* forward kinematics of body-fixed points (positions and velocities in the world frame).

Spatial vectors follow Pinocchio: motion = (linear, angular), force = (linear, angular), both
expressed in the local joint frame.  Every numeric constant (placements, inertias) is folded into
the SX graph, and SX drops multiplications by structural zeros, so the planar model's expressions
stay small without any planar special-casing.  ``tests/test_dynamics.py`` checks every function
against Pinocchio's C++ numerics to 1e-9 on random states, for our model and for
``pinocchio.buildSampleModelManipulator()`` (non-z axes).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import casadi as ca
import numpy as np
import pinocchio as pin

SX = ca.SX


# ------------------------------------------------------------------ spatial algebra on SX (3-vectors)
def _skew(p) -> SX:
    p = SX(p)
    return ca.vertcat(ca.horzcat(0, -p[2], p[1]), ca.horzcat(p[2], 0, -p[0]), ca.horzcat(-p[1], p[0], 0))


def _rotation(axis: np.ndarray, angle: SX) -> SX:
    """Rodrigues' formula R = I + sin(q)[u]x + (1 - cos(q))[u]x^2 for a numeric unit axis u."""
    u = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return SX(np.eye(3)) + ca.sin(angle) * SX(K) + (1 - ca.cos(angle)) * SX(K @ K)


@dataclass(frozen=True)
class _Joint:
    kind: str        # "revolute" | "prismatic"
    axis: np.ndarray  # unit axis in the joint frame


def _joint_of(jmodel) -> _Joint:
    """Kind and axis of a 1-DOF joint, read from Pinocchio's own motion subspace S (6x1).

    Works for any revolute (S = (0, u)) or prismatic (S = (u, 0)) joint, whatever its axis or
    Pinocchio type (RX/RY/RZ, PX/PY/PZ, RevoluteUnaligned, PrismaticUnaligned); the joint
    transform Pinocchio computes at a test angle is checked against ours (exp(u q) or u q)."""
    name = jmodel.shortname()
    if jmodel.nq != 1 or jmodel.nv != 1:
        raise NotImplementedError(f"joint type {name} (nq={jmodel.nq}, nv={jmodel.nv}) is not 1-DOF")
    jdata = jmodel.createData()
    q_test = 0.7
    jmodel.calc(jdata, np.full(jmodel.idx_q + 1, q_test))  # calc reads q[idx_q]
    S = np.asarray(jdata.S, float).ravel()
    lin, ang = S[:3], S[3:]
    if np.linalg.norm(lin) < 1e-14 and abs(np.linalg.norm(ang) - 1) < 1e-12:
        joint = _Joint("revolute", ang)
        ok = np.allclose(jdata.M.rotation, pin.exp3(ang * q_test), atol=1e-12) and np.allclose(jdata.M.translation, 0)
    elif np.linalg.norm(ang) < 1e-14 and abs(np.linalg.norm(lin) - 1) < 1e-12:
        joint = _Joint("prismatic", lin)
        ok = np.allclose(jdata.M.rotation, np.eye(3)) and np.allclose(jdata.M.translation, lin * q_test, atol=1e-12)
    else:
        ok = False
    if not ok:
        raise NotImplementedError(
            f"joint type {name} is not supported by the SX transcription (1-DOF revolute/prismatic only)")
    return joint


class _Motion:
    """Spatial motion (linear v, angular w) as SX 3-vectors."""

    __slots__ = ("v", "w")

    def __init__(self, v, w):
        self.v, self.w = v, w

    def __add__(self, o):
        return _Motion(self.v + o.v, self.w + o.w)

    def cross(self, m: "_Motion") -> "_Motion":
        return _Motion(ca.cross(self.w, m.v) + ca.cross(self.v, m.w), ca.cross(self.w, m.w))

    def cross_force(self, f: "_Force") -> "_Force":
        return _Force(ca.cross(self.w, f.f), ca.cross(self.w, f.n) + ca.cross(self.v, f.f))

    def vec(self) -> SX:
        return ca.vertcat(self.v, self.w)


class _Force:
    __slots__ = ("f", "n")

    def __init__(self, f, n):
        self.f, self.n = f, n

    def __add__(self, o):
        return _Force(self.f + o.f, self.n + o.n)

    def __sub__(self, o):
        return _Force(self.f - o.f, self.n - o.n)

    def vec(self) -> SX:
        return ca.vertcat(self.f, self.n)


class _SE3:
    """Placement (R, p) mapping child-frame coordinates into the parent frame (Pinocchio liMi)."""

    __slots__ = ("R", "p")

    def __init__(self, R, p):
        self.R, self.p = R, p

    def __mul__(self, o: "_SE3") -> "_SE3":
        return _SE3(ca.mtimes(self.R, o.R), self.p + ca.mtimes(self.R, o.p))

    def act_point(self, r) -> SX:
        return self.p + ca.mtimes(self.R, r)

    def act_force(self, f: _Force) -> _Force:
        Rf = ca.mtimes(self.R, f.f)
        return _Force(Rf, ca.mtimes(self.R, f.n) + ca.cross(self.p, Rf))

    def act_inv_motion(self, m: _Motion) -> _Motion:
        RT = self.R.T
        return _Motion(ca.mtimes(RT, m.v - ca.cross(self.p, m.w)), ca.mtimes(RT, m.w))

    def act_inv_matrix(self) -> SX:
        """6x6 matrix of act_inv on motions: parent motion -> child motion."""
        RT = self.R.T
        return ca.vertcat(ca.horzcat(RT, -ca.mtimes(RT, _skew(self.p))), ca.horzcat(SX.zeros(3, 3), RT))


def _inertia_matrix(inertia: pin.Inertia) -> np.ndarray:
    """6x6 spatial inertia in Pinocchio's (linear, angular) ordering."""
    return np.asarray(inertia.matrix(), float)


def _inertia_times(inertia: pin.Inertia, m: _Motion) -> _Force:
    mass = float(inertia.mass)
    c = SX(np.asarray(inertia.lever, float))
    Ic = SX(np.asarray(inertia.inertia, float))
    h = mass * (m.v - ca.cross(c, m.w))
    return _Force(h, ca.mtimes(Ic, m.w) + ca.cross(c, h))


def _zero_motion() -> _Motion:
    return _Motion(SX.zeros(3), SX.zeros(3))


# ---------------------------------------------------------------------------------- the transcription
class SymbolicDynamics:
    """CasADi SX dynamics of a Pinocchio model.

    Attributes built lazily (each a named ``casadi.Function``):

    * ``rnea(q, v, a, fext) -> tau``    inverse dynamics; fext (6, njoints-1) local-frame forces
    * ``aba(q, v, tau, fext) -> a``     forward dynamics (Articulated-Body Algorithm)
    * ``crba(q) -> M``                  mass matrix (nv, nv)
    * ``energy(q, v) -> [T, V]``        kinetic and potential energy (for conservation checks)
    * ``com(q) -> c``                   whole-body centre of mass (3,)

    and :meth:`point_kinematics` for body-fixed points.  Shapes: q (nq,), v/a/tau (nv,), SI units.
    """

    def __init__(self, model: pin.Model):
        self.model = model
        self.nq, self.nv, self.nj = model.nq, model.nv, model.njoints
        if self.nq != self.nv:
            raise NotImplementedError("only models with nq == nv (1-DOF joints) are supported")
        self.joints = [None] + [_joint_of(model.joints[i]) for i in range(1, self.nj)]
        self.idx = [None] + [model.joints[i].idx_v for i in range(1, self.nj)]
        self.parents = list(model.parents)
        self.q = SX.sym("q", self.nq)
        self.v = SX.sym("v", self.nv)
        self.a = SX.sym("a", self.nv)
        self.tau = SX.sym("tau", self.nv)
        self.fext = SX.sym("fext", 6, self.nj - 1)

    # ---------------------------------------------------------------- building blocks (expressions)
    def joint_placements(self, q: SX) -> list:
        """liMi for every joint (index 0 unused): jointPlacement * X_J(q_i)."""
        out = [None]
        for i in range(1, self.nj):
            jp = self.model.jointPlacements[i]
            Rp, pp = SX(np.asarray(jp.rotation)), SX(np.asarray(jp.translation))
            jt, qi = self.joints[i], q[self.idx[i]]
            if jt.kind == "revolute":
                out.append(_SE3(ca.mtimes(Rp, _rotation(jt.axis, qi)), pp))
            else:
                out.append(_SE3(Rp, pp + ca.mtimes(Rp, SX(jt.axis) * qi)))
        return out

    def _S(self, i: int, scalar) -> _Motion:
        """Joint motion S_i * scalar."""
        jt = self.joints[i]
        ax = SX(jt.axis) * scalar
        return _Motion(SX.zeros(3), ax) if jt.kind == "revolute" else _Motion(ax, SX.zeros(3))

    def _S_vec(self, i: int) -> np.ndarray:
        jt = self.joints[i]
        return np.concatenate([np.zeros(3), jt.axis]) if jt.kind == "revolute" else np.concatenate([jt.axis, np.zeros(3)])

    def world_placements(self, q: SX, liMi=None) -> list:
        """oMi for every joint (index 0 = identity)."""
        liMi = liMi or self.joint_placements(q)
        oMi = [_SE3(SX.eye(3), SX.zeros(3))]
        for i in range(1, self.nj):
            oMi.append(oMi[self.parents[i]] * liMi[i])
        return oMi

    def body_velocities(self, q: SX, v: SX, liMi=None) -> list:
        """Spatial velocity of every joint frame, in that frame (Pinocchio data.v)."""
        liMi = liMi or self.joint_placements(q)
        vel = [_zero_motion()]
        for i in range(1, self.nj):
            vel.append(liMi[i].act_inv_motion(vel[self.parents[i]]) + self._S(i, v[self.idx[i]]))
        return vel

    def _gravity_motion(self) -> _Motion:
        g = np.asarray(self.model.gravity.vector, float)
        return _Motion(SX(-g[:3]), SX(-g[3:]))

    def rnea_expr(self, q, v, a, fext=None) -> SX:
        """tau = M(q) a + b(q, v) - sum_i J_i^T fext_i  (Pinocchio's rnea with fext)."""
        liMi = self.joint_placements(q)
        vel = [_zero_motion()]
        acc = [self._gravity_motion()]
        forces = [None]
        for i in range(1, self.nj):
            lm, par = liMi[i], self.parents[i]
            vj = self._S(i, v[self.idx[i]])
            vi = lm.act_inv_motion(vel[par]) + vj
            ai = lm.act_inv_motion(acc[par]) + self._S(i, a[self.idx[i]]) + vi.cross(vj)
            inertia = self.model.inertias[i]
            fi = _inertia_times(inertia, ai) + vi.cross_force(_inertia_times(inertia, vi))
            if fext is not None:
                fi = fi - _Force(fext[0:3, i - 1], fext[3:6, i - 1])
            vel.append(vi)
            acc.append(ai)
            forces.append(fi)
        tau = [None] * self.nv
        for i in range(self.nj - 1, 0, -1):
            tau[self.idx[i]] = ca.dot(SX(self._S_vec(i)), forces[i].vec())
            par = self.parents[i]
            if par > 0:
                forces[par] = forces[par] + liMi[i].act_force(forces[i])
        return ca.vertcat(*tau)

    def aba_expr(self, q, v, tau, fext=None) -> SX:
        """Forward dynamics a = M^-1 (tau - b + J^T fext) by the Articulated-Body Algorithm."""
        liMi = self.joint_placements(q)
        vel = [_zero_motion()]
        c, pA, IA, X = [None], [None], [None], [None]
        for i in range(1, self.nj):
            lm, par = liMi[i], self.parents[i]
            vj = self._S(i, v[self.idx[i]])
            vi = lm.act_inv_motion(vel[par]) + vj
            vel.append(vi)
            c.append(vi.cross(vj).vec())
            inertia = self.model.inertias[i]
            p = vi.cross_force(_inertia_times(inertia, vi))
            if fext is not None:
                p = p - _Force(fext[0:3, i - 1], fext[3:6, i - 1])
            pA.append(p.vec())
            IA.append(SX(_inertia_matrix(inertia)))
            X.append(lm.act_inv_matrix())
        U, Dinv, u = [None] * self.nj, [None] * self.nj, [None] * self.nj
        for i in range(self.nj - 1, 0, -1):
            S = SX(self._S_vec(i))
            U[i] = ca.mtimes(IA[i], S)
            Dinv[i] = 1.0 / ca.dot(S, U[i])
            u[i] = tau[self.idx[i]] - ca.dot(S, pA[i])
            par = self.parents[i]
            if par > 0:
                Ia = IA[i] - Dinv[i] * ca.mtimes(U[i], U[i].T)
                pa = pA[i] + ca.mtimes(Ia, c[i]) + U[i] * (u[i] * Dinv[i])
                IA[par] = IA[par] + ca.mtimes([X[i].T, Ia, X[i]])
                pA[par] = pA[par] + ca.mtimes(X[i].T, pa)
        acc = [self._gravity_motion().vec()]
        qdd = [None] * self.nv
        for i in range(1, self.nj):
            S = SX(self._S_vec(i))
            ai = ca.mtimes(X[i], acc[self.parents[i]]) + c[i]
            qdd_i = (u[i] - ca.dot(U[i], ai)) * Dinv[i]
            qdd[self.idx[i]] = qdd_i
            acc.append(ai + S * qdd_i)
        return ca.vertcat(*qdd)

    def crba_expr(self, q) -> SX:
        """Joint-space inertia matrix by composite rigid bodies (symmetric, full)."""
        liMi = self.joint_placements(q)
        X = [None] + [liMi[i].act_inv_matrix() for i in range(1, self.nj)]
        Ic = [None] + [SX(_inertia_matrix(self.model.inertias[i])) for i in range(1, self.nj)]
        M = SX.zeros(self.nv, self.nv)
        for i in range(self.nj - 1, 0, -1):
            F = ca.mtimes(Ic[i], SX(self._S_vec(i)))
            ii = self.idx[i]
            M[ii, ii] = ca.dot(SX(self._S_vec(i)), F)
            j = i
            while self.parents[j] > 0:
                F = ca.mtimes(X[j].T, F)
                j = self.parents[j]
                M[self.idx[j], ii] = M[ii, self.idx[j]] = ca.dot(SX(self._S_vec(j)), F)
            par = self.parents[i]
            if par > 0:
                Ic[par] = Ic[par] + ca.mtimes([X[i].T, Ic[i], X[i]])
        return M

    def points_expr(self, q, v, joint_ids: Sequence[int], local_points: np.ndarray):
        """World positions and velocities (3, K) of K body-fixed points.

        ``joint_ids[k]`` is the joint carrying point k, ``local_points[:, k]`` its coordinates in
        that joint's frame [m].  Velocity = oR_i (v_i + w_i x r)."""
        local_points = np.asarray(local_points, float).reshape(3, -1)
        liMi = self.joint_placements(q)
        oMi = self.world_placements(q, liMi)
        vel = self.body_velocities(q, v, liMi)
        pos, pvel = [], []
        for k, j in enumerate(joint_ids):
            r = SX(local_points[:, k])
            pos.append(oMi[j].act_point(r))
            pvel.append(ca.mtimes(oMi[j].R, vel[j].v + ca.cross(vel[j].w, r)))
        return ca.horzcat(*pos), ca.horzcat(*pvel)

    def fext_from_point_forces(self, q, joint_ids: Sequence[int], local_points: np.ndarray, forces: SX) -> SX:
        """Local-frame spatial forces (6, njoints-1) of world forces (3, K) applied at body-fixed points.

        A world force F at local point r of joint i is, in i's frame, (R^T F, r x R^T F) - the
        ``fext`` argument of rnea/aba.  Points on the same joint are summed."""
        local_points = np.asarray(local_points, float).reshape(3, -1)
        oMi = self.world_placements(q)
        cols = [SX.zeros(6) for _ in range(self.nj - 1)]
        for k, j in enumerate(joint_ids):
            f_local = ca.mtimes(oMi[j].R.T, forces[:, k])
            r = SX(local_points[:, k])
            cols[j - 1] = cols[j - 1] + ca.vertcat(f_local, ca.cross(r, f_local))
        return ca.horzcat(*cols)

    def energy_expr(self, q, v):
        liMi = self.joint_placements(q)
        oMi = self.world_placements(q, liMi)
        vel = self.body_velocities(q, v, liMi)
        g = SX(np.asarray(self.model.gravity.linear, float))
        T, V = SX(0), SX(0)
        for i in range(1, self.nj):
            inertia = self.model.inertias[i]
            T = T + 0.5 * ca.dot(vel[i].vec(), _inertia_times(inertia, vel[i]).vec())
            c_world = oMi[i].act_point(SX(np.asarray(inertia.lever, float)))
            V = V - float(inertia.mass) * ca.dot(g, c_world)
        return T, V

    def com_expr(self, q):
        oMi = self.world_placements(q)
        total = sum(float(self.model.inertias[i].mass) for i in range(1, self.nj))
        c = SX.zeros(3)
        for i in range(1, self.nj):
            inertia = self.model.inertias[i]
            c = c + float(inertia.mass) * oMi[i].act_point(SX(np.asarray(inertia.lever, float)))
        return c / total

    # -------------------------------------------------------------------------- named functions
    @cached_property
    def rnea(self) -> ca.Function:
        tau = self.rnea_expr(self.q, self.v, self.a, self.fext)
        return ca.Function("rnea", [self.q, self.v, self.a, self.fext], [tau],
                           ["q", "v", "a", "fext"], ["tau"])

    @cached_property
    def aba(self) -> ca.Function:
        acc = self.aba_expr(self.q, self.v, self.tau, self.fext)
        return ca.Function("aba", [self.q, self.v, self.tau, self.fext], [acc],
                           ["q", "v", "tau", "fext"], ["a"])

    @cached_property
    def crba(self) -> ca.Function:
        return ca.Function("crba", [self.q], [self.crba_expr(self.q)], ["q"], ["M"])

    @cached_property
    def energy(self) -> ca.Function:
        T, V = self.energy_expr(self.q, self.v)
        return ca.Function("energy", [self.q, self.v], [T, V], ["q", "v"], ["kinetic", "potential"])

    @cached_property
    def com(self) -> ca.Function:
        return ca.Function("com", [self.q], [self.com_expr(self.q)], ["q"], ["com"])

    def point_kinematics(self, joint_ids: Sequence[int], local_points: np.ndarray,
                         name: str = "points") -> ca.Function:
        """``name(q, v) -> (pos (3,K), vel (3,K))`` for body-fixed points (see :meth:`points_expr`)."""
        pos, vel = self.points_expr(self.q, self.v, joint_ids, local_points)
        return ca.Function(name, [self.q, self.v], [pos, vel], ["q", "v"], ["pos", "vel"])
