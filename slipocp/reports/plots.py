"""Figures in the paper's style (Figs. 3-8).  Plots read arrays and write PNGs; they never solve.

Angles are plotted in degrees, knee *flexion* as -knee_angle (CONVENTIONS), time in ms after heel
contact of the leading leg.  matplotlib runs with the non-interactive Agg backend, imported on the
first figure (:func:`pyplot`): a run imports this module at once, and only the process that draws
pays for matplotlib (the sweep's figure helper, :mod:`slipocp.results.figure_worker`).
"""
from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from slipocp.conventions import FEET, SIDE_NAME, other


def pyplot():
    """matplotlib.pyplot on the Agg backend (imported once, on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


EXP = dict(color="k", marker="D", ms=4, ls="none", mfc="white", label="experiment")
SIM = dict(color="tab:red", marker="s", ms=3.5, lw=1.2, label="simulation")


def _title(ax, text: str, fontsize: float) -> None:
    """An axes title that :func:`_finish` wraps to the figure's width (a long subject name once ran
    off the right edge: tight_layout makes room for more lines, never for a longer one)."""
    ax.set_title(text, fontsize=fontsize)
    ax.title._slipocp_text = text


def _fit_titles(fig) -> bool:
    """Re-wrap every title made by :func:`_title` until it fits inside the figure; True if any changed."""
    changed = False
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        text = getattr(ax.title, "_slipocp_text", None)
        if not text:
            continue
        for width in range(len(text), 9, -2):
            ax.title.set_text(textwrap.fill(text, width))
            box = ax.title.get_window_extent(renderer)
            if box.x0 >= 2 and box.x1 <= fig.bbox.width - 2:
                break
        changed = changed or ax.title.get_text() != text
    return changed


def _finish(fig, path: Path) -> Path:
    plt = pyplot()
    fig.tight_layout()
    if _fit_titles(fig):
        fig.tight_layout()
        _fit_titles(fig)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path


def _panel_labels(leg: str) -> list[tuple[str, str, float]]:
    side = SIDE_NAME[leg]
    return [
        (f"hip_flexion_{leg}", f"{side} hip flexion (deg)", 1.0),
        (f"knee_flexion_{leg}", f"{side} knee flexion (deg)", 1.0),
        (f"shear_{leg}", f"{side} shear GRF (N)", 1.0),
        (f"normal_{leg}", f"{side} normal GRF (N)", 1.0),
    ]


def _hip_knee_panels(leg: str, keys=("hip_flexion", "knee_flexion"),
                     labels=("hip flexion (deg)", "knee flexion (deg)"), size=(4.6, 5.5)):
    """Two stacked panels (leading hip, leading knee) sharing the time axis: fig, [(ax, key, label)]."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=size, sharex=True)
    return fig, [(ax, f"{k}_{leg}", lab) for ax, k, lab in zip(axes, keys, labels)]


def _finish_panels(fig, panels, path: Path, title: str, legend_size: float = 8, ncol: int = 1) -> Path:
    for ax, _, label in panels:
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    panels[0][0].legend(fontsize=legend_size, frameon=False, ncol=ncol)
    panels[-1][0].set_xlabel("time after heel contact (ms)")
    if title:
        _title(panels[0][0], title, 9)
    return _finish(fig, path)


def tracking_figure(path: Path, leg: str, t_exp: np.ndarray, exp: Mapping[str, np.ndarray],
                    t_sim: np.ndarray, sim: Mapping[str, np.ndarray], title: str = "",
                    t_mark: Optional[np.ndarray] = None, sim_mark: Optional[Mapping[str, np.ndarray]] = None,
                    raw: Optional[Mapping[str, tuple]] = None) -> Path:
    """Paper Fig. 3 / Fig. 8: leading-leg hip and knee flexion, shear and normal GRF, experiment
    (diamonds) vs simulation (line, squares at the data times).  Channel keys: ``hip_flexion_l``,
    ``knee_flexion_l`` (degrees, = -knee_angle), ``shear_l``, ``normal_l`` (N).  ``raw``: key ->
    (t, values) of the measured samples themselves (grey dots); the diamonds are then labelled as
    the smoothed targets they are."""
    plt = pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(4.2, 8.0), sharex=True)
    for ax, (key, label, _) in zip(axes, _panel_labels(leg)):
        if raw is not None and key in raw:
            t_raw, y_raw = raw[key]
            ax.plot(np.asarray(t_raw) * 1e3, y_raw, color="0.55", marker=".", ms=2.5, ls="none",
                    label="experiment (raw samples)")
        ax.plot(np.asarray(t_sim) * 1e3, sim[key], color=SIM["color"], lw=SIM["lw"])
        if t_mark is not None and sim_mark is not None:
            ax.plot(np.asarray(t_mark) * 1e3, sim_mark[key], color=SIM["color"], marker="s", ms=3.5, ls="none",
                    label="simulation")
        ax.plot(np.asarray(t_exp) * 1e3, exp[key], **(EXP if raw is None else {**EXP, "label": "smoothed target"}))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, frameon=False)
    axes[-1].set_xlabel("time after heel contact (ms)")
    if title:
        _title(axes[0], title, 10)
    return _finish(fig, path)


