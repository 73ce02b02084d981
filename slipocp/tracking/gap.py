"""A way forward from `inconsistent` (issue 28): close the gap between the collocation and the model.

An `inconsistent` solve is an IPOPT optimum whose moments, integrated forward with the exact contact
law, do not reproduce it.  The collocation differs from that forward run in two ways only: its mesh
(Radau on ``mesh.intervals`` intervals) and its contact model (the smoothed law of
:class:`slipocp.config.Smoothing`).  :func:`slipocp.tracking.verdict.forward_gap` tells them apart by
integrating the same moments on the *smoothed* contact: if that run already departs from the
collocation, the mesh does not resolve the dynamics; if it follows it, the smoothing is the gap.
Each cause has a known remedy, tried from the solution itself (no restart from the data):

* smoothing - re-solve with every smoothing width times ``homotopy.gap_smoothing_factors`` in turn
  (a continuation toward the exact law, the idea of ``smoothing.continuation``);
* mesh - re-solve on ``homotopy.gap_mesh_factor`` x the intervals, started from a forward run of the
  solution's moments on the finer mesh (consistent states; see slipocp.ocp.homotopy).

The diagnosed remedy runs first, then the other.  A remedy stops when a step does not shrink the
gap by :data:`MIN_GAIN` (it cannot help), all stop at `converged` or after ``homotopy.gap_budget`` x
the first solve's wall time.  Only then does :mod:`slipocp.tracking.track` try the particle-swarm
restart (another local optimum of the same NLP; on the issue's trial it ran 5.6x the solve's time and
changed nothing; on subject 2 with 10 intervals it found a consistent optimum in 5.8x, where the mesh
remedy takes 1.1x).  What is left is said as settings to change (:func:`advice`).
"""
from __future__ import annotations

import time
from typing import Callable, Optional

from slipocp.config import Problem
from slipocp.ocp.guess import forward_guess
from slipocp.ocp.homotopy import solve_tracking
from slipocp.ocp.problem import mesh_times
from slipocp.tracking.verdict import Tracked, consistency_check, forward_gap, status_of

#: a step must shrink the gap ratio (worst forward-vs-collocation RMS over its limit) by this fraction
MIN_GAIN = 0.10


def diagnose(prep, problem: Problem, sol, check: dict) -> dict:
    """Which part of the gap is the mesh's: the forward run on the smoothed contact vs the collocation
    (``mesh_gap_ratio``) beside the exact one (``gap_ratio``); ``cause`` 'mesh' when the smoothed run
    alone fails the acceptance limits, else 'smoothing'."""
    smooth = forward_gap(prep.plant, problem, sol, problem.smoothing)
    mesh_ratio = smooth["gap_ratio"]
    return {"gap_ratio": check.get("gap_ratio"), "mesh_gap_ratio": mesh_ratio,
            "mesh_worst": smooth.get("worst"), "cause": "mesh" if not mesh_ratio <= 1.0 else "smoothing",
            "worst_channel": check.get("worst_channel"), "worst_time_s": check.get("worst_time_s")}


def close_gap(prep, result, first_solve_s: float, progress: bool = False, verbose: bool = False,
              log: Optional[Callable[[str], None]] = None):
    """Try the remedies on an `inconsistent` :class:`~slipocp.tracking.track.Tracked`; returns the best
    one (a new Tracked, or ``result``) with its record in ``.gap``."""
    log = log or (lambda m: None)
    hz = result.problem.homotopy
    t0 = time.perf_counter()
    diag = diagnose(prep, result.problem, result.sol, result.check)
    record = {"needed": True, "status_before": result.status, "worst_before": result.check.get("worst"),
              "diagnosis": diag, "attempts": [], "budget_s": hz.gap_budget * first_solve_s}
    log(f"inconsistent ({result.check.get('worst')}): the forward run on the smoothed contact "
        f"{'also departs' if diag['cause'] == 'mesh' else 'follows the collocation'} (gap ratio "
        f"{diag['mesh_gap_ratio']:.2f} vs {diag['gap_ratio']:.2f}): the {diag['cause']} first")
    order = ["mesh", "smoothing"] if diag["cause"] == "mesh" else ["smoothing", "mesh"]
    best = result
    for remedy in order:
        for change, label in _steps(remedy, result.problem):
            problem = change(best.problem)   # on top of what the best solution so far was solved with
            if best.status == "converged":
                break
            if time.perf_counter() - t0 > record["budget_s"]:
                record["stopped"] = f"budget spent ({hz.gap_budget:g} x the first solve's {first_solve_s:.0f} s)"
                break
            log(f"closing the gap: {label}")
            s0 = time.perf_counter()
            sol = solve_tracking(prep.plant, prep.window, problem, prep.init, progress=progress, verbose=verbose,
                                 guess=_guess(prep, problem, best.sol), log=log, refine_only=True)
            check = consistency_check(prep.plant, problem, sol)
            status = status_of(sol, check)
            ratio = check.get("gap_ratio", float("inf"))
            att = {"remedy": remedy, "step": label, "status": status, "iterations": sol.iterations,
                   "wall_time_s": time.perf_counter() - s0, "objective": sol.objective, "gap_ratio": ratio,
                   "worst": check.get("worst") if sol.success else f"IPOPT {sol.status}"}
            record["attempts"].append(att)
            gained = sol.success and ratio < (1.0 - MIN_GAIN) * best.check.get("gap_ratio", float("inf"))
            if status == "converged" or gained:
                best = Tracked(sol, check, status, problem, best.rescue, best.tuning)
                att["kept"] = True
            if not gained and status != "converged":
                att["note"] = f"gap not reduced by {MIN_GAIN:.0%}: this remedy cannot help, stopped"
                break
        if best.status == "converged" or "stopped" in record:
            break
    record.update({"status_after": best.status, "worst_after": best.check.get("worst"),
                   "check_after": {k: best.check.get(k) for k in ("gap_ratio", "worst_channel", "worst_time_s")},
                   "wall_time_s": time.perf_counter() - t0,
                   "settings": _settings(best.problem, result.problem)})
    record["advice"] = advice(record, best.problem)
    best.gap = record
    return best


