"""`slipocp recover`: the least corrective moment after a reaction latency that arrests a slip
(beyond the paper; slipocp.recovery.case / recovery_map), one cell or the mu x latency map."""
from __future__ import annotations

import sys

from slipocp.config import Problem, apply_overrides, validate
from slipocp.recovery.map import default_mus, refine, run_map
from slipocp.reports.recovery import recovery_table
from slipocp.results.load import load_run
from slipocp.slip.sweep import check_mu


def main(args) -> int:

    _, problem, _, _ = load_run(args.run)
    overrides = list(args.overrides) + ([f"recovery.horizon_s={args.horizon}"] if args.horizon is not None else [])
    if overrides:
        source = args.run / "config.yaml"
        problem = validate(Problem, apply_overrides(problem.model_dump(exclude={"source_file"}), overrides, source),
                           source, "problem")
    mus = [check_mu(m) for m in args.mu] if args.mu else default_mus(args.run, problem)
    latencies = args.latency or list(problem.recovery.latencies_s)
    if args.refine_iterations:
        refine(args.run, mus, latencies, problem, args.refine_iterations, force=args.force, quiet=args.quiet)
    folder, summary = run_map(args.run, mus, latencies, problem, force=args.force, quiet=args.quiet,
                              log=lambda m: print(m, file=sys.stderr), resume=not args.no_resume)
    print(recovery_table(summary))
    print(f"-> {folder}")
    return 0 if summary["status"] == "complete" else 1
