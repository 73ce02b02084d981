"""The moment-driven plant of the paper: model + dynamics + foot-floor contact + passive joints + actuators.

One object assembles what the dry solve, the slip trials and the swarm all integrate, so the
three can never disagree about the system: generalised forces are

    tau_total = B u + tau_passive(q, v) + J^T F_contact(q, v, mu)

with u the 7 joint moments (paper §2), B the selection of the actuated coordinates (pelvis
unactuated), tau_passive the passive joint moments - Anderson (1999) double exponentials at hips, knees,
ankles and lumbar, a stiff knee extension stop, MTP spring-dampers (:mod:`slipocp.model.passive`) -
F_contact the Neptune elements (:mod:`slipocp.model.contact`, exact or smoothed).

``mu`` is always a 2-vector ordered (l, r) - a symbolic input, so friction sweeps reuse the same
compiled functions.
"""
from __future__ import annotations

from typing import Optional, Sequence

import casadi as ca
import numpy as np

from slipocp.config import Smoothing, Subject
from slipocp.conventions import ACTUATED_JOINTS, DRY, FEET, GRAVITY
from slipocp.model.contact import ContactModel, foot_contacts
from slipocp.model.dynamics import SymbolicDynamics
from slipocp.model.passive import passive_torques
from slipocp.model.planar import PlanarModel, build_model


class Plant:
    def __init__(self, subject: Subject, actuated: Sequence[str] = ACTUATED_JOINTS,
                 pm: Optional[PlanarModel] = None, elements_per_foot: Optional[int] = None):
        self.subject = subject
        self.pm = pm or build_model(subject)
        self.dyn = SymbolicDynamics(self.pm.model)
        self.nq, self.nv = self.dyn.nq, self.dyn.nv
        self.actuated = tuple(actuated)
        unknown = [j for j in self.actuated if j not in self.pm.idx_q or j.startswith("pelvis")]
        if unknown:
            raise ValueError(f"cannot actuate {unknown}")
        self.nu = len(self.actuated)
        self.B = np.zeros((self.nv, self.nu))
        for k, name in enumerate(self.actuated):
            self.B[self.pm.idx_q[name], k] = 1.0
        params = subject.contact
        if elements_per_foot is not None:
            params = params.model_copy(update={"elements_per_foot": elements_per_foot})
        self.contact_params = params
        self.feet = foot_contacts(self.pm, subject.shoe, params)
        self._contacts: dict = {}

    # ------------------------------------------------------------------------------ pieces
    def contact(self, smoothing: Optional[Smoothing] = None) -> ContactModel:
        """Exact (smoothing None) or smoothed contact model; cached per smoothing widths."""
        key = None if smoothing is None else smoothing.model_dump_json(exclude={"continuation"})
        if key not in self._contacts:
            self._contacts[key] = ContactModel(self.pm, self.dyn, self.subject.shoe, self.contact_params,
                                               smoothing, feet=self.feet)
        return self._contacts[key]

    def idx(self, name: str) -> int:
        return self.pm.idx_q[name]

    def applied_expr(self, q, v, u):
        """B u + tau_passive (nv,) for SX q, v, u."""
        return ca.mtimes(ca.DM(self.B), u) + passive_torques(self.pm, self.subject.passive, q, v)

    def residual_expr(self, q, v, a, u, mu, smoothing: Optional[Smoothing], pelvis_residual=None) -> dict:
        """Implicit dynamics: rnea(q, v, a, fext_contact) - B u - tau_passive [- residual on the pelvis]
        (nv,) = 0, plus the contact outputs (grf (4,), cop_x (2,))."""
        c = self.contact(smoothing).expressions(q, v, mu)
        res = self.dyn.rnea_expr(q, v, a, c["fext"]) - self.applied_expr(q, v, u)
        if pelvis_residual is not None:
            res = res - ca.vertcat(pelvis_residual, ca.SX.zeros(self.nv - 3))
        return {"residual": res, "grf": c["grf"], "cop_x": c["cop_x"]}

    def forward_expr(self, q, v, u, mu, smoothing: Optional[Smoothing]) -> dict:
        """Explicit dynamics a = ABA(q, v, B u + tau_passive, fext_contact), plus contact outputs."""
        c = self.contact(smoothing).expressions(q, v, mu)
        a = self.dyn.aba_expr(q, v, self.applied_expr(q, v, u), c["fext"])
        return {"a": a, "grf": c["grf"], "cop_x": c["cop_x"]}

    # ------------------------------------------------------------------------ named functions
    def ode(self, smoothing: Optional[Smoothing] = None) -> ca.Function:
        """``ode(x, u, mu) -> (xdot, grf)`` with x = (q, v) (2 nv,)."""
        key = ("ode", None if smoothing is None else smoothing.model_dump_json())
        if key not in self._contacts:
            x = ca.SX.sym("x", 2 * self.nq)
            u = ca.SX.sym("u", self.nu)
            mu = ca.SX.sym("mu", 2)
            out = self.forward_expr(x[: self.nq], x[self.nq:], u, mu, smoothing)
            self._contacts[key] = ca.Function("ode", [x, u, mu], [ca.vertcat(x[self.nq:], out["a"]), out["grf"]],
                                              ["x", "u", "mu"], ["xdot", "grf"])
        return self._contacts[key]

    def contact_at(self, q: np.ndarray, v: np.ndarray, mu=None, smoothing: Optional[Smoothing] = None
                   ) -> tuple[np.ndarray, np.ndarray]:
        """GRF (4, n) [N] and each foot's centre of pressure x (2, n) [m] at n states q (nq, n),
        v (nv, n): the contact model (exact, or smoothed as the optimiser sees it) evaluated on a
        trajectory, for reports and OpenSim files.  ``mu`` (2,) or (2, n), dry (1, 1) by default."""
        n = q.shape[1]
        mu = np.tile(np.reshape(DRY, (2, 1)), (1, n)) if mu is None else np.array(np.broadcast_to(np.asarray(mu, float).reshape(2, -1), (2, n)))
        _, grf, cop = self.contact(smoothing).forces.map(n)(q, v, mu)
        return np.asarray(grf), np.asarray(cop)

    def total_weight(self) -> float:
        return self.pm.total_mass * GRAVITY

    def elements_per_foot(self) -> dict[str, int]:
        return {s: int(self.feet[s].n_elements) for s in FEET}
