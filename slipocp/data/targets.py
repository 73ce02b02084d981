"""The tracked data at any time: joint rotations and GRF from the trial's splines (paper §2: cubic
splines fitted for smoothing and resampling)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slipocp.conventions import FEET
from slipocp.data import Window


@dataclass(frozen=True)
class Targets:
    """Tracking targets at times t (P,): rotations (8, P) [rad] in the order of ``names``, grf (4, P) [N],
    cop_x (2, P) [m] measured centre of pressure x per foot (l, r), NaN where the foot is unloaded."""

    t: np.ndarray
    names: tuple[str, ...]
    rotations: np.ndarray
    grf: np.ndarray
    cop_x: np.ndarray


def targets_at(window: Window, rotations: tuple[str, ...], t: np.ndarray) -> Targets:
    coords = window.coordinates_at(t)
    rot = np.vstack([coords[name] for name in rotations])
    grf, cop = [], []
    for side in FEET:
        g = window.grf_at(side, t)
        grf += [g.fx, g.fy]
        cop.append(g.cop_x)
    return Targets(np.asarray(t, float), tuple(rotations), rot, np.vstack(grf), np.vstack(cop))
