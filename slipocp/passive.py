"""Passive joint elements, identical in the dry solve and in the slip trials.

* MTP joints: unactuated linear spring-dampers tau = -k (q - q0) - c qdot.  The paper lists no
  MTP moment among its 7 controls; the stiffness is a documented subject parameter because
  a soft MTP (20 N m/rad) let the trailing toes collapse to -70 deg in a feasibility spike,
  while ~100 N m/rad held.
* Knee range: a one-sided soft limit so low-mu trials cannot hyperextend the knee
  unphysically: tau = -k * huber(q - q_max) - c qdot * [q > q_max] (and mirrored at q_min), with
  huber(x) = 0 (x <= 0), x^2 / (2 d) (0 < x < d), x - d/2 (x >= d), d = 2 deg: exactly zero
  inside the range and C^1, so it adds nothing to normal gait and is usable by the optimiser.
"""
from __future__ import annotations

import math

import casadi as ca

from .config import Passive

LIMIT_TRANSITION_RAD = math.radians(2.0)


def _huber_relu(x, d: float):
    """0 for x <= 0, x^2/(2d) for 0 < x < d, x - d/2 beyond: C^1 ramp."""
    return ca.if_else(x <= 0, 0, ca.if_else(x < d, x * x / (2 * d), x - d / 2))


def _step(x, d: float):
    """C^0 ramp from 0 to 1 over [0, d] (gates the limit damping)."""
    return ca.fmin(1, ca.fmax(0, x / d))


def passive_torques(pm, cfg: Passive, q, v):
    """Generalised passive forces (nv,) [N m] for SX/MX q, v (nq,)."""
    tau = [ca.SX(0)] * pm.model.nv if isinstance(q, ca.SX) else [0] * pm.model.nv
    q0 = math.radians(cfg.mtp_rest_angle_deg)
    for side in ("l", "r"):
        i = pm.idx_q[f"mtp_angle_{side}"]
        tau[i] = -cfg.mtp_stiffness_Nm_per_rad * (q[i] - q0) - cfg.mtp_damping_Nms_per_rad * v[i]
        k = pm.idx_q[f"knee_angle_{side}"]
        lo, hi = (math.radians(x) for x in cfg.knee_range_deg)
        d = LIMIT_TRANSITION_RAD
        over, under = q[k] - hi, lo - q[k]
        tau[k] = (-cfg.limit_stiffness_Nm_per_rad * _huber_relu(over, d)
                  + cfg.limit_stiffness_Nm_per_rad * _huber_relu(under, d)
                  - cfg.limit_damping_Nms_per_rad * v[k] * (_step(over, d) + _step(under, d)))
    return ca.vertcat(*tau)
