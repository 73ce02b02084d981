"""Issue 28 part B: CoP only where loaded, errors against the raw files, a critical mu that is a slip,
a way forward from `inconsistent` - and the adversarial variants of the shared trial (benchmarks/
adversarial.py) through init -> inspect -> solve -> sweep with no hand edits (slow)."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from slipocp import analysis
from slipocp.config import load_subject
from slipocp.conventions import FEET
from slipocp.data import extract_window, load_trial, trial_warnings
from slipocp.errors import InputError
from slipocp.formats.sto import read_sto, write_sto
from slipocp.model.planar import build_model, foot_x_function
from slipocp.ocp.goals import cop_targets
from slipocp.reports.text import error_table, sweep_text, table1_markdown

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("adversarial", ROOT / "benchmarks" / "adversarial.py")
adversarial = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(adversarial)


@pytest.fixture(scope="module")
def quick(shared_data, tmp_path_factory):
    """Each variant's files with the shipped subject file pointed at them (in process, for fast tests)."""
    root = tmp_path_factory.mktemp("quick")
    shipped = yaml.safe_load((ROOT / "subjects" / "opensim_subject01.yaml").read_text())
    out = {}
    for name in ("original", "cop_garbage", "cop_zero"):
        files = adversarial.write_variant(name, root / name, shared_data)
        data = json.loads(json.dumps(shipped))
        data["model"]["osim_file"] = str(files["osim"])
        data["problem"] = str(ROOT / "problems" / "paper_tracking.yaml")
        data["trial"].update({"ik_file": str(files["ik"]), "grf_file": str(files["grf"]),
                              "external_loads_file": str(files["xml"])})
        data["trial"].pop("id_file", None)
        data["trial"].pop("cmc_controls_file", None)
        out[name] = root / name / f"{name}.yaml"
        out[name].write_text(yaml.safe_dump(data, sort_keys=False))
    return out


def _window(subject_file):
    subject = load_subject(subject_file)
    fx = foot_x_function(build_model(subject))
    return subject, extract_window(load_trial(subject, fx), subject, fx)


# ------------------------------------------------------------------------------------------ 3. CoP where loaded
def test_unloaded_cop_garbage_is_not_taken_for_units(quick):
    """OpenSim's M / F at ~0 N (hundreds of metres) is ignored - the window is the original's to the
    bit - while a CoP in millimetres where the plate *is* loaded is still refused."""
    g = read_sto(quick["cop_garbage"].parent / "grf.mot")
    fy, px = np.array(g.column("1_ground_force_vy")), np.array(g.column("1_ground_force_px"))
    assert np.max(np.abs(px[fy < 1.0])) > 100.0 and np.max(np.abs(px[fy > 20.0])) < 2.0   # the garbage is there
    _, garbage = _window(quick["cop_garbage"])
    _, original = _window(quick["original"])
    for side in FEET:
        a, b = garbage.raw.grf[side], original.raw.grf[side]
        np.testing.assert_array_equal(a.cop_x, b.cop_x)
        np.testing.assert_array_equal(garbage.grf[side].cop_x, original.grf[side].cop_x)
        loaded = a.fy > garbage.contact_threshold_N
        assert np.all(np.isnan(a.cop_x[~loaded])) and np.all(np.isfinite(a.cop_x[loaded]))
    cols = {n: np.array(g.column(n), float) for n in g.columns}
    cols["1_ground_force_px"] = np.where(cols["1_ground_force_vy"] > 20.0, cols["1_ground_force_px"] * 1000.0,
                                         cols["1_ground_force_px"])
    folder = quick["cop_garbage"].parent
    write_sto(folder / "mm.mot", np.array(g.time), cols, name="grf", in_degrees=False, overwrite=True)
    bad = folder / "mm.yaml"
    bad.write_text(quick["cop_garbage"].read_text().replace(str(folder / "grf.mot"), str(folder / "mm.mot")))
    with pytest.raises(InputError, match="left foot CoP .* exceeds 20 m at a loaded sample"):
        load_trial(load_subject(bad))


