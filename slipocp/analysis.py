"""Numbers of the paper: tracking errors (§3), RCOF (Fig. 4), slip metrics, critical mu, Table 1.

Everything here takes arrays and returns plain numbers or dicts; no solving, no plotting.
Errors are reported in degrees (rotations) and newtons (GRF), SI elsewhere.
"""
from __future__ import annotations

import math
from typing import Mapping, Optional, Sequence

import numpy as np
from scipy.interpolate import PchipInterpolator

from slipocp.conventions import ACCEPT_MAX, FEET, GRF_CHANNELS, grf_rows, other
from slipocp.data import Window, peak_rcof, rcof


def interpolate(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Rows of ``values`` (m, n) sampled at t_src, evaluated at t (piecewise cubic, C^1)."""

    return PchipInterpolator(t_src, values, axis=1)(t)


#: what each error set is measured against (summary.json ``errors[...]["against"]``)
AGAINST_RAW = ("raw: the input files' own samples inside the window (IK at its rate, GRF at the plate's), "
               "t = file time - heel contact, overground frame; the solution interpolated (PCHIP) there")
AGAINST_SMOOTHED = ("smoothed targets: the tracked splines (smoothed, resampled at resample_hz), as the solver "
                    "sees them - not the measured data")


def tracking_errors(window: Window, rotations: Sequence[str], idx_q: Mapping[str, int],
                    t_sim: np.ndarray, q_sim: np.ndarray, grf_sim: np.ndarray) -> dict:
    """Per-channel RMSE and max |error| against the *smoothed targets* at the resampled times (paper:
    20 points over 0-190 ms) - what the solver tracks, not what was measured (see
    :func:`raw_tracking_errors`).

    q_sim (nq, n) [rad], grf_sim (4, n) [N] on times t_sim.  Returns {channel: {rmse, max_abs,
    max_abs_time_s, samples}} in degrees / newtons, plus group summaries and the paper's acceptance."""
    t = window.times
    q = interpolate(t_sim, q_sim, t)
    g = interpolate(t_sim, grf_sim, t)
    channels = {name: _error(np.degrees(q[idx_q[name]] - window.coordinates[name]), t) for name in rotations}
    for k, ch in enumerate(GRF_CHANNELS):
        side = ch[-1]
        exp = window.grf[side].fx if ch.startswith("shear") else window.grf[side].fy
        channels[ch] = _error(g[k] - exp, t)
    return _error_set(channels, rotations, AGAINST_SMOOTHED)


def raw_tracking_errors(window: Window, rotations: Sequence[str], idx_q: Mapping[str, int],
                        t_sim: np.ndarray, q_sim: np.ndarray, grf_sim: np.ndarray) -> dict:
    """The same errors against the *raw input files*: every IK sample and every force-plate sample
    whose time lies in [0, window_s] after heel contact (file time - ``window.heel_contact_s``), with
    the solution interpolated there (PCHIP, as :func:`tracking_errors`).

    ``window.raw`` holds the files' samples in the overground frame (``to_overground``: only
    pelvis_tx and the CoP x shift with the belt; angles and forces are frame-free), so an angle or a
    force compares as measured.  No smoothing, no resampling: a heel-strike transient or a force the
    spline did not follow (a foot loaded at the first sample, no data before it) counts in full."""
    raw, t0 = window.raw, window.heel_contact_s
    t_ik, ik = _inside(raw.time - t0, window.window_s)
    t_grf, gk = _inside(raw.grf_time - t0, window.window_s)
    q = interpolate(t_sim, q_sim, np.clip(t_ik, t_sim[0], t_sim[-1]))
    g = interpolate(t_sim, grf_sim, np.clip(t_grf, t_sim[0], t_sim[-1]))
    channels = {name: _error(np.degrees(q[idx_q[name]] - raw.coordinates[name][ik]), t_ik) for name in rotations}
    for k, ch in enumerate(GRF_CHANNELS):
        f = raw.grf[ch[-1]]
        exp = (f.fx if ch.startswith("shear") else f.fy)[gk]
        channels[ch] = _error(g[k] - exp, t_grf)
    out = _error_set(channels, rotations, AGAINST_RAW)
    out["files"] = {"ik": str(window.ik_file), "grf": str(window.grf_file),
                    "ik_samples": int(ik.sum()), "grf_samples": int(gk.sum())}
    return out


def raw_window(window: Window) -> dict:
    """The raw samples inside [0, window_s]: IK times and GRF times [s since heel contact], the
    GRF rows (4, n) [N] in GRF_CHANNELS order and each foot's CoP x (2, n) [m] (overground, NaN where
    the plate is unloaded or the file has no CoP)."""
    raw, t0 = window.raw, window.heel_contact_s
    t_ik, ik = _inside(raw.time - t0, window.window_s)
    t_grf, gk = _inside(raw.grf_time - t0, window.window_s)
    grf = np.vstack([x[gk] for side in FEET for x in (raw.grf[side].fx, raw.grf[side].fy)])
    return {"t_ik": t_ik, "ik_index": ik, "t_grf": t_grf, "grf_index": gk, "grf": grf,
            "cop_x": np.vstack([raw.grf[side].cop_x[gk] for side in FEET]),
            "coordinates": {n: v[ik] for n, v in raw.coordinates.items()}}


def _inside(t: np.ndarray, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    keep = (t >= -1e-9) & (t <= t_end + 1e-9)
    return np.asarray(t[keep], float), keep


def _error(e: np.ndarray, t: np.ndarray) -> dict:
    e = np.asarray(e, float)
    k = int(np.argmax(np.abs(e)))
    return {"rmse": float(np.sqrt(np.mean(e ** 2))), "max_abs": float(abs(e[k])), "max_abs_time_s": float(t[k]),
            "samples": int(e.size)}


def _error_set(channels: dict, rotations: Sequence[str], against: str) -> dict:
    """{against, channels, summary (worst channel per group), paper_acceptance (max errors)}."""
    out: dict = {"against": against, "channels": channels}
    ch = channels
    rot = [ch[n] for n in rotations]
    shear = [ch[c] for c in GRF_CHANNELS if c.startswith("shear")]
    normal = [ch[c] for c in GRF_CHANNELS if c.startswith("normal")]
    out["summary"] = {
        "rotation_rmse_deg_max": max(c["rmse"] for c in rot),
        "rotation_rmse_deg_all": float(np.sqrt(np.mean([c["rmse"] ** 2 for c in rot]))),
        "rotation_max_abs_deg": max(c["max_abs"] for c in rot),
        "shear_rmse_N_max": max(c["rmse"] for c in shear),
        "normal_rmse_N_max": max(c["rmse"] for c in normal),
        "shear_max_abs_N": max(c["max_abs"] for c in shear),
        "normal_max_abs_N": max(c["max_abs"] for c in normal),
    }
    s = out["summary"]
    out["paper_acceptance"] = {
        "rotation_max_abs_below_10deg": s["rotation_max_abs_deg"] < ACCEPT_MAX["rotation_deg"],
        "shear_max_abs_below_25N": s["shear_max_abs_N"] < ACCEPT_MAX["shear_N"],
        "normal_max_abs_below_100N": s["normal_max_abs_N"] < ACCEPT_MAX["normal_N"],
    }
    out["paper_acceptance"]["all"] = all(out["paper_acceptance"].values())
    return out


def rcof_series(grf: np.ndarray, side: str, threshold: float = 50.0) -> np.ndarray:
    """RCOF(t) of one foot from grf (4, n): |shear| / normal where normal > threshold, else NaN."""
    shear, normal = grf_rows(side)
    return rcof(grf[shear], grf[normal], threshold)


def peak_rcof_sim(t: np.ndarray, grf: np.ndarray, side: str, threshold: float = 50.0) -> tuple[float, float]:
    shear, normal = grf_rows(side)
    return peak_rcof(t, grf[shear], grf[normal], threshold)


def braking_peak_rcof(t: np.ndarray, fx: np.ndarray, fy: np.ndarray, min_normal_N: float) -> tuple[float, float]:
    """(peak RCOF, its time [s]) over the *braking phase*: samples with posterior shear on the foot
    (fx < 0, x anterior) and normal force fy > ``min_normal_N`` [N] (e.g. 10 % of body weight);
    (nan, nan) if there is none.  Unlike :func:`peak_rcof_sim` this ignores the contact-onset
    transient (anterior shear over a small normal force), which the slip does not act against."""
    fx, fy, t = (np.asarray(a, float) for a in (fx, fy, t))
    ok = (fx < 0) & (fy > min_normal_N)
    if not np.any(ok):
        return float("nan"), float("nan")
    r = np.where(ok, np.abs(fx) / np.where(ok, fy, 1.0), -np.inf)
    i = int(np.argmax(r))
    return float(r[i]), float(t[i])


def rms_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(math.degrees(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2))))


