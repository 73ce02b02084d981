"""`slipocp muscles`: the muscle-driven dry run of a torque-driven run (issue 27,
:func:`slipocp.pipelines.muscles.solve_muscle_dry`), optionally its excitation-replay slip sweep."""
from __future__ import annotations

from slipocp.pipelines.muscles import solve_muscle_dry
from slipocp.reports.muscles import muscle_text
from slipocp.reports.text import stderr_log


def main(args) -> int:
    run = solve_muscle_dry(args.run, args.overrides, name=args.name, force=args.force, sweep=args.sweep,
                           progress=not args.quiet, log=stderr_log(args.quiet))
    print(muscle_text(run.summary, run.sweep))
    print(f"{run.status}: -> {run.folder}" + (f" (sweep: {run.sweep_folder})" if run.sweep_folder else ""))
    return 0 if run.status == "converged" else 1
