"""`slipocp study`: a study file (subjects x windows x variants x seeds) expanded into dry solves and
their sweeps, run on Dask distributed (slipocp.study.run); resumable, one run folder per task."""
from __future__ import annotations

import sys

from slipocp.errors import InputError
from slipocp.reports.text import study_text
from slipocp.study.run import run

#: task statuses that count as a good end (exit 0); a recovery cell "undecided" (solver trouble) is not
GOOD_TASK_STATUS = {"converged", "complete", "recovered", "fall"}   # a fall (infeasible) is a verdict


def main(args) -> int:

    if args.scheduler is not None and args.workers is not None:
        raise InputError("--workers sizes the LocalCluster; an existing cluster (--scheduler) has its own workers",
                         field="--workers")
    res = run(args.study, args.scheduler, args.workers, args.retry_failed, args.out, progress=not args.quiet,
              log=lambda m: print(m, file=sys.stderr))
    print(study_text(res))
    return 0 if set(res["info"]["statuses"]) <= GOOD_TASK_STATUS else 1
