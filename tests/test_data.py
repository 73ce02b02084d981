"""The trial pipeline (paper §2): events, treadmill frame, truncation, splines, 100 Hz samples, RCOF."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from slipocp.config import load_subject
from slipocp.data import (
    REQUIRED_COORDINATES,
    detect_heel_contacts,
    detect_toe_offs,
    estimate_belt_speed,
    extract_window,
    grf_mapping,
    load_trial,
    peak_rcof,
    rcof,
    to_overground,
)
from slipocp.errors import InputError
from slipocp.formats.sto import read_sto, write_sto

PAPER_TIMES = np.arange(20) / 100.0  # 0, 0.01, ..., 0.19 s
ANGLES = tuple(n for n in REQUIRED_COORDINATES if n not in ("pelvis_tx", "pelvis_ty"))


def _subject_file(tmp_path: Path, trial: dict, leading_leg: str = "l", name: str = "subject.yaml") -> Path:
    """A minimal valid subject YAML around ``trial`` (the Subject model needs shoe, contact, problem)."""
    (tmp_path / "problem.yaml").write_text("{}\n")
    data = {"name": "s01", "mass_kg": 72.6, "height_m": 1.75, "leading_leg": leading_leg,
            "shoe": {"length_m": 0.28}, "contact": {"a1": 1.0e9}, "problem": "problem.yaml",
            "trial": {k: (str(v) if isinstance(v, Path) else v) for k, v in trial.items()}}
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


# ----------------------------------------------------------------------------------------- real trial
def _real_subject(tmp_path_factory, shared_data, leading_leg, **trial):
    folder = tmp_path_factory.mktemp(f"real_{leading_leg}")
    base = {"ik_file": shared_data / "subject01_walk_IK.mot", "grf_file": shared_data / "subject01_walk_grf.mot",
            "external_loads_file": shared_data / "subject01_walk_grf.xml", "belt_speed_m_s": 1.1}
    return load_subject(_subject_file(folder, {**base, **trial}, leading_leg), check_files=True)


@pytest.fixture(scope="module")
def real_left(tmp_path_factory, shared_data):
    subject = _real_subject(tmp_path_factory, shared_data, "l")
    trial = load_trial(subject)
    return subject, trial, extract_window(trial, subject)


def test_real_heel_contacts_and_toe_offs(real_left):
    _, trial, window = real_left
    left = detect_heel_contacts(trial.grf_time, trial.grf["l"].fy, 20.0)
    right = detect_heel_contacts(trial.grf_time, trial.grf["r"].fy, 20.0)
    assert left[0] == pytest.approx(1.247, abs=0.005)
    np.testing.assert_allclose(right, [0.618, 1.853], atol=0.005)
    # README: left toe-off 0.788 / 2.018 s, right 0.165 / 1.410 s
    np.testing.assert_allclose(detect_toe_offs(trial.grf_time, trial.grf["l"].fy), [0.788, 2.018], atol=0.005)
    np.testing.assert_allclose(detect_toe_offs(trial.grf_time, trial.grf["r"].fy), [0.165, 1.410], atol=0.005)
    assert window.heel_contact_s == pytest.approx(1.247, abs=0.005)
    np.testing.assert_array_equal(window.heel_contacts["l"], left)


def test_real_window_is_20_points_in_si(real_left):
    subject, trial, window = real_left
    np.testing.assert_array_equal(window.times, PAPER_TIMES)
    assert set(window.coordinates) == set(REQUIRED_COORDINATES) | {"mtp_angle_l", "mtp_angle_r"}
    for series in (*window.coordinates.values(), *window.velocities.values(), *window.accelerations.values()):
        assert series.shape == (20,) and np.all(np.isfinite(series))
    for side in "lr":
        assert window.grf[side].fx.shape == window.grf[side].fy.shape == (20,)
    assert trial.zero_filled == ("mtp_angle_r", "mtp_angle_l")
    np.testing.assert_array_equal(window.coordinates["mtp_angle_l"], 0.0)
    # radians: the leading knee is near extension at heel contact and flexes (knee_angle < 0) after it
    knee = window.coordinates["knee_angle_l"]
    assert abs(knee[0]) < np.deg2rad(10) and np.deg2rad(-30) < knee[-1] < np.deg2rad(-10)
    # the leading foot loads from about the 20 N threshold at t=0 towards body weight (72.6 kg)
    fy = window.grf["l"].fy
    assert fy[0] < 60 and 500 < fy[-1] < 1000 and np.all(np.diff(fy[:15]) > 0)


def test_real_window_smoothing_stays_close_to_data(real_left):
    """GCV splines smooth lightly: within a fraction of the acceptance tolerances (2 deg, 15-25 N)."""
    _, _, window = real_left
    raw = window.raw
    t_ik = raw.time - window.heel_contact_s
    inside = (t_ik >= 0) & (t_ik <= window.truncate_s)
    fitted = window.coordinates_at(t_ik[inside])
    for name in ("hip_flexion_l", "knee_angle_l", "ankle_angle_l", "pelvis_tilt"):
        err = np.rad2deg(fitted[name] - raw.coordinates[name][inside])
        assert np.sqrt(np.mean(err ** 2)) < 0.5, name
    t_grf = raw.grf_time - window.heel_contact_s
    inside = (t_grf >= 0) & (t_grf <= window.truncate_s)
    smooth = window.grf_at("l", t_grf[inside])
    for key in ("fx", "fy"):
        err = getattr(smooth, key) - getattr(raw.grf["l"], key)[inside]
        assert np.sqrt(np.mean(err ** 2)) < 5.0, key


def test_real_peak_rcof_of_leading_foot(real_left):
    _, _, window = real_left
    peak, when = window.peak_rcof("l", threshold=50.0)
    assert 0.1 <= peak <= 0.4
    assert 0.0 <= when <= window.window_s
    # the raw 600 Hz data inside the window agree with the smoothed value
    t = window.raw.grf_time - window.heel_contact_s
    inside = (t >= 0) & (t <= window.window_s)
    g = window.raw.grf["l"]
    raw_peak, _ = peak_rcof(t[inside], g.fx[inside], g.fy[inside], 50.0)
    assert raw_peak == pytest.approx(peak, abs=0.03)


def test_real_overground_frame_uses_belt_speed(real_left):
    """A constant belt speed v adds v to the pelvis velocity and v·t to positions (the subject stays near
    x = 0.6 m on the treadmill)."""
    _, trial, window = real_left
    assert window.belt_speed_m_s == 1.1
    lab_speed = np.gradient(trial.coordinates["pelvis_tx"], trial.time)
    assert np.max(np.abs(lab_speed)) < 0.4 and abs(trial.coordinates["pelvis_tx"].mean() - 0.6) < 0.05
    assert 1.0 < np.mean(window.velocities["pelvis_tx"]) < 1.4
    np.testing.assert_allclose(window.coordinates["pelvis_tx"][-1] - window.coordinates["pelvis_tx"][0],
                               np.mean(window.velocities["pelvis_tx"]) * 0.19, rtol=0.05)


def test_real_belt_speed_from_model_kinematics(tmp_path_factory, shared_data):
    """With the model's forward kinematics the stance foot gives the belt speed (~1.1 m/s expected);
    both legs agree, and in the overground frame the stance foot then stands still."""
    from slipocp.model import planar as model

    subject = _real_subject(tmp_path_factory, shared_data, "l", belt_speed_m_s="auto")
    subject = subject.model_copy(update={"model": subject.model.model_copy(
        update={"source": "osim", "osim_file": shared_data / "subject01.osim"})})
    trial = load_trial(subject, model.foot_x_function(model.build_model(subject)))
    speeds = {}
    for side in "lr":
        on = detect_heel_contacts(trial.grf_time, trial.grf[side].fy)[0]
        off = detect_toe_offs(trial.grf_time, trial.grf[side].fy)
        speeds[side] = estimate_belt_speed(trial.time, trial.foot_x[side], on, off[off > on][0])
    assert 1.0 < speeds["l"] < 1.25 and speeds["r"] == pytest.approx(speeds["l"], abs=0.03)
    on = detect_heel_contacts(trial.grf_time, trial.grf["l"].fy)[0]
    over = to_overground(trial, speeds["l"], on)
    mid = (trial.time > on + 0.15) & (trial.time < on + 0.6)
    assert np.ptp(over.foot_x["l"][mid]) < 0.02


# ----------------------------------------------------------------------------------------- synthetic trial
T_HC_L = 0.3 + 0.6 / np.pi * np.arcsin(20.0 / 800.0)  # left fy = 800 sin(pi (t-0.3)/0.6) crosses 20 N
BELT = 1.2  # m/s


def _synthetic_fy(t, start, duration=0.6, peak=800.0):
    phase = (t - start) / duration
    return np.where((phase > 0) & (phase < 1), peak * np.sin(np.pi * np.clip(phase, 0, 1)), 0.0)


def _write_synthetic(tmp_path: Path, *, ik_hz=60.0, grf_hz=100.0, left_start=0.3, mutate=None) -> dict:
    """IK (degrees) and GRF files of a 1.2 s treadmill trial: left heel contact at T_HC_L, right
    toe-off 0.15 s later and right heel contact 0.3 s later.

    Angles are sinusoids (rad): q(t) = A sin(2 pi f t + phase); pelvis_tx stays near 0.6 m (lab).
    """
    t = np.arange(int(1.2 * ik_hz) + 1) / ik_hz
    angles = {name: 0.3 * np.sin(2 * np.pi * (0.8 + 0.1 * i) * t + i) for i, name in enumerate(ANGLES)}
    q = {"pelvis_tx": 0.6 + 0.01 * np.sin(2 * np.pi * t), "pelvis_ty": 1.0 + 0.02 * np.cos(4 * np.pi * t), **angles}
    tg = np.arange(int(1.2 * grf_hz) + 1) / grf_hz
    fy = {"l": _synthetic_fy(tg, left_start), "r": _synthetic_fy(tg, -0.15) + _synthetic_fy(tg, 0.6)}
    grf = {}
    for side, prefix in (("l", "1_ground_force_"), ("r", "ground_force_")):
        grf[f"{prefix}vx"] = 0.15 * fy[side] * np.cos(np.pi * (tg - 0.3) / 0.6)
        grf[f"{prefix}vy"] = fy[side]
        grf[f"{prefix}vz"] = np.zeros_like(tg)
        grf[f"{prefix}px"] = np.where(fy[side] > 0, 0.8 - (BELT - 0.3) * (tg - 0.3), 0.0)  # lab frame
        grf[f"{prefix}py"] = np.zeros_like(tg)
        grf[f"{prefix}pz"] = np.zeros_like(tg)
    if mutate:
        mutate(q, grf)
    ik_file = write_sto(tmp_path / "ik.mot", t, q, name="Coordinates", in_degrees=True,
                        angle_columns=[n for n in q if n in ANGLES])
    grf_file = write_sto(tmp_path / "grf.mot", tg, grf, name="grf", in_degrees=False)
    columns = {"l": {"force": "1_ground_force_v", "point": "1_ground_force_p"},
               "r": {"force": "ground_force_v", "point": "ground_force_p"}}
    return {"ik_file": ik_file, "grf_file": grf_file, "grf_columns": columns, "q": q}


def _synthetic_subject(tmp_path, leading_leg="l", mutate=None, **trial):
    files = _write_synthetic(tmp_path, mutate=mutate)
    files.pop("q")
    return load_subject(_subject_file(tmp_path, {**files, **trial}, leading_leg), check_files=True)


def _lab_foot_x(side, coordinates, time):
    """Stand-in for the model's forward kinematics: the left foot rides the belt in stance."""
    on, off = T_HC_L, 0.9
    stance = np.clip(time, on, off) - on
    return 0.8 - BELT * stance + 0.5 * np.maximum(time - off, 0.0) + 0.0 * coordinates["pelvis_tx"]


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """(subject, trial, window) of the synthetic trial, belt speed 0, automatic heel contact."""
    subject = _synthetic_subject(tmp_path_factory.mktemp("synthetic"))
    trial = load_trial(subject)
    return subject, trial, extract_window(trial, subject)


