"""Issue 13, "data from any OpenSim lab": each stumble of another lab's files, with a test.

The other lab is built from the shared subject01 trial inside each test (tmp_path): an OpenSim 4
IK file (radians, ``/jointset/<joint>/<coord>/value`` labels, ``/speed`` columns), a model whose
lumbar coordinate is called ``lumbar``, an overground frame (belt speed x t added to pelvis_tx and
the CoP x, as slipocp.data.to_overground does) and a cut so the leading (left) foot is already
loaded at the first sample.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from slipocp.config import load_subject
from slipocp.data import extract_window, load_trial, trial_warnings
from slipocp.errors import InputError
from slipocp.formats.sto import read_sto, write_sto
from slipocp.model.from_osim import from_osim
from slipocp.model.planar import build_model, foot_x_function

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "subjects" / "opensim_subject01.yaml"
BELT = 1.124       # m/s, the shipped trial's estimated belt speed (inspect)
T_HC_L = 1.2452    # s, its left heel contact (inspect)


def _run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "slipocp", *map(str, args)], capture_output=True, text=True, cwd=cwd)


# ------------------------------------------------------------------------------------------ builders
def _subject_file(tmp_path: Path, shared: Path, name="lab", **trial) -> Path:
    """The shipped subject file with absolute paths and ``trial`` fields replaced (None deletes)."""
    data = yaml.safe_load(SHIPPED.read_text())
    data["name"] = name
    data["model"]["osim_file"] = str(shared / "subject01.osim")
    data["problem"] = str(ROOT / "problems" / "paper_tracking.yaml")
    for key in ("ik_file", "grf_file", "external_loads_file", "id_file", "cmc_controls_file"):
        if key in data["trial"]:
            data["trial"][key] = str(shared / Path(data["trial"][key]).name)
    top = {k: trial.pop(k) for k in list(trial) if k in ("mass_kg", "height_m", "leading_leg", "model")}
    for k, v in top.items():
        if v is None:
            data.pop(k, None)
        else:
            data[k] = v
    for k, v in trial.items():
        if v is None:
            data["trial"].pop(k, None)
        else:
            data["trial"][k] = v
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _subject(tmp_path, shared, **trial):
    return load_subject(_subject_file(tmp_path, shared, **trial))


def _window(subject):
    fx = foot_x_function(build_model(subject))
    return extract_window(load_trial(subject, fx), subject, fx)


def other_lab(shared: Path, out: Path, *, start_s: float = T_HC_L + 0.002, overground: bool = True,
              rename_lumbar: bool = True, end_s: float | None = None) -> dict:
    """Write another lab's files into ``out`` and return their paths."""
    out.mkdir(parents=True, exist_ok=True)
    osim_text = (shared / "subject01.osim").read_text()
    if rename_lumbar:
        osim_text = osim_text.replace("lumbar_extension", "lumbar")
    osim = out / "model.osim"
    osim.write_text(osim_text)
    joints = {ours: j for ours, (j, _) in from_osim(osim).osim_coordinates.items()}
    own = {ours: c for ours, (_, c) in from_osim(osim).osim_coordinates.items()}
    ik = read_sto(shared / "subject01_walk_IK.mot")
    grf = read_sto(shared / "subject01_walk_grf.mot")
    t_ik, t_grf = np.array(ik.time), np.array(grf.time)
    t0 = T_HC_L
    end_s = end_s if end_s is not None else t_grf[-1] + 1
    ik_keep = (t_ik >= t_ik[max(np.searchsorted(t_ik, start_s, side="right") - 1, 0)]) & (t_ik <= end_s)
    grf_keep = (t_grf >= start_s) & (t_grf <= end_s)
    cols = {}
    for name in ik.columns:
        v = np.array(ik.column(name), float)
        v = v if name in ("pelvis_tx", "pelvis_ty") else np.deg2rad(v)
        if overground and name == "pelvis_tx":
            v = v + BELT * (t_ik - t0)
        label = f"/jointset/{joints[name]}/{own[name]}"
        cols[f"{label}/value"] = v[ik_keep]
        cols[f"{label}/speed"] = np.gradient(v, t_ik)[ik_keep]
    ik_file = write_sto(out / "ik_os4.sto", t_ik[ik_keep], cols, name="IKResults", in_degrees=False,
                        comments=["OpenSim 4 style, radians"])
    gcols = {}
    for name in grf.columns:
        v = np.array(grf.column(name), float)
        if overground and name.endswith("px"):
            v = v + BELT * (t_grf - t0)
        gcols[name] = v[grf_keep]
    grf_file = write_sto(out / "grf.mot", t_grf[grf_keep], gcols, name="grf", in_degrees=False)
    return {"osim": osim, "ik": ik_file, "grf": grf_file}


