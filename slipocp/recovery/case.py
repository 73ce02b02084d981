"""Active slip recovery (beyond the paper, issue 16): the least corrective moment that arrests a slip.

The paper (§4) ends qualitatively: below the critical mu "early and appropriate active corrective
responses" are needed.  Here, for one dry run, one leading-foot mu and one reaction latency L:

* **Passive phase** 0 <= t <= L: the model is driven by the dry moments exactly, exact contact,
  integrated forward (:class:`slipocp.model.simulate.Simulator`, as the slip trials of :mod:`slipocp.slip.sweep`).
* **Corrective phase** L <= t <= T (T = ``recovery.horizon_s``): moments dU on the joints of
  ``recovery.joints`` (default the leading hip and knee) are added to the dry ones.  dU is piecewise
  linear on the dry run's 10 ms moment-node grid with dU(L) = 0 (a reaction that starts at L, no jump).
  Beyond the dry window (190 ms) the dry moments are held at their last node's value: the data say
  nothing about the gait there, and holding is the passive continuation both the dry replay and
  the slip share.
* **Effort** E = int_L^T sum_j dU_j(t)^2 dt [N^2 m^2 s], exact for the piecewise-linear dU (mass
  matrix dt/6 (1 4 1)); the peak |dU| per joint, its time and sign are reported beside it.
* **No-fall criterion**, every part relative to the *dry replay* (mu = 1, same dry moments, exact
  contact) at the same instant, so a trial that does not slip meets it with dU = 0:

  1. slip distance: the leading heel's extra forward travel <= ``slip_max_m`` (0.10 m) all along
     [0, T] - slips longer than ~10 cm mostly end in falls (Brady et al. 2000; Leamon & Li 1990 class
     > 10 cm slides as hazardous);
  2. pelvis height: no more than ``pelvis_drop_max_m`` (5 cm) below the dry replay's, all along
     [0, T] - a collapsing stance leg (the knee-flexion fall of the passive slips, Table 1);
  3. slip arrested: extra *forward* heel velocity <= ``slip_velocity_max_m_s`` (0.10 m/s) at T, as its
     mean over the last 20 ms in the forward run (:data:`ARREST_WINDOW_S`: the exact-contact heel
     chatters).  One-sided: a heel drawn back towards the body is the recovery (Cham & Redfern 2001b),
     not a slip;
  4. balance: the extrapolated centre of mass (Hof et al. 2005) x_com + v_com / omega0,
     omega0 = sqrt(g / l) with l the CoM height at heel contact, measured from the leading heel,
     no more than ``xcom_margin_m`` (5 cm) further behind than the dry step's at T - the backward
     loss of balance of a forward slip (Pai & Iqbal 1999's feasible-stability idea, relative to dry);
  5. every joint within the model's ranges of motion (collocation bounds; checked forward).

  The horizon T = 0.30 s lets the slowest latency of the map (200 ms) act for 100 ms and ends
  where Cham & Redfern's subjects had their corrective moments near peak (~200-350 ms).

* **Solve**: direct collocation on [L, T] from the exactly simulated state at L, with the smoothed
  friction of the dry solve (``smoothing``), the problem's Radau IIA scheme
  (:mod:`slipocp.ocp.transcription`), the point-wise sparse derivatives of :mod:`slipocp.codegen.structured`
  and IPOPT (:mod:`slipocp.ocp.ipopt`).  The collocation aims at ``collocation_margin`` (80 %) of each
  limit, so that the smoothed-vs-exact friction difference does not decide the verdict; the
  smoothing widths are the dry solve's times ``smoothing_factor``.  When the forward run still
  misses the criterion, up to ``retries`` re-solves shift each collocation limit by the forward
  run's excess over the collocation (a fixed-point correction of the smoothing bias), warm-started.
* **Verdict** by forward simulation of the whole [0, T] with exact contact, dry + dU moments:
  ``recovered`` only when the forward run meets the criterion.  Otherwise ``fall`` (reason
  ``infeasible``: a path limit is already broken before L, or IPOPT proves the constraints
  infeasible) or ``undecided`` (reason ``solver trouble``: IPOPT failed otherwise, or its solution
  fails forward - no proof either way, so not called a fall).  When
  the passive forward run (dU = 0) already meets the criterion, E = 0 is the global minimum and no
  NLP is solved.

:func:`recovery_cell` computes one cell from plain arguments and returns a plain dict (picklable,
for Dask studies); :mod:`slipocp.recovery.map` runs the grid and writes the run folder.
"""
from __future__ import annotations

