"""Issue 28 part A: 3-D OpenSim models (gait2354, Rajagopal 2016) read into the planar model, their sign
conventions, and the init/inspect items.

Known answers used: OpenSim's own forward kinematics (child process); the planar and the 3-D gait2354
model of the same subject (same segment lengths and masses); the whole body's mass, COM and inertia,
which lumping must conserve; a Rajagopal-model trial made from the planar subject01 IK
(tests/lab_trials.py), which must read back as the original.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from lab_trials import GAIT2354, RAJAGOPAL, RAJAGOPAL_COORDINATES, SUBJECT01, rajagopal_trial
from slipocp.checks.opensim import opensim_available, run_worker
from slipocp.config import load_subject
from slipocp.data import extract_window, load_trial
from slipocp.errors import InputError
from slipocp.formats.kinematics import coordinate_columns, kinematics_to_si, select_columns
from slipocp.formats.osim import read_osim, simm_spline_at
from slipocp.formats.sto import read_sto
from slipocp.model.from_osim import from_osim
from slipocp.model.planar import assemble, build_model, foot_x_function
from slipocp.model.projection import project
from slipocp.results import RunFolder

ROOT = Path(__file__).resolve().parents[1]
PLANAR_OSIM = SUBJECT01 / "subject01.osim"
G2354_OSIM = GAIT2354 / "subject01_simbody.osim"
SHORT = ["--set", "mesh.intervals=20", "--set", "contact.elements_per_foot=15", "--set", "contact.spacing_m=0.04"]

pytestmark = pytest.mark.skipif(not (G2354_OSIM.exists() and RAJAGOPAL.exists() and PLANAR_OSIM.exists()),
                                reason="../shared/data (subject01, gait2354, Rajagopal) not available")


def _run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "slipocp", *map(str, args)], capture_output=True, text=True, cwd=cwd)


@pytest.fixture(scope="module")
def raj(tmp_path_factory):
    """The Rajagopal-model trial of subject01 (scaled model, OpenSim 4 IK with the knee flexion-positive)."""
    return rajagopal_trial(tmp_path_factory.mktemp("rajagopal"))


def _init(tmp_path: Path, name: str, osim, ik, grf, xml, *extra) -> Path:
    out = tmp_path / f"{name}.yaml"
    proc = _run("init", "--osim", osim, "--ik", ik, "--grf", grf, "--external-loads", xml, "--out", out, *extra)
    assert proc.returncode == 0, proc.stderr
    return out


# ------------------------------------------------------------------------------------------ the document
def test_simm_spline_is_the_fmm_spline():
    """OpenSim's SimmSpline (Forsythe-Malcolm-Moler end conditions) reproduces a cubic exactly, which a
    natural spline does not; outside the knots it extrapolates with the end slope."""
    xs = np.array([-1.0, -0.4, 0.1, 0.5, 1.2, 2.0])
    f = lambda x: x ** 3 - 2 * x ** 2 + 0.5 * x - 1  # noqa: E731
    for x in np.linspace(-1.0, 2.0, 31):
        assert simm_spline_at(xs, f(xs), x) == pytest.approx(f(x), abs=1e-12)
    slope = 3 * 2.0 ** 2 - 4 * 2.0 + 0.5
    assert simm_spline_at(xs, f(xs), 2.5) == pytest.approx(f(2.0) + 0.5 * slope, abs=1e-9)


@pytest.mark.skipif(not opensim_available(), reason="opensim not installed")
@pytest.mark.parametrize("osim", [PLANAR_OSIM, G2354_OSIM, RAJAGOPAL], ids=["gait10dof", "gait2354", "rajagopal"])
def test_forward_kinematics_is_opensims(osim):
    """Every body's origin and orientation in ground, at random poses of every coordinate (spline-coupled
    knee translations, rotated walker_knee frames, the patella coupler, arms), equal OpenSim's."""
    doc = read_osim(osim)
    rng = np.random.default_rng(3)
    poses = [doc.reference_values({n: float(rng.uniform(max(c.range[0], -1.0), min(c.range[1], 1.0)))
                                   for n, c in doc.coordinates.items()}) for _ in range(4)]
    theirs = run_worker({"kind": "facts", "osim": str(osim), "poses": poses})
    assert theirs["total_mass"] == pytest.approx(sum(b.mass for b in doc.bodies.values()), rel=1e-12)
    for pose, their in zip(poses, theirs["poses"]):
        ours = doc.poses(pose)
        for body, p in their["body_origins"].items():
            np.testing.assert_allclose(ours[body][1], p, atol=1e-12)
            np.testing.assert_allclose(ours[body][0], their["body_rotations"][body], atol=1e-12)


