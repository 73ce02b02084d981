"""Load and validate subject and problem YAML files into frozen, typed objects.

Why pydantic: it gives typed, frozen models with unknown keys rejected (``extra="forbid"``) and
precise locations for every error, which we turn into the one-line messages the CLI prints.
Units live in the field names (``mass_kg``, ``length_m``) so a YAML file reads unambiguously.

Relative paths inside a YAML file are resolved against that file's folder, and data files are
checked to exist at load time, so a typo fails before a long solve, not after.
"""
from __future__ import annotations

import functools
import math
import re
import reprlib
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

import yaml
from pydantic import (AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, ValidationInfo, field_validator,
                      model_validator)

from .errors import InputError

Side = Literal["l", "r"]


def _not_bool(value):
    """YAML reads ``true``/``yes``/``on`` as booleans and pydantic would take them as 1 / 1.0
    (``elements_per_foot: true`` -> one contact element): a number field must get a number."""
    if isinstance(value, bool):
        raise ValueError(f"expected a number, got the boolean {value}")
    return value


#: a number that is not a boolean; NaN and inf are refused for every model (``allow_inf_nan=False``)
Float = Annotated[float, BeforeValidator(_not_bool)]
Int = Annotated[int, BeforeValidator(_not_bool)]
#: a cutoff frequency [Hz]: positive (0 or less has no meaning and divides by zero in the spline)
CutoffHz = Union[Annotated[Float, Field(gt=0, le=1000)], Literal["gcv"]]
#: a subject name becomes the folder ``results/<name>/``: one safe path component - no '/', not
#: '.' or '..', no leading dot (hidden folders), at most 64 characters
_SAFE_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,63}")


def _safe_name(value: str) -> str:
    if not _SAFE_NAME.fullmatch(value):
        raise ValueError("the name becomes the folder results/<name>/: use 1-64 letters, digits, '_', '-' or '.', "
                         f"not starting with '.' (got {_short(value)})")
    return value


SafeName = Annotated[str, AfterValidator(_safe_name)]

#: bounded repr of a user's value in a message: a YAML alias bomb once printed a 398 MB line
_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother = 3, 80, 80
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 6


def _names(values) -> str:
    """A few names for a message: 'a', 'b' (and N more)."""
    values = list(values)
    text = ", ".join(_short(v) for v in values[:6])
    return text + (f" (and {len(values) - 6} more)" if len(values) > 6 else "")


def _short(value) -> str:
    """``repr(value)`` cut to at most ~200 characters, without building the full repr first."""
    text = _REPR.repr(value)
    return text if len(text) <= 200 else text[:197] + "..."


#: the four GRF channels of eq. 3, in the order slipocp.plant uses (keys of tracking.grf_weight)
GRF_CHANNELS = ("shear_l", "normal_l", "shear_r", "normal_r")

#: The eight joint rotations of eq. 3 (paper §2) in CONVENTIONS names.
TRACKED_ROTATIONS = (
    "pelvis_tilt", "lumbar_extension",
    "hip_flexion_l", "hip_flexion_r", "knee_angle_l", "knee_angle_r", "ankle_angle_l", "ankle_angle_r",
)
#: The seven actuated joints of the paper (bilateral hip, knee, ankle + lumbar).
ACTUATED_JOINTS = (
    "hip_flexion_l", "hip_flexion_r", "knee_angle_l", "knee_angle_r", "ankle_angle_l", "ankle_angle_r",
    "lumbar_extension",
)


class _Strict(BaseModel):
    # allow_inf_nan=False: a NaN or inf in any float field (YAML .nan / .inf) is refused at load
    # time; unchecked, it surfaced as "residuals are not finite" deep in the solver or passed silently
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


# ----------------------------------------------------------------------------------------- subject
class ModelSource(_Strict):
    """Where the segment parameters come from."""

    source: Literal["anthropometric", "osim"] = "anthropometric"
    #: OpenSim model to read bodies/joints from (``source: osim``); relative to the YAML file.
    osim_file: Optional[Path] = None

    @model_validator(mode="after")
    def _osim_needs_file(self):
        if self.source == "osim" and self.osim_file is None:
            raise ValueError("source 'osim' needs osim_file")
        return self


#: an offset of the shoe on the foot [m]: within 20 cm (the foot itself is ~25 cm long)
_Offset = Annotated[Float, Field(ge=-0.2, le=0.2)]


class Shoe(_Strict):
    """Parametric hard-sole shoe: outline and sole contour (paper §2, the 'scanned shoe', Fig. 2).

    All lengths in metres.  The sole is described in a shoe frame with x forward from the most
    posterior point of the heel, y up from the lowest point of the sole, z lateral; the frame is
    fixed to the rear-foot (translated into it, not rotated, as the paper translated its scan).
    ``slipocp.contact`` turns it into contact elements: outline (plan view) = rounded heel of
    ``heel_width_m`` -> ``ball_width_m`` at ``toe_spring_start * length_m`` -> elliptic toe;
    contour y(x) = heel rounding, heel-to-ball drop, toe spring.
    """

    length_m: Float = Field(gt=0.1, lt=0.45)
    ball_width_m: Float = Field(0.100, gt=0.03, lt=0.2)
    heel_width_m: Float = Field(0.070, gt=0.03, lt=0.2)
    #: radius of the rounded heel seen from the side: the contour rises as a quarter circle
    #: behind x = heel_radius_m, reaching y = heel_radius_m at the posterior point x = 0
    heel_radius_m: Float = Field(0.030, ge=0.0, lt=0.2)
    #: rise of the sole under the toe tip ("toe spring"), quadratic from toe_spring_start
    toe_spring_m: Float = Field(0.012, ge=0.0, lt=0.05)
    #: fraction of the length where the toe spring starts; also where the outline is widest and
    #: where the heel-to-ball drop ends (the ball of the foot, ~0.65-0.72 of a shoe's length)
    toe_spring_start: Float = Field(0.70, gt=0.3, lt=1.0)
    #: heel-to-ball drop: the heel stack is this much thicker than the forefoot stack, so in the
    #: foot-fixed shoe frame the sole under the ball sits this much *higher* than under the heel
    #: (smoothstep ramp from x = heel_radius_m to the ball).  Standing flat then needs a slight
    #: plantarflexion (5 mm over ~0.19 m = 1.5 deg), as in a real shoe with a heel.
    heel_drop_m: Float = Field(0.005, ge=0.0, lt=0.05)
    #: where the shoe sits on the foot: its frame origin (posterior x, lowest y of the sole)
    #: relative to the calcaneus origin, in the calcaneus frame of the generic 1.80 m model, scaled
    #: with the model's length_scale.  Default checked against the real gait10dof18musc trial
    #: (../shared/data/opensim_subject01, IK pose + force-plate CoP): y - at mid-stance, foot flat,
    #: its ankle joint centre is 9.0-9.5 cm above the floor, and ours puts the sole 8.7 cm x scale
    #: below the ankle (8.2 cm at 1.70 m); x - at 9 deg foot pitch (264 N) its CoP is 4.0 cm behind
    #: the ankle, ours 3.9 cm (the heel 7.9 cm x scale behind the ankle; -0.020 gave 2.6 cm).
    heel_in_calcn_m: tuple[_Offset, _Offset] = (-0.030, -0.045)
    #: per-foot shift [m, not scaled] of the shoe origin along the rear-foot x axis, the toe tip kept in
    #: place (that foot's length_m - shift), as fitted by `slipocp fit-shoe` per leading foot.  Why per foot: on the real
    #: trial the two feet disagree - the left foot's IK frame needs its heel 3.5-4 cm further back than
    #: the right's to put the CoP on its plate (a foot-frame or plate registration offset, not a
    #: different shoe), and one shared value fails one window or the other (issue 12 item 2)
    heel_shift_m: dict[Side, Float] = Field(default_factory=dict)

    def for_side(self, side: str) -> "Shoe":
        """The sole worn on one foot: length_m - :attr:`heel_shift_m` (the origin shift itself is
        applied by :func:`slipocp.contact.foot_contacts`)."""
        dx = float(self.heel_shift_m.get(side, 0.0))
        return self if dx == 0.0 else self.model_copy(update={"length_m": self.length_m - dx, "heel_shift_m": {}})

    @model_validator(mode="after")
    def _ball_after_heel(self):
        ball = self.toe_spring_start * self.length_m
        if self.heel_radius_m >= ball or self.heel_width_m / 2 >= ball:
            raise ValueError(f"heel_radius_m ({self.heel_radius_m}) and heel_width_m / 2 ({self.heel_width_m / 2}) "
                             f"must be shorter than the heel-to-ball distance toe_spring_start * length_m ({ball:.3f})")
        return self


