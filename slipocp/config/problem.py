"""The problem file's sections: tracking weights, controls, mesh, smoothing, homotopy, acceptance, weight rule,
IPOPT, slip sweep, swarm, initial-state fit, active recovery, the problem."""
from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Annotated, Literal, Optional, Union

import casadi as ca
from pydantic import Field, ValidationInfo, field_validator, model_validator

from slipocp.config.base import Float, Int, StrictModel, _names, _short
from slipocp.config.muscles import Actuation, Muscles
from slipocp.conventions import (
    ACTUATED_JOINTS,
    COLLOCATION_SCHEMES,
    COORDINATES,
    GRF_CHANNELS,
    TRACKED_ROTATIONS,
    WITHDRAWN_SCHEMES,
    other,
)


# ----------------------------------------------------------------------------------------- problem
class TrackingWeights(StrictModel):
    """Eq. 3 of the paper as a sum of goals: each channel's error is divided by its scale,
    squared and weighted.  Scales default to the acceptance RMSE targets, which balances radians
    against newtons without the paper's hand-tuned 1e5 / 0.08-5.12 weights."""

    #: the joint rotations of eq. 3 [paper]: pelvis tilt, lumbar, both hips, knees and ankles
    rotations: tuple[str, ...] = TRACKED_ROTATIONS
    #: per-rotation weight (default 1); keys must be among ``rotations``
    rotation_weight: dict[str, Annotated[Float, Field(ge=0)]] = Field(
        default_factory=lambda: {"pelvis_tilt": 2.0, "lumbar_extension": 2.0, "ankle_angle_r": 2.0, "ankle_angle_l": 2.0})
    #: error scale of every rotation: errors are divided by it before squaring (our RMSE target)
    rotation_scale_deg: Float = Field(2.0, gt=0)
    #: per-channel GRF weight (default 1); keys among shear_l normal_l shear_r normal_r
    grf_weight: dict[str, Annotated[Float, Field(ge=0)]] = Field(default_factory=lambda: {"shear_l": 4.0, "shear_r": 4.0})
    #: error scale of the shear GRF, when shear_scale_fraction_bw is not given
    shear_scale_N: Float = Field(15.0, gt=0)
    #: error scale of the normal GRF, when normal_scale_fraction_bw is not given
    normal_scale_N: Float = Field(25.0, gt=0)
    #: GRF scales as fractions of body weight (override the newton scales when given), so one set of
    #: weights travels across subjects (problems/paper_tracking.yaml: 15 / 712 and 25 / 712)
    shear_scale_fraction_bw: Optional[Float] = Field(0.0210674, gt=0, lt=1)
    #: normal-GRF error scale as a fraction of body weight (25 N at 712 N).  With the initial-state
    #: fit's leading-leg speeds 25 N gives 12.0 / 14.9 N normal RMSE (real trial, left / right window);
    #: 15 N reached 13.1 / 14.9 N without them but pushed the trailing ankle over its 2 deg target
    normal_scale_fraction_bw: Optional[Float] = Field(0.0351124, gt=0, lt=1)
    #: optional weak tracking of pelvis translations (m); 0 = off (the initial state is pinned instead)
    pelvis_translation_weight: Float = Field(0.0, ge=0)
    #: error scale of the optional pelvis-translation goal
    pelvis_translation_scale_m: Float = Field(0.01, gt=0)
    #: small regularisation of moment rate (N·m/s)^2, keeps moment histories physiological.  The solved
    #: moments are exactly rnea of the solved motion + contact, so they differ from OpenSim's ID only
    #: through motion and GRF; a larger weight damps the leg's ringing after heel contact.  Real trial,
    #: left / right window: 0.01 -> leading hip vs ID 23.3 / 22.4 N m, normal RMSE 13.5 / 14.3 N;
    #: 0.3 -> 20.0 / 20.4 N m, 12.0 / 14.9 N; 1.0 -> 19.1 / 19.7 N m, 10.5 / 15.2 N (issue 12)
    moment_rate_weight: Float = Field(0.3, ge=0)
    #: scale of the moment-rate regulariser: 1000 N m/s costs one unit
    moment_rate_scale_Nm_per_s: Float = Field(1000.0, gt=0)
    #: per-joint factors on moment_rate_weight (default 1); keys are actuated joints, {leading}/{trailing} allowed
    moment_rate_joint_factor: dict[str, Annotated[Float, Field(ge=0)]] = Field(default_factory=dict)
    #: optional regularisation of the moments' size, (1/T) int sum (u / moment_scale_Nm)^2 dt (goals.MomentMagnitude); 0 = off
    moment_weight: Float = Field(0.0, ge=0)
    #: scale of the optional moment-size goal
    moment_scale_Nm: Float = Field(100.0, gt=0)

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

    @field_validator("moment_rate_joint_factor")
    @classmethod
    def _rate_keys(cls, value):
        for names in _per_leading_leg(tuple(value)):
            _known_names(names, ACTUATED_JOINTS, "actuated joint")
        return value

    def moment_rate_factors(self, actuated, leading: str) -> tuple[float, ...]:
        """The factor of each actuated joint (in order) for a window led by ``leading``."""
        trail = other(leading)
        named = {k.format(leading=leading, trailing=trail): v for k, v in self.moment_rate_joint_factor.items()}
        return tuple(float(named.get(j, 1.0)) for j in actuated)

    @field_validator("grf_weight")
    @classmethod
    def _grf_keys(cls, value):
        _known_keys(value, GRF_CHANNELS, "the GRF channels")
        return value
    #: centre-of-pressure goal (issue 12 item 2): each foot's CoP moment error
    #: (F_y,sim / BW) (x_cop,sim - x_cop,exp) / cop_scale_m, gated to the points where the measured
    #: normal force exceeds cop_threshold_fraction_bw of body weight; 0 = off
    cop_weight: Float = Field(0.0, ge=0)
    #: CoP goal's scale: a 1 cm CoP offset at 1 BW costs one unit, like 2 deg or 25 N
    cop_scale_m: Float = Field(0.01, gt=0)
    #: CoP goal's gate and the gate of summary.json's cop_error: where the plate carries more than this
    cop_threshold_fraction_bw: Float = Field(0.10, gt=0, lt=2)

    def grf_scales(self, body_weight_N: float) -> tuple[float, float, float, float]:
        """Error scales [N] of (shear_l, normal_l, shear_r, normal_r) for a subject of this weight."""
        shear = self.shear_scale_N if self.shear_scale_fraction_bw is None else self.shear_scale_fraction_bw * body_weight_N
        normal = (self.normal_scale_N if self.normal_scale_fraction_bw is None
                  else self.normal_scale_fraction_bw * body_weight_N)
        return (shear, normal, shear, normal)


