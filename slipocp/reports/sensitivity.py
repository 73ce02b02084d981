"""Robustness of the paper's conclusions (issue 12 item 7): the sensitivity table, read from run files.

Each row is one model variant of one window: a dry run folder (``summary.json``) and its slip sweep
(``sweep.json``).  Every cell is read back from those files; nothing is recomputed here except picking
trials at given μ.  The variants themselves are defined in ``studies/sensitivity.yaml`` (run by
``slipocp study`` / ``slipocp reproduce``); this module only turns the finished folders into the table
and into the plain-language verdict of which of the paper's conclusions hold under which choice.

The paper's conclusions tested (Mahboobin et al. 2010, §3–4):

* **critical μ ≈ peak RCOF**: the largest μ at which the leading knee deviates substantially lies close
  to the trial's friction demand; we compare with the braking-phase experimental peak RCOF.
* **direction**: below critical μ the leading knee *extends* and the hip *flexes* more than dry
  (signs of the end-of-window difference slip − dry; OpenSim signs: knee + = extension, hip + = flexion).
* **knee before hip**: the knee diverges before the hip.
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Optional

from slipocp.analysis import SLIP_ONSET_M, slip_onset_vs_rcof


@dataclass(frozen=True)
class Row:
    """One variant of one window: where its files are."""
    window: str            # e.g. "left 1.245 s"
    variant: str           # e.g. "passive off (range limit only)"
    dry: Path              # dry run folder (summary.json)
    sweep: Optional[Path]  # its sweep folder (sweep.json), None when the dry run was not swept


def _load(folder: Optional[Path], name: str) -> Optional[dict]:
    if folder is None:
        return None
    path = Path(folder) / name
    return json.loads(path.read_text()) if path.exists() else None


def _trial_at(sweep: dict, mu: float) -> Optional[dict]:
    """The successful trial whose μ is nearest to ``mu`` (within half a step), else None."""
    step = float(sweep["mu"]["step"] or 0.01)
    best = min((r for r in sweep["trials"] if r.get("success")), key=lambda r: abs(r["mu"] - mu), default=None)
    return best if best is not None and abs(best["mu"] - mu) <= step / 2 + 1e-9 else None


def _direction(trial: Optional[dict]) -> str:
    """'K+ H+' = knee extends more, hip flexes more than dry at the end of the window (paper: both +)."""
    if trial is None:
        return "—"
    k, h = trial["knee_diff_end_deg"], trial["hip_diff_end_deg"]
    lift = " (lift)" if trial.get("leading_foot_lifted") else ""
    return f"knee {k:+.0f}°, hip {h:+.0f}°{lift}"


def _fmt(x, fmt: str) -> str:
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else fmt.format(x)


def row_figures(row: Row) -> dict:
    """The figures of one row, every one read from the row's summary.json / sweep.json."""
    summ = _load(row.dry, "summary.json") or {}
    sw = _load(row.sweep, "sweep.json")
    err = (summ.get("errors") or {}).get("summary") or {}
    out = {"window": row.window, "variant": row.variant, "status": summ.get("status", "missing"),
           "rotation_rmse_deg_max": err.get("rotation_rmse_deg_max"), "normal_rmse_N_max": err.get("normal_rmse_N_max"),
           "dry": str(row.dry), "sweep": str(row.sweep) if row.sweep else None}
    if not sw:
        return out
    crit = sw.get("critical_mu")
    ok = [r for r in sw["trials"] if r.get("success")]
    below = [r for r in ok if crit is not None and r["mu"] <= crit + 1e-9]
    at_minus = _trial_at(sw, crit - 0.02) if crit is not None else None
    at_low = _trial_at(sw, 0.05)
    realism = sw.get("realism") or {}
    # from the trials, not sweep.json's slip_onset_* fields: sweeps written before those existed still count
    onset, onset_gap = slip_onset_vs_rcof(sw["trials"], sw.get("peak_rcof_experimental_braking"))
    kf = sw.get("knee_diverges_before_hip") or {}
    out.update({
        "critical_mu": crit, "criterion_knee_rmse_deg": sw["criterion"]["critical_knee_rmse_deg"],
        "braking_rcof_exp": sw.get("peak_rcof_experimental_braking"),
        "critical_minus_braking": sw.get("critical_minus_peak_rcof_exp_braking"),
        "slip_onset_mu": onset, "onset_minus_braking": onset_gap,
        "direction_crit_minus_0.02": _direction(at_minus), "direction_0.05": _direction(at_low),
        "knee_hip_crit_minus_0.02": None if at_minus is None else (at_minus["knee_diff_end_deg"], at_minus["hip_diff_end_deg"]),
        "knee_hip_0.05": None if at_low is None else (at_low["knee_diff_end_deg"], at_low["hip_diff_end_deg"]),
        "paper_direction_below": (sum(r["knee_diff_end_deg"] > 0 and r["hip_diff_end_deg"] > 0 for r in below),
                                  len(below)),
        "knee_max_extension_deg": realism.get("knee_max_extension_deg"),
        "heel_slip_0.05_cm": None if at_low is None else 100 * at_low["heel_slip_max_m"],
        "lifted_trials": len(realism.get("lifted_trials_mu") or []),
        "knee_first": (kf.get("knee_first"), kf.get("trials")),
        "forced": sw.get("forced_on_dry_status"),
    })
    return out