def _range(ok, span: str, typical: float) -> AfterValidator:
    """A contact parameter's valid range (``ok(x)``, described by ``span``); the message quotes the
    value Neptune et al. (2000) and the paper use."""
    def check(x: float) -> float:
        if not ok(x):
            raise ValueError(f"must be {span} (Neptune et al. 2000 and the paper: {typical:g}), got {x:g}")
        return x
    return AfterValidator(check)


class ContactParams(_Strict):
    """Neptune et al. (2000) spring elements, paper eqs. 1-2 (``slipocp.contact``).

    Units (settled in ``slipocp.contact``; the source paper is not at hand): penetration depth v in
    m, velocities in m/s, forces in N **per element**:
    F_V = a0 (a1 v^a2 + a3 v^a4 sign(ydot)|ydot|^a5) >= 0 (ydot the element's vertical velocity,
    < 0 while compressing, so a3 < 0 adds force), F_H = -a0 a6 xdot clipped to +-mu F_V.
    With a1 = 1.44e6, 69 kg and 89 elements per foot quiet standing sinks the sole 13.6 mm
    (25.5 mm with 15; 17.5 mm on one foot), which only metres make plausible (mm would give µm).
    """

    # Valid ranges (checked at load time: out of range, IPOPT ran 1000 iterations before failing).
    # Neptune et al. (2000) and the paper use a2 = 2.2, a4 = 0.8, a5 = 1.5.  a2 >= 1: the elastic
    # force must not stiffen without bound at first contact (v^a2 with a2 < 1 has an infinite
    # slope at v = 0; Hertz contact is 1.5).  0 < a4 < 3: damping must vanish at zero depth (a4 > 0,
    # so the force is continuous at touch-down) and the C1 regularisation of v^a4 in slipocp.contact
    # holds for 0 < a4 < 3.  0 < a5 <= 3: damping grows with speed.  a3 <= 0: damping dissipates
    # (a3 > 0 would add energy while compressing).  a0, a6 > 0: no scale, no friction otherwise.
    a0: Annotated[Float, _range(lambda x: x > 0, "> 0", 0.0684)] = 0.0684            # [-] scale
    a1: Float = Field(gt=0)      # [N/m^a2 / a0] stiffness, subject-specific (paper 1.44e6 / 1.45e6)
    a2: Annotated[Float, _range(lambda x: 1 <= x <= 4, "in [1, 4]", 2.2)] = 2.2       # [-] stiffness exponent
    a3: Annotated[Float, _range(lambda x: x <= 0, "<= 0", -16000)] = -16000.0         # damping coefficient
    a4: Annotated[Float, _range(lambda x: 0 < x < 3, "in (0, 3)", 0.8)] = 0.8         # [-] depth exponent of damping
    a5: Annotated[Float, _range(lambda x: 0 < x <= 3, "in (0, 3]", 1.5)] = 1.5        # [-] velocity exponent
    a6: Annotated[Float, _range(lambda x: x > 0, "> 0", 3000)] = 3000.0               # [N s/m / a0] viscous friction
    #: exact number of elements per foot (the paper: 89 / 72 at 2 cm, 15 / 16 at 4 cm) ...
    elements_per_foot: Optional[Int] = Field(None, ge=1, le=2000)
    #: ... or a grid spacing; with both, the spacing sets the rows along the length and the count
    #: is enforced exactly by distributing elements over the rows (largest remainder)
    spacing_m: Float = Field(0.02, gt=0.002, lt=0.2)
    #: floor height in the (overground) lab frame [m]
    floor_height_m: Float = Field(0.0, ge=-5, le=5)


