"""A reduced reproduction: one subject, a short sweep, a tiny swarm; the report's numbers must
be the runs' own (read back from their summary files), not typed in."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from slipocp.jobs.reproduce import PAPER, run


def _row(md: str, label: str) -> list[str]:
    for line in md.splitlines():
        if line.startswith(f"| {label} |"):
            return [c.strip() for c in line.strip("|").split("|")][1:]
    raise AssertionError(f"row {label!r} not in the report")


@pytest.mark.slow
def test_reduced_reproduction_reads_its_runs(tmp_path):
    path = run(tmp_path, swarm_iterations=3, mu_floor=0.6, only=["subject2"], log=lambda m: None)
    md = path.read_text()
    assert md.startswith("# Reproduction of Mahboobin")
    assert "git commit" in md and "casadi" in md and "`python -m slipocp reproduce`" in md
    runs = json.loads(path.with_suffix(".json").read_text())
    dry = runs["subject2"]["dry"]
    summary = json.loads((tmp_path / "subject2" / dry["run_id"] / "summary.json").read_text())
    assert summary == json.loads(json.dumps(dry))                    # the report used the file's content
    paper, ours = _row(md, "leading knee RMSE (deg)")
    assert paper == f"<{PAPER['subject2']['lead_knee_rmse_deg']:.1f}"
    raw, smoothed = ours.split()   # against the raw files, the smoothed targets in parentheses (issue 28)
    assert float(raw) == pytest.approx(summary["errors"]["channels"]["knee_angle_l"]["rmse"], abs=0.005)
    assert float(smoothed.strip("()")) == pytest.approx(
        summary["errors_smoothed_targets"]["channels"]["knee_angle_l"]["rmse"], abs=0.005)
    paper, ours = _row(md, "peak RCOF, simulation")
    assert float(ours) == pytest.approx(summary["peak_rcof"]["simulated"], abs=5e-4)
    sweep = json.loads(next((tmp_path / "subject2" / dry["run_id"]).glob("sweep*/sweep.json")).read_text())
    assert sweep["mu"]["floor"] == 0.6
    cells = _row(md, "Table 1: hip RMSE, μ above critical (deg)")
    assert float(cells[1]) == pytest.approx(sweep["table1"]["above"]["hip_flexion_l"]["rmse_deg"], abs=0.005)
    cost = _row(md, "eq. 3 cost (forward simulation)")
    comp = runs["subject2"]["compare"]
    assert float(cost[0]) == pytest.approx(comp["ipopt"]["eq3_cost_forward"], rel=1e-3)
    # a number outside the paper's tolerance gets its line of explanation
    assert "## Differences from the paper, explained" in md
    assert re.search(r"- subject2, .* — ", md)
    assert (tmp_path / "figures" / "subject2_fig3.png").exists()


def test_real_trial_columns_come_first_and_synthetic_subjects_are_labelled():
    """Issue 12 item 8: the real trial reads first; the paper subjects say they are synthetic known-answer cases."""
    from slipocp.reports.reproduction import _real_first, _table_head

    head = _table_head("quantity", ["subject1"], ["real"])
    rows = _real_first(head + ["| rmse | <6.0 | 0.65 | 1.87 |"], 1)
    assert rows[0] == "| quantity | real trial ours | subject1 (synthetic known-answer) paper | subject1 ours |"
    assert rows[1].count("---") == 4
    assert rows[2] == "| rmse | 1.87 | <6.0 | 0.65 |"
    assert _real_first(["plain text", "| a | b |"], 0) == ["plain text", "| a | b |"]


def test_sensitivity_row_reads_every_cell_from_the_run_files(tmp_path):
    """Issue 12 item 7: the sensitivity table's figures are the run files' numbers (critical mu, directions at
    critical - 0.02 and 0.05, knee max extension, heel slip), nothing recomputed."""
    from slipocp.reports.sensitivity import Row, row_figures, table_markdown

    dry, sweep = tmp_path / "dry", tmp_path / "dry" / "sweep"
    sweep.mkdir(parents=True)
    (dry / "summary.json").write_text(json.dumps({"status": "converged", "errors": {"summary": {
        "rotation_rmse_deg_max": 1.87, "normal_rmse_N_max": 14.9}}}))

    def trial(mu, knee, hip, slip, lifted=False):
        return {"mu": mu, "success": True, "knee_diff_end_deg": knee, "hip_diff_end_deg": hip,
                "heel_slip_max_m": slip, "leading_foot_lifted": lifted}
    trials = [trial(0.20, 0.1, 0.0, 0.0), trial(0.14, 20.0, 3.0, 0.02), trial(0.12, 24.0, -3.0, 0.05, True),
              trial(0.05, 25.0, 5.0, 0.14)]
    (sweep / "sweep.json").write_text(json.dumps({
        "mu": {"step": 0.01}, "trials": trials, "critical_mu": 0.14, "criterion": {"critical_knee_rmse_deg": 5.0},
        "peak_rcof_experimental_braking": 0.152, "critical_minus_peak_rcof_exp_braking": -0.012,
        "realism": {"knee_max_extension_deg": 4.3, "lifted_trials_mu": [0.12]},
        "knee_diverges_before_hip": {"knee_first": 3, "trials": 3}}))
    f = row_figures(Row("left", "baseline", dry, sweep))
    assert f["critical_mu"] == 0.14 and f["critical_minus_braking"] == -0.012
    assert f["direction_crit_minus_0.02"] == "knee +24°, hip -3° (lift)"
    assert f["direction_0.05"] == "knee +25°, hip +5°"
    assert f["paper_direction_below"] == (2, 3)        # 0.14 and 0.05 both +; 0.12 has the hip extending
    assert f["heel_slip_0.05_cm"] == pytest.approx(14.0)
    # slip onset: the largest mu whose heel slides > 1 cm and does not lift (0.12 lifts, 0.14 slides 2 cm)
    assert f["slip_onset_mu"] == 0.14 and f["onset_minus_braking"] == pytest.approx(-0.012)
    line = table_markdown([f])[2]
    assert "| left | baseline | converged (1.87° / 15 N) | 0.14 (5°) | -0.012 | 0.14 (-0.012) |" in line
    assert "+4.3°" in line


def test_sensitivity_rows_come_from_a_study_table(tmp_path):
    """Issue 17: the sensitivity table can be produced through `slipocp study`: each sweep task of the study's
    table.csv is paired with the dry task it depends on; a dry task whose sweep did not finish has no sweep."""
    from slipocp.reports.sensitivity import rows_from_study

    for name in ("runs/dry-a", "runs/dry-a/sweep-x", "runs/dry-b"):
        (tmp_path / name).mkdir(parents=True)
    (tmp_path / "runs/dry-a/sweep-x/sweep.json").write_text("{}")
    (tmp_path / "table.csv").write_text(
        "task_id,kind,window,leg,variant,depends_on,folder\n"
        "dry-a,dry,left,l,baseline,,runs/dry-a\n"
        "sweep-x,sweep,left,l,baseline,dry-a,runs/dry-a/sweep-x\n"
        "dry-b,dry,right,r,passive_off,,runs/dry-b\n")
    rows = rows_from_study(tmp_path)
    assert [(r.window, r.variant, r.dry.name, r.sweep.name if r.sweep else None) for r in rows] == [
        ("left (l)", "baseline", "dry-a", "sweep-x"), ("right (r)", "passive_off", "dry-b", None)]


def _fake_recover_study(out):
    """A study folder by hand: one dry task, four recover cells - passive, a solved correction, and
    two not run yet - each cell's result.json as slipocp.study.tasks writes it."""
    from slipocp.config import Recovery

    rec = Recovery().model_dump(mode="json")
    labels = {"subject": "s", "window": "left", "leg": "l", "variant": "baseline", "seed": 1}
    tasks = [{"id": "dry-aaaaaaaaaaaa", "kind": "dry", "labels": labels, "params": {"subject_name": "s"},
              "deps": [], "base": "runs"}]
    dry = out / "runs" / "s" / "dry-aaaaaaaaaaaa"
    dry.mkdir(parents=True)
    (dry / "summary.json").write_text(json.dumps({"status": "converged"}))
    peaks = lambda a, b: {"hip_flexion_l": {"peak_abs_Nm": a, "peak_time_s": 0.2, "sign_at_peak": -1 if a else 0,  # noqa: E731
                                            "mean_Nm": -a / 2},
                          "knee_angle_l": {"peak_abs_Nm": b, "peak_time_s": 0.25, "sign_at_peak": -1 if b else 0,
                                           "mean_Nm": -b / 2}}
    cells = [("recover-000000000001", 0.20, 0.05, {"status": "recovered", "reason": None, "method": "passive",
                                                   "effort_N2m2s": 0.0, "peaks": peaks(0.0, 0.0)}),
             ("recover-000000000002", 0.12, 0.05, {"status": "recovered", "reason": None, "method": "ocp",
                                                   "effort_N2m2s": 1234.5, "effort_upper_bound": False,
                                                   "peaks": peaks(120.0, 80.0), "slip_at_latency_m": 0.02}),
             ("recover-000000000003", 0.12, 0.10, None), ("recover-000000000004", 0.20, 0.10, None)]
    for tid, mu, lat, res in cells:
        args = {"mu": mu, "latency_s": lat, "force": False, "recovery": rec, "refine_max_iter": None}
        tasks.append({"id": tid, "kind": "recover", "labels": {**labels, "mu": mu, "latency_s": lat},
                      "params": {"args": args, "force": False}, "deps": ["dry-aaaaaaaaaaaa"], "base": ""})
        if res:
            (dry / tid).mkdir()
            (dry / tid / "result.json").write_text(json.dumps({
                "kind": "recover", "mu": mu, "latency_s": lat, "horizon_s": 0.3, "joints": ["hip_flexion_l", "knee_angle_l"],
                "detail": "test cell", "forward": {"slip_max_m": 0.03}, **res}))
    (out / "tasks.json").write_text(json.dumps({"study": "rec", "tasks": tasks}))


