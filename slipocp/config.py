"""Load and validate subject and problem YAML files into frozen, typed objects.

Why pydantic: it gives typed, frozen models with unknown keys rejected (``extra="forbid"``) and
precise locations for every error, which we turn into the one-line messages the CLI prints.
Units live in the field names (``mass_kg``, ``length_m``) so a YAML file reads unambiguously.

Relative paths inside a YAML file are resolved against that file's folder, and data files are
checked to exist at load time, so a typo fails before a long solve, not after.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal, Optional, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .errors import InputError

Side = Literal["l", "r"]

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
    model_config = ConfigDict(extra="forbid", frozen=True)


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


class Shoe(_Strict):
    """Parametric hard-sole shoe: outline and sole contour (paper §2, the 'scanned shoe', Fig. 2).

    All lengths in metres.  The sole is described in a shoe frame with x forward from the most
    posterior point of the heel, y up from the lowest point of the sole, z lateral; the frame is
    fixed to the rear-foot (translated into it, not rotated, as the paper translated its scan).
    ``slipocp.contact`` turns it into contact elements: outline (plan view) = rounded heel of
    ``heel_width_m`` -> ``ball_width_m`` at ``toe_spring_start * length_m`` -> elliptic toe;
    contour y(x) = heel rounding, heel-to-ball drop, toe spring.
    """

    length_m: float = Field(gt=0.1, lt=0.45)
    ball_width_m: float = Field(0.100, gt=0.03, lt=0.2)
    heel_width_m: float = Field(0.070, gt=0.03, lt=0.2)
    #: radius of the rounded heel seen from the side: the contour rises as a quarter circle
    #: behind x = heel_radius_m, reaching y = heel_radius_m at the posterior point x = 0
    heel_radius_m: float = Field(0.030, ge=0.0, lt=0.2)
    #: rise of the sole under the toe tip ("toe spring"), quadratic from toe_spring_start
    toe_spring_m: float = Field(0.012, ge=0.0, lt=0.05)
    #: fraction of the length where the toe spring starts; also where the outline is widest and
    #: where the heel-to-ball drop ends (the ball of the foot, ~0.65-0.72 of a shoe's length)
    toe_spring_start: float = Field(0.70, gt=0.3, lt=1.0)
    #: heel-to-ball drop: the heel stack is this much thicker than the forefoot stack, so in the
    #: foot-fixed shoe frame the sole under the ball sits this much *higher* than under the heel
    #: (smoothstep ramp from x = heel_radius_m to the ball).  Standing flat then needs a slight
    #: plantarflexion (5 mm over ~0.19 m = 1.5 deg), as in a real shoe with a heel.
    heel_drop_m: float = Field(0.005, ge=0.0, lt=0.05)
    #: where the shoe sits on the foot: its frame origin (posterior x, lowest y of the sole)
    #: relative to the calcaneus origin, in the calcaneus frame of the generic 1.80 m model, scaled
    #: with the model's length_scale.  Default checked against the real gait10dof18musc trial
    #: (../shared/data/opensim_subject01, IK pose + force-plate CoP): y - at mid-stance, foot flat,
    #: its ankle joint centre is 9.0-9.5 cm above the floor, and ours puts the sole 8.7 cm x scale
    #: below the ankle (8.2 cm at 1.70 m); x - at 9 deg foot pitch (264 N) its CoP is 4.0 cm behind
    #: the ankle, ours 3.9 cm (the heel 7.9 cm x scale behind the ankle; -0.020 gave 2.6 cm).
    heel_in_calcn_m: tuple[float, float] = (-0.030, -0.045)
    #: per-foot shift [m, not scaled] of the shoe origin along the rear-foot x axis, the toe tip kept in
    #: place (that foot's length_m - shift), as fitted by `slipocp fit-shoe` per leading foot.  Why per foot: on the real
    #: trial the two feet disagree - the left foot's IK frame needs its heel 3.5-4 cm further back than
    #: the right's to put the CoP on its plate (a foot-frame or plate registration offset, not a
    #: different shoe), and one shared value fails one window or the other (issue 12 item 2)
    heel_shift_m: dict[Side, float] = Field(default_factory=dict)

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


class ContactParams(_Strict):
    """Neptune et al. (2000) spring elements, paper eqs. 1-2 (``slipocp.contact``).

    Units (settled in ``slipocp.contact``; the source paper is not at hand): penetration depth v in
    m, velocities in m/s, forces in N **per element**:
    F_V = a0 (a1 v^a2 + a3 v^a4 sign(ydot)|ydot|^a5) >= 0 (ydot the element's vertical velocity,
    < 0 while compressing, so a3 < 0 adds force), F_H = -a0 a6 xdot clipped to +-mu F_V.
    With a1 = 1.44e6, 69 kg and 89 elements per foot quiet standing sinks the sole 13.6 mm
    (25.5 mm with 15; 17.5 mm on one foot), which only metres make plausible (mm would give µm).
    """

    a0: float = 0.0684                 # [-] scale (paper)
    a1: float = Field(gt=0)            # [N/m^a2 / a0] stiffness, subject-specific (paper 1.44e6 / 1.45e6)
    a2: float = 2.2                    # [-] stiffness exponent (paper)
    a3: float = -16000.0               # damping coefficient (paper); < 0 dissipates with y up
    a4: float = 0.8                    # [-] depth exponent of damping (paper)
    a5: float = 1.5                    # [-] velocity exponent of damping (paper)
    a6: float = 3000.0                 # [N s/m / a0] viscous friction for slow sliding (paper)
    #: exact number of elements per foot (the paper: 89 / 72 at 2 cm, 15 / 16 at 4 cm) ...
    elements_per_foot: Optional[int] = Field(None, ge=1, le=2000)
    #: ... or a grid spacing; with both, the spacing sets the rows along the length and the count
    #: is enforced exactly by distributing elements over the rows (largest remainder)
    spacing_m: float = Field(0.02, gt=0.002, lt=0.2)
    #: floor height in the (overground) lab frame [m]
    floor_height_m: float = 0.0


class Passive(_Strict):
    """Passive joint elements, the same in the dry solve and in slip trials (:mod:`slipocp.passive`).

    ``model: anderson1999`` (default): Anderson (1999, PhD thesis, UT Austin) eq. 4.4 double
    exponentials with Table G.2 parameters at hips, knees, ankles and lumbar + linear damping,
    a stiff knee extension stop (ours) and the MTP springs.  ``model: range_limit``: the previous
    model, MTP springs + the soft knee range limit only.  Angles in rad, OpenSim signs (CONVENTIONS).
    """

    model: Literal["anderson1999", "range_limit"] = "anderson1999"
    #: MTP joints are unactuated spring-dampers (paper: revolute MTP, no moment listed)
    mtp_stiffness_Nm_per_rad: float = Field(100.0, gt=0)
    mtp_damping_Nms_per_rad: float = Field(1.0, ge=0)
    mtp_rest_angle_deg: float = 0.0
    #: range_limit model: soft joint limits beyond the range (Huber ramp over 2 deg)
    knee_range_deg: tuple[float, float] = (-120.0, 10.0)
    limit_stiffness_Nm_per_rad: float = Field(1000.0, ge=0)
    limit_damping_Nms_per_rad: float = Field(1.0, ge=0)
    #: anderson1999 model: (k1 [N m], k2 [1/rad], k3 [N m], k4 [1/rad], theta1 [rad], theta2 [rad]) of
    #: M = k1 exp(k2 (q - theta2)) + k3 exp(k4 (q - theta1)); Anderson (1999) eq. 4.4, Table G.2 as
    #: transcribed by Falisse et al. (2019, 3dpredictsim PassiveMomentsData.m) and the Stanford HPL
    #: *_andersen1999.m scripts; hip theta1 -0.47 rad from the latter (Falisse: -0.6981)
    hip: tuple[float, float, float, float, float, float] = (-2.44, 5.05, 1.51, -21.88, -0.47, 1.81)
    knee: tuple[float, float, float, float, float, float] = (-6.09, 33.94, 11.03, -11.33, -2.40, 0.13)
    ankle: tuple[float, float, float, float, float, float] = (-2.03, 38.11, 0.18, -12.12, -0.74, 0.52)
    #: lumbar (trunk extension) row of Falisse et al. (2019); theta1 = -30 deg
    lumbar: tuple[float, float, float, float, float, float] = (-0.35, 30.72, 0.25, -20.36,
                                                                -0.5235987755982988, 0.17)
    #: linear damping of the double-exponential joints (Falisse et al. 2019: 0.1 N m s/rad)
    joint_damping_Nms_per_rad: float = Field(0.1, ge=0)
    #: exp(z) continues as a quadratic beyond z = exponent_cap (overflow guard, C^2)
    exponent_cap: float = Field(10.0, gt=0, le=50)
    #: knee extension stop [ours]: C^2 ramp from knee_stop_deg over knee_stop_transition_deg, then
    #: linear at knee_stop_stiffness_Nm_per_rad (0 = off); damping gated by the ramp's slope
    knee_stop_deg: float = Field(2.0, ge=-10, le=20)
    knee_stop_transition_deg: float = Field(1.0, gt=0, le=10)
    knee_stop_stiffness_Nm_per_rad: float = Field(20000.0, ge=0)
    knee_stop_damping_Nms_per_rad: float = Field(5.0, ge=0)


class GrfColumns(_Strict):
    """Column prefixes of one foot's force and point (CoP) vectors, e.g. ``1_ground_force_v``."""

    force: str
    point: str


