"""The pipelines: whole runs assembled from the rooms below, each one function.

* :func:`solve_dry` (:mod:`.dry`) - a subject file to a judged, written dry run folder;
* :func:`slipocp.slip.sweep.run` - the passive slip sweep on a dry run folder (it lives with the
  slip trials it runs);
* :func:`compare` (:mod:`.compare`) - IPOPT vs the paper's swarm on one problem, one yardstick.

The jobs (:mod:`slipocp.jobs`) parse arguments, call one of these and print.
"""
from slipocp.pipelines.compare import run as compare
from slipocp.pipelines.dry import DryRun, solve_dry

__all__ = ["DryRun", "compare", "solve_dry"]