def test_synthetic_window_events_and_samples(synthetic):
    _, _, window = synthetic
    assert window.heel_contact_s == pytest.approx(T_HC_L, abs=2e-4)
    assert window.toe_offs["r"][0] == pytest.approx(0.45 - (T_HC_L - 0.3), abs=2e-4)
    np.testing.assert_array_equal(window.times, PAPER_TIMES)
    assert window.belt_speed_m_s == 0.0


def test_right_leading_window(tmp_path):
    """The leading leg is a setting: with 'r' the window starts at the right heel contact."""
    subject = _synthetic_subject(tmp_path, leading_leg="r")
    window = extract_window(load_trial(subject), subject)
    assert window.leading_leg == "r"
    assert window.heel_contact_s == pytest.approx(T_HC_L + 0.3, abs=2e-4)
    assert window.grf["r"].fy[0] < 40 and window.grf["r"].fy[-1] > 300  # from about the 20 N threshold
    np.testing.assert_array_equal(window.times, PAPER_TIMES)


def test_spline_derivatives_at_heel_contact(synthetic):
    """Velocities and accelerations at t=0 (the optimiser's initial state) match the analytic ones;
    padding the fit beyond the window is what keeps the acceleration right at its ends."""
    subject, trial, padded = synthetic
    literal = extract_window(trial, subject, pad_s=0.0)
    i = ANGLES.index("knee_angle_l")
    w = 2 * np.pi * (0.8 + 0.1 * i)
    t = padded.heel_contact_s
    assert padded.velocities["knee_angle_l"][0] == pytest.approx(0.3 * w * np.cos(w * t + i), rel=0.02)
    true_acc = -0.3 * w ** 2 * np.sin(w * t + i)
    assert padded.accelerations["knee_angle_l"][0] == pytest.approx(true_acc, rel=0.05)
    assert abs(literal.accelerations["knee_angle_l"][0] - true_acc) > 0.2 * abs(true_acc)
    # any mesh time inside the data window, not only the 20 samples
    mesh = np.linspace(0.0, 0.19, 51)
    q = padded.coordinates_at(mesh)["knee_angle_l"]
    np.testing.assert_allclose(q, 0.3 * np.sin(w * (mesh + t) + i), atol=1e-3)
    with pytest.raises(ValueError):
        padded.coordinates_at([0.25])