# ------------------------------------------------------------------------------------------ the reduction
def test_same_subject_planar_and_3d_models_give_the_same_planar_model():
    """gait2354 (3-D, 23 DOF, oblique ankle/MTP axes) and the planar gait10dof model of subject01: same
    joint centres and masses; what the 3-D one drops is listed; the knee's frozen translations are said."""
    planar, three = from_osim(PLANAR_OSIM), from_osim(G2354_OSIM)
    for coord, (parent, child, loc) in planar.joints.items():
        assert three.joints[coord][:2] == (parent, child)
        np.testing.assert_allclose(three.joints[coord][2], loc, atol=2e-6)
    for name, seg in planar.segments.items():
        assert three.segments[name].mass == pytest.approx(seg.mass, rel=1e-9)
        np.testing.assert_allclose(three.segments[name].com, seg.com, atol=1e-6)
    assert planar.sagittal_only and not three.sagittal_only
    assert set(three.signs.values()) == {1.0}
    assert {c for c, why in three.dropped.items() if why.startswith("not sagittal")} == {
        "pelvis_list", "pelvis_rotation", "pelvis_tz", "hip_adduction_r", "hip_rotation_r", "hip_adduction_l",
        "hip_rotation_l", "subtalar_angle_r", "subtalar_angle_l", "lumbar_bending", "lumbar_rotation"}
    assert 11 < three.axis_tilt_deg["ankle_angle_r"] < 13 and 35 < three.axis_tilt_deg["mtp_angle_r"] < 37
    assert any("knee_r: coupled translations frozen" in n for n in three.notes)


def _whole_body(doc):
    """Mass, COM and inertia about the COM of every body of the model in its reference pose (ground axes)."""
    from slipocp.model.from_osim import chain_bodies, reference_values
    poses = doc.poses(reference_values(doc, chain_bodies(doc)))
    m = sum(b.mass for b in doc.bodies.values())
    c = sum(b.mass * (poses[n][0] @ b.com + poses[n][1]) for n, b in doc.bodies.items()) / m
    inertia = np.zeros((3, 3))
    for n, b in doc.bodies.items():
        r, p = poses[n]
        d = r @ b.com + p - c
        inertia += r @ b.inertia @ r.T + b.mass * (d @ d * np.eye(3) - np.outer(d, d))
    return m, c, inertia


def test_rajagopal_reduction_conserves_the_body_and_maps_the_knee_sign():
    """Rajagopal 2016: rotated knee frames read, knee flexion-positive mapped with sign -1, arms lumped into
    the torso and the patella into the femur - the whole body's mass, COM and sagittal inertia unchanged."""
    doc = read_osim(RAJAGOPAL)
    skel = from_osim(RAJAGOPAL)
    for ours, (joint, coord, sign) in RAJAGOPAL_COORDINATES.items():
        assert skel.osim_coordinates[ours] == (joint, coord) and skel.signs[ours] == sign
    assert skel.limits["knee_angle_r"] == pytest.approx((-2.0944, 0.0))
    arms = sum(doc.bodies[f"{b}_{s}"].mass for b in ("humerus", "ulna", "radius", "hand") for s in "rl")
    assert skel.segments["torso"].mass == pytest.approx(doc.bodies["torso"].mass + arms)
    assert skel.segments["femur_r"].mass == pytest.approx(doc.bodies["femur_r"].mass + doc.bodies["patella_r"].mass)
    assert skel.dropped["knee_angle_r_beta"].startswith("coupled to knee_angle_r")
    assert skel.dropped["mtp_angle_r"].startswith("locked") and "lumped into torso" in skel.dropped["arm_flex_r"]
    pm = assemble(skel)
    data = pm.model.createData()
    q = pin.neutral(pm.model)
    m, c, inertia = _whole_body(doc)
    assert pm.total_mass == pytest.approx(m, rel=1e-12)
    np.testing.assert_allclose(pin.centerOfMass(pm.model, data, q)[:2], c[:2], atol=1e-12)
    pin.ccrba(pm.model, data, q, np.zeros(pm.model.nv))
    izz_com = data.Ig.inertia[2, 2]
    assert izz_com == pytest.approx(inertia[2, 2], rel=1e-10)


