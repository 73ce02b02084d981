"""`slipocp sweep`: passive slip trials on an existing `converged` dry run (:func:`slipocp.sweep.run`)."""
from __future__ import annotations

import sys

from ..errors import InputError
from ..report import sweep_text
from ..sweep import check_mu, run


def mu_overrides(args) -> dict:
    """``--mu-start/--mu-step/--mu-floor`` as overrides of the problem file's ``slip`` section,
    each checked by :func:`slipocp.sweep.check_mu`; ``--mu`` excludes them."""
    out = {}
    for key in ("mu_start", "mu_step", "mu_floor"):
        val = getattr(args, key)
        if val is not None:
            out[key] = check_mu(val, "--" + key.replace("_", "-"))
    if args.mu is not None and out:
        raise InputError("give either --mu or a range (--mu-start/--mu-step/--mu-floor), not both", field="--mu")
    return out


def main(args) -> int:
    folder, summary = run(args.run, mu_overrides(args), single_mu=args.mu, quiet=args.quiet,
                          log=lambda m: print(m, file=sys.stderr), force=args.force)
    print(sweep_text(summary))
    print(f"-> {folder}")
    return 0 if not summary["failed_trials"] else 1