# ------------------------------------------------------------------------------------------ 1. columns
def test_opensim4_labels_and_model_coordinate_names(shared_data, tmp_path):
    """/jointset/<j>/<c>/value in radians, /speed ignored, 'lumbar' found through the model."""
    files = other_lab(shared_data, tmp_path / "lab", overground=False, start_s=0.0)
    subject = _subject(tmp_path, shared_data, ik_file=str(files["ik"]), model={"source": "osim",
                                                                                 "osim_file": str(files["osim"])})
    ours = load_trial(_subject(tmp_path, shared_data, name="ref"))
    theirs = load_trial(subject)
    for name in ("lumbar_extension", "knee_angle_l", "pelvis_tx"):
        np.testing.assert_allclose(theirs.coordinates[name], ours.coordinates[name], atol=1e-12)


def test_unmatched_coordinate_lists_close_matches_and_map_fixes_it(shared_data, tmp_path):
    """The shipped model with the other lab's IK: 'lumbar_extension' has no column; the error names
    the close column and the subject-file key; trial.coordinate_map fixes it."""
    files = other_lab(shared_data, tmp_path / "lab", overground=False, start_s=0.0)
    subject = _subject(tmp_path, shared_data, ik_file=str(files["ik"]))
    with pytest.raises(InputError) as info:
        load_trial(subject)
    msg = str(info.value)
    assert "\n" not in msg and "lumbar_extension" in msg and "/jointset/back/lumbar/value" in msg
    assert "trial.coordinate_map" in msg
    mapped = _subject(tmp_path, shared_data, ik_file=str(files["ik"]), coordinate_map={"lumbar_extension": "lumbar"})
    assert load_trial(mapped).coordinates["lumbar_extension"].shape == (151,)
    wrong = _subject(tmp_path, shared_data, ik_file=str(files["ik"]), coordinate_map={"lumbar_extnsion": "lumbar"})
    with pytest.raises(InputError, match="did you mean lumbar_extension"):
        load_trial(wrong)
    absent = _subject(tmp_path, shared_data, ik_file=str(files["ik"]), coordinate_map={"lumbar_extension": "lumbr"})
    with pytest.raises(InputError, match="closest columns: /jointset/back/lumbar/value"):
        load_trial(absent)


# ------------------------------------------------------------------------------------------ 2. heel contact
def test_no_contact_error_states_the_rule(shared_data, tmp_path):
    """A file that starts mid-stance (left foot at ~80 % BW) and holds no later left contact."""
    files = other_lab(shared_data, tmp_path / "lab", start_s=1.40, overground=False, rename_lumbar=False)
    subject = _subject(tmp_path, shared_data, ik_file=str(files["ik"]), grf_file=str(files["grf"]))
    with pytest.raises(InputError) as info:
        _window(subject)
    msg = str(info.value)
    assert "after at least 50 ms below it" in msg and "already loaded" in msg and "\n" not in msg


