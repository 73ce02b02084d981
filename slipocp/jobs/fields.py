"""`slipocp fields`: the subject and problem files' keys, generated from the config models
(:mod:`slipocp.config.fields`)."""
from __future__ import annotations

from slipocp.config import Problem, Subject
from slipocp.config.fields import markdown, reference, text

FILES = {"subject": ("subject file (subjects/*.yaml)", Subject), "problem": ("problem file (problems/*.yaml)", Problem)}


def main(args) -> int:
    render = markdown if args.markdown else text
    names = ("subject", "problem") if args.which == "all" else (args.which,)
    print("\n".join(render(FILES[n][0], reference(FILES[n][1])) for n in names))
    return 0
