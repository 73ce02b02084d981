"""The subject-scaled model: anthropometric scaling, the .osim reader, URDF round trip."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from slipocp.config import load_subject
from slipocp.conventions import COORDINATES
from slipocp.model.dynamics import SymbolicDynamics
from slipocp.model.from_osim import from_osim
from slipocp.model.planar import assemble, build_model
from slipocp.model.skeleton import GENERIC_MASS_KG, anthropometric_skeleton
from slipocp.model.urdf import load_urdf, to_urdf


def test_coordinates_and_joint_types():
    pm = assemble(anthropometric_skeleton(69.0, 1.70))
    m = pm.model
    assert m.nq == m.nv == 12
    assert tuple(m.names[1:]) == COORDINATES
    kinds = {m.names[j]: m.joints[j].shortname() for j in range(1, m.njoints)}
    assert kinds.pop("pelvis_tx") == "JointModelPX" and kinds.pop("pelvis_ty") == "JointModelPY"
    assert set(kinds.values()) == {"JointModelRZ"}
    assert np.allclose(m.gravity.linear, [0, -9.80665, 0])


def test_scaling_lengths_with_height_and_masses_with_mass():
    a = assemble(anthropometric_skeleton(69.0, 1.70))
    b = assemble(anthropometric_skeleton(2 * 69.0, 2 * 1.70))
    assert b.total_mass == pytest.approx(2 * a.total_mass)
    shank_a = a.skeleton.joints["ankle_angle_l"][2]
    shank_b = b.skeleton.joints["ankle_angle_l"][2]
    assert np.allclose(shank_b, 2 * shank_a)
    ia = a.model.inertias[a.joint_of["femur_l"]].inertia
    ib = b.model.inertias[b.joint_of["femur_l"]].inertia
    assert np.allclose(ib, 8 * ia)  # mass x length^2
    # the generic model itself is reproduced at 75.16 kg, 1.80 m: OpenSim gait2392's femur_r <mass>
    # is 9.3014 kg (Anderson & Pandy 1999 as scaled in gait2392_simbody.osim)
    g = assemble(anthropometric_skeleton(GENERIC_MASS_KG, 1.80))
    assert g.model.inertias[g.joint_of["femur_r"]].mass == pytest.approx(9.3014)


def test_rearfoot_merges_talus_and_calcaneus():
    pm = assemble(anthropometric_skeleton(GENERIC_MASS_KG, 1.80))
    assert pm.model.inertias[pm.joint_of["calcn_r"]].mass == pytest.approx(1.35)
    # MTP joint lies ahead of the ankle by the subtalar + mtp offsets of gait2392
    assert pm.mtp_location["r"][0] == pytest.approx(-0.04877 + 0.1788)


def test_osim_subject01(shared_data):
    skel = from_osim(shared_data / "subject01.osim")
    pm = assemble(skel)
    assert pm.total_mass == pytest.approx(72.6, abs=0.1)
    # segment lengths of the scaled model (knee translation frozen at 0 deg); the numbers are
    # subject01.osim's own: knee_r's tibia translation splines at 0 deg put the knee 0.4541 m below the
    # hip; ankle_r's tibia_r_offset is (0, -0.425065, 0); torso <mass> 33.068454565 kg
    thigh = np.linalg.norm(skel.joints["knee_angle_r"][2][:2])
    shank = np.linalg.norm(skel.joints["ankle_angle_r"][2][:2])
    assert thigh == pytest.approx(0.4541, abs=2e-3)
    assert shank == pytest.approx(0.42507, abs=1e-5)
    assert pm.model.inertias[pm.joint_of["torso"]].mass == pytest.approx(33.0685, abs=1e-3)


def _name_perm(m_from, m_to):
    """Index map from one model's q to another's by joint name."""
    return [m_to.joints[m_to.getJointId(m_from.names[j])].idx_q for j in range(1, m_from.njoints)]


def test_urdf_round_trip(tmp_path):
    pm = assemble(anthropometric_skeleton(69.0, 1.70))
    path = tmp_path / "s1.urdf"
    path.write_text(to_urdf(pm))
    m2 = load_urdf(path)
    m1 = pm.model
    assert m2.nq == m1.nq
    assert sorted(m2.inertias[i].mass for i in range(m2.njoints)) == pytest.approx(
        sorted(m1.inertias[i].mass for i in range(m1.njoints)), abs=1e-12)
    perm = _name_perm(m1, m2)
    d1, d2 = m1.createData(), m2.createData()
    rng = np.random.default_rng(0)
    for _ in range(50):
        q, v, a = (rng.standard_normal(12) for _ in range(3))
        q2, v2, a2 = np.zeros(12), np.zeros(12), np.zeros(12)
        q2[perm], v2[perm], a2[perm] = q, v, a
        t1 = pin.rnea(m1, d1, q, v, a)
        t2 = pin.rnea(m2, d2, q2, v2, a2)[perm]
        assert np.abs(t1 - t2).max() < 1e-9
    # and the URDF model works with the symbolic dynamics too
    assert SymbolicDynamics(m2).nq == 12


def test_shipped_subjects_build(root):
    for name, mass in (("subject1", 69.0), ("subject2", 55.0)):
        subject = load_subject(root / "subjects" / f"{name}.yaml", check_files=False)
        assert build_model(subject).total_mass == pytest.approx(mass)
