"""`slipocp recover`: the least corrective moment after a reaction latency that arrests a slip
(beyond the paper; slipocp.recovery.case / recovery_map), one cell or the mu x latency map."""
from __future__ import annotations

import math
import sys

from slipocp.config import Problem, validate_overridden
from slipocp.config.problem import MAX_HORIZON_S
from slipocp.errors import InputError
from slipocp.recovery.map import default_mus, run_map
from slipocp.reports.recovery import recovery_table
from slipocp.results.load import load_run
from slipocp.slip.sweep import check_mu


def _seconds(value: float, flag: str, upper: float = math.inf) -> float:
    """A time given on the command line: a finite number of seconds > 0 (NaN and inf once gave tracebacks)."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 < value <= upper):
        limit = f" and <= {upper:g}" if math.isfinite(upper) else ""
        raise InputError(f"must be a finite number of seconds > 0{limit}, got {value!r}", field=flag)
    return float(value)


def main(args) -> int:

    _, problem, _, _ = load_run(args.run)
    horizon = None if args.horizon is None else _seconds(args.horizon, "--horizon", MAX_HORIZON_S)
    latencies = None if args.latency is None else [_seconds(x, "--latency") for x in args.latency]
    if args.refine_iterations is not None and args.refine_iterations < 0:
        raise InputError(f"must be a whole number >= 0 (0: no refine pass), got {args.refine_iterations}",
                         field="--refine-iterations")
    overrides = list(args.overrides) + ([f"recovery.horizon_s={horizon!r}"] if horizon is not None else [])
    if overrides:
        problem = validate_overridden(Problem, problem.model_dump(exclude={"source_file"}), overrides,
                                      args.run / "config.yaml", "problem")
    mus = [check_mu(m) for m in args.mu] if args.mu else default_mus(args.run, problem)
    latencies = latencies or list(problem.recovery.latencies_s)
    refine = -1 if args.refine_iterations is None else (args.refine_iterations or None)
    folder, summary = run_map(args.run, mus, latencies, problem, force=args.force, quiet=args.quiet,
                              log=lambda m: print(m, file=sys.stderr), resume=not args.no_resume,
                              refine_max_iter=refine)
    print(recovery_table(summary))
    print(f"-> {folder}")
    return 0 if summary["status"] == "complete" else 1
