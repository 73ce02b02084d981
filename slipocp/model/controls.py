"""The joint moments as the paper parametrises them: each of the 7 actuated joints' moment at 20
nodes evenly spaced over 0-0.19 s, piecewise linear between them (paper §2; Pandy et al. 1995).

One rule for every user: the collocation NLP's interpolation matrix, the simulators' moment
histories, the swarm's parameters and the recovery corrections all read the moments through it.
"""
from __future__ import annotations

import numpy as np


def moment_nodes(T: float, M: int) -> np.ndarray:
    """The M moment nodes (M,) evenly spaced over [0, T] [s] (paper: 20 over 0-0.19 s)."""
    return np.linspace(0.0, float(T), int(M))


def linear_interpolation_matrix(t_nodes: np.ndarray, t: np.ndarray) -> np.ndarray:
    """L (len(t), len(t_nodes)) with u(t) = L @ u_nodes for piecewise-linear interpolation
    (the paper's 20 moment nodes, Pandy et al. 1995); t outside the nodes is clamped.

    The one definition of the moment interpolation: :func:`interpolate_moments` (numeric) and the
    simulator's hat functions are the same piecewise-linear rule."""
    L = np.zeros((len(t), len(t_nodes)))
    for i, ti in enumerate(t):
        ti = min(max(ti, t_nodes[0]), t_nodes[-1])
        k = min(np.searchsorted(t_nodes, ti, side="right") - 1, len(t_nodes) - 2)
        s = (ti - t_nodes[k]) / (t_nodes[k + 1] - t_nodes[k])
        L[i, k] = 1 - s
        L[i, k + 1] = s
    return L


def interpolate_moments(t_nodes: np.ndarray, u_nodes: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Moments (nu, len(t)) at times t from the nodes (nu, M), piecewise linear, clamped."""
    return np.asarray(u_nodes, float) @ linear_interpolation_matrix(np.asarray(t_nodes, float), np.asarray(t, float)).T
