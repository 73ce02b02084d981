"""Muscle-driven results (issue 27) as figures and tables: excitations against OpenSim's CMC, net moments
against the torque-driven solution, the torque-replay vs excitation-replay slip table and figure, and
the sensitivity table.  Plots read arrays and write PNGs; they never solve."""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from slipocp.reports.plots import _finish, pyplot

#: display order of the 9 muscles of gait10dof18musc per leg
MUSCLE_ORDER = ("hamstrings", "bifemsh", "glut_max", "iliopsoas", "rect_fem", "vasti", "gastroc", "soleus", "tib_ant")


def cmc_figure(path: Path, t: np.ndarray, series: Mapping[str, Mapping[str, np.ndarray]], names: Sequence[str],
               stats: Mapping[str, Mapping], title: str = "") -> Path:
    """One panel per muscle (rows: muscles, columns: legs): our excitation and activation, CMC's raw and
    smoothed excitation, each panel titled with the correlation and the on/off agreement."""
    plt = pyplot()
    legs = sorted({n.rsplit("_", 1)[1] for n in names})
    rows = [m for m in MUSCLE_ORDER if any(f"{m}_{s}" in series for s in legs)]
    fig, axes = plt.subplots(len(rows), len(legs), figsize=(3.4 * len(legs), 1.35 * len(rows) + 0.8), sharex=True,
                             squeeze=False)
    for i, m in enumerate(rows):
        for j, s in enumerate(legs):
            ax, name = axes[i][j], f"{m}_{s}"
            if name not in series:
                ax.axis("off")
                continue
            d, st = series[name], stats.get(name, {})
            ms = np.asarray(t) * 1e3
            ax.plot(ms, d["cmc_raw"], color="0.75", lw=0.6, label="CMC (raw)")
            ax.plot(ms, d["cmc_smooth"], color="k", lw=1.0, label="CMC (20 ms mean)")
            ax.plot(ms, d["excitation"], color="tab:red", lw=1.2, label="ours: excitation")
            ax.plot(ms, d["activation"], color="tab:red", lw=0.8, ls="--", label="ours: activation")
            ax.set_ylim(-0.02, 1.02)
            c = st.get("correlation")
            ax.set_title(f"{name}: r = {'n/a' if c is None else f'{c:.2f}'}, on/off "
                         f"{100 * st.get('on_off_agreement', np.nan):.0f} %", fontsize=7)
            ax.tick_params(labelsize=6)
    for ax in axes[-1]:
        ax.set_xlabel("time after heel contact [ms]", fontsize=7)
    axes[0][0].legend(fontsize=5, loc="upper right")
    if title:
        fig.suptitle(title, fontsize=9)
    return _finish(fig, path)


def net_moments_figure(path: Path, comparison: Mapping, title: str = "") -> Path:
    """Net moment RMS difference and reserve RMS per joint (bars), from :func:`compare_with_torque`."""
    plt = pyplot()
    joints = list(comparison["joints"])
    rec = comparison["joints"]
    fig, ax = plt.subplots(figsize=(6.0, 3.0))
    x = np.arange(len(joints))
    ax.bar(x - 0.2, [rec[j]["net_rms_diff_Nm"] for j in joints], 0.4, label="net moment RMS diff. vs torque-driven")
    ax.bar(x + 0.2, [rec[j].get("reserve_rms_Nm", 0.0) for j in joints], 0.4, label="reserve RMS")
    ax.plot(x, [0.05 * rec[j]["peak_torque_driven_Nm"] for j in joints], "k_", ms=14, label="5 % of peak moment")
    ax.set_xticks(x, [j.replace("_angle", "").replace("_flexion", "").replace("_extension", "") for j in joints],
                  fontsize=7)
    ax.set_ylabel("N m", fontsize=8)
    ax.legend(fontsize=6)
    if title:
        ax.set_title(title, fontsize=9)
    return _finish(fig, path)


