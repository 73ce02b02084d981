"""Gait events from the vertical GRF (threshold crossings, debounced), the treadmill belt speed and the
treadmill -> overground transform, and the required coefficient of friction (RCOF, CONVENTIONS)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from slipocp.conventions import FEET, SIDE_NAME
from slipocp.data.trial import MIN_PHASE_S, STANCE_FRACTION, TrialData
from slipocp.errors import InputError


# ----------------------------------------------------------------------------------------- gait events
def detect_heel_contacts(time: np.ndarray, fy: np.ndarray, threshold: float = 20.0, min_gap_s: float = 0.1,
                         min_phase_s: float = MIN_PHASE_S) -> np.ndarray:
    """Heel contacts [s]: rising crossings of the vertical GRF ``fy`` (n,) [N] through ``threshold``.

    The crossing time is interpolated linearly between the two samples around it.  Noise is handled
    by debouncing: loaded runs separated by less than ``min_phase_s`` are merged (a brief dropout is
    still the same contact), then loaded runs shorter than ``min_phase_s`` are discarded (a spike is
    not a contact).  A contact counts only if the foot was unloaded for ``min_phase_s`` before it and
    stays loaded ``min_phase_s`` after it, within the file; contacts closer than ``min_gap_s`` to the
    previous one are dropped.
    """
    time, fy = np.asarray(time, float), np.asarray(fy, float)
    runs = _loaded_runs(time, fy > threshold, min_phase_s)
    events = [_crossing(time, fy, threshold, start - 1) for (start, _), prev_end in zip(runs, _prev_ends(runs))
              if start > 0 and _span(time, prev_end, start) >= min_phase_s]
    return _min_gap(np.array(events), min_gap_s)


def detect_toe_offs(time: np.ndarray, fy: np.ndarray, threshold: float = 20.0, min_gap_s: float = 0.1,
                    min_phase_s: float = MIN_PHASE_S) -> np.ndarray:
    """Toe-offs [s]: falling crossings of ``fy`` through ``threshold``, debounced as
    :func:`detect_heel_contacts`; the foot must stay unloaded ``min_phase_s`` after it."""
    time, fy = np.asarray(time, float), np.asarray(fy, float)
    runs = _loaded_runs(time, fy > threshold, min_phase_s)
    starts = [s for s, _ in runs[1:]] + [len(time)]
    events = [_crossing(time, fy, threshold, end - 1) for (_, end), next_start in zip(runs, starts)
              if end < len(time) and _span(time, end, next_start) >= min_phase_s]
    return _min_gap(np.array(events), min_gap_s)


def _runs(flag: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [start, end) where ``flag`` is True."""
    edges = np.diff(np.concatenate(([0], flag.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def _span(time: np.ndarray, start: int, end: int) -> float:
    """Duration [s] of samples [start, end): up to the next sample, or the file's end."""
    return float(time[min(end, len(time) - 1)] - time[start]) if end > start else 0.0


def _loaded_runs(time: np.ndarray, loaded: np.ndarray, min_phase_s: float) -> list[tuple[int, int]]:
    """Debounced loaded runs: close interior gaps shorter than ``min_phase_s``, then drop short runs."""
    loaded = loaded.copy()
    runs = _runs(loaded)
    for (_, end), (start, _) in zip(runs[:-1], runs[1:]):
        if _span(time, end, start) < min_phase_s:
            loaded[end:start] = True
    return [(s, e) for s, e in _runs(loaded) if _span(time, s, e) >= min_phase_s]


def _prev_ends(runs: list[tuple[int, int]]) -> list[int]:
    return [0] + [end for _, end in runs[:-1]]


def _crossing(time: np.ndarray, fy: np.ndarray, threshold: float, i: int) -> float:
    """Time where the segment between samples i and i+1 crosses ``threshold`` (linear interpolation)."""
    f0, f1 = fy[i], fy[i + 1]
    frac = 0.0 if f1 == f0 else (threshold - f0) / (f1 - f0)
    return float(time[i] + np.clip(frac, 0.0, 1.0) * (time[i + 1] - time[i]))


def _min_gap(events: np.ndarray, min_gap_s: float) -> np.ndarray:
    kept: list[float] = []
    for t in events:
        if not kept or t - kept[-1] >= min_gap_s:
            kept.append(float(t))
    return np.array(kept)


# ----------------------------------------------------------------------------------------- plate vs foot
#: lags [s] searched between a plate's loading and its foot's motion; a stance foot is slow (it stands,
#: or rides the belt backwards), a swinging one fast forward, so loading follows "foot moves back"
LOADING_LAGS_S = np.arange(-0.30, 0.3001, 0.01)
#: the lag between heel strike in the forces and the foot's deceleration is a few tens of ms (-30 ms
#: in the OpenSim example trials, 0.94 correlation); farther than this the forces are out of step
MAX_LOADING_LAG_S = 0.08
#: below this correlation a plate's loading does not follow the foot's motion at any lag
MIN_LOADING_CORRELATION = 0.5


def loading_follows_foot(ik_time: np.ndarray, foot_x: np.ndarray, grf_time: np.ndarray, fy: np.ndarray,
                         threshold: float = 20.0) -> dict:
    """How well one plate's loading (fy > threshold) matches one foot's motion: the correlation of the
    loaded flag with the foot's backward speed -dx/dt (from the model's forward kinematics) at lags
    :data:`LOADING_LAGS_S` (the forces shifted by the lag).  A plate under the foot it is assigned to
    gives a high correlation near lag 0 (stance = loaded = the foot slow or riding the belt back);
    under the other foot, or with a time base shifted against the kinematics, the peak moves or drops.

    Returns {"corr0": at lag 0, "best": the highest, "lag_s": its lag, "n": samples compared}; NaNs
    when the trial cannot tell: the files share less than one whole stance and one whole swing of
    this plate (a 0.3 s synthetic window, a cut file)."""
    t, x = np.asarray(ik_time, float), np.asarray(foot_x, float)
    tg, f = np.asarray(grf_time, float), np.asarray(fy, float)
    nan = {"corr0": float("nan"), "best": float("nan"), "lag_s": float("nan"), "n": 0}
    if t.size < 5 or tg.size < 5 or not (np.all(np.isfinite(x)) and np.all(np.diff(t) > 0)):
        return nan
    back = -np.gradient(x, t)
    inside = (t >= tg[0]) & (t <= tg[-1])
    flag = np.interp(t[inside], tg, f) > threshold
    if np.count_nonzero(np.diff(flag.astype(np.int8))) < 3:   # not one whole stance and one whole swing
        return nan
    corr = []
    for lag in LOADING_LAGS_S:
        ok = (t >= tg[0] + lag) & (t <= tg[-1] + lag)
        loaded = np.interp(t[ok], tg + lag, f) > threshold
        if ok.sum() < 5 or t[ok][-1] - t[ok][0] < 0.2 or loaded.all() or not loaded.any() or np.std(back[ok]) == 0:
            corr.append(np.nan)
            continue
        corr.append(float(np.corrcoef(loaded.astype(float), back[ok])[0, 1]))
    corr = np.array(corr)
    zero = int(np.argmin(np.abs(LOADING_LAGS_S)))
    if np.all(np.isnan(corr)):
        return nan
    k = int(np.nanargmax(corr))
    ok0 = (t >= tg[0]) & (t <= tg[-1])
    return {"corr0": float(corr[zero]), "best": float(corr[k]), "lag_s": float(LOADING_LAGS_S[k]), "n": int(ok0.sum())}


def loading_mismatch(res: dict) -> bool:
    """Whether :func:`loading_follows_foot`'s answer says the plate does not belong to the foot, or is
    out of step with it (a NaN answer - the trial cannot tell - is not a mismatch)."""
    if not np.isfinite(res["best"]):
        return False
    return bool(res["best"] < MIN_LOADING_CORRELATION or abs(res["lag_s"]) > MAX_LOADING_LAG_S)


def plate_notes(trial: TrialData, threshold: float) -> list[str]:
    """One warning per foot whose plate's loading does not follow that foot's motion over the whole
    trial (:func:`loading_follows_foot`; needs the feet's x from the model): swapped plates, or a
    time offset between the force and the IK file.  ``inspect`` prints them, a solve keeps them."""
    if trial.foot_x is None:
        return []
    out = []
    for side in FEET:
        res = loading_follows_foot(trial.time, trial.foot_x[side], trial.grf_time, trial.grf[side].fy, threshold)
        if loading_mismatch(res):
            out.append(f"the {SIDE_NAME[side]} foot's vertical GRF in {trial.grf_file.name} does not follow the "
                       f"{SIDE_NAME[side]} foot's motion in {trial.ik_file.name} (loaded vs heel moving back: best "
                       f"correlation {res['best']:.2f} at a lag of {res['lag_s'] * 1000:+.0f} ms; a plate under its "
                       f"foot gives > {MIN_LOADING_CORRELATION:g} within {MAX_LOADING_LAG_S * 1000:.0f} ms): "
                       "swapped plates, or forces and kinematics out of step (a time offset)?")
    return out


# ----------------------------------------------------------------------------------------- treadmill
def estimate_belt_speed(time: np.ndarray, foot_x: np.ndarray, t_on: float, t_off: float,
                        fraction: tuple[float, float] = STANCE_FRACTION, source=None) -> float:
    """Belt speed [m/s] from the stance foot's lab-frame x, (n,) [m] at ``time`` (n,) [s].

    On a treadmill the stance foot rides the belt, so its horizontal position falls at the belt
    speed.  The slope is fit over the middle ``fraction`` of stance (t_on..t_off) - away from the
    heel-strike transient and from heel rise - with the Theil-Sen estimator (median of pairwise
    slopes), which a few marker/IK glitches cannot drag.  Positive = the belt carries the foot
    backwards; about 0 for overground walking.
    """
    time, foot_x = np.asarray(time, float), np.asarray(foot_x, float)
    if not t_off > t_on:
        raise InputError(f"stance {t_on:g}-{t_off:g} s is empty", source)
    lo, hi = t_on + fraction[0] * (t_off - t_on), t_on + fraction[1] * (t_off - t_on)
    inside = (time >= lo) & (time <= hi)
    if inside.sum() < 3:
        raise InputError(f"only {int(inside.sum())} samples in mid-stance {lo:.3f}-{hi:.3f} s: "
                         "too few to estimate the belt speed", source)
    from scipy.stats import (
        theilslopes,  # here: scipy.stats takes ~1 s to import (a sweep never needs it)
    )

    return -float(theilslopes(foot_x[inside], time[inside]).slope)


def to_overground(trial: TrialData, belt_speed_m_s: float, t0: float) -> TrialData:
    """Treadmill lab frame -> overground frame moving with the belt: x' = x + v (t - t0).

    Why this is exact: a belt at constant speed v is an inertial frame, so the equations of motion
    are the same in it, and forces do not change between inertial frames - GRFs stay as measured.
    Positions do: every absolute horizontal position gains v (t - t0), velocities gain v,
    accelerations are unchanged.  In the planar model only ``pelvis_tx`` is an absolute horizontal
    position (all other coordinates are angles or pelvis_ty), so shifting it shifts every body; the
    CoP x and the feet's x shift the same way.  ``t0`` (heel contact) is where the frames coincide.
    Ignored: the belt's speed dips at heel strike (a few percent on most treadmills).
    """
    if trial.belt_speed_m_s != 0.0:
        raise ValueError("trial is already in an overground frame")
    if belt_speed_m_s == 0.0:
        return trial
    ik_shift, grf_shift = belt_speed_m_s * (trial.time - t0), belt_speed_m_s * (trial.grf_time - t0)
    coordinates = dict(trial.coordinates, pelvis_tx=trial.coordinates["pelvis_tx"] + ik_shift)
    grf = {s: replace(g, cop_x=g.cop_x + grf_shift) for s, g in trial.grf.items()}
    foot_x = None if trial.foot_x is None else {s: x + ik_shift for s, x in trial.foot_x.items()}
    return replace(trial, coordinates=coordinates, grf=grf, foot_x=foot_x, belt_speed_m_s=float(belt_speed_m_s))


# ----------------------------------------------------------------------------------------- RCOF
def rcof(fx: np.ndarray, fy: np.ndarray, threshold: float = 50.0) -> np.ndarray:
    """Required coefficient of friction |fx| / fy, (n,); NaN where fy <= ``threshold`` [N]
    (CONVENTIONS: a ratio of two small forces at contact onset/offset means nothing)."""
    fx, fy = np.asarray(fx, float), np.asarray(fy, float)
    out = np.full(fy.shape, np.nan)
    loaded = fy > threshold
    out[loaded] = np.abs(fx[loaded]) / fy[loaded]
    return out


def peak_rcof(time: np.ndarray, fx: np.ndarray, fy: np.ndarray, threshold: float = 50.0) -> tuple[float, float]:
    """(peak RCOF, its time [s]) over the samples given; (nan, nan) if fy never exceeds ``threshold``."""
    r = rcof(fx, fy, threshold)
    if np.all(np.isnan(r)):
        return float("nan"), float("nan")
    i = int(np.nanargmax(r))
    return float(r[i]), float(np.asarray(time)[i])