def _model_rotations() -> tuple[str, ...]:
    return tuple(c for c in COORDINATES if c not in ("pelvis_tx", "pelvis_ty"))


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


def _per_leading_leg(value: tuple[str, ...]) -> list[tuple[str, ...]]:
    """``value`` with {leading}/{trailing} filled in for either leading leg (l, then r): a name list
    must be valid whichever leg leads; a ValueError for any other placeholder."""
    try:
        return [tuple(n.format(leading=leg, trailing=other) for n in value) for leg, other in (("l", "r"), ("r", "l"))]
    except (KeyError, IndexError, ValueError, AttributeError):
        raise ValueError(f"bad placeholder in {_short(list(value))}: only {{leading}} and {{trailing}} "
                         "are known") from None


def _known_keys(weights: dict, valid, among: str) -> None:
    unknown = [k for k in weights if k not in valid]
    if unknown:
        raise ValueError(f"unknown key{'s' if len(unknown) > 1 else ''} {_names(unknown)}; "
                         f"valid keys ({among}): {' '.join(valid)}")



class Controls(StrictModel):
    #: the actuated joints [paper]: bilateral hip, knee, ankle and lumbar extension (7 moments)
    joints: tuple[str, ...] = ACTUATED_JOINTS
    #: 20 nodes evenly spaced over 0-0.19 s, linear interpolation (paper §2: 140 parameters)
    nodes: Int = Field(20, ge=2, le=400)
    #: between the nodes [paper: Pandy et al. 1995]
    interpolation: Literal["linear"] = "linear"
    #: bound on every moment node
    bound_Nm: Float = Field(400.0, gt=0)

    @field_validator("joints")
    @classmethod
    def _joints(cls, value):
        if not value:
            raise ValueError("at least one actuated joint is needed")
        # the pelvis coordinates are the floating base: never actuated (slipocp.model.plant refuses them)
        return _known_names(value, tuple(c for c in COORDINATES if not c.startswith("pelvis")),
                            "actuated joint")