HEADER = ("| window | variant | dry status (rot. / normal RMSE) | critical μ (knee RMSE > x°) | "
          "− braking RCOF | slip onset μ (heel > 1 cm) − braking RCOF | at critical − 0.02 | at μ = 0.05 | paper's direction below critical | "
          "knee max ext. | heel slip at 0.05 (trials lifted) | knee first |")


def table_markdown(figs: Iterable[dict]) -> list[str]:
    """The sensitivity table, one line per row figure dict (:func:`row_figures`)."""
    lines = [HEADER, "|" + "---|" * (HEADER.count("|") - 1)]
    for f in figs:
        status = f"{f['status']} ({_fmt(f['rotation_rmse_deg_max'], '{:.2f}')}° / {_fmt(f['normal_rmse_N_max'], '{:.0f}')} N)"
        if f.get("forced"):
            status += " **forced**"
        if "critical_mu" not in f:
            lines.append(f"| {f['window']} | {f['variant']} | {status} |" + " — |" * 9)
            continue
        agree, n = f["paper_direction_below"]
        kf, kn = f["knee_first"]
        lines.append(
            f"| {f['window']} | {f['variant']} | {status} | {_fmt(f['critical_mu'], '{:.2f}')} "
            f"({f['criterion_knee_rmse_deg']:g}°) | {_fmt(f['critical_minus_braking'], '{:+.3f}')} | "
            f"{_fmt(f['slip_onset_mu'], '{:.2f}')} ({_fmt(f['onset_minus_braking'], '{:+.3f}')}) | "
            f"{f['direction_crit_minus_0.02']} | {f['direction_0.05']} | {agree} of {n} | "
            f"{_fmt(f['knee_max_extension_deg'], '{:+.1f}°')} | {_fmt(f['heel_slip_0.05_cm'], '{:.0f} cm')}"
            f"{' (' + str(f['lifted_trials']) + ')' if f['lifted_trials'] else ''} | "
            f"{_fmt(kf, '{}')} of {_fmt(kn, '{}')} |")
    return lines