class Passive(_Strict):
    """Passive joint elements, the same in the dry solve and in slip trials (:mod:`slipocp.passive`).

    ``model: anderson1999`` (default): Anderson (1999, PhD thesis, UT Austin) eq. 4.4 double
    exponentials with Table G.2 parameters at hips, knees, ankles and lumbar + linear damping,
    a stiff knee extension stop (ours) and the MTP springs.  ``model: range_limit``: the previous
    model, MTP springs + the soft knee range limit only.  Angles in rad, OpenSim signs (CONVENTIONS).
    """

    model: Literal["anderson1999", "range_limit"] = "anderson1999"
    #: MTP joints are unactuated spring-dampers (paper: revolute MTP, no moment listed)
    mtp_stiffness_Nm_per_rad: Float = Field(100.0, gt=0)
    mtp_damping_Nms_per_rad: Float = Field(1.0, ge=0)
    mtp_rest_angle_deg: Float = Field(0.0, ge=-90, le=90)
    #: range_limit model: soft joint limits beyond the range (Huber ramp over 2 deg)
    knee_range_deg: tuple[float, float] = (-120.0, 10.0)
    limit_stiffness_Nm_per_rad: Float = Field(1000.0, ge=0)
    limit_damping_Nms_per_rad: Float = Field(1.0, ge=0)
    #: anderson1999 model: (k1 [N m], k2 [1/rad], k3 [N m], k4 [1/rad], theta1 [rad], theta2 [rad]) of
    #: M = k1 exp(k2 (q - theta2)) + k3 exp(k4 (q - theta1)); Anderson (1999) eq. 4.4, Table G.2 as
    #: transcribed by Falisse et al. (2019, 3dpredictsim PassiveMomentsData.m) and the Stanford HPL
    #: *_andersen1999.m scripts; hip theta1 -0.47 rad from the latter (Falisse: -0.6981)
    hip: tuple[Float, Float, Float, Float, Float, Float] = (-2.44, 5.05, 1.51, -21.88, -0.47, 1.81)
    knee: tuple[Float, Float, Float, Float, Float, Float] = (-6.09, 33.94, 11.03, -11.33, -2.40, 0.13)
    ankle: tuple[Float, Float, Float, Float, Float, Float] = (-2.03, 38.11, 0.18, -12.12, -0.74, 0.52)
    #: lumbar (trunk extension) row of Falisse et al. (2019); theta1 = -30 deg
    lumbar: tuple[Float, Float, Float, Float, Float, Float] = (-0.35, 30.72, 0.25, -20.36,
                                                                -0.5235987755982988, 0.17)
    #: linear damping of the double-exponential joints (Falisse et al. 2019: 0.1 N m s/rad)
    joint_damping_Nms_per_rad: Float = Field(0.1, ge=0)
    #: exp(z) continues as a quadratic beyond z = exponent_cap (overflow guard, C^2)
    exponent_cap: Float = Field(10.0, gt=0, le=50)
    #: knee extension stop [ours]: C^2 ramp from knee_stop_deg over knee_stop_transition_deg, then
    #: linear at knee_stop_stiffness_Nm_per_rad (0 = off); damping gated by the ramp's slope
    knee_stop_deg: Float = Field(2.0, ge=-10, le=20)
    knee_stop_transition_deg: Float = Field(1.0, gt=0, le=10)
    knee_stop_stiffness_Nm_per_rad: Float = Field(20000.0, ge=0)
    knee_stop_damping_Nms_per_rad: Float = Field(5.0, ge=0)

    @field_validator("knee_range_deg")
    @classmethod
    def _ordered(cls, value):
        # reversed, the two one-sided limits overlap and push the knee from both sides at once
        lo, hi = value
        if not lo < hi:
            raise ValueError(f"expected (min, max) with min < max in degrees, e.g. (-120, 10), got ({lo:g}, {hi:g})")
        return value


class GrfColumns(_Strict):
    """Column prefixes of one foot's force and point (CoP) vectors, e.g. ``1_ground_force_v``."""

    force: str
    point: str


class HeelContactPick(_Strict):
    """Which detected heel contact is t = 0: the ``index``-th (0 = first usable) rising crossing of
    ``leg``'s vertical GRF.  Why by leg and index: a trial with several strides has several
    candidates, and naming one survives re-cutting the file, where a time in seconds does not."""

    leg: Side
    index: Int = Field(0, ge=0, le=1000)


class Trial(_Strict):
    """The dry (non-slip) trial to track and, optionally, an experimental slip trial."""

    ik_file: Path
    grf_file: Path
    #: OpenSim ExternalLoads .xml that maps GRF columns to calcn_l / calcn_r (alternative to grf_columns)
    external_loads_file: Optional[Path] = None
    grf_columns: Optional[dict[Side, GrfColumns]] = None
    #: heel contact of the leading leg [s] in file time, or 'auto' (vertical GRF threshold)
    heel_contact_s: Union[Float, Literal["auto"]] = "auto"
    #: pick a detected contact by leg and index instead (leg must be the leading leg)
    heel_contact: Optional[HeelContactPick] = None
    #: our coordinate name -> the IK file's column (plain or OpenSim 4 ``/jointset/<j>/<c>/value``);
    #: unset names are found by the model's own coordinate names, then by ours
    coordinate_map: Optional[dict[str, str]] = None
    contact_threshold_N: Float = Field(20.0, gt=0)
    #: simulated window 0-190 ms; data truncated at 200 ms and resampled at 100 Hz (paper §2)
    window_s: Float = Field(0.19, gt=0.02, le=1.0)
    truncate_s: Float = Field(0.20, gt=0.02, le=1.0)
    resample_hz: Float = Field(100.0, gt=10, le=2000)
    #: treadmill belt speed [m/s] ('auto' estimates it from the stance foot; 0 = overground)
    belt_speed_m_s: Union[Annotated[Float, Field(ge=-10, le=10)], Literal["auto"]] = 0.0
    #: smoothing splines' effective cutoff [Hz] (gain 1/2), or 'gcv' for generalised cross-validation;
    #: GCV picked ~9 Hz (IK) and ~19 Hz (GRF) on the real trial but can collapse to a straight line
    #: on a sharp heel-strike ramp, hence fixed defaults
    kinematics_cutoff_hz: CutoffHz = 10.0
    grf_cutoff_hz: CutoffHz = 20.0
    #: normal force above which RCOF is evaluated (CONVENTIONS: 50 N)
    rcof_threshold_N: Float = Field(50.0, gt=0)
    #: braking-phase peak RCOF: posterior shear and normal force above this fraction of body weight
    rcof_braking_threshold_fraction_bw: Float = Field(0.10, gt=0, lt=2)
    #: optional experimental slip trial (IK) for the paper's Fig. 6
    slip_ik_file: Optional[Path] = None
    slip_heel_contact_s: Optional[Float] = None
    #: optional OpenSim inverse-dynamics generalised forces of the same trial (``*_moment`` columns,
    #: file time); when given, summary.json compares the solved moments with it (``moments_vs_id``)
    id_file: Optional[Path] = None
    #: free text shown in reports (e.g. that the trial is synthetic)
    note: str = ""

    @model_validator(mode="after")
    def _mapping(self):
        if self.grf_columns is None and self.external_loads_file is None:
            raise ValueError("give grf_columns or external_loads_file to map GRF columns to feet")
        if self.grf_columns is not None and set(self.grf_columns) != {"l", "r"}:
            raise ValueError("grf_columns needs both feet, 'l' and 'r'")
        if self.truncate_s < self.window_s:
            raise ValueError("truncate_s must be >= window_s")
        if self.heel_contact is not None and self.heel_contact_s != "auto":
            raise ValueError("give heel_contact_s or heel_contact (leg + index), not both")
        return self


