"""Muscle-driven results as tables, sentences and study tasks (issue 27), on hand-made inputs: the numbers
printed are the numbers given; the study expands a muscle variant onto the shared torque solve."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from slipocp.reports.muscles import answer_sentence, muscle_section, replay_table_markdown, variant_row
from slipocp.tracking.muscles import ON_THRESHOLD, cmc_comparison


def _table():
    def rec(hip100, hip190, knee100, knee190, heel100, heel190):
        return {"hip_100": hip100, "hip_190": hip190, "knee_100": knee100, "knee_190": knee190, "heel_100": heel100,
                "heel_190": heel190}

    return {"summary": {"torques": {"critical_mu": 0.13, "slip_onset_mu": 0.15},
                        "muscles": {"critical_mu": 0.10, "slip_onset_mu": 0.14}},
            "rows": [{"mu": 0.05, "torques": rec(-0.4, 3.5, 2.4, 22.9, 0.019, 0.133),
                      "muscles": rec(-0.4, -3.4, 2.5, 22.7, 0.019, 0.127)},
                     {"mu": 0.13, "torques": rec(-0.1, -7.5, 0.6, 22.9, 0.004, 0.080),
                      "muscles": rec(-0.1, -1.4, 0.5, 6.0, 0.004, 0.034)}]}


def test_replay_table_and_answer_carry_the_numbers():
    t = _table()
    md = replay_table_markdown(t)
    assert "| critical mu (knee RMSE > 5 deg) | 0.13 | 0.10 |" in md
    assert "| 0.13 | -0.1 / -0.1 | -7.5 / -1.4 | +0.6 / +0.5 | +22.9 / +6.0 | 0.4 / 0.4 | 8.0 / 3.4 |" in md
    s = answer_sentence(t)
    assert "from 0.13 to 0.10" in s and "3.4 cm instead of 8.0 cm" in s and "12.7 cm (torque replay 13.3 cm)" in s
    assert "differ by at most 0.1 deg" in s


def test_muscle_section_reads_every_cell_from_the_records():
    summary = {"status": "converged", "verdict": {"worst": "knee 0.06 deg"}, "iterations": 248,
               "timing": {"solve_s": 314.0},
               "errors": {"summary": {"rotation_rmse_deg_max": 1.67}},
               "cmc": {"median_correlation": 0.29, "mean_on_off_agreement": 0.80},
               "comparison_with_torque_driven": {
                   "worst_by_group": {"rotation": {"muscles": 1.67, "torques": 1.68},
                                      "shear": {"muscles": 2.77, "torques": 3.28}},
                   "against": "raw", "worst_by_group_smoothed_targets": {"rotation": {"muscles": 1.60, "torques": 1.62},
                                                       "shear": {"muscles": 2.10, "torques": 2.50}},
                   "joints": {"knee_angle_l": {"net_rms_diff_Nm": 1.5, "reserve_rms_Nm": 0.01,
                                               "reserve_rms_fraction_of_peak": 0.0004},
                              "lumbar_extension": {"net_rms_diff_Nm": 2.5}}}}
    sweep = {"critical_mu": 0.10, "slip_onset_mu": 0.14,
             "trials": [{"mu": 0.1, "success": True, "knee_rmse_deg": 5.7, "heel_slip_end_m": 0.086},
                        {"mu": 0.05, "success": True, "knee_rmse_deg": 10.0, "heel_slip_end_m": 0.127}]}
    recs = [{"variant": "baseline", "summary": summary, "sweep": sweep, "overrides": []},
            {"variant": "no_force_velocity", "summary": {"status": "failed"}, "sweep": None, "overrides": ["x"]}]
    row = variant_row(recs[0])
    assert (row["critical_mu"], row["knee_rmse_010"], row["heel_005"], row["reserve_rms_max_Nm"]) == (0.10, 5.7, 0.127, 0.01)
    md = muscle_section(recs, _table())
    assert "| shear RMSE vs the raw files, worst channel (N) | 2.77 (smoothed targets 2.10) | 3.28 (smoothed targets 2.50) |" in md
    assert "| largest reserve RMS / peak joint moment | 0.04 % | — |" in md
    assert "0.29 / 80 %" in md and "**Answer.** Replaying" in md
    assert "| no_force_velocity | failed (— deg / — N m) | — |" in md


def test_cmc_comparison_finds_the_same_signal(shared_data):
    """Our 'excitations' set to the CMC file's own (smoothed) signal correlate ~1 and agree on/off."""
    from slipocp.formats.sto import read_sto

    cmc_file = shared_data / "subject01_walk_CMC_controls.sto"
    table = read_sto(cmc_file)
    hc, T = 1.245, 0.19
    t_nodes = np.linspace(0, T, 20)
    names = ("vasti_l", "soleus_r", "tib_ant_l")
    fine = np.arange(hc - 0.01, hc + T + 0.0105, 0.001)
    e = []
    for m in names:
        raw = np.interp(fine, table.time, table.column(m))
        smooth = np.convolve(raw, np.ones(21) / 21, mode="same")[10:-10]
        e.append(np.interp(hc + t_nodes, hc + np.arange(len(smooth)) * 0.001, smooth))
    e = np.array(e)
    sol = SimpleNamespace(t_nodes=t_nodes, e=e, t=t_nodes, act=e)
    r = cmc_comparison(sol, SimpleNamespace(heel_contact_s=hc), names, cmc_file)
    for m in names:
        assert r["muscles"][m]["correlation"] > 0.97, m
        assert r["muscles"][m]["on_off_agreement"] > 0.9, m
    assert r["on_threshold"] == ON_THRESHOLD and len(r["series"]["vasti_l"]["cmc_raw"]) == 191
    flat = SimpleNamespace(t_nodes=t_nodes, e=np.full((3, 20), 0.5), t=t_nodes, act=np.full((3, 20), 0.5))
    assert cmc_comparison(flat, SimpleNamespace(heel_contact_s=hc), names, cmc_file)["muscles"]["vasti_l"][
        "correlation"] is None