def test_file_without_cop_has_no_cop_anywhere(quick):
    subject, w = _window(quick["cop_zero"])
    assert w.raw.no_cop == ("l", "r")
    for side in FEET:
        assert np.all(np.isnan(w.raw.grf[side].cop_x)) and np.all(np.isnan(w.grf[side].cop_x))
        assert w.grf_splines[side]["cop_x"] is None
    pm = build_model(subject)
    warnings = trial_warnings(w, pm.total_mass * 9.80665, pm.total_mass)
    assert sum("no centre of pressure" in x for x in warnings) == 1 and "both feet" in " ".join(warnings)
    cop = np.vstack([w.grf[s].cop_x for s in FEET])
    normal = np.vstack([w.grf[s].fy for s in FEET])
    assert np.all(cop_targets(cop, normal, 50.0)[2:] == 0.0)   # the CoP goal is gated off, not aimed at x = 0
    e = analysis.cop_errors(np.zeros_like(cop), cop, normal, 50.0)
    assert all(e[s]["rmse_m"] is None and e[s]["samples"] == 0 for s in FEET)


# ------------------------------------------------------------------------------------------ 4. raw errors
def test_raw_errors_are_zero_at_the_raw_samples_and_see_the_time_offset(real_window_subject):
    """A 'solution' through the raw samples themselves has zero error against the raw files (PCHIP
    interpolates its nodes) and the spline's misfit against the smoothed targets; shifting t = 0 by one
    plate sample makes the raw errors non-zero - the heel-contact offset is accounted for."""
    subject, w = real_window_subject
    pm = build_model(subject)
    rot = ("hip_flexion_l", "knee_angle_l", "ankle_angle_r")
    raw = analysis.raw_window(w)
    t, ik = raw["t_ik"], raw["coordinates"]
    nq = len(pm.coordinate_names)
    q = np.zeros((nq, len(t)))
    for n in rot:
        q[pm.idx_q[n]] = ik[n]
    tg = raw["t_grf"]
    grf_on_ik = np.vstack([np.interp(t, tg, row) for row in raw["grf"]])
    e = analysis.raw_tracking_errors(w, rot, pm.idx_q, t, q, grf_on_ik)
    assert all(e["channels"][n]["rmse"] < 1e-9 for n in rot)
    assert e["files"]["ik_samples"] == len(t) >= 10 and e["against"].startswith("raw")
    smooth = analysis.tracking_errors(w, rot, pm.idx_q, t, q, grf_on_ik)
    assert smooth["against"].startswith("smoothed") and max(smooth["channels"][n]["rmse"] for n in rot) > 1e-3
    qg = np.zeros((nq, len(tg)))
    eg = analysis.raw_tracking_errors(w, rot, pm.idx_q, tg, qg, raw["grf"])
    assert all(eg["channels"][c]["rmse"] < 1e-9 for c in ("shear_l", "normal_l", "shear_r", "normal_r"))
    assert eg["files"]["grf_samples"] == len(tg) > 100
    dt = float(np.median(np.diff(w.raw.grf_time)))
    from dataclasses import replace

    late = replace(w, heel_contact_s=w.heel_contact_s + dt)
    shifted = analysis.raw_tracking_errors(late, rot, pm.idx_q, tg, qg, raw["grf"])
    assert shifted["channels"]["normal_r"]["rmse"] > 1.0


@pytest.fixture(scope="module")
def real_window_subject(root, shared_data):
    return _window(root / "subjects" / "opensim_subject01.yaml")


def test_raw_window_is_overground_like_the_model(real_window_subject, shared_data):
    """The raw CoP compared with the model's is the file's lab-frame CoP + belt speed x (t - t0): the
    treadmill -> overground shift, at the plate's own times."""
    subject, w = real_window_subject
    assert w.belt_speed_m_s > 1.0
    raw = analysis.raw_window(w)
    g = read_sto(shared_data / "subject01_walk_grf.mot")
    t_file = np.array(g.time)
    keep = (t_file - w.heel_contact_s >= -1e-9) & (t_file - w.heel_contact_s <= w.window_s + 1e-9)
    lab = np.array(g.column("1_ground_force_px"))[keep]
    fy = np.array(g.column("1_ground_force_vy"))[keep]
    on = fy > w.contact_threshold_N
    np.testing.assert_allclose(raw["cop_x"][0][on], lab[on] + w.belt_speed_m_s * (t_file[keep][on] - w.heel_contact_s),
                               atol=1e-12)
    np.testing.assert_allclose(raw["grf"][1], fy)
    fx = np.array(g.column("1_ground_force_vx"))[keep]
    peak = analysis.peak_rcof(t_file[keep] - w.heel_contact_s, fx, fy, 50.0)
    assert w.peak_rcof_raw("l", 50.0) == pytest.approx(peak)


