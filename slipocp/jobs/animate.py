"""`slipocp animate`: a run's dry motion and slip trials as a stick-figure animation (slipocp.reports.animate)."""
from __future__ import annotations

from slipocp.reports.animate import animate
from slipocp.reports.text import animate_text
from slipocp.results import open_run


def main(args) -> int:
    info = animate(open_run(args.run), args.mu, args.out, frames=args.frames, fps=args.fps, time_s=args.time, dpi=args.dpi,
                   progress=not args.quiet, force=args.force)
    print(animate_text(info))
    return 0
