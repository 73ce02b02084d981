"""results/REPRODUCTION.md from the runs of `slipocp reproduce`: every number read back from the
runs' summary.json / sweep.json next to the paper's (:data:`PAPER`), one line of explanation for each
that differs by more than its tolerance, the figures copied beside it.  One function a section."""
from __future__ import annotations

import datetime as _dt
import json
import shutil
from pathlib import Path
from typing import Optional

from slipocp.analysis import slip_onset_vs_rcof
from slipocp.config.provenance import software_versions
from slipocp.conventions import accept_max_text

#: the paper's numbers (Mahboobin, Cham & Piazza 2010, §3, Table 1, Fig. 8 text); "<" = upper bound
PAPER = {
    "subject1": {"joint_rmse_deg": 6.0, "shear_rmse_N": 18.0, "normal_rmse_N": 33.0, "lead_hip_rmse_deg": 2.4,
                 "lead_knee_rmse_deg": 5.1, "lead_shear_rmse_N": 15.0, "lead_normal_rmse_N": 30.0,
                 "peak_rcof_exp": 0.18, "peak_rcof_sim": 0.19, "critical_mu": 0.18,
                 "table1": {"hip_above": 0.92, "knee_above": 2.8, "hip_below": 0.5, "knee_below": 7.4,
                            "hip_max": 1.5, "knee_max": 24.0},
                 "coarse": {"elements": 15, "joint_rmse_deg": 12.0, "shear_rmse_N": 42.0, "normal_rmse_N": 124.0}},
    "subject2": {"joint_rmse_deg": 3.0, "shear_rmse_N": 25.0, "normal_rmse_N": 21.0, "lead_hip_rmse_deg": 1.4,
                 "lead_knee_rmse_deg": 1.0, "lead_shear_rmse_N": 7.0, "lead_normal_rmse_N": 21.0,
                 "peak_rcof_exp": 0.24, "peak_rcof_sim": 0.25, "critical_mu": 0.21,
                 "table1": {"hip_above": 0.5, "knee_above": 3.1, "hip_below": 2.1, "knee_below": 7.3,
                            "hip_max": 7.4, "knee_max": 23.0},
                 "coarse": {"elements": 16, "joint_rmse_deg": 6.0, "shear_rmse_N": 36.0, "normal_rmse_N": 60.0}},
}
WHY_SYNTHETIC = "synthetic trial (see above), not the paper's walk"



def _v(x, fmt="{:.2f}") -> str:
    return "—" if x is None else fmt.format(x)


#: the dry numbers that are errors against data: each is reported against the raw files, with the
#: error against the smoothed targets beside it in parentheses
_AGAINST_DATA = ("joint_rmse_deg", "shear_rmse_N", "normal_rmse_N", "lead_hip_rmse_deg", "lead_knee_rmse_deg",
                 "lead_shear_rmse_N", "lead_normal_rmse_N", "max_rot", "max_shear", "max_normal", "peak_rcof_exp")


def _dry_numbers(summary: dict, leg: str, errors: str = "errors") -> dict:
    """The dry run's numbers against the raw files (``errors``), or with ``errors=
    "errors_smoothed_targets"`` against the smoothed targets (None values when the summary predates them)."""
    if errors not in summary:
        return {k: None for k in _AGAINST_DATA} | {"accepted": None}
    raw = errors == "errors"
    ch = summary[errors]["channels"]
    s = summary[errors]["summary"]
    pr = summary["peak_rcof"]
    return {"joint_rmse_deg": s["rotation_rmse_deg_max"], "shear_rmse_N": s["shear_rmse_N_max"],
            "normal_rmse_N": s["normal_rmse_N_max"], "lead_hip_rmse_deg": ch[f"hip_flexion_{leg}"]["rmse"],
            "lead_knee_rmse_deg": ch[f"knee_angle_{leg}"]["rmse"], "lead_shear_rmse_N": ch[f"shear_{leg}"]["rmse"],
            "lead_normal_rmse_N": ch[f"normal_{leg}"]["rmse"], "max_rot": s["rotation_max_abs_deg"],
            "max_shear": s["shear_max_abs_N"], "max_normal": s["normal_max_abs_N"],
            "accepted": summary[errors]["paper_acceptance"]["all"],
            "peak_rcof_exp": pr.get("experimental_raw") if raw else pr["experimental"],
            "peak_rcof_sim": pr["simulated"],
            "iterations": summary["iterations"], "wall_time_s": summary["wall_time_s"],
            "consistency": summary["dynamic_consistency"]["max_rms_deg"]}


