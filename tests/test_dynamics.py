"""Symbolic (CasADi SX) dynamics against Pinocchio's C++ numerics, and physics checks.

Acceptance of the foundation issue: rnea, aba, crba, point positions and velocities agree with
Pinocchio to <= 1e-9 absolute at >= 100 random states, for the slipocp model and for
Pinocchio's sample manipulator (joints about x and y, proving the transcription is generic).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from slipocp.model.dynamics import SymbolicDynamics
from slipocp.model.planar import assemble
from slipocp.model.skeleton import anthropometric_skeleton

N_STATES = 100
TOL = 1e-9


def _slipocp_model():
    return assemble(anthropometric_skeleton(69.0, 1.70)).model


def _manipulator():
    m = pin.buildSampleModelManipulator()
    assert {m.joints[i].shortname() for i in range(1, m.njoints)} >= {"JointModelRX", "JointModelRY"}
    return m


def _unaligned():
    """A chain with arbitrary-axis revolute and prismatic joints."""
    rng = np.random.default_rng(7)
    m = pin.Model()
    parent = 0
    for k in range(5):
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        jm = pin.JointModelRevoluteUnaligned(axis) if k % 2 == 0 else pin.JointModelPrismaticUnaligned(axis)
        placement = pin.SE3(pin.exp3(rng.standard_normal(3)), rng.standard_normal(3) * 0.3)
        parent = m.addJoint(parent, jm, placement, f"j{k}")
        m.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    return m


MODELS = {"slipocp": _slipocp_model, "manipulator": _manipulator, "unaligned": _unaligned}


@pytest.fixture(scope="module", params=list(MODELS))
def case(request):
    model = MODELS[request.param]()
    return model, SymbolicDynamics(model)


def _states(model, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(N_STATES):
        q = rng.uniform(-np.pi, np.pi, model.nq)
        v = rng.standard_normal(model.nv) * 3
        a = rng.standard_normal(model.nv) * 10
        tau = rng.standard_normal(model.nv) * 50
        F = rng.standard_normal((6, model.njoints - 1)) * 30
        yield q, v, a, tau, F


def _fext(F):
    return [pin.Force.Zero()] + [pin.Force(F[:, i]) for i in range(F.shape[1])]


def test_rnea_matches_pinocchio(case):
    model, sd = case
    data = model.createData()
    err = max(np.abs(pin.rnea(model, data, q, v, a, _fext(F)) - np.asarray(sd.rnea(q, v, a, F)).ravel()).max()
              for q, v, a, _, F in _states(model))
    assert err <= TOL


def test_aba_matches_pinocchio(case):
    model, sd = case
    data = model.createData()
    err = 0.0
    for q, v, _, tau, F in _states(model, 1):
        ref = pin.aba(model, data, q, v, tau, _fext(F))
        err = max(err, np.abs(ref - np.asarray(sd.aba(q, v, tau, F)).ravel()).max())
    assert err <= TOL


def test_crba_matches_pinocchio(case):
    model, sd = case
    data = model.createData()
    err = 0.0
    for q, *_ in _states(model, 2):
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        err = max(err, np.abs(M - np.asarray(sd.crba(q))).max())
    assert err <= TOL


def test_points_match_pinocchio_frames(case):
    model, sd = case
    rng = np.random.default_rng(3)
    joints = rng.integers(1, model.njoints, size=12)
    points = rng.standard_normal((3, 12)) * 0.2
    fmodel = model.copy()
    fids = [fmodel.addFrame(pin.Frame(f"p{k}", int(j), 0, pin.SE3(np.eye(3), points[:, k]), pin.OP_FRAME))
            for k, j in enumerate(joints)]
    data = fmodel.createData()
    fn = sd.point_kinematics(joints, points)
    err_p = err_v = 0.0
    for q, v, *_ in _states(model, 4):
        pin.forwardKinematics(fmodel, data, q, v)
        pin.updateFramePlacements(fmodel, data)
        pos, vel = (np.asarray(x) for x in fn(q, v))
        for k, fid in enumerate(fids):
            err_p = max(err_p, np.abs(data.oMf[fid].translation - pos[:, k]).max())
            ref_v = pin.getFrameVelocity(fmodel, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
            err_v = max(err_v, np.abs(ref_v - vel[:, k]).max())
    assert err_p <= TOL and err_v <= TOL


def test_point_forces_equal_jacobian_transpose(case):
    """fext built from world point forces gives the generalized force J^T F (virtual work)."""
    model, sd = case
    import casadi as ca

    rng = np.random.default_rng(5)
    joints = rng.integers(1, model.njoints, size=4)
    points = rng.standard_normal((3, 4)) * 0.2
    F = ca.SX.sym("F", 3, 4)
    fext = sd.fext_from_point_forces(sd.q, joints, points, F)
    zero = np.zeros(model.nv)
    tau_c = sd.rnea_expr(sd.q, ca.SX(zero), ca.SX(zero), fext) - sd.rnea_expr(sd.q, ca.SX(zero), ca.SX(zero))
    pos, _ = sd.points_expr(sd.q, sd.v, joints, points)
    jt = ca.mtimes(ca.jacobian(ca.vec(pos), sd.q).T, ca.vec(F))
    f = ca.Function("chk", [sd.q, F], [tau_c + jt])  # rnea subtracts J^T F
    for q, *_ in list(_states(model, 6))[:20]:
        assert np.abs(np.asarray(f(q, rng.standard_normal((3, 4))))).max() < 1e-9


def test_energy_and_com_match_pinocchio(case):
    model, sd = case
    data = model.createData()
    for q, v, *_ in list(_states(model, 8))[:20]:
        T, V = (float(x) for x in sd.energy(q, v))
        assert abs(T - pin.computeKineticEnergy(model, data, q, v)) < TOL
        assert abs(V - pin.computePotentialEnergy(model, data, q)) < TOL
        assert np.abs(np.asarray(sd.com(q)).ravel() - pin.centerOfMass(model, data, q)).max() < TOL


def test_total_mass_and_com_are_sums_over_bodies():
    pm = assemble(anthropometric_skeleton(69.0, 1.70))
    model, sd = pm.model, SymbolicDynamics(pm.model)
    masses = [model.inertias[i].mass for i in range(1, model.njoints)]
    assert sum(masses) == pytest.approx(69.0, abs=1e-9)
    assert sum(m > 0 for m in masses) == 10  # the paper's ten segments; two massless translation bodies
    data = model.createData()
    q = np.random.default_rng(0).uniform(-1, 1, model.nq)
    pin.forwardKinematics(model, data, q)
    by_hand = sum(model.inertias[i].mass * data.oMi[i].act(model.inertias[i].lever)
                  for i in range(1, model.njoints)) / sum(masses)
    assert np.abs(np.asarray(sd.com(q)).ravel() - by_hand).max() < 1e-12


def test_free_motion_conserves_energy():
    """No contact, tau = 0: total energy over 1 s constant to 1e-6 relative (tight-tolerance DOP853)."""
    model = _slipocp_model()
    sd = SymbolicDynamics(model)
    rng = np.random.default_rng(11)
    q0 = rng.uniform(-0.5, 0.5, model.nq)
    q0[1] = 1.0
    v0 = rng.standard_normal(model.nv)
    zero_tau = np.zeros(model.nv)
    zero_f = np.zeros((6, model.njoints - 1))

    def rhs(_, x):
        q, v = x[: model.nq], x[model.nq:]
        return np.concatenate([v, np.asarray(sd.aba(q, v, zero_tau, zero_f)).ravel()])

    sol = solve_ivp(rhs, (0.0, 1.0), np.concatenate([q0, v0]), method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=False, t_eval=np.linspace(0, 1, 21))
    assert sol.success
    energies = np.array([sum(float(e) for e in sd.energy(x[: model.nq], x[model.nq:])) for x in sol.y.T])
    T0 = float(sd.energy(q0, v0)[0])
    scale = max(abs(energies[0]), T0)
    assert np.abs(energies - energies[0]).max() / scale < 1e-6
    assert np.ptp(sol.y[1]) > 1.0  # it really fell (gravity acts along -y)