def test_auto_belt_speed_numeric_heel_contact_and_overground_frame(tmp_path):
    # a given heel contact must be the leading foot's force rise (0.305 s) within 3 samples (30 ms here)
    subject = _synthetic_subject(tmp_path, belt_speed_m_s="auto", heel_contact_s=0.31)
    trial = load_trial(subject)
    with pytest.raises(InputError, match="needs the feet's positions"):
        extract_window(trial, subject)
    with pytest.raises(ValueError, match="foot_x"):  # a callable given here is used (and checked)
        extract_window(trial, subject, foot_x=lambda side, q, t: np.zeros(3))
    window = extract_window(load_trial(subject, _lab_foot_x), subject)  # feet computed with the trial
    assert window.heel_contact_s == 0.31
    assert window.belt_speed_m_s == pytest.approx(BELT, abs=1e-9)
    # overground: raw samples shifted by v (t - t_hc), forces untouched
    raw, hc, lab = window.raw, window.heel_contact_s, trial
    ik = np.isin(lab.time, raw.time)
    np.testing.assert_allclose(raw.coordinates["pelvis_tx"], lab.coordinates["pelvis_tx"][ik] + BELT * (raw.time - hc))
    np.testing.assert_array_equal(raw.coordinates["knee_angle_l"], lab.coordinates["knee_angle_l"][ik])
    grf = np.isin(lab.grf_time, raw.grf_time)
    np.testing.assert_allclose(raw.grf["l"].cop_x, lab.grf["l"].cop_x[grf] + BELT * (raw.grf_time - hc))
    np.testing.assert_array_equal(raw.grf["l"].fx, lab.grf["l"].fx[grf])
    # in the overground frame the stance foot's CoP moves forward along the foot only (0.3 m/s here)
    cop = window.grf["l"].cop_x
    loaded = np.isfinite(cop)
    assert loaded.sum() >= 18
    slope = np.polyfit(window.times[loaded], cop[loaded], 1)[0]
    assert slope == pytest.approx(0.3, abs=0.02)