def _summary_stub(no_cop: bool) -> dict:
    ch = {"pelvis_tilt": {"rmse": 1.0, "max_abs": 2.0, "max_abs_time_s": 0.004}, "shear_l": {"rmse": 3.0, "max_abs": 67.0,
                                                                                              "max_abs_time_s": 0.002}}
    sm = {"pelvis_tilt": {"rmse": 0.9, "max_abs": 1.5}, "shear_l": {"rmse": 2.0, "max_abs": 13.6}}
    acc = {"paper_acceptance": {"all": False}}
    cop = {"l": {"rmse_m": None} if no_cop else {"rmse_m": 0.012, "max_abs_m": 0.02, "mean_m": -0.008},
           "threshold_N": 71.0}
    return {"errors": {"channels": ch, **acc, "files": {"ik_samples": 12, "grf_samples": 114}},
            "errors_smoothed_targets": {"channels": sm, "paper_acceptance": {"all": True}},
            "peak_rcof": {"experimental": 0.21, "experimental_raw": 0.22, "simulated": 0.2},
            "dynamic_consistency": {}, "cop_error": cop, "cop_error_smoothed_targets": cop, "leading_leg": "l",
            "warnings": ["grf.mot has no centre of pressure for both feet"] if no_cop else []}


def test_error_table_puts_raw_first_and_smoothed_beside():
    text = error_table(_summary_stub(False))
    line = next(x for x in text.splitlines() if x.startswith("shear_l"))
    assert "67.00" in line and "13.60" in line and line.index("67.00") < line.index("13.60")
    assert "no against the raw files, yes against the smoothed targets" in text
    assert "raw plate samples: RMS 1.2 cm" in text
    quiet = error_table(_summary_stub(True))
    assert "CoP error" not in quiet and quiet.count("no centre of pressure") == 1   # said once, by the warning


# ------------------------------------------------------------------------------------------ 5. critical mu
def _rows():
    """The issue's case: the knee passes 5 deg at mu 0.83 while the heel moves 0.31 cm; the heel
    slides from 0.64 (and the foot lifts below 0.60, after sliding); at 0.70 the foot lifts first and
    its heel travels 5 cm in the air (0.2 cm on the floor)."""
    out = []
    for mu in np.round(np.arange(0.9, 0.49, -0.01), 2):
        slide = 0.0031 if mu > 0.64 else 0.02 + (0.64 - mu)
        knee = 6.0 if mu <= 0.83 else 2.0
        out.append({"mu": float(mu), "success": True, "knee_rmse_deg": knee, "heel_slip_max_m": slide,
                    "heel_slip_on_floor_m": slide, "leading_foot_lifted": bool(mu < 0.60)})
    out[[r["mu"] for r in out].index(0.7)].update(heel_slip_max_m=0.05, heel_slip_on_floor_m=0.002,
                                                   leading_foot_lifted=True)
    return out


def test_critical_mu_needs_the_heel_to_slide():
    rows = _rows()
    assert analysis.critical_mu_of_trials(rows, 5.0) == 0.64           # knee AND a slide on the floor
    assert analysis.critical_mu_of_trials(rows, 5.0, 0.0) == 0.83      # the knee criterion alone
    assert analysis.slip_onset_mu(rows) == 0.64
    rows[[r["mu"] for r in rows].index(0.7)]["heel_slip_on_floor_m"] = 0.05
    assert analysis.critical_mu_of_trials(rows, 5.0) == 0.70           # the same travel on the floor is a slide
    old = [{k: v for k, v in r.items() if k != "heel_slip_on_floor_m"} for r in rows]   # a sweep.json before it
    assert analysis.slip_onset_mu(old) == 0.64 and analysis.critical_mu_of_trials(old, 5.0) == 0.64


