"""The dry-run pipeline: a subject file to a judged, written run folder (paper §2).

:func:`solve_dry` is the one place the steps are chained - :func:`slipocp.tracking.prepare.prepare`
(config, model, plant, trial window, initial state) -> :func:`slipocp.tracking.track.track` (the
homotopy stages of IPOPT solves, the forward-simulation verdict, the swarm rescue, the weight rule)
-> :func:`slipocp.tracking.evaluate.evaluate_dry` and :func:`~slipocp.tracking.evaluate.dry_summary`
-> :mod:`slipocp.results.dry` writes the files -> summary.json -> :meth:`RunFolder.finish` gives
the folder its final name.  ``slipocp solve``, ``slipocp paper``, the study's dry tasks, the
reproduction and the test fixtures all call it, so none of them re-writes a step.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Optional

from slipocp.config import resolved_config
from slipocp.ocp.solution import DrySolution
from slipocp.results import RunFolder
from slipocp.results.dry import save_solution, write_dry_results
from slipocp.tracking.evaluate import dry_summary, evaluate_dry
from slipocp.tracking.prepare import Prepared, model_reduction, prepare
from slipocp.tracking.track import Tracked, track


@dataclass
class DryRun:
    """What a dry run produced: the prepared problem, the tracked solution (with its verdict), its
    evaluation, the final run folder and the summary.json record written into it."""

    prep: Prepared
    tracked: Tracked
    evaluation: dict
    folder: Path
    summary: dict

    @property
    def sol(self) -> DrySolution:
        return self.tracked.sol

    @property
    def status(self) -> str:
        return self.summary["status"]


def solve_dry(subject_file, overrides=None, *, results_root=None, run_id: Optional[str] = None, kind: str = "dry",
              prep: Optional[Prepared] = None, progress: bool = False, verbose: bool = False,
              log: Optional[Callable[[str], None]] = None) -> DryRun:
    """Dry tracking by collocation + IPOPT, evaluated and written to a new run folder under
    ``results_root`` (default ``./results``).  The folder gets its final name (``<id>`` when
    ``converged``, ``<id>-<status>`` otherwise) only after summary.json is written; any exception
    or interrupt leaves ``<id>.partial``."""
    log = log or (lambda m: None)
    prep = prep or prepare(subject_file, overrides, log)
    run = RunFolder(prep.subject.name, kind, results_root, run_id, leading_leg=prep.subject.leading_leg)
    with run:
        run.write_config(resolved_config(prep.subject, prep.problem))
        tracked = track(prep, progress=progress, verbose=verbose, log=log)
        if tracked.problem is not prep.problem:   # closing a gap or tuning weights solved another problem
            prep = replace(prep, problem=tracked.problem)
        ev = evaluate_dry(prep, tracked.sol, tracked.check)
        summary = dry_summary(prep, tracked.sol, ev, run.run_id, tracked)
        summary["model_reduction"] = model_reduction(prep)  # what an .osim model's planar reduction dropped
        write_dry_results(run, prep, tracked.sol, ev)
        save_solution(run, tracked.sol)
        run.write_json("summary.json", summary)
        run.finish(summary["status"])  # only now a final name (<id> or <id>-<status>); any exception: .partial
    return DryRun(prep, tracked, ev, run.final, summary)