class Mesh(StrictModel):
    #: collocation mesh intervals of the final stage over the 0.19 s window (finer than the control grid)
    intervals: Int = Field(50, ge=2, le=2000)
    #: collocation scheme, see slipocp.ocp.transcription (Radau IIA, 2 or 3 stages; both L-stable)
    scheme: Literal[tuple(COLLOCATION_SCHEMES)] = "radau"

    @field_validator("scheme", mode="before")
    @classmethod
    def _withdrawn(cls, v):
        if isinstance(v, str) and v in WITHDRAWN_SCHEMES:
            raise ValueError(WITHDRAWN_SCHEMES[v])
        return v


class Smoothing(StrictModel):
    """Widths of the smoothed contact model used by the optimiser (forward sims use exact contact).

    ``slipocp.model.contact`` uses them per element (all exactly zero out of contact):

    * ``force_width_N``: the F_V >= 0 clamp is a C2 quintic on [0, w] (0 below, F above);
    * ``depth_width_m``: v^a4 of the damping term is a C1 cubic on [0, w] (exact beyond);
    * ``velocity_width_m_s``: sign(x)|x|^a5 -> x (x^2 + w^2)^((a5-1)/2) (C-infinity; the exact one
      has an infinite second derivative at rest, which gives NaN Hessians);
    * ``friction_width_N``: the clip of the viscous law to +-mu F_V uses relu_w(z) = (z + sqrt(z^2+w^2))/2.
    """

    #: width of the smooth clamp F_V >= 0, per element
    force_width_N: Float = Field(0.5, gt=0)
    #: width of the smoothed contact depth
    depth_width_m: Float = Field(5e-4, gt=0)
    #: width of the smoothed friction saturation |F_H| <= mu F_V, per element
    friction_width_N: Float = Field(5.0, gt=0)
    #: width of the smoothed sign of the sliding velocity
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


class Homotopy(StrictModel):
    """Pelvis residual forces as a first stage (they must be absent from the final solution)."""

    #: first stage with penalised pelvis residual forces, then removed (keeps the solver out of the 'flying' minimum)
    pelvis_residuals: bool = True
    #: weight of the residual penalty in the first stage
    residual_weight: Float = Field(1.0, gt=0)
    #: scale of the residual penalty: 10 N of pelvis residual costs one unit
    residual_scale_N: Float = Field(10.0, gt=0)
    #: the residual stage (and a first residual-free solve) run on this coarser mesh; the result is
    #: interpolated onto mesh.intervals as the final stage's warm start (0 = same mesh throughout)
    coarse_intervals: Int = Field(20, ge=0, le=2000)
    #: when the solve is not `converged` - IPOPT failed, or the forward simulation does not reproduce it
    #: even after the gap_* steps below - run this many particle-swarm iterations from the data's moments
    #: and solve again from the swarm's best moment set, unless the swarm did not improve on its start
    #: (0 = no rescue)
    rescue_swarm_iterations: Int = Field(40, ge=0)
    #: when the solve is `inconsistent` and its gap is the contact smoothing's (slipocp.tracking.gap: a
    #: forward run on the smoothed contact follows the collocation), re-solve from the solution with every
    #: smoothing width times each factor in turn, toward the exact law ([] = off)
    gap_smoothing_factors: tuple[Annotated[Float, Field(gt=0, lt=1)], ...] = (0.3, 0.1)
    #: ... and when the gap is the mesh's (that smoothed forward run departs too), re-solve on
    #: mesh.intervals x this (1 = off); both steps run, the diagnosed one first
    gap_mesh_factor: Int = Field(2, ge=1, le=8)
    #: stop closing the gap once its re-solves took this many times the first solve's wall time
    gap_budget: Float = Field(3.0, ge=0)
    #: the final mesh's primal start: ``interpolate`` = the previous stage's trajectory resampled,
    #: ``forward`` = a forward simulation of its moments (dynamically consistent states).  With the
    #: exact Hessian an interpolated start wandered for 670+ iterations on the real trial; with the
    #: Gauss-Newton Hessian it takes as few iterations as the forward one (real trial 12 vs 13, subject 1
    #: 16 vs 18, subject 2 9 vs 9, gait2354 13 vs 14) without the simulation (~0.5 s CPU; issue 26)
    final_start: Literal["forward", "interpolate"] = "interpolate"
    #: also move the previous stage's multipliers onto the final mesh (slipocp.ocp.homotopy.interpolate_duals)
    #: and warm-start IPOPT from them (warm_start_init_point) instead of a low-barrier cold start.
    #: Off: on the real trial it cuts the final stage from 110 to 85 iterations (same objective to 4e-13)
    #: but each warm-started iteration costs ~30 % more CPU (the adaptive barrier update's extra solves),
    #: 14.6 vs 14.3 s CPU - no gain (benchmarks/solve.py, issue 15); with a monotone barrier it takes 41
    #: iterations to another local minimum (objective -8.7e-5 relative)
    final_duals: bool = False
    #: IPOPT tolerance (tol and constr_viol_tol) of the stages before the final one (0 = ipopt.tol):
    #: they only make the final stage's start, which is solved to ipopt.tol.  Off: the final stage's path
    #: is sensitive to its start - 1e-3 alone sent it to another local minimum in 188 iterations; with
    #: final_duals 73 iterations, same objective (6e-12), 13.5 vs 14.3 s CPU (within the machine's noise)
    coarse_tol: Float = Field(0.0, ge=0)
    #: the residual stage's contact smoothing widths are the problem's x this (1 = the same): a gentler
    #: landscape for the first steps from the data; the later stages run at the problem's widths.
    #: Whole default solve (Gauss-Newton, issue 26), real trial / subject 1 / subject 2 iterations:
    #: x1 71 / 67 / 62, x2 66 / 66 / 78, x3 46 / 51 / 48, x5 55 / 63 / 47 - one optimum throughout
    residual_smoothing_factor: Float = Field(3.0, ge=1)


