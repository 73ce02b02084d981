"""`slipocp reproduce`: the paper end to end, and results/REPRODUCTION.md generated from the runs.

For subject 1, subject 2 and the real OpenSim trial: the dry solve, the slip sweep, the
deterministic-vs-stochastic comparison, and the coarse-element variants (15 / 16 elements per
foot, 4 cm).  Every number of the report is read back from the runs' summary.json / sweep.json
files - nothing is typed in - next to the paper's values (:data:`PAPER`), and each one that
differs from the paper by more than its tolerance gets one line of explanation.
"""
from __future__ import annotations

import datetime as _dt
import json
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from ..errors import InputError
from ..results import RESULTS_ROOT, software_versions
from ..sweep import check_mu

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data" / "opensim_subject01" / "subject01_walk_IK.mot"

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


@dataclass
class Case:
    key: str
    subject: str        # subject file stem
    overrides: tuple
    label: str


def cases(include_real: bool) -> list[Case]:
    out = [Case("subject1", "subject1", (), "subject 1 (89 elements)"),
           Case("subject2", "subject2", (), "subject 2 (72 elements)"),
           Case("subject1_coarse", "subject1", ("contact.elements_per_foot=15", "contact.spacing_m=0.04"),
                "subject 1 (15 elements, 4 cm)"),
           Case("subject2_coarse", "subject2", ("contact.elements_per_foot=16", "contact.spacing_m=0.04"),
                "subject 2 (16 elements, 4 cm)")]
    if include_real:
        out += [Case("real", "opensim_subject01", (), "real trial (89 elements)"),
                Case("real_coarse", "opensim_subject01", ("contact.elements_per_foot=15", "contact.spacing_m=0.04"),
                     "real trial (15 elements, 4 cm)")]
    return out


def run(results_root: Optional[Path] = None, swarm_iterations: int = 200, paper_budget: bool = False,
        mu_floor: Optional[float] = None, only: Optional[list[str]] = None, compare: bool = True,
        report: Optional[Path] = None, log=print) -> Path:
    """Run everything, then write the report.  ``only``: case keys to run (a reduced reproduction)."""
    from . import compare as compare_mod
    from .. import sweep
    from .solve import solve

    root = Path(results_root) if results_root else RESULTS_ROOT
    include_real = SHARED.exists()
    todo = [c for c in cases(include_real) if only is None or c.key in only]
    iters = 5000 if paper_budget else swarm_iterations
    runs: dict = {}
    t0 = time.perf_counter()
    for c in todo:
        log(f"[{time.perf_counter() - t0:6.0f} s] {c.label}: dry solve")
        folder, summary = solve(ROOT / "subjects" / f"{c.subject}.yaml", list(c.overrides), quiet=True,
                                results_root=root)
        entry = {"dry": summary, "folder": str(folder)}
        if summary["status"] == "converged":
            log(f"[{time.perf_counter() - t0:6.0f} s] {c.label}: slip sweep")
            over = {"mu_floor": mu_floor} if mu_floor else {}
            sdir, swept = sweep.run(folder, over, quiet=True)
            entry["sweep"] = swept
            entry["figures"] = {"fig3": folder / "figures" / "fig3_tracking.png",
                                "fig4": folder / "figures" / "fig4_rcof.png",
                                "fig5": sdir / "fig5_slip_family.png"}
        runs[c.key] = entry
    if compare:
        for c in todo:
            if c.key.endswith("coarse") or "sweep" not in runs.get(c.key, {}):
                continue
            log(f"[{time.perf_counter() - t0:6.0f} s] {c.label}: deterministic vs stochastic (swarm {iters} iterations)")
            cdir, cs = compare_mod.run(ROOT / "subjects" / f"{c.subject}.yaml", list(c.overrides), iters, root,
                                       quiet=True)
            runs[c.key]["compare"] = cs
            runs[c.key]["figures"].update({"fig7": cdir / "figures" / "fig7_moments.png",
                                           "cost": cdir / "figures" / "cost_vs_time.png"})
            per_iter = cs["swarm"]["wall_time_s"] / max(cs["swarm"]["iterations"], 1)
            runs[c.key]["projected_paper_budget_min"] = per_iter * 5000 / 60
    total = time.perf_counter() - t0
    path = write_report(runs, include_real, iters, total, report or root / "REPRODUCTION.md")
    log(f"[{total:6.0f} s] wrote {path}")
    return path


# ----------------------------------------------------------------------------------- the report
def _v(x, fmt="{:.2f}") -> str:
    return "—" if x is None else fmt.format(x)


