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
             f"Critical mu ({critical_rule_text(summary)}): **{c}**. {critical_side_text(summary)}", "",
             f"Peak RCOF simulated {_n(summary.get('peak_rcof_simulated'), '{:.3f}')}, experimental "
             f"{_n(summary.get('peak_rcof_experimental'), '{:.3f}')} (braking phase "
             f"{_n(summary.get('peak_rcof_experimental_braking'), '{:.3f}')}; both from the smoothed GRF"
             + (f", raw plate samples {_n(summary.get('peak_rcof_experimental_raw'), '{:.3f}')} / "
                f"{_n(summary.get('peak_rcof_experimental_braking_raw'), '{:.3f}')}"
                if summary.get("peak_rcof_experimental_raw") is not None else "") + ").", "",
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


def critical_rule_text(summary: dict) -> str:
    """The rule the sweep's critical mu was found by (sweeps before issue 28: the knee alone)."""
    crit = summary["criterion"]
    if crit.get("critical_rule"):
        return crit["critical_rule"]
    return f"largest mu whose leading-knee RMSE exceeds {crit['critical_knee_rmse_deg']:g} deg (knee criterion alone)"


def critical_side_text(summary: dict) -> str:
    """The two other numbers beside the critical mu: the knee criterion alone (and how far the heel
    slid there) and the slip-onset mu (heel slide > the onset threshold, whatever the knee)."""
    parts = []
    knee, crit = summary.get("critical_mu_knee_only"), summary["critical_mu"]
    if "critical_mu_knee_only" in summary and knee != crit:
        slid = summary.get("heel_slip_at_knee_only_m")
        parts.append(f"By the knee RMSE alone it would be {_n(knee)}"
                     + (f" (heel slide {slid * 100:.2f} cm there: not a slip)" if slid is not None else "") + ".")
    if "slip_onset_mu" in summary:
        parts.append(f"Slip-onset mu (heel slides > {summary.get('slip_onset_threshold_m', 0.01) * 100:g} cm): "
                     f"{_n(summary['slip_onset_mu'])}.")
    return " ".join(parts)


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
    m_ip, m_sw = ((ip.get("errors_smoothed_targets") or ip["errors"])["summary"],
                  (sw.get("errors_smoothed_targets") or sw["errors"])["summary"])
    lines = [
        f"# Deterministic vs stochastic - {summary['subject']}", "",
        "Both final moment sets re-evaluated with the same forward simulation (CVODES, exact contact) and the same "
        "eq. 3 on the 20 data samples (the smoothed targets); neither is judged by its own surrogate. Errors: against "
        "the raw files, against the smoothed targets in parentheses.", "",
        f"Swarm budget: {summary['swarm_budget_iterations']} iterations (paper: 5000).", "",
        "| | IPOPT (collocation) | PSO + Nelder-Mead (paper) |", "|---|---|---|",
        row("eq. 3 cost (forward simulation)", "eq3_cost_forward", "{:.4g}"),
        row("wall time (s)", "wall_time_s", "{:.1f}"),
        row("iterations", "iterations", "{:d}"),
        row("objective evaluations", "objective_evaluations", "{:d}"),
        row("moment smoothness, mean squared 2nd difference ((N m/s^2)^2)", "moment_smoothness_mean_sq_second_diff",
            "{:.3g}"),
        f"| rotation RMSE, worst channel (deg): raw files (smoothed targets) | {s_ip['rotation_rmse_deg_max']:.2f} "
        f"({m_ip['rotation_rmse_deg_max']:.2f}) | {s_sw['rotation_rmse_deg_max']:.2f} ({m_sw['rotation_rmse_deg_max']:.2f}) |",
        f"| shear / normal RMSE, worst (N): raw files (smoothed targets) | {s_ip['shear_rmse_N_max']:.1f} / "
        f"{s_ip['normal_rmse_N_max']:.1f} ({m_ip['shear_rmse_N_max']:.1f} / {m_ip['normal_rmse_N_max']:.1f}) | "
        f"{s_sw['shear_rmse_N_max']:.1f} / {s_sw['normal_rmse_N_max']:.1f} ({m_sw['shear_rmse_N_max']:.1f} / "
        f"{m_sw['normal_rmse_N_max']:.1f}) |",
        f"| max errors rotation / shear / normal: raw files (smoothed targets) | {s_ip['rotation_max_abs_deg']:.1f} deg / "
        f"{s_ip['shear_max_abs_N']:.0f} N / {s_ip['normal_max_abs_N']:.0f} N ({m_ip['rotation_max_abs_deg']:.1f} / "
        f"{m_ip['shear_max_abs_N']:.0f} / {m_ip['normal_max_abs_N']:.0f}) | {s_sw['rotation_max_abs_deg']:.1f} deg / "
        f"{s_sw['shear_max_abs_N']:.0f} N / {s_sw['normal_max_abs_N']:.0f} N ({m_sw['rotation_max_abs_deg']:.1f} / "
        f"{m_sw['shear_max_abs_N']:.0f} / {m_sw['normal_max_abs_N']:.0f}) |",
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
    """The short table printed after a solve: every error against the raw input files (their own
    samples in the window) with, beside it, the error against the smoothed targets the solver tracked."""
    raw, smooth = summary["errors"], summary.get("errors_smoothed_targets")
    files = raw.get("files") or {}
    lines = [f"errors against the raw files ({files.get('ik_samples', '?')} IK, {files.get('grf_samples', '?')} GRF "
             f"samples in the window)" + (" | against the smoothed targets" if smooth else ""),
             f"{'channel':18s} {'RMSE':>11s} {'max |err|':>11s} {'at ms':>5s}" + (f" | {'RMSE':>11s} {'max |err|':>11s}"
                                                                                  if smooth else "")]
    for name, e in raw["channels"].items():
        unit = "N" if name.startswith(("shear", "normal")) else "deg"
        at = e.get("max_abs_time_s")
        line = (f"{name:18s} {e['rmse']:7.2f} {unit:3s} {e['max_abs']:7.2f} {unit:3s} "
                f"{'-' if at is None else f'{at * 1e3:.0f}':>5s}")
        if smooth:
            m = smooth["channels"][name]
            line += f" | {m['rmse']:7.2f} {unit:3s} {m['max_abs']:7.2f} {unit:3s}"
        lines.append(line)
    pr = summary["peak_rcof"]
    dc = summary["dynamic_consistency"]
    raw_peak = pr.get("experimental_raw")
    lines.append(f"peak RCOF (leading): experiment {_n(raw_peak, '{:.3f}')} (raw samples) / {pr['experimental']:.3f} "
                 f"(smoothed), simulation {pr['simulated']:.3f}")
    if pr.get("experimental_braking") is not None:
        lines.append(f"braking-phase peak RCOF ({pr['braking_rule']}): experiment "
                     f"{_n(pr.get('experimental_braking_raw'), '{:.3f}')} (raw) / {pr['experimental_braking']:.3f} "
                     f"(smoothed) at {pr['experimental_braking_time_s'] * 1e3:.0f} ms")
    if dc.get("max_rms_deg") is not None:
        lines.append(f"forward simulation vs collocation: worst {dc['worst']}")
    lines.extend(cop_lines(summary))
    mid = summary.get("moments_vs_id")
    if mid:
        lines.append("moments vs ID, RMSE (N m): " + ", ".join(f"{r} {j['rmse_Nm']:.1f}" for r, j in mid["joints"].items()))
    acc = raw["paper_acceptance"]["all"]
    acc_s = smooth["paper_acceptance"]["all"] if smooth else None
    warnings = summary.get("warnings") or []
    lines.append(f"paper acceptance (max errors < {accept_max_text()}): {'yes' if acc else 'no'} against the raw files"
                 + (f", {'yes' if acc_s else 'no'} against the smoothed targets" if smooth else "")
                 + (f" - but {len(warnings)} warning{'s' if len(warnings) > 1 else ''} about the trial:" if warnings else ""))
    lines.extend(f"  warning: {w}" for w in warnings)
    return "\n".join(lines)


def cop_lines(summary: dict) -> list[str]:
    """The leading foot's CoP error line (raw plate samples, smoothed beside); nothing when the file
    has no CoP for it (the trial's warnings say so, once)."""
    ce, cs = summary.get("cop_error") or {}, summary.get("cop_error_smoothed_targets") or {}
    lead = summary.get("leading_leg")
    e, m = ce.get(lead) or {}, cs.get(lead) or {}
    if e.get("rmse_m") is None:
        return []
    line = (f"leading-foot CoP error (normal > {ce['threshold_N']:.0f} N), raw plate samples: RMS {e['rmse_m'] * 100:.1f} cm, "
            f"max {e['max_abs_m'] * 100:.1f} cm, mean {e['mean_m'] * 100:+.1f} cm (+ = model anterior)")
    if m.get("rmse_m") is not None:
        line += f"; smoothed: RMS {m['rmse_m'] * 100:.1f} cm, max {m['max_abs_m'] * 100:.1f} cm"
    return [line]


def status_line(summary: dict, folder) -> str:
    """One line that says whether the run is good, and if not, why."""
    st = summary["status"]
    head = f"{st}: {summary['iterations']} IPOPT iterations, {summary['wall_time_s']:.1f} s"
    if summary.get("rescue", {}).get("needed"):
        head += f" (swarm rescue: {summary['rescue'].get('status_before')} -> {summary['rescue'].get('status_after')})"
    gap = summary.get("gap_closing") or {}
    if gap.get("needed"):
        tried = ", ".join(f"{a['step']} -> {a['status']}" for a in gap.get("attempts", []))
        head += f" (closing the gap: {tried or 'nothing tried'})"
    if st == "inconsistent":
        head += f"; NOT A GOOD RUN: IPOPT converged but the forward simulation differs: {summary['dynamic_consistency']['worst']}"
        if gap.get("advice"):
            head += f"; {gap['advice']}"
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
        lines.append(f"critical mu {_n(crit, '{:.3f}')} ({critical_rule_text(summary)})")
        lines.append(f"  knee criterion alone {_n(summary.get('critical_mu_knee_only'), '{:.3f}')}"
                     + (f" (heel slide there {summary['heel_slip_at_knee_only_m'] * 100:.2f} cm)"
                        if summary.get("heel_slip_at_knee_only_m") is not None else "")
                     + f"; slip-onset mu {_n(summary.get('slip_onset_mu'), '{:.3f}')}")
        pr_raw = summary.get("peak_rcof_experimental_raw")
        lines.append(f"peak RCOF simulated {_n(pr_s, '{:.3f}')}, experimental {_n(pr_e, '{:.3f}')} (smoothed)"
                     + (f" / {pr_raw:.3f} (raw plate samples)" if pr_raw is not None else ""))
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
            f"{summary['critical_mu']} (knee alone {summary.get('critical_mu_knee_only')}, slip onset "
            f"{summary.get('slip_onset_mu')}); peak RCOF sim {_n(summary.get('peak_rcof_simulated'), '{:.3f}')} exp "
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
        if leg == lead and info.get("t0_is") == "first sample":
            hc = f"{hc}; loaded at the first sample {w['t0_file_s']:.3f} (t = 0)"
        to = ", ".join(f"{t:.3f}" for t in info["toe_offs_s"][leg]) or "none"
        lines.append(f"  {side[leg]:5s} heel contacts [s]: {hc:28s} toe-offs [s]: {to}")
    t0_is = info.get("t0_is", "heel contact")
    what = {"heel contact": f"{side[lead]} heel contact",
            "first sample": f"the first sample: the {side[lead]} foot is already loaded there, its heel contact at most "
                            "one sample earlier",
            "given": f"trial.heel_contact_s, at a rise of the {side[lead]} foot's force"}[t0_is]
    lines.append(f"  window: t = 0 at {w['t0_file_s']:.4f} s ({what}), {w['window_s'] * 1000:.0f} ms "
                 f"simulated, data truncated at {w['truncate_s'] * 1000:.0f} ms, {w['samples']} samples at "
                 f"{w['resample_hz']:g} Hz")
    lines.append(f"  belt speed: {info['belt_speed_m_s']:.3f} m/s" + ("  (overground)" if info["belt_speed_m_s"] == 0 else ""))
    raw = info.get("peak_rcof_experimental_raw")
    lines.append(f"  peak experimental RCOF (smoothed GRF): {side[lead]} (leading) {pr['leading']:.3f} at "
                 f"{pr['leading_time_s'] * 1000:.0f} ms; trailing {pr['trailing']:.3f} at {pr['trailing_time_s'] * 1000:.0f} ms"
                 + (f"; raw plate samples: leading {raw['leading']:.3f} at {raw['leading_time_s'] * 1000:.0f} ms, "
                    f"trailing {raw['trailing']:.3f} at {raw['trailing_time_s'] * 1000:.0f} ms" if raw else ""))
    el, gr = info["elements_per_foot"], info["planar_element_groups_per_foot"]
    lines.append(f"  contact elements per foot: left {el['l']}, right {el['r']} (planar groups: {gr['l']}, {gr['r']})")
    imp = info["vertical_impulse"]
    lines.append(f"  model: {info['model_source']}")
    red = info.get("model_reduction") or {}
    flipped = [f"{ours} = -{c['coordinate']}" for ours, c in red.get("coordinates", {}).items() if c["sign"] < 0]
    if flipped:
        lines.append(f"    signs from the model's joint axes: {', '.join(flipped)}")
    if red.get("dropped"):
        def rng(d):  # the IK range where it is not 0 throughout
            lo, hi = d.get("ik_range_deg") or d.get("ik_range_m") or (0.0, 0.0)
            if max(abs(lo), abs(hi)) < 0.05 if "ik_range_deg" in d else max(abs(lo), abs(hi)) < 5e-4:
                return ""
            return f" {lo:+.1f}..{hi:+.1f} deg" if "ik_range_deg" in d else f" {lo:+.3f}..{hi:+.3f} m"
        by_why: dict = {}
        for name, d in red["dropped"].items():
            by_why.setdefault(d["why"] if not d["why"].startswith("moves ") else "lumped at the default pose", []).append(
                f"{name}{rng(d)}")
        lines.append(f"    dropped by the planar model ({len(red['dropped'])}; IK range in the window where not 0):")
        lines.extend(f"      {why}: {', '.join(names)}" for why, names in by_why.items())
    lines.extend(f"    {note}" for note in red.get("notes", []))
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
    cmap = found["coordinate_map"]
    lines = [f"wrote {out}: {SIDE_NAME[found['leading_leg']]} heel contact at {found['heel_contact_s']:.4f} s, "
             f"belt {found['belt_speed_m_s']:.3f} m/s, {found['mass_kg']:.2f} kg, GRF columns {found['grf_columns']}"
             + (f", {len(cmap)} coordinates mapped to the model's columns" if cmap else "")]
    if found.get("leg_note"):
        lines.append(f"  leading leg: {found['leg_note']}")
    if found.get("flipped"):
        lines.append(f"  sign -1 from the model's joint axes: {', '.join(found['flipped'])}")
    if found.get("dropped"):
        names = list(found["dropped"])
        more = f" and {len(names) - 6} more" if len(names) > 6 else ""
        lines.append(f"  the planar model drops {len(names)} of the model's coordinates ({', '.join(names[:6])}{more}): "
                     "listed in the file, their IK ranges in `slipocp inspect`")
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