def _table1_numbers(swept: dict) -> dict:
    leg = swept["leading_leg"]
    t = swept["table1"]
    hip, knee = f"hip_flexion_{leg}", f"knee_angle_{leg}"
    return {"hip_above": t["above"][hip]["rmse_deg"], "knee_above": t["above"][knee]["rmse_deg"],
            "hip_below": t["below"][hip]["rmse_deg"], "knee_below": t["below"][knee]["rmse_deg"],
            "hip_max": t["below"][hip]["max_abs_deg"], "knee_max": t["below"][knee]["max_abs_deg"]}


#: the paper subjects' trials are synthetic (the real walk re-tracked with each subject's model and
#: forward-simulated): the tables say so in every column (issue 12 item 8)
SYNTHETIC = "synthetic known-answer"


def _label(key: str) -> str:
    return f"{key} ({SYNTHETIC})" if key in PAPER else key


def _table_head(first: str, subjects: list, extra: list) -> list[str]:
    """A comparison table's header (real trial first): ours for the real trial, then paper | ours per
    paper subject, labelled synthetic known-answer.  Rows are built subjects-then-real and put in this
    order by :func:`_real_first`."""
    return ["| " + (first + " | " if first else "| ") + " | ".join(f"{_label(k)} paper | {k} ours" for k in subjects)
            + "".join(" | real trial ours" for _ in extra) + " |",
            "|---|" + "---|---|" * len(subjects) + "---|" * len(extra)]


def _real_first(lines: list[str], n_real: int) -> list[str]:
    """Move the last ``n_real`` cells of every table line (the real trial's) right after the row label,
    so the real trial reads first; other lines are left as they are."""
    if not n_real:
        return lines
    out = []
    for line in lines:
        if not (line.startswith("|") and line.endswith("|")):
            out.append(line)
            continue
        cells = line[1:-1].split("|")
        cells = [cells[0]] + cells[-n_real:] + cells[1:-n_real]
        out.append("|" + "|".join(cells) + "|")
    return out


def write_report(runs: dict, include_real: bool, swarm_iterations: int, total_s: float, path: Path,
                 extra_sections: tuple = (), provenance: Optional[str] = None) -> Path:
    """REPRODUCTION.md (and .json, the runs' summaries) at ``path``; the figures go to ``figures/`` beside it.
    ``extra_sections``: further markdown sections (the sensitivity table, the recovery map), each one
    string, appended after the explained differences."""
    path = Path(path)
    fig_dir = path.parent / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    subjects = [k for k in ("subject1", "subject2") if k in runs]
    extra = ["real"] if "real" in runs else []
    lines = _preamble(include_real, total_s) + ([provenance, ""] if provenance else [])
    n_real = len(extra)
    lines += _real_first(_dry_section(runs, subjects, extra, notes), n_real)
    lines += _real_first(_slip_section(runs, subjects, extra, notes), n_real)
    lines += _real_first(_coarse_section(runs, subjects, extra, notes), n_real)
    lines += _compare_section(runs, subjects, extra, notes, swarm_iterations)
    lines += _notes_section(notes)
    lines += [""] + list(extra_sections)
    lines += [""] + _figures_section(runs, extra + subjects, fig_dir)
    lines += [""] + _folders_section(runs, path)
    path.write_text("\n".join(lines) + "\n")
    (path.with_suffix(".json")).write_text(json.dumps({k: {kk: vv for kk, vv in r.items() if kk != "figures"}
                                                       for k, r in runs.items()}, indent=1, default=str))
    return path