@pytest.mark.parametrize("osim", [G2354_OSIM, RAJAGOPAL], ids=["gait2354", "rajagopal"])
def test_planar_model_is_the_3d_model_in_sagittal_poses(osim):
    """With the non-sagittal coordinates at 0, the planar model's joint centres are the 3-D model's,
    projected: exactly while only z-axis joints move (pelvis, lumbar, hips); within the knee's frozen
    translation and the tilted ankle axis (< 1 cm) when the knees move through the 0-30 deg of flexion of
    early stance and the ankles +-17 deg."""
    doc, skel = read_osim(osim), from_osim(osim)
    pm = assemble(skel)
    model, data = pm.model, pm.model.createData()
    rng = np.random.default_rng(7)
    from slipocp.model.from_osim import chain_bodies
    roots = chain_bodies(doc)
    worst = {"pelvis-hips": 0.0, "gait": 0.0}
    for case in worst:
        for _ in range(20):
            ours = {"pelvis_tx": rng.uniform(-1, 1), "pelvis_ty": rng.uniform(0.8, 1.1),
                    "pelvis_tilt": rng.uniform(-0.3, 0.3), "lumbar_extension": rng.uniform(-0.3, 0.3)}
            for s in "rl":
                ours[f"hip_flexion_{s}"] = rng.uniform(-0.4, 0.6)
                if case == "gait":
                    ours[f"knee_angle_{s}"] = rng.uniform(-0.52, 0.0)
                    ours[f"ankle_angle_{s}"] = rng.uniform(-0.3, 0.3)
            theirs = {skel.osim_coordinates[o][1]: skel.signs[o] * v for o, v in ours.items()}
            poses = doc.poses(theirs)
            pin.forwardKinematics(model, data, pm.q_from(ours))
            for seg, body in roots.items():
                r, p = poses[body]
                centre = r @ doc.joint_of(body).child_frame[1] + p
                planar = data.oMi[pm.joint_of[seg]].translation
                worst[case] = max(worst[case], float(np.linalg.norm(planar[:2] - centre[:2])))
    assert worst["pelvis-hips"] < 1e-12
    assert worst["gait"] < 0.01


def test_models_the_planar_reduction_refuses(tmp_path):
    """A chain joint without a sagittal axis, and a knee whose range contradicts its axis: one line each."""
    text = G2354_OSIM.read_text()
    hip = text.index('<CustomJoint name="hip_r"')
    axis = text.index("<axis>0 0 1</axis>", hip)
    bad = tmp_path / "hip_about_x.osim"
    bad.write_text(text[:axis] + "<axis>1 0 0</axis>" + text[axis + len("<axis>0 0 1</axis>"):])
    with pytest.raises(InputError, match="joint hip_r: no unlocked coordinate gives a sagittal rotation"):
        from_osim(bad)
    knee = text.index('<Coordinate name="knee_angle_l"')
    rng = text.index("<range>", knee)
    end = text.index("</range>", rng)
    bad = tmp_path / "knee_range.osim"
    bad.write_text(text[:rng] + "<range>-0.17 2.09" + text[end:])
    with pytest.raises(InputError, match="contradicts its joint axis") as info:
        from_osim(bad)
    assert "\n" not in str(info.value)


# ------------------------------------------------------------------------------------------ signs and ranges
def _trial_subject(tmp_path, files, name="raj", **trial) -> Path:
    out = _init(tmp_path, name, files["osim"], files["ik"], files["grf"], files["external_loads"])
    data = yaml.safe_load(out.read_text())
    data["trial"].update(trial)
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    return out


