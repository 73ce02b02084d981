"""Load and validate subject and problem YAML files into frozen, typed objects.

Why pydantic: it gives typed, frozen models with unknown keys rejected (``extra="forbid"``) and
precise locations for every error, which we turn into the one-line messages the CLI prints.
Units live in the field names (``mass_kg``, ``length_m``) so a YAML file reads unambiguously.

Relative paths inside a YAML file are resolved against that file's folder, and data files are
checked to exist at load time, so a typo fails before a long solve, not after.
"""
from __future__ import annotations

from slipocp.conventions import ACTUATED_JOINTS, COORDINATES, GRF_CHANNELS, TRACKED_ROTATIONS  # noqa: F401 (re-exported)
from slipocp.config.base import CutoffHz, Float, Int, SafeName, Side, _REPR, _SAFE_NAME, _Strict, _names, _not_bool, _safe_name, _short  # noqa: F401
from slipocp.config.loading import MAX_YAML_BYTES, MAX_YAML_NODES, _BoundedLoader, _TYPE_TAGS, _YamlTooBig, _clean_loc, _expanded_size, _resolve, _validated, _validation_error, _with_paths, apply_overrides, finite, load_problem, load_run_config, load_subject, parse_yaml, read_yaml, resolved_config, split_overrides, validate  # noqa: F401
from slipocp.config.problem import Acceptance, Controls, Homotopy, InitialStateFit, IpoptOptions, Mesh, Problem, Recovery, SlipSweep, Smoothing, Swarm, TrackingWeights, WeightTuning, _known_keys, _known_names, _model_rotations, linear_solver_available  # noqa: F401
from slipocp.config.subject import ContactParams, GrfColumns, HeelContactPick, ModelSource, Passive, Shoe, Subject, Trial, _Offset, _range  # noqa: F401