class Trial(_Strict):
    """The dry (non-slip) trial to track and, optionally, an experimental slip trial."""

    ik_file: Path
    grf_file: Path
    #: OpenSim ExternalLoads .xml that maps GRF columns to calcn_l / calcn_r (alternative to grf_columns)
    external_loads_file: Optional[Path] = None
    grf_columns: Optional[dict[Side, GrfColumns]] = None
    #: heel contact of the leading leg [s] in file time, or 'auto' (vertical GRF threshold)
    heel_contact_s: Union[float, Literal["auto"]] = "auto"
    contact_threshold_N: float = Field(20.0, gt=0)
    #: simulated window 0-190 ms; data truncated at 200 ms and resampled at 100 Hz (paper §2)
    window_s: float = Field(0.19, gt=0.02, le=1.0)
    truncate_s: float = Field(0.20, gt=0.02, le=1.0)
    resample_hz: float = Field(100.0, gt=10, le=2000)
    #: treadmill belt speed [m/s] ('auto' estimates it from the stance foot; 0 = overground)
    belt_speed_m_s: Union[float, Literal["auto"]] = 0.0
    #: smoothing splines' effective cutoff [Hz] (gain 1/2), or 'gcv' for generalised cross-validation;
    #: GCV picked ~9 Hz (IK) and ~19 Hz (GRF) on the real trial but can collapse to a straight line
    #: on a sharp heel-strike ramp, hence fixed defaults
    kinematics_cutoff_hz: Union[float, Literal["gcv"]] = 10.0
    grf_cutoff_hz: Union[float, Literal["gcv"]] = 20.0
    #: normal force above which RCOF is evaluated (CONVENTIONS: 50 N)
    rcof_threshold_N: float = Field(50.0, gt=0)
    #: braking-phase peak RCOF: posterior shear and normal force above this fraction of body weight
    rcof_braking_threshold_fraction_bw: float = Field(0.10, gt=0, lt=2)
    #: optional experimental slip trial (IK) for the paper's Fig. 6
    slip_ik_file: Optional[Path] = None
    slip_heel_contact_s: Optional[float] = None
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
        return self