def replay_figure(path: Path, leg: str, mus: np.ndarray, columns: Mapping[str, Mapping[str, np.ndarray]],
                  critical: Mapping[str, Optional[float]], title: str = "") -> Path:
    """Torque replay vs excitation replay(s) across mu: leading knee RMSE vs dry, heel slip at 190 ms."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.2))
    for k, (label, col) in enumerate(columns.items()):
        color = plt.get_cmap("tab10")(k)
        axes[0].plot(mus, col["knee_rmse_deg"], color=color, lw=1.2, label=label)
        axes[1].plot(mus, 100 * np.asarray(col["heel_slip_end_m"]), color=color, lw=1.2, label=label)
        if critical.get(label) is not None:
            for ax in axes:
                ax.axvline(critical[label], color=color, ls=":", lw=0.8)
    axes[0].axhline(5.0, color="0.5", lw=0.6)
    axes[0].set_ylabel(f"leading knee RMSE vs dry [deg] ({leg})", fontsize=8)
    axes[1].set_ylabel("heel slip at 190 ms [cm]", fontsize=8)
    for ax in axes:
        ax.set_xlabel("mu (leading foot)", fontsize=8)
        ax.set_xlim(0.04, 0.3)
        ax.tick_params(labelsize=7)
    axes[0].legend(fontsize=6)
    if title:
        fig.suptitle(title, fontsize=9)
    return _finish(fig, path)


def replay_table_markdown(table: Mapping) -> str:
    """The torque-replay vs excitation-replay table (critical mu, slip onset mu, leading hip / knee /
    heel at 100 and 190 ms for each mu from the floor up to the torque replay's critical mu)."""
    lines = ["| | torque replay | excitation replay |", "|---|---|---|"]
    s = table["summary"]
    for key, label in (("critical_mu", "critical mu (knee RMSE > 5 deg)"), ("slip_onset_mu", "slip onset mu (heel > 1 cm)")):
        lines.append(f"| {label} | {_fmt(s['torques'][key])} | {_fmt(s['muscles'][key])} |")
    lines += ["", "Leading-leg difference from each replay's own dry trial (OpenSim signs: hip + = flexion, "
              "knee + = extension; heel: forward slip):", "",
              "| mu | hip 100 ms (T / M) | hip 190 ms | knee 100 ms | knee 190 ms | heel 100 ms [cm] | heel 190 ms [cm] |",
              "|---|---|---|---|---|---|---|"]
    for r in table["rows"]:
        t, m = r["torques"], r["muscles"]
        lines.append(f"| {r['mu']:.2f} | {t['hip_100']:+.1f} / {m['hip_100']:+.1f} | {t['hip_190']:+.1f} / "
                     f"{m['hip_190']:+.1f} | {t['knee_100']:+.1f} / {m['knee_100']:+.1f} | {t['knee_190']:+.1f} / "
                     f"{m['knee_190']:+.1f} | {100 * t['heel_100']:.1f} / {100 * m['heel_100']:.1f} | "
                     f"{100 * t['heel_190']:.1f} / {100 * m['heel_190']:.1f} |")
    return "\n".join(lines) + "\n"


def sensitivity_markdown(rows: Sequence[Mapping]) -> str:
    """One row per muscle-model variant: its dry status, critical mu, slip onset, heel slip at 0.05."""
    lines = ["| variant | dry status (worst rot. RMSE / reserves max RMS) | critical mu | slip onset mu | "
             "knee RMSE at 0.10 [deg] | heel slip at 190 ms, mu 0.10 / 0.05 [cm] |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['variant']} | {r['status']} ({_fmt(r.get('rotation_rmse_deg'), 2)} deg / "
                     f"{_fmt(r.get('reserve_rms_max_Nm'), 2)} N m) | {_fmt(r.get('critical_mu'))} | "
                     f"{_fmt(r.get('slip_onset_mu'))} | {_fmt(r.get('knee_rmse_010'), 1)} | "
                     f"{_fmt(_cm(r.get('heel_010')), 1)} / {_fmt(_cm(r.get('heel_005')), 1)} |")
    return "\n".join(lines) + "\n"


def _cm(x):
    return None if x is None else 100 * x


def _fmt(x, digits: int = 2) -> str:
    return "—" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{digits}f}"