def max_abs_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(math.degrees(np.max(np.abs(np.asarray(a) - np.asarray(b)))))


def consistency(t_a: np.ndarray, q_a: np.ndarray, t_b: np.ndarray, q_b: np.ndarray,
                names: Sequence[str], idx_q: Mapping[str, int]) -> dict:
    """RMS difference [deg] per joint between two trajectories (b resampled on a's times)."""
    qb = interpolate(t_b, q_b, t_a)
    return {n: rms_deg(q_a[idx_q[n]], qb[idx_q[n]]) for n in names}


def moment_smoothness(u: np.ndarray, dt: float) -> float:
    """Mean squared second difference of the moment nodes [(N m / s^2)^2], lower is smoother."""
    d2 = np.diff(u, 2, axis=1) / dt ** 2
    return float(np.mean(d2 ** 2))


def optional(x: Optional[float]) -> Optional[float]:
    return None if x is None or not np.isfinite(x) else float(x)


# ------------------------------------------------------------------------------------ slip trials
def heel_point(plant, side: str):
    """(joint id, local point (3,)) of the leading foot's heel: the rear-most contact element."""
    foot = plant.feet[side]
    rear = [k for k in range(len(foot.joint_ids)) if foot.joint_ids[k] == plant.pm.joint_of[f"calcn_{side}"]]
    k = min(rear, key=lambda i: foot.local_points[0, i])
    return int(foot.joint_ids[k]), foot.local_points[:, k].copy()