def test_to_overground_zero_speed_is_identity_and_not_twice(synthetic):
    _, trial, _ = synthetic
    assert to_overground(trial, 0.0, 0.3) is trial
    moved = to_overground(trial, 1.0, 0.3)
    assert moved.belt_speed_m_s == 1.0
    np.testing.assert_allclose(moved.coordinates["pelvis_tx"] - trial.coordinates["pelvis_tx"], trial.time - 0.3)
    np.testing.assert_array_equal(moved.grf["r"].fy, trial.grf["r"].fy)
    with pytest.raises(ValueError):
        to_overground(moved, 1.0, 0.3)


def test_numeric_heel_contact_must_leave_truncate_s_of_data(tmp_path):
    subject = _synthetic_subject(tmp_path, heel_contact_s=1.1)  # only 0.1 s of data after it
    with pytest.raises(InputError) as info:
        extract_window(load_trial(subject), subject)
    message = str(info.value)
    assert "\n" not in message and str(subject.source_file) in message and "trial.heel_contact_s" in message


def test_no_heel_contact_in_file(tmp_path):
    subject = _synthetic_subject(tmp_path, mutate=lambda q, grf: grf["1_ground_force_vy"].fill(0.0))
    with pytest.raises(InputError) as info:
        extract_window(load_trial(subject), subject)
    message = str(info.value)
    assert f"no heel contact of the left foot above 20 N in {subject.trial.grf_file}" in message
    assert "\n" not in message