def test_recovery_section_reads_a_study_folder(tmp_path):
    """Issue 16 through issue 17: the map of a study's recover tasks, each cell from its result.json;
    a cell still to run is 'not run', never a verdict; the heat map is drawn next to the report."""
    from slipocp.jobs.reproduce import recovery_section

    _fake_recover_study(tmp_path / "study")
    md = recovery_section(tmp_path / "study", tmp_path / "rep" / "REPRODUCTION.md")
    assert "Produced through `slipocp study`" in md
    assert "| 0.12 | 1234 | not run |" in md and "| 0.20 | passive | not run |" in md
    assert "2 recovered, 0 fall (infeasible), 0 undecided (solver trouble: no proof either way), 2 not run yet" in md
    assert (tmp_path / "rep" / "figures" / "recovery_map.png").stat().st_size > 1000


def test_recovery_section_reads_old_and_new_counts(tmp_path):
    """recovery.json files written before the rename say fall_solver_trouble; both read as undecided."""
    from slipocp.jobs.reproduce import recovery_section
    from slipocp.study.recovery_maps import maps_from_study

    _fake_recover_study(tmp_path / "study")
    summary = next(iter(maps_from_study(tmp_path / "study").values()))
    for key in ("undecided", "fall_solver_trouble"):
        counts = {k: v for k, v in summary["counts"].items() if k not in ("undecided", "missing")}
        path = tmp_path / key / "recovery.json"
        path.parent.mkdir()
        path.write_text(json.dumps({**summary, "counts": {**counts, key: 3}}))
        assert "3 undecided (solver trouble" in recovery_section(path, tmp_path / "rep" / "R.md")