def test_heel_slip_on_floor_stops_at_the_lift():
    t = np.linspace(0, 0.19, 20)
    d = np.linspace(0, 0.1, 20)
    assert analysis.heel_slip_on_floor(t, d, 0 * d, float("nan")) == pytest.approx(0.1)
    assert analysis.heel_slip_on_floor(t, d, 0 * d, t[10]) == pytest.approx(d[9])


def test_a_bounce_at_heel_strike_does_not_end_the_slide():
    """With the foot's normal force: travel counts between loaded samples only.  A 2-sample bounce at
    heel strike (the first lift) then 8 cm on the floor is a slide of ~8 cm, not 0; travel while the foot
    is in the air (normal < 10 N) is left out."""
    t = np.linspace(0, 0.19, 20)
    d = np.linspace(0, 0.08, 20)
    normal = np.full(20, 400.0)
    normal[1:3] = 0.0                                     # unloaded 10-20 ms: slip_realism calls it a lift
    lift_s = float(t[1])
    assert analysis.heel_slip_on_floor(t, d, 0 * d, lift_s) == pytest.approx(0.0)      # before the rule
    step = d[1] - d[0]
    assert analysis.heel_slip_on_floor(t, d, 0 * d, lift_s, normal=normal) == pytest.approx(0.08 - 3 * step)
    air = normal.copy()
    air[5:] = 0.0                                         # lifted for good at 5 samples: the air travel is out
    assert analysis.heel_slip_on_floor(t, d, 0 * d, lift_s, normal=air) == pytest.approx(step)


def test_sweep_prints_both_numbers_and_table1_names_its_rule():
    rows = _rows()
    summary = {"critical_mu": 0.64, "critical_mu_knee_only": 0.83, "heel_slip_at_knee_only_m": 0.0031,
               "slip_onset_mu": 0.64, "slip_onset_threshold_m": 0.01, "leading_leg": "l", "subject": "x",
               "criterion": {"critical_knee_rmse_deg": 5.0, "critical_heel_slip_m": 0.01,
                             "critical_rule": analysis.critical_rule(5.0, 0.01)},
               "table1": {"above": {j: {"rmse_deg": 1.0, "max_abs_deg": 2.0} for j in ("hip_flexion_l", "knee_angle_l")},
                          "below": {j: {"rmse_deg": 6.0, "max_abs_deg": 9.0} for j in ("hip_flexion_l", "knee_angle_l")},
                          "n_above": 26, "n_below": 15},
               "mu": {"n_trials": len(rows), "single": None}, "timing": {"trials_s": 1.0, "per_trial_s": 0.02,
                                                                         "threads": 2},
               "knee_diverges_before_hip": {"trials": 0}, "trials": rows}
    text = sweep_text(summary)
    assert "critical mu 0.640" in text and "knee criterion alone 0.830" in text and "0.31 cm" in text
    assert "slip-onset mu 0.640" in text
    md = table1_markdown(summary, "x")
    assert "slides more than 1 cm" in md and "while on the floor" in md and "**0.64**" in md and "knee RMSE alone it would be 0.83" in md


# ------------------------------------------------------------------------------------------ 6. way forward
@pytest.mark.slow
def test_inconsistent_coarse_mesh_is_refined_before_any_swarm(root):
    """Subject 2 on 8 intervals is `inconsistent` (the forward run misses by ~15 deg; on 10 intervals the
    solver since issue 26 is consistent): the smoothed-contact forward run misses as much, so the mesh is
    diagnosed, refined to 16 intervals, and the solve ends `converged` there, before the swarm rescue
    (5.8x the first solve on the old code) is needed."""
    from slipocp.tracking.prepare import prepare
    from slipocp.tracking.track import track

    prep = prepare(root / "subjects" / "subject2.yaml", ["mesh.intervals=8", "homotopy.coarse_intervals=8"])
    res = track(prep, progress=False)
    gap = res.gap
    assert gap["needed"] and gap["status_before"] == "inconsistent" and gap["diagnosis"]["cause"] == "mesh"
    assert gap["diagnosis"]["mesh_gap_ratio"] > 1.0
    assert gap["attempts"][0]["step"] == "mesh 16 intervals"
    assert res.status == "converged" and res.problem.mesh.intervals == 16 and res.check["max_rms_deg"] < 1.0
    assert not res.rescue["needed"]
    assert "--set mesh.intervals=16" in gap["advice"]