def test_heel_contact_too_late_in_file(tmp_path):
    """A contact without truncate_s of data after it cannot start the window."""
    files = _write_synthetic(tmp_path, left_start=1.05)
    files.pop("q")
    subject = load_subject(_subject_file(tmp_path, files))
    with pytest.raises(InputError, match="no heel contact of the left foot"):
        extract_window(load_trial(subject), subject)


# ----------------------------------------------------------------------------------------- load errors
def test_missing_coordinate(tmp_path):
    subject = _synthetic_subject(tmp_path, mutate=lambda q, grf: q.pop("ankle_angle_l"))
    with pytest.raises(InputError) as info:
        load_trial(subject)
    message = str(info.value)
    assert "ankle_angle_l" in message and str(subject.trial.ik_file) in message and "\n" not in message


def test_missing_grf_column(tmp_path):
    subject = _synthetic_subject(tmp_path, mutate=lambda q, grf: grf.pop("ground_force_px"))
    with pytest.raises(InputError, match="missing column 'ground_force_px'") as info:
        load_trial(subject)
    assert str(subject.trial.grf_file) in str(info.value)


def test_nan_in_ik_file(tmp_path):
    files = _write_synthetic(tmp_path)
    files.pop("q")
    text = files["ik_file"].read_text().splitlines()
    header = text.index("endheader") + 1
    cols = text[header].split("\t")
    row = text[header + 8].split("\t")
    row[cols.index("knee_angle_l")] = "nan"
    text[header + 8] = "\t".join(row)
    files["ik_file"].write_text("\n".join(text) + "\n")
    subject = load_subject(_subject_file(tmp_path, files))
    with pytest.raises(InputError) as info:
        load_trial(subject)
    assert f"'knee_angle_l' is nan at time {7 / 60:g} s" in str(info.value)
    assert str(files["ik_file"]) in str(info.value)