def test_trial_starting_at_contact_takes_first_sample(shared_data, tmp_path):
    files = other_lab(shared_data, tmp_path / "lab", overground=False, rename_lumbar=False)
    subject = _subject(tmp_path, shared_data, ik_file=str(files["ik"]), grf_file=str(files["grf"]))
    window = _window(subject)
    first = float(read_sto(files["grf"]).time[0])
    assert window.heel_contact_s == pytest.approx(first)
    assert any("already loaded at the first sample" in n for n in window.notes)
    assert window.belt_speed_m_s == pytest.approx(BELT, abs=0.02)  # treadmill still measured


def test_heel_contact_pick_by_leg_and_index(shared_data, tmp_path):
    right = _subject(tmp_path, shared_data, leading_leg="r", heel_contact={"leg": "r", "index": 1})
    assert _window(right).heel_contact_s == pytest.approx(1.852, abs=0.002)
    with pytest.raises(InputError, match="index 5 of the right foot does not exist"):
        _window(_subject(tmp_path, shared_data, leading_leg="r", heel_contact={"leg": "r", "index": 5}))
    with pytest.raises(InputError, match="not the leading leg"):
        _subject(tmp_path, shared_data, heel_contact={"leg": "r", "index": 0})


def test_heel_contact_s_must_match_the_leading_force_rise(shared_data, tmp_path):
    """0.618 s is the right heel's contact: with the left leg leading it used to pass silently."""
    with pytest.raises(InputError) as info:
        _window(_subject(tmp_path, shared_data, heel_contact_s=0.618))
    msg = str(info.value)
    assert "not a heel contact of the leading (left) foot" in msg and "right foot's contact" in msg
    assert _window(_subject(tmp_path, shared_data, heel_contact_s=1.246)).heel_contact_s == 1.246


# ------------------------------------------------------------------------------------------ 3. overground
def test_overground_belt_speed_auto_is_zero(shared_data, tmp_path):
    files = other_lab(shared_data, tmp_path / "lab", start_s=0.0, rename_lumbar=False)
    window = _window(_subject(tmp_path, shared_data, ik_file=str(files["ik"]), grf_file=str(files["grf"])))
    assert window.belt_speed_m_s == 0.0 and any("overground" in n for n in window.notes)


def test_overground_partial_stance(shared_data, tmp_path):
    """One stance in the file, cut before toe-off: no complete stance, a still foot -> 0."""
    files = other_lab(shared_data, tmp_path / "lab", start_s=1.0, end_s=1.75, rename_lumbar=False)
    window = _window(_subject(tmp_path, shared_data, ik_file=str(files["ik"]), grf_file=str(files["grf"])))
    assert window.belt_speed_m_s == 0.0 and any("no complete stance" in n for n in window.notes)
    tread = other_lab(shared_data, tmp_path / "tread", start_s=1.0, end_s=1.75, overground=False, rename_lumbar=False)
    with pytest.raises(InputError, match="set trial.belt_speed_m_s"):
        _window(_subject(tmp_path, shared_data, ik_file=str(tread["ik"]), grf_file=str(tread["grf"])))


