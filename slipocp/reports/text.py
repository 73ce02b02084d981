"""The report layer: every text a job prints or writes as markdown/CSV - Table 1, the comparison,
the tables after a solve, a sweep, inspect, fit-shoe, model, init, runs.  Reads summaries
(plain dicts); never solves, never writes files.  (The reproduction report is
:mod:`slipocp.reports.reproduction`.)"""
from __future__ import annotations

import sys
from typing import Callable, Optional

from slipocp.conventions import FEET, SIDE_NAME, accept_max_text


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
        f"Lower cost: **{summary['lower_cost'] or 'undecided (a forward simulation failed, its cost is not finite)'}**"
        f" (swarm / IPOPT cost ratio "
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


def stderr_log(quiet: bool = False) -> Callable[[str], None]:
    if quiet:
        return lambda msg: None
    return lambda msg: print(msg, file=sys.stderr, flush=True)


# ------------------------------------------------------------------------------------ dry run
def error_table(summary: dict) -> str:
    """The short table printed after a solve."""
    ch = summary["errors"]["channels"]
    lines = [f"{'channel':20s} {'RMSE':>9s} {'max |err|':>10s}"]
    for name, e in ch.items():
        unit = "N" if name.startswith(("shear", "normal")) else "deg"
        lines.append(f"{name:20s} {e['rmse']:8.2f}{unit:>1s} {e['max_abs']:9.2f}{unit}")
    pr = summary["peak_rcof"]
    dc = summary["dynamic_consistency"]
    lines.append(f"peak RCOF (leading): experiment {pr['experimental']:.3f}, simulation {pr['simulated']:.3f}")
    if pr.get("experimental_braking") is not None:
        lines.append(f"braking-phase peak RCOF ({pr['braking_rule']}): experiment {pr['experimental_braking']:.3f} "
                     f"at {pr['experimental_braking_time_s'] * 1e3:.0f} ms")
    if dc.get("max_rms_deg") is not None:
        lines.append(f"forward simulation vs collocation: worst {dc['worst']}")
    ce = summary.get("cop_error") or {}
    lead = ce.get(summary.get("leading_leg"), {})
    if lead.get("rmse_m") is not None:
        lines.append(f"leading-foot CoP error (normal > {ce['threshold_N']:.0f} N): RMS {lead['rmse_m'] * 100:.1f} cm, "
                     f"max {lead['max_abs_m'] * 100:.1f} cm, mean {lead['mean_m'] * 100:+.1f} cm (+ = model anterior)")
    mid = summary.get("moments_vs_id")
    if mid:
        lines.append("moments vs ID, RMSE (N m): " + ", ".join(f"{r} {j['rmse_Nm']:.1f}" for r, j in mid["joints"].items()))
    acc = summary["errors"]["paper_acceptance"]["all"]
    warnings = summary.get("warnings") or []
    lines.append(f"paper acceptance (max errors < {accept_max_text()}): {'yes' if acc else 'no'}"
                 + (f" - but {len(warnings)} warning{'s' if len(warnings) > 1 else ''} about the trial:" if warnings else ""))
    lines.extend(f"  warning: {w}" for w in warnings)
    return "\n".join(lines)


def status_line(summary: dict, folder) -> str:
    """One line that says whether the run is good, and if not, why."""
    st = summary["status"]
    head = f"{st}: {summary['iterations']} IPOPT iterations, {summary['wall_time_s']:.1f} s"
    if summary.get("rescue", {}).get("needed"):
        head += f" (swarm rescue: {summary['rescue'].get('status_before')} -> {summary['rescue'].get('status_after')})"
    if st == "inconsistent":
        head += f"; NOT A GOOD RUN: IPOPT converged but the forward simulation differs: {summary['dynamic_consistency']['worst']}"
    elif st == "failed":
        head += f"; NOT A GOOD RUN: IPOPT {summary['solver_status']}"
    return f"{head} -> {folder}"


