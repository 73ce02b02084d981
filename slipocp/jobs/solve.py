"""`slipocp solve`: dry tracking by collocation + IPOPT (paper eq. 3), evaluated, written to a new run
folder - :func:`slipocp.pipelines.solve_dry`, its table and status line printed."""
from __future__ import annotations

from typing import Optional

from slipocp.errors import InputError
from slipocp.pipelines import solve_dry
from slipocp.reports.text import error_table, status_line, stderr_log


def tuning_overrides(rounds: Optional[int]) -> list:
    """``--tune-weights K`` as a problem-file override."""
    if rounds is None:
        return []
    if rounds < 1:
        raise InputError(f"must be >= 1, got {rounds}", field="--tune-weights")
    return [f"weight_tuning.rounds={rounds}"]


def main(args) -> int:
    run = solve_dry(args.subject, args.overrides + tuning_overrides(args.tune_weights), results_root=args.results,
                    progress=not args.quiet, verbose=args.verbose, log=stderr_log(args.quiet))
    if not args.quiet:
        print(error_table(run.summary))
    print(status_line(run.summary, run.folder))
    return 0 if run.status == "converged" else 1
