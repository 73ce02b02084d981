"""The muscle-driven plant: the paper's model with its leg joints driven by the ``.osim``'s Hill muscles.

Generalised forces (compare :class:`slipocp.model.plant.Plant`, whose pieces it reuses):

    tau_total = r(q)^T F(q, v, a[, F~_T]) + B u + tau_passive,non-muscle(q, v) + J^T F_contact(q, v, mu)

* r(q)^T F: the muscles' moments, r = -dL/dq from the path geometry (:mod:`slipocp.muscles.geometry`),
  F the tendon forces (:mod:`slipocp.muscles.dynamics`) of activations a (states, driven by the
  excitations through the activation dynamics) and, with a compliant tendon, the normalised tendon
  forces F~_T (states);
* B u: joint moments at the paper's 7 actuated joints: at the joints no muscle crosses
  (``muscles.torque_joints``, the lumbar) the model's own actuator, as in the torque-driven problem;
  at the muscle-driven joints small penalised *reserve* moments (reported);
* tau_passive,non-muscle: :func:`slipocp.model.passive.passive_torques` of the subject's passive
  model **without double counting**: Anderson's (1999) double exponentials at hips, knees and ankles
  are measurements of the whole joint's passive moment, muscles included, and the muscle fibres'
  own passive force-length curves now carry that part; with ``muscles.joint_passive: non_muscle``
  (default) those three rows are removed (k1 = k3 = 0) and what no muscle represents stays - the
  joint damping (0.1 N m s/rad), the knee extension stop (ligaments, bone), the MTP springs and the
  lumbar's double exponential (no trunk muscles in the model).  ``full`` keeps Anderson's rows too
  (counting the muscles' passive elasticity twice; for comparison only).

State x = (q, v, a, [F~_T]); inputs: excitations e (nm,) and joint moments u (7,).
"""
from __future__ import annotations

from typing import Optional

import casadi as ca
import numpy as np

from slipocp.config import Muscles, Smoothing, Subject
from slipocp.conventions import ACTUATED_JOINTS
from slipocp.errors import InputError
from slipocp.model.planar import PlanarModel, build_model
from slipocp.model.plant import Plant
from slipocp.muscles.dynamics import MuscleSet
from slipocp.muscles.geometry import MuscleGeometry, for_model
from slipocp.formats.osim_muscles import read_muscles

#: the Anderson double-exponential rows the muscle fibres replace (joint_passive: non_muscle)
MUSCLE_PASSIVE_ROWS = ("hip", "knee", "ankle")


def non_muscle_passive(passive, mode: str):
    """The subject's passive model with the muscle-represented rows removed (``non_muscle``) or kept."""
    if mode == "full" or passive.model != "anderson1999":
        return passive
    update = {row: (0.0, getattr(passive, row)[1], 0.0) + tuple(getattr(passive, row)[3:]) for row in MUSCLE_PASSIVE_ROWS}
    return passive.model_copy(update=update)