def _window(subject):
    fx = foot_x_function(build_model(subject))
    return extract_window(load_trial(subject, fx), subject, fx)


def test_rajagopal_trial_reads_back_as_the_original(raj, tmp_path):
    """The known answer: the Rajagopal trial of subject01 (flexion-positive knee, OpenSim 4 labels, poses
    that project onto the planar motion) read as init writes it gives the planar IK's angles and the same
    inspect numbers as the shipped planar trial; read with its sagittal columns as they are, within the
    walker knee's out-of-plane coupling (< 2 deg)."""
    original = load_subject(ROOT / "subjects" / "opensim_subject01.yaml")
    w0, t0 = _window(original), load_trial(original)
    projected = load_subject(_trial_subject(tmp_path, raj, name="raj_projected"))
    t1 = load_trial(projected)
    for c in ("hip_flexion_l", "knee_angle_l", "knee_angle_r", "ankle_angle_l", "ankle_angle_r", "pelvis_tilt",
              "lumbar_extension"):
        np.testing.assert_allclose(t1.coordinates[c], t0.coordinates[c], atol=1e-5)   # rad
    np.testing.assert_allclose(t1.coordinates["pelvis_tx"], t0.coordinates["pelvis_tx"], atol=1e-5)   # m
    w1 = _window(projected)
    assert w1.heel_contact_s == w0.heel_contact_s
    assert {s: list(v) for s, v in w1.heel_contacts.items()} == {s: list(v) for s, v in w0.heel_contacts.items()}
    assert w1.peak_rcof("l", 50.0) == w0.peak_rcof("l", 50.0)
    assert w1.belt_speed_m_s == pytest.approx(w0.belt_speed_m_s, rel=2e-3)   # 1.124 m/s; the foot is Rajagopal's
    as_given = load_subject(_trial_subject(tmp_path, raj, name="raj_sagittal", three_d_kinematics="sagittal"))
    w2 = _window(as_given)
    for c in ("hip_flexion_l", "knee_angle_l", "ankle_angle_l", "pelvis_tilt"):
        assert np.max(np.abs(w2.coordinates[c] - w0.coordinates[c])) < math.radians(2.0)
    proc = _run("inspect", ROOT / "subjects" / "opensim_subject01.yaml", "--json")
    ref = json.loads(proc.stdout)
    proc = _run("inspect", tmp_path / "raj_projected.yaml", "--json")
    info = json.loads(proc.stdout)
    for key in ("heel_contacts_s", "toe_offs_s", "window"):
        assert info[key] == ref[key], key
    for key in ("leading", "leading_time_s", "trailing", "trailing_time_s"):
        assert info["peak_rcof_experimental"][key] == pytest.approx(ref["peak_rcof_experimental"][key]), key
    assert info["body_weight_N"] == pytest.approx(ref["body_weight_N"], rel=1e-9)
    for ch, f in info["initial_state_fit"]["grf_sim_N"].items():
        assert f == pytest.approx(ref["initial_state_fit"]["grf_sim_N"][ch], abs=3.0), ch   # N


def test_a_flipped_sign_is_refused_and_can_be_given(raj, tmp_path):
    """The issue's failure: the flexion-positive knee read as ours is 69 deg of hyperextension - refused,
    naming the sign to give; ``{name, sign}`` in trial.coordinate_map overrides the model's sign."""
    col = "/jointset/walker_knee_l/knee_angle_l/value"
    wrong = _trial_subject(tmp_path, raj, name="raj_wrong")
    data = yaml.safe_load(wrong.read_text())
    data["trial"]["coordinate_map"]["knee_angle_l"] = {"name": col, "sign": 1}
    wrong.write_text(yaml.safe_dump(data, sort_keys=False))
    proc = _run("inspect", wrong)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "knee_angle_l" in proc.stderr and "beyond the model's range" in proc.stderr
    assert "sign: -1" in proc.stderr and "trial.coordinate_map" in proc.stderr
    data["trial"]["coordinate_map"]["knee_angle_l"] = {"name": col, "sign": -1}
    wrong.write_text(yaml.safe_dump(data, sort_keys=False))
    explicit = load_trial(load_subject(wrong))
    default = load_trial(load_subject(_trial_subject(tmp_path, raj, name="raj_default")))
    np.testing.assert_array_equal(explicit.coordinates["knee_angle_l"], default.coordinates["knee_angle_l"])
    data["trial"]["coordinate_map"]["knee_angle_l"] = {"name": col, "sign": 2}
    wrong.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(InputError, match="sign must be -1 or 1"):
        load_subject(wrong)


