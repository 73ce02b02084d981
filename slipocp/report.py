"""Markdown and CSV tables (paper Table 1 and the reproduction report).  Reads summaries; never solves."""
from __future__ import annotations

from typing import Optional

PAPER_TABLE1 = {
    # subject: (critical mu, hip/knee RMSE above, hip/knee RMSE below, hip/knee max abs diff below) [deg]
    "subject1": (0.18, (0.92, 2.8), (0.5, 7.4), (1.5, 24.0)),
    "subject2": (0.21, (0.5, 3.1), (2.1, 7.3), (7.4, 23.0)),
}


def _n(x: Optional[float], fmt: str = "{:.2f}") -> str:
    return "n/a" if x is None else fmt.format(x)


def table1_rows(summary: dict) -> list[tuple]:
    tab = summary["table1"]
    leg = summary["leading_leg"]
    rows = []
    for joint, label in ((f"hip_flexion_{leg}", "Hip"), (f"knee_angle_{leg}", "Knee")):
        a, b = tab["above"][joint], tab["below"][joint]
        rows.append((label, a["rmse_deg"], b["rmse_deg"], b["max_abs_deg"]))
    return rows


def table1_markdown(summary: dict, subject: str) -> str:
    crit = summary["critical_mu"]
    c = _n(crit)
    lines = [f"# Table 1 - {subject}", "",
             f"Leading ({'left' if summary['leading_leg'] == 'l' else 'right'}) hip and knee angles of the passive slip "
             f"trials vs the dry replay, 0-190 ms, pooled over the trials of each group (paper Table 1).", "",
             f"Critical mu (largest mu whose leading-knee RMSE exceeds "
             f"{summary['criterion']['critical_knee_rmse_deg']:g} deg): **{c}**; peak RCOF simulated "
             f"{_n(summary.get('peak_rcof_simulated'), '{:.3f}')}, experimental "
             f"{_n(summary.get('peak_rcof_experimental'), '{:.3f}')}.", "",
             f"| | mu > {c}: RMSE (deg) | mu <= {c}: RMSE (deg) | mu <= {c}: max abs diff (deg) |",
             "|---|---|---|---|"]
    for label, a, b, m in table1_rows(summary):
        lines.append(f"| {label} | {_n(a)} | {_n(b)} | {_n(m)} |")
    tab = summary["table1"]
    lines += ["", f"Trials: {tab['n_above']} above, {tab['n_below']} at or below the critical mu."]
    return "\n".join(lines) + "\n"


def table1_csv(summary: dict) -> str:
    crit = summary["critical_mu"]
    out = ["joint,critical_mu,rmse_above_deg,rmse_below_deg,max_abs_below_deg"]
    for label, a, b, m in table1_rows(summary):
        out.append(",".join([label.lower(), _n(crit, "{:.4f}"), _n(a, "{:.4f}"), _n(b, "{:.4f}"), _n(m, "{:.4f}")]))
    return "\n".join(out) + "\n"