def slip_metrics(t: np.ndarray, q: np.ndarray, q_dry: np.ndarray, heel_x: np.ndarray, heel_x_dry: np.ndarray,
                 heel_vx: np.ndarray, heel_vx_dry: np.ndarray, idx_q: Mapping[str, int], leg: str,
                 onset_deg: float) -> dict:
    """Per-trial deviation from dry over the window (paper §3, Table 1, Fig. 5).

    Leading hip and knee: RMSE and max |difference| [deg]; divergence onset: first time the
    |difference| exceeds ``onset_deg`` (NaN if never); heel slip: the leading heel's extra forward
    displacement vs dry (max, and at the end) [m] and the peak of its extra forward velocity [m/s]."""
    out = {}
    for joint in (f"hip_flexion_{leg}", f"knee_angle_{leg}"):
        d = np.degrees(q[idx_q[joint]] - q_dry[idx_q[joint]])
        above = np.flatnonzero(np.abs(d) > onset_deg)
        key = joint.split("_")[0]
        out[f"{key}_rmse_deg"] = float(np.sqrt(np.mean(d ** 2)))
        out[f"{key}_max_abs_deg"] = float(np.max(np.abs(d)))
        out[f"{key}_onset_s"] = float(t[above[0]]) if above.size else float("nan")
        out[f"{key}_diff_end_deg"] = float(d[-1])
    slip = heel_x - heel_x_dry
    out["heel_slip_max_m"] = float(np.max(slip))
    out["heel_slip_end_m"] = float(slip[-1])
    out["heel_slip_velocity_peak_m_s"] = float(np.max(heel_vx - heel_vx_dry))
    return out


#: leading-foot normal force [N] below which the foot counts as off the floor (slip realism)
LIFT_THRESHOLD_N = 10.0
#: ... after its normal force first exceeded this [N] (contact established; CONVENTIONS' RCOF threshold)
LOADED_N = 50.0


