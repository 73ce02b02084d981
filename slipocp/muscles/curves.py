"""The smooth Hill-type muscle curves of De Groote, Kinney, Rao & Fregly (2016, Ann. Biomed. Eng.
44:2922, supplementary material) with the constants of OpenSim Moco's ``DeGrooteFregly2016Muscle``
(OpenSim 4.6, ``OpenSim/Actuators/DeGrooteFregly2016Muscle.h``), which adjust four of them so the
curves pass through their defining points: f_L(1) = 1, f_V(0) = 1, f_V(-1) = 0, f_T(1) = 0.

Every curve is smooth (C-infinity) for gradient-based optimisation and works on CasADi SX/MX/DM and
floats alike.  Normalised quantities: fibre length l~ = l_M / l_opt, fibre velocity
v~ = v_M / (v_max l_opt) (v_max in optimal fibre lengths per second, lengthening positive), tendon
length l~_T = l_T / l_slack.  ``tests/test_muscle_curves.py`` checks each curve against its
defining points and against OpenSim's own implementation (child process).

* Active force-length (De Groote 2016 supplement; Moco's b11 for f_L(1) = 1):
  f_L(l~) = sum_i b1i exp(-0.5 (l~ - b2i)^2 / (b3i + b4i l~)^2).
* Passive force-length (the supplement's, kPE = 4, e0 = 0.6, shifted as in Moco so that it is
  0 at l~ = 0.2 instead of at 1 and never negative in the fibre's range):
  f_P(l~) = (exp(kPE (l~ - 1) / e0) - exp(kPE (0.2 - 1) / e0)) / (exp(kPE) - exp(kPE (0.2 - 1) / e0)).
* Force-velocity (the supplement's, with Moco's d1, d4 for f_V(0) = 1 and f_V(-1) = 0):
  f_V(v~) = d1 ln((d2 v~ + d3) + sqrt((d2 v~ + d3)^2 + 1)) + d4, and its inverse
  v~ = (sinh((f_V - d4) / d1) - d3) / d2.
* Tendon force-length (the supplement's; Moco: c2 = 1, c3 = 0.2 so f_T(1) = 0, and kT from the
  tendon strain at one normalised force, 0.049 by default: kT = ln((1 + c3) / c1) / 0.049 = 36.6):
  f_T(l~_T) = c1 exp(kT (l~_T - c2)) - c3.
* Activation dynamics (De Groote et al. 2016, as implemented by Moco):
  da/dt = [f / (tau_a (0.5 + 1.5 a)) + (1 - f) (0.5 + 1.5 a) / tau_d] (e - a),
  f = 0.5 + 0.5 tanh(b (e - a)); tau_a = 15 ms, tau_d = 60 ms (De Groote 2016; Moco's defaults).
  The smoothing b: De Groote used 0.1, which blends the two time constants into their mean; the
  OpenSim 4.6 documentation of ``activation_dynamics_smoothing`` recommends 10 "to achieve
  activation and deactivation speeds closer to the intended time constants" - our default.
"""
from __future__ import annotations

import math

import casadi as ca

#: active force-length: (b1, b2, b3, b4) of the three Gaussian-like terms (Moco's values)
ACTIVE_FL = ((0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465),
             (0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188),
             (0.1, 1.0, 0.353553390593274, 0.0))
#: force-velocity (d1, d2, d3, d4) (Moco's d1, d4; d2, d3 as published)
FV = (-0.3211346127989808, -8.149, -0.374, 0.8825327733249912)
#: passive force-length shape factor kPE, default strain at one normalised force e0, zero-force length
KPE, PASSIVE_STRAIN, MIN_FIBER_LENGTH = 4.0, 0.6, 0.2
#: tendon force-length (c1, c2, c3) and the default strain at one normalised force (Moco)
TENDON_C, TENDON_STRAIN = (0.2, 1.0, 0.2), 0.049
#: activation dynamics (De Groote 2016) and our smoothing (OpenSim 4.6's recommended value)
TAU_ACTIVATION_S, TAU_DEACTIVATION_S, ACTIVATION_SMOOTHING = 0.015, 0.060, 10.0
#: f_V at the end of its domain v~ = +1 (OpenSim's "Range: [0, 1.794]")
FV_MAX = FV[0] * math.log((FV[1] + FV[2]) + math.sqrt((FV[1] + FV[2]) ** 2 + 1)) + FV[3]


def active_force_length(lt):
    """f_L(l~): 1 at l~ = 1, ~0.05 at 0.5."""
    return sum(b1 * ca.exp(-0.5 * (lt - b2) ** 2 / (b3 + b4 * lt) ** 2) for b1, b2, b3, b4 in ACTIVE_FL)


def passive_force_length(lt, strain: float = PASSIVE_STRAIN):
    """f_P(l~): 0 at l~ = 0.2, 0.018 at 1, 1 at 1 + strain."""
    offset = math.exp(KPE * (MIN_FIBER_LENGTH - 1.0) / strain)
    return (ca.exp(KPE * (lt - 1.0) / strain) - offset) / (math.exp(KPE) - offset)


def force_velocity(vt):
    """f_V(v~): 0 at -1 (maximal shortening), 1 isometric, 1.794 at +1 (lengthening)."""
    d1, d2, d3, d4 = FV
    x = d2 * vt + d3
    return d1 * ca.log(x + ca.sqrt(x * x + 1.0)) + d4


def force_velocity_inverse(fv):
    """v~ with f_V(v~) = fv (the explicit compliant-tendon replay)."""
    d1, d2, d3, d4 = FV
    return (ca.sinh((fv - d4) / d1) - d3) / d2


def tendon_stiffness_factor(strain: float = TENDON_STRAIN) -> float:
    c1, c2, c3 = TENDON_C
    return math.log((1.0 + c3) / c1) / (1.0 + strain - c2)


def tendon_force_length(ltt, strain: float = TENDON_STRAIN):
    """f_T(l~_T): 0 at slack length, 1 at 1 + strain."""
    c1, c2, c3 = TENDON_C
    return c1 * ca.exp(tendon_stiffness_factor(strain) * (ltt - c2)) - c3


def tendon_force_length_inverse(ft, strain: float = TENDON_STRAIN):
    """l~_T with f_T(l~_T) = ft."""
    c1, c2, c3 = TENDON_C
    return ca.log((ft + c3) / c1) / tendon_stiffness_factor(strain) + c2


def tendon_force_length_slope(ltt, strain: float = TENDON_STRAIN):
    """d f_T / d l~_T."""
    c1, c2, _ = TENDON_C
    k = tendon_stiffness_factor(strain)
    return c1 * k * ca.exp(k * (ltt - c2))


def activation_rate(e, a, tau_a: float = TAU_ACTIVATION_S, tau_d: float = TAU_DEACTIVATION_S,
                    smoothing: float = ACTIVATION_SMOOTHING):
    """da/dt of De Groote et al. (2016) (Moco's ``DeGrooteFregly2016Muscle``) [1/s]."""
    z = 0.5 + 1.5 * a
    f = 0.5 * ca.tanh(smoothing * (e - a))
    return ((f + 0.5) / (tau_a * z) + (0.5 - f) * z / tau_d) * (e - a)