class Subject(_Strict):
    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    sex: Optional[Literal["male", "female"]] = None
    age_yr: Optional[float] = Field(None, gt=0, lt=120)
    mass_kg: float = Field(gt=10, lt=250)
    height_m: float = Field(gt=0.8, lt=2.5)
    leading_leg: Side
    model: ModelSource = ModelSource()
    shoe: Shoe
    contact: ContactParams
    passive: Passive = Passive()
    trial: Trial
    problem: Path

    # filled by load_subject, not by the user
    source_file: Optional[Path] = Field(None, exclude=True)

    @property
    def trailing_leg(self) -> Side:
        return "r" if self.leading_leg == "l" else "l"


# ----------------------------------------------------------------------------------------- problem
class TrackingWeights(_Strict):
    """Eq. 3 of the paper as a sum of goals: each channel's error is divided by its scale,
    squared and weighted.  Scales default to the acceptance RMSE targets, which balances radians
    against newtons without the paper's hand-tuned 1e5 / 0.08-5.12 weights."""

    rotations: tuple[str, ...] = TRACKED_ROTATIONS
    rotation_weight: dict[str, float] = Field(default_factory=dict)
    rotation_scale_deg: float = Field(2.0, gt=0)
    grf_weight: dict[str, float] = Field(default_factory=dict)  # keys: shear_l normal_l shear_r normal_r
    shear_scale_N: float = Field(15.0, gt=0)
    normal_scale_N: float = Field(25.0, gt=0)
    #: GRF scales as fractions of body weight (override the newton scales when given), so one set of
    #: weights travels across subjects: 0.021 / 0.035 BW = 15 / 25 N for the 712 N real subject
    shear_scale_fraction_bw: Optional[float] = Field(None, gt=0, lt=1)
    normal_scale_fraction_bw: Optional[float] = Field(None, gt=0, lt=1)
    #: optional weak tracking of pelvis translations (m); 0 = off (the initial state is pinned instead)
    pelvis_translation_weight: float = Field(0.0, ge=0)
    pelvis_translation_scale_m: float = Field(0.01, gt=0)
    #: small regularisation of moment rate (N·m/s)^2, keeps moment histories physiological
    moment_rate_weight: float = Field(1e-4, ge=0)
    moment_rate_scale_Nm_per_s: float = Field(1000.0, gt=0)
    #: centre-of-pressure goal (issue 12 item 2): each foot's CoP moment error
    #: (F_y,sim / BW) (x_cop,sim - x_cop,exp) / cop_scale_m, gated to the points where the measured
    #: normal force exceeds cop_threshold_fraction_bw of body weight; 0 = off
    cop_weight: float = Field(0.0, ge=0)
    cop_scale_m: float = Field(0.01, gt=0)
    cop_threshold_fraction_bw: float = Field(0.10, gt=0, lt=2)

    def grf_scales(self, body_weight_N: float) -> tuple[float, float, float, float]:
        """Error scales [N] of (shear_l, normal_l, shear_r, normal_r) for a subject of this weight."""
        shear = self.shear_scale_N if self.shear_scale_fraction_bw is None else self.shear_scale_fraction_bw * body_weight_N
        normal = (self.normal_scale_N if self.normal_scale_fraction_bw is None
                  else self.normal_scale_fraction_bw * body_weight_N)
        return (shear, normal, shear, normal)