def slip_realism(t: np.ndarray, q: np.ndarray, grf: np.ndarray, idx_q: Mapping[str, int], leg: str,
                 lift_threshold_N: float = LIFT_THRESHOLD_N, loaded_N: float = LOADED_N) -> dict:
    """Is a slip trial still a slip?  Minimum total vertical GRF (and its time), whether the leading
    foot left the floor after contact (its normal force first above ``loaded_N``, contact
    established, then below ``lift_threshold_N``: the heel travel is then "lift", not "slip"), and
    the leading knee's maximum extension max(knee_angle) [deg] (positive = hyperextension).
    grf (4, n) [N]."""
    total = grf[1] + grf[3]
    normal = grf[grf_rows(leg)[1]]
    i = int(np.argmin(total))
    on = np.flatnonzero(normal > max(loaded_N, lift_threshold_N))
    lift_s, min_after = float("nan"), float("nan")
    if on.size:
        after = normal[on[0]:]
        falling = np.flatnonzero(np.diff(after) < 0)     # past the loading ramp: from its first peak on
        min_after = float(np.min(after[falling[0]:] if falling.size else after[-1:]))
        below = np.flatnonzero(after < lift_threshold_N)
        if below.size:
            lift_s = float(t[on[0] + below[0]])
    return {"min_total_vertical_grf_N": float(total[i]), "min_total_vertical_grf_s": float(t[i]),
            "leading_normal_min_after_contact_N": min_after,   # after the first peak of the loading ramp
            "leading_foot_lifted": bool(np.isfinite(lift_s)), "leading_foot_lift_s": lift_s,
            "heel_travel": "lift" if np.isfinite(lift_s) else "slip",
            "knee_max_extension_deg": float(np.degrees(np.max(q[idx_q[f"knee_angle_{leg}"]])))}


def critical_mu(mus: Sequence[float], knee_rmse: Sequence[float], threshold_deg: float,
                slid: Optional[Sequence[bool]] = None) -> Optional[float]:
    """The largest mu whose trial deviates *substantially* from dry: leading-knee RMSE over
    0-190 ms above ``threshold_deg`` - and, with ``slid`` (one flag per trial), whose leading heel
    actually slid (:func:`heel_slid`).

    Why the knee RMSE and 5 deg: the paper's Table 1 separates its trials exactly there - knee RMSE
    2.8 / 3.1 deg for mu at or above the boundary ("only a minor deviation") against 7.4 / 7.3 deg
    below it ("substantially different"), and the knee diverges first (Fig. 5); 5 deg lies between
    the two groups of both subjects.  Why also the slide: the knee can deviate without a slip - on a
    trial whose RCOF exceeds 1 at its first sample the knee RMSE passed 5 deg at mu 0.83 while the
    heel moved 0.31 cm (issue 28); a critical mu of a *slip* study has to be a slip."""
    flags = [True] * len(mus) if slid is None else list(slid)
    bad = [mu for mu, r, s in zip(mus, knee_rmse, flags) if np.isfinite(r) and r > threshold_deg and s]
    return max(bad) if bad else None


def heel_slip_on_floor(t: np.ndarray, heel_x: np.ndarray, heel_x_dry: np.ndarray, lift_s: float,
                       normal: Optional[np.ndarray] = None, lift_threshold_N: float = LIFT_THRESHOLD_N) -> float:
    """The leading heel's largest extra forward travel vs the dry replay [m] while the foot is on the
    floor.  With the foot's normal force ``normal`` (n,) [N]: the extra travel accumulated only between
    consecutive samples that both carry more than ``lift_threshold_N`` - a bounce of a few ms at heel
    strike (the foot unloaded, then sliding 8 cm: the right window with the knee stop at 0 deg) does
    not end the slide, and travel in the air never counts.  Without it: before ``lift_s`` (NaN = it
    never lifted: the whole window).  Travel after a lift is in the air, not a slide (:func:`slip_realism`)."""
    t, d = np.asarray(t, float), np.asarray(heel_x, float) - np.asarray(heel_x_dry, float)
    if normal is not None:
        on = np.asarray(normal, float) > lift_threshold_N
        steps = np.diff(d) * (on[1:] & on[:-1])
        return float(max(0.0, np.max(np.cumsum(steps)))) if steps.size else 0.0
    on = t < lift_s if np.isfinite(lift_s) else np.ones(t.shape, bool)
    return float(np.max(d[on])) if on.any() else 0.0


def heel_slid(row: Mapping, threshold_m: float) -> bool:
    """Whether a successful trial row's leading heel slid more than ``threshold_m`` beyond the dry
    replay while on the floor (``heel_slip_on_floor_m``: before any lift - a slip that ends with the
    foot off the floor still slid); rows without it (sweeps before issue 28) count only when the foot
    never lifted.  The slip-onset rule of :func:`slip_onset_mu`."""
    if not row.get("success"):
        return False
    slide = row.get("heel_slip_on_floor_m")
    if slide is None:
        slide = None if row.get("leading_foot_lifted") else row.get("heel_slip_max_m")
    return slide is not None and np.isfinite(slide) and slide > threshold_m


