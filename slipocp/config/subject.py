"""The subject file's sections: model source, shoe, contact, passive joints, trial, the subject."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal, Optional, Union

from pydantic import AfterValidator, Field, field_validator, model_validator

from slipocp.config.base import CutoffHz, Float, Int, SafeName, Side, StrictModel
from slipocp.conventions import other


# ----------------------------------------------------------------------------------------- subject
class ModelSource(StrictModel):
    """Where the segment parameters come from."""

    #: anthropometric (Anderson & Pandy gait2392 scaled to mass_kg, height_m) or osim (an OpenSim model's bodies and joints)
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


class Shoe(StrictModel):
    """Parametric hard-sole shoe: outline and sole contour (paper §2, the 'scanned shoe', Fig. 2).

    All lengths in metres.  The sole is described in a shoe frame with x forward from the most
    posterior point of the heel, y up from the lowest point of the sole, z lateral; the frame is
    fixed to the rear-foot (translated into it, not rotated, as the paper translated its scan).
    ``slipocp.model.contact`` turns it into contact elements: outline (plan view) = rounded heel of
    ``heel_width_m`` -> ``ball_width_m`` at ``toe_spring_start * length_m`` -> elliptic toe;
    contour y(x) = heel rounding, heel-to-ball drop, toe spring.
    """

    #: shoe length, heel to toe tip
    length_m: Float = Field(gt=0.1, lt=0.45)
    #: sole width at the ball of the foot (plan view)
    ball_width_m: Float = Field(0.100, gt=0.03, lt=0.2)
    #: sole width at the heel (plan view)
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
        applied by :func:`slipocp.model.contact.foot_contacts`)."""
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


class ContactParams(StrictModel):
    """Neptune et al. (2000) spring elements, paper eqs. 1-2 (``slipocp.model.contact``).

    Units (settled in ``slipocp.model.contact``; the source paper is not at hand): penetration depth v in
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
    # so the force is continuous at touch-down) and the C1 regularisation of v^a4 in slipocp.model.contact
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

    @model_validator(mode="after")
    def _element_scales(self):
        """a0 scales every term, so the element's own coefficients are a0 a1, a0 |a3| and a0 a6 (the
        paper: 9.8e4, 1.1e3, 2.1e2).  An element stiffness a0 a1 below 1e2 lets a standing subject sink
        metres into the floor (89 elements, 700 N: (700 / 89 / 1e2)^(1/2.2) = 2.6 m), above 1e12 less
        than 10 micrometres - neither is a shoe on a floor - and products near the float limit
        (contact.a1: 1e300) overflowed the contact forces to inf and NaN (a traceback, or a silent
        zero GRF in the initial fit).  Damping and friction coefficients above 1e12 likewise."""
        for name, value, lo in (("a0 a1 (element stiffness)", self.a0 * self.a1, ELEMENT_STIFFNESS_RANGE[0]),
                                ("a0 |a3| (element damping)", self.a0 * abs(self.a3), 0.0),
                                ("a0 a6 (element friction)", self.a0 * self.a6, 0.0)):
            if not (math.isfinite(value) and lo <= value <= ELEMENT_STIFFNESS_RANGE[1]):
                bounds = f"in [{lo:g}, {ELEMENT_STIFFNESS_RANGE[1]:g}]" if lo else f"<= {ELEMENT_STIFFNESS_RANGE[1]:g}"
                raise ValueError(f"{name} = {value:.3g} must be {bounds} (the paper: {_PAPER_PRODUCTS[name]})")
        return self


#: allowed element coefficients a0 a1 (and the upper bound of a0 |a3|, a0 a6), see ContactParams._element_scales
ELEMENT_STIFFNESS_RANGE = (1e2, 1e12)
_PAPER_PRODUCTS = {"a0 a1 (element stiffness)": "0.0684 x 1.44e6 = 9.85e4", "a0 |a3| (element damping)": "1094",
                   "a0 a6 (element friction)": "205"}


class Passive(StrictModel):
    """Passive joint elements, the same in the dry solve and in slip trials (:mod:`slipocp.model.passive`).

    ``model: anderson1999`` (default): Anderson (1999, PhD thesis, UT Austin) eq. 4.4 double
    exponentials with Table G.2 parameters at hips, knees, ankles and lumbar + linear damping,
    a stiff knee extension stop (ours) and the MTP springs.  ``model: range_limit``: the previous
    model, MTP springs + the soft knee range limit only.  Angles in rad, OpenSim signs (CONVENTIONS).
    """

    #: passive joint moments: Anderson (1999) double exponentials with damping, or a range-limit spring only
    model: Literal["anderson1999", "range_limit"] = "anderson1999"
    #: MTP joints are unactuated spring-dampers (paper: revolute MTP, no moment listed)
    mtp_stiffness_Nm_per_rad: Float = Field(100.0, gt=0)
    #: MTP joint damping
    mtp_damping_Nms_per_rad: Float = Field(1.0, ge=0)
    #: MTP spring's rest angle
    mtp_rest_angle_deg: Float = Field(0.0, ge=-90, le=90)
    #: range_limit model: soft joint limits beyond the range (Huber ramp over 2 deg)
    knee_range_deg: tuple[float, float] = (-120.0, 10.0)
    #: stiffness of the range-limit model beyond the joint ranges
    limit_stiffness_Nm_per_rad: Float = Field(1000.0, ge=0)
    #: damping of the range-limit model
    limit_damping_Nms_per_rad: Float = Field(1.0, ge=0)
    #: anderson1999 model: (k1 [N m], k2 [1/rad], k3 [N m], k4 [1/rad], theta1 [rad], theta2 [rad]) of
    #: M = k1 exp(k2 (q - theta2)) + k3 exp(k4 (q - theta1)); Anderson (1999) eq. 4.4, Table G.2 as
    #: transcribed by Falisse et al. (2019, 3dpredictsim PassiveMomentsData.m) and the Stanford HPL
    #: *_andersen1999.m scripts; hip theta1 -0.47 rad from the latter (Falisse: -0.6981)
    hip: tuple[Float, Float, Float, Float, Float, Float] = (-2.44, 5.05, 1.51, -21.88, -0.47, 1.81)
    #: Anderson (1999) knee coefficients (k1, k2, k3, k4, k5, k6)
    knee: tuple[Float, Float, Float, Float, Float, Float] = (-6.09, 33.94, 11.03, -11.33, -2.40, 0.13)
    #: Anderson (1999) ankle coefficients (k1, k2, k3, k4, k5, k6)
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
    #: width of the smooth onset of the knee extension stop
    knee_stop_transition_deg: Float = Field(1.0, gt=0, le=10)
    #: stiffness of the knee extension stop
    knee_stop_stiffness_Nm_per_rad: Float = Field(20000.0, ge=0)
    #: damping of the knee extension stop
    knee_stop_damping_Nms_per_rad: Float = Field(5.0, ge=0)

    @field_validator("knee_range_deg")
    @classmethod
    def _ordered(cls, value):
        # reversed, the two one-sided limits overlap and push the knee from both sides at once
        lo, hi = value
        if not lo < hi:
            raise ValueError(f"expected (min, max) with min < max in degrees, e.g. (-120, 10), got ({lo:g}, {hi:g})")
        return value


class GrfColumns(StrictModel):
    """Column prefixes of one foot's force and point (CoP) vectors, e.g. ``1_ground_force_v``."""

    force: str
    point: str