def _dry_numbers(summary: dict, leg: str) -> dict:
    ch = summary["errors"]["channels"]
    s = summary["errors"]["summary"]
    return {"joint_rmse_deg": s["rotation_rmse_deg_max"], "shear_rmse_N": s["shear_rmse_N_max"],
            "normal_rmse_N": s["normal_rmse_N_max"], "lead_hip_rmse_deg": ch[f"hip_flexion_{leg}"]["rmse"],
            "lead_knee_rmse_deg": ch[f"knee_angle_{leg}"]["rmse"], "lead_shear_rmse_N": ch[f"shear_{leg}"]["rmse"],
            "lead_normal_rmse_N": ch[f"normal_{leg}"]["rmse"], "max_rot": s["rotation_max_abs_deg"],
            "max_shear": s["shear_max_abs_N"], "max_normal": s["normal_max_abs_N"],
            "accepted": summary["errors"]["paper_acceptance"]["all"],
            "peak_rcof_exp": summary["peak_rcof"]["experimental"], "peak_rcof_sim": summary["peak_rcof"]["simulated"],
            "iterations": summary["iterations"], "wall_time_s": summary["wall_time_s"],
            "consistency": summary["dynamic_consistency"]["max_rms_deg"]}


def _table1_numbers(swept: dict) -> dict:
    leg = swept["leading_leg"]
    t = swept["table1"]
    hip, knee = f"hip_flexion_{leg}", f"knee_angle_{leg}"
    return {"hip_above": t["above"][hip]["rmse_deg"], "knee_above": t["above"][knee]["rmse_deg"],
            "hip_below": t["below"][hip]["rmse_deg"], "knee_below": t["below"][knee]["rmse_deg"],
            "hip_max": t["below"][hip]["max_abs_deg"], "knee_max": t["below"][knee]["max_abs_deg"]}