def muscle_text(summary: Mapping, sweep: Optional[Mapping] = None) -> str:
    """The printed report of a muscle-driven dry run (and its sweep)."""
    c = summary["comparison_with_torque_driven"]
    lines = [f"muscle-driven dry run of {summary['subject']}: {summary['status']} "
             f"({summary['verdict'].get('worst')}); {summary['iterations']} IPOPT iterations, "
             f"{summary['timing']['solve_s']:.0f} s solve + {summary['timing']['verdict_s']:.0f} s verdict",
             f"tracking RMSE against {_against(c)}, worst channel per group (muscle-driven / torque-driven): "
             + _groups(c["worst_by_group"]) + f"  -> within 20 %: {'yes' if c['tracking_within_20_percent'] else 'no'}"
             + (f"; against the smoothed targets: {_groups(c['worst_by_group_smoothed_targets'])}"
                if c.get("worst_by_group_smoothed_targets") else "")]
    res = [f"{j} {v['reserve_rms_Nm']:.2f} ({100 * v['reserve_rms_fraction_of_peak']:.1f} %)"
           for j, v in c["joints"].items() if "reserve_rms_Nm" in v]
    lines.append("reserve RMS N m (of peak moment): " + ", ".join(res)
                 + f"  -> within 5 %: {'yes' if c['reserves_within_5_percent'] else 'no'}")
    lines.append("net moment RMS difference vs torque-driven (N m): " + ", ".join(
        f"{j} {v['net_rms_diff_Nm']:.1f}" for j, v in c["joints"].items()))
    cmc = summary.get("cmc")
    if cmc:
        lines.append(f"excitations vs OpenSim CMC: median correlation {cmc['median_correlation']:.2f}, mean on/off "
                     f"agreement {100 * cmc['mean_on_off_agreement']:.0f} % (on > {cmc['on_threshold']:g})")
    if sweep:
        rc = sweep.get("replay_comparison") or {}
        lines.append(f"excitation-replay sweep: critical mu {sweep.get('critical_mu')}, slip onset mu "
                     f"{sweep.get('slip_onset_mu')}" + (f"; torque replay: critical mu {rc['torques']['critical_mu']}, "
                                                         f"slip onset mu {rc['torques']['slip_onset_mu']}" if rc else ""))
    return "\n".join(lines)


def _against(comparison: Mapping) -> str:
    """What a run's tracking comparison was computed against: the raw files (runs since issue 28B's rule
    reached the muscle runs, which record ``against``), else the smoothed targets (older run folders)."""
    return "the raw files" if comparison.get("against") else "the smoothed targets"


def _groups(worst: Mapping) -> str:
    return ", ".join(f"{g} {v['muscles']:.2f} / {v['torques']:.2f}" for g, v in worst.items())


def variant_row(rec: Mapping) -> dict:
    """A sensitivity row from :func:`slipocp.pipelines.muscles.muscle_variants`'s record."""
    s, sw = rec.get("summary") or {}, rec.get("sweep") or {}
    comp = s.get("comparison_with_torque_driven") or {}
    res = [v.get("reserve_rms_Nm") for v in (comp.get("joints") or {}).values() if "reserve_rms_Nm" in v]
    ok = {round(r["mu"], 4): r for r in sw.get("trials", []) if r.get("success")}
    summ = (s.get("errors") or {}).get("summary") or {}
    return {"variant": rec["variant"], "status": s.get("status", "missing"), "overrides": rec.get("overrides"),
            "rotation_rmse_deg": summ.get("rotation_rmse_deg_max"),
            "reserve_rms_max_Nm": max(res) if res else None, "critical_mu": sw.get("critical_mu"),
            "slip_onset_mu": sw.get("slip_onset_mu"), "knee_rmse_010": (ok.get(0.1) or {}).get("knee_rmse_deg"),
            "heel_010": (ok.get(0.1) or {}).get("heel_slip_end_m"), "heel_005": (ok.get(0.05) or {}).get("heel_slip_end_m"),
            "folder": rec.get("folder")}


