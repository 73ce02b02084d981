"""Passive joint elements, identical in the dry solve and in the slip trials.

``passive_torques`` is the only entry point; :meth:`slipocp.model.plant.Plant.applied_expr` adds it to
the joint moments, so the dry collocation, the forward replays and the slip trials all see the
same passive moments.  Two models (``Passive.model``):

``anderson1999`` (default) - published passive joint moments
    Hips, knees, ankles and lumbar: the double exponential of Anderson (1999), eq. 4.4 with the
    parameters of its Table G.2, plus linear damping::

        M(q, qdot) = k1 exp(k2 (q - theta2)) + k3 exp(k4 (q - theta1)) - c qdot          [N m]

    Source: F. C. Anderson (1999), *A dynamic optimization solution for a complete cycle of normal
    gait*, PhD dissertation, University of Texas at Austin, eq. 4.4 (p. 74) and Table G.2 (the
    model of Anderson & Pandy 2001, J. Biomech. Eng. 123:381).  The thesis itself was not at hand;
    the parameters are those of two independent public transcriptions of Table G.2, which agree
    on every value we use except one (below):
      (a) Falisse et al. (2019, J. R. Soc. Interface 16:20190402), code ``3dpredictsim``,
          ``PassiveMomentsData.m`` (k1..k4, theta1, theta2 in rad, the same OpenSim gait2392
          coordinate conventions as ours; its README attributes them to Anderson & Pandy) and its
          damping c = 0.1 N m s/rad (``f_PassiveMoments``);
      (b) the Stanford HPL sprinting scripts ``*_andersen1999.m`` ("Frank Anderson 1999 thesis,
          table G.2 and eq. 4.4 (pg 74)"), written for knee *flexion* positive.
    Hip extension onset theta1: (b) gives -0.47 rad, (a) -0.6981 rad (= -40 deg, a round value);
    we use -0.47 and keep it a subject-file parameter.  The lumbar (trunk extension) row is (a)'s.

    Conventions: the parameters are stated in OpenSim's gait2392 coordinates, which are ours
    (CONVENTIONS): hip flexion +, knee_angle negative in flexion (theta = [-2.40, 0.13] rad: the
    extension stop at +7.4 deg hyperextension), ankle dorsiflexion + (theta = [-0.74, 0.52] rad),
    lumbar extension + (theta = [-30, 9.7] deg), radians, moments positive along the coordinate.
    The knee-flexion-positive form (b), m_flex(a) = -k1 exp(k2 (-a - theta2)) - k3 exp(k4 (-a - theta1)),
    is the same function under q = -a, M = -m_flex (checked in tests/test_passive.py).

    Knee extension stop (ours, not in the source): Anderson's knee term starts at +7.4 deg and
    reaches only ~65 N m at +11.5 deg, too soft for the 200-250 N m that unloaded slips put
    through the knee (science review §4: +23-25 deg hyperextension with the old +10 deg limit).
    Beyond ``knee_stop_deg`` (default +2 deg; the real trial's IK leading knee reaches +0.6 deg in
    the left window, +2.6 deg in the right one) a stiff C^2 ramp adds
    -K r(q - q_stop) - c_s r'(q - q_stop) qdot with K = ``knee_stop_stiffness_Nm_per_rad``;
    r(x) = 0 (x <= 0), x^3/d^2 - x^4/(2 d^3) (0 < x < d), x - d/2 (x >= d),
    d = ``knee_stop_transition_deg``: exactly zero inside the range, C^2, linear beyond.  The
    default K = 20 000 N m/rad, c_s = 5 N m s/rad are engineering values (no source), chosen so
    that no slip hyperextends the knee beyond +5 deg: measured max knee_angle over the default
    sweep 4.4 deg (left window) and 4.7 deg (right); Anderson's terms alone gave 14.1 deg, the old
    +10 deg / 1000 N m/rad limit 25.2 deg (benchmarks/passive_slip.py).

    Exponent guard: exp(z) is evaluated as exp(min(z, z_max)) (1 + d + d^2/2), d = max(z - z_max, 0)
    (z_max = ``exponent_cap``): identical to exp below z_max, C^2 there, quadratic beyond, so no
    overflow in IPOPT's trial points or their second derivatives.

    MTP: the source's MTP row is a stop at 0 deg whose side depends on a toe convention we could
    not confirm; we keep the project's linear MTP spring-damper (below), needed for feasibility.

``range_limit`` - the previous model (kept for comparison, ``--set subject.passive.model=range_limit``)
    MTP spring-dampers plus a one-sided soft knee range limit only:
    tau = -k huber(q - q_max) - c qdot [q > q_max] (mirrored at q_min), huber over 2 deg.

Both models: MTP joints are unactuated linear spring-dampers tau = -k (q - q0) - c qdot (the
paper lists no MTP moment among its 7 controls; 20 N m/rad let the trailing toes collapse to
-70 deg in a feasibility spike, ~100 N m/rad held).
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from slipocp.config import Passive
from slipocp.conventions import FEET

LIMIT_TRANSITION_RAD = math.radians(2.0)

#: joints of the double exponential: passive-parameter key -> coordinate name pattern
DOUBLE_EXP_JOINTS = {"hip": "hip_flexion_{s}", "knee": "knee_angle_{s}", "ankle": "ankle_angle_{s}",
                     "lumbar": "lumbar_extension"}


def _huber_relu(x, d: float):
    """0 for x <= 0, x^2/(2d) for 0 < x < d, x - d/2 beyond: C^1 ramp."""
    return ca.if_else(x <= 0, 0, ca.if_else(x < d, x * x / (2 * d), x - d / 2))


def _step(x, d: float):
    """C^0 ramp from 0 to 1 over [0, d] (gates the limit damping)."""
    return ca.fmin(1, ca.fmax(0, x / d))


def ramp_c2(x, d: float):
    """0 for x <= 0, x^3/d^2 - x^4/(2 d^3) on (0, d), x - d/2 beyond: C^2 ramp (value, slope 1 at d)."""
    return ca.if_else(x <= 0, 0, ca.if_else(x < d, x ** 3 / d ** 2 - x ** 4 / (2 * d ** 3), x - d / 2))


def ramp_c2_slope(x, d: float):
    """d ramp_c2 / dx: 0 -> 1 smoothstep 3 s^2 - 2 s^3 over [0, d] (C^1), gates the stop damping."""
    s = ca.fmin(1, ca.fmax(0, x / d))
    return s * s * (3 - 2 * s)


def exp_capped(z, cap: float):
    """exp(z) below ``cap``; exp(cap) (1 + d + d^2/2) beyond (d = z - cap): C^2, never overflows."""
    d = ca.fmax(z - cap, 0)
    return ca.exp(ca.fmin(z, cap)) * (1 + d + d * d / 2)


def double_exponential(q, qdot, p, damping: float, cap: float):
    """Anderson (1999) eq. 4.4 + linear damping: k1 e^{k2 (q - th2)} + k3 e^{k4 (q - th1)} - c qdot.

    ``p`` = (k1 [N m], k2 [1/rad], k3 [N m], k4 [1/rad], theta1 [rad], theta2 [rad])."""
    k1, k2, k3, k4, th1, th2 = p
    return (k1 * exp_capped(k2 * (q - th2), cap) + k3 * exp_capped(k4 * (q - th1), cap)) - damping * qdot


def _params(cfg: Passive) -> dict:
    return {"hip": cfg.hip, "knee": cfg.knee, "ankle": cfg.ankle, "lumbar": cfg.lumbar}


def passive_torques(pm, cfg: Passive, q, v):
    """Generalised passive forces (nv,) [N m] for SX/MX q, v (nq,)."""
    tau = [ca.SX(0)] * pm.model.nv if isinstance(q, ca.SX) else [0] * pm.model.nv
    q0 = math.radians(cfg.mtp_rest_angle_deg)
    for side in FEET:
        i = pm.idx_q[f"mtp_angle_{side}"]
        tau[i] = -cfg.mtp_stiffness_Nm_per_rad * (q[i] - q0) - cfg.mtp_damping_Nms_per_rad * v[i]
    if cfg.model == "range_limit":
        for side in FEET:
            k = pm.idx_q[f"knee_angle_{side}"]
            lo, hi = (math.radians(x) for x in cfg.knee_range_deg)
            d = LIMIT_TRANSITION_RAD
            over, under = q[k] - hi, lo - q[k]
            tau[k] = (-cfg.limit_stiffness_Nm_per_rad * _huber_relu(over, d)
                      + cfg.limit_stiffness_Nm_per_rad * _huber_relu(under, d)
                      - cfg.limit_damping_Nms_per_rad * v[k] * (_step(over, d) + _step(under, d)))
        return ca.vertcat(*tau)
    params = _params(cfg)
    for key, pattern in DOUBLE_EXP_JOINTS.items():
        for side in (FEET if "{s}" in pattern else ("",)):
            k = pm.idx_q[pattern.format(s=side)]
            tau[k] = tau[k] + double_exponential(q[k], v[k], params[key], cfg.joint_damping_Nms_per_rad,
                                                 cfg.exponent_cap)
    d = math.radians(cfg.knee_stop_transition_deg)
    for side in FEET:
        k = pm.idx_q[f"knee_angle_{side}"]
        over = q[k] - math.radians(cfg.knee_stop_deg)
        tau[k] = (tau[k] - cfg.knee_stop_stiffness_Nm_per_rad * ramp_c2(over, d)
                  - cfg.knee_stop_damping_Nms_per_rad * ramp_c2_slope(over, d) * v[k])
    return ca.vertcat(*tau)


# ------------------------------------------------------------------------------- plain numpy
def double_exponential_np(q, qdot, p, damping: float = 0.0) -> np.ndarray:
    """The published formula in plain numpy (no guard), for tests and reports."""
    k1, k2, k3, k4, th1, th2 = p
    q = np.asarray(q, float)
    return k1 * np.exp(k2 * (q - th2)) + k3 * np.exp(k4 * (q - th1)) - damping * np.asarray(qdot, float)
