"""Load and validate subject and problem YAML files into frozen, typed objects.

Why pydantic: it gives typed, frozen models with unknown keys rejected (``extra="forbid"``) and
precise locations for every error, which we turn into the one-line messages the CLI prints.
Units live in the field names (``mass_kg``, ``length_m``) so a YAML file reads unambiguously.

Relative paths inside a YAML file are resolved against that file's folder, and data files are
checked to exist at load time, so a typo fails before a long solve, not after.
"""

from __future__ import annotations

from slipocp.config.base import CutoffHz, Float, Int, SafeName, Side, StrictModel
from slipocp.config.loading import (
    MAX_YAML_BYTES,
    MAX_YAML_NODES,
    apply_overrides,
    finite,
    load_problem,
    load_run_config,
    load_subject,
    parse_yaml,
    read_yaml,
    resolved_config,
    split_overrides,
    validate,
    validate_overridden,
)
from slipocp.config.muscles import Muscles
from slipocp.config.problem import (
    Acceptance,
    Controls,
    Homotopy,
    InitialStateFit,
    IpoptOptions,
    Mesh,
    Problem,
    Recovery,
    SlipSweep,
    Smoothing,
    Solver,
    Swarm,
    TrackingWeights,
    WeightTuning,
    linear_solver_available,
)
from slipocp.config.subject import (
    ContactParams,
    CoordinateColumn,
    GrfColumns,
    HeelContactPick,
    ModelSource,
    Passive,
    Shoe,
    Subject,
    Trial,
)
from slipocp.conventions import ACTUATED_JOINTS, COORDINATES, GRF_CHANNELS, TRACKED_ROTATIONS

__all__ = [
    "ACTUATED_JOINTS",
    "Acceptance",
    "COORDINATES",
    "ContactParams",
    "Controls",
    "CoordinateColumn",
    "CutoffHz",
    "Float",
    "GRF_CHANNELS",
    "GrfColumns",
    "HeelContactPick",
    "Homotopy",
    "InitialStateFit",
    "Int",
    "IpoptOptions",
    "MAX_YAML_BYTES",
    "MAX_YAML_NODES",
    "Mesh",
    "Muscles",
    "ModelSource",
    "Passive",
    "Problem",
    "Recovery",
    "SafeName",
    "Shoe",
    "Side",
    "SlipSweep",
    "Smoothing",
    "Solver",
    "StrictModel",
    "Subject",
    "Swarm",
    "TRACKED_ROTATIONS",
    "TrackingWeights",
    "Trial",
    "WeightTuning",
    "apply_overrides",
    "finite",
    "linear_solver_available",
    "load_problem",
    "load_run_config",
    "load_subject",
    "parse_yaml",
    "read_yaml",
    "resolved_config",
    "split_overrides",
    "validate",
    "validate_overridden",
]