class Acceptance(StrictModel):
    """When a dry solution counts as `converged`: IPOPT succeeded *and* the forward simulation with
    exact contact, driven by the solved moments from the solved initial state, reproduces the
    collocation trajectory within these limits (RMS over the window, every tracked rotation and
    every GRF channel)."""

    #: a run is converged only if the forward simulation (exact contact) is within this RMS of the collocation on every tracked rotation
    consistency_rotation_rms_deg: Float = Field(1.0, gt=0)
    #: ... and within this fraction of body weight RMS on every GRF channel
    consistency_grf_rms_fraction_bw: Float = Field(0.10, gt=0)


class WeightTuning(StrictModel):
    """The paper's weight rule (§2: weights "adjusted by trial and error, between parameter
    optimization runs, depending on which simulated joint rotation or ground reaction force
    component differed most"), automated: after a solve, the channel whose RMSE exceeds its target
    (the channel's scale) by the largest factor gets its weight multiplied by ``factor``; repeat
    until every channel meets its target or after ``rounds`` re-solves (0 = off; ``--tune-weights``)."""

    #: the paper's weight rule, rounds of re-solves raising the worst channel's weight (0 = off; `solve --tune-weights K`)
    rounds: Int = Field(0, ge=0, le=50)
    #: each round multiplies the worst channel's weight by this
    factor: Float = Field(2.0, gt=1)