def _preamble(include_real: bool, total_s: float) -> list[str]:
    versions = software_versions()
    lines = ["# Reproduction of Mahboobin, Cham & Piazza (2010)", "",
             f"Generated by `python -m slipocp reproduce` on {_dt.date.today().isoformat()}"
             + (f" in {total_s / 60:.1f} min" if total_s > 0 else "") + " — "
             f"do not edit by hand. git commit `{versions['git_commit']}`; slipocp {versions['slipocp']}, "
             f"casadi {versions['casadi']}, pinocchio {versions['pinocchio']}, numpy {versions['numpy']}, "
             f"scipy {versions['scipy']}, Python {versions['python']}.", "",
             "Every value below is read from the runs' `summary.json` / `sweep.json` files (folders listed at the end). "
             "Paper values marked < are the paper's upper bounds.", "",
             "The real OpenSim trial (subject01, public) comes first in every table. Subjects 1 and 2 are "
             f"**{SYNTHETIC}** cases: the paper's masses, heights, shoes and contact parameters on a synthetic dry "
             "trial (the real walk tracked with each subject's model and forward-simulated), so the solver's answer "
             "is known - they test the solver, not the paper's walkers.", ""]
    if not include_real:
        lines += ["**Real-trial rows are missing**: `../shared/data/opensim_subject01` was not found.", ""]
    return lines


def _dry_section(runs: dict, subjects: list, extra: list, notes: list) -> list[str]:
    lines = ["## Dry tracking (paper §3, Figs. 3–4)", ""]
    lines += _table_head("quantity", subjects, extra)
    rows = [("joint-rotation RMSE, worst channel (deg)", "joint_rmse_deg", "<{:.1f}", "{:.2f}", "upper"),
            ("shear GRF RMSE, worst foot (N)", "shear_rmse_N", "<{:.0f}", "{:.1f}", "upper"),
            ("normal GRF RMSE, worst foot (N)", "normal_rmse_N", "<{:.0f}", "{:.1f}", "upper"),
            ("leading hip RMSE (deg)", "lead_hip_rmse_deg", "<{:.1f}", "{:.2f}", "upper"),
            ("leading knee RMSE (deg)", "lead_knee_rmse_deg", "<{:.1f}", "{:.2f}", "upper"),
            ("leading shear RMSE (N)", "lead_shear_rmse_N", "<{:.0f}", "{:.1f}", "upper"),
            ("leading normal RMSE (N)", "lead_normal_rmse_N", "<{:.0f}", "{:.1f}", "upper"),
            ("peak RCOF, experiment", "peak_rcof_exp", "{:.2f}", "{:.3f}", 0.02),
            ("peak RCOF, simulation", "peak_rcof_sim", "{:.2f}", "{:.3f}", 0.02)]
    dry = {k: _dry_numbers(runs[k]["dry"], runs[k]["dry"]["leading_leg"]) for k in subjects + extra}
    smooth = {k: _dry_numbers(runs[k]["dry"], runs[k]["dry"]["leading_leg"], "errors_smoothed_targets")
              for k in subjects + extra}

    def cell(k, key, fmt):   # raw (smoothed)
        o, m = dry[k][key], smooth[k].get(key)
        return _v(o, fmt) + (f" ({fmt.format(m)})" if key in _AGAINST_DATA and m is not None else "")

    lines[2:2] = ["Ours: against the raw files (their own samples in the window); in parentheses against the "
                  "smoothed targets the solver tracked.", ""]
    for label, key, pfmt, ofmt, tol in rows:
        cells = []
        for k in subjects:
            p, o = PAPER[k][key], dry[k][key]
            cells += [pfmt.format(p), cell(k, key, ofmt)]
            if o is not None and ((tol == "upper" and o > p) or (tol != "upper" and abs(o - p) > tol)):
                notes.append(f"{k}, {label}: ours {ofmt.format(o)} (raw files) vs paper {pfmt.format(p)} — "
                             + _why(key, k, runs))
        cells += [cell(k, key, ofmt) for k in extra]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")

    def maxima(k):
        d, m = dry[k], smooth[k]
        text = f"{d['max_rot']:.1f} / {d['max_shear']:.0f} / {d['max_normal']:.0f}" + (" ✓" if d["accepted"] else " ✗")
        if m.get("max_rot") is not None:
            text += (f" ({m['max_rot']:.1f} / {m['max_shear']:.0f} / {m['max_normal']:.0f}"
                     + (" ✓)" if m["accepted"] else " ✗)"))
        return text
    cells = []
    for k in subjects:
        cells += ["<" + accept_max_text().replace(" deg", "").replace(" N", ""), maxima(k)]
    cells += [maxima(k) for k in extra]
    lines.append("| max errors deg / N shear / N normal (paper's acceptance) | " + " | ".join(cells) + " |")
    cells = []
    for k in subjects:
        cells += ["PSO 5000 it.", f"IPOPT {dry[k]['iterations']} it., {dry[k]['wall_time_s']:.0f} s"]
    cells += [f"IPOPT {dry[k]['iterations']} it., {dry[k]['wall_time_s']:.0f} s" for k in extra]
    lines.append("| solver | " + " | ".join(cells) + " |")
    cells = []
    for k in subjects:
        cells += ["—", f"{dry[k]['consistency']:.2f}"]
    cells += [f"{dry[k]['consistency']:.2f}" for k in extra]
    lines.append("| forward simulation vs collocation, max joint RMS (deg) | " + " | ".join(cells) + " |")
    lines.append("")
    return lines