def test_grf_time_must_overlap_ik(tmp_path):
    files = _write_synthetic(tmp_path)
    files.pop("q")
    table = read_sto(files["grf_file"])
    late = write_sto(tmp_path / "late.mot", table.time + 10.0, dict(zip(table.columns, table.values.T)),
                     name="late", in_degrees=False)
    subject = load_subject(_subject_file(tmp_path, {**files, "grf_file": late}))
    with pytest.raises(InputError, match="does not overlap"):
        load_trial(subject)


def test_degree_flag_missing_in_ik(tmp_path):
    files = _write_synthetic(tmp_path)
    files.pop("q")
    files["ik_file"].write_text(files["ik_file"].read_text().replace("inDegrees=yes\n", ""))
    subject = load_subject(_subject_file(tmp_path, files))
    with pytest.raises(InputError, match="inDegrees missing"):
        load_trial(subject)


# ----------------------------------------------------------------------------------------- GRF mapping
def test_grf_mapping_from_columns_and_xml(synthetic, shared_data):
    subject, _, _ = synthetic
    mapping = grf_mapping(subject.trial, subject.source_file)
    assert mapping["l"].force == "1_ground_force_v" and mapping["r"].point == "ground_force_p"
    trial = subject.trial.model_copy(update={"grf_columns": None,
                                             "external_loads_file": shared_data / "subject01_walk_grf.xml"})
    mapping = grf_mapping(trial)
    assert (mapping["l"].force, mapping["l"].point) == ("1_ground_force_v", "1_ground_force_p")
    assert (mapping["r"].force, mapping["r"].point) == ("ground_force_v", "ground_force_p")


def test_grf_mapping_same_columns_for_both_feet(tmp_path):
    same = {"force": "ground_force_v", "point": "ground_force_p"}
    files = _write_synthetic(tmp_path)
    files.pop("q")
    subject = load_subject(_subject_file(tmp_path, {**files, "grf_columns": {"l": same, "r": same}}))
    with pytest.raises(InputError, match="both feet map to the same GRF columns"):
        grf_mapping(subject.trial, subject.source_file)


XML_FORCE = """<ExternalForce name="{name}"><applied_to_body>{body}</applied_to_body>
<force_expressed_in_body>{frame}</force_expressed_in_body>
<force_identifier>{prefix}v</force_identifier><point_identifier>{prefix}p</point_identifier></ExternalForce>"""


@pytest.mark.parametrize("forces, expected", [
    ([("left", "calcn_l", "ground", "1_")], "no ground reaction force for the right foot"),
    ([("a", "calcn_l", "ground", "1_"), ("b", "toes_l", "ground", "2_")], "two ExternalForces apply to the left"),
    ([("left", "calcn_l", "calcn_l", "1_"), ("right", "calcn_r", "ground", "")], "only 'ground'"),
])
def test_grf_mapping_bad_xml(tmp_path, forces, expected):
    body = "".join(XML_FORCE.format(name=n, body=b, frame=f, prefix=p) for n, b, f, p in forces)
    xml = tmp_path / "el.xml"
    xml.write_text(f"<OpenSimDocument><ExternalLoads><objects>{body}</objects></ExternalLoads></OpenSimDocument>")
    trial = _synthetic_subject(tmp_path).trial.model_copy(update={"grf_columns": None, "external_loads_file": xml})
    with pytest.raises(InputError, match=expected) as info:
        grf_mapping(trial)
    assert str(xml) in str(info.value)


# ----------------------------------------------------------------------------------------- events
def test_heel_contact_interpolates_between_samples():
    time = np.arange(0.0, 1.0, 0.01)
    fy = np.clip(1000.0 * (time - 0.5), 0.0, None)  # crosses 25 N at 0.525 s, between samples
    np.testing.assert_allclose(detect_heel_contacts(time, fy, threshold=25.0), [0.525], atol=1e-12)
    assert detect_toe_offs(time, fy, threshold=25.0).size == 0  # still loaded at the end of the file