def test_projection_puts_the_planar_feet_where_the_3d_feet_were():
    """gait2354's IK: the planar heel and MTP positions from the projected angles are nearer the 3-D
    model's (all 23 coordinates) than those from the sagittal columns alone."""
    doc, skel = read_osim(G2354_OSIM), from_osim(G2354_OSIM)
    ik = read_sto(GAIT2354 / "subject01_walk1_ik.mot")
    by = coordinate_columns(ik)
    names = [n for n in doc.coordinates if n in by]
    values = kinematics_to_si(select_columns(ik, {n: by[n] for n in names}), names)
    proj = project(doc, values, skel)
    pm = assemble(skel)
    model, data = pm.model, pm.model.createData()
    err = {"sagittal": [], "projected": []}
    for k in range(len(ik.time)):
        poses = doc.poses({n: float(values[n][k]) for n in names})
        sag = {o: skel.signs[o] * float(values[c][k]) for o, (_, c) in skel.osim_coordinates.items()}
        for kind, q in (("sagittal", pm.q_from(sag)), ("projected", pm.q_from({c: v[k] for c, v in proj.coordinates.items()}))):
            pin.forwardKinematics(model, data, q)
            for s in "rl":
                heel = data.oMi[pm.joint_of[f"calcn_{s}"]].act(pm.calcn_origin[s])
                mtp = data.oMi[pm.joint_of[f"toes_{s}"]].translation
                r, p = poses[f"calcn_{s}"]
                rt, pt = poses[f"toes_{s}"]
                err[kind] += [np.linalg.norm(heel[:2] - p[:2]), np.linalg.norm(mtp[:2] - pt[:2])]
    rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in err.items()}
    assert rms["projected"] < 0.5 * rms["sagittal"], rms
    assert rms["projected"] < 0.01 and proj.worst_m < 0.02


# ------------------------------------------------------------------------------------------ init / inspect
def test_init_picks_the_leg_with_a_usable_contact_and_names_no_temporary_file(tmp_path):
    """A file cut at 1.40 s: the left foot is mid-stance with no later contact, the right strikes at
    1.852 s - init makes the right leg lead and says why; cut so that neither foot strikes, its error
    names the subject file it was writing, never the temporary draft."""
    from test_any_lab import other_lab
    files = other_lab(SUBJECT01, tmp_path / "lab", start_s=1.40, rename_lumbar=False)   # overground
    out = tmp_path / "lab.yaml"
    proc = _run("init", "--osim", files["osim"], "--ik", files["ik"], "--grf", files["grf"], "--out", out)
    assert proc.returncode == 0, proc.stderr
    data = yaml.safe_load(out.read_text())
    assert data["leading_leg"] == "r" and "right leg" in proc.stdout
    assert "the left one cannot lead" in out.read_text()
    none = other_lab(SUBJECT01, tmp_path / "none", start_s=1.40, end_s=1.80, rename_lumbar=False)
    out = tmp_path / "none.yaml"
    proc = _run("init", "--osim", none["osim"], "--ik", none["ik"], "--grf", none["grf"], "--out", out)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert ".slipocp-init-" not in proc.stderr and str(out) in proc.stderr and "right foot has no usable" in proc.stderr
    assert not out.exists() and not list(tmp_path.glob(".slipocp-init-*"))


def test_inspect_says_what_t0_is_when_the_file_starts_loaded(tmp_path):
    from test_any_lab import T_HC_L, _subject_file, other_lab
    files = other_lab(SUBJECT01, tmp_path / "lab", start_s=T_HC_L + 0.002, overground=False, rename_lumbar=False)
    subject = _subject_file(tmp_path, SUBJECT01, ik_file=str(files["ik"]), grf_file=str(files["grf"]))
    proc = _run("inspect", subject)
    assert proc.returncode == 0, proc.stderr
    assert "left heel contact)" not in proc.stdout and "(the first sample: the left foot is already loaded" in proc.stdout