def _steps(remedy: str, first: Problem):
    """(change, label) of each step of one remedy: ``change(problem)`` sets the smoothing widths to the
    first solve's times a factor, or the mesh to its intervals times ``gap_mesh_factor``, leaving the
    other setting as the best solution so far had it."""
    hz = first.homotopy
    if remedy == "smoothing":
        for f in hz.gap_smoothing_factors:
            sm = first.smoothing.scaled(f).model_copy(update={"continuation": (1.0,)})
            yield (lambda p, sm=sm: p.model_copy(update={"smoothing": sm})), f"contact smoothing widths x{f:g}"
    elif hz.gap_mesh_factor > 1:
        n = first.mesh.intervals * hz.gap_mesh_factor
        yield (lambda p: p.model_copy(update={"mesh": p.mesh.model_copy(update={"intervals": n})})), f"mesh {n} intervals"


def _guess(prep, problem: Problem, sol):
    """The solution as the start on ``problem``'s final mesh: its own iterate on the same mesh, a
    forward run of its moments (the problem's smoothed contact) on another one."""
    t_points, t_nodes = mesh_times(problem, prep.window.window_s)
    if sol.guess is not None and len(sol.guess.t) == len(t_points):
        return sol.guess
    try:
        return forward_guess(prep.plant, t_points, t_nodes, sol.u, prep.init.q, prep.init.v, problem.smoothing,
                             "forward simulation of the inconsistent solution")
    except RuntimeError:
        return sol.guess


def _settings(now: Problem, before: Problem) -> dict:
    """What the kept solution was solved with, where it differs from the problem file."""
    out = {}
    if now.mesh.intervals != before.mesh.intervals:
        out["mesh.intervals"] = now.mesh.intervals
    if now.smoothing.friction_width_N != before.smoothing.friction_width_N:
        out["smoothing widths x"] = round(now.smoothing.friction_width_N / before.smoothing.friction_width_N, 6)
    return out


def advice(record: dict, problem: Problem) -> str:
    """What to change next, in settings a user can pass (--set KEY=VALUE)."""
    if record.get("status_after") == "converged":
        done = ", ".join(f"{k} {v:g}" for k, v in record["settings"].items())
        return f"closed by {done}; to start there next time: " + _as_sets(record["settings"], problem)
    diag, tried = record["diagnosis"], record["attempts"]
    last = record.get("check_after") or {}
    where = (f"{last['worst_channel']} departs most at {last['worst_time_s'] * 1e3:.0f} ms"
             if last.get("worst_time_s") is not None else "the forward simulation failed")
    hz = problem.homotopy
    next_sets = []
    if diag["cause"] == "smoothing" or any(a["remedy"] == "smoothing" and a.get("kept") for a in tried):
        smallest = min(hz.gap_smoothing_factors, default=1.0)
        next_sets.append(f"--set homotopy.gap_smoothing_factors=[{smallest:g},{smallest / 3:.3g}]")
    n = problem.mesh.intervals * max(hz.gap_mesh_factor, 2)
    next_sets.append(f"--set mesh.intervals={n}")
    if "stopped" in record:
        next_sets.append(f"--set homotopy.gap_budget={2 * hz.gap_budget:g}")
    lim = problem.acceptance
    cause = ("the mesh's: the forward run on the solver's own smoothed contact misses too" if diag["cause"] == "mesh"
             else "the contact smoothing's: the forward run on the smoothed contact follows the collocation")
    return (f"{where}; the gap was {cause} ({diag['mesh_gap_ratio']:.2f} x the limit, exact contact "
            f"{diag['gap_ratio']:.2f} x); try " + " or ".join(next_sets)
            + f"; or accept a larger gap with --set acceptance.consistency_rotation_rms_deg="
              f"{2 * lim.consistency_rotation_rms_deg:g} (the slips then replay moments that miss the tracked "
              "motion by that much); see the trial's warnings for what the model cannot do")


def _as_sets(settings: dict, problem: Problem) -> str:
    out = []
    if "mesh.intervals" in settings:
        out.append(f"--set mesh.intervals={settings['mesh.intervals']}")
    if "smoothing widths x" in settings:
        f = settings["smoothing widths x"]
        out.append(f"--set smoothing.continuation=[1.0,{f:g}]")
    return " ".join(out)