def critical_mu_of_trials(rows: Sequence[dict], threshold_deg: float,
                          heel_slip_m: Optional[float] = None) -> Optional[float]:
    """:func:`critical_mu` over a sweep's trial rows (``mu``, ``success``, ``knee_rmse_deg``,
    ``heel_slip_max_m``, ``leading_foot_lifted``), failed trials left out: the one place a sweep and
    a comparison compute the critical mu.  ``heel_slip_m`` (default :data:`SLIP_ONSET_M`): a trial
    counts only when its heel slid more than this (:func:`heel_slid`); 0 = the knee criterion alone."""
    heel_slip_m = SLIP_ONSET_M if heel_slip_m is None else heel_slip_m
    ok = [r for r in rows if r.get("success")]
    slid = [heel_slid(r, heel_slip_m) for r in ok] if heel_slip_m > 0 else None
    return critical_mu([r["mu"] for r in ok], [r["knee_rmse_deg"] for r in ok], threshold_deg, slid)


def critical_rule(threshold_deg: float, heel_slip_m: float) -> str:
    """The critical-mu rule in words (sweep.json, Table 1)."""
    knee = f"the largest mu whose leading-knee RMSE vs the dry replay exceeds {threshold_deg:g} deg"
    if heel_slip_m <= 0:
        return knee + " (knee criterion alone)"
    return knee + (f" and whose leading heel slides more than {heel_slip_m * 100:g} cm beyond the dry replay "
                   "while on the floor")


#: extra forward heel travel vs the dry replay [m] that counts as the onset of slipping (slip_onset_mu)
SLIP_ONSET_M = 0.01


def slip_onset_mu(rows: Sequence[dict], threshold_m: float = SLIP_ONSET_M) -> Optional[float]:
    """The largest μ of a sweep's trial rows whose leading heel slides more than ``threshold_m`` beyond
    the dry replay while on the floor (:func:`heel_slid`; successful trials), else None.  Why beside
    the critical μ: the friction demand (peak RCOF) predicts where the heel starts to slide; the
    critical μ's criterion (knee RMSE > x°) is a threshold on the consequence and crosses one or two
    μ steps lower."""
    slid = [r["mu"] for r in rows if heel_slid(r, threshold_m)]
    return max(slid) if slid else None


def slip_onset_vs_rcof(rows: Sequence[dict], rcof: Optional[float]) -> tuple[Optional[float], Optional[float]]:
    """(:func:`slip_onset_mu` of the rows, that μ minus ``rcof``); None where either is unknown."""
    onset = slip_onset_mu(rows)
    return onset, (None if onset is None or rcof is None else onset - rcof)


def table1(mus: Sequence[float], q_trials: Sequence[np.ndarray], q_dry: np.ndarray, idx_q: Mapping[str, int],
           leg: str, critical: Optional[float]) -> dict:
    """Paper Table 1: leading hip and knee RMSE pooled over the trials with mu above the critical
    value (minor deviation) and at or below it (substantial), plus the max |difference| of the
    latter group [deg]."""
    def pooled(group):
        out = {}
        for joint in (f"hip_flexion_{leg}", f"knee_angle_{leg}"):
            if not group:
                out[joint] = {"rmse_deg": None, "max_abs_deg": None}
                continue
            d = np.concatenate([np.degrees(q[idx_q[joint]] - q_dry[idx_q[joint]]) for q in group])
            out[joint] = {"rmse_deg": float(np.sqrt(np.mean(d ** 2))), "max_abs_deg": float(np.max(np.abs(d)))}
        return out

    if critical is None:
        above, below = list(q_trials), []
    else:
        above = [q for mu, q in zip(mus, q_trials) if mu > critical + 1e-9]
        below = [q for mu, q in zip(mus, q_trials) if mu <= critical + 1e-9]
    return {"critical_mu": critical, "n_above": len(above), "n_below": len(below),
            "above": pooled(above), "below": pooled(below)}


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation of the finite pairs: Pearson's r of the ranks, ties given their
    average rank - what ``scipy.stats.spearmanr`` computes (``tests/test_analysis_spearman.py``
    checks it to 1e-12), written out because importing scipy.stats takes ~1 s, a third of a
    sweep command's budget (issue 15)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    rx, ry = _average_ranks(x[ok]), _average_ranks(y[ok])
    if len(rx) < 2 or np.ptp(rx) == 0 or np.ptp(ry) == 0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def _average_ranks(a: np.ndarray) -> np.ndarray:
    """Ranks 1..n of a, tied values sharing their mean rank (scipy.stats.rankdata, method 'average')."""
    order = np.argsort(a, kind="mergesort")
    ranks = np.empty(len(a))
    ranks[order] = np.arange(1, len(a) + 1)
    _, inverse, counts = np.unique(a, return_inverse=True, return_counts=True)
    return (np.bincount(inverse, ranks) / counts)[inverse]