# ------------------------------------------------------------------------------------ sweep
def sweep_text(summary: dict) -> str:
    """What `slipocp sweep` prints: timing, critical mu vs peak RCOF, Table 1 (or the one trial)."""
    crit = summary["critical_mu"]
    t = summary["timing"]
    lines = [f"{summary['mu']['n_trials']} trials, {t['trials_s']:.1f} s ({t['per_trial_s'] * 1000:.0f} ms per trial, "
             f"{t['threads']} threads)"]
    if summary["mu"]["single"] is None:
        pr_s, pr_e = summary.get("peak_rcof_simulated"), summary.get("peak_rcof_experimental")
        lines.append(f"critical mu {_n(crit, '{:.3f}')}   peak RCOF simulated {_n(pr_s, '{:.3f}')}, "
                     f"experimental {_n(pr_e, '{:.3f}')}")
        rho = summary.get("spearman_mu_vs_knee_rmse")
        if rho is not None:
            lines.append(f"Spearman rho (mu vs knee RMSE): {rho:.3f}")
        kf = summary["knee_diverges_before_hip"]
        if kf["trials"]:
            lines.append(f"knee diverges before hip in {kf['knee_first']} of {kf['trials']} trials below the critical mu")
        lines.append(table1_markdown(summary, summary["subject"]))
    else:
        r = summary["trials"][0]
        if r.get("success"):
            lines.append(f"mu {r['mu']:.2f}: knee RMSE {r['knee_rmse_deg']:.2f} deg (max {r['knee_max_abs_deg']:.2f}), "
                         f"hip RMSE {r['hip_rmse_deg']:.2f} deg, heel slip {r['heel_slip_max_m'] * 100:.1f} cm")
    return "\n".join(lines)


def sweep_log_line(summary: dict) -> str:
    """The sweep's one-line log (stderr)."""
    return (f"sweep: {summary['mu']['n_trials']} trials in {summary['timing']['trials_s']:.1f} s; critical mu "
            f"{summary['critical_mu']}; peak RCOF sim {_n(summary.get('peak_rcof_simulated'), '{:.3f}')} exp "
            f"{_n(summary.get('peak_rcof_experimental'), '{:.3f}')} "
            f"(braking {_n(summary.get('peak_rcof_experimental_braking'), '{:.3f}')})")


# ------------------------------------------------------------------------------------ inspect, fit-shoe
def inspect_text(info: dict) -> str:
    """What `slipocp inspect` prints (the dict of :func:`slipocp.jobs.inspect.inspect`)."""
    side = SIDE_NAME
    lead, w, pr = info["leading_leg"], info["window"], info["peak_rcof_experimental"]
    lines = [f"{info['subject']}: {info['ik_file']}"]
    for leg in FEET:
        hc = ", ".join(f"{t:.3f}" for t in info["heel_contacts_s"][leg]) or "none"
        to = ", ".join(f"{t:.3f}" for t in info["toe_offs_s"][leg]) or "none"
        lines.append(f"  {side[leg]:5s} heel contacts [s]: {hc:28s} toe-offs [s]: {to}")
    lines.append(f"  window: t = 0 at {w['t0_file_s']:.4f} s ({side[lead]} heel contact), {w['window_s'] * 1000:.0f} ms "
                 f"simulated, data truncated at {w['truncate_s'] * 1000:.0f} ms, {w['samples']} samples at "
                 f"{w['resample_hz']:g} Hz")
    lines.append(f"  belt speed: {info['belt_speed_m_s']:.3f} m/s" + ("  (overground)" if info["belt_speed_m_s"] == 0 else ""))
    lines.append(f"  peak experimental RCOF: {side[lead]} (leading) {pr['leading']:.3f} at {pr['leading_time_s'] * 1000:.0f} ms;"
                 f" trailing {pr['trailing']:.3f} at {pr['trailing_time_s'] * 1000:.0f} ms")
    el, gr = info["elements_per_foot"], info["planar_element_groups_per_foot"]
    lines.append(f"  contact elements per foot: left {el['l']}, right {el['r']} (planar groups: {gr['l']}, {gr['r']})")
    imp = info["vertical_impulse"]
    lines.append(f"  model: {info['model_source']}")
    lines.append(f"  body weight {info['body_weight_N']:.1f} N ({info['mass_kg']:.2f} kg), mean vertical GRF in window "
                 f"{info['mean_vertical_grf_N']:.1f} N = {imp['ratio_to_bw']:.2f} BW (loading response: the impulse above BW, "
                 f"{imp['impulse_above_bw_Ns']:+.1f} N s, changes the COM's vertical velocity by "
                 f"{imp['com_dvy_from_grf_m_s']:+.2f} m/s; the pelvis's changes by {imp['pelvis_dvy_from_ik_m_s']:+.2f} m/s in the IK)")
    fit = info["initial_state_fit"]
    lines.append("  initial-state fit: " + ", ".join(f"{k} {v:+.4f}" for k, v in fit["offsets"].items()))
    lines.append("    GRF at t=0 sim/exp [N]: " + ", ".join(
        f"{k} {fit['grf_sim_N'][k]:.1f}/{fit['grf_exp_N'][k]:.1f}" for k in fit["grf_sim_N"]))
    if info["note"]:
        lines.append(f"  note: {info['note']}")
    lines.extend(f"  warning: {x}" for x in info["warnings"])
    return "\n".join(lines)