def test_reproduce_runs_a_study_file_then_renders_it(tmp_path, monkeypatch):
    """--recovery / --sensitivity STUDY.yaml: the study runs through slipocp.study.run.run (here a stand-in that
    makes the folder; a real run resumes, skipping finished tasks) into <study root>/<name>, then renders."""
    import argparse

    from slipocp.jobs import reproduce
    from slipocp.study import run as study

    calls = []

    def fake_run(study_file, workers=None, out=None, progress=True, log=None, **kw):
        calls.append((Path(study_file).name, workers, Path(out)))
        _fake_recover_study(Path(out))
        return {"out": Path(out), "info": {"statuses": {"recovered": 2}}}

    monkeypatch.setattr(study, "run", fake_run)
    yaml = tmp_path / "rec.yaml"
    yaml.write_text(f"name: rec\nsubjects: [{Path(__file__).parents[1] / 'subjects' / 'subject1.yaml'}]\n")
    seen = {}
    monkeypatch.setattr(reproduce, "rebuild", lambda runs, report, sections, iters: seen.update(s=sections) or report)
    args = argparse.Namespace(only=None, swarm_iterations=200, mu_floor=None, paper_budget=False,
                              report=tmp_path / "rep" / "REPRODUCTION.md", results=None, sensitivity=[],
                              recovery=yaml, study_root=tmp_path / "studies", study_workers=1,
                              from_runs=tmp_path / "runs.json", no_compare=True)
    assert reproduce.main(args) == 0
    assert calls == [("rec.yaml", 1, tmp_path / "studies" / "rec")]
    assert "| 0.12 | 1234 | not run |" in seen["s"][0]