class IpoptOptions(StrictModel):
    #: IPOPT iteration limit per stage
    max_iter: Int = Field(1000, ge=1)
    #: IPOPT convergence tolerance (final stage)
    tol: Float = Field(1e-6, gt=0)
    #: IPOPT constraint violation tolerance
    constr_viol_tol: Float = Field(1e-6, gt=0)
    #: IPOPT 'acceptable' tolerance
    acceptable_tol: Float = Field(1e-4, gt=0)
    #: iterations at the acceptable level before IPOPT stops there
    acceptable_iter: Int = Field(15, ge=0)
    #: IPOPT's linear solver; all but mumps and spral need a library (HSL, Pardiso) that the
    #: casadi wheel does not ship, so availability is probed once at load time (unavailable, IPOPT
    #: reported "failed" with a garbage iteration count only after the model was built)
    linear_solver: Literal["mumps", "spral", "ma27", "ma57", "ma77", "ma86", "ma97", "pardiso"] = "mumps"
    #: the Lagrangian Hessian: ``gauss-newton`` (the tracking least squares' Gauss-Newton part, the
    #: constraints' curvature dropped: positive semidefinite, no inertia corrections; the final stage is
    #: polished with the exact Hessian, slipocp.ocp.homotopy), ``exact``, or ``limited-memory`` (IPOPT's
    #: L-BFGS) - see slipocp.codegen.structured.HESSIANS.  Real trial (issue 26, benchmarks/solve.py):
    #: exact 430 iterations, 40 s CPU (f3ecc54); gauss-newton with the defaults below 46 iterations,
    #: 3.2 s CPU (NLP on the VM) / 2.0 s (compiled), the same optimum polished to ``tol``
    hessian: Literal["gauss-newton", "exact", "limited-memory"] = "gauss-newton"
    #: a Gauss-Newton solve stops at this tolerance (its tail converges only linearly); the final stage
    #: is then polished with the exact Hessian, warm-started, to ``tol`` (1-3 iterations)
    gauss_newton_tol: Float = Field(1e-3, gt=0)
    #: ... and after at most this many iterations; a Gauss-Newton solve that has not converged by then
    #: is continued with the exact Hessian from its last iterate (within ``max_iter`` in all).  The default
    #: subjects' Gauss-Newton solves take <= 35; on a 10-interval, 15-element mesh Gauss-Newton cycled
    #: for 1000 iterations near the optimum the exact Hessian reaches in 83 (issue 26)
    gauss_newton_max_iter: Int = Field(80, ge=1)
    #: IPOPT barrier parameter update
    mu_strategy: Literal["adaptive", "monotone"] = "adaptive"
    #: IPOPT's own output (0 = silent; SLIPOCP_IPOPT_LOG=DIR keeps logs)
    print_level: Int = Field(0, ge=0, le=12)
    #: barrier parameter to restart from when a stage is warm-started from a good guess on a new
    #: mesh (IPOPT restarts at 0.1 by default and wanders: 184 iterations; 1e-4 took 36, benchmarks/solve.py)
    refine_mu_init: Float = Field(1e-4, gt=0)
    #: IPOPT's automatic NLP scaling
    nlp_scaling_method: Literal["gradient-based", "none"] = "gradient-based"
    #: MUMPS' own row/column scaling (mumps_scaling 77, mumps_permuting_scaling 7: IPOPT's defaults).
    #: Off: the NLP is scaled beside its variables already, and with it MUMPS reported wrong inertia
    #: on the positive semidefinite Gauss-Newton KKT systems - real trial final stage 9 of 14
    #: iterations regularized, 1.22 s of factorizations; off 0 of 13, 0.45 s (issue 26)
    mumps_scaling: bool = False

    @field_validator("linear_solver")
    @classmethod
    def _available(cls, value):
        if not linear_solver_available(value):
            raise ValueError(f"IPOPT linear solver '{value}' is not available with this casadi (its library "
                             "is not installed); 'mumps' always is")
        return value


class Solver(StrictModel):
    """The NLP solver of the collocation stages and the decision vector's layout (issue 26)."""

    #: ``ipopt`` (with ``ipopt.linear_solver``, MUMPS: the reference) or ``fatrop`` (a Riccati-based
    #: interior-point method for optimal control, shipped in the casadi wheel; needs the stage-wise layout).
    #: Both take their tolerances and iteration limit from the ``ipopt`` section.
    name: Literal["ipopt", "fatrop"] = "ipopt"
    #: ``pointwise`` = q, v, a at every collocation point with the 140 moment nodes as global variables
    #: (slipocp.ocp.transcription); ``stagewise`` = the same NLP ordered interval by interval, Radau
    #: stage states explicit, moment nodes carried as states (slipocp.ocp.stagewise); ``auto`` =
    #: stagewise for fatrop, pointwise for ipopt
    formulation: Literal["auto", "pointwise", "stagewise"] = "auto"
    #: when FATROP does not solve a stage, IPOPT solves it again from the same start
    fallback: bool = True

    @model_validator(mode="after")
    def _layout(self):
        if self.name == "fatrop" and self.formulation == "pointwise":
            raise ValueError("fatrop needs formulation: stagewise (or auto)")
        return self

    @property
    def stagewise(self) -> bool:
        return self.formulation == "stagewise" or (self.formulation == "auto" and self.name == "fatrop")


@functools.lru_cache(maxsize=None)
def linear_solver_available(name: str) -> bool:
    """Whether IPOPT can use ``name``: solve a 1-variable NLP once per process (a few ms)."""

    x = ca.SX.sym("x")
    try:
        solver = ca.nlpsol("linear_solver_probe", "ipopt", {"x": x, "f": (x - 1) ** 2},
                           {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                            "ipopt.linear_solver": name})
        solver(x0=0)
    except RuntimeError:
        return False
    return bool(solver.stats()["success"])