# ------------------------------------------------------------------------------------ centre of pressure
def cop_errors(cop_sim: np.ndarray, cop_exp: np.ndarray, normal_exp: np.ndarray, threshold_N: float) -> dict:
    """Each foot's centre-of-pressure error at the data samples (issue 12 item 2).

    cop_sim, cop_exp (2, n) [m] lab-frame x (l, r; cop_exp NaN where unloaded), normal_exp (2, n) [N]
    the measured normal force.  Only samples where that foot's measured normal force exceeds
    ``threshold_N`` (10 % of body weight by default) count: at lower loads the plate's CoP is noise
    and the model's a ratio of small numbers.  Returns side -> {rmse_m, max_abs_m, mean_m (sim - exp,
    + = model anterior), samples}; None values where no sample qualifies."""
    out = {}
    for k, side in enumerate(FEET):
        ok = (np.nan_to_num(np.asarray(normal_exp[k], float), nan=-np.inf) > threshold_N) & np.isfinite(cop_exp[k])
        e = np.asarray(cop_sim[k], float)[ok] - np.asarray(cop_exp[k], float)[ok]
        out[side] = ({"rmse_m": float(np.sqrt(np.mean(e ** 2))), "max_abs_m": float(np.max(np.abs(e))),
                      "mean_m": float(np.mean(e)), "samples": int(ok.sum())} if ok.any()
                     else {"rmse_m": None, "max_abs_m": None, "mean_m": None, "samples": 0})
    return out


# ------------------------------------------------------------------------------------ moments vs ID
#: the joints compared with inverse dynamics, by role ({lead} / {trail} = the legs)
ID_JOINTS = (("leading_hip", "hip_flexion_{lead}"), ("leading_knee", "knee_angle_{lead}"),
             ("leading_ankle", "ankle_angle_{lead}"), ("trailing_hip", "hip_flexion_{trail}"),
             ("trailing_knee", "knee_angle_{trail}"), ("trailing_ankle", "ankle_angle_{trail}"),
             ("lumbar", "lumbar_extension"))


def moments_vs_id(t: np.ndarray, sim: Mapping[str, np.ndarray], id_moments: Mapping[str, np.ndarray],
                  lead: str, skipped: Mapping[str, str] = None) -> dict:
    """Solved joint moments against inverse dynamics at the same times (issue 12 item 3).

    t (n,) [s]; sim, id_moments: coordinate -> (n,) [N m] (positive drives the coordinate positive,
    CONVENTIONS; OpenSim's ID uses the same sign).  A joint missing from either set is listed under
    ``skipped`` with the reason.  Per joint: rmse_Nm, the signed peak (largest |M|) of each set,
    min / max of each, and Pearson's r (the shape, independent of an offset)."""
    trail = other(lead)
    out: dict = {"joints": {}, "skipped": dict(skipped or {})}
    for role, pattern in ID_JOINTS:
        name = pattern.format(lead=lead, trail=trail)
        if name not in sim:
            continue   # not actuated in this model: nothing to compare
        if name not in id_moments:
            out["skipped"].setdefault(role, f"no {name}_moment column in the inverse-dynamics file")
            continue
        a, b = np.asarray(sim[name], float), np.asarray(id_moments[name], float)
        d = a - b
        r = float(np.corrcoef(a, b)[0, 1]) if np.std(a) > 0 and np.std(b) > 0 else None
        out["joints"][role] = {
            "coordinate": name, "rmse_Nm": float(np.sqrt(np.mean(d ** 2))),
            "peak_sim_Nm": float(a[np.argmax(np.abs(a))]), "peak_id_Nm": float(b[np.argmax(np.abs(b))]),
            "min_sim_Nm": float(a.min()), "max_sim_Nm": float(a.max()),
            "min_id_Nm": float(b.min()), "max_id_Nm": float(b.max()), "r": r}
    return out
