"""The .osim export (issue 18 item 2) and OpenSim as an independent reference (item 3).

OpenSim runs in a child process (slipocp/checks/opensim_worker.py: the opensim wheel's bundled libcasadi
clashes with the casadi wheel in one process), so this module never imports opensim itself:
``pytest.importorskip("opensim")`` would load it into the test process and break every later test
that imports casadi.  Without opensim the OpenSim tests skip with one line.
"""
from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from slipocp.checks.opensim import ID_TOLERANCE_NM, opensim_available
from slipocp.config import load_run_config, load_subject
from slipocp.errors import InputError
from slipocp.model.from_osim import from_osim
from slipocp.model.planar import assemble, build_model
from slipocp.model.to_osim import write_osim

needs_opensim = pytest.mark.skipif(not opensim_available(), reason="opensim not installed (pip install 'slipocp[opensim]')")


@pytest.fixture(scope="module")
def subject1(root):
    from slipocp.data import extract_window, load_trial
    from slipocp.model.planar import foot_x_function
    from slipocp.model.plant import Plant

    subject, problem = load_run_config(root / "subjects" / "subject1.yaml", [])
    plant = Plant(subject, problem.controls.joints)
    fx = foot_x_function(plant.pm)
    window = extract_window(load_trial(subject, fx), subject, fx)
    return plant, window


def _same_pinocchio_model(a, b):
    assert a.model.names.tolist() == b.model.names.tolist()
    for j in range(1, a.model.njoints):
        ia, ib = a.model.inertias[j], b.model.inertias[j]
        assert ia.mass == pytest.approx(ib.mass, abs=1e-12)
        assert np.allclose(ia.lever, ib.lever, atol=1e-12) and np.allclose(ia.inertia, ib.inertia, atol=1e-12)
        assert np.allclose(a.model.jointPlacements[j].translation, b.model.jointPlacements[j].translation, atol=1e-12)
        assert a.model.parents[j] == b.model.parents[j]
    assert np.allclose(a.model.lowerPositionLimit, b.model.lowerPositionLimit)
    assert np.allclose(a.model.upperPositionLimit, b.model.upperPositionLimit)
    assert np.allclose(a.calcn_origin["l"], b.calcn_origin["l"]) and np.allclose(a.mtp_location["r"], b.mtp_location["r"])


@pytest.mark.parametrize("name", ["subject1", "subject2"])
def test_export_reads_back_into_the_same_pinocchio_model(root, tmp_path, name):
    """Our own .osim reader (model.from_osim) turns the export into the identical Pinocchio model:
    same bodies, joint locations, masses, inertias, coordinate names and ranges."""
    pm = build_model(load_subject(root / "subjects" / f"{name}.yaml", check_files=False))
    path = write_osim(pm, tmp_path / f"{name}.osim")
    back = assemble(from_osim(path))
    _same_pinocchio_model(pm, back)
    assert set(back.skeleton.osim_coordinates) == set(pm.coordinate_names)
    assert all(ours == theirs for ours, (_, theirs) in back.skeleton.osim_coordinates.items())


def test_export_has_gait10dof18musc_layout(root, tmp_path):
    """Body names the run folder's grf.xml applies loads to (calcn_*), and joint types."""
    pm = build_model(load_subject(root / "subjects" / "subject1.yaml", check_files=False))
    doc = ET.parse(write_osim(pm, tmp_path / "m.osim")).getroot()
    bodies = {b.get("name") for b in doc.iter("Body")}
    assert {"calcn_l", "calcn_r", "talus_l", "toes_r", "torso", "pelvis"} <= bodies and len(bodies) == 12
    joints = {j.get("name"): j.tag for j in doc.find(".//JointSet/objects")}
    assert joints["ground_pelvis"] == "CustomJoint" and joints["subtalar_l"] == "WeldJoint"
    assert joints["knee_r"] == "PinJoint" and joints["mtp_l"] == "PinJoint"


