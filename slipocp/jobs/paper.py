"""`slipocp paper`: the paper's result set for one subject - the dry solve, then the mu sweep on it."""
from __future__ import annotations

import sys

from slipocp.reports.text import error_table, status_line, sweep_text
from slipocp.slip.sweep import run as sweep
from slipocp.jobs.solve import solve


def main(args) -> int:
    folder, summary = solve(args.subject, args.overrides, quiet=args.quiet, results_root=args.results)
    if not args.quiet:
        print(error_table(summary))
    if summary["status"] != "converged":
        print(status_line(summary, folder) + "; no slip sweep on it")
        return 1
    _, swept = sweep(folder, quiet=args.quiet, log=lambda m: print(m, file=sys.stderr))
    print(sweep_text(swept))
    print(f"-> {folder}")
    return 0
