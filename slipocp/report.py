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
    forced = summary.get("forced_on_dry_status")
    warn = ([f"**FORCED: the dry run's status is '{forced}', not 'converged' - these trials replay moments whose "
             f"forward simulation does not reproduce the tracked motion.**", ""] if forced else [])
    lines = [f"# Table 1 - {subject}", ""] + warn + [
             f"Leading ({'left' if summary['leading_leg'] == 'l' else 'right'}) hip and knee angles of the passive slip "
             f"trials vs the dry replay, 0-190 ms, pooled over the trials of each group (paper Table 1).", "",
             f"Critical mu (largest mu whose leading-knee RMSE exceeds "
             f"{summary['criterion']['critical_knee_rmse_deg']:g} deg): **{c}**; peak RCOF simulated "
             f"{_n(summary.get('peak_rcof_simulated'), '{:.3f}')}, experimental "
             f"{_n(summary.get('peak_rcof_experimental'), '{:.3f}')} (braking phase "
             f"{_n(summary.get('peak_rcof_experimental_braking'), '{:.3f}')}).", "",
             f"| | mu > {c}: RMSE (deg) | mu <= {c}: RMSE (deg) | mu <= {c}: max abs diff (deg) |",
             "|---|---|---|---|"]
    for label, a, b, m in table1_rows(summary):
        lines.append(f"| {label} | {_n(a)} | {_n(b)} | {_n(m)} |")
    tab = summary["table1"]
    lines += ["", f"Trials: {tab['n_above']} above, {tab['n_below']} at or below the critical mu."]
    real = summary.get("realism") or {}
    if real:
        lifted = real["lifted_trials_mu"]
        lines += ["", "Slip realism (all trials): leading knee max extension "
                  f"{real['knee_max_extension_deg']:+.1f} deg (knee_angle, + = hyperextension; mu = "
                  f"{real['knee_max_extension_mu']:.2f}); min total vertical GRF {real['min_total_vertical_grf_N']:.0f} N "
                  f"= {real['min_total_vertical_grf_bw']:.2f} BW (mu = {real['min_total_vertical_grf_mu']:.2f}); "
                  + (f"**leading foot lifted** (normal < {real['lift_threshold_N']:g} N after contact, heel travel is "
                     f"lift, not slip) at mu = {', '.join(f'{m:.2f}' for m in lifted)}." if lifted else
                     f"leading foot never lifted (normal stayed >= {real['lift_threshold_N']:g} N after contact).")]
    return "\n".join(lines) + "\n"


def table1_csv(summary: dict) -> str:
    crit = summary["critical_mu"]
    out = ["joint,critical_mu,rmse_above_deg,rmse_below_deg,max_abs_below_deg"]
    for label, a, b, m in table1_rows(summary):
        out.append(",".join([label.lower(), _n(crit, "{:.4f}"), _n(a, "{:.4f}"), _n(b, "{:.4f}"), _n(m, "{:.4f}")]))
    return "\n".join(out) + "\n"


def compare_markdown(summary: dict) -> str:
    """The deterministic-vs-stochastic report of `slipocp compare`."""
    ip, sw = summary["ipopt"], summary["swarm"]

    def row(label, key, fmt="{:.3g}", src=None):
        a = (src or (lambda d: d[key]))(ip)
        b = (src or (lambda d: d[key]))(sw)
        return f"| {label} | {_n(a, fmt)} | {_n(b, fmt)} |"

    s_ip, s_sw = ip["errors"]["summary"], sw["errors"]["summary"]
    lines = [
        f"# Deterministic vs stochastic - {summary['subject']}", "",
        "Both final moment sets re-evaluated with the same forward simulation (CVODES, exact contact) and the same "
        "eq. 3 on the 20 data samples; neither is judged by its own surrogate.", "",
        f"Swarm budget: {summary['swarm_budget_iterations']} iterations (paper: 5000).", "",
        "| | IPOPT (collocation) | PSO + Nelder-Mead (paper) |", "|---|---|---|",
        row("eq. 3 cost (forward simulation)", "eq3_cost_forward", "{:.4g}"),
        row("wall time (s)", "wall_time_s", "{:.1f}"),
        row("iterations", "iterations", "{:d}"),
        row("objective evaluations", "objective_evaluations", "{:d}"),
        row("moment smoothness, mean squared 2nd difference ((N m/s^2)^2)", "moment_smoothness_mean_sq_second_diff",
            "{:.3g}"),
        f"| rotation RMSE, worst channel (deg) | {s_ip['rotation_rmse_deg_max']:.2f} | {s_sw['rotation_rmse_deg_max']:.2f} |",
        f"| shear / normal RMSE, worst (N) | {s_ip['shear_rmse_N_max']:.1f} / {s_ip['normal_rmse_N_max']:.1f} | "
        f"{s_sw['shear_rmse_N_max']:.1f} / {s_sw['normal_rmse_N_max']:.1f} |",
        f"| max errors rotation / shear / normal | {s_ip['rotation_max_abs_deg']:.1f} deg / {s_ip['shear_max_abs_N']:.0f} N"
        f" / {s_ip['normal_max_abs_N']:.0f} N | {s_sw['rotation_max_abs_deg']:.1f} deg / {s_sw['shear_max_abs_N']:.0f} N"
        f" / {s_sw['normal_max_abs_N']:.0f} N |",
        row("critical mu", "critical_mu", "{:.2f}"),
        "",
        f"Lower cost: **{summary['lower_cost']}** (swarm / IPOPT cost ratio "
        f"{_n(summary.get('cost_ratio_swarm_over_ipopt'), '{:.3g}')}); swarm / IPOPT moment roughness ratio "
        f"{_n(summary.get('smoothness_ratio_swarm_over_ipopt'), '{:.3g}')}.",
    ]
    ws = summary.get("warm_start")
    if ws:
        lines += ["", f"Swarm warm start: IPOPT from the swarm's best after {ws['after_swarm_iterations']} iterations "
                      f"took {ws['ipopt_iterations']} iterations / {ws['ipopt_wall_time_s']:.1f} s against "
                      f"{ws['data_start_iterations']} / {ws['data_start_wall_time_s']:.1f} s from the data "
                      f"(iteration ratio {ws['iteration_ratio']:.2f}; final objective {ws['objective']:.4g} vs "
                      f"{ws['data_start_objective']:.4g})."]
    lines += ["", "Figures: `figures/cost_vs_time.png` (both on one log plot), `figures/fig7_moments.png`."]
    return "\n".join(lines) + "\n"
