"""`slipocp solve`: dry tracking by collocation + IPOPT (paper eq. 3), evaluated, written to a new run folder.

From the CLI to the results folder: :func:`slipocp.tracking.prepare.prepare` (config, model, plant, trial
window, initial state) -> :func:`slipocp.tracking.track.track` (homotopy stages of IPOPT solves, the
forward-simulation verdict, the swarm rescue, the weight rule) -> :func:`slipocp.tracking.evaluate.evaluate_dry`
and :func:`~slipocp.tracking.evaluate.dry_summary` -> :mod:`slipocp.results.dry` writes the files ->
summary.json -> :meth:`RunFolder.finish` gives the folder its final name.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

from slipocp.config import resolved_config
from slipocp.errors import InputError
from slipocp.tracking.evaluate import dry_summary, evaluate_dry
from slipocp.tracking.prepare import Prepared, prepare
from slipocp.reports.text import error_table, status_line, stderr_log
from slipocp.results import RunFolder
from slipocp.results.dry import save_solution, write_dry_results
from slipocp.tracking.track import track


def solve(subject_file, overrides=None, quiet=False, verbose=False, results_root=None,
          run_id: Optional[str] = None, prep: Optional[Prepared] = None) -> tuple[Path, dict]:
    """The `solve` job: dry tracking by collocation + IPOPT, evaluated and written to a new run folder."""
    log = stderr_log(quiet)
    prep = prep or prepare(subject_file, overrides, log)
    run = RunFolder(prep.subject.name, "dry", results_root, run_id)
    with run:
        run.write_config(resolved_config(prep.subject, prep.problem))
        tracked = track(prep, progress=not quiet, verbose=verbose, log=log)
        sol = tracked.sol
        ev = evaluate_dry(prep, sol, tracked.check)
        summary = dry_summary(prep, sol, ev, run.run_id, tracked)
        write_dry_results(run, prep, sol, ev)
        save_solution(run, sol)
        run.write_json("summary.json", summary)
        run.finish(summary["status"])  # only now a final name (<id> or <id>-<status>); any exception: .partial
    return run.final, summary


def tuning_overrides(rounds: Optional[int]) -> list:
    """``--tune-weights K`` as a problem-file override."""
    if rounds is None:
        return []
    if rounds < 1:
        raise InputError(f"must be >= 1, got {rounds}", field="--tune-weights")
    return [f"weight_tuning.rounds={rounds}"]


def main(args) -> int:
    folder, summary = solve(args.subject, args.overrides + tuning_overrides(args.tune_weights), quiet=args.quiet,
                            verbose=args.verbose, results_root=args.results)
    if not args.quiet:
        print(error_table(summary))
    print(status_line(summary, folder))
    return 0 if summary["status"] == "converged" else 1