class MusclePlant:
    """Model + dynamics + contact + non-muscle passive joints (a :class:`Plant`) + muscles."""

    def __init__(self, subject: Subject, cfg: Muscles, pm: Optional[PlanarModel] = None,
                 elements_per_foot: Optional[int] = None):
        if subject.model.source != "osim" or subject.model.osim_file is None:
            raise InputError("muscle actuation reads the muscles from the subject's OpenSim model: it needs "
                             "model.source: osim with an osim_file", subject.source_file, "model.source")
        self.cfg = cfg
        self.osim_file = subject.model.osim_file
        pm = pm or build_model(subject)
        self.joint_passive = non_muscle_passive(subject.passive, cfg.joint_passive)
        base_subject = subject.model_copy(update={"passive": self.joint_passive})
        self.base = Plant(base_subject, ACTUATED_JOINTS, pm=pm, elements_per_foot=elements_per_foot)
        self.subject = subject
        joints, osim_muscles = read_muscles(self.osim_file)
        self.geometry: MuscleGeometry = for_model(pm, self.osim_file,
                                                  conditional_width_rad=np.radians(cfg.conditional_width_deg),
                                                  frozen_knee_translation=cfg.knee_translation == "frozen")
        self.muscles = MuscleSet.from_osim(osim_muscles, cfg)
        self.nm = self.muscles.n
        self.n_fibre = self.nm if self.muscles.compliant else 0
        self.actuated = ACTUATED_JOINTS
        self.torque_joints = tuple(cfg.torque_joints)
        self.reserve_joints = tuple(j for j in ACTUATED_JOINTS if j not in self.torque_joints)
        self._check_joints()
        self._fns: dict = {}

    # ------------------------------------------------------------------ delegation (Plant's face)
    @property
    def pm(self):
        return self.base.pm

    @property
    def dyn(self):
        return self.base.dyn

    @property
    def nq(self) -> int:
        return self.base.nq

    @property
    def nv(self) -> int:
        return self.base.nv

    @property
    def nu(self) -> int:
        return self.base.nu

    @property
    def feet(self):
        return self.base.feet

    def contact(self, smoothing: Optional[Smoothing] = None):
        return self.base.contact(smoothing)

    def contact_at(self, q, v, mu=None, smoothing=None):
        return self.base.contact_at(q, v, mu, smoothing)

    def idx(self, name: str) -> int:
        return self.base.idx(name)

    def total_weight(self) -> float:
        return self.base.total_weight()

    def elements_per_foot(self) -> dict:
        return self.base.elements_per_foot()

    @property
    def n_muscle_states(self) -> int:
        """Muscle states per muscle set: activations (nm) + normalised tendon forces (nm, compliant)."""
        return self.nm + self.n_fibre

    def _check_joints(self) -> None:
        spanned = self.geometry.spanned()
        crossed = {self.pm.coordinate_names[i] for idx in spanned.values() for i in idx}
        bad = [j for j in self.torque_joints if j in crossed]
        if bad:
            raise InputError(f"muscles.torque_joints {bad} are crossed by muscles; list only joints no muscle "
                             "crosses (they keep a joint moment)", field="muscles.torque_joints")
        bare = [j for j in self.reserve_joints if j not in crossed]
        if bare:
            raise InputError(f"no muscle of {self.osim_file} crosses {bare}: add them to muscles.torque_joints",
                             field="muscles.torque_joints")

    # ------------------------------------------------------------------------------ expressions
    def muscle_expr(self, q, v, act, ft=None, ftdot=None, explicit: bool = True) -> dict:
        """The muscles at (q, v): path lengths and speeds, forces F (nm,), their generalised forces
        tau (nv,) = r^T F, and - compliant tendon - dF~_T/dt (explicit) or the equilibrium residual
        (implicit, given ``ftdot``)."""
        l_mt = self.geometry.length(q)
        r = self.geometry.moment_arm(q)           # (nm, nq) = -dL/dq
        v_mt = -ca.mtimes(r, v)                   # lengthening speed dL/dt
        ms = self.muscles
        if not ms.compliant:
            out = ms.rigid(act, l_mt, v_mt)
        elif explicit:
            out = ms.compliant_explicit(act, ft, l_mt, v_mt)
        else:
            out = ms.compliant_implicit(act, ft, ftdot, l_mt, v_mt)
        out.update({"l_mt": l_mt, "v_mt": v_mt, "r": r, "tau": ca.mtimes(r.T, out["force"])})
        return out

    def applied_expr(self, q, v, u, tau_muscles):
        """B u + tau_passive,non-muscle + r^T F (nv,)."""
        return self.base.applied_expr(q, v, u) + tau_muscles

    def forward_expr(self, x, e, u, mu, smoothing: Optional[Smoothing]) -> dict:
        """Explicit dynamics of x = (q, v, a[, F~_T]) under excitations e (nm,) and joint moments u (7,):
        xdot, grf, cop_x and the muscle quantities."""
        nq, nm = self.nq, self.nm
        q, v, act = x[:nq], x[nq:2 * nq], x[2 * nq:2 * nq + nm]
        ft = x[2 * nq + nm:] if self.n_fibre else None
        m = self.muscle_expr(q, v, act, ft)
        c = self.contact(smoothing).expressions(q, v, mu)
        acc = self.dyn.aba_expr(q, v, self.applied_expr(q, v, u, m["tau"]), c["fext"])
        parts = [v, acc, self.muscles.activation_rate(e, act)] + ([m["ftdot"]] if self.n_fibre else [])
        return {"xdot": ca.vertcat(*parts), "grf": c["grf"], "cop_x": c["cop_x"], "muscle": m}

    def residual_expr(self, q, v, a, act, u, mu, smoothing: Optional[Smoothing], ft=None, ftdot=None,
                      pelvis_residual=None) -> dict:
        """Implicit dynamics: rnea(q, v, a, fext) - applied (nv,) = 0 (and, compliant, the tendon
        equilibrium residual (nm,) = 0), with grf, cop_x and the muscle quantities."""
        m = self.muscle_expr(q, v, act, ft, ftdot, explicit=False)
        c = self.contact(smoothing).expressions(q, v, mu)
        res = self.dyn.rnea_expr(q, v, a, c["fext"]) - self.applied_expr(q, v, u, m["tau"])
        if pelvis_residual is not None:
            res = res - ca.vertcat(pelvis_residual, ca.SX.zeros(self.nv - 3))
        return {"residual": res, "grf": c["grf"], "cop_x": c["cop_x"], "muscle": m}

    # ---------------------------------------------------------------------------- numeric helpers
    def muscle_function(self) -> ca.Function:
        """``muscles(q, v, act, ft) -> (F, tau, l~, v~, active, passive)`` (explicit tendon), for reports."""
        if "muscles" not in self._fns:
            q, v = ca.SX.sym("q", self.nq), ca.SX.sym("v", self.nv)
            act, ft = ca.SX.sym("a", self.nm), ca.SX.sym("ft", self.n_fibre)
            m = self.muscle_expr(q, v, act, ft if self.n_fibre else None)
            self._fns["muscles"] = ca.Function("muscles", [q, v, act, ft],
                                               [m["force"], m["tau"], m["lt"], m["vt"], m["active"], m["passive"]],
                                               ["q", "v", "a", "ft"], ["F", "tau", "lt", "vt", "active", "passive"])
        return self._fns["muscles"]

    def muscle_moments_at(self, q: np.ndarray, v: np.ndarray, act: np.ndarray, ft: Optional[np.ndarray] = None
                          ) -> dict:
        """Along a trajectory (n columns): forces F (nm, n), generalised forces tau (nv, n), l~, v~,
        the active and passive parts of F."""
        n = q.shape[1]
        ft = np.zeros((self.n_fibre, n)) if ft is None else ft
        out = self.muscle_function().map(n)(q, v, act, ft)
        return dict(zip(("force", "tau", "lt", "vt", "active", "passive"), (np.asarray(o) for o in out)))
