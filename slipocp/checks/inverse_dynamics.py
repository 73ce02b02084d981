"""Inverse dynamics of a dry run: why its joint moments differ from OpenSim's ID (issue 12).

Every case is ``pinocchio.rnea`` on the run's own model (:mod:`slipocp.model.planar`), so the cases differ
only in what is put in:

* kinematics - the data's (the window's smoothing splines and their derivatives, as
  :mod:`slipocp.tracking.prepare` gives them) or the solved ones (q, v at the collocation points of
  ``solution.npz``, a recovered from the Radau IIA velocity defects, :func:`collocation_accelerations`);
* foot loads - the force plates' (smoothed) GRF at the plate CoP on the foot in contact, as
  OpenSim's ExternalLoads apply them (``calcn_*``), or the solved contact model's: its element
  forces, or their resultant at the model's CoP on the floor.

At a dynamics point of a converged run, rnea(solved kinematics, solved element forces) = solved +
passive moments (the NLP's constraint, :mod:`slipocp.ocp.problem`) to the constraint tolerance
(:meth:`RunInverseDynamics.consistency`).  Swapping one input at a time says which part of the gap to
OpenSim's ID comes from the model / filtering, the kinematics and the GRF / CoP.  rnea is a bottom-up
sum on a tree (a leg's joint moments depend only on its motion and its foot's loads), so the pelvis
residuals of the data's ID do not enter the joint moments.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

from slipocp.checks.opensim import pinocchio_id
from slipocp.conventions import DRY, FEET
from slipocp.data import extract_window, load_trial
from slipocp.formats.kinematics import read_inverse_dynamics
from slipocp.model.controls import interpolate_moments
from slipocp.model.passive import passive_torques
from slipocp.model.planar import foot_x_function
from slipocp.model.plant import Plant
from slipocp.ocp.transcription import get_scheme
from slipocp.results.load import load_run


def collocation_accelerations(t: np.ndarray, v: np.ndarray, scheme_name: str) -> np.ndarray:
    """Accelerations (nv, Pd) at the dynamics points of a collocation solution, recovered from its
    velocities by the scheme's own velocity defects (:meth:`slipocp.ocp.transcription.Scheme.accelerations`)."""
    return get_scheme(scheme_name).accelerations(t, v)


def point_loads_fext(pm, q: np.ndarray, loads: dict) -> np.ndarray:
    """Local-frame fext (6, njoints-1, n) of world forces applied at world points on calcn_<side>:
    ``loads[side] = (fx, fy, px, py)`` each (n,) [N, m] (OpenSim ExternalLoads, force + point)."""
    model, data = pm.model, pm.model.createData()
    out = np.zeros((6, model.njoints - 1, q.shape[1]))
    for k in range(q.shape[1]):
        pin.forwardKinematics(model, data, q[:, k])
        for side, (fx, fy, px, py) in loads.items():
            jid = pm.joint_of[f"calcn_{side}"]
            oM = data.oMi[jid]
            f_local = oM.rotation.T @ np.array([fx[k], fy[k], 0.0])
            p_local = oM.actInv(np.array([px[k], py[k], 0.0]))
            out[0:3, jid - 1, k] += f_local
            out[3:6, jid - 1, k] += np.cross(p_local, f_local)
    return out


