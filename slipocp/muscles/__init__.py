"""Muscle-driven actuation (issue 27): paths and moment arms from the ``.osim`` (geometry), De Groote et
al. (2016) Hill-type dynamics (curves, dynamics), the muscle-driven plant and its excitation replays."""
from slipocp.muscles.dynamics import MuscleSet
from slipocp.muscles.geometry import MuscleGeometry, for_model
from slipocp.muscles.plant import MusclePlant
from slipocp.muscles.simulate import MuscleSimulator, MuscleTrajectory

__all__ = ["MuscleGeometry", "MusclePlant", "MuscleSet", "MuscleSimulator", "MuscleTrajectory", "for_model"]