def test_unknown_keys_list_the_fields_and_run_ids_carry_the_leg(tmp_path):
    text = (ROOT / "subjects" / "opensim_subject01.yaml").read_text().replace("contact_threshold_N", "contact_treshold_N")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("../../shared", str(ROOT.parent / "shared")).replace("../problems", str(ROOT / "problems")))
    with pytest.raises(InputError) as info:
        load_subject(bad)
    msg = str(info.value)
    assert "did you mean contact_threshold_N?" in msg and "fields here: ik_file, grf_file" in msg
    assert RunFolder("s", "dry", tmp_path, leading_leg="l").run_id.endswith("-dry-left")
    assert RunFolder("s", "dry", tmp_path, leading_leg="r").run_id.endswith("-dry-right")


# ------------------------------------------------------------------------------------------ end to end (slow)
def _solve_and_sweep(subject: Path, tmp_path: Path) -> tuple[dict, dict]:
    proc = _run("inspect", subject, "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    results = tmp_path / "results"
    proc = _run("solve", subject, *SHORT, "--quiet", "--results", results)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (run,) = [p for p in (results / yaml.safe_load(subject.read_text())["name"]).iterdir() if p.is_dir()]
    assert run.name.endswith("-dry-left")
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "converged"
    proc = _run("sweep", run, "--mu-start", "0.5", "--mu-step", "0.1", "--mu-floor", "0.1", "--quiet")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return info, summary


@pytest.mark.slow
def test_gait2354_init_inspect_solve_sweep(tmp_path):
    """The 3-D gait2354 trial, no hand edits."""
    subject = _init(tmp_path, "g2354", G2354_OSIM, GAIT2354 / "subject01_walk1_ik.mot",
                    GAIT2354 / "subject01_walk1_grf.mot", GAIT2354 / "subject01_walk1_grf.xml")
    info, summary = _solve_and_sweep(subject, tmp_path)
    assert info["model_reduction"]["dropped"]["hip_adduction_r"]["ik_range_deg"][0] < -3
    assert len(summary["model_reduction"]["dropped"]) == 11
    assert any("projected on the sagittal plane" in w for w in summary["warnings"])


@pytest.mark.slow
def test_rajagopal_init_inspect_solve_sweep(raj, tmp_path):
    """The Rajagopal-model trial made from subject01, no hand edits."""
    subject = _init(tmp_path, "rajagopal", raj["osim"], raj["ik"], raj["grf"], raj["external_loads"])
    info, summary = _solve_and_sweep(subject, tmp_path)
    assert info["model_reduction"]["coordinates"]["knee_angle_l"]["sign"] == -1
    assert summary["errors"]["summary"]["rotation_rmse_deg_max"] < 5


#: the shared planar trial at the SHORT mesh before issue 28 (commit 243fd46): the only change since is
#: the knee's SimmSpline, now evaluated as OpenSim does (the knee centre 2.3 um away), ~1e-5 relative
PLANAR_BEFORE = {"rotation_rmse_deg_max": 2.7765576563263092, "normal_rmse_N_max": 48.98653916577603,
                 "shear_rmse_N_max": 6.806699477488009, "belt_speed_m_s": 1.1235027533407402}


@pytest.mark.slow
def test_shared_planar_trial_unchanged(tmp_path):
    subject = ROOT / "subjects" / "opensim_subject01.yaml"
    info, summary = _solve_and_sweep(subject, tmp_path)
    assert info["model_reduction"]["dropped"] == {}
    assert not any("projected" in w for w in summary["warnings"])
    for key in ("rotation_rmse_deg_max", "normal_rmse_N_max", "shear_rmse_N_max"):
        # PLANAR_BEFORE was measured against the smoothed targets (the only errors before issue 28B)
        assert summary["errors_smoothed_targets"]["summary"][key] == pytest.approx(PLANAR_BEFORE[key], rel=1e-3), key
    assert summary["belt_speed_m_s"] == pytest.approx(PLANAR_BEFORE["belt_speed_m_s"], rel=1e-4)