def test_cli_writes_osim_and_refuses_bad_names(root, tmp_path):
    subj = str(root / "subjects" / "subject1.yaml")
    ok = subprocess.run([sys.executable, "-m", "slipocp", "model", subj, "--osim", str(tmp_path / "s.osim")],
                        capture_output=True, text=True, cwd=root)
    assert ok.returncode == 0, ok.stderr
    doc = ET.parse(tmp_path / "s.osim").getroot()
    assert len(list(doc.iter("Marker"))) > 10           # the contact elements as markers
    for bad in (tmp_path / "s.txt", tmp_path / "s.osim"):  # wrong extension; exists without --force
        proc = subprocess.run([sys.executable, "-m", "slipocp", "model", subj, "--osim", str(bad)],
                              capture_output=True, text=True, cwd=root)
        assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert "Traceback" not in proc.stderr and "--osim" in proc.stderr
    with pytest.raises(InputError):
        write_osim(build_model(load_subject(subj, check_files=False)), tmp_path)


@needs_opensim
def test_opensim_loads_the_export_with_the_same_model(subject1, tmp_path):
    """OpenSim's total mass, coordinates and ranges, and its body origins and contact-element markers
    in ground at random poses (= segment lengths and element placement) equal slipocp's."""
    from slipocp.checks.opensim import round_trip

    plant, _ = subject1
    path = write_osim(plant.pm, tmp_path / "s1.osim", feet=plant.feet)
    rt = round_trip(plant.pm, path, plant.feet, n_poses=4, seed=3)
    assert rt["mass_kg"]["opensim"] == pytest.approx(rt["mass_kg"]["slipocp"], rel=1e-12)
    assert rt["coordinates"] == sorted(plant.pm.coordinate_names)
    assert rt["range_max_abs_diff"] < 1e-12
    assert rt["body_origin_max_m"] < 1e-12 and rt["marker_max_m"] < 1e-12
    assert rt["markers"] == sum(len(f.joint_ids) for f in plant.feet.values())
    assert rt["gravity"] == pytest.approx([0.0, -9.80665, 0.0])


def _window_motion(plant, window, n=20):
    from slipocp.checks.opensim import motion_of_window, stack

    t, *named = motion_of_window(window, n)
    return (t, *(stack(plant.pm, x, len(t)) for x in named))


@needs_opensim
def test_opensim_inverse_dynamics_matches_pinocchio_on_the_export(subject1, tmp_path):
    """OpenSim's InverseDynamicsSolver on the exported model with the contact GRF as grf.mot + grf.xml
    reproduces slipocp's RNEA on every joint to 1e-3 N m; the MTP joints differ exactly by the toe
    elements' forces, which grf.xml puts on calcn (agreement again when slipocp does the same)."""
    from slipocp.checks.opensim import compare_inverse_dynamics

    plant, window = subject1
    t, q, v, a = _window_motion(plant, window)
    res = compare_inverse_dynamics(plant, write_osim(plant.pm, tmp_path / "s1.osim"), t, q, v, a)
    assert res["peak_normal_N"] > 300 and not res["missing_in_opensim"]
    print("\nOpenSim ID vs slipocp RNEA, exported subject1 (max |diff| N m):",
          {n: f"{j['max_abs_diff']:.1e}" for n, j in res["joints"].items()})
    for name, j in res["joints"].items():
        if name.startswith("mtp"):
            assert j["max_abs_diff_grf_on_calcn"] < ID_TOLERANCE_NM
        else:
            assert j["max_abs_diff"] < ID_TOLERANCE_NM, name
    assert res["joints"]["hip_flexion_l"]["peak_abs"] > 50       # a real load, not zeros on both sides