class Controls(_Strict):
    joints: tuple[str, ...] = ACTUATED_JOINTS
    #: 20 nodes evenly spaced over 0-0.19 s, linear interpolation (paper §2: 140 parameters)
    nodes: int = Field(20, ge=2, le=400)
    interpolation: Literal["linear"] = "linear"
    bound_Nm: float = Field(400.0, gt=0)


class Mesh(_Strict):
    intervals: int = Field(50, ge=2, le=2000)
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

    force_width_N: float = Field(0.05, gt=0)
    depth_width_m: float = Field(5e-4, gt=0)
    friction_width_N: float = Field(0.5, gt=0)
    velocity_width_m_s: float = Field(1e-3, gt=0)
    #: continuation: solve first with these factors times the widths, then 1.0
    continuation: tuple[float, ...] = (1.0,)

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
    residual_weight: float = Field(1.0, gt=0)
    residual_scale_N: float = Field(10.0, gt=0)
    #: the residual stage (and a first residual-free solve) run on this coarser mesh; the result is
    #: interpolated onto mesh.intervals as the final stage's warm start (0 = same mesh throughout)
    coarse_intervals: int = Field(20, ge=0, le=2000)
    #: when the data-guess solve is not `converged` (IPOPT failed, or the forward simulation does not
    #: reproduce it), run this many particle-swarm iterations from the data's moments and solve again
    #: from the swarm's best moment set (0 = no rescue)
    rescue_swarm_iterations: int = Field(40, ge=0)


class Acceptance(_Strict):
    """When a dry solution counts as `converged`: IPOPT succeeded *and* the forward simulation with
    exact contact, driven by the solved moments from the solved initial state, reproduces the
    collocation trajectory within these limits (RMS over the window, every tracked rotation and
    every GRF channel)."""

    consistency_rotation_rms_deg: float = Field(1.0, gt=0)
    consistency_grf_rms_fraction_bw: float = Field(0.10, gt=0)


