"""The recovery map as a table, a heat-map figure and a markdown section with the literature comparison.

Every function takes the map's summary (``recovery.json``, :func:`slipocp.recovery.map.run_map`) and
returns text or writes a figure; nothing is solved here.  Sign conventions (CONVENTIONS.md): a
positive moment drives its coordinate positive, so a *hip extension* moment is dU < 0 on
hip_flexion and a *knee flexion* moment is dU < 0 on knee_angle (negative in flexion).
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

#: what each joint's corrective moment is called by its sign (dU > 0, dU < 0)
NAMES = {"hip_flexion": ("hip flexion", "hip extension"), "knee_angle": ("knee extension", "knee flexion"),
         "ankle_angle": ("ankle dorsiflexion", "ankle plantarflexion"),
         "lumbar_extension": ("lumbar extension", "lumbar flexion")}


def moment_name(joint: str, sign: int) -> str:
    base = joint.rsplit("_", 1)[0]
    pos, neg = NAMES.get(base, (f"+{joint}", f"-{joint}"))
    return "none" if sign == 0 else (pos if sign > 0 else neg)


def undecided(counts: dict) -> int:
    """The undecided count (key ``undecided``; recovery.json files before the rename: ``fall_solver_trouble``)."""
    return counts.get("undecided", counts.get("fall_solver_trouble", 0))


def _cell(summary: dict, mu: float, L: float) -> dict:
    return next(c for c in summary["cells"] if abs(c["mu"] - mu) < 1e-9 and abs(c["latency_s"] - L) < 1e-9)


def _status(c: dict) -> str:
    """The cell's status; solver trouble is 'undecided' also in cells cached before that name existed."""
    return "undecided" if c.get("reason") == "solver trouble" else c["status"]


def _verdict(c: dict) -> str:
    if c["status"] == "missing":
        return "not run"
    if c["status"] == "recovered":
        mark = " (upper bound)" if c.get("effort_upper_bound") else ""
        return "passive" if c["method"] == "passive" else f"{c['effort_N2m2s']:.0f}{mark}"
    # solver trouble proves nothing about the subject: undecided, not a fall (issue 16)
    return "**fall** (infeasible)" if c["reason"] == "infeasible" else "undecided (solver trouble)"


def recovery_table(summary: dict) -> str:
    """Markdown: effort per cell (rows mu, columns latency), then peaks per recovered cell."""
    lat = summary["latency_s"]
    joints = summary["joints"]
    lines = [f"Least corrective effort E = int sum dU^2 dt [N^2 m^2 s] on {', '.join(joints)} "
             f"(subject {summary['subject']}, horizon {summary['horizon_s'] * 1000:.0f} ms; 'passive' = no correction "
             "needed; every 'recovered' cell confirmed by an exact-contact forward run):", "",
             "| mu \\ latency | " + " | ".join(f"{L * 1000:.0f} ms" for L in lat) + " |",
             "|---|" + "---|" * len(lat)]
    for mu in summary["mu"]:
        lines.append(f"| {mu:.2f} | " + " | ".join(_verdict(_cell(summary, mu, L)) for L in lat) + " |")
    lines += ["", "| mu | latency | verdict | " + " | ".join(f"peak dU {j} [N m] (t)" for j in joints)
              + " | slip at L [cm] | slip max [cm] | detail |", "|---|---|---|" + "---|" * (len(joints) + 3)]
    for mu in summary["mu"]:
        for L in lat:
            c = _cell(summary, mu, L)
            if c["status"] == "missing":   # a study's cell not run yet: in the grid above, no row of figures
                continue
            peaks = " | ".join(_peak(c["peaks"][j], j) for j in joints)
            fwd = c.get("forward") or {}
            lines.append(f"| {mu:.2f} | {L * 1000:.0f} ms | {_status(c)}{' (' + c['reason'] + ')' if c['reason'] else ''}"
                         f" | {peaks} | {_cm(c.get('slip_at_latency_m'))} | {_cm(fwd.get('slip_max_m'))} | "
                         f"{c['detail']} |")
    return "\n".join(lines) + "\n"


