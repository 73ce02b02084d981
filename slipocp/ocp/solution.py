"""The result type both dry-walking solvers return (IPOPT collocation and the paper's swarm).

Whatever produced it, a :class:`DrySolution` carries the 140 moment parameters, the fixed initial
state and the solver's own trajectory; the slip study, the reports and the deterministic-vs-
stochastic comparison only ever use these fields, so they treat both methods the same way.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class DrySolution:
    """method: 'ipopt' | 'swarm'; success and the solver's own status; t_nodes (M,) and u (nu, M)
    [N m] the moment nodes of ``actuated`` joints; q0, v0 (nq,) the initial state; t (n,), q, v
    (nq, n), grf (4, n) the solver's trajectory (collocation points, or the forward simulation);
    objective and its named terms; iterations / evaluations / wall time; per-stage records;
    history of (wall time [s], objective)."""

    method: str
    success: bool
    status: str
    actuated: tuple
    t_nodes: np.ndarray
    u: np.ndarray
    q0: np.ndarray
    v0: np.ndarray
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    grf: np.ndarray
    objective: float
    terms: dict
    iterations: int
    wall_time_s: float
    evaluations: int = 0
    stages: list = field(default_factory=list)
    history: list = field(default_factory=list)
    #: (wall time [s], moment nodes) of intermediate iterates, when recorded (IPOPT keep_iterates)
    iterate_u: list = field(default_factory=list)
    #: the solver's final iterate as a warm start for a re-solve (a slipocp.ocp.guess.Guess; IPOPT only)
    guess: object = None