def write_report(runs: dict, include_real: bool, swarm_iterations: int, total_s: float, path: Path) -> Path:
    path = Path(path)
    fig_dir = path.parent / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    versions = software_versions()
    lines = ["# Reproduction of Mahboobin, Cham & Piazza (2010)", "",
             f"Generated by `python -m slipocp reproduce` on {_dt.date.today().isoformat()} in {total_s / 60:.1f} min — "
             f"do not edit by hand. git commit `{versions['git_commit']}`; slipocp {versions['slipocp']}, "
             f"casadi {versions['casadi']}, pinocchio {versions['pinocchio']}, numpy {versions['numpy']}, "
             f"scipy {versions['scipy']}, Python {versions['python']}.", "",
             "Every value below is read from the runs' `summary.json` / `sweep.json` files (folders listed at the end). "
             "Paper values marked < are the paper's upper bounds.", ""]
    notes: list[str] = []
    subjects = [k for k in ("subject1", "subject2") if k in runs]
    extra = ["real"] if "real" in runs else []
    if not include_real:
        lines += ["**Real-trial rows are missing**: `../shared/data/opensim_subject01` was not found.", ""]
    # ---- dry tracking
    lines += ["## Dry tracking (paper §3, Figs. 3–4)", ""]
    header = "| quantity | " + " | ".join(f"{k} paper | {k} ours" for k in subjects) + \
             "".join(" | real trial ours" for _ in extra) + " |"
    lines += [header, "|---|" + "---|---|" * len(subjects) + "---|" * len(extra)]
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
    for label, key, pfmt, ofmt, tol in rows:
        cells = []
        for k in subjects:
            p, o = PAPER[k][key], dry[k][key]
            cells += [pfmt.format(p), _v(o, ofmt)]
            if o is not None and ((tol == "upper" and o > p) or (tol != "upper" and abs(o - p) > tol)):
                notes.append(f"{k}, {label}: ours {ofmt.format(o)} vs paper {pfmt.format(p)} — "
                             + _why(key, k, runs))
        cells += [_v(dry[k][key], ofmt) for k in extra]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    cells = []
    for k in subjects:
        d = dry[k]
        cells += ["<10 / 25 / 100", f"{d['max_rot']:.1f} / {d['max_shear']:.0f} / {d['max_normal']:.0f}"
                  + (" ✓" if d["accepted"] else " ✗")]
    cells += [f"{dry[k]['max_rot']:.1f} / {dry[k]['max_shear']:.0f} / {dry[k]['max_normal']:.0f}" for k in extra]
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
    # ---- slip
    lines += ["## Passive slips: critical μ and Table 1 (paper §3, Fig. 5, Table 1)", "",
              "| | " + " | ".join(f"{k} paper | {k} ours" for k in subjects) + "".join(" | real trial ours" for _ in extra)
              + " |", "|---|" + "---|---|" * len(subjects) + "---|" * len(extra)]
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
    # ---- element count
    coarse = {k: runs.get(f"{k}_coarse") for k in subjects + extra}
    if any(coarse.values()):
        lines += ["## Fewer elements: 15 / 16 per foot at 4 cm (paper Fig. 8)", "",
                  "| | " + " | ".join(f"{k} paper | {k} ours" for k in subjects) + "".join(" | real trial ours" for _ in extra)
                  + " |", "|---|" + "---|---|" * len(subjects) + "---|" * len(extra)]
        for label, key, fmt in (("joint-rotation RMSE, worst (deg)", "joint_rmse_deg", "{:.2f}"),
                                ("shear GRF RMSE, worst (N)", "shear_rmse_N", "{:.1f}"),
                                ("normal GRF RMSE, worst (N)", "normal_rmse_N", "{:.1f}")):
            row = []
            for k in subjects:
                c = coarse[k]
                o = _dry_numbers(c["dry"], c["dry"]["leading_leg"])[key] if c else None
                row += [f"<{PAPER[k]['coarse'][key]:g}", _v(o, fmt)]
                if o is not None and o > PAPER[k]["coarse"][key]:
                    notes.append(f"{k} coarse, {label}: ours {fmt.format(o)} above the paper's bound — " + WHY_SYNTHETIC)
            row += [_v(_dry_numbers(coarse[k]["dry"], coarse[k]["dry"]["leading_leg"])[key], fmt) if coarse[k] else "—"
                    for k in extra]
            lines.append(f"| {label} | " + " | ".join(row) + " |")
        row = []
        for k in subjects:
            c = coarse[k]
            row += [f"{PAPER[k]['coarse']['elements']}", str(c["dry"]["elements_per_foot"]["l"]) if c else "—"]
        row += [str(coarse[k]["dry"]["elements_per_foot"]["l"]) if coarse[k] else "—" for k in extra]
        lines.append("| elements per foot | " + " | ".join(row) + " |")
        lines.append("")
    # ---- deterministic vs stochastic
    comps = {k: runs[k].get("compare") for k in subjects + extra if runs[k].get("compare")}
    if comps:
        lines += ["## Deterministic vs stochastic (paper §2, §4, Fig. 7)", "",
                  f"IPOPT collocation against the paper's PSO + Nelder-Mead at a budget of {swarm_iterations} swarm "
                  f"iterations (paper: 5000), both judged by the same forward simulation and eq. 3.", "",
                  "| | " + " | ".join(f"{k} IPOPT | {k} swarm" for k in comps) + " |",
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
    # ---- notes and figures
    lines += ["## Differences from the paper, explained", "",
              "Common cause: the paper's trials are not public. Subjects 1 and 2 carry the paper's masses, heights, "
              "shoes and contact parameters, but their dry trials are synthetic - the OpenSim subject01 treadmill walk "
              "tracked with each subject's model and forward-simulated - so gait speed, loads and friction demand are "
              "that walker's, not the paper's subjects'. Tolerances: upper bounds must hold; RCOF and critical mu "
              "+/-0.02; Table 1 +/-max(1 deg, 50 %).", ""]
    lines += [f"- {n}" for n in notes] or ["- none beyond the tolerances"]
    lines += ["", "Not reproduced: Fig. 6 (experimental vs simulated slip) needs the paper's experimental slip "
                  "trial, which is not public; the sweep skips it and says so.", "", "## Figures", ""]
    for k in subjects + extra:
        figs = runs[k].get("figures", {})
        for name in ("fig3", "fig4", "fig5", "fig7", "cost"):
            src = figs.get(name)
            if src and Path(src).exists():
                dst = fig_dir / f"{k}_{name}.png"
                shutil.copy(src, dst)
                lines.append(f"![{k} {name}](figures/{dst.name})")
        c = coarse.get(k)
        if c:
            src = Path(c["folder"]) / "figures" / "fig3_tracking.png"
            if src.exists():
                dst = fig_dir / f"{k}_fig8_coarse.png"
                shutil.copy(src, dst)
                lines.append(f"![{k} fig8](figures/{dst.name})")
    lines += ["", "## Run folders", ""]
    for k, r in runs.items():
        lines.append(f"- {k}: `{Path(r['folder']).relative_to(path.parent) if _inside(r['folder'], path.parent) else r['folder']}`")
    path.write_text("\n".join(lines) + "\n")
    (path.with_suffix(".json")).write_text(json.dumps({k: {kk: vv for kk, vv in r.items() if kk != "figures"}
                                                       for k, r in runs.items()}, indent=1, default=str))
    return path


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


def main(args) -> int:
    known = {c.key for c in cases(True)}
    for key in args.only or []:
        if key not in known:
            raise InputError(f"unknown case {key!r}; choose from {' '.join(sorted(known))}", field="--only")
    if args.swarm_iterations < 1:
        raise InputError(f"must be >= 1, got {args.swarm_iterations}", field="--swarm-iterations")
    if args.mu_floor is not None:
        check_mu(args.mu_floor, "--mu-floor", upper=1.0)
    if args.paper_budget:
        print("paper budget: 5000 swarm iterations per subject, projected ~20-25 min each on 2 cores "
              "(benchmarks/swarm.py measures it)", file=sys.stderr)
    path = run(args.results, args.swarm_iterations, args.paper_budget, args.mu_floor, args.only,
               not args.no_compare, args.report, log=lambda m: print(m, file=sys.stderr))
    print(f"-> {path}")
    return 0