def test_events_are_robust_to_noise_spikes_and_dropouts():
    rng = np.random.default_rng(3)
    time = np.arange(0.0, 2.0, 1 / 1000)
    fy = _synthetic_fy(time, 0.5, duration=0.7) + rng.normal(0.0, 4.0, time.size)  # noisy crossings at 20 N
    fy[(time > 0.2) & (time < 0.21)] = 150.0  # a 10 ms spike in swing is no contact
    fy[(time > 0.8) & (time < 0.83)] = 0.0    # a 30 ms dropout in stance is no toe-off
    fy[(time > 1.5) & (time < 1.6)] = 300.0   # a 100 ms contact 0.3 s later counts
    t_on = 0.5 + 0.7 / np.pi * np.arcsin(20 / 800)
    fy[(time > t_on + 0.02) & (time < t_on + 0.025)] = 0.0  # a dip just after contact does not delay it
    heel = detect_heel_contacts(time, fy, 20.0)
    toe = detect_toe_offs(time, fy, 20.0)
    np.testing.assert_allclose(heel, [t_on, 1.5], atol=0.003)
    np.testing.assert_allclose(toe, [1.2 - (t_on - 0.5), 1.6], atol=0.003)


def test_contact_at_file_start_or_end_is_not_an_event():
    time = np.arange(0.0, 1.0, 0.001)
    fy = np.where(time < 0.3, 500.0, 0.0)  # file starts in stance: a toe-off, no heel contact
    fy[time > 0.97] = 500.0                # a contact 30 ms before the end cannot be confirmed
    assert detect_heel_contacts(time, fy).size == 0
    np.testing.assert_allclose(detect_toe_offs(time, fy), [0.3], atol=0.001)


# ----------------------------------------------------------------------------------------- belt speed
def test_belt_speed_constant_velocity_is_exact():
    time = np.linspace(0.0, 0.8, 49)
    assert estimate_belt_speed(time, 0.9 - 1.25 * time, 0.0, 0.8) == pytest.approx(1.25, abs=1e-12)
    assert estimate_belt_speed(time, np.full_like(time, 0.4), 0.0, 0.8) == pytest.approx(0.0, abs=1e-12)


def test_belt_speed_noisy_stance_with_heel_strike_and_heel_rise():
    rng = np.random.default_rng(1)
    time = np.arange(0.0, 0.7, 1 / 60)
    x = 0.8 - 1.1 * time
    x += np.where(time < 0.08, 0.03 * (1 - time / 0.08), 0.0)   # heel-strike transient
    x += np.where(time > 0.6, 2.0 * (time - 0.6) ** 2 * 50, 0.0)  # heel rise at push-off
    x += rng.normal(0.0, 0.002, time.size)                       # 2 mm IK noise
    x[[15, 22]] += 0.05                                          # two marker glitches
    v = estimate_belt_speed(time, x, 0.0, 0.7)
    assert v == pytest.approx(1.1, abs=0.03)
    naive = -np.polyfit(time, x, 1)[0]  # a least-squares fit over the whole stance is dragged off
    assert abs(naive - 1.1) > abs(v - 1.1)


def test_belt_speed_needs_samples():
    time = np.arange(0.0, 1.0, 0.1)
    with pytest.raises(InputError, match="too few"):
        estimate_belt_speed(time, -time, 0.0, 0.15)


# ----------------------------------------------------------------------------------------- RCOF
def test_rcof_threshold_and_peak():
    fx = np.array([10.0, -30.0, 60.0, -50.0, 5.0])
    fy = np.array([20.0, 100.0, 300.0, 200.0, 40.0])
    r = rcof(fx, fy, threshold=50.0)
    np.testing.assert_allclose(r[1:4], [0.3, 0.2, 0.25])
    assert np.isnan(r[0]) and np.isnan(r[4])
    assert peak_rcof(np.arange(5) * 0.01, fx, fy, 50.0) == pytest.approx((0.3, 0.01))
    peak, when = peak_rcof(np.arange(5.0), fx, np.zeros(5))
    assert np.isnan(peak) and np.isnan(when)