def fit_shoe_text(res: dict) -> str:
    """What `slipocp fit-shoe` prints: the error curve and the value to put in the subject file."""
    cur, best = res["current"], res["best"]
    lines = [f"CoP error in the data pose ({', '.join(res['feet'])} foot, normal > {res['threshold_N']:.0f} N), "
             f"RMS / mean (+ = model anterior) [cm]:"]
    for row in res["curve"]:
        mark = " <- best" if row is best else (" <- current" if row is cur else "")
        feet = "  ".join(f"{s}: {row[s]['rmse_m'] * 100:5.2f} / {row[s]['mean_m'] * 100:+5.2f}"
                         for s in FEET if row.get(s))
        lines.append(f"  heel shift {row['heel_shift_m']:+.4f} m (sole {row['length_m']:.4f} m)   {feet}{mark}")
    side = res["feet"][0]
    lines.append(f"best: shoe.heel_shift_m: {{{side}: {res['best_heel_shift_m']:.4f}}}  (sole {res['best_length_m']:.4f} m; "
                 f"now {res['current_heel_shift_m'] or 'none'})"
                 + ("  WARNING: at the edge of the grid" if res["at_grid_edge"] else ""))
    return "\n".join(lines)


# ------------------------------------------------------------------------------------ model, init
def model_text(summary: dict) -> str:
    """What `slipocp model` prints (the dict of :func:`slipocp.jobs.model.model_summary`)."""
    lines = [f"{summary['subject']}: {summary['source']}",
             f"  {summary['nq']} DOF: {' '.join(summary['coordinates'])}",
             f"  total mass {summary['total_mass_kg']:.2f} kg"]
    for name, s in summary["segments"].items():
        lines.append(f"  {name:8s} {s['mass_kg']:7.3f} kg  COM ({s['com_m'][0]:+.4f}, {s['com_m'][1]:+.4f}) m")
    for name, val in summary["lengths_m"].items():
        lines.append(f"  {name:22s} {val:.4f} m")
    if summary.get("urdf"):
        lines.append(f"  URDF written to {summary['urdf']}")
    if summary.get("osim"):
        lines.append(f"  OpenSim model written to {summary['osim']}")
    return "\n".join(lines)


def init_text(out, found: dict) -> str:
    """What `slipocp init` prints after writing a subject file."""
    lines = [f"wrote {out}: {SIDE_NAME[found['leading_leg']]} heel contact at {found['heel_contact_s']:.4f} s, "
             f"belt {found['belt_speed_m_s']:.3f} m/s, {found['mass_kg']:.2f} kg, GRF columns {found['grf_columns']}"
             + (f", coordinate map {found['coordinate_map']}" if found["coordinate_map"] else "")]
    lines.extend(f"  note: {note}" for note in found["notes"])
    lines.append(f"next: slipocp inspect {out}")
    return "\n".join(lines)


def runs_text(rows: list, removed: list) -> str:
    """What `slipocp runs` prints: one line a run folder, then what was removed."""
    lines = [] if rows else ["no runs"]
    for r in rows:
        state = r["state"] + (f" (pid {r['pid']})" if r.get("pid") and r["state"] != "final" else "")
        if r["state"] == "link":
            state = f"symbolic link to {r.get('target')} (not followed, never removed)"
        lines.append(f"{r['subject']:20s} {r['name']:44s} {r['kind'] or '-':14s} {r['status'] or '-':22s} {state}")
    lines.extend(f"removed stale {path}" for path in removed)
    return "\n".join(lines)


def animate_text(info: dict) -> str:
    """What `slipocp animate` prints: frames, size, the motions drawn and the output file."""
    n = info["frames"]
    return (f"{n} frame{'s' if n > 1 else ''} {info['size'][0]} x {info['size'][1]}: "
            f"{'; '.join(info['motions'])} -> {info['out']}")


def study_text(res: dict) -> str:
    """What `slipocp study` prints: task counts by status, what ran and where the table is."""
    info = res["info"]
    lines = [f"{info['tasks']} tasks: " + ", ".join(f"{n} {s}" for s, n in info["statuses"].items())
             + f"; ran {info['ran']} in {info['wall_s']:.1f} s (task time {info['task_wall_s_sum']:.1f} s)"]
    lines += [f"-> {p}" for p in res["paths"]]
    return "\n".join(lines)