import functools
import hashlib
import math
from pathlib import Path
from typing import Optional

import casadi as ca
import numpy as np

from slipocp.analysis import heel_point
from slipocp.config import Problem
from slipocp.conventions import DRY, GRAVITY, mu_vector, other
from slipocp.errors import InputError
from slipocp.model.controls import interpolate_moments
from slipocp.model.plant import Plant
from slipocp.model.simulate import Simulator, Trajectory
from slipocp.recovery.ocp import mass_matrix, solve_correction
from slipocp.results.load import load_run
from slipocp.slip.sweep import require_good_run

#: the slip-arrest test of the forward run uses the *mean* extra heel velocity over the last 20 ms
#: (extra travel / 20 ms): the exact-contact heel chatters (stick-slip, +-0.2-1.5 m/s within a few ms
#: while its travel changes < 2 mm), so its velocity at the instant T is noise, not the slip's state.
#: The collocation (smoothed friction, no chatter) constrains its velocity at T as the proxy.
ARREST_WINDOW_S = 0.02
#: 3 = the one-sided, windowed slip-arrest test (2: two-sided windowed; 1: two-sided at the instant T);
#: cached cells of an older version are re-judged from their stored corrections (:func:`rejudge`)
CRITERION_VERSION = 3
#: the criterion's channels (sim vs dry replay), each must stay <= its limit
CHANNELS = ("slip_m", "pelvis_drop_m", "slip_velocity_m_s", "xcom_behind_m")
INFEASIBLE_STATUS = {"Infeasible_Problem_Detected"}


