"""`slipocp compare`: IPOPT collocation vs the paper's PSO + Nelder-Mead on one problem
(:func:`slipocp.pipelines.compare.run`)."""
from __future__ import annotations

from slipocp.errors import InputError
from slipocp.pipelines.compare import run


def main(args) -> int:
    if args.swarm_iterations is not None and args.swarm_iterations < 1:
        raise InputError(f"must be >= 1, got {args.swarm_iterations}", field="--swarm-iterations")
    folder, summary = run(args.subject, args.overrides, args.swarm_iterations, args.results, args.quiet, args.resume,
                          force=args.force)
    print((folder / "compare.md").read_text())
    print(f"-> {folder}")
    return 0 if summary["status"] == "complete" else 1
