"""`slipocp paper`: the paper's result set for one subject - the dry solve, then the mu sweep on it."""
from __future__ import annotations

import sys

from slipocp.pipelines import solve_dry
from slipocp.reports.text import error_table, status_line, stderr_log, sweep_text
from slipocp.slip.sweep import run as sweep


def main(args) -> int:
    run = solve_dry(args.subject, args.overrides, results_root=args.results, progress=not args.quiet,
                    log=stderr_log(args.quiet))
    if not args.quiet:
        print(error_table(run.summary))
    if run.status != "converged":
        print(status_line(run.summary, run.folder) + "; no slip sweep on it")
        return 1
    _, swept = sweep(run.folder, quiet=args.quiet, log=lambda m: print(m, file=sys.stderr))
    print(sweep_text(swept))
    print(f"-> {run.folder}")
    return 0
