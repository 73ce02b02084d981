"""Hill-type muscle-tendon dynamics for gradient-based optimisation: the curves of
:mod:`slipocp.muscles.curves` (De Groote et al. 2016) with each muscle's parameters read from the
``.osim`` (max isometric force, optimal fibre length, tendon slack length, pennation at optimal
length, max contraction velocity), a constant-thickness pennation model, a rigid or a compliant
tendon, and the activation dynamics.

Tendon force (along the path) of one muscle, with F_max, l_opt, l_s, alpha_opt from the file,
w = l_opt sin(alpha_opt) the constant fibre thickness (OpenSim's MuscleFixedWidthPennationModel):

    l_M = sqrt((l_MT - l_T)^2 + w^2),  cos(alpha) = (l_MT - l_T) / l_M,
    F_T = F_max (a f_L(l_M / l_opt) f_V(v~) + f_P(l_M / l_opt) + beta v~) cos(alpha)

* rigid tendon: l_T = l_s, and the fibre velocity follows from the path's lengthening speed,
  v_M = v_MT cos(alpha) (d/dt of l_M^2 = (l_MT - l_s)^2 + w^2);
* compliant tendon (De Groote 2016, formulations with the normalised tendon force F~_T as the
  state): l_T = l_s f_T^-1(F~_T); the solve's implicit form takes dF~_T/dt as a variable,
  v_T = l_s dF~_T/dt / f_T'(l~_T), v_M = (v_MT - v_T) cos(alpha), and imposes
  F~_T = F_T / F_max (the residual); the replay's explicit form solves that equilibrium for
  f_V = (F~_T / cos(alpha) - f_P) / (a f_L), clipped to f_V's range [0, f_V(1)] (the fibre then
  moves at +-v_max), v~ = f_V^-1, and dF~_T/dt = f_T'(l~_T) (v_MT - v_M / cos(alpha)) / l_s.

v~ = v_M / (v_max l_opt), lengthening positive; v_max from the file (10 l_opt/s in gait10dof18musc,
as De Groote 2016).  ``force_velocity: false`` sets f_V = 1.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import casadi as ca
import numpy as np

from slipocp.config import Muscles
from slipocp.formats.osim_muscles import OsimMuscle
from slipocp.muscles import curves


@dataclass(frozen=True)
class MuscleSet:
    """The muscles' parameters (arrays (nm,), SI) and their options (the problem's ``muscles`` section)."""

    names: tuple
    f_max: np.ndarray
    l_opt: np.ndarray
    l_slack: np.ndarray
    alpha_opt: np.ndarray
    v_max: np.ndarray
    cfg: Muscles

    @classmethod
    def from_osim(cls, muscles: Sequence[OsimMuscle], cfg: Muscles) -> "MuscleSet":
        def arr(attr):
            return np.array([float(getattr(m, attr)) for m in muscles])

        return cls(tuple(m.name for m in muscles), arr("max_isometric_force"), arr("optimal_fiber_length"),
                   arr("tendon_slack_length"), arr("pennation_angle_at_optimal"), arr("max_contraction_velocity"), cfg)

    @property
    def n(self) -> int:
        return len(self.names)

    @property
    def width(self) -> np.ndarray:
        return self.l_opt * np.sin(self.alpha_opt)

    @property
    def compliant(self) -> bool:
        return self.cfg.tendon == "compliant"

    # ---------------------------------------------------------------------------------- pieces
    def activation_rate(self, e, a):
        c = self.cfg
        return curves.activation_rate(e, a, c.activation_time_constant_s, c.deactivation_time_constant_s,
                                      c.activation_smoothing)

    def _fv(self, vt):
        return curves.force_velocity(vt) if self.cfg.force_velocity else 1.0

    def _fibre(self, l_mt, l_t):
        """(l_M, cos alpha, l~) for a tendon length l_t."""
        dm = ca.DM
        along = l_mt - l_t
        l_m = ca.sqrt(along * along + dm(self.width ** 2))
        return l_m, along / l_m, l_m / dm(self.l_opt)

    def _force(self, a, lt, vt, cos):
        """F_T / F_max (normalised, along the tendon) and its parts."""
        active = a * curves.active_force_length(lt) * self._fv(vt)
        passive = curves.passive_force_length(lt, self.cfg.passive_fiber_strain)
        return (active + passive + self.cfg.fiber_damping * vt) * cos, active * cos, passive * cos

    # ---------------------------------------------------------------------------------- tendons
    def rigid(self, a, l_mt, v_mt) -> dict:
        """Rigid tendon: F [N] (nm,) along the path, normalised fibre length/velocity, parts."""
        l_m, cos, lt = self._fibre(l_mt, ca.DM(self.l_slack))
        vt = v_mt * cos / ca.DM(self.v_max * self.l_opt)
        f, fa, fp = self._force(a, lt, vt, cos)
        fm = ca.DM(self.f_max)
        return {"force": fm * f, "active": fm * fa, "passive": fm * fp, "lt": lt, "vt": vt, "cos": cos}

    def _tendon(self, ft):
        strain = self.cfg.tendon_strain
        ltt = curves.tendon_force_length_inverse(ft, strain)
        return ltt, ca.DM(self.l_slack) * ltt, curves.tendon_force_length_slope(ltt, strain)

    def compliant_implicit(self, a, ft, ftdot, l_mt, v_mt) -> dict:
        """Compliant tendon, implicit: the equilibrium residual F~_T - F_fibre,along / F_max (nm,) = 0,
        and the tendon force F = F_max F~_T [N]."""
        ltt, l_t, slope = self._tendon(ft)
        l_m, cos, lt = self._fibre(l_mt, l_t)
        v_t = ca.DM(self.l_slack) * ftdot / slope
        vt = (v_mt - v_t) * cos / ca.DM(self.v_max * self.l_opt)
        f, fa, fp = self._force(a, lt, vt, cos)
        fm = ca.DM(self.f_max)
        return {"force": fm * ft, "residual": ft - f, "active": fm * fa, "passive": fm * fp, "lt": lt, "vt": vt,
                "cos": cos}

    def compliant_explicit(self, a, ft, l_mt, v_mt) -> dict:
        """Compliant tendon, explicit: dF~_T/dt (nm,) from the equilibrium, the force F = F_max F~_T [N]."""
        ltt, l_t, slope = self._tendon(ft)
        l_m, cos, lt = self._fibre(l_mt, l_t)
        passive = curves.passive_force_length(lt, self.cfg.passive_fiber_strain)
        fv = (ft / cos - passive) / (a * curves.active_force_length(lt))
        fv = ca.fmin(curves.FV_MAX, ca.fmax(0.0, fv))
        vt = curves.force_velocity_inverse(fv)
        v_m = vt * ca.DM(self.v_max * self.l_opt)
        ftdot = slope * (v_mt - v_m / cos) / ca.DM(self.l_slack)
        fm = ca.DM(self.f_max)
        return {"force": fm * ft, "ftdot": ftdot, "lt": lt, "vt": vt, "cos": cos,
                "active": fm * a * curves.active_force_length(lt) * fv * cos, "passive": fm * passive * cos}

    def equilibrium_tendon_force(self, a: np.ndarray, l_mt: np.ndarray, v_mt: np.ndarray) -> np.ndarray:
        """F~_T (nm,) at which a compliant muscle is in equilibrium with dF~_T/dt = 0 (the fibre takes the
        path's whole speed, v_M = v_MT cos alpha): the start of a compliant solve from a rigid-tendon or a
        torque solution.  Newton on the implicit residual (one rootfinder per muscle set, built once)."""
        if "equilibrium" not in self.__dict__:
            ft, p = ca.SX.sym("ft", self.n), ca.SX.sym("p", 3 * self.n)
            n = self.n
            res = self.compliant_implicit(p[:n], ft, ca.DM.zeros(n), p[n:2 * n], p[2 * n:])["residual"]
            object.__setattr__(self, "equilibrium", ca.rootfinder("tendon_equilibrium", "newton",
                                                                  ca.Function("r", [ft, p], [res]),
                                                                  {"abstol": 1e-12, "max_iter": 100}))
        av, lv, vv = (np.asarray(x, float) for x in (a, l_mt, v_mt))
        start = np.clip(np.asarray(self.rigid(ca.DM(av), ca.DM(lv), ca.DM(vv))["force"]).ravel() / self.f_max, 0.01, 5.0)
        return np.asarray(self.equilibrium(start, np.concatenate([av, lv, vv]))).ravel()