#: the most slip trials one sweep may hold (0.01 steps over 0.05-1 is 96; a typo of mu_step = 1e-9
#: would otherwise ask for a billion trials)
MAX_SLIP_TRIALS = 2000


class SlipSweep(StrictModel):
    #: the sweep starts at this mu [paper: 1.0] ...
    mu_start: Float = Field(1.0, gt=0, le=2)
    #: ... and goes down in these decrements [paper: 0.01] ...
    mu_step: Float = Field(0.01, gt=0, le=1)
    #: ... to this mu (inclusive)
    mu_floor: Float = Field(0.05, gt=0, le=2)
    #: a trial deviates "substantially" when the leading knee's RMSE vs dry over the window exceeds
    #: this (paper Table 1: 2.8 / 3.1 deg above the critical mu, 7.4 / 7.3 deg below it)
    critical_knee_rmse_deg: Float = Field(5.0, gt=0)
    #: ... and counts toward the critical mu only if its leading heel slides more than this [m] beyond
    #: the dry replay, a lifted foot not counted (slipocp.analysis.heel_slid: the slip-onset rule, 1 cm);
    #: 0 = the knee criterion alone (a knee that deviates while the heel stays put is then "critical")
    critical_heel_slip_m: Float = Field(0.01, ge=0)
    #: divergence onset: first time |diff| exceeds this
    onset_threshold_deg: Float = Field(1.0, gt=0)
    #: CVODES tolerances of the slip trials: halving rtol from 1e-4 changes joint angles by ~0.001 deg
    #: (benchmarks/sweep.py checks it), so 1e-4 is converged for the figures and tables
    rtol: Float = Field(1e-4, gt=0)
    #: CVODES absolute tolerance of the slip trials
    atol: Float = Field(1e-6, gt=0)
    #: JIT-compile the trial ODE with the system C compiler (~3 s once, ~5x faster trials);
    #: 'auto' = when a compiler is on the PATH
    jit: Union[bool, Literal["auto"]] = "auto"

    @model_validator(mode="after")
    def _range(self):
        if self.mu_floor > self.mu_start:
            raise ValueError(f"mu_floor ({self.mu_floor}) is above mu_start ({self.mu_start})")
        n = (self.mu_start - self.mu_floor) / self.mu_step + 1
        if n > MAX_SLIP_TRIALS:
            raise ValueError(f"mu_start {self.mu_start:g} to mu_floor {self.mu_floor:g} in steps of {self.mu_step:g} "
                             f"is {n:.3g} trials; at most {MAX_SLIP_TRIALS} (use a larger mu_step)")
        return self

    def n_trials(self) -> int:
        """How many mu the range holds (mu_start, mu_start - step, ..., down to mu_floor inclusive)."""
        return int(math.floor((self.mu_start - self.mu_floor) / self.mu_step + 1e-9)) + 1