class WeightTuning(_Strict):
    """The paper's weight rule (§2: weights "adjusted by trial and error, between parameter
    optimization runs, depending on which simulated joint rotation or ground reaction force
    component differed most"), automated: after a solve, the channel whose RMSE exceeds its target
    (the channel's scale) by the largest factor gets its weight multiplied by ``factor``; repeat
    until every channel meets its target or after ``rounds`` re-solves (0 = off; ``--tune-weights``)."""

    rounds: int = Field(0, ge=0, le=50)
    factor: float = Field(2.0, gt=1)


class IpoptOptions(_Strict):
    max_iter: int = Field(1000, ge=1)
    tol: float = Field(1e-6, gt=0)
    constr_viol_tol: float = Field(1e-6, gt=0)
    acceptable_tol: float = Field(1e-4, gt=0)
    acceptable_iter: int = Field(15, ge=0)
    linear_solver: str = "mumps"
    hessian: Literal["exact", "limited-memory"] = "exact"
    mu_strategy: Literal["adaptive", "monotone"] = "adaptive"
    print_level: int = Field(0, ge=0, le=12)
    #: barrier parameter to restart from when a stage is warm-started from a good guess on a new
    #: mesh (IPOPT restarts at 0.1 by default and wanders: 184 iterations; 1e-4 took 36, benchmarks/solve.py)
    refine_mu_init: float = Field(1e-4, gt=0)
    nlp_scaling_method: Literal["gradient-based", "none"] = "gradient-based"


class SlipSweep(_Strict):
    mu_start: float = Field(1.0, gt=0, le=2)
    mu_step: float = Field(0.01, gt=0, le=1)
    mu_floor: float = Field(0.05, gt=0, le=2)
    #: a trial deviates "substantially" when the leading knee's RMSE vs dry over the window exceeds
    #: this (paper Table 1: 2.8 / 3.1 deg above the critical mu, 7.4 / 7.3 deg below it)
    critical_knee_rmse_deg: float = Field(5.0, gt=0)
    #: divergence onset: first time |diff| exceeds this
    onset_threshold_deg: float = Field(1.0, gt=0)
    #: CVODES tolerances of the slip trials: halving rtol from 1e-4 changes joint angles by ~0.001 deg
    #: (benchmarks/sweep.py checks it), so 1e-4 is converged for the figures and tables
    rtol: float = Field(1e-4, gt=0)
    atol: float = Field(1e-6, gt=0)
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

    particles: int = Field(30, ge=2)                    # paper: 30
    iterations: int = Field(5000, ge=1)                 # paper: one run = 5000 swarm iterations
    nelder_mead_every: int = Field(50, ge=1)            # paper: after every 50 swarm iterations
    nelder_mead_particles: int = Field(5, ge=0)         # paper: global best + 5 random particles
    #: function evaluations per Nelder-Mead run (the 140-D initial simplex alone needs 141)
    nelder_mead_evals: int = Field(200, ge=2)
    nelder_mead_step: float = Field(0.05, gt=0)         # initial simplex edge, fraction of the bound
    constriction: float = Field(0.7298, gt=0, lt=1)     # Clerc & Kennedy (2002), phi = 4.1
    c1: float = Field(2.05, gt=0)
    c2: float = Field(2.05, gt=0)
    max_velocity: float = Field(0.2, gt=0)              # fraction of the search range
    #: particles start around the data-based inverse-dynamics moments (the collocation's guess)
    #: with this spread [N m]; particle 0 is the guess itself
    init_spread_Nm: float = Field(20.0, ge=0)
    seed: int = 1
    checkpoint_every: int = Field(25, ge=1)
    #: moment bounds of the search space [N m]
    bound_Nm: float = Field(250.0, gt=0)
    #: integrator tolerance of the swarm's forward simulations (the comparison re-evaluates both
    #: methods with the slip study's tighter one)
    #: (1e-3 keeps joint angles within ~0.6 deg of a 1e-5 integration at half the cost of 1e-4)
    rtol: float = Field(1e-3, gt=0)
    atol: float = Field(1e-5, gt=0)
    #: iterations of the swarm whose best moments warm-start IPOPT (`solve --swarm-start`)
    warm_start_iterations: int = Field(50, ge=1)