def rcof_figure(path: Path, t_exp, rcof_exp, t_sim, rcof_sim, peak_exp: float, peak_sim: float,
                title: str = "", t_exp_fine=None, rcof_exp_fine=None, peak_exp_time_s: Optional[float] = None,
                peak_sim_time_s: Optional[float] = None) -> Path:
    """Paper Fig. 4: required coefficient of friction, experiment vs simulation, with the peaks.

    The peaks are taken from the smoothed curves at 1 kHz, so a peak can fall between the 100 Hz
    samples: the smoothed experimental curve (``t_exp_fine``, ``rcof_exp_fine``) is drawn under the
    sample markers and each peak is marked where it is (``*_time_s``), so the legend's numbers are
    on the figure."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.0, 3.2))
    ax.plot(np.asarray(t_sim) * 1e3, rcof_sim, color=SIM["color"], lw=1.2, label=f"simulation (peak {peak_sim:.3f})")
    if t_exp_fine is not None and rcof_exp_fine is not None:
        ax.plot(np.asarray(t_exp_fine) * 1e3, rcof_exp_fine, color="k", lw=0.8,
                label=f"experiment, smoothed (peak {peak_exp:.3f})")
        ax.plot(np.asarray(t_exp) * 1e3, rcof_exp, **{**EXP, "label": "experiment, 100 Hz samples"})
    else:
        ax.plot(np.asarray(t_exp) * 1e3, rcof_exp, **{**EXP, "label": f"experiment (peak {peak_exp:.3f})"})
    for t_pk, pk, color in ((peak_exp_time_s, peak_exp, "k"), (peak_sim_time_s, peak_sim, SIM["color"])):
        if t_pk is not None and np.isfinite(t_pk) and np.isfinite(pk):
            ax.plot([t_pk * 1e3], [pk], marker="*", ms=9, color=color, ls="none")
    ax.set_xlabel("time after heel contact (ms)")
    ax.set_ylabel("RCOF = |shear| / normal")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, frameon=False)
    if title:
        _title(ax, title, 10)
    return _finish(fig, path)


def slip_family_figure(path: Path, leg: str, t: np.ndarray, dry: Mapping[str, np.ndarray],
                       trials: Sequence[tuple[float, Mapping[str, np.ndarray]]], critical_mu: Optional[float],
                       onsets: Optional[Mapping[float, Mapping[str, float]]] = None, title: str = "",
                       lifted: Optional[set] = None) -> Path:
    """Paper Fig. 5: leading hip and knee flexion for a family of mu with the dry curve (dash-dot);
    arrows mark divergence onsets when given; trials whose leading foot left the floor (``lifted``)
    are dashed and labelled "lift"."""
    plt = pyplot()
    fig, panels = _hip_knee_panels(leg, size=(4.6, 6.0))
    cmap = plt.get_cmap("viridis")
    mus = [mu for mu, _ in trials]
    lo, hi = (min(mus), max(mus)) if mus else (0, 1)
    for ax, key, _ in panels:
        arrows = []
        for mu, tr in trials:
            c = cmap((mu - lo) / (hi - lo + 1e-12))
            lift = bool(lifted) and mu in lifted
            ax.plot(np.asarray(t) * 1e3, tr[key], color=c, lw=1.0, ls="--" if lift else "-",
                    label=f"mu = {mu:.2f}" + (" (lift)" if lift else ""))
            if onsets and mu in onsets and np.isfinite(onsets[mu].get(key, np.nan)):
                t_on = onsets[mu][key]
                arrows.append((t_on, float(np.interp(t_on, t, tr[key])), c))
        ax.plot(np.asarray(t) * 1e3, dry[key], "k-.", lw=1.5, label="dry")
        _onset_arrows(ax, arrows)
    ttl = title + (f"  (critical mu = {critical_mu:.2f})" if critical_mu is not None else "")
    return _finish_panels(fig, panels, path, ttl.strip(), legend_size=6, ncol=2)


def _onset_arrows(ax, arrows) -> None:
    """Downward arrows onto the curves at the onsets, a fixed fraction of the panel tall: the axes grow
    to hold them (a fixed +6 deg once pointed from above the axes, through the title)."""
    if not arrows:
        return
    bottom, top = ax.get_ylim()
    length = 0.12 * (top - bottom)
    ax.set_ylim(bottom, max(top, max(y for _, y, _ in arrows) + 1.1 * length))
    for t_on, y, c in arrows:
        ax.annotate("", xy=(t_on * 1e3, y), xytext=(t_on * 1e3, y + length),
                    arrowprops=dict(arrowstyle="->", color=c, lw=0.8), annotation_clip=True)


def heel_slip_figure(path: Path, t: np.ndarray, trials: Sequence[tuple[float, np.ndarray]], title: str = "") -> Path:
    """Heel slip distance of the leading foot vs time for a family of mu."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.0, 3.2))
    cmap = plt.get_cmap("viridis")
    mus = [mu for mu, _ in trials]
    lo, hi = (min(mus), max(mus)) if mus else (0, 1)
    for mu, slip in trials:
        ax.plot(np.asarray(t) * 1e3, np.asarray(slip) * 100, color=cmap((mu - lo) / (hi - lo + 1e-12)), lw=1.0,
                label=f"mu = {mu:.2f}")
    ax.set_xlabel("time after heel contact (ms)")
    ax.set_ylabel("heel slip (cm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, frameon=False, ncol=2)
    if title:
        _title(ax, title, 10)
    return _finish(fig, path)


def experimental_slip_figure(path: Path, leg: str, t_exp, exp: Mapping[str, np.ndarray], t_sim,
                             sim: Mapping[str, np.ndarray], mu: float, title: str = "") -> Path:
    """Paper Fig. 6: experimental slip (dash-dot) vs the simulated slip at a given mu."""
    fig, panels = _hip_knee_panels(leg)
    for ax, key, _ in panels:
        ax.plot(np.asarray(t_exp) * 1e3, exp[key], "k-.", lw=1.5, label="experimental slip")
        ax.plot(np.asarray(t_sim) * 1e3, sim[key], color="tab:red", lw=1.2, label=f"simulated slip, mu = {mu:.2f}")
    return _finish_panels(fig, panels, path, title)


def moments_figure(path: Path, leg: str, t: np.ndarray, sets: Mapping[str, Mapping[str, np.ndarray]],
                   title: str = "") -> Path:
    """Paper Fig. 7 style: leading hip and knee moments of several moment sets (e.g. IPOPT vs swarm)."""
    fig, panels = _hip_knee_panels(leg, keys=("hip_flexion", "knee_angle"),
                                   labels=("hip flexion moment (N m)", "knee moment (N m, + extension)"))
    styles = ["-", "--", "-.", ":"]
    for ax, key, _ in panels:
        for k, (name, moments) in enumerate(sets.items()):
            ax.plot(np.asarray(t) * 1e3, moments[key], styles[k % 4], lw=1.3, label=name)
    return _finish_panels(fig, panels, path, title)


def cost_history_figure(path: Path, histories: Mapping[str, tuple[np.ndarray, np.ndarray]], title: str = "") -> Path:
    """Cost vs wall time for several optimisers on one log plot."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.0, 3.4))
    for name, (t, cost) in histories.items():
        ax.semilogy(np.maximum(np.asarray(t), 1e-3), cost, lw=1.3, label=name)
    ax.set_xscale("log")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("cost (eq. 3, same evaluation)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, frameon=False)
    if title:
        _title(ax, title, 10)
    return _finish(fig, path)


def cop_figure(path: Path, t: np.ndarray, cop_sim: np.ndarray, normal_sim: np.ndarray, cop_exp: np.ndarray,
               normal_exp: np.ndarray, threshold_N: float, leg: str, errors: Mapping[str, Mapping] = None,
               title: str = "", raw: Optional[tuple] = None, no_cop: Sequence[str] = ()) -> Path:
    """Centre of pressure x (cm, overground frame) of both feet, model vs force plate, leading foot
    on top, each drawn only where that foot carries more than ``threshold_N`` (the CoP error's gate).
    cop_* (2, n) [m], normal_* (2, n) [N], ordered (l, r).  ``raw``: (t (m,), cop_x (2, m), normal
    (2, m)) of the plate's own samples (dots; ``errors`` are computed against them).  A foot in
    ``no_cop`` (its file has no CoP) gets no plate curve at all, only the model's and a note."""
    plt = pyplot()
    side = SIDE_NAME
    order = [leg, other(leg)]
    fig, axes = plt.subplots(2, 1, figsize=(4.8, 5.5), sharex=True)
    panels = []
    for ax, s in zip(axes, order):
        k = FEET.index(s)
        ms = np.asarray(t) * 1e3
        exp = np.where(np.nan_to_num(normal_exp[k], nan=-1) > threshold_N, cop_exp[k], np.nan)
        sim = np.where(normal_sim[k] > threshold_N, cop_sim[k], np.nan)
        if s not in no_cop and np.isfinite(exp).any():
            ax.plot(ms, exp * 100, "k-", lw=1.5, label="force plate (smoothed)")
        if raw is not None and s not in no_cop:
            t_raw, cop_raw, normal_raw = raw
            pts = np.where(np.nan_to_num(normal_raw[k], nan=-1) > threshold_N, cop_raw[k], np.nan)
            if np.isfinite(pts).any():
                ax.plot(np.asarray(t_raw) * 1e3, pts * 100, color="0.45", marker=".", ms=2.5, ls="none",
                        label="force plate (raw samples)")
        ax.plot(ms, sim * 100, color="tab:red", lw=1.2, label="model")
        e = (errors or {}).get(s) or {}
        note = (f"RMS {e['rmse_m'] * 100:.1f} cm, max {e['max_abs_m'] * 100:.1f} cm"
                if e.get("rmse_m") is not None else "")
        if s in no_cop:
            note = "no CoP in the file: model only"
        role = "leading" if s == leg else "trailing"
        panels.append((ax, s, f"{side[s]} ({role}) CoP x (cm)"))
        if note:
            ax.text(0.02, 0.04, note, transform=ax.transAxes, fontsize=8)
    return _finish_panels(fig, panels, path, title + f" (normal > {threshold_N:.0f} N)")


def moments_vs_id_figure(path: Path, t: np.ndarray, sim: Mapping[str, np.ndarray], ref: Mapping[str, np.ndarray],
                         leg: str, stats: Mapping[str, Mapping] = None, title: str = "") -> Path:
    """Leading / trailing hip, knee and ankle moments (N m, positive drives the coordinate positive:
    hip flexion, knee extension, ankle dorsiflexion), solved vs inverse dynamics; a joint missing from
    the ID set is drawn without its reference."""
    plt = pyplot()
    trail = other(leg)
    fig, axes = plt.subplots(3, 2, figsize=(8.0, 7.0), sharex=True)
    labels = {"hip_flexion": "hip (N m, + flexion)", "knee_angle": "knee (N m, + extension)",
              "ankle_angle": "ankle (N m, + dorsiflexion)"}
    by_coord = {v["coordinate"]: v for v in (stats or {}).values()}
    ms = np.asarray(t) * 1e3
    for col, (s, role) in enumerate(((leg, "leading"), (trail, "trailing"))):
        for row, joint in enumerate(labels):
            ax, name = axes[row, col], f"{joint}_{s}"
            if name in ref:
                ax.plot(ms, ref[name], "k-", lw=1.5, label="OpenSim ID")
            if name in sim:
                ax.plot(ms, sim[name], color="tab:red", lw=1.2, label="solved (dry)")
            st = by_coord.get(name)
            if st:
                ax.text(0.02, 0.04, f"RMSE {st['rmse_Nm']:.1f} N m", transform=ax.transAxes, fontsize=8)
            ax.set_ylabel(f"{role} {labels[joint]}", fontsize=8)
            ax.grid(alpha=0.3)
        axes[-1, col].set_xlabel("time after heel contact (ms)")
    axes[0, 0].legend(fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=9)
    return _finish(fig, path)