def answer_sentence(table: Mapping) -> str:
    """The title's question answered with the replay table's numbers (no adjectives computed)."""
    s = table["summary"]
    ct, cm = s["torques"]["critical_mu"], s["muscles"]["critical_mu"]
    rows = {round(r["mu"], 4): r for r in table["rows"]}
    at_ct = rows.get(round(ct, 4)) if ct is not None else None
    low = rows.get(min(rows)) if rows else None
    parts = [f"Replaying the dry excitations through the muscles instead of the dry moments moves the critical mu "
             f"from {_fmt(ct)} to {_fmt(cm)} and the slip onset from {_fmt(s['torques']['slip_onset_mu'])} to "
             f"{_fmt(s['muscles']['slip_onset_mu'])}"]
    if at_ct:
        parts.append(f"at mu = {_fmt(ct)} the leading heel has slid {100 * at_ct['muscles']['heel_190']:.1f} cm instead "
                     f"of {100 * at_ct['torques']['heel_190']:.1f} cm by 190 ms (knee {at_ct['muscles']['knee_190']:+.0f} "
                     f"vs {at_ct['torques']['knee_190']:+.0f} deg), while at 100 ms the replays differ by at most "
                     f"{max(abs(r['muscles']['knee_100'] - r['torques']['knee_100']) for r in table['rows']):.1f} deg")
    if low and low is not at_ct:
        parts.append(f"at mu = {low['mu']:.2f} the heel still slides {100 * low['muscles']['heel_190']:.1f} cm "
                     f"(torque replay {100 * low['torques']['heel_190']:.1f} cm)")
    return "; ".join(parts) + "."


def muscle_section(records: Sequence[Mapping], table: Optional[Mapping], folder_note: str = "") -> str:
    """The reproduction report's "muscle-driven" section: the dry comparison, the replay table, the
    sensitivity rows and the answer to the question, every number read from the run folders."""
    base = next((r for r in records if r["variant"] == "baseline"), None)
    lines = ["## Beyond the paper: muscle-driven slips (issue 27)", "",
             "The real trial's converged torque-driven dry run re-solved with the legs driven by the .osim's 18 Hill "
             "muscles (De Groote et al. 2016 curves with Moco's constants; paths and moment arms from the file, "
             "checked against OpenSim to 1e-15 m; excitations at the 20 nodes, activation dynamics 15/60 ms, "
             "reserves at the leg joints, the lumbar's joint moment); its excitations then replayed through "
             "activation and contraction dynamics while the leading foot's mu drops. " + folder_note, ""]
    if base and base.get("summary"):
        s = base["summary"]
        c = s["comparison_with_torque_driven"]
        res = max(v["reserve_rms_fraction_of_peak"] for v in c["joints"].values() if "reserve_rms_Nm" in v)
        lines += ["| dry run | muscle-driven | torque-driven |", "|---|---|---|"]
        smooth = c.get("worst_by_group_smoothed_targets") or {}
        for g, v in c["worst_by_group"].items():
            unit = "deg" if g == "rotation" else "N"
            sm = smooth.get(g)
            beside = f" (smoothed targets {sm['muscles']:.2f})" if sm else ""
            beside_t = f" (smoothed targets {sm['torques']:.2f})" if sm else ""
            lines.append(f"| {g} RMSE vs {_against(c)}, worst channel ({unit}) | {v['muscles']:.2f}{beside} | "
                         f"{v['torques']:.2f}{beside_t} |")
        lines += [f"| status (excitation replay vs collocation) | {s['status']} ({s['verdict'].get('worst')}) | "
                  "converged |",
                  f"| largest reserve RMS / peak joint moment | {100 * res:.2f} % | — |",
                  f"| largest net-moment RMS difference (N m) | "
                  f"{max(v['net_rms_diff_Nm'] for v in c['joints'].values()):.1f} | — |"]
        if s.get("cmc"):
            lines.append(f"| excitations vs OpenSim CMC: median r / on-off agreement | "
                         f"{s['cmc']['median_correlation']:.2f} / {100 * s['cmc']['mean_on_off_agreement']:.0f} % | — |")
        lines.append(f"| solve (IPOPT iterations, wall s) | {s['iterations']} it., {s['timing']['solve_s']:.0f} s | — |")
        lines.append("")
    if table:
        lines += ["### Torque replay vs excitation replay", "", replay_table_markdown(table), "",
                  "**Answer.** " + answer_sentence(table), ""]
    if records:
        lines += ["### Sensitivity of the muscle model (each variant: its own dry solve and sweep)", "",
                  sensitivity_markdown([variant_row(r) for r in records]), ""]
    return "\n".join(lines)
