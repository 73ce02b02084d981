"""The analysis window: heel contact (rules and picks), belt speed, truncation, smoothing splines padded
beyond the window, 100 Hz samples -> :class:`Window`, the tracking targets at any time."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping, Optional

import numpy as np
from scipy.interpolate import BSpline, make_smoothing_spline

from slipocp.config import Side, Subject, Trial
from slipocp.conventions import FEET, SIDE_NAME, other
from slipocp.data.events import (
    _crossing,
    detect_heel_contacts,
    detect_toe_offs,
    estimate_belt_speed,
    peak_rcof,
    plate_notes,
    to_overground,
)
from slipocp.data.trial import (
    MIN_PHASE_S,
    SPLINE_PAD_S,
    FootGRF,
    FootX,
    TrialData,
    _foot_x,
)
from slipocp.errors import InputError


# ----------------------------------------------------------------------------------------- window
@dataclass(frozen=True, eq=False)
class Window:
    """The tracking targets of paper §2, time t [s] since heel contact of the leading leg.

    times: (n,) = 0, 1/resample_hz, ..., window_s (n = 20 for the paper's 0-0.19 s at 100 Hz).
    coordinates / velocities / accelerations: name -> (n,) [rad, m], [rad/s, m/s], [rad/s^2, m/s^2],
    overground frame.  grf: side -> :class:`FootGRF` (n,) (cop_x overground; NaN where unloaded).
    heel_contact_s: file time of t = 0.  heel_contacts / toe_offs: side -> all events in the file
    [s, file time].  raw: the samples the splines were fit to (overground, file time).
    The splines (of t since heel contact) evaluate the data anywhere in [0, truncate_s] - see
    :meth:`coordinates_at` and :meth:`grf_at`.
    """

    times: np.ndarray
    coordinates: dict[str, np.ndarray]
    velocities: dict[str, np.ndarray]
    accelerations: dict[str, np.ndarray]
    grf: dict[Side, FootGRF]
    leading_leg: Side
    heel_contact_s: float
    heel_contacts: dict[Side, np.ndarray]
    toe_offs: dict[Side, np.ndarray]
    belt_speed_m_s: float
    window_s: float
    truncate_s: float
    contact_threshold_N: float
    ik_file: Path
    grf_file: Path
    raw: TrialData
    coordinate_splines: dict[str, BSpline] = field(repr=False)
    grf_splines: dict[Side, dict[str, Optional[BSpline]]] = field(repr=False)
    #: assumptions the pipeline made (a trial starting at contact, an overground belt speed of 0):
    #: printed by inspect and kept in summary.json["warnings"]
    notes: tuple[str, ...] = ()
    #: (IK, GRF) time ranges [s] of the whole files the window was cut from
    file_ranges: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))

    def coordinates_at(self, t, derivative: int = 0) -> dict[str, np.ndarray]:
        """Coordinates (or their ``derivative``-th time derivative, 0-2) at times ``t`` [s] in
        [0, truncate_s]: name -> array shaped like t."""
        return _eval_coordinates(self.coordinate_splines, _check_times(t, self.truncate_s), derivative)

    def grf_at(self, side: Side, t) -> FootGRF:
        """Smoothed GRF of one foot at times ``t`` [s] in [0, truncate_s] (see :func:`_eval_grf`)."""
        return _eval_grf(self.grf_splines[side], _check_times(t, self.truncate_s), self.contact_threshold_N)

    def peak_rcof(self, side: Optional[Side] = None, threshold: float = 50.0,
                  hz: float = 1000.0) -> tuple[float, float]:
        """(peak RCOF, time [s]) of one foot (default: the leading one) over [0, window_s], from the
        smoothed GRF sampled at ``hz``."""
        t = np.linspace(0.0, self.window_s, int(round(self.window_s * hz)) + 1)
        g = self.grf_at(side or self.leading_leg, t)
        return peak_rcof(t, g.fx, g.fy, threshold)

    def peak_rcof_raw(self, side: Optional[Side] = None, threshold: float = 50.0) -> tuple[float, float]:
        """(peak RCOF, time [s]) of one foot over [0, window_s] from the force plate's own samples
        (file time - heel contact), beside the smoothed :meth:`peak_rcof`."""
        t = self.raw.grf_time - self.heel_contact_s
        keep = (t >= -1e-9) & (t <= self.window_s + 1e-9)
        g = self.raw.grf[side or self.leading_leg]
        return peak_rcof(t[keep], g.fx[keep], g.fy[keep], threshold)


def _check_times(t, t_max: float) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if np.any(t < -1e-9) or np.any(t > t_max + 1e-9):
        raise ValueError(f"times must lie in [0, {t_max:g}] s, the data window")
    return t


def _eval_coordinates(splines: Mapping[str, BSpline], t: np.ndarray, derivative: int = 0) -> dict[str, np.ndarray]:
    return {name: (spline.derivative(derivative) if derivative else spline)(t) for name, spline in splines.items()}


def _eval_grf(splines: Mapping[str, Optional[BSpline]], t: np.ndarray, threshold: float) -> FootGRF:
    """fy clipped at 0 (smoothing rings slightly below zero after toe-off; a plate cannot pull);
    CoP NaN where the smoothed fy is at or below the contact threshold or outside the loaded samples
    its spline was fit to (an unloaded foot has no centre of pressure)."""
    fy = np.maximum(splines["fy"](t), 0.0)
    cop = {k: _cop_eval(splines[k], t, fy > threshold) for k in ("cop_x", "cop_y")}
    return FootGRF(fx=splines["fx"](t), fy=fy, cop_x=cop["cop_x"], cop_y=cop["cop_y"])


def _cop_eval(spline: Optional[BSpline], t: np.ndarray, loaded: np.ndarray) -> np.ndarray:
    if spline is None:
        return np.full(t.shape, np.nan)
    lo, hi = spline.t[0], spline.t[-1]
    ok = loaded & (t >= lo) & (t <= hi)
    return np.where(ok, spline(t), np.nan)


def extract_window(trial: TrialData, subject: Subject, foot_x: Optional[FootX] = None, *,
                   pad_s: float = SPLINE_PAD_S) -> Window:
    """Heel contact, belt speed, truncation, smoothing splines and 100 Hz samples (paper §2).

    ``foot_x`` (or ``trial.foot_x`` from :func:`load_trial`) is needed only for
    ``belt_speed_m_s: auto``.
    """
    cfg, leg = subject.trial, subject.leading_leg
    times = _sample_times(cfg, subject.source_file)
    heel = {s: detect_heel_contacts(trial.grf_time, trial.grf[s].fy, cfg.contact_threshold_N) for s in FEET}
    toe = {s: detect_toe_offs(trial.grf_time, trial.grf[s].fy, cfg.contact_threshold_N) for s in FEET}
    notes: list[str] = list(trial.notes) + plate_notes(trial, cfg.contact_threshold_N)
    t_hc = _heel_contact(trial, cfg, leg, heel[leg], subject.source_file, notes)
    v = _belt_speed(trial, subject, t_hc, heel, toe, foot_x, notes)
    over = to_overground(trial, v, t_hc)
    raw = _truncate(over, t_hc - pad_s, t_hc + cfg.truncate_s + pad_s)
    q_spl = {name: _smooth(raw.time - t_hc, y, name, trial.ik_file, cfg.kinematics_cutoff_hz)
             for name, y in raw.coordinates.items()}
    grf_spl = {s: _grf_splines(raw.grf_time - t_hc, raw.grf[s], cfg.contact_threshold_N, trial.grf_file,
                               cfg.grf_cutoff_hz)
               for s in FEET}
    return Window(
        times=times, coordinates=_eval_coordinates(q_spl, times), velocities=_eval_coordinates(q_spl, times, 1),
        accelerations=_eval_coordinates(q_spl, times, 2),
        grf={s: _eval_grf(grf_spl[s], times, cfg.contact_threshold_N) for s in FEET},
        leading_leg=leg, heel_contact_s=t_hc, heel_contacts=heel, toe_offs=toe, belt_speed_m_s=v,
        window_s=cfg.window_s, truncate_s=cfg.truncate_s, contact_threshold_N=cfg.contact_threshold_N,
        ik_file=trial.ik_file, grf_file=trial.grf_file, raw=raw, coordinate_splines=q_spl, grf_splines=grf_spl,
        notes=tuple(notes), file_ranges=((float(trial.time[0]), float(trial.time[-1])),
                                         (float(trial.grf_time[0]), float(trial.grf_time[-1]))))


def _sample_times(cfg: Trial, subject_file) -> np.ndarray:
    """0, 1/hz, ..., window_s; the window must be a whole number of sample intervals."""
    steps = cfg.window_s * cfg.resample_hz
    if abs(steps - round(steps)) > 1e-6:
        raise InputError(f"window_s={cfg.window_s} s is not a multiple of 1/resample_hz "
                         f"({1 / cfg.resample_hz:g} s)", subject_file, "trial.window_s")
    return np.arange(int(round(steps)) + 1) / cfg.resample_hz


def _data_range(trial: TrialData) -> tuple[float, float]:
    return max(trial.time[0], trial.grf_time[0]), min(trial.time[-1], trial.grf_time[-1])


#: a trial whose leading foot is already loaded at its first sample is taken to start at heel
#: contact only while that load is below this fraction of the stance's peak vertical force and rising
#: (the first ~10 ms of loading response); a higher load means contact was earlier, outside the file
STARTED_LOADED_MAX_FRACTION = 0.25
#: a given heel_contact_s must lie within this many GRF samples of a rising threshold crossing of
#: the leading leg's vertical force
HEEL_CONTACT_TOLERANCE_SAMPLES = 3


def _contact_rule(cfg: Trial) -> str:
    return (f"a heel contact is a rise of the vertical GRF above {cfg.contact_threshold_N:g} N after at least "
            f"{MIN_PHASE_S * 1000:.0f} ms below it, staying above for {MIN_PHASE_S * 1000:.0f} ms, "
            f"with {cfg.truncate_s:g} s of data after it")


def _rising_crossings(time: np.ndarray, fy: np.ndarray, threshold: float) -> np.ndarray:
    """Every rising crossing of ``threshold`` [s], without debouncing (to check a given time)."""
    idx = np.flatnonzero((fy[:-1] <= threshold) & (fy[1:] > threshold))
    return np.array([_crossing(time, fy, threshold, int(i)) for i in idx])


def started_loaded(trial: TrialData, cfg: Trial, leg: Side) -> Optional[dict]:
    """If the leading foot is loaded at the first common sample: its force there, the peak of that
    stance, whether it is still rising, and whether the start is plausibly heel contact; else None."""
    lo, _ = _data_range(trial)
    t, fy = trial.grf_time, trial.grf[leg].fy
    k = int(np.searchsorted(t, lo))
    if k >= len(t) or fy[k] <= cfg.contact_threshold_N:
        return None
    below = np.flatnonzero(fy[k:] <= cfg.contact_threshold_N)
    end = k + (int(below[0]) if below.size else len(fy) - k)
    peak = float(np.max(fy[k:end]))
    nxt = fy[min(k + 2, len(fy) - 1)]
    rising = bool(nxt > fy[k])
    ok = rising and fy[k] <= STARTED_LOADED_MAX_FRACTION * peak
    return {"time_s": float(t[k]), "force_N": float(fy[k]), "stance_peak_N": peak, "rising": rising, "plausible": ok}


def _heel_contact(trial: TrialData, cfg: Trial, leg: Side, contacts: np.ndarray, subject_file,
                  notes: Optional[list] = None) -> float:
    """t = 0 in file time: the configured value (checked against the leading leg's force rise), the
    ``trial.heel_contact`` pick (leg, index), or the first detected contact with truncate_s of data
    after it; a trial that starts during the loading response starts at its first sample (noted)."""
    lo, hi = _data_range(trial)
    if cfg.heel_contact_s != "auto":
        t = float(cfg.heel_contact_s)
        if not lo <= t <= hi - cfg.truncate_s:
            raise InputError(f"heel contact {t:g} s must lie in the data, {lo:g}-{hi - cfg.truncate_s:g} s "
                             f"(the files cover {lo:g}-{hi:g} s and {cfg.truncate_s:g} s are needed after it)",
                             subject_file, "trial.heel_contact_s")
        _check_given_contact(trial, cfg, leg, t, subject_file)
        return t
    usable = contacts[(contacts >= lo) & (contacts <= hi - cfg.truncate_s)]
    start = started_loaded(trial, cfg, leg)
    candidates = list(usable)
    if not candidates and start is not None and start["plausible"] and start["time_s"] <= hi - cfg.truncate_s:
        candidates = [start["time_s"]]  # only when no contact is detected: a detected one is surer
    if cfg.heel_contact is not None:
        i = cfg.heel_contact.index
        if i >= len(candidates):
            listed = ", ".join(f"{x:.3f}" for x in candidates) or "none"
            raise InputError(f"heel contact index {i} of the {SIDE_NAME[leg]} foot does not exist: its usable "
                             f"contacts are [{listed}] s (index from 0; {_contact_rule(cfg)}; a trial that starts "
                             "during loading response counts its first sample only when no contact is detected)",
                             subject_file, "trial.heel_contact")
        t = float(candidates[i])
    elif candidates:
        t = float(candidates[0])
    else:
        loaded = ""
        if start is not None:
            loaded = (f"; the {SIDE_NAME[leg]} foot is already loaded ({start['force_N']:.0f} N, "
                      f"{100 * start['force_N'] / start['stance_peak_N']:.0f} % of its stance peak) at the first "
                      f"sample {start['time_s']:g} s, too late in stance to take as heel contact")
        outside = contacts[(contacts < lo) | (contacts > hi - cfg.truncate_s)]
        if outside.size and (trial.time[-1] < trial.grf_time[-1] or trial.time[0] > trial.grf_time[0]):
            # the forces have contacts the motion does not reach: the IK file is the short one
            listed = ", ".join(f"{x:.3f}" for x in outside[:8])
            raise InputError(f"runs {trial.time[0]:g}-{trial.time[-1]:g} s only: the {SIDE_NAME[leg]} foot's heel "
                             f"contacts at [{listed}] s in {trial.grf_file.name} have no kinematics with "
                             f"{cfg.truncate_s:g} s after them (IK file cut short, or another trial?)", trial.ik_file)
        raise InputError(f"no heel contact of the {SIDE_NAME[leg]} foot above {cfg.contact_threshold_N:g} N in "
                         f"{trial.grf_file} with {cfg.truncate_s:g} s of data after it ({_contact_rule(cfg)}){loaded}; "
                         "give trial.heel_contact_s if the contact is in the file", subject_file)
    if start is not None and start["plausible"] and t == start["time_s"] and notes is not None:
        notes.append(f"the {SIDE_NAME[leg]} foot is already loaded at the first sample ({start['force_N']:.0f} N, "
                     f"{100 * start['force_N'] / start['stance_peak_N']:.0f} % of its stance peak, rising): "
                     f"assumed t = 0 at the first sample {t:g} s, i.e. heel contact at most one sample earlier; "
                     "no data before t = 0 for the splines")
    return t


def _check_given_contact(trial: TrialData, cfg: Trial, leg: Side, t: float, subject_file) -> None:
    """A heel_contact_s must be where the leading leg's vertical force rises through the threshold
    (within a few samples), else the window starts mid-stance or at the other foot's contact - and
    the belt speed, the initial state and the whole solve follow from that wrong t = 0."""
    tg = trial.grf_time
    dt = float(np.median(np.diff(tg)))
    tol = HEEL_CONTACT_TOLERANCE_SAMPLES * dt
    rises = _rising_crossings(tg, trial.grf[leg].fy, cfg.contact_threshold_N)
    start = started_loaded(trial, cfg, leg)
    if start is not None and start["plausible"]:
        rises = np.concatenate(([start["time_s"]], rises))
    if rises.size and np.min(np.abs(rises - t)) <= tol:
        return
    trail: Side = other(leg)
    other_rises = _rising_crossings(tg, trial.grf[trail].fy, cfg.contact_threshold_N)
    hint = ""
    if other_rises.size and np.min(np.abs(other_rises - t)) <= tol:
        hint = f" ({t:g} s is the {SIDE_NAME[trail]} foot's contact: set leading_leg: {trail}?)"
    k = int(np.clip(np.searchsorted(tg, t), 0, len(tg) - 1))
    listed = ", ".join(f"{x:.3f}" for x in rises[:8]) or "none"
    raise InputError(f"{t:g} s is not a heel contact of the leading ({SIDE_NAME[leg]}) foot: its vertical GRF is "
                     f"{trial.grf[leg].fy[k]:.0f} N there and rises through {cfg.contact_threshold_N:g} N at "
                     f"[{listed}] s (tolerance {HEEL_CONTACT_TOLERANCE_SAMPLES} samples = {tol * 1000:.1f} ms){hint}",
                     subject_file, "trial.heel_contact_s")


#: a stance foot slower than this in the lab frame [m/s] is standing still: an overground trial
#: (belt speed 0); walking on a belt slower than this is not a treadmill trial we can tell apart
OVERGROUND_SPEED_M_S = 0.05


def _belt_speed(trial: TrialData, subject: Subject, t_hc: float, heel, toe, foot_x: Optional[FootX],
                notes: Optional[list] = None) -> float:
    """The belt speed: the given number, or ('auto') the stance foot's backward speed in the lab.

    A stance foot that stands still (slower than :data:`OVERGROUND_SPEED_M_S`) means an overground
    trial: 0, noted.  Overground files often hold no complete stance (one force plate, the file ends
    mid-stance), so without one the leading foot's loaded part after heel contact is measured: a
    still foot is overground, a moving one is refused (a partial stance cannot give a belt speed)."""
    cfg = subject.trial
    if cfg.belt_speed_m_s != "auto":
        return float(cfg.belt_speed_m_s)
    if foot_x is not None:
        trial = replace(trial, foot_x=_foot_x(foot_x, trial))
    if trial.foot_x is None:
        raise InputError("belt_speed_m_s 'auto' needs the feet's positions from the model (foot_x); "
                         "give a number instead", subject.source_file, "trial.belt_speed_m_s")
    stance = _stance_near(t_hc, subject.leading_leg, heel, toe)
    if stance is None:
        side, t_on, t_off = _partial_stance(trial, subject, t_hc)
        try:
            v = estimate_belt_speed(trial.time, trial.foot_x[side], t_on, t_off, source=trial.ik_file)
        except InputError:
            v = float("nan")
        if abs(v) < OVERGROUND_SPEED_M_S:
            if notes is not None:
                notes.append(f"no complete stance phase: the {SIDE_NAME[side]} foot stands still in its partial stance "
                             f"{t_on:.3f}-{t_off:.3f} s ({v:+.3f} m/s in the lab): overground, belt speed 0")
            return 0.0
        raise InputError("belt_speed_m_s 'auto' needs a complete stance phase around heel contact "
                         f"{t_hc:g} s (none in {trial.grf_file}), and in the partial stance "
                         f"{t_on:.3f}-{t_off:.3f} s the {SIDE_NAME[side]} foot moves at {-v:+.3f} m/s: set "
                         "trial.belt_speed_m_s (0 for overground walking)", subject.source_file, "trial.belt_speed_m_s")
    side, t_on, t_off = stance
    v = estimate_belt_speed(trial.time, trial.foot_x[side], t_on, t_off, source=trial.ik_file)
    if not -0.1 <= v <= 5.0:
        raise InputError(f"estimated belt speed {v:.3f} m/s is implausible (the {SIDE_NAME[side]} foot moves "
                         f"{'forwards' if v < 0 else 'backwards'} in stance); set trial.belt_speed_m_s",
                         subject.source_file, "trial.belt_speed_m_s")
    if abs(v) < OVERGROUND_SPEED_M_S:
        if notes is not None:
            notes.append(f"the {SIDE_NAME[side]} stance foot stands still in the lab ({v:+.3f} m/s, "
                         f"{t_on:.3f}-{t_off:.3f} s): overground, belt speed 0")
        return 0.0
    return v


def _stance_near(t_hc: float, leg: Side, heel, toe) -> Optional[tuple[Side, float, float]]:
    """A complete stance phase: the leading foot's from t_hc, else the trailing foot's around t_hc."""
    after = toe[leg][toe[leg] > t_hc]
    if after.size:
        return leg, t_hc, float(after[0])
    trail: Side = other(leg)
    on, off = heel[trail][heel[trail] < t_hc], toe[trail][toe[trail] > t_hc]
    if on.size and off.size:
        return trail, float(on[-1]), float(off[0])
    return None


def _partial_stance(trial: TrialData, subject: Subject, t_hc: float) -> tuple[Side, float, float]:
    """The leading foot's loaded stretch from t_hc to its unloading or the end of the data."""
    leg, cfg = subject.leading_leg, subject.trial
    _, hi = _data_range(trial)
    tg, fy = trial.grf_time, trial.grf[leg].fy
    after = (tg > t_hc) & (fy <= cfg.contact_threshold_N)
    end = float(tg[np.flatnonzero(after)[0]]) if after.any() else hi
    return leg, t_hc, min(end, hi)


def _truncate(trial: TrialData, lo: float, hi: float) -> TrialData:
    """Samples covering [lo, hi], including the samples just outside it where the file has them."""
    return trial.select(_bracket(trial.time, lo, hi), _bracket(trial.grf_time, lo, hi))


def _bracket(time: np.ndarray, lo: float, hi: float) -> slice:
    start = max(int(np.searchsorted(time, lo, side="right")) - 1, 0)
    stop = min(int(np.searchsorted(time, hi, side="left")) + 1, len(time))
    return slice(start, stop)


def _smooth(t: np.ndarray, y: np.ndarray, name: str, source: Path, cutoff_hz="gcv") -> BSpline:
    """Cubic smoothing spline of y(t) with an effective cutoff frequency (or GCV, see module docstring).

    scipy minimises sum (y_i - f(t_i))^2 + lam * int f''^2; for samples dt apart the gain is
    1 / (1 + lam dt (2 pi f)^4), so lam = 1 / (dt (2 pi fc)^4) halves the amplitude at fc
    (checked numerically on sines at 120 and 600 Hz)."""
    if t.size < 5:
        raise InputError(f"only {t.size} samples of '{name}' in the window: too few for a smoothing spline", source)
    if np.ptp(y) == 0.0:  # a constant (e.g. a zero-filled mtp angle): nothing to smooth, skip GCV
        return make_smoothing_spline(t, y, lam=1.0)
    if cutoff_hz == "gcv":
        return make_smoothing_spline(t, y)
    dt = float(np.median(np.diff(t)))
    return make_smoothing_spline(t, y, lam=1.0 / (dt * (2 * np.pi * float(cutoff_hz)) ** 4))


def _grf_splines(t: np.ndarray, g: FootGRF, threshold: float, source: Path,
                 cutoff_hz="gcv") -> dict[str, Optional[BSpline]]:
    """Splines of fx, fy and - fit to loaded samples only, where it is defined - the CoP, all with the
    same cutoff.  (The CoP once used GCV, which on the real trial's left stance collapsed to a straight
    line: 1.7 cm behind the plate at 15 ms, where the CoP runs forward fastest - the CoP goal and error
    need its shape.)"""
    out: dict[str, Optional[BSpline]] = {"fx": _smooth(t, g.fx, "fx", source, cutoff_hz),
                                         "fy": _smooth(t, g.fy, "fy", source, cutoff_hz)}
    loaded = (g.fy > threshold) & np.isfinite(g.cop_x) & np.isfinite(g.cop_y)   # none for a file without CoP
    for key in ("cop_x", "cop_y"):
        out[key] = (_smooth(t[loaded], getattr(g, key)[loaded], key, source, cutoff_hz) if loaded.sum() >= 5
                    else None)
    return out


def scale_grf(window: Window, factor: float) -> Window:
    """The same window with every force scaled by ``factor`` (CoP unchanged): used to carry a
    trial's loads over to a lighter or heavier model (forces scale with body weight)."""
    def scaled(spline: Optional[BSpline]) -> Optional[BSpline]:
        return None if spline is None else BSpline(spline.t, spline.c * factor, spline.k)

    splines = {s: {k: (scaled(v) if k in ("fx", "fy") else v) for k, v in d.items()}
               for s, d in window.grf_splines.items()}
    grf = {s: replace(g, fx=g.fx * factor, fy=g.fy * factor) for s, g in window.grf.items()}
    raw = replace(window.raw, grf={s: replace(g, fx=g.fx * factor, fy=g.fy * factor) for s, g in window.raw.grf.items()})
    return replace(window, grf=grf, grf_splines=splines, raw=raw)