class InitialStateFit(_Strict):
    """Paper §2's preliminary optimisation: which coordinates of the data pose at t = 0 are adjusted
    so the contact forces match the measured GRF ({leading}/{trailing} stand for the legs).  The
    trailing MTP angle is needed because IK models with a welded MTP (like gait10dof18musc) cannot
    put the toes flat on the floor during heel-off."""

    fit: tuple[str, ...] = ("pelvis_ty", "pelvis_tilt", "mtp_angle_{trailing}",
                            "speed:pelvis_tx", "speed:pelvis_ty", "speed:ankle_angle_{trailing}")
    regularization: float = Field(0.1, ge=0)
    #: keep the leading rear-foot's x where IK puts it, within this scale [m] (a residual of the fit;
    #: None = free).  Without it the pelvis-tilt offset that matches the trailing foot's GRF swings the
    #: landing foot forward (real trial: +1.5 deg, +2.3 cm, the foot then loads 2.3 cm anterior all
    #: stance); with it, add pelvis_tx to ``fit`` so the body can move back as a whole
    leading_foot_x_scale_m: Optional[float] = Field(None, gt=0)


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
    source_file: Optional[Path] = Field(None, exclude=True)


# ----------------------------------------------------------------------------------------- loading
def _read_yaml(path: Path) -> dict:
    if not path.exists():
        raise InputError("file not found", path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise InputError(f"not valid YAML{where}: {getattr(exc, 'problem', exc)}", path) from None
    if not isinstance(data, dict):
        raise InputError("expected a mapping of fields at the top level", path)
    return data


_TYPE_TAGS = {"float", "int", "str", "bool", "list", "dict", "tuple", "none"}


def _clean_loc(loc) -> str:
    """Field path without pydantic's union-member tags (``float``, ``literal['auto']``...)."""
    parts = [str(p) for p in loc if not (isinstance(p, str) and (p in _TYPE_TAGS or "[" in p or "-" in p))]
    return ".".join(parts) or "(top level)"


def _validation_error(exc: ValidationError, path: Path) -> InputError:
    """The first problem as one line; the alternatives of a union are joined with 'or'."""
    errs = exc.errors()
    loc = _clean_loc(errs[0]["loc"])
    same = [e for e in errs if _clean_loc(e["loc"]) == loc]
    msgs = []
    for e in same:
        if e["type"] == "extra_forbidden":
            msgs.append("unknown key (not a field of this section)")
        elif e["type"] == "missing":
            msgs.append("missing required field")
        else:
            msgs.append(e["msg"])
    msg = " or ".join(dict.fromkeys(msgs))
    e = same[0]
    if e["type"] not in ("missing", "extra_forbidden") and "input" in e and not isinstance(e["input"], dict):
        msg = f"{msg} (got {e['input']!r})"
    rest = len(errs) - len(same)
    more = f" (and {rest} more problem{'s' if rest > 1 else ''})" if rest else ""
    return InputError(msg + more, path, loc)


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
            out[name] = resolved
        else:
            out[name] = value
    return out


def apply_overrides(data: dict, overrides: list[str], path: Path) -> dict:
    """Apply ``--set a.b=value`` overrides (value parsed as YAML) to a nested dict."""
    data = dict(data)
    for item in overrides or []:
        if "=" not in item:
            raise InputError(f"--set expects key.path=value, got {item!r}")
        key, raw = item.split("=", 1)
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise InputError(f"--set {key}: value {raw!r} is not valid YAML") from None
        node = data
        parts = key.strip().split(".")
        for part in parts[:-1]:
            nxt = node.get(part)
            nxt = dict(nxt) if isinstance(nxt, dict) else {}
            node[part] = nxt
            node = nxt
        node[parts[-1]] = value
    return data


def _validated(cls, path: Path, overrides: Optional[list[str]]):
    """Read a YAML file, apply ``--set`` overrides and validate it as ``cls`` (one-line errors)."""
    data = apply_overrides(_read_yaml(path), overrides or [], path)
    try:
        return cls(**data)
    except ValidationError as exc:
        raise _validation_error(exc, path) from None
    except TypeError as exc:  # e.g. a list where a mapping was expected at the top level
        raise InputError(str(exc), path) from None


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
