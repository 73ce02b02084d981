"""Names and constants the whole package agrees on (../shared/CONVENTIONS.md), defined once.

Sides are ordered (l, r) everywhere a vector is indexed by foot: GRF channels, friction vectors
``mu = (mu_l, mu_r)``, foot dictionaries.  The one exception is the model's generalised
coordinates, which follow OpenSim gait2392's joint order (right leg first, :data:`MODEL_SIDES`):
``q`` is laid out as :data:`COORDINATES`.  Gravity is along -y (y up, x anterior, z lateral).
Every module imports these names from here; a module that re-exports one (``model.COORDINATES``,
``plant.FEET``) only re-exports it.
"""
from __future__ import annotations

# ----------------------------------------------------------------------------- sides
#: feet, in the order used by every (l, r) vector
FEET = ("l", "r")
SIDE_NAME = {"l": "left", "r": "right"}


def other(side: str) -> str:
    """The other foot: the trailing leg of a leading leg, and back."""
    return {"l": "r", "r": "l"}[side]
#: legs in the order the model's joints (and so q and v) are laid out: gait2392's, right leg first
MODEL_SIDES = ("r", "l")

# ----------------------------------------------------------------------------- coordinates
#: the planar 12-DOF model's generalised coordinates, in the order of q (OpenSim gait10dof18musc names)
COORDINATES = (
    "pelvis_tx", "pelvis_ty", "pelvis_tilt", "lumbar_extension",
    "hip_flexion_r", "knee_angle_r", "ankle_angle_r", "mtp_angle_r",
    "hip_flexion_l", "knee_angle_l", "ankle_angle_l", "mtp_angle_l",
)
#: coordinates that are translations (metres) - every other coordinate is an angle
TRANSLATIONS = frozenset({"pelvis_tx", "pelvis_ty", "pelvis_tz"})
#: coordinates the model needs from an IK file, in the order the trial's tables keep them
REQUIRED_COORDINATES = (
    "pelvis_tx", "pelvis_ty", "pelvis_tilt", "lumbar_extension",
    "hip_flexion_r", "hip_flexion_l", "knee_angle_r", "knee_angle_l", "ankle_angle_r", "ankle_angle_l",
)
#: coordinates that may be absent from an IK file (generic gait models have no toe joint): taken as 0 rad
OPTIONAL_COORDINATES = ("mtp_angle_r", "mtp_angle_l")
#: the eight joint rotations of eq. 3 (paper §2)
TRACKED_ROTATIONS = (
    "pelvis_tilt", "lumbar_extension",
    "hip_flexion_l", "hip_flexion_r", "knee_angle_l", "knee_angle_r", "ankle_angle_l", "ankle_angle_r",
)
#: the seven actuated joints of the paper (bilateral hip, knee, ankle + lumbar)
ACTUATED_JOINTS = (
    "hip_flexion_l", "hip_flexion_r", "knee_angle_l", "knee_angle_r", "ankle_angle_l", "ankle_angle_r",
    "lumbar_extension",
)

# ----------------------------------------------------------------------------- forces, physics
#: the four GRF components of eq. 3: shear (x, anterior +) and normal (y, up +) per foot [N]
GRF_CHANNELS = ("shear_l", "normal_l", "shear_r", "normal_r")
#: rows of a (4, ...) GRF array holding the shear / normal forces of both feet (l, r)
SHEAR_ROWS = [0, 2]
NORMAL_ROWS = [1, 3]


def grf_rows(side: str) -> tuple[int, int]:
    """(shear row, normal row) of one foot in a (4, ...) GRF array ordered as GRF_CHANNELS."""
    k = 2 * FEET.index(side)
    return k, k + 1
#: standard gravity [m/s^2], along -y
GRAVITY = 9.80665
#: friction coefficient of the dry floor: the dry solve and its forward simulation use mu = 1 for
#: both feet; an experimental RCOF above it cannot be tracked without the foot sliding
DRY_MU = 1.0
#: the friction vector (mu_l, mu_r) of the dry floor: the dry solve, its verdict and every dry replay
DRY = (DRY_MU, DRY_MU)


def mu_vector(leading: str, mu: float) -> tuple[float, float]:
    """(mu_l, mu_r) of a passive slip (paper §2): the leading (slipping) foot at ``mu``, the trailing
    foot on the dry floor."""
    return (float(mu), DRY_MU) if leading == "l" else (DRY_MU, float(mu))

# ----------------------------------------------------------------------------- collocation
#: the collocation schemes a problem file may name (``mesh.scheme``) -> Radau IIA stages; the classes
#: are in slipocp.ocp.transcription, the names here so that config validates them without the solver
COLLOCATION_SCHEMES = {"radau": 2, "radau3": 3}
WITHDRAWN_SCHEMES = {
    "trapezoidal": "trapezoidal collocation is withdrawn: it is not L-stable and returned wrong solutions "
                   "(forward simulation 8.6-19.6 deg away) on the stiff foot-floor friction; use 'radau' or 'radau3'",
    "hermite_simpson": "Hermite-Simpson collocation is withdrawn: it is not L-stable and returned wrong solutions "
                       "(forward simulation 6.5 deg away) on the stiff foot-floor friction; use 'radau' or 'radau3'",
}

# ----------------------------------------------------------------------------- acceptance
#: the paper's acceptance criteria on the maximum instantaneous error (§2)
ACCEPT_MAX = {"rotation_deg": 10.0, "shear_N": 25.0, "normal_N": 100.0}


def accept_max_text() -> str:
    """``"10 deg / 25 N / 100 N"``: the paper's limits as reports print them."""
    a = ACCEPT_MAX
    return f"{a['rotation_deg']:g} deg / {a['shear_N']:g} N / {a['normal_N']:g} N"