def test_study_puts_muscle_variants_on_the_shared_torque_solve(shared_data, root):
    from slipocp.study.config import load_study
    from slipocp.study.run import expand, split_muscle_overrides

    assert split_muscle_overrides(["actuation=muscles", "muscles.tendon=compliant", "mesh.intervals=20"]) == (
        ["mesh.intervals=20"], ["actuation=muscles", "muscles.tendon=compliant"])
    tasks = expand(load_study(root / "studies" / "muscles.yaml"))
    dry = [t for t in tasks if t.kind == "dry"]
    assert len(dry) == 1 and set(dry[0].labels["aliases"]) == {"muscles", "compliant_tendon", "no_force_velocity",
                                                               "tau_x0.5", "tau_x1.5"}
    mdry = {t.labels["variant"]: t for t in tasks if t.kind == "muscle_dry"}
    assert len(mdry) == 5 and all(t.deps == (dry[0].id,) for t in mdry.values())
    assert len({t.id for t in mdry.values()}) == 5
    msweep = [t for t in tasks if t.kind == "muscle_sweep"]
    assert {t.deps[0] for t in msweep} == {t.id for t in mdry.values()}
    assert [t.kind for t in tasks].count("sweep") == 1   # the torque replay's sweep
    with pytest.raises(Exception, match="actuation=muscles"):
        from slipocp.study.run import _muscle_task
        study = load_study(root / "studies" / "muscles.yaml")
        _muscle_task(study, study.subject_files[0], study.window_list()[0], "bad", ["muscles.tendon=compliant"], 1,
                     dry[0], ["muscles.tendon=compliant"])


def test_muscles_command_refuses_bad_input_in_one_line(tmp_path, capsys):
    from slipocp.cli import main

    assert main(["muscles", str(tmp_path / "no_such_run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "no_such_run" in err[0]
    assert main(["sweep", str(tmp_path / "no_such_run")]) == 2