class RecoveryCase:
    """One dry run prepared for recovery cells: plant, extended moment grid, dry replay to the horizon."""

    def __init__(self, run_dir: Path, problem: Optional[Problem] = None, force: bool = False):

        subject, run_problem, sol, summary = load_run(Path(run_dir))
        self.forced = require_good_run(summary, Path(run_dir), force)
        self.subject, self.sol = subject, sol
        self.fingerprint = run_fingerprint(subject, sol)
        self.problem = problem or run_problem
        self.cfg = self.problem.recovery
        self.plant = Plant(subject, tuple(str(j) for j in sol["actuated"]))
        self.leg = subject.leading_leg
        self.joints = tuple(j.format(leading=self.leg, trailing=other(self.leg)) for j in self.cfg.joints)
        missing = [j for j in self.joints if j not in self.plant.actuated]
        if missing:
            raise InputError(f"joints {missing} are not actuated in this run ({list(self.plant.actuated)})",
                             field="recovery.joints")
        self.S = np.zeros((self.plant.nu, len(self.joints)))
        for k, j in enumerate(self.joints):
            self.S[self.plant.actuated.index(j), k] = 1.0
        self.dt = float(sol["t_nodes"][1] - sol["t_nodes"][0])
        n = int(round(self.cfg.horizon_s / self.dt))
        if abs(n * self.dt - self.cfg.horizon_s) > 1e-9 or n < 2:
            raise InputError(f"must be a multiple of the moment-node step {self.dt:g} s, got {self.cfg.horizon_s}",
                             field="recovery.horizon_s")
        self.T = n * self.dt
        self.t_nodes = self.dt * np.arange(n + 1)
        self.u_dry = interpolate_moments(sol["t_nodes"], sol["u"], self.t_nodes)   # clamped: held beyond
        slip = self.problem.slip
        self.sim = Simulator.exact(self.plant, self.t_nodes, slip)
        self.smoothing = self.problem.smoothing.scaled(self.cfg.smoothing_factor)
        self._kinematics()
        self.dry = self.sim.run(sol["q0"], sol["v0"], self.u_dry, DRY)
        if not self.dry.success:
            raise RuntimeError("the dry replay to the recovery horizon failed to integrate")
        self.dry_raw = self.raw(self.dry)

    # ------------------------------------------------------------------ criterion quantities
    def _kinematics(self) -> None:
        """raw(q, v) = (heel x, pelvis y, heel vx, XcoM - heel x) (4,) as SX expression and Function."""
        pl = self.plant
        jid, point = heel_point(pl, self.leg)
        q, v = ca.SX.sym("q", pl.nq), ca.SX.sym("v", pl.nv)
        pos, vel = pl.dyn.points_expr(q, v, [jid], point.reshape(3, 1))
        com = pl.dyn.com_expr(q)
        vcom = ca.jtimes(com, q, v)
        l0 = float(np.asarray(ca.Function("c", [q], [com])(self.sol["q0"])).ravel()[1]
                   - self.subject.contact.floor_height_m)
        self.omega0 = math.sqrt(GRAVITY / l0)
        raw = ca.vertcat(pos[0, 0], q[pl.idx("pelvis_ty")], vel[0, 0], com[0] + vcom[0] / self.omega0 - pos[0, 0])
        self.raw_fn = ca.Function("recovery_raw", [q, v], [raw])

    def raw(self, tr: Trajectory) -> np.ndarray:
        return np.asarray(self.raw_fn.map(len(tr.t))(tr.q, tr.v))

    @staticmethod
    def deviations(raw: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """CHANNELS (4, n) from raw quantities and the dry replay's at the same times."""
        return np.vstack([raw[0] - ref[0], ref[1] - raw[1], raw[2] - ref[2], ref[3] - raw[3]])

    def limits(self) -> np.ndarray:
        c = self.cfg
        return np.array([c.slip_max_m, c.pelvis_drop_max_m, c.slip_velocity_max_m_s, c.xcom_margin_m])

    def judge(self, tr: Trajectory, until: Optional[float] = None) -> dict:
        """The no-fall criterion on a forward run (path limits over [0, until or T], terminal at T)."""
        if not tr.success:
            return {"met": False, "violations": ["integration failed"]}
        dev = self.deviations(self.raw(tr), self.dry_raw)
        lim = self.limits()
        t_end = self.T if until is None else until
        path = tr.t <= t_end + 1e-12
        w = tr.t >= self.T - ARREST_WINDOW_S - 1e-12
        arrest = float((dev[0, -1] - dev[0, w][0]) / (tr.t[-1] - tr.t[w][0]))
        out = {"slip_max_m": float(dev[0, path].max()), "pelvis_drop_max_m": float(dev[1, path].max()),
               "slip_velocity_end_m_s": arrest, "slip_velocity_at_T_m_s": float(dev[2, -1]),
               "xcom_behind_end_m": float(dev[3, -1]), "heel_slip_velocity_peak_m_s": float(dev[2, path].max()),
               "criterion_version": CRITERION_VERSION}
        bad = []
        for k, key in ((0, "slip_max_m"), (1, "pelvis_drop_max_m")):
            if out[key] > lim[k]:
                t_bad = float(tr.t[path][np.argmax(dev[k, path] > lim[k])])
                bad.append(f"{key} {out[key]:.3f} > {lim[k]:g} (from t = {t_bad:.3f} s)")
        model = self.plant.pm.model
        lo, hi = model.lowerPositionLimit[:, None], model.upperPositionLimit[:, None]
        outside = np.flatnonzero(np.any((tr.q[:, path] < lo - 1e-6) | (tr.q[:, path] > hi + 1e-6), axis=1))
        if outside.size:
            bad.append("outside range of motion: " + " ".join(self.plant.pm.coordinate_names[i] for i in outside))
        if until is None:
            if out["slip_velocity_end_m_s"] > lim[2]:
                bad.append(f"slip_velocity_end_m_s {out['slip_velocity_end_m_s']:+.3f} > {lim[2]:g}")
            if out["xcom_behind_end_m"] > lim[3]:
                bad.append(f"xcom_behind_end_m {out['xcom_behind_end_m']:.3f} > {lim[3]:g}")
        out["violations"] = bad
        out["met"] = not bad
        return out

    def forward(self, mu: float, du_nodes: np.ndarray) -> Trajectory:
        """Exact-contact forward run over [0, T] with the dry moments + S dU (nodes (nj, M))."""
        return self.sim.run(self.sol["q0"], self.sol["v0"], self.u_dry + self.S @ du_nodes, mu_vector(self.leg, mu))

    def latency_index(self, latency: float) -> int:
        if not (isinstance(latency, (int, float)) and math.isfinite(latency)):
            raise InputError(f"latency must be a finite number of seconds, got {latency!r}", field="--latency")
        k = int(round(latency / self.dt))
        if abs(k * self.dt - latency) > 1e-9 or not 0 < k < len(self.t_nodes) - 1:
            raise InputError(f"latency must be a multiple of {self.dt:g} s inside (0, {self.T:g}) s, got {latency}",
                             field="--latency")
        return k


def run_fingerprint(subject, sol: dict) -> str:
    """SHA-256 of what a recovery cell computes from the dry run: its solution arrays (moments,
    initial state, grids), its resolved subject (model, shoe, contact) and, for an .osim model, that
    file's content.  A cell cached under another fingerprint belongs to other moments or another model."""
    h = hashlib.sha256(subject.model_dump_json().encode())
    for key in sorted(sol):
        a = np.ascontiguousarray(sol[key])
        h.update(f"\0{key}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    osim = subject.model.osim_file if subject.model.source == "osim" else None
    if osim is not None and Path(osim).is_file():
        h.update(Path(osim).read_bytes())
    return h.hexdigest()


def effort(du_nodes: np.ndarray, dt: float) -> float:
    """E = int sum_j dU_j^2 dt [N^2 m^2 s] of piecewise-linear dU (nj, M)."""
    M = mass_matrix(du_nodes.shape[1], dt)
    return float(np.einsum("jk,kl,jl->", du_nodes, M, du_nodes))


@functools.lru_cache(maxsize=4)
def _case(run_dir: str, problem_json: Optional[str], force: bool, stamp: tuple) -> RecoveryCase:
    problem = None if problem_json is None else Problem.model_validate_json(problem_json)
    return RecoveryCase(Path(run_dir), problem, force)


def _stamp(run_dir: Path) -> tuple:
    """(size, mtime) of the run's files: a run changed on disk is a new case, not the memoised one."""
    out = []
    for name in ("solution.npz", "config.yaml", "summary.json"):
        try:
            st = (run_dir / name).stat()
            out.append((st.st_size, st.st_mtime_ns))
        except OSError:
            out.append(None)
    return tuple(out)


def get_case(run_dir, problem: Optional[Problem] = None, force: bool = False) -> RecoveryCase:
    """The case of a dry run, built once per process (workers of a study reuse it across cells)."""
    run_dir = Path(run_dir).resolve()
    return _case(str(run_dir), None if problem is None else problem.model_dump_json(), force, _stamp(run_dir))


#: a last IPOPT iterate (iteration limit) with scaled constraint violation below this (0.01 = 1 N of
#: dynamics residual) is a candidate correction, its least effort not proven: the exact forward run,
#: not the collocation, decides whether it prevents the fall (on 2 loaded cores a converged solve of
#: the 89-element real trial took 140-500 iterations, 3-9 min; the map budgets 60 + 60 for the retry)
FEASIBLE_VIOLATION = 1e-2


def recovery_cell(run_dir, mu: float, latency: float, problem: Optional[Problem] = None, force: bool = False,
                  progress: bool = False, warm: Optional[dict] = None) -> dict:
    """One cell of the recovery map: plain arguments in, a plain (JSON-able, picklable) dict out.

    ``warm``: the ``solution`` of a cell with the same latency (a warm start; the map passes the
    previous, larger mu's), or ``{"solution": ..., "latency_s": shorter L}`` of the same mu at a
    shorter latency (a study's ``warm_start: shorter_latency``; see
    :func:`slipocp.recovery.ocp.shifted_warm`).  A failed IPOPT solve whose last iterate is feasible (e.g. the iteration
    limit) is still judged forward; if it passes, the cell is recovered with ``effort_upper_bound``
    set (a correction that works, its least effort not proven)."""
    case = get_case(run_dir, problem, force)
    k_lat = case.latency_index(latency)
    L = float(case.t_nodes[k_lat])
    zero = np.zeros((len(case.joints), len(case.t_nodes)))
    passive = case.forward(mu, zero)
    out = {"mu": float(mu), "latency_s": L, "horizon_s": case.T, "joints": list(case.joints),
           "t_nodes": case.t_nodes.tolist(), "forced_on_dry_status": case.forced, "effort_upper_bound": False}
    out["passive"] = case.judge(passive)
    if out["passive"]["met"]:
        return _finish(out, case, zero, passive, "recovered", None, "passive run meets the criterion (dU = 0)",
                       method="passive")
    before = case.judge(passive, until=L)
    if not before["met"]:
        return _finish(out, case, zero, passive, "fall", "infeasible",
                       "already broken before the reaction starts: " + "; ".join(before["violations"]), method="none")
    offsets, attempts = np.zeros(4), []
    for attempt in range(1 + case.cfg.retries):
        res, du, coll, vals = solve_correction(case, mu, k_lat, passive, progress=progress, warm=warm, offsets=offsets)
        out["ipopt"] = {"status": res.return_status, "iterations": res.iterations, "wall_time_s": res.wall_time_s,
                        "objective": res.objective, "max_constraint_violation": res.max_constraint_violation}
        out["collocation"] = coll
        out["solution"] = {k: np.asarray(v).tolist() for k, v in vals.items()}
        attempts.append({"offsets": offsets.tolist(), **out["ipopt"]})
        out["attempts"] = attempts
        if res.return_status in INFEASIBLE_STATUS:
            # only the first attempt is the cell's own problem; a retry's shifted limits are stricter
            first = attempt == 0
            return _finish(out, case, zero, passive, "fall" if first else "undecided",
                           "infeasible" if first else "solver trouble",
                           f"IPOPT: {res.return_status}" + (f" on retry {attempt} (limits shifted by the forward "
                                                            "excess; inconclusive)" if attempt else ""), method="ocp")
        if not res.success and res.max_constraint_violation > FEASIBLE_VIOLATION:
            return _finish(out, case, zero, passive, "undecided", "solver trouble",
                           f"IPOPT: {res.return_status} (constraint violation {res.max_constraint_violation:.1e})",
                           method="ocp")
        fwd = case.forward(mu, du)
        verdict = case.judge(fwd)
        attempts[-1]["forward_violations"] = verdict["violations"]
        if verdict["met"]:
            out["effort_upper_bound"] = not res.success
            note = "" if res.success else f" (IPOPT: {res.return_status}, feasible iterate; effort is an upper bound)"
            return _finish(out, case, du, fwd, "recovered", None,
                           "forward run (exact contact) meets the criterion" + note
                           + (f" after {attempt} limit correction(s)" if attempt else ""), method="ocp")
        offsets = offsets + _excess(verdict, coll["end_deviations"])
        warm = vals
    return _finish(out, case, du, fwd, "undecided", "solver trouble",
                   f"forward run disagrees with the collocation (IPOPT: {res.return_status}, {len(attempts)} "
                   "attempt(s)): " + "; ".join(verdict["violations"]), method="ocp")


def _excess(verdict: dict, coll: dict) -> np.ndarray:
    """How much further the forward run went than the collocation on each criterion channel (the
    shift of the collocation's limits for the next attempt; limits only tighten)."""
    keys = ("slip_max_m", "pelvis_drop_max_m", "slip_velocity_end_m_s", "xcom_behind_end_m")
    return np.maximum(np.array([verdict[k] - coll[k] for k in keys]), 0.0)


def _finish(out: dict, case: RecoveryCase, du: np.ndarray, tr: Trajectory, status: str, reason: Optional[str],
            detail: str, method: str) -> dict:
    """Verdict, effort, peaks and the forward run's motion (lists) into the cell's dict."""
    out.update({"status": status, "reason": reason, "detail": detail, "method": method,
                "forward": case.judge(tr) if tr.success else {"met": False, "violations": ["integration failed"]}})
    out["effort_N2m2s"] = effort(du, case.dt)
    peaks = {}
    for j, name in enumerate(case.joints):
        k = int(np.argmax(np.abs(du[j])))
        peaks[name] = {"peak_abs_Nm": float(abs(du[j, k])), "peak_time_s": float(case.t_nodes[k]),
                       "sign_at_peak": int(np.sign(du[j, k])), "mean_Nm": float(du[j].mean())}
    out["peaks"] = peaks
    out["du_nodes"] = du.tolist()
    forces = case.plant.contact(None).forces
    if tr.success:
        mu2 = np.repeat(np.asarray(tr.mu, float).reshape(2, 1), len(tr.t), 1)
        cop = np.asarray(forces.map(len(tr.t))(tr.q, tr.v, mu2)[2])
        out["motion"] = {"t": tr.t.tolist(), "q": tr.q.tolist(), "grf": tr.grf.tolist(), "cop": cop.tolist(),
                         "u": tr.u.tolist()}
    return out


def rejudge(run_dir, cell: dict, problem: Optional[Problem] = None, force: bool = False) -> dict:
    """A cached cell judged by an older criterion (``criterion_version``), judged again from its stored
    correction dU: one exact-contact forward run, no new solve.  Cells without a candidate correction
    (passive, broken before L, IPOPT failed) keep their verdict unless the passive run now passes."""
    if (cell.get("forward") or {}).get("criterion_version") == CRITERION_VERSION:
        return cell
    case = get_case(run_dir, problem, force)
    mu = cell["mu"]
    zero = np.zeros((len(case.joints), len(case.t_nodes)))
    passive = case.forward(mu, zero)
    out = {k: v for k, v in cell.items() if k not in ("status", "reason", "detail", "forward", "motion", "peaks")}
    out["passive"] = case.judge(passive)
    out["rejudged_from"] = {k: cell.get(k) for k in ("status", "reason", "detail")}
    if out["passive"]["met"]:
        return _finish(out, case, zero, passive, "recovered", None, "passive run meets the criterion (dU = 0)",
                       method="passive")
    du = np.asarray(cell["du_nodes"])
    if cell.get("method") != "ocp" or not np.any(du):
        return _finish(out, case, zero, passive, cell["status"], cell["reason"], cell["detail"], method=cell["method"])
    fwd = case.forward(mu, du)
    verdict = case.judge(fwd)
    ipopt_ok = (cell.get("ipopt") or {}).get("status") in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    if verdict["met"]:
        out["effort_upper_bound"] = not ipopt_ok
        note = "" if ipopt_ok else " (IPOPT stopped at its iteration limit on a feasible iterate; effort is an upper bound)"
        return _finish(out, case, du, fwd, "recovered", None, "forward run (exact contact) meets the criterion" + note,
                       method="ocp")
    return _finish(out, case, du, fwd, "undecided", "solver trouble", "forward run disagrees with the collocation: "
                   + "; ".join(verdict["violations"]), method="ocp")
