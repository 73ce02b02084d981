"""One dry solution's passive slip trials (paper §2 last paragraph): the plant integrated forward
from the dry initial state with the dry joint moments, the trailing foot dry (mu = 1) and the
leading foot at mu (exact contact, CVODES), and each trial's metrics against the dry replay.

Shared by the sweep job (:func:`slipocp.slip.sweep.run`) and `slipocp compare`
(:mod:`slipocp.jobs.compare`); it builds the simulator once and runs any set of mu.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from slipocp import analysis
from slipocp.config import SlipSweep
from slipocp.conventions import grf_rows, mu_vector
from slipocp.model.plant import Plant
from slipocp.model.simulate import Simulator, Trajectory


class SlipStudy:
    """Trials of one dry solution: built once, run for any set of mu."""

    def __init__(self, plant: Plant, sol: dict, leg: str, cfg: SlipSweep, threads: Optional[int] = None,
                 sim=None):
        """``sim``: another replay with the Simulator's ``run`` / ``run_many`` (the muscle-driven
        excitation replay, :class:`slipocp.muscles.simulate.MuscleSimulator`, whose controls are
        ``sol["u"]``); default the exact-contact moment replay."""
        self.plant, self.sol, self.leg, self.cfg = plant, sol, leg, cfg
        self.sim = sim if sim is not None else Simulator.exact(plant, sol["t_nodes"], cfg, threads=threads)
        jid, point = analysis.heel_point(plant, leg)
        self.heel = plant.dyn.point_kinematics([jid], point.reshape(3, 1), name="heel")
        self._heel_maps: dict = {}
        self._dry_heel = None
        self.dry = self.trial(1.0)
        self._dry_heel = self.heel_xv(self.dry)

    def trial(self, mu: float) -> Trajectory:
        return self.sim.run(self.sol["q0"], self.sol["v0"], self.sol["u"], mu_vector(self.leg, mu))

    def trials(self, mus: Sequence[float], progress=None) -> list[Trajectory]:
        """Trials in chunks (one mapped, multi-threaded call per chunk) with a progress callback."""
        out = []
        chunk = max(2, 2 * self.sim.threads)
        for i in range(0, len(mus), chunk):
            part = [mu_vector(self.leg, m) for m in mus[i:i + chunk]]
            out += self.sim.run_many(self.sol["q0"], self.sol["v0"], self.sol["u"], part)
            if progress:
                progress(len(part))
        return out

    def heel_xv(self, tr: Trajectory) -> tuple[np.ndarray, np.ndarray]:
        """The leading heel's x and x-velocity along a trial (the dry one's computed once)."""
        if tr is self.dry and self._dry_heel is not None:
            return self._dry_heel
        n = len(tr.t)
        if n not in self._heel_maps:   # one mapped function per length, not one per trial
            self._heel_maps[n] = self.heel.map(n)
        pos, vel = self._heel_maps[n](tr.q, tr.v)
        return np.asarray(pos)[0], np.asarray(vel)[0]

    def metrics(self, tr: Trajectory) -> dict:
        if not tr.success:
            return {"success": False}
        hx, hv = self.heel_xv(tr)
        dx, dv = self.heel_xv(self.dry)
        m = analysis.slip_metrics(tr.t, tr.q, self.dry.q, hx, dx, hv, dv, self.plant.pm.idx_q, self.leg,
                                  self.cfg.onset_threshold_deg)
        shear, normal = grf_rows(self.leg)
        m["peak_rcof_leading"] = analysis.optional(analysis.peak_rcof(tr.t, tr.grf[shear], tr.grf[normal])[0])
        m.update(analysis.slip_realism(tr.t, tr.q, tr.grf, self.plant.pm.idx_q, self.leg))
        m["heel_slip_on_floor_m"] = analysis.heel_slip_on_floor(tr.t, hx, dx, m["leading_foot_lift_s"],
                                                                 normal=tr.grf[normal])
        m["success"] = True
        return m