class HeelContactPick(StrictModel):
    """Which detected heel contact is t = 0: the ``index``-th (0 = first usable) rising crossing of
    ``leg``'s vertical GRF.  Why by leg and index: a trial with several strides has several
    candidates, and naming one survives re-cutting the file, where a time in seconds does not."""

    #: the leg whose heel contact is picked
    leg: Side
    #: which of that leg's detected heel contacts (0 = first)
    index: Int = Field(0, ge=0, le=1000)


class CoordinateColumn(StrictModel):
    """An IK column with the sign of its angle: our coordinate = ``sign`` x the column.  Without
    ``sign`` the model's joint definition decides (the axis the coordinate turns about:
    :func:`slipocp.model.from_osim.planar_skeleton`); give it where the IK was not made with that
    model (a flexion-positive knee from another lab's model: ``sign: -1``)."""

    name: str
    sign: Optional[Literal[-1, 1]] = None

    @field_validator("sign", mode="before")
    @classmethod
    def _integer_sign(cls, v):
        if isinstance(v, bool) or (v is not None and v not in (-1, 1)):
            raise ValueError(f"sign must be -1 or 1, got {v!r}")
        return None if v is None else int(v)


class Trial(StrictModel):
    """The dry (non-slip) trial to track and, optionally, an experimental slip trial."""

    #: OpenSim inverse kinematics (.mot/.sto; degrees or radians per its header), relative to this file
    ik_file: Path
    #: OpenSim ground reaction forces (.mot/.sto), relative to this file
    grf_file: Path
    #: OpenSim ExternalLoads .xml that maps GRF columns to calcn_l / calcn_r (alternative to grf_columns)
    external_loads_file: Optional[Path] = None
    #: which GRF columns belong to which foot (else from external_loads_file or the OpenSim defaults)
    grf_columns: Optional[dict[Side, GrfColumns]] = None
    #: heel contact of the leading leg [s] in file time, or 'auto' (vertical GRF threshold)
    heel_contact_s: Union[Float, Literal["auto"]] = "auto"
    #: pick a detected contact by leg and index instead (leg must be the leading leg)
    heel_contact: Optional[HeelContactPick] = None
    #: our coordinate name -> the IK file's column (plain or OpenSim 4 ``/jointset/<j>/<c>/value``), or
    #: ``{name: <column>, sign: -1}`` to flip its sign; unset names are found by the model's own
    #: coordinate names, then by ours; unset signs come from the model's joint axes
    coordinate_map: Optional[dict[str, Union[str, CoordinateColumn]]] = None
    #: a 3-D model's IK (non-sagittal coordinates, tilted joint axes): 'project' fits the planar angles to
    #: each 3-D pose projected on the sagittal plane (the feet where the 3-D feet were;
    #: slipocp.model.projection), 'sagittal' takes the sagittal columns as they are (the others held at 0)
    three_d_kinematics: Literal["project", "sagittal"] = "project"
    #: vertical GRF above which a foot is loaded (heel contact detection)
    contact_threshold_N: Float = Field(20.0, gt=0)
    #: simulated window 0-190 ms; data truncated at 200 ms and resampled at 100 Hz (paper §2)
    window_s: Float = Field(0.19, gt=0.02, le=1.0)
    #: data kept after heel contact [paper: 200 ms]
    truncate_s: Float = Field(0.20, gt=0.02, le=1.0)
    #: resampling rate of the tracked data [paper: 100 Hz, 20 points]
    resample_hz: Float = Field(100.0, gt=10, le=2000)
    #: treadmill belt speed [m/s] ('auto' estimates it from the stance foot; 0 = overground)
    belt_speed_m_s: Union[Annotated[Float, Field(ge=-10, le=10)], Literal["auto"]] = 0.0
    #: smoothing splines' effective cutoff [Hz] (gain 1/2), or 'gcv' for generalised cross-validation;
    #: GCV picked ~9 Hz (IK) and ~19 Hz (GRF) on the real trial but can collapse to a straight line
    #: on a sharp heel-strike ramp, hence fixed defaults
    kinematics_cutoff_hz: CutoffHz = 10.0
    #: GRF smoothing: the splines' effective cut-off
    grf_cutoff_hz: CutoffHz = 20.0
    #: normal force above which RCOF is evaluated (CONVENTIONS: 50 N)
    rcof_threshold_N: Float = Field(50.0, gt=0)
    #: braking-phase peak RCOF: posterior shear and normal force above this fraction of body weight
    rcof_braking_threshold_fraction_bw: Float = Field(0.10, gt=0, lt=2)
    #: optional experimental slip trial (IK) for the paper's Fig. 6
    slip_ik_file: Optional[Path] = None
    #: heel contact of the experimental slip trial in slip_ik_file (file time)
    slip_heel_contact_s: Optional[Float] = None
    #: optional OpenSim inverse-dynamics generalised forces of the same trial (``*_moment`` columns,
    #: file time); when given, summary.json compares the solved moments with it (``moments_vs_id``)
    id_file: Optional[Path] = None
    #: optional OpenSim CMC controls (.sto, file time) of the same trial: a muscle-driven run (issue 27)
    #: compares its excitations with the muscle columns
    cmc_controls_file: Optional[Path] = None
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