@dataclass
class RunInverseDynamics:
    """A dry run folder's inputs for the cases: the plant, the data window, the solution arrays."""

    plant: object
    window: object
    problem: object
    sol: dict
    id_file: Path | None

    @classmethod
    def from_run(cls, run_dir: Path) -> "RunInverseDynamics":

        subject, problem, sol, _ = load_run(Path(run_dir))
        plant = Plant(subject, tuple(str(j) for j in sol["actuated"]))
        foot_x = foot_x_function(plant.pm)
        window = extract_window(load_trial(subject, foot_x), subject, foot_x)
        return cls(plant, window, problem, sol, subject.trial.id_file)

    # ------------------------------------------------------------------ inputs
    @property
    def t(self) -> np.ndarray:  # the dynamics points
        return self.sol["t"][1:]

    def solved_kinematics(self) -> tuple:
        s = self.sol
        return s["q"][:, 1:], s["v"][:, 1:], collocation_accelerations(s["t"], s["v"], self.problem.mesh.scheme)

    def data_kinematics(self) -> tuple:
        names = self.plant.pm.coordinate_names
        out = [self.window.coordinates_at(self.t, d) for d in (0, 1, 2)]
        return tuple(np.vstack([c[n] for n in names]) for c in out)

    def plate_loads(self) -> dict:
        """side -> (fx, fy, cop_x, cop_y) of the smoothed plate GRF; zero force where the plate has
        no CoP (normal force below the contact threshold)."""
        out = {}
        for side in FEET:
            g = self.window.grf_at(side, self.t)
            ok = np.isfinite(g.cop_x) & np.isfinite(g.cop_y)
            out[side] = (np.where(ok, g.fx, 0.0), np.where(ok, g.fy, 0.0),
                         np.nan_to_num(g.cop_x), np.nan_to_num(g.cop_y))
        return out

    def solved_contact(self, q: np.ndarray, v: np.ndarray) -> tuple:
        """(fext of the smoothed contact elements, side -> (fx, fy, cop_x, floor y)) at states q, v."""
        n = q.shape[1]
        fext, grf, cop = self.plant.contact(self.problem.smoothing).forces.map(n)(q, v, np.tile(np.reshape(DRY, (2, 1)), (1, n)))
        fext = np.asarray(fext).reshape(6, self.plant.pm.model.njoints - 1, n, order="F")
        grf, cop, floor = np.asarray(grf), np.asarray(cop), self.plant.contact_params.floor_height_m
        loads = {s: (grf[2 * i], grf[2 * i + 1], cop[i], np.full(n, floor)) for i, s in enumerate(FEET)}
        return fext, loads

    def passive(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:  # passive joint moments (nv, n)
        pm = self.plant.pm
        qs, vs = ca.SX.sym("q", pm.model.nq), ca.SX.sym("v", pm.model.nv)
        f = ca.Function("passive", [qs, vs], [passive_torques(pm, self.plant.subject.passive, qs, vs)])
        return np.asarray(f.map(q.shape[1])(q, v))

    def pelvis_offsets(self) -> np.ndarray:
        """(nq,) the initial-state fit's pelvis offsets (solved q0 - data at t = 0), 0 elsewhere."""
        q0 = self.window.coordinates_at(np.array([0.0]))
        off = np.zeros(self.plant.nq)
        for n in ("pelvis_tx", "pelvis_ty", "pelvis_tilt"):
            off[self.plant.idx(n)] = self.sol["q0"][self.plant.idx(n)] - q0[n][0]
        return off

    def joint_x(self, q: np.ndarray, joint: str) -> np.ndarray:
        """World x (n,) [m] of a joint's origin (e.g. hip_flexion_l: the hip centre) at poses q."""
        model, data = self.plant.pm.model, self.plant.pm.model.createData()
        jid = self.plant.pm.joint_of[joint]
        out = np.empty(q.shape[1])
        for k in range(q.shape[1]):
            pin.forwardKinematics(model, data, q[:, k])
            out[k] = data.oMi[jid].translation[0]
        return out

    def active(self) -> np.ndarray:
        """Solved moments (nv, n) at the dynamics points (0 on unactuated coordinates)."""
        u = interpolate_moments(self.sol["t_nodes"], self.sol["u"], self.t)
        return self.plant.B @ u

    def opensim_id(self) -> dict:
        t_file = self.window.heel_contact_s + self.t
        t_id, moments, _ = read_inverse_dynamics(self.id_file, self.plant.actuated, window=(t_file[0], t_file[-1]))
        return {n: np.interp(t_file, t_id, m) for n, m in moments.items()}

    # ------------------------------------------------------------------ cases
    def cases(self) -> dict:
        """Net moments (nv, n) per case (see the module docstring); 'solved_active' is what
        summary.json's moments_vs_id compares (net minus passive)."""
        pm = self.plant.pm
        qs, vs, as_ = self.solved_kinematics()
        qd, vd, ad = self.data_kinematics()
        plate = self.plate_loads()
        fext_s, loads_s = self.solved_contact(qs, vs)
        mixed = {s: loads_s[s][:2] + plate[s][2:] for s in FEET}       # solved force at the plate CoP
        qo = qd + self.pelvis_offsets()[:, None]                       # the data pose moved as the fit moves t = 0
        rnea = lambda q, v, a, f: pinocchio_id(pm, q, v, a, f)          # noqa: E731
        zero = np.zeros_like(qs)
        return {
            "data": rnea(qd, vd, ad, point_loads_fext(pm, qd, plate)),
            "solved_kin_plate_grf": rnea(qs, vs, as_, point_loads_fext(pm, qs, plate)),
            "data_kin_solved_grf": rnea(qd, vd, ad, point_loads_fext(pm, qd, loads_s)),
            "data_kin_solved_force_plate_cop": rnea(qd, vd, ad, point_loads_fext(pm, qd, mixed)),
            "solved": rnea(qs, vs, as_, fext_s),
            "solved_resultant": rnea(qs, vs, as_, point_loads_fext(pm, qs, loads_s)),
            "solved_active": self.active(),
            "solved_passive": self.passive(qs, vs),
            "data_static": rnea(qd, zero, zero, point_loads_fext(pm, qd, plate)),
            "solved_static": rnea(qs, zero, zero, fext_s),
            "solved_static_plate_grf": rnea(qs, zero, zero, point_loads_fext(pm, qs, plate)),
            "data_kin_fit_offsets": rnea(qo, vd, ad, point_loads_fext(pm, qo, plate)),
        }

    def consistency(self, cases: dict | None = None) -> dict:
        """rnea(solved kinematics, solved contact) - (solved moments + passive) [N m]: max |.| over the
        actuated joints and over the (unactuated, residual-free) pelvis coordinates."""
        c = cases or self.cases()
        d = c["solved"] - c["solved_active"] - c["solved_passive"]
        act = [self.plant.idx(n) for n in self.plant.actuated]
        pelvis = [self.plant.idx(n) for n in ("pelvis_tx", "pelvis_ty", "pelvis_tilt")]
        return {"max_abs_actuated_Nm": float(np.abs(d[act]).max()), "max_abs_pelvis": float(np.abs(d[pelvis]).max())}


def compare(a: np.ndarray, b: np.ndarray) -> dict:
    """RMSE, signed peaks (largest |.|) and Pearson r of two moment histories (n,)."""
    r = float(np.corrcoef(a, b)[0, 1]) if np.std(a) > 0 and np.std(b) > 0 else float("nan")
    return {"rmse_Nm": float(np.sqrt(np.mean((a - b) ** 2))), "peak_Nm": float(a[np.argmax(np.abs(a))]),
            "peak_ref_Nm": float(b[np.argmax(np.abs(b))]), "r": r}


def rms(x: np.ndarray) -> float:  # root mean square
    return float(np.sqrt(np.mean(np.asarray(x, float) ** 2)))
