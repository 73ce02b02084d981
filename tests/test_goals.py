"""slipocp.ocp.goals.MomentMagnitude (issue 12): the optional moment-size regulariser is the exact
integral of the piecewise-linear moments, and its Hessian is the one the NLP's quadratic cost uses;
(the problem file against the code defaults: tests/test_fields.py)."""
from __future__ import annotations

import numpy as np

from slipocp.model.controls import interpolate_moments
from slipocp.ocp.goals import MomentMagnitude


def test_moment_magnitude_is_the_integral_of_the_interpolated_moments():
    rng = np.random.default_rng(3)
    t_nodes = np.linspace(0.0, 0.19, 20)
    u = rng.normal(0.0, 60.0, (7, 20))
    goal = MomentMagnitude(weight=0.5, scale=100.0)
    t = np.linspace(0.0, 0.19, 190 * 200 + 1)
    fine = interpolate_moments(t_nodes, u, t) / 100.0
    integral = np.trapezoid((fine ** 2).sum(0), t)
    dt = t_nodes[1] - t_nodes[0]
    assert abs(goal.value(u, dt, 0.19) - 0.5 * integral / 0.19) < 1e-6 * goal.value(u, dt, 0.19)


def test_moment_magnitude_hessian_gives_the_value_as_a_quadratic_form():
    rng = np.random.default_rng(4)
    u = rng.normal(0.0, 50.0, (1, 20))
    goal = MomentMagnitude(weight=2.0, scale=80.0)
    dt, T = 0.01, 0.19
    H = goal.hessian(20, dt, T)
    assert np.allclose(H, H.T) and np.all(np.linalg.eigvalsh(H) > 0)
    assert abs(0.5 * u[0] @ H @ u[0] - goal.value(u, dt, T)) < 1e-12 * goal.value(u, dt, T)


def test_moment_rate_joint_factors_weight_each_joint_and_resolve_the_legs(root):
    import pytest

    from slipocp.config import load_run_config
    from slipocp.errors import InputError
    from slipocp.ocp.goals import MomentRate

    u = np.random.default_rng(5).normal(0.0, 40.0, (3, 20))
    dt, T = 0.01, 0.19
    per_joint = [MomentRate(1.0, 1000.0).value(u[[k]], dt, T) for k in range(3)]
    assert abs(MomentRate(1.0, 1000.0, (0.5, 0.0, 2.0)).value(u, dt, T)
               - (0.5 * per_joint[0] + 2.0 * per_joint[2])) < 1e-12 * sum(per_joint)
    over = ['tracking.moment_rate_joint_factor={"ankle_angle_{trailing}": 0.01, hip_flexion_l: 3}']
    _, problem = load_run_config(root / "subjects" / "subject1.yaml", over)
    joints = ("hip_flexion_l", "ankle_angle_r", "ankle_angle_l")
    assert problem.tracking.moment_rate_factors(joints, "l") == (3.0, 0.01, 1.0)
    assert problem.tracking.moment_rate_factors(joints, "r") == (3.0, 1.0, 0.01)
    with pytest.raises(InputError, match="moment_rate_joint_factor"):
        load_run_config(root / "subjects" / "subject1.yaml", ["tracking.moment_rate_joint_factor={knee: 1}"])
