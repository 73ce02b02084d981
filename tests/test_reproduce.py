"""A reduced reproduction: one subject, a short sweep, a tiny swarm; the report's numbers must
be the runs' own (read back from their summary files), not typed in."""
from __future__ import annotations

import json
import re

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
    assert float(ours) == pytest.approx(summary["errors"]["channels"]["knee_angle_l"]["rmse"], abs=0.005)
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