class Swarm(StrictModel):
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
    #: cognitive acceleration coefficient (Clerc & Kennedy 2002)
    c1: Float = Field(2.05, gt=0)
    #: social acceleration coefficient (Clerc & Kennedy 2002)
    c2: Float = Field(2.05, gt=0)
    max_velocity: Float = Field(0.2, gt=0)              # fraction of the search range
    #: particles start around the data-based inverse-dynamics moments (the collocation's guess)
    #: with this spread [N m]; particle 0 is the guess itself
    init_spread_Nm: Float = Field(20.0, ge=0)
    #: random seed of the swarm (runs are reproducible; recorded in config.yaml)
    seed: Int = Field(1, ge=0)
    #: swarm iterations between checkpoints (resume with `compare --resume`)
    checkpoint_every: Int = Field(25, ge=1)
    #: moment bounds of the search space [N m]
    bound_Nm: Float = Field(250.0, gt=0)
    #: integrator tolerance of the swarm's forward simulations (the comparison re-evaluates both
    #: methods with the slip study's tighter one)
    #: (1e-3 keeps joint angles within ~0.6 deg of a 1e-5 integration at half the cost of 1e-4)
    rtol: Float = Field(1e-3, gt=0)
    #: CVODES absolute tolerance of the swarm's single-shooting evaluations
    atol: Float = Field(1e-5, gt=0)
    #: iterations of the swarm whose best moments warm-start IPOPT in `compare`
    warm_start_iterations: Int = Field(50, ge=1)
    #: cheaper integration for the first ``coarse_iterations`` iterations (issue 15; off by default):
    #: their forward simulations use rtol = ``coarse_rtol`` (atol scaled alike), then every personal
    #: best and the global best are re-evaluated at ``rtol`` / ``atol`` and the run goes on at full
    #: accuracy - so every later comparison and the returned cost are full-accuracy values.  A global
    #: best that looks acceptable at the coarse tolerance ends the coarse phase early (it is re-judged).
    #: Measured on the real trial: 1e-2 takes ~half the CVODES steps of 1e-3 (413 vs 779 a trial); the
    #: same particles' costs differ by <= 1.7 % near the swarm's best (benchmarks/swarm.py), up to ~10 %
    #: for particles far from it.
    coarse_rtol: Optional[Float] = Field(None, gt=0)
    #: iterations of the optional coarse-tolerance first phase (0 = off)
    coarse_iterations: Int = Field(0, ge=0)

    @model_validator(mode="after")
    def _coarse(self):
        if (self.coarse_rtol is None) != (self.coarse_iterations == 0):
            raise ValueError("coarse_rtol and coarse_iterations go together: give both (a tolerance looser than "
                             f"rtol and a number of iterations) or neither; got coarse_rtol={self.coarse_rtol}, "
                             f"coarse_iterations={self.coarse_iterations}")
        if self.coarse_rtol is not None and self.coarse_rtol <= self.rtol:
            raise ValueError(f"coarse_rtol ({self.coarse_rtol:g}) must be looser than rtol ({self.rtol:g})")
        return self


class InitialStateFit(StrictModel):
    """Paper §2's preliminary optimisation: which coordinates of the data pose at t = 0 are adjusted
    so the contact forces match the measured GRF ({leading}/{trailing} stand for the legs).  The
    trailing MTP angle is needed because IK models with a welded MTP (like gait10dof18musc) cannot
    put the toes flat on the floor during heel-off.  The leading hip and knee speeds let the landing
    heel stop sliding at contact, as the measured shear (below mu N) says it does, although the
    smoothed IK still moves it forward (guess._fit_with_sticking)."""

    #: coordinates and speeds ('speed:<name>') of the t = 0 state fitted to the measured GRF [paper §2's
    #: preliminary fit]; {leading}/{trailing} allowed.  The leading hip and knee speeds (issue 12): the
    #: smoothed IK still moves the landing heel forward at 0.47 m/s at heel contact (real trial, left)
    #: while the plate's shear says it sticks; without them the fit saturates the heel's friction and the
    #: solve loads the foot ~10 ms late (worst normal RMSE 23.5 -> 12.0 N left, 24.0 -> 14.9 N right)
    fit: tuple[str, ...] = ("pelvis_ty", "pelvis_tilt", "pelvis_tx", "mtp_angle_{trailing}",
                            "speed:pelvis_tx", "speed:pelvis_ty", "speed:ankle_angle_{trailing}",
                            "speed:hip_flexion_{leading}", "speed:knee_angle_{leading}")
    #: weight of the fit's pull back toward the data's values
    regularization: Float = Field(0.1, ge=0)
    #: keep the leading rear-foot's x where IK puts it, within this scale [m] (a residual of the fit;
    #: None = free).  Without it the pelvis-tilt offset that matches the trailing foot's GRF swings the
    #: landing foot forward (real trial: +1.5 deg, +2.3 cm, the foot then loads 2.3 cm anterior all
    #: stance); with it, add pelvis_tx to ``fit`` so the body can move back as a whole
    leading_foot_x_scale_m: Optional[Float] = Field(0.002, gt=0)

    @field_validator("fit")
    @classmethod
    def _fit(cls, value):
        coords = COORDINATES
        for names in _per_leading_leg(value):
            unknown = [n for n in names if n.removeprefix("speed:") not in coords]
            if unknown:
                raise ValueError(f"unknown coordinate {_names(unknown)} (optionally 'speed:<name>', with "
                                 f"{{leading}}/{{trailing}} for the legs); coordinates: {' '.join(coords)}")
        return value


#: the longest recovery horizon [s after heel contact]: a step later the next step's contact begins
MAX_HORIZON_S = 1.0


