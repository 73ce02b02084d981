"""Names and constants the whole package agrees on (../shared/CONVENTIONS.md), defined once.

Sides are ordered (l, r) everywhere: GRF channels, friction vectors ``mu = (mu_l, mu_r)``, foot
dictionaries.  Gravity is along -y (y up, x anterior, z lateral).
"""
from __future__ import annotations

#: feet, in the order used by every (l, r) vector
FEET = ("l", "r")
SIDE_NAME = {"l": "left", "r": "right"}
#: the four GRF components of eq. 3: shear (x, anterior +) and normal (y, up +) per foot [N]
GRF_CHANNELS = ("shear_l", "normal_l", "shear_r", "normal_r")
#: standard gravity [m/s^2], along -y
GRAVITY = 9.80665
#: the paper's acceptance criteria on the maximum instantaneous error (§2)
ACCEPT_MAX = {"rotation_deg": 10.0, "shear_N": 25.0, "normal_N": 100.0}
#: friction coefficient of the dry floor: the dry solve and its forward simulation use mu = 1 for
#: both feet; an experimental RCOF above it cannot be tracked without the foot sliding
DRY_MU = 1.0