def _onset_cell(sweep: Optional[dict]) -> str:
    """'0.15 (-0.002)': the sweep's slip onset μ and its gap to the braking-phase experimental RCOF, from
    the trials (sweeps written before sweep.json had slip_onset_* still count)."""
    if not sweep:
        return "—"
    mu, gap = slip_onset_vs_rcof(sweep["trials"], sweep.get("peak_rcof_experimental_braking"))
    return "—" if mu is None else f"{mu:.2f}" + ("" if gap is None else f" ({gap:+.3f})")


def _slip_section(runs: dict, subjects: list, extra: list, notes: list) -> list[str]:
    lines = ["## Passive slips: critical μ and Table 1 (paper §3, Fig. 5, Table 1)", ""] + _table_head("", subjects, extra)
    sweeps = {k: runs[k].get("sweep") for k in subjects + extra}
    row = []
    for k in subjects:
        o = sweeps[k]["critical_mu"] if sweeps[k] else None
        row += [f"{PAPER[k]['critical_mu']:.2f}", _v(o)]
        if o is not None and abs(o - PAPER[k]["critical_mu"]) > 0.02:
            notes.append(f"{k}, critical μ: ours {o:.2f} vs paper {PAPER[k]['critical_mu']:.2f} — it follows this "
                         f"trial's own friction demand (simulated peak RCOF "
                         f"{_v(sweeps[k]['peak_rcof_simulated'], '{:.3f}')}, experimental "
                         f"{_v(sweeps[k]['peak_rcof_experimental'], '{:.3f}')}); " + WHY_SYNTHETIC)
    row += [_v(sweeps[k]["critical_mu"]) if sweeps[k] else "—" for k in extra]
    lines.append("| critical μ | " + " | ".join(row) + " |")
    row = []
    for k in subjects:
        gap = sweeps[k]["critical_minus_peak_rcof_sim"] if sweeps[k] else None
        row += [f"{PAPER[k]['critical_mu'] - PAPER[k]['peak_rcof_sim']:+.2f}", _v(gap, "{:+.3f}")]
    row += [_v(sweeps[k]["critical_minus_peak_rcof_sim"], "{:+.3f}") if sweeps[k] else "—" for k in extra]
    lines.append("| critical μ − simulated peak RCOF | " + " | ".join(row) + " |")
    row = []
    for k in subjects:
        row += ["—", _onset_cell(sweeps[k])]
    row += [_onset_cell(sweeps[k]) for k in extra]
    lines.append("| slip onset μ: heel > 1 cm beyond dry (− braking-phase experimental RCOF) | " + " | ".join(row) + " |")
    row = []
    for k in subjects:
        row += ["knee first", _knee_first(sweeps[k])]
    row += [_knee_first(sweeps[k]) for k in extra]
    lines.append("| divergence onset, knee before hip (trials below critical μ) | " + " | ".join(row) + " |")
    t1_rows = [("hip RMSE, μ above critical (deg)", "hip_above"), ("knee RMSE, μ above critical (deg)", "knee_above"),
               ("hip RMSE, μ at/below critical (deg)", "hip_below"), ("knee RMSE, μ at/below critical (deg)", "knee_below"),
               ("hip max abs diff, at/below (deg)", "hip_max"), ("knee max abs diff, at/below (deg)", "knee_max")]
    t1 = {k: _table1_numbers(sweeps[k]) if sweeps[k] else {} for k in subjects + extra}
    for label, key in t1_rows:
        row = []
        for k in subjects:
            p, o = PAPER[k]["table1"][key], t1[k].get(key)
            row += [f"{p:.2f}", _v(o)]
            if o is not None and abs(o - p) > max(1.0, 0.5 * p):
                if key.endswith("above"):
                    why = (f"pooled over all {sweeps[k]['table1']['n_above']} trials from mu = {sweeps[k]['mu']['start']:.2f} "
                           f"down, most of which do not slip (the paper does not say which trials it pooled)")
                else:
                    last = min((r for r in sweeps[k]["trials"] if r.get("success")), key=lambda r: r["mu"])
                    why = (f"our sweep runs {sweeps[k]['table1']['n_below']} trials down to mu = {last['mu']:.2f}, where "
                           f"the heel slides {last['heel_slip_max_m'] * 100:.0f} cm within 190 ms; the paper decreased "
                           f"mu only 'until deviation from the dry pattern emerged'")
                notes.append(f"{k}, Table 1 {label}: ours {o:.2f} vs paper {p:.2f} — {why}")
        row += [_v(t1[k].get(key)) for k in extra]
        lines.append(f"| Table 1: {label} | " + " | ".join(row) + " |")
    lines.append("")
    return lines