@needs_opensim
def test_opensim_inverse_dynamics_on_shared_subject01(root, shared_data, tmp_path):
    """On the shared subject01.osim itself (MTP welded: held at 0, as in its IK data): with the knee
    translation splines frozen at 0 deg - our model's one simplification of it - OpenSim agrees to
    1e-3 N m; the original model's splines move the tibia with knee flexion, so its moments differ,
    below the trunk only, and the difference is printed per joint."""
    from slipocp.checks.opensim import (
        compare_inverse_dynamics,
        freeze_knee_translations,
    )
    from slipocp.data import extract_window, load_trial
    from slipocp.model.planar import foot_x_function
    from slipocp.model.plant import Plant

    subject, problem = load_run_config(root / "subjects" / "opensim_subject01.yaml", [])
    plant = Plant(subject, problem.controls.joints)
    fx = foot_x_function(plant.pm)
    window = extract_window(load_trial(subject, fx), subject, fx)
    t, q, v, a = _window_motion(plant, window)
    assert np.all(q[plant.idx("mtp_angle_l")] == 0)
    osim = shared_data / "subject01.osim"
    frozen = compare_inverse_dynamics(plant, freeze_knee_translations(osim, tmp_path / "frozen.osim"), t, q, v, a)
    assert frozen["missing_in_opensim"] == ["mtp_angle_r", "mtp_angle_l"]
    assert max(j["max_abs_diff"] for j in frozen["joints"].values()) < ID_TOLERANCE_NM
    orig = compare_inverse_dynamics(plant, osim, t, q, v, a)
    print("\nOpenSim ID on subject01.osim vs slipocp, max |diff| / RMS (N m):",
          {n: f"{j['max_abs_diff']:.2f}/{j['rms_diff']:.2f}" for n, j in orig["joints"].items()})
    assert orig["joints"]["lumbar_extension"]["max_abs_diff"] < ID_TOLERANCE_NM
    assert max(orig["joints"][f"knee_angle_{s}"]["max_abs_diff"] for s in "lr") > 0.1


@needs_opensim
def test_opensim_inverse_dynamics_tool_on_run_files(subject1, tmp_path):
    """End to end as in the GUI: the InverseDynamicsTool on model.osim + a 1 kHz kinematics .mot +
    grf.mot through grf.xml (the files a run folder and a sweep's motions/ hold) gives slipocp's RNEA on
    the same files within 2 N m (N for the pelvis translations) away from the spline ends: what remains
    is the difference of the two splines' second derivatives (OpenSim: quintic GCV; slipocp: cubic)."""
    from slipocp.checks.opensim import compare_motion_files
    from slipocp.conventions import TRANSLATIONS
    from slipocp.formats.external_loads import grf_columns
    from slipocp.formats.sto import write_sto

    plant, window = subject1
    t, q, v, _ = _window_motion(plant, window, n=191)
    names = plant.pm.coordinate_names
    write_sto(tmp_path / "kinematics.mot", t, {n: q[plant.idx(n)] for n in names}, name="kinematics",
              in_degrees=True, angle_columns=[n for n in names if n not in TRANSLATIONS])
    _, grf, cop = (np.asarray(x) for x in plant.contact(None).forces.map(len(t))(q, v, np.ones((2, len(t)))))
    write_sto(tmp_path / "grf.mot", t, grf_columns(grf, cop, plant.subject.contact.floor_height_m), name="grf",
              in_degrees=False)
    osim = write_osim(plant.pm, tmp_path / "model.osim", feet=plant.feet)
    res = compare_motion_files(plant, osim, tmp_path / "kinematics.mot", tmp_path / "grf.mot")
    print("\nInverseDynamicsTool on files vs slipocp RNEA, interior max |diff| (N m):",
          {n: f"{j['max_abs_diff']:.2f}" for n, j in res["joints"].items()})
    assert set(res["joints"]) == set(names)
    assert max(j["max_abs_diff"] for j in res["joints"].values()) < 2.0
    assert res["joints"]["hip_flexion_l"]["peak_abs"] > 50


@pytest.mark.slow
def test_solved_run_folder_holds_its_model(real_runs):
    """`solve` writes model.osim into the run folder: the run's own model, so the folder opens in OpenSim."""
    r = real_runs(89)
    path = r["run"] / "model.osim"
    assert path.is_file()
    _same_pinocchio_model(r["prep"].plant.pm, assemble(from_osim(path)))
    doc = ET.parse(path).getroot()
    assert len(list(doc.iter("Marker"))) == sum(len(f.joint_ids) for f in r["prep"].plant.feet.values())