def verdict_markdown(figs: list[dict]) -> list[str]:
    """Plain-language verdict: which conclusions hold under which choices (from the same figures)."""
    def names(fs):
        return "; ".join(f"{f['window']}: {f['variant']}" for f in fs) or "none"

    # only good dry runs count: a forced sweep of an inconsistent/failed run replays wrong moments
    swept = [f for f in figs if f.get("critical_mu") is not None and f["status"] == "converged"]
    excluded = [f for f in figs if f not in swept]
    if not swept:
        return ["No converged, swept variant: no verdict."]
    head = [f"Verdict over the {len(swept)} rows whose dry run converged and was swept (left out: {names(excluded)})."]

    def split(test):
        yes = [f for f in swept if test(f)]
        return yes, [f for f in swept if f not in yes]

    close, far = split(lambda f: f["critical_minus_braking"] is not None and abs(f["critical_minus_braking"]) <= 0.02)
    onset_close, onset_far = split(lambda f: f.get("onset_minus_braking") is not None
                                   and abs(f["onset_minus_braking"]) <= 0.02)
    knee_ext, knee_not = split(lambda f: all(v is not None and v[0] > 0 for v in
                                             (f["knee_hip_crit_minus_0.02"], f["knee_hip_0.05"])))
    hip_ext, hip_not = split(lambda f: f["knee_hip_crit_minus_0.02"] is not None and f["knee_hip_crit_minus_0.02"][1] < 0)
    hip_flex_low, hip_ext_low = split(lambda f: f["knee_hip_0.05"] is not None and f["knee_hip_0.05"][1] > 0)
    knee_first, knee_later = split(lambda f: f["knee_first"][1] and f["knee_first"][0] == f["knee_first"][1])
    n = len(swept)
    return head + [
        f"- **Critical μ within 0.02 of the braking-phase experimental peak RCOF** (paper: critical μ ≈ peak RCOF): "
        f"{len(close)} of {n} rows; outside: {names(far)}.",
        f"- **The heel starts to slide (> {100 * SLIP_ONSET_M:g} cm more than dry) within 0.02 of that RCOF** (the "
        f"friction demand's own prediction, without the critical μ's knee-RMSE threshold): {len(onset_close)} of {n} "
        f"rows; outside: {names(onset_far)}.",
        f"- **The leading knee extends more than dry** (paper: 'greater knee extension') at critical − 0.02 and at "
        f"μ = 0.05: {len(knee_ext)} of {n} rows; not: {names(knee_not)}.",
        f"- **The leading hip flexes more than dry** (paper: 'hip flexion'): just below critical μ (critical − 0.02) it "
        f"*extends* in {len(hip_ext)} of {n} rows (not: {names(hip_not)}); in the severe slip (μ = 0.05) it flexes in "
        f"{len(hip_flex_low)} of {n} rows and extends in: {names(hip_ext_low)}.",
        f"- **The knee diverges before the hip** in every trial below critical μ: {len(knee_first)} of {n} rows; "
        f"not: {names(knee_later)}.",
    ]


def rows_from_study(study_dir: Path) -> list[Row]:
    """The rows of a finished ``slipocp study`` folder (its ``table.csv``): each sweep task with the dry
    run it depends on, labelled by the study's window and variant names (issue 17: the sensitivity
    study runs through the study path).  A dry task without a finished sweep gives a row without one."""

    study_dir = Path(study_dir)
    with open(study_dir / "table.csv", newline="") as fh:
        tasks = list(csv.DictReader(fh))
    swept = {t["depends_on"]: t for t in tasks if t["kind"] == "sweep" and t.get("folder")}
    rows = []
    for t in tasks:
        if t["kind"] != "dry" or not t.get("folder"):
            continue
        sw = swept.get(t["task_id"])
        sweep_folder = study_dir / sw["folder"] if sw and (study_dir / sw["folder"] / "sweep.json").exists() else None
        label = f"{t['window']} ({t['leg']})"
        rows.append(Row(label, t["variant"], study_dir / t["folder"], sweep_folder))
    return [r for r in rows if r.dry.exists()]


def section_markdown(rows: list[Row], title: str = "sensitivity to modelling choices (real trial)",
                     intro: str = "") -> str:
    """The REPRODUCTION.md section: table + verdict + where the files are."""
    figs = [row_figures(r) for r in rows]
    lines = [f"## Robustness of the conclusions: {title}", "", *([intro, ""] if intro else []),
             "Each row is a full dry solve of the variant followed by its default slip sweep (μ 1.00 → 0.05). "
             "Directions are the leading knee's and hip's difference slip − dry at the end of the window "
             "(OpenSim signs: knee + = more extension, hip + = more flexion; the paper reports both +); "
             "'(lift)' marks a trial whose leading foot left the floor (heel travel is then lift, not slip). "
             "Every cell is read from the rows' summary.json / sweep.json.", ""]
    lines += table_markdown(figs) + [""] + verdict_markdown(figs) + [""]
    return "\n".join(lines)