def _coarse_section(runs: dict, subjects: list, extra: list, notes: list) -> list[str]:
    coarse = {k: runs.get(f"{k}_coarse") for k in subjects + extra}
    if not any(coarse.values()):
        return []
    lines = ["## Fewer elements: 15 / 16 per foot at 4 cm (paper Fig. 8)", ""] + _table_head("", subjects, extra)
    for label, key, fmt in (("joint-rotation RMSE, worst (deg)", "joint_rmse_deg", "{:.2f}"),
                            ("shear GRF RMSE, worst (N)", "shear_rmse_N", "{:.1f}"),
                            ("normal GRF RMSE, worst (N)", "normal_rmse_N", "{:.1f}")):
        def cell(c):   # raw (smoothed)
            if not c:
                return None, "—"
            o = _dry_numbers(c["dry"], c["dry"]["leading_leg"])[key]
            m = _dry_numbers(c["dry"], c["dry"]["leading_leg"], "errors_smoothed_targets")[key]
            return o, _v(o, fmt) + ("" if m is None else f" ({fmt.format(m)})")
        row = []
        for k in subjects:
            o, text = cell(coarse[k])
            row += [f"<{PAPER[k]['coarse'][key]:g}", text]
            if o is not None and o > PAPER[k]["coarse"][key]:
                notes.append(f"{k} coarse, {label}: ours {fmt.format(o)} (raw files) above the paper's bound — "
                             + WHY_SYNTHETIC)
        row += [cell(coarse[k])[1] for k in extra]
        lines.append(f"| {label} | " + " | ".join(row) + " |")
    row = []
    for k in subjects:
        c = coarse[k]
        row += [f"{PAPER[k]['coarse']['elements']}", str(c["dry"]["elements_per_foot"]["l"]) if c else "—"]
    row += [str(coarse[k]["dry"]["elements_per_foot"]["l"]) if coarse[k] else "—" for k in extra]
    lines.append("| elements per foot | " + " | ".join(row) + " |")
    lines.append("")
    return lines


