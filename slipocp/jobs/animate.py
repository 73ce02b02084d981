"""`slipocp animate`: a run's dry motion and slip trials as a stick-figure animation (slipocp.animate)."""
from __future__ import annotations

from ..animate import animate
from ..report import animate_text


def main(args) -> int:
    info = animate(args.run, args.mu, args.out, frames=args.frames, fps=args.fps, time_s=args.time, dpi=args.dpi,
                   progress=not args.quiet)
    print(animate_text(info))
    return 0