class Recovery(StrictModel):
    """Active slip recovery (``slipocp recover``, :mod:`slipocp.recovery.case`): corrective moments added to
    the dry ones after a reaction latency, the least effort int sum dU^2 dt that meets a no-fall
    criterion.  Every criterion is relative to the dry replay (mu = 1, the same dry moments, exact
    contact) at the same instant, so a trial that does not slip meets it with dU = 0.  Thresholds
    [ours], motivated in slipocp/recovery/case.py's docstring from the slip literature."""

    #: corrected joints ({leading}/{trailing} stand for the legs); Cham & Redfern (2001b): the
    #: leading hip and knee carry the measured corrective moments
    joints: tuple[str, ...] = ("hip_flexion_{leading}", "knee_angle_{leading}")
    #: reaction latencies of the map [s] (each on the dry run's 10 ms moment-node grid)
    latencies_s: tuple[Annotated[Float, Field(gt=0)], ...] = (0.05, 0.10, 0.15, 0.20)
    #: mu values of the map: this many from the critical mu (sweep) down to mu_floor
    mu_points: Int = Field(6, ge=1, le=50)
    #: the map's lowest mu
    mu_floor: Float = Field(0.05, gt=0, le=2)
    #: end of the recovery horizon [s after heel contact]; beyond the dry window the dry moments are
    #: held at their last node's value
    horizon_s: Float = Field(0.30, gt=0, le=MAX_HORIZON_S)
    #: path limits over [latency, horizon]: extra forward heel travel vs dry, pelvis height loss vs dry
    slip_max_m: Float = Field(0.10, gt=0)
    #: path limit: pelvis height loss relative to the dry replay
    pelvis_drop_max_m: Float = Field(0.05, gt=0)
    #: terminal limits at the horizon: extra forward heel velocity (slip arrested; mean over the last 20 ms
    #: in the forward run, slipocp.recovery.case.ARREST_WINDOW_S), extrapolated CoM (Hof 2005)
    #: relative to the leading heel no further behind the dry step's than this
    slip_velocity_max_m_s: Float = Field(0.10, gt=0)
    #: terminal limit: extrapolated CoM - leading heel no further behind the dry step's than this (Hof 2005)
    xcom_margin_m: Float = Field(0.05, gt=0)
    #: the collocation (smoothed friction) aims at this fraction of each limit, so the exact-contact
    #: forward run that judges the cell has room
    collocation_margin: Float = Field(0.8, gt=0, le=1)
    #: admissible |dU| per joint [N m]
    bound_Nm: Float = Field(250.0, gt=0)
    #: collocation mesh step [s] (the dry default is 3.8 ms; at 10 ms the real trial stayed infeasible for 75+
    #: iterations where 5 ms was feasible by iteration 25)
    mesh_step_s: Float = Field(0.005, gt=0, le=0.05)
    #: IPOPT iterations per attempt: a converged cell of the 89-element real trial took 140-500 (issue 16;
    #: at the former 60 most cells ended 'undecided' at the limit), so 400 answers the typical cell
    max_iter: Int = Field(400, ge=1, le=100_000)
    #: a cell still at solver trouble is solved once more from its own last iterate with this many
    #: iterations (``slipocp recover``'s refine pass, as studies/recovery.yaml); None = no refine pass
    refine_max_iter: Optional[Int] = Field(800, ge=1, le=100_000)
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
        for names in _per_leading_leg(value):
            _known_names(names, ACTUATED_JOINTS, "corrected (actuated) joint")
        return value


class Problem(StrictModel):
    #: the problem's name (recorded with every run)
    name: str = "paper_tracking"
    #: free text, kept in the run's config.yaml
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
    solver: Solver = Solver()
    slip: SlipSweep = SlipSweep()
    swarm: Swarm = Swarm()
    recovery: Recovery = Recovery()
    #: beyond the paper (issue 27): ``muscles`` drives the legs by the ``muscles`` section's Hill muscles
    actuation: Actuation = "torques"
    muscles: Muscles = Muscles()
    source_file: Optional[Path] = Field(None, exclude=True)

    @model_validator(mode="after")
    def _duals_need_points(self):
        if self.homotopy.final_duals and self.solver.stagewise:
            raise ValueError("homotopy.final_duals moves point-wise multipliers: it needs solver.formulation: pointwise")
        return self