class Subject(_Strict):
    name: SafeName
    description: str = ""
    sex: Optional[Literal["male", "female"]] = None
    age_yr: Optional[Float] = Field(None, gt=0, lt=120)
    #: body mass [kg]: scales the anthropometric model; with an .osim model optional - when given,
    #: every segment mass and inertia is scaled by mass_kg / (the model's total mass), as OpenSim's
    #: scale tool does (slipocp.model.build_model)
    mass_kg: Optional[Float] = Field(None, gt=10, lt=250)
    #: height [m]: scales the anthropometric model's lengths; with an .osim model optional and only
    #: checked (an .osim model's lengths are already the subject's: a disagreeing height is refused)
    height_m: Optional[Float] = Field(None, gt=0.8, lt=2.5)
    leading_leg: Side
    model: ModelSource = ModelSource()
    shoe: Shoe
    contact: ContactParams
    passive: Passive = Passive()
    trial: Trial
    problem: Path

    # filled by load_subject, not by the user
    source_file: Optional[Path] = Field(None, exclude=True)

    @model_validator(mode="after")
    def _anthropometry(self):
        if self.model.source == "anthropometric":
            for name in ("mass_kg", "height_m"):
                if getattr(self, name) is None:
                    raise ValueError(f"'{name}' missing: required with model source 'anthropometric' (it scales the model)")
        if self.trial.heel_contact is not None and self.trial.heel_contact.leg != self.leading_leg:
            raise ValueError(f"trial.heel_contact.leg '{self.trial.heel_contact.leg}' is not the leading leg "
                             f"'{self.leading_leg}' (t = 0 is the leading leg's heel contact)")
        return self

    @property
    def trailing_leg(self) -> Side:
        return "r" if self.leading_leg == "l" else "l"


# ----------------------------------------------------------------------------------------- problem
class TrackingWeights(_Strict):
    """Eq. 3 of the paper as a sum of goals: each channel's error is divided by its scale,
    squared and weighted.  Scales default to the acceptance RMSE targets, which balances radians
    against newtons without the paper's hand-tuned 1e5 / 0.08-5.12 weights."""

    rotations: tuple[str, ...] = TRACKED_ROTATIONS
    #: per-rotation weight (default 1); keys must be among ``rotations``
    rotation_weight: dict[str, Annotated[Float, Field(ge=0)]] = Field(default_factory=dict)
    rotation_scale_deg: Float = Field(2.0, gt=0)
    #: per-channel GRF weight (default 1); keys among shear_l normal_l shear_r normal_r
    grf_weight: dict[str, Annotated[Float, Field(ge=0)]] = Field(default_factory=dict)
    shear_scale_N: Float = Field(15.0, gt=0)
    normal_scale_N: Float = Field(25.0, gt=0)
    #: GRF scales as fractions of body weight (override the newton scales when given), so one set of
    #: weights travels across subjects (problems/paper_tracking.yaml: 15 / 712 and 25 / 712)
    shear_scale_fraction_bw: Optional[Float] = Field(None, gt=0, lt=1)
    normal_scale_fraction_bw: Optional[Float] = Field(None, gt=0, lt=1)
    #: optional weak tracking of pelvis translations (m); 0 = off (the initial state is pinned instead)
    pelvis_translation_weight: Float = Field(0.0, ge=0)
    pelvis_translation_scale_m: Float = Field(0.01, gt=0)
    #: small regularisation of moment rate (N·m/s)^2, keeps moment histories physiological
    moment_rate_weight: Float = Field(1e-4, ge=0)
    moment_rate_scale_Nm_per_s: Float = Field(1000.0, gt=0)

    @field_validator("rotations")
    @classmethod
    def _rotations(cls, value):
        return _known_names(value, _model_rotations(), "rotational coordinate")

    # a misspelt key (sheer_l) used to be ignored silently: that channel kept weight 1
    @field_validator("rotation_weight")
    @classmethod
    def _rotation_keys(cls, value, info: ValidationInfo):
        if "rotations" in info.data:  # else rotations itself failed and is reported
            _known_keys(value, info.data["rotations"], "tracking.rotations")
        return value

    @field_validator("grf_weight")
    @classmethod
    def _grf_keys(cls, value):
        _known_keys(value, GRF_CHANNELS, "the GRF channels")
        return value
    #: centre-of-pressure goal (issue 12 item 2): each foot's CoP moment error
    #: (F_y,sim / BW) (x_cop,sim - x_cop,exp) / cop_scale_m, gated to the points where the measured
    #: normal force exceeds cop_threshold_fraction_bw of body weight; 0 = off
    cop_weight: Float = Field(0.0, ge=0)
    cop_scale_m: Float = Field(0.01, gt=0)
    cop_threshold_fraction_bw: Float = Field(0.10, gt=0, lt=2)

    def grf_scales(self, body_weight_N: float) -> tuple[float, float, float, float]:
        """Error scales [N] of (shear_l, normal_l, shear_r, normal_r) for a subject of this weight."""
        shear = self.shear_scale_N if self.shear_scale_fraction_bw is None else self.shear_scale_fraction_bw * body_weight_N
        normal = (self.normal_scale_N if self.normal_scale_fraction_bw is None
                  else self.normal_scale_fraction_bw * body_weight_N)
        return (shear, normal, shear, normal)


def _model_coordinates() -> tuple[str, ...]:
    """The model's coordinate names (slipocp.model builds every model with these; imported lazily
    so loading a configuration does not import pinocchio)."""
    from .model import COORDINATES
    return COORDINATES


def _model_rotations() -> tuple[str, ...]:
    return tuple(c for c in _model_coordinates() if c not in ("pelvis_tx", "pelvis_ty"))