def test_advice_names_settings():
    from slipocp.config import Problem
    from slipocp.tracking.gap import advice

    record = {"status_after": "inconsistent", "diagnosis": {"cause": "smoothing", "gap_ratio": 1.44,
                                                            "mesh_gap_ratio": 0.4},
              "check_after": {"worst_channel": "knee_angle_l", "worst_time_s": 0.12, "gap_ratio": 1.3},
              "attempts": [{"remedy": "smoothing", "kept": True}], "settings": {}}
    text = advice(record, Problem())
    assert "knee_angle_l departs most at 120 ms" in text and "smoothing" in text
    assert "--set homotopy.gap_smoothing_factors=" in text and "--set mesh.intervals=100" in text
    assert "acceptance.consistency_rotation_rms_deg=2" in text


# ------------------------------------------------------------------------------------------ must show: variants
def _slipocp(capsys, *args) -> tuple[int, str, str]:
    """``python -m slipocp ARGS`` in this process (the CLI's own main; saves the interpreter start and the
    imports of four commands per variant): (exit code, stdout, stderr)."""
    from slipocp.cli import main

    capsys.readouterr()
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def _pipeline(capsys, variant: str, shared: Path, tmp_path: Path, sets: list) -> dict:
    """init (no hand edits) -> inspect -> solve (short mesh) -> sweep (0.3 to 0.1) of one variant."""
    files = adversarial.write_variant(variant, tmp_path / "files", shared)
    subject = tmp_path / "files" / f"{variant}.yaml"
    code, out, err = _slipocp(capsys, "init", "--osim", files["osim"], "--ik", files["ik"], "--grf", files["grf"],
                              "--external-loads", files["xml"], "--leg", files["leg"], "--out", subject)
    assert code == 0, err
    code, out, err = _slipocp(capsys, "inspect", subject, "--json")
    assert code == 0, err
    info = json.loads(out)
    results = tmp_path / "results"
    code, table, err = _slipocp(capsys, "solve", subject, *[a for s in sets for a in ("--set", s)], "--results",
                                results)
    (run,) = [p for p in (results / subject.stem).iterdir() if p.is_dir()]
    summary = json.loads((run / "summary.json").read_text())
    assert code == 0, (summary["status"], table, err[-2000:])
    code, sweep_out, err = _slipocp(capsys, "sweep", run, "--mu-start", "0.3", "--mu-step", "0.05", "--mu-floor", "0.1",
                                    "--quiet")
    assert code == 0, err
    swept = json.loads(next(run.glob("sweep*/sweep.json")).read_text())
    return {"info": info, "summary": summary, "table": table, "run": run, "sweep_text": sweep_out, "sweep": swept}


def _raw_beside_smoothed(out: dict) -> None:
    """Every error is against the raw files, the smoothed one beside it; the targets are in the run."""
    s = out["summary"]
    assert s["errors"]["against"].startswith("raw") and s["errors_smoothed_targets"]["against"].startswith("smoothed")
    assert set(s["errors"]["channels"]) == set(s["errors_smoothed_targets"]["channels"])
    assert "against the raw files" in out["table"] and "against the smoothed targets" in out["table"]
    for name in ("targets_kinematics.mot", "targets_grf.mot"):
        assert read_sto(out["run"] / name).time[-1] == pytest.approx(0.19)
    assert "knee criterion alone" in out["sweep_text"] and "slip-onset mu" in out["sweep_text"]
    assert out["sweep"]["criterion"]["critical_heel_slip_m"] == 0.01


@pytest.mark.slow
def test_variant_unloaded_cop_garbage(capsys, shared_data, tmp_path):
    out = _pipeline(capsys, "cop_garbage", shared_data, tmp_path, adversarial.SHORT_DEFAULT)
    _raw_beside_smoothed(out)
    cop = out["summary"]["cop_error"]["l"]
    assert cop["samples"] > 50 and cop["rmse_m"] < 0.05   # the plate's loaded samples, in metres
    assert not any("centre of pressure" in w for w in out["summary"]["warnings"])