def _peak(p: dict, joint: str) -> str:
    if p["peak_abs_Nm"] == 0:
        return "0"
    return f"{p['sign_at_peak'] * p['peak_abs_Nm']:+.0f} ({moment_name(joint, p['sign_at_peak'])}, {p['peak_time_s'] * 1000:.0f} ms)"


def _cm(x: Optional[float]) -> str:
    return "-" if x is None else f"{100 * x:.1f}"


def recovery_figure(path: Path, summary: dict) -> None:
    """Heat maps over mu x latency: effort and each joint's peak |dU|; fall cells marked F (infeasible)
    or ? (solver trouble), passive cells 0."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mus, lat, joints = summary["mu"], summary["latency_s"], summary["joints"]
    panels = [("effort E [N$^2$ m$^2$ s]", lambda c: c["effort_N2m2s"])] + \
             [(f"peak |dU| {j} [N m]", (lambda j: lambda c: c["peaks"][j]["peak_abs_Nm"])(j)) for j in joints]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.8), squeeze=False)
    for ax, (title, value) in zip(axes[0], panels):
        grid = np.full((len(mus), len(lat)), np.nan)
        for i, mu in enumerate(mus):
            for k, L in enumerate(lat):
                c = _cell(summary, mu, L)
                if c["status"] == "recovered":
                    grid[i, k] = value(c)
        im = ax.imshow(np.ma.masked_invalid(grid), origin="upper", aspect="auto", cmap="viridis")
        for i, mu in enumerate(mus):
            for k, L in enumerate(lat):
                c = _cell(summary, mu, L)
                text = (f"{grid[i, k]:.0f}" if c["status"] == "recovered" else "-" if c["status"] == "missing"
                        else ("F" if c["reason"] == "infeasible" else "?"))
                ax.text(k, i, text, ha="center", va="center", fontsize=8,
                        color="white" if c["status"] == "recovered" else "red")
        ax.set_xticks(range(len(lat)), [f"{L * 1000:.0f}" for L in lat])
        ax.set_yticks(range(len(mus)), [f"{m:.2f}" for m in mus])
        ax.set_xlabel("latency [ms]")
        ax.set_ylabel("leading-foot mu")
        ax.set_title(title, fontsize=9)
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.suptitle(f"{summary['subject']}: corrective moments that prevent the fall (F = fall, infeasible; "
                 "? = undecided, solver trouble; - = not run)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ------------------------------------------------------------------------------- literature comparison
LITERATURE = {
    "cham_redfern_2001b": "Cham & Redfern (2001b, J. Biomech. 34:1439-45): in slips of 16 subjects the corrective "
                          "reactions began at ~25 % of stance and lasted to ~45 %, i.e. ~190-350 ms after heel contact: "
                          "an increased knee flexion moment and hip extensor activity of the leading leg, the ankle "
                          "passive (no net moment) in falls; knee flexion and forward shank rotation pulled the foot back",
    "brady_2000": "Brady, Pavol, Owings & Grabiner (2000, J. Biomech. 33:803-8): slips beyond the 'generally accepted "
                  "limits' of 10 cm and 50 cm/s of the slipping foot can still be recovered; foot displacement, not its "
                  "velocity, predicted the outcome",
    "yang_2009": "Yang, Bhatt & Pai (2009, J. Biomech. 42:1903-8): stability (CoM state vs base of support) together "
                 "with limb support (hip descent) predicted slip falls",
}


def _recovered_ocp(summary: dict) -> list:
    return [c for c in summary["cells"] if c["status"] == "recovered" and c["method"] == "ocp"]


def _signs(summary: dict) -> dict:
    """Per joint: how many solved corrections have each sign at their peak, and peak times after L."""
    out = {}
    for j in summary["joints"]:
        cells = _recovered_ocp(summary)
        signs = [c["peaks"][j]["sign_at_peak"] for c in cells if c["peaks"][j]["peak_abs_Nm"] > 1.0]
        delays = [c["peaks"][j]["peak_time_s"] - c["latency_s"] for c in cells if c["peaks"][j]["peak_abs_Nm"] > 1.0]
        means = [np.sign(c["peaks"][j]["mean_Nm"]) for c in cells if c["peaks"][j]["peak_abs_Nm"] > 1.0]
        out[j] = {"negative": signs.count(-1), "positive": signs.count(1), "n": len(signs),
                  "mean_negative": int(sum(m < 0 for m in means)),
                  "peak_delay_s": (min(delays), max(delays)) if delays else None}
    return out


def _latency_limits(summary: dict) -> dict:
    """Per mu: the latencies recovered and the longest one."""
    out = {}
    for mu in summary["mu"]:
        ok = [L for L in summary["latency_s"] if _cell(summary, mu, L)["status"] == "recovered"]
        out[mu] = ok
    return out


def _slip_limits(summary: dict) -> dict:
    """Slip (extra heel travel) and its velocity at the reaction onset: the largest still recovered, the
    smallest that fell (infeasible only; solver trouble proves nothing)."""
    rec = [c for c in summary["cells"] if c["status"] == "recovered" and c["method"] == "ocp"]
    fall = [c for c in summary["cells"] if c["reason"] == "infeasible"]

    def pick(cells, key, fn):
        vals = [c.get(key) for c in cells if c.get(key) is not None]
        return fn(vals) if vals else None

    return {"recovered_max_slip_at_L_m": pick(rec, "slip_at_latency_m", max),
            "recovered_max_velocity_at_L_m_s": pick(rec, "slip_velocity_at_latency_m_s", max),
            "fall_min_slip_at_L_m": pick(fall, "slip_at_latency_m", min),
            "fall_min_velocity_at_L_m_s": pick(fall, "slip_velocity_at_latency_m_s", min)}


def recovery_markdown(summary: dict, figure: Optional[str] = "recovery_map.png") -> str:
    """The 'beyond the paper' section: setup, map (``figure``: the heat map's path relative to the
    markdown file, None for none), and the comparison with the literature."""
    cr = summary["criterion"]
    n = summary["counts"]
    lines = ["## Beyond the paper: how much corrective moment, and how soon, prevents the fall", "",
             f"Subject **{summary['subject']}** (leading leg {summary['leading_leg']}), dry run `{summary['run']}`, "
             f"critical mu (passive sweep) {summary.get('critical_mu')}. Up to the reaction latency L the model is "
             "driven by the dry moments (exact contact); from L on, corrective moments dU on "
             f"{', '.join(summary['joints'])} (piecewise linear on the 10 ms node grid, dU(L) = 0, |dU| <= "
             f"{cr['bound_Nm']:.0f} N m) are added. Least effort E = int sum dU^2 dt subject to the no-fall criterion, "
             "each part relative to the dry replay (mu = 1, same moments) at the same instant: heel slip <= "
             f"{cr['slip_max_m'] * 100:.0f} cm and pelvis drop <= {cr['pelvis_drop_max_m'] * 100:.0f} cm all along, "
             f"and at the horizon ({summary['horizon_s'] * 1000:.0f} ms; {summary['beyond_window']}) the forward heel "
             f"slip velocity (mean over the last 20 ms) <= {cr['slip_velocity_max_m_s']:.2f} m/s and the extrapolated CoM (Hof 2005) relative to the "
             f"leading heel no more than {cr['xcom_margin_m'] * 100:.0f} cm behind the dry step's; joints within their "
             "ranges. Collocation (smoothed friction, Radau IIA, IPOPT) aims at "
             f"{cr['collocation_margin'] * 100:.0f} % of each limit; **every verdict is an exact-contact forward run**.",
             "", f"Cells: {n['recovered']} recovered, {n['fall_infeasible']} fall (infeasible), "
             f"{undecided(n)} undecided (solver trouble: no proof either way)"
             + (f", {n['missing']} not run yet" if n.get("missing") else "") + ".", "",
             recovery_table(summary)]
    if summary.get("source") == "slipocp study":
        lines[-1:-1] = [f"Produced through `slipocp study` (folder `{summary['study']}`, dry task "
                        f"{summary.get('dry_status')}): one task per cell, each cell's verdict read from its "
                        "result.json.", ""]
    if figure:
        lines += [f"![recovery map: effort and peak corrective moments]({figure})", ""]
    lines += ["### Comparison with the literature", ""]
    lines += _comparison(summary)
    ocp = _recovered_ocp(summary)
    ub = sum(bool(c.get("effort_upper_bound")) for c in ocp)
    refined = sum(bool(c.get("refined")) for c in summary["cells"])
    lines += ["", f"Solver budget: {ub} of the {len(ocp)} solved corrections stopped at IPOPT's iteration limit "
              f"(recovery.max_iter {summary['criterion'].get('max_iter')} per attempt, {summary['criterion'].get('retries')} "
              f"retry; {refined} cells refined with more iterations), so their effort is an upper bound of the least "
              "one; 'undecided (solver trouble)' cells are neither recovered nor proven falls."]
    lines += ["", "Caveats: the criterion and its thresholds are ours (motivated above), not a validated fall "
              "predictor; only the listed joints correct (no recovery step of the trailing leg, no arms); beyond "
              "the 190 ms data window the dry moments are held, so the last 110 ms are a model continuation; "
              "the effort is the least one only where IPOPT converged (cells marked 'upper bound' are feasible "
              "corrections found at the iteration limit), and even then only locally: the recovery NLP is not "
              "convex, so an effort is the least IPOPT found from its start, not a proven global minimum; "
              "a 'fall (infeasible)' from IPOPT's Infeasible_Problem_Detected is likewise a local certificate, "
              "while 'already broken before the reaction starts' is exact.", ""]
    return "\n".join(lines)


def _comparison(summary: dict) -> list:
    lines = []
    signs = _signs(summary)
    hip = next((j for j in summary["joints"] if j.startswith("hip")), None)
    knee = next((j for j in summary["joints"] if j.startswith("knee")), None)
    lines.append(f"* **Signs** - {LITERATURE['cham_redfern_2001b']}. Here, of the solved corrections:")
    for j, s in signs.items():
        if s["n"]:
            d = s["peak_delay_s"]
            lines.append(f"  {j}: {s['negative']} of {s['n']} peak as {moment_name(j, -1)}, {s['positive']} as "
                         f"{moment_name(j, 1)} ({s['mean_negative']} of {s['n']} are {moment_name(j, -1)} on average "
                         f"over the correction); peak {d[0] * 1000:.0f}-{d[1] * 1000:.0f} ms after L.")
        else:
            lines.append(f"  {j}: no solved correction to judge.")
    agree = [f"{moment_name(j, -1)}" for j in (hip, knee) if j and signs[j]["n"] and signs[j]["negative"] > signs[j]["n"] / 2]
    lines.append(f"  Agreement with Cham & Redfern's knee flexion + hip extension: "
                 f"{'yes for ' + ' and '.join(agree) if agree else 'no'}"
                 f"{'' if len(agree) == 2 else ' (not for both joints)'}.")
    lim = _latency_limits(summary)
    crit = summary.get("critical_mu")
    lines.append("* **Latency** - recovered latencies per mu: " + "; ".join(
        f"mu {mu:.2f}: {', '.join(f'{L * 1000:.0f}' for L in ok) + ' ms' if ok else 'none'}" for mu, ok in lim.items())
        + ". A human reaction of 150-200 ms (Cham & Redfern's onset ~190 ms) "
        + _human(lim) + f" (critical mu {crit}).")
    s = _slip_limits(summary)
    lines.append(f"* **Slip at the reaction onset** - {LITERATURE['brady_2000']}. Here the largest extra heel travel "
                 f"at L that was still recovered is {_cm(s['recovered_max_slip_at_L_m'])} cm (extra heel velocity "
                 f"{_ms(s['recovered_max_velocity_at_L_m_s'])} m/s); the smallest at which the fall was infeasible "
                 f"to prevent is {_cm(s['fall_min_slip_at_L_m'])} cm ({_ms(s['fall_min_velocity_at_L_m_s'])} m/s).")
    lines.append(f"* **Balance** - {LITERATURE['yang_2009']}; our criterion uses the same two ingredients (extrapolated "
                 "CoM vs the leading foot, pelvis descent).")
    return lines


def _human(lim: dict) -> str:
    ok = [mu for mu, Ls in lim.items() if any(0.15 - 1e-9 <= L <= 0.20 + 1e-9 for L in Ls)]
    if not ok:
        return "allows recovery at none of the mu values of the map"
    return f"allows recovery down to mu = {min(ok):.2f} on this map"


def _ms(x: Optional[float]) -> str:
    return "-" if x is None else f"{x:.2f}"
