"""The pipeline up to the first optimisation, shared by every job that solves: subject file ->
config -> model/plant -> trial window (heel contact, belt speed, splines) -> initial-state fit.

The data flow runs one way: subject YAML -> config -> data + model -> plant (dynamics + contact)
-> problem -> solver -> results -> analysis/report; this module is its first half.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

from slipocp.config import Problem, Subject, load_run_config
from slipocp.conventions import DRY_MU, SIDE_NAME, TRANSLATIONS
from slipocp.data import Window, dropped_ranges, extract_window, load_trial, trial_warnings
from slipocp.model.planar import foot_x_function
from slipocp.model.plant import Plant
from slipocp.ocp.guess import InitialState, fit_initial_state


@dataclass
class Prepared:
    """Everything built from the subject file before any optimisation."""

    subject: Subject
    problem: Problem
    plant: Plant
    window: Window
    init: InitialState
    seconds: float


def prepare(subject_file, overrides=None, log=None) -> Prepared:
    """Config -> model/plant -> trial window (heel contact, belt speed, splines) -> initial state."""
    t0 = time.perf_counter()
    subject, problem = load_run_config(subject_file, overrides)
    return prepare_config(subject, problem, log, t0)


def prepare_config(subject: Subject, problem: Problem, log=None, t0=None) -> Prepared:
    """:func:`prepare` from configuration objects (e.g. a run folder's resolved config.yaml)."""
    log = log or (lambda m: None)
    t0 = time.perf_counter() if t0 is None else t0
    plant = Plant(subject, problem.controls.joints)
    foot_x = foot_x_function(plant.pm)
    trial = load_trial(subject, foot_x)
    window = extract_window(trial, subject, foot_x)
    log(f"{subject.name}: heel contact of the {SIDE_NAME[subject.leading_leg]} leg at {window.heel_contact_s:.3f} s, "
        f"belt {window.belt_speed_m_s:.3f} m/s, {plant.elements_per_foot()[subject.leading_leg]} elements per foot")
    init = fit_initial_state(plant, window, problem.smoothing, problem.initial_state.fit,
                             problem.initial_state.regularization, problem.initial_state.leading_foot_x_scale_m)
    return Prepared(subject, problem, plant, window, init, time.perf_counter() - t0)


def warnings_of(prep: Prepared) -> list[str]:
    """The trial's plausibility warnings (slipocp.data.trial_warnings) for this model's weight."""
    pl, s = prep.plant, prep.subject
    return trial_warnings(prep.window, pl.total_weight(), pl.pm.total_mass, s.trial.rcof_threshold_N, DRY_MU)


def model_reduction(prep: Prepared) -> dict:
    """How an .osim model became the planar one (``inspect``, ``summary.json["model_reduction"]``): the
    sign of each mapped coordinate, every coordinate the planar model drops with why and its IK range
    over the window (degrees, metres for translations), and the reduction's notes (frozen knee
    translations, lumped bodies).  Empty for the anthropometric model."""
    skel, w = prep.plant.pm.skeleton, prep.window
    if not skel.osim_coordinates:
        return {}
    ranges = dropped_ranges(prep.subject, list(skel.dropped), w.heel_contact_s, w.heel_contact_s + w.truncate_s)
    dropped = {}
    for name, why in skel.dropped.items():
        entry = {"why": why}
        if name in ranges:
            lo, hi = ranges[name]
            key, k = ("ik_range_m", 1.0) if name in TRANSLATIONS else ("ik_range_deg", math.degrees(1.0))
            entry[key] = [round(lo * k, 4), round(hi * k, 4)]
        dropped[name] = entry
    return {"model": skel.source, "coordinates": {ours: {"joint": j, "coordinate": c, "sign": skel.signs.get(ours, 1.0)}
                                                 for ours, (j, c) in skel.osim_coordinates.items()},
            "dropped": dropped, "notes": list(skel.notes)}
