"""`slipocp sweep`: passive slip trials on an existing `converged` dry run (:func:`slipocp.slip.sweep.run`).

The figure helper process starts first: its matplotlib import runs beside this process's loading of
the run on the other core instead of beside the trials (issue 15)."""
from __future__ import annotations

import sys

from slipocp.errors import InputError
from slipocp.reports.text import sweep_text
from slipocp.results.figure_worker import FigureWorker
from slipocp.results.muscles import is_muscle_run
from slipocp.slip.muscle_sweep import run_muscle_sweep
from slipocp.slip.sweep import check_mu, run


def mu_overrides(args) -> dict:
    """``--mu-start/--mu-step/--mu-floor`` as overrides of the problem file's ``slip`` section,
    each checked by :func:`slipocp.slip.sweep.check_mu`; ``--mu`` excludes them."""

    out = {}
    for key in ("mu_start", "mu_step", "mu_floor"):
        val = getattr(args, key)
        if val is not None:
            out[key] = check_mu(val, "--" + key.replace("_", "-"))
    if args.mu is not None and out:
        raise InputError("give either --mu or a range (--mu-start/--mu-step/--mu-floor), not both", field="--mu")
    return out


def main(args) -> int:
    if is_muscle_run(args.run):
        if args.mu is not None:
            raise InputError("a muscle-driven run is swept over the problem's mu range (--mu-start/--mu-step/--mu-floor)",
                             field="--mu")
        folder, summary = run_muscle_sweep(args.run, mu_overrides(args), quiet=args.quiet, force=args.force,
                                           log=lambda m: print(m, file=sys.stderr))
        print(sweep_text(summary))
        if summary.get("replay_comparison"):
            print((folder / "replay_comparison.md").read_text())
        print(f"-> {folder}")
        return 0 if not summary["failed_trials"] else 1
    figures = FigureWorker()
    try:
        folder, summary = run(args.run, mu_overrides(args), single_mu=args.mu, quiet=args.quiet,
                              log=lambda m: print(m, file=sys.stderr), force=args.force, figures=figures)
    finally:
        figures.close()
    print(sweep_text(summary))
    print(f"-> {folder}")
    return 0 if not summary["failed_trials"] else 1