@pytest.mark.slow
def test_variant_file_without_cop(capsys, shared_data, tmp_path):
    out = _pipeline(capsys, "cop_zero", shared_data, tmp_path, adversarial.SHORT_DEFAULT)
    _raw_beside_smoothed(out)
    s = out["summary"]
    assert all(s["cop_error"][side]["rmse_m"] is None for side in FEET)
    assert s["cop_error"]["no_cop_in_file"] == ["l", "r"]
    assert "CoP error (normal" not in out["table"] and out["table"].count("no centre of pressure") == 1
    assert sum("no centre of pressure" in w for w in out["info"]["warnings"]) == 1


@pytest.mark.slow
def test_variant_first_sample_loaded_on_the_right(capsys, shared_data, tmp_path):
    """The right foot leads from the first sample, the left is in late stance there with no data before
    t = 0: the raw files see the trailing foot's first milliseconds that the 100 Hz targets skip."""
    out = _pipeline(capsys, "right_first", shared_data, tmp_path, adversarial.SHORT["right_first"])
    _raw_beside_smoothed(out)
    s = out["summary"]
    assert s["leading_leg"] == "r" and any("already loaded at the first sample" in w for w in out["info"]["warnings"])
    raw, smooth = s["errors"]["channels"]["normal_l"], s["errors_smoothed_targets"]["channels"]["normal_l"]
    assert raw["samples"] > 5 * smooth["samples"]
    assert s["heel_contact_s"] == pytest.approx(adversarial.RIGHT_HC_S + 0.002, abs=0.002)


def test_swarm_rescue_stops_when_the_swarm_found_nothing(monkeypatch):
    """A swarm whose best never improved on its first generation is not followed by an IPOPT re-solve
    from it (that restarts about where the solve failed): recorded as skipped, nothing solved."""
    from types import SimpleNamespace

    from slipocp.config import Problem
    from slipocp.tracking import track as T

    flat = SimpleNamespace(iterations=40, objective=5.0, history=[(0.0, 5.0), (1.0, 5.0)], u=np.zeros((7, 20)))
    monkeypatch.setattr(T, "data_guess", lambda *a, **k: SimpleNamespace(u=np.zeros((7, 20))))
    monkeypatch.setattr(T, "run_swarm", lambda *a, **k: flat)

    def no_solve(*a, **k):
        raise AssertionError("IPOPT re-solve after a swarm that found nothing")
    monkeypatch.setattr(T, "solve_tracking", no_solve)
    monkeypatch.setattr(T, "forward_guess", no_solve)
    prep = SimpleNamespace(plant=None, window=SimpleNamespace(window_s=0.19), init=None)
    sol, info = T._rescue(prep, Problem(), False, False, lambda m: None)
    assert sol is None and "did not improve" in info["skipped"] and info["swarm_start_cost"] == 5.0


def test_inspect_reports_the_raw_peak_rcof_beside_the_smoothed(root):
    """`inspect` prints the leading and trailing peak RCOF of the plate's own samples beside the smoothed
    GRF's (issue 28B: no figure against smoothed data alone); the raw one is the file's own maximum."""
    from slipocp.jobs.inspect import inspect
    from slipocp.reports.text import inspect_text
    from slipocp.tracking.prepare import prepare

    info = inspect(root / "subjects" / "opensim_subject01.yaml")
    raw, smooth = info["peak_rcof_experimental_raw"], info["peak_rcof_experimental"]
    prep = prepare(root / "subjects" / "opensim_subject01.yaml")
    w, threshold = prep.window, prep.subject.trial.rcof_threshold_N
    t = w.raw.grf_time - w.heel_contact_s
    g = w.raw.grf[prep.subject.leading_leg]
    keep = (t >= -1e-9) & (t <= w.window_s + 1e-9) & (g.fy > threshold)
    assert raw["leading"] == pytest.approx(float(np.max(np.abs(g.fx[keep]) / g.fy[keep])), rel=1e-12)
    assert abs(raw["leading"] - smooth["leading"]) < 0.05 and raw["leading"] != smooth["leading"]
    assert f"raw plate samples: leading {raw['leading']:.3f}" in inspect_text(info)