def _known_names(names: tuple[str, ...], valid: tuple[str, ...], what: str) -> tuple[str, ...]:
    """Every name must be one of ``valid`` and appear once (an unknown joint used to surface as a
    ValueError when the plant was built, or not at all)."""
    unknown = [n for n in names if n not in valid]
    if unknown:
        raise ValueError(f"unknown {what} {_names(unknown)}; valid: {' '.join(valid)}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"{_names(dup)} listed twice")
    return names


def _known_keys(weights: dict, valid, among: str) -> None:
    unknown = [k for k in weights if k not in valid]
    if unknown:
        raise ValueError(f"unknown key{'s' if len(unknown) > 1 else ''} {_names(unknown)}; "
                         f"valid keys ({among}): {' '.join(valid)}")



class Controls(_Strict):
    joints: tuple[str, ...] = ACTUATED_JOINTS
    #: 20 nodes evenly spaced over 0-0.19 s, linear interpolation (paper §2: 140 parameters)
    nodes: Int = Field(20, ge=2, le=400)
    interpolation: Literal["linear"] = "linear"
    bound_Nm: Float = Field(400.0, gt=0)

    @field_validator("joints")
    @classmethod
    def _joints(cls, value):
        if not value:
            raise ValueError("at least one actuated joint is needed")
        # the pelvis coordinates are the floating base: never actuated (slipocp.plant refuses them)
        return _known_names(value, tuple(c for c in _model_coordinates() if not c.startswith("pelvis")),
                            "actuated joint")


class Mesh(_Strict):
    intervals: Int = Field(50, ge=2, le=2000)
    #: collocation scheme, see slipocp.transcription (Radau IIA, 2 or 3 stages; both L-stable)
    scheme: Literal["radau", "radau3"] = "radau"

    @field_validator("scheme", mode="before")
    @classmethod
    def _withdrawn(cls, v):
        from .transcription import WITHDRAWN

        if isinstance(v, str) and v in WITHDRAWN:
            raise ValueError(WITHDRAWN[v])
        return v


class Smoothing(_Strict):
    """Widths of the smoothed contact model used by the optimiser (forward sims use exact contact).

    ``slipocp.contact`` uses them per element (all exactly zero out of contact):

    * ``force_width_N``: the F_V >= 0 clamp is a C2 quintic on [0, w] (0 below, F above);
    * ``depth_width_m``: v^a4 of the damping term is a C1 cubic on [0, w] (exact beyond);
    * ``velocity_width_m_s``: sign(x)|x|^a5 -> x (x^2 + w^2)^((a5-1)/2) (C-infinity; the exact one
      has an infinite second derivative at rest, which gives NaN Hessians);
    * ``friction_width_N``: the clip of the viscous law to +-mu F_V uses relu_w(z) = (z + sqrt(z^2+w^2))/2.
    """

    force_width_N: Float = Field(0.05, gt=0)
    depth_width_m: Float = Field(5e-4, gt=0)
    friction_width_N: Float = Field(0.5, gt=0)
    velocity_width_m_s: Float = Field(1e-3, gt=0)
    #: continuation: solve first with these factors times the widths, then 1.0
    continuation: tuple[Annotated[Float, Field(gt=0)], ...] = (1.0,)

    def scaled(self, factor: float) -> "Smoothing":
        """The same smoothing with every width multiplied by ``factor`` (one continuation stage)."""
        if not factor > 0:
            raise ValueError(f"width factor must be > 0, got {factor}")
        return self.model_copy(update={
            "force_width_N": self.force_width_N * factor, "depth_width_m": self.depth_width_m * factor,
            "friction_width_N": self.friction_width_N * factor,
            "velocity_width_m_s": self.velocity_width_m_s * factor,
        })


class Homotopy(_Strict):
    """Pelvis residual forces as a first stage (they must be absent from the final solution)."""

    pelvis_residuals: bool = True
    residual_weight: Float = Field(1.0, gt=0)
    residual_scale_N: Float = Field(10.0, gt=0)
    #: the residual stage (and a first residual-free solve) run on this coarser mesh; the result is
    #: interpolated onto mesh.intervals as the final stage's warm start (0 = same mesh throughout)
    coarse_intervals: Int = Field(20, ge=0, le=2000)
    #: when the data-guess solve is not `converged` (IPOPT failed, or the forward simulation does not
    #: reproduce it), run this many particle-swarm iterations from the data's moments and solve again
    #: from the swarm's best moment set (0 = no rescue)
    rescue_swarm_iterations: Int = Field(40, ge=0)


class Acceptance(_Strict):
    """When a dry solution counts as `converged`: IPOPT succeeded *and* the forward simulation with
    exact contact, driven by the solved moments from the solved initial state, reproduces the
    collocation trajectory within these limits (RMS over the window, every tracked rotation and
    every GRF channel)."""

    consistency_rotation_rms_deg: Float = Field(1.0, gt=0)
    consistency_grf_rms_fraction_bw: Float = Field(0.10, gt=0)


class WeightTuning(_Strict):
    """The paper's weight rule (§2: weights "adjusted by trial and error, between parameter
    optimization runs, depending on which simulated joint rotation or ground reaction force
    component differed most"), automated: after a solve, the channel whose RMSE exceeds its target
    (the channel's scale) by the largest factor gets its weight multiplied by ``factor``; repeat
    until every channel meets its target or after ``rounds`` re-solves (0 = off; ``--tune-weights``)."""

    rounds: Int = Field(0, ge=0, le=50)
    factor: Float = Field(2.0, gt=1)


class IpoptOptions(_Strict):
    max_iter: Int = Field(1000, ge=1)
    tol: Float = Field(1e-6, gt=0)
    constr_viol_tol: Float = Field(1e-6, gt=0)
    acceptable_tol: Float = Field(1e-4, gt=0)
    acceptable_iter: Int = Field(15, ge=0)
    #: IPOPT's linear solver; all but mumps and spral need a library (HSL, Pardiso) that the
    #: casadi wheel does not ship, so availability is probed once at load time (unavailable, IPOPT
    #: reported "failed" with a garbage iteration count only after the model was built)
    linear_solver: Literal["mumps", "spral", "ma27", "ma57", "ma77", "ma86", "ma97", "pardiso"] = "mumps"
    hessian: Literal["exact", "limited-memory"] = "exact"
    mu_strategy: Literal["adaptive", "monotone"] = "adaptive"
    print_level: Int = Field(0, ge=0, le=12)
    #: barrier parameter to restart from when a stage is warm-started from a good guess on a new
    #: mesh (IPOPT restarts at 0.1 by default and wanders: 184 iterations; 1e-4 took 36, benchmarks/solve.py)
    refine_mu_init: Float = Field(1e-4, gt=0)
    nlp_scaling_method: Literal["gradient-based", "none"] = "gradient-based"

    @field_validator("linear_solver")
    @classmethod
    def _available(cls, value):
        if not linear_solver_available(value):
            raise ValueError(f"IPOPT linear solver '{value}' is not available with this casadi (its library "
                             "is not installed); 'mumps' always is")
        return value


@functools.lru_cache(maxsize=None)
def linear_solver_available(name: str) -> bool:
    """Whether IPOPT can use ``name``: solve a 1-variable NLP once per process (a few ms)."""
    import casadi as ca

    x = ca.SX.sym("x")
    try:
        solver = ca.nlpsol("linear_solver_probe", "ipopt", {"x": x, "f": (x - 1) ** 2},
                           {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                            "ipopt.linear_solver": name})
        solver(x0=0)
    except RuntimeError:
        return False
    return bool(solver.stats()["success"])


class SlipSweep(_Strict):
    mu_start: Float = Field(1.0, gt=0, le=2)
    mu_step: Float = Field(0.01, gt=0, le=1)
    mu_floor: Float = Field(0.05, gt=0, le=2)
    #: a trial deviates "substantially" when the leading knee's RMSE vs dry over the window exceeds
    #: this (paper Table 1: 2.8 / 3.1 deg above the critical mu, 7.4 / 7.3 deg below it)
    critical_knee_rmse_deg: Float = Field(5.0, gt=0)
    #: divergence onset: first time |diff| exceeds this
    onset_threshold_deg: Float = Field(1.0, gt=0)
    #: CVODES tolerances of the slip trials: halving rtol from 1e-4 changes joint angles by ~0.001 deg
    #: (benchmarks/sweep.py checks it), so 1e-4 is converged for the figures and tables
    rtol: Float = Field(1e-4, gt=0)
    atol: Float = Field(1e-6, gt=0)
    #: JIT-compile the trial ODE with the system C compiler (~3 s once, ~5x faster trials);
    #: 'auto' = when a compiler is on the PATH
    jit: Union[bool, Literal["auto"]] = "auto"

    @model_validator(mode="after")
    def _range(self):
        if self.mu_floor > self.mu_start:
            raise ValueError(f"mu_floor ({self.mu_floor}) is above mu_start ({self.mu_start})")
        return self


class Swarm(_Strict):
    """The paper's stochastic optimiser: particle swarm (Kennedy & Eberhart 1995) with the
    constriction coefficients of Clerc & Kennedy (2002), plus Nelder-Mead refinements."""

    particles: Int = Field(30, ge=2)                    # paper: 30
    iterations: Int = Field(5000, ge=1)                 # paper: one run = 5000 swarm iterations
    nelder_mead_every: Int = Field(50, ge=1)            # paper: after every 50 swarm iterations
    nelder_mead_particles: Int = Field(5, ge=0)         # paper: global best + 5 random particles
    #: function evaluations per Nelder-Mead run (the 140-D initial simplex alone needs 141)
    nelder_mead_evals: Int = Field(200, ge=2)
    nelder_mead_step: Float = Field(0.05, gt=0)         # initial simplex edge, fraction of the bound
    constriction: Float = Field(0.7298, gt=0, lt=1)     # Clerc & Kennedy (2002), phi = 4.1
    c1: Float = Field(2.05, gt=0)
    c2: Float = Field(2.05, gt=0)
    max_velocity: Float = Field(0.2, gt=0)              # fraction of the search range
    #: particles start around the data-based inverse-dynamics moments (the collocation's guess)
    #: with this spread [N m]; particle 0 is the guess itself
    init_spread_Nm: Float = Field(20.0, ge=0)
    seed: Int = Field(1, ge=0)
    checkpoint_every: Int = Field(25, ge=1)
    #: moment bounds of the search space [N m]
    bound_Nm: Float = Field(250.0, gt=0)
    #: integrator tolerance of the swarm's forward simulations (the comparison re-evaluates both
    #: methods with the slip study's tighter one)
    #: (1e-3 keeps joint angles within ~0.6 deg of a 1e-5 integration at half the cost of 1e-4)
    rtol: Float = Field(1e-3, gt=0)
    atol: Float = Field(1e-5, gt=0)
    #: iterations of the swarm whose best moments warm-start IPOPT in `compare`
    warm_start_iterations: Int = Field(50, ge=1)


class InitialStateFit(_Strict):
    """Paper §2's preliminary optimisation: which coordinates of the data pose at t = 0 are adjusted
    so the contact forces match the measured GRF ({leading}/{trailing} stand for the legs).  The
    trailing MTP angle is needed because IK models with a welded MTP (like gait10dof18musc) cannot
    put the toes flat on the floor during heel-off."""

    fit: tuple[str, ...] = ("pelvis_ty", "pelvis_tilt", "mtp_angle_{trailing}",
                            "speed:pelvis_tx", "speed:pelvis_ty", "speed:ankle_angle_{trailing}")
    regularization: Float = Field(0.1, ge=0)
    #: keep the leading rear-foot's x where IK puts it, within this scale [m] (a residual of the fit;
    #: None = free).  Without it the pelvis-tilt offset that matches the trailing foot's GRF swings the
    #: landing foot forward (real trial: +1.5 deg, +2.3 cm, the foot then loads 2.3 cm anterior all
    #: stance); with it, add pelvis_tx to ``fit`` so the body can move back as a whole
    leading_foot_x_scale_m: Optional[Float] = Field(None, gt=0)

    @field_validator("fit")
    @classmethod
    def _fit(cls, value):
        coords = _model_coordinates()
        for leg, other in (("l", "r"), ("r", "l")):
            try:
                names = tuple(n.format(leading=leg, trailing=other) for n in value)
            except (KeyError, IndexError, ValueError, AttributeError):
                raise ValueError(f"bad placeholder in {_short(list(value))}: only {{leading}} and {{trailing}} "
                                 "are known") from None
            unknown = [n for n in names if n.removeprefix("speed:") not in coords]
            if unknown:
                raise ValueError(f"unknown coordinate {_names(unknown)} (optionally 'speed:<name>', with "
                                 f"{{leading}}/{{trailing}} for the legs); coordinates: {' '.join(coords)}")
        return value


class Recovery(_Strict):
    """Active slip recovery (``slipocp recover``, :mod:`slipocp.recover`): corrective moments added to
    the dry ones after a reaction latency, the least effort int sum dU^2 dt that meets a no-fall
    criterion.  Every criterion is relative to the dry replay (mu = 1, the same dry moments, exact
    contact) at the same instant, so a trial that does not slip meets it with dU = 0.  Thresholds
    [ours], motivated in slipocp/recover.py's docstring from the slip literature."""

    #: corrected joints ({leading}/{trailing} stand for the legs); Cham & Redfern (2001b): the
    #: leading hip and knee carry the measured corrective moments
    joints: tuple[str, ...] = ("hip_flexion_{leading}", "knee_angle_{leading}")
    #: reaction latencies of the map [s] (each on the dry run's 10 ms moment-node grid)
    latencies_s: tuple[Annotated[Float, Field(gt=0)], ...] = (0.05, 0.10, 0.15, 0.20)
    #: mu values of the map: this many from the critical mu (sweep) down to mu_floor
    mu_points: Int = Field(6, ge=1, le=50)
    mu_floor: Float = Field(0.05, gt=0, le=2)
    #: end of the recovery horizon [s after heel contact]; beyond the dry window the dry moments are
    #: held at their last node's value
    horizon_s: Float = Field(0.30, gt=0, le=1.0)
    #: path limits over [latency, horizon]: extra forward heel travel vs dry, pelvis height loss vs dry
    slip_max_m: Float = Field(0.10, gt=0)
    pelvis_drop_max_m: Float = Field(0.05, gt=0)
    #: terminal limits at the horizon: extra forward heel velocity (slip arrested; mean over the last 20 ms
    #: in the forward run, slipocp.recover.ARREST_WINDOW_S), extrapolated CoM (Hof 2005)
    #: relative to the leading heel no further behind the dry step's than this
    slip_velocity_max_m_s: Float = Field(0.10, gt=0)
    xcom_margin_m: Float = Field(0.05, gt=0)
    #: the collocation (smoothed friction) aims at this fraction of each limit, so the exact-contact
    #: forward run that judges the cell has room
    collocation_margin: Float = Field(0.8, gt=0, le=1)
    #: admissible |dU| per joint [N m]
    bound_Nm: Float = Field(250.0, gt=0)
    #: collocation mesh step [s] (the dry default is 3.8 ms; at 10 ms the real trial stayed infeasible for 75+
    #: iterations where 5 ms was feasible by iteration 25)
    mesh_step_s: Float = Field(0.005, gt=0, le=0.05)
    max_iter: Int = Field(60, ge=1)
    #: the collocation's contact smoothing = the problem's ``smoothing`` widths times this factor: the
    #: dry solve's friction width (5 N per element) is wider than mu F_V per element at low mu
    smoothing_factor: Float = Field(0.1, gt=0, le=1)
    #: re-solves when the forward run misses the criterion: each shifts the collocation's limits by the
    #: forward run's excess over the collocation (warm-started from the previous attempt)
    retries: Int = Field(1, ge=0, le=5)

    @field_validator("joints")
    @classmethod
    def _joints(cls, value):
        if not value:
            raise ValueError("at least one corrected joint is needed")
        for leg, other in (("l", "r"), ("r", "l")):
            try:
                names = tuple(n.format(leading=leg, trailing=other) for n in value)
            except (KeyError, IndexError, ValueError, AttributeError):
                raise ValueError(f"bad placeholder in {_short(list(value))}: only {{leading}} and {{trailing}} "
                                 "are known") from None
            _known_names(names, ACTUATED_JOINTS, "corrected (actuated) joint")
        return value


class Problem(_Strict):
    name: str = "dry_tracking"
    description: str = ""
    tracking: TrackingWeights = TrackingWeights()
    controls: Controls = Controls()
    mesh: Mesh = Mesh()
    smoothing: Smoothing = Smoothing()
    homotopy: Homotopy = Homotopy()
    acceptance: Acceptance = Acceptance()
    weight_tuning: WeightTuning = WeightTuning()
    initial_state: InitialStateFit = InitialStateFit()
    ipopt: IpoptOptions = IpoptOptions()
    slip: SlipSweep = SlipSweep()
    swarm: Swarm = Swarm()
    recovery: Recovery = Recovery()
    source_file: Optional[Path] = Field(None, exclude=True)


# ----------------------------------------------------------------------------------------- loading
#: a subject or problem file is a few kB; anything above this is not one (and is refused unread)
MAX_YAML_BYTES = 1_000_000
#: nodes of a YAML document after expanding aliases: the shipped files have ~200; a "billion
#: laughs" file of 9 nested aliases x 9 expands to 387 million
MAX_YAML_NODES = 100_000


class _BoundedLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses documents whose alias expansion is huge or recursive.

    PyYAML shares aliased nodes, so loading a bomb is cheap - but validating or quoting it is not.
    The node graph is measured (memoised by node) before it is turned into Python objects."""

    def construct_document(self, node):
        _expanded_size(node, {}, set())
        return super().construct_document(node)


class _YamlTooBig(Exception):
    pass


def _expanded_size(node, memo: dict, active: set) -> int:
    key = id(node)
    if key in memo:
        return memo[key]
    if key in active:
        raise _YamlTooBig("a recursive alias (an anchor used inside itself)")
    active.add(key)
    size = 1
    if isinstance(node, yaml.MappingNode):
        size += sum(_expanded_size(k, memo, active) + _expanded_size(v, memo, active) for k, v in node.value)
    elif isinstance(node, yaml.SequenceNode):
        size += sum(_expanded_size(v, memo, active) for v in node.value)
    active.discard(key)
    if size > MAX_YAML_NODES:
        raise _YamlTooBig(f"aliases expand to more than {MAX_YAML_NODES} values")
    memo[key] = size
    return size


def parse_yaml(text: str, source: Optional[Path] = None, what: str = "") -> Any:
    """``yaml.safe_load`` with bounded alias expansion and nesting; faults are :class:`InputError`."""
    try:
        return yaml.load(text, Loader=_BoundedLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise InputError(f"{what}not valid YAML{where}: {getattr(exc, 'problem', None) or exc}", source) from None
    except _YamlTooBig as exc:
        raise InputError(f"{what}refused: {exc}", source) from None
    except RecursionError:
        raise InputError(f"{what}refused: nested too deeply", source) from None
    except (ValueError, OverflowError) as exc:  # e.g. an integer of more than 4300 digits
        raise InputError(f"{what}not valid YAML: {exc}", source) from None


def read_yaml(path: Path) -> dict:
    """A YAML file whose top level is a mapping; a missing, oversized, binary or garbled file, or a
    folder, is an :class:`InputError` naming it (never a traceback)."""
    path = Path(path)
    if not path.exists():
        raise InputError("file not found", path)
    if path.is_dir():
        raise InputError("is a folder, expected a YAML file", path)
    try:
        size = path.stat().st_size
        if size > MAX_YAML_BYTES:
            raise InputError(f"file is {size} bytes, larger than the {MAX_YAML_BYTES} bytes a configuration "
                             "file may have", path)
        raw = path.read_bytes()[:MAX_YAML_BYTES + 1]  # a special file may report size 0
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", path) from None
    if len(raw) > MAX_YAML_BYTES:
        raise InputError(f"larger than the {MAX_YAML_BYTES} bytes a configuration file may have", path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("not a text file (cannot decode as UTF-8): expected a YAML file", path) from None
    data = parse_yaml(text, path)
    if not isinstance(data, dict):
        raise InputError(f"expected a mapping of fields at the top level, got {type(data).__name__}", path)
    return data


_read_yaml = read_yaml


_TYPE_TAGS = {"float", "int", "str", "bool", "list", "dict", "tuple", "none"}


def _clean_loc(loc) -> str:
    """Field path without pydantic's union-member tags (``float``, ``literal['auto']``...)."""
    parts = [str(p) for p in loc if not (isinstance(p, str) and (p in _TYPE_TAGS or "[" in p or "-" in p))]
    return ".".join(parts) or "(top level)"


def _validation_error(exc: ValidationError, path: Path, prefix: str = "") -> InputError:
    """The first problem as one line; the alternatives of a union are joined with 'or'.  The bad
    value is quoted through a bounded repr (at most ~200 characters)."""
    errs = exc.errors(include_url=False)
    loc = _clean_loc(errs[0]["loc"])
    same = [e for e in errs if _clean_loc(e["loc"]) == loc]
    msgs = []
    for e in same:
        if e["type"] == "extra_forbidden":
            msgs.append("unknown key (not a field of this section)")
        elif e["type"] == "missing":
            msgs.append("missing required field")
        else:
            msgs.append(e["msg"].removeprefix("Value error, "))
    msg = " or ".join(dict.fromkeys(msgs))
    e = same[0]
    if (e["type"] not in ("missing", "extra_forbidden", "value_error") and "input" in e
            and not isinstance(e["input"], dict)):
        msg = f"{msg} (got {_short(e['input'])})"
    rest = len(errs) - len(same)
    more = f" (and {rest} more problem{'s' if rest > 1 else ''})" if rest else ""
    loc = f"{prefix}.{loc}" if prefix and loc != "(top level)" else (prefix or loc)
    return InputError(msg + more, path, loc)


def validate(cls, data: Any, path: Path, prefix: str = ""):
    """``cls.model_validate(data)`` with any fault as one-line :class:`InputError` naming ``path``."""
    try:
        return cls.model_validate(data)
    except ValidationError as exc:
        raise _validation_error(exc, path, prefix) from None


def _resolve(base: Path, p: Optional[Path]) -> Optional[Path]:
    if p is None:
        return None
    p = Path(p).expanduser()
    return p if p.is_absolute() else (base / p).resolve()


def _with_paths(model: BaseModel, base: Path, path: Path, prefix: str = "", check: bool = True) -> dict:
    """Rebuild the model's data with every Path field resolved against ``base`` (and checked)."""
    out: dict[str, Any] = {}
    for name in type(model).model_fields:
        value = getattr(model, name)
        field = f"{prefix}{name}"
        if isinstance(value, BaseModel):
            out[name] = type(value)(**_with_paths(value, base, path, field + ".", check))
        elif isinstance(value, Path) and name != "source_file":
            resolved = _resolve(base, value)
            if check and not resolved.exists():
                raise InputError(f"file not found: {resolved}", path, field)
            if check and resolved.is_dir():  # every path field names a file (data, model, problem)
                raise InputError(f"is a folder, expected a file: {resolved}", path, field)
            out[name] = resolved
        else:
            out[name] = value
    return out


def apply_overrides(data: dict, overrides: list[str], path: Path) -> dict:
    """Apply ``--set a.b=value`` overrides (value parsed as YAML) to a nested dict.

    A key path must name fields (no empty parts), and it may not reach *through* a value
    (``--set trial.ik_file.x=1``): that used to replace the value by a section silently."""
    data = dict(data)
    for item in overrides or []:
        if "=" not in item:
            raise InputError(f"--set expects key.path=value, got {_short(item)}")
        key, raw = item.split("=", 1)
        key = key.strip()
        parts = key.split(".")
        if not all(parts):
            raise InputError(f"--set {_short(key)}: expected a dotted field path like mesh.intervals")
        value = parse_yaml(raw, what=f"--set {_short(key)}: value ")
        node = data
        for depth, part in enumerate(parts[:-1]):
            nxt = node.get(part)
            if nxt is not None and not isinstance(nxt, dict):
                raise InputError(f"--set {_short(key)}: '{'.'.join(parts[:depth + 1])}' is a value, not a section "
                                 f"(it is {_short(nxt)})", path)
            nxt = dict(nxt) if isinstance(nxt, dict) else {}
            node[part] = nxt
            node = nxt
        node[parts[-1]] = value
    return data


def _validated(cls, path: Path, overrides: Optional[list[str]]):
    """Read a YAML file, apply ``--set`` overrides and validate it as ``cls`` (one-line errors)."""
    data = apply_overrides(read_yaml(path), overrides or [], path)
    return validate(cls, data, path)


def load_subject(path: str | Path, overrides: Optional[list[str]] = None, check_files: bool = True) -> Subject:
    """Read a subject YAML file; raise :class:`InputError` (one line) on any problem."""
    path = Path(path)
    subject = _validated(Subject, path, overrides)
    resolved = _with_paths(subject, path.resolve().parent, path, check=check_files)
    resolved["source_file"] = path.resolve()
    return Subject(**resolved)


def load_problem(path: str | Path, overrides: Optional[list[str]] = None) -> Problem:
    path = Path(path)
    problem = _validated(Problem, path, overrides)
    return Problem(**{**problem.model_dump(), "source_file": path.resolve()})


def split_overrides(overrides: Optional[list[str]]) -> tuple[list[str], list[str]]:
    """Route ``--set`` items: ``subject.x=..`` (or a subject field) to the subject, the rest to the problem."""
    subj, prob = [], []
    subject_keys = set(Subject.model_fields)
    for item in overrides or []:
        key = item.split("=", 1)[0].strip()
        head = key.split(".", 1)[0]
        if head == "subject":
            if "." not in key:  # --set subject=3 would replace the whole subject file
                raise InputError(f"--set {_short(key)}: name a field of the subject file, e.g. subject.mass_kg=70")
            subj.append(item.split(".", 1)[1])
        elif head in subject_keys and head not in Problem.model_fields:
            subj.append(item)
        else:
            prob.append(item)
    return subj, prob


def load_run_config(subject_file: str | Path, overrides: Optional[list[str]] = None) -> tuple[Subject, Problem]:
    """The subject and the problem file it names, with ``--set`` overrides applied to either."""
    subj_over, prob_over = split_overrides(overrides)
    subject = load_subject(subject_file, subj_over)
    problem = load_problem(subject.problem, prob_over)
    return subject, problem


def resolved_config(subject: Subject, problem: Problem) -> dict:
    """Everything needed to rerun: both configurations, fully resolved, as plain data."""
    return {
        "subject": subject.model_dump(mode="json"),
        "problem": problem.model_dump(mode="json"),
    }


def finite(x: float) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)