# ------------------------------------------------------------------------------------------ 4. mass, height
def test_osim_mass_scaling_and_height_check(shared_data, tmp_path):
    base = build_model(_subject(tmp_path, shared_data))
    assert base.total_mass == pytest.approx(72.6)
    same = build_model(_subject(tmp_path, shared_data, mass_kg=None, height_m=None))  # both optional with .osim
    heavy = build_model(_subject(tmp_path, shared_data, mass_kg=90.0))
    assert heavy.total_mass == pytest.approx(90.0)
    k = 90.0 / 72.6
    j = base.joint_of["femur_l"]
    np.testing.assert_allclose(heavy.model.inertias[j].inertia, base.model.inertias[j].inertia * k, rtol=1e-12)
    np.testing.assert_allclose(same.model.inertias[j].inertia, base.model.inertias[j].inertia, rtol=0)
    with pytest.raises(InputError, match="height_m 1.2 m disagrees"):
        build_model(_subject(tmp_path, shared_data, height_m=1.2))
    data = yaml.safe_load((ROOT / "subjects" / "subject1.yaml").read_text())
    data.pop("mass_kg")
    (tmp_path / "anthro.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(InputError, match="'mass_kg' missing"):
        load_subject(tmp_path / "anthro.yaml", check_files=False)


# ------------------------------------------------------------------------------------------ 5. plausibility
def _mutated_grf(shared, tmp_path, mutate) -> Path:
    g = read_sto(shared / "subject01_walk_grf.mot")
    cols = {n: np.array(g.column(n), float) for n in g.columns}
    time = np.array(g.time)
    time = mutate(cols, time) if mutate else time
    return write_sto(tmp_path / "grf_mut.mot", time, cols, name="grf", in_degrees=False, overwrite=True)


def _warnings(subject):
    pm = build_model(subject)
    w = _window(subject)
    return trial_warnings(w, pm.total_mass * 9.80665, pm.total_mass, subject.trial.rcof_threshold_N, 1.0)


def test_plausibility_warnings(shared_data, tmp_path):
    assert _warnings(_subject(tmp_path, shared_data)) == []

    def big_shear(c, t):
        c["1_ground_force_vx"] *= 8.0
        return t
    w = _warnings(_subject(tmp_path, shared_data, grf_file=str(_mutated_grf(shared_data, tmp_path, big_shear))))
    assert any("exceeds the dry floor's mu 1" in x for x in w)

    def zero_cop(c, t):
        c["1_ground_force_px"][:] = 0.0
        c["1_ground_force_pz"][:] = 0.0
        c["1_ground_force_py"][:] = 0.0
        return t
    w = _warnings(_subject(tmp_path, shared_data, grf_file=str(_mutated_grf(shared_data, tmp_path, zero_cop))))
    assert sum("no centre of pressure for the left foot" in x for x in w) == 1   # said once

    w = _warnings(_subject(tmp_path, shared_data, mass_kg=110.0))
    assert any("impulse above body weight" in x and "mass_kg" in x for x in w)

    def shifted(c, t):
        return t + 1.0  # GRF 1-3.5 s vs IK 0-2.5 s
    w = _warnings(_subject(tmp_path, shared_data, grf_file=str(_mutated_grf(shared_data, tmp_path, shifted))))
    assert any("overlap only" in x for x in w)


def test_inspect_prints_impulse_and_warnings(shared_data, tmp_path):
    proc = _run("inspect", _subject_file(tmp_path, shared_data, mass_kg=110.0))
    assert proc.returncode == 0, proc.stderr
    assert "impulse above BW" in proc.stdout and "pelvis's changes by" in proc.stdout
    assert "warning: mean vertical GRF" in proc.stdout


# ------------------------------------------------------------------------------------------ 7. init
def test_init_reproduces_shipped_subject(shared_data, tmp_path):
    out = tmp_path / "sub.yaml"
    proc = _run("init", "--osim", shared_data / "subject01.osim", "--ik", shared_data / "subject01_walk_IK.mot",
                "--grf", shared_data / "subject01_walk_grf.mot", "--leg", "l", "--out", out)
    assert proc.returncode == 0, proc.stderr
    text = out.read_text()
    assert "problem: " in text and "paper_tracking.yaml" in text and "# [data]" in text
    assert not any(line.split(":")[1].strip().strip('"').startswith("/") for line in text.splitlines()
                   if line.strip().startswith(("ik_file", "grf_file", "osim_file", "problem")))  # relative paths
    new, old = load_subject(out), load_subject(SHIPPED)
    w_new, w_old = _window(new), _window(old)
    dt = float(np.median(np.diff(w_old.raw.grf_time)))
    assert abs(w_new.heel_contact_s - w_old.heel_contact_s) <= dt
    assert abs(w_new.belt_speed_m_s - w_old.belt_speed_m_s) <= 0.02
    assert new.leading_leg == old.leading_leg and new.mass_kg == pytest.approx(old.mass_kg)
    assert {s: c.force for s, c in new.trial.grf_columns.items()} == {"l": "1_ground_force_v", "r": "ground_force_v"}
    # the per-foot heel shift is fitted afterwards by `slipocp fit-shoe` (it needs the contact model), not by init
    assert new.shoe == old.shoe.model_copy(update={"heel_shift_m": {}}) and new.contact == old.contact
    again = _run("init", "--osim", shared_data / "subject01.osim", "--ik", shared_data / "subject01_walk_IK.mot",
                 "--grf", shared_data / "subject01_walk_grf.mot", "--out", out)
    assert again.returncode == 2 and "--force" in again.stderr and len(again.stderr.strip().splitlines()) == 1
    assert out.read_text() == text


def test_init_refuses_what_it_cannot_decide(shared_data, tmp_path):
    g = read_sto(shared_data / "subject01_walk_grf.mot")
    cols = {n: np.array(g.column(n), float) for n in g.columns if not n.startswith("1_")}  # one plate only
    grf = write_sto(tmp_path / "one.mot", np.array(g.time), cols, name="grf", in_degrees=False)
    proc = _run("init", "--osim", shared_data / "subject01.osim", "--ik", shared_data / "subject01_walk_IK.mot",
                "--grf", grf, "--out", tmp_path / "x.yaml")
    assert proc.returncode == 2 and "need exactly 2" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.yaml").exists()


# ------------------------------------------------------------------------------------------ end to end
@pytest.mark.slow
def test_other_lab_init_inspect_solve_sweep(shared_data, tmp_path):
    """The other lab's files, no hand edits: init -> inspect -> solve (short mesh) -> sweep."""
    files = other_lab(shared_data, tmp_path / "lab")
    out = tmp_path / "lab" / "other_lab.yaml"
    proc = _run("init", "--osim", files["osim"], "--ik", files["ik"], "--grf", files["grf"], "--out", out)
    assert proc.returncode == 0, proc.stderr
    text = out.read_text()
    assert "coordinate_map" in text and "/jointset/back/lumbar/value" in text and "grf_columns" in text
    proc = _run("inspect", out, "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert info["belt_speed_m_s"] == 0.0
    assert any("already loaded at the first sample" in w for w in info["warnings"])
    results = tmp_path / "results"
    proc = _run("solve", out, "--set", "mesh.intervals=20", "--quiet", "--results", results)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (run,) = [p for p in (results / "other_lab").iterdir() if p.is_dir()]
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "converged"
    assert any("overground" in w for w in summary["warnings"])
    proc = _run("sweep", run, "--mu-start", "0.5", "--mu-step", "0.1", "--mu-floor", "0.1", "--quiet")
    assert proc.returncode == 0, proc.stdout + proc.stderr


# ------------------------------------------------------------------------------------------ 6. figures
def _keep_figure(monkeypatch):
    """Capture the figure a plots function draws (and still write the PNG)."""
    from slipocp.reports import plots

    kept = []
    real = plots._finish

    def finish(fig, path):
        kept.append(fig)
        monkeypatch.setattr(plots.pyplot(), "close", lambda f: None)  # keep it open for the checks
        return real(fig, path)
    monkeypatch.setattr(plots, "_finish", finish)
    return kept, real


def _inside_figure(fig, artist) -> bool:
    fig.canvas.draw()
    box = artist.get_window_extent(fig.canvas.get_renderer())
    return box.x0 >= 0 and box.x1 <= fig.bbox.width + 0.5 and box.y1 <= fig.bbox.height + 0.5


def test_figures_show_their_peaks_fit_their_titles_and_arrows(monkeypatch, tmp_path):
    from slipocp.reports import plots

    kept, _ = _keep_figure(monkeypatch)
    t = np.arange(20) / 100.0
    t_fine = np.linspace(0, 0.19, 191)
    curve = 0.2 * np.exp(-((t_fine - 0.015) / 0.01) ** 2) + 0.1   # peak at 15 ms, between samples
    samples = np.interp(t, t_fine, curve)
    long = "a_subject_with_a_rather_long_name_from_another_lab: dry tracking (ipopt, 89 elements/foot)"
    plots.rcof_figure(tmp_path / "rcof.png", t, samples, t_fine, curve, float(curve.max()), float(curve.max()),
                      title=long, t_exp_fine=t_fine, rcof_exp_fine=curve, peak_exp_time_s=0.015, peak_sim_time_s=0.015)
    fig = kept[-1]
    ax = fig.axes[0]
    ys = np.concatenate([np.asarray(line.get_ydata(), float) for line in ax.get_lines()])
    assert np.isclose(ys, curve.max()).any() and samples.max() < curve.max() - 0.01  # peak drawn, not in samples
    assert _inside_figure(fig, ax.title)
    # Fig. 5: onset arrows stay inside their axes, below the title
    q = {"hip_flexion_l": 10 + 0 * t_fine, "knee_flexion_l": 20 * t_fine / 0.19}
    trials = [(mu, {k: v - (1 - mu) * 50 * np.maximum(t_fine - 0.1, 0) for k, v in q.items()}) for mu in (0.1, 0.5)]
    onsets = {mu: {"hip_flexion_l": 0.12, "knee_flexion_l": 0.17} for mu, _ in trials}
    plots.slip_family_figure(tmp_path / "fig5.png", "l", t_fine, q, trials, 0.14, onsets, title=long)
    fig = kept[-1]
    for ax in fig.axes:
        top = ax.get_ylim()[1]
        for child in ax.texts:
            assert child.xyann[1] <= top + 1e-9  # the arrow's tail is inside the axes
    assert _inside_figure(fig, fig.axes[0].title)


# ------------------------------------------------------------------------------------------ issue 25.2
def _grf_changed(shared: Path, path: Path, shift: float = 0.0, scale: float = 1.0, swap: bool = False) -> Path:
    """The shared GRF file with every time shifted or scaled (ms), or the two plates' names swapped."""
    g = read_sto(shared / "subject01_walk_grf.mot")
    cols = {n: np.array(g.column(n), float) for n in g.columns}
    if swap:
        cols = {(n[2:] if n.startswith("1_") else "1_" + n): v for n, v in cols.items()}
    return write_sto(path, np.array(g.time) * scale + shift, cols, name="grf", in_degrees=False)


def _init(shared, tmp_path, grf, *extra, ik=None):
    out = tmp_path / "lab.yaml"
    proc = _run("init", "--osim", shared / "subject01.osim", "--ik", ik or shared / "subject01_walk_IK.mot",
                "--grf", grf, "--out", out, *extra)
    return proc, out


@pytest.mark.parametrize("shift", [0.5, -0.5, 0.1])
def test_init_refuses_a_shifted_grf_time_base(shared_data, tmp_path, shift):
    """GRF times +0.5 s (about half a stride): init wrote l: ground_force_v - the right plate - with a
    comment that the data showed it, exit 0.  Each plate's CoP does lie under *a* heel then; only
    the time bases tell: the IK's samples must lie inside the forces' range."""
    proc, out = _init(shared_data, tmp_path, _grf_changed(shared_data, tmp_path / "grf.mot", shift=shift))
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "grf.mot" in proc.stderr and "time offset" in proc.stderr and not out.exists()


def test_init_grf_in_milliseconds_names_the_grf_file(shared_data, tmp_path):
    """Was refused with a message about the belt speed naming the IK file."""
    proc, out = _init(shared_data, tmp_path, _grf_changed(shared_data, tmp_path / "grf_ms.mot", scale=1000.0))
    assert proc.returncode == 2 and "grf_ms.mot" in proc.stderr and "milliseconds" in proc.stderr, proc.stderr
    assert proc.stderr.startswith(f"error: {tmp_path / 'grf_ms.mot'}") and not out.exists()


def test_init_checks_the_mapping_against_the_feet_motion(shared_data, tmp_path):
    """An ExternalLoads file that maps each foot to the other foot's plate (the plates' names
    swapped in the GRF file): the left 'plate' is loaded while the left foot swings.  Was refused
    by a later belt-speed check naming init's own temporary draft."""
    grf = _grf_changed(shared_data, tmp_path / "grf_swapped.mot", swap=True)
    proc, out = _init(shared_data, tmp_path, grf, "--external-loads", shared_data / "subject01_walk_grf.xml")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "swapped plates" in proc.stderr and "grf_swapped.mot" in proc.stderr
    assert ".slipocp-init-" not in proc.stderr and not out.exists()
    assert not list(tmp_path.glob(".slipocp-init-*")), "no draft is left beside the output"


def test_inspect_warns_when_a_plate_does_not_follow_its_foot(shared_data, tmp_path):
    """The same mismatch in an existing subject file: inspect warns (it did not)."""
    grf = _grf_changed(shared_data, tmp_path / "grf_swapped.mot", swap=True)
    subject = _subject(tmp_path, shared_data, grf_file=str(grf), external_loads_file=None, belt_speed_m_s=BELT,
                       heel_contact_s="auto", grf_columns={"l": {"force": "1_ground_force_v", "point": "1_ground_force_p"},
                                                           "r": {"force": "ground_force_v", "point": "ground_force_p"}})
    fx = foot_x_function(build_model(subject))
    notes = extract_window(load_trial(subject, fx), subject, fx).notes
    assert any("does not follow the left foot's motion" in n for n in notes), notes
    good = _subject(tmp_path, shared_data)
    fx = foot_x_function(build_model(good))
    assert not any("does not follow" in n for n in extract_window(load_trial(good, fx), good, fx).notes)


def test_init_ik_cut_short_names_the_ik_file(shared_data, tmp_path):
    """An IK file that ends before the right foot's contacts was reported as "no heel contact ... in
    <the GRF file>"; the file that is short is the IK file."""
    ik = read_sto(shared_data / "subject01_walk_IK.mot")
    keep = np.array(ik.time) <= 0.5
    cols = {n: np.array(ik.column(n), float)[keep] for n in ik.columns}
    short = write_sto(tmp_path / "ik_short.mot", np.array(ik.time)[keep], cols, name="ik", in_degrees=True)
    proc, out = _init(shared_data, tmp_path, shared_data / "subject01_walk_grf.mot", "--leg", "r", ik=short)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert proc.stderr.startswith(f"error: {short}") and "cut short" in proc.stderr and not out.exists()


@pytest.mark.parametrize("where", ["/proc", "folder", "folder --force"])
def test_init_output_is_checked_before_any_work(shared_data, tmp_path, where):
    """--out under /proc or an existing folder with --force: tracebacks (FileNotFoundError,
    IsADirectoryError) after the whole analysis; the folder's contents are never touched."""
    folder = tmp_path / "existing"
    folder.mkdir()
    (folder / "keep.txt").write_text("keep")
    out = Path("/proc/x.yaml") if where == "/proc" else folder
    proc = _run("init", "--osim", shared_data / "subject01.osim", "--ik", shared_data / "subject01_walk_IK.mot",
                "--grf", shared_data / "subject01_walk_grf.mot", "--out", out, *(["--force"] if "force" in where else []))
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and "--out" in proc.stderr, proc.stderr
    assert (folder / "keep.txt").read_text() == "keep"


def test_init_yaml_honours_the_umask(shared_data, tmp_path):
    """Was 0600 (mkstemp's mode kept by the rename)."""
    import os

    old = os.umask(0o022)
    try:
        proc, out = _init(shared_data, tmp_path, shared_data / "subject01_walk_grf.mot")
    finally:
        os.umask(old)
    assert proc.returncode == 0, proc.stderr
    assert (out.stat().st_mode & 0o777) == 0o644