def _compare_section(runs: dict, subjects: list, extra: list, notes: list, swarm_iterations: int) -> list[str]:
    comps = {k: runs[k].get("compare") for k in extra + subjects if runs[k].get("compare")}   # real trial first
    if not comps:
        return []
    lines = ["## Deterministic vs stochastic (paper §2, §4, Fig. 7)", "",
              f"IPOPT collocation against the paper's PSO + Nelder-Mead at a budget of {swarm_iterations} swarm "
              f"iterations (paper: 5000), both judged by the same forward simulation and eq. 3.", "",
              "| | " + " | ".join(f"{_label(k)} IPOPT | {k} swarm" for k in comps) + " |",
              "|---|" + "---|---|" * len(comps)]
    for label, key, fmt in (("eq. 3 cost (forward simulation)", "eq3_cost_forward", "{:.4g}"),
                            ("wall time (s)", "wall_time_s", "{:.0f}"),
                            ("objective evaluations", "objective_evaluations", "{:d}"),
                            ("moment roughness (mean sq. 2nd diff.)", "moment_smoothness_mean_sq_second_diff", "{:.3g}"),
                            ("critical μ", "critical_mu", "{:.2f}")):
        row = []
        for k, cs in comps.items():
            row += [_v(cs["ipopt"][key], fmt), _v(cs["swarm"][key], fmt)]
        lines.append(f"| {label} | " + " | ".join(row) + " |")
    row = []
    for k, cs in comps.items():
        ws = cs.get("warm_start")
        row += [f"{ws['ipopt_iterations']} it. (data start {ws['data_start_iterations']})" if ws else "—", ""]
    lines.append("| IPOPT warm-started from the swarm | " + " | ".join(row) + " |")
    row = []
    for k in comps:
        row += ["", f"{runs[k]['projected_paper_budget_min']:.0f} min"]
    lines.append("| projected time of the paper's 5000-iteration budget | " + " | ".join(row) + " |")
    lines.append("")
    for k, cs in comps.items():
        notes.append(f"{k}: at {swarm_iterations} iterations the lower eq. 3 cost is {cs['lower_cost']} "
                     f"(swarm/IPOPT cost ratio {_v(cs.get('cost_ratio_swarm_over_ipopt'), '{:.3g}')}); the "
                     f"paper-budget run is `python -m slipocp reproduce --paper-budget` "
                     f"(projected {runs[k]['projected_paper_budget_min']:.0f} min per subject).")
    return lines


def _notes_section(notes: list) -> list[str]:
    lines = ["## Differences from the paper, explained", "",
              "Common cause: the paper's trials are not public. Subjects 1 and 2 carry the paper's masses, heights, "
              "shoes and contact parameters, but their dry trials are synthetic - the OpenSim subject01 treadmill walk "
              "tracked with each subject's model and forward-simulated - so gait speed, loads and friction demand are "
              "that walker's, not the paper's subjects'. Tolerances: upper bounds must hold; RCOF and critical mu "
              "+/-0.02; Table 1 +/-max(1 deg, 50 %).", ""]
    lines += [f"- {n}" for n in notes] or ["- none beyond the tolerances"]
    lines += ["", "Not reproduced: Fig. 6 (experimental vs simulated slip) needs the paper's experimental slip "
                  "trial, which is not public; the sweep skips it and says so."]
    return lines


def _figures_section(runs: dict, keys: list, fig_dir: Path) -> list[str]:
    """Copies each case's figures next to the report and links them."""
    lines = ["## Figures", ""]
    for k in keys:
        figs = runs[k].get("figures", {})
        for name in ("fig3", "fig4", "fig5", "fig7", "cost"):
            src = figs.get(name)
            if src and Path(src).exists():
                dst = fig_dir / f"{k}_{name}.png"
                shutil.copy(src, dst)
                lines.append(f"![{k} {name}](figures/{dst.name})")
        c = runs.get(f"{k}_coarse")
        if c:
            src = Path(c["folder"]) / "figures" / "fig3_tracking.png"
            if src.exists():
                dst = fig_dir / f"{k}_fig8_coarse.png"
                shutil.copy(src, dst)
                lines.append(f"![{k} fig8](figures/{dst.name})")
    return lines


def _folders_section(runs: dict, path: Path) -> list[str]:
    lines = ["## Run folders", ""]
    for k, r in runs.items():
        lines.append(f"- {k}: `{Path(r['folder']).relative_to(path.parent) if _inside(r['folder'], path.parent) else r['folder']}`")
    return lines


def _inside(folder, base) -> bool:
    try:
        Path(folder).relative_to(base)
        return True
    except ValueError:
        return False


def _knee_first(swept: Optional[dict]) -> str:
    if not swept:
        return "—"
    kf = swept["knee_diverges_before_hip"]
    return f"{kf['knee_first']} of {kf['trials']}" if kf["trials"] else "no trial below"


def _why(key: str, subject: str, runs: dict) -> str:
    if key.startswith("peak_rcof"):
        return "the peak is this walk's heel-strike transient; " + WHY_SYNTHETIC
    return WHY_SYNTHETIC