class Subject(StrictModel):
    #: the subject's name: one safe folder name (results/<name>/...)
    name: SafeName
    #: free text, kept in the run's config.yaml
    description: str = ""
    #: for the record (not used by the model)
    sex: Optional[Literal["male", "female"]] = None
    #: for the record (not used by the model)
    age_yr: Optional[Float] = Field(None, gt=0, lt=120)
    #: body mass [kg]: scales the anthropometric model; with an .osim model optional - when given,
    #: every segment mass and inertia is scaled by mass_kg / (the model's total mass), as OpenSim's
    #: scale tool does (slipocp.model.planar.build_model)
    mass_kg: Optional[Float] = Field(None, gt=10, lt=250)
    #: height [m]: scales the anthropometric model's lengths; with an .osim model optional and only
    #: checked (an .osim model's lengths are already the subject's: a disagreeing height is refused)
    height_m: Optional[Float] = Field(None, gt=0.8, lt=2.5)
    #: the leading (slipping) leg whose heel contact is t = 0 (the paper's is the left)
    leading_leg: Side
    model: ModelSource = ModelSource()
    shoe: Shoe
    contact: ContactParams
    passive: Passive = Passive()
    trial: Trial
    #: the problem file (weights, mesh, solver settings), relative to this file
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
        return other(self.leading_leg)


