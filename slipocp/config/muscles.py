"""The problem file's ``actuation`` choice and ``muscles`` section (issue 27): muscle-driven dry tracking
and slips (:mod:`slipocp.muscles`).  Every default is a published value or says why it is ours."""
from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from slipocp.config.base import Float, StrictModel, _names
from slipocp.conventions import ACTUATED_JOINTS


class Muscles(StrictModel):
    """The Hill-type muscles of the subject's ``.osim`` (De Groote et al. 2016 curves, Moco's constants;
    :mod:`slipocp.muscles.curves`) driving the legs; joints without muscles keep a joint moment."""

    #: tendon model: ``rigid`` (fibre kinematics from the path, no fibre state) or ``compliant``
    #: (De Groote 2016's normalised tendon force as a state; implicit in the solve, explicit in replays)
    tendon: Literal["rigid", "compliant"] = "rigid"
    #: the force-velocity curve on (De Groote 2016) or off (f_V = 1: force-length only)
    force_velocity: bool = True
    #: activation / deactivation time constants [s] (De Groote et al. 2016: 15 / 60 ms)
    activation_time_constant_s: Float = Field(0.015, gt=0, le=1)
    #: deactivation time constant [s] (De Groote et al. 2016: 60 ms)
    deactivation_time_constant_s: Float = Field(0.060, gt=0, le=1)
    #: tanh smoothing b of the activation dynamics (OpenSim 4.6 docs recommend 10; De Groote used 0.1)
    activation_smoothing: Float = Field(10.0, gt=0, le=1000)
    #: fibre strain at one normalised passive force (De Groote 2016 / Moco: 0.6)
    passive_fiber_strain: Float = Field(0.6, gt=0, le=5)
    #: tendon strain at one normalised force (Moco / Millard 2013: 0.049)
    tendon_strain: Float = Field(0.049, gt=0, le=0.5)
    #: linear fibre damping (Moco's ``fiber_damping``, normalised; default 0 as in Moco)
    fiber_damping: Float = Field(0.0, ge=0, le=1)
    #: width of the conditional path points' blend [deg] (slipocp.muscles.geometry explains the choice)
    conditional_width_deg: Float = Field(10.0, gt=0, le=90)
    #: the knee's tibia translation in the muscle paths: ``moving`` as OpenSim, ``frozen`` at 0 deg as the skeleton
    knee_translation: Literal["moving", "frozen"] = "moving"
    #: the passive joint moments beside the muscles' passive fibre forces: ``non_muscle`` drops Anderson's
    #: hip/knee/ankle double exponentials (they are whole-joint measurements that include the muscles,
    #: now modelled by the fibres) and keeps the rest; ``full`` keeps them (double counting, for comparison)
    joint_passive: Literal["non_muscle", "full"] = "non_muscle"
    #: excitation (and activation) bounds (Moco / De Groote: a small positive floor keeps f_V invertible)
    min_excitation: Float = Field(0.01, ge=0, lt=1)
    #: upper excitation (and activation) bound (1 = maximal)
    max_excitation: Float = Field(1.0, gt=0, le=1)
    #: effort (1/T) int sum_m a_m^2 dt x this (Anderson & Pandy 2001, J. Biomech. 34:153: summed squared
    #: activations, the criterion under which static and dynamic optimisation of gait agree); 0.1 [ours] keeps
    #: eq. 3's goals in charge (each channel at its RMSE target costs 1): at 1.0 the real trial's trailing shear
    #: RMSE rose to 4.0 N, 1.23 x the torque-driven run's 3.3 N; at 0.1 every group tracks as well or better
    effort_weight: Float = Field(0.1, ge=0)
    #: reserve moments at the muscle-driven joints: (1/T) int sum (r / scale)^2 dt x weight; |r| <= bound
    reserve_weight: Float = Field(1.0, ge=0)
    #: the reserve cost's scale [N m]: a reserve of this size costs ``reserve_weight``
    reserve_scale_Nm: Float = Field(1.0, gt=0)
    #: admissible |reserve moment| per joint [N m]
    reserve_bound_Nm: Float = Field(100.0, gt=0)
    #: excitation-rate regulariser (1/T) int sum (de/dt / scale)^2 dt x weight (ours, like moment_rate)
    excitation_rate_weight: Float = Field(0.01, ge=0)
    #: the excitation-rate regulariser's scale [1/s]
    excitation_rate_scale_per_s: Float = Field(10.0, gt=0)
    #: actuated joints no muscle crosses keep a joint moment (gait10dof18musc: the lumbar); checked against the paths
    torque_joints: tuple[str, ...] = ("lumbar_extension",)

    @field_validator("torque_joints")
    @classmethod
    def _torque_joints(cls, value):
        unknown = [j for j in value if j not in ACTUATED_JOINTS]
        if unknown:
            raise ValueError(f"unknown actuated joint {_names(unknown)}; joints: {' '.join(ACTUATED_JOINTS)}")
        return value

    @model_validator(mode="after")
    def _bounds(self):
        if self.min_excitation >= self.max_excitation:
            raise ValueError(f"min_excitation ({self.min_excitation}) must be below max_excitation ({self.max_excitation})")
        if self.tendon == "compliant" and not self.force_velocity:
            raise ValueError("a compliant tendon needs the force-velocity curve (its replay inverts f_V)")
        return self


#: how the legs are actuated: the paper's joint moments, or muscles (``muscles`` section)
Actuation = Annotated[Literal["torques", "muscles"], Field(description="joint moments or muscles")]
