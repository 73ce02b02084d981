"""Is a dry solution what the model does?  The forward simulation of its moments from its initial
state (exact contact, mu = 1, the slip trials' plant) against the solver's own trajectory - the
verdict `converged` / `inconsistent` / `failed` of :mod:`slipocp.tracking.track` - and the same
comparison with the solver's *smoothed* contact, which tells the two causes of a gap apart
(:func:`forward_gap`): the collocation mesh (the smoothed forward run already departs) or the contact
smoothing (it follows the collocation, only the exact law departs)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from slipocp import analysis
from slipocp.config import Problem, Smoothing
from slipocp.conventions import DRY, GRF_CHANNELS
from slipocp.model.simulate import Simulator
from slipocp.ocp.solution import DrySolution


def consistency_check(plant, problem: Problem, sol: DrySolution) -> dict:
    """Forward simulation (exact contact, mu = 1) of a solution's moments from its initial state,
    compared with the solver's own trajectory: RMS per joint [deg], per GRF channel [N], verdict."""
    sim = Simulator.exact(plant, sol.t_nodes, problem.slip)
    return compare_forward(plant, problem, sol, sim.run(sol.q0, sol.v0, sol.u, DRY))


def forward_gap(plant, problem: Problem, sol: DrySolution, smoothing: Optional[Smoothing]) -> dict:
    """:func:`compare_forward` with the forward run on the contact model the NLP used (``smoothing``;
    the integrator of :func:`slipocp.ocp.guess.forward_guess`): a gap here is the mesh's."""
    sim = Simulator(plant, sol.t_nodes, smoothing, rtol=1e-7, atol=1e-9, substeps=20, jit="auto")
    return compare_forward(plant, problem, sol, sim.run(sol.q0, sol.v0, sol.u, DRY))


def compare_forward(plant, problem: Problem, sol: DrySolution, fwd) -> dict:
    """A forward trajectory ``fwd`` against the solution: RMS per joint [deg] and per GRF channel [N],
    the verdict against ``problem.acceptance``, ``gap_ratio`` (worst RMS over its limit, rotations and
    GRF alike: <= 1 passes), the worst channel and when it departs most (``worst_time_s``)."""
    lim = problem.acceptance
    bw = plant.total_weight()
    out = {"forward_success": bool(fwd.success), "limits": {"rotation_rms_deg": lim.consistency_rotation_rms_deg,
                                                             "grf_rms_N": lim.consistency_grf_rms_fraction_bw * bw},
           "forward": fwd}
    if not fwd.success:
        return {**out, "ok": False, "rms_deg": {}, "grf_rms_N": {}, "max_rms_deg": None, "max_grf_rms_N": None,
                "worst": "forward simulation failed", "gap_ratio": float("inf"), "worst_channel": None,
                "worst_time_s": None}
    joints = [n for n in plant.pm.coordinate_names if n not in ("pelvis_tx", "pelvis_ty")]
    rms = analysis.consistency(fwd.t, fwd.q, sol.t, sol.q, joints, plant.pm.idx_q)
    grf_col = analysis.interpolate(sol.t, sol.grf, fwd.t)
    grf_rms = {c: float(np.sqrt(np.mean((fwd.grf[k] - grf_col[k]) ** 2))) for k, c in enumerate(GRF_CHANNELS)}
    tracked = {n: rms[n] for n in problem.tracking.rotations if n in rms}
    worst_rot = max(tracked, key=tracked.get)
    worst_grf = max(grf_rms, key=grf_rms.get)
    ok_rot = tracked[worst_rot] <= lim.consistency_rotation_rms_deg
    ok_grf = grf_rms[worst_grf] <= out["limits"]["grf_rms_N"]
    worst = (f"{worst_rot} {tracked[worst_rot]:.2f} deg RMS (limit {lim.consistency_rotation_rms_deg:g}), "
             f"{worst_grf} {grf_rms[worst_grf]:.1f} N RMS (limit {out['limits']['grf_rms_N']:.1f})")
    r_rot = tracked[worst_rot] / lim.consistency_rotation_rms_deg
    r_grf = grf_rms[worst_grf] / out["limits"]["grf_rms_N"]
    channel = worst_rot if r_rot >= r_grf else worst_grf
    if channel in GRF_CHANNELS:
        diff = fwd.grf[GRF_CHANNELS.index(channel)] - grf_col[GRF_CHANNELS.index(channel)]
    else:
        k = plant.pm.idx_q[channel]
        diff = fwd.q[k] - analysis.interpolate(sol.t, sol.q[k:k + 1], fwd.t)[0]
    return {**out, "ok": bool(ok_rot and ok_grf), "rms_deg": rms, "tracked_rms_deg": tracked, "grf_rms_N": grf_rms,
            "max_rms_deg": max(tracked.values()), "max_grf_rms_N": grf_rms[worst_grf], "worst": worst,
            "gap_ratio": float(max(r_rot, r_grf)), "worst_channel": channel,
            "worst_time_s": float(fwd.t[int(np.argmax(np.abs(diff)))])}


def status_of(sol: DrySolution, check: dict) -> str:
    if not sol.success:
        return "failed"
    return "converged" if check["ok"] else "inconsistent"


@dataclass
class Tracked:
    """A dry solve with its verdict, and what it took to get there."""

    sol: DrySolution
    check: dict
    status: str
    problem: Problem
    rescue: dict = field(default_factory=lambda: {"needed": False})
    tuning: list = field(default_factory=list)
    #: wall time [s] of the first staged solve (``solve_s``), its forward-simulation verdict
    #: (``verdict_s``), the swarm rescue with its re-solve and verdict (``rescue_s``), weight tuning
    timing: dict = field(default_factory=dict)
    #: the way forward from `inconsistent` (slipocp.tracking.gap.close_gap): diagnosis, attempts, advice
    gap: dict = field(default_factory=lambda: {"needed": False})
