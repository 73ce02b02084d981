"""The walk of a subject file from `slipocp solve` to the results folder, counted (issue 24).

    python benchmarks/walk.py [--subject subjects/subject2.yaml] [--set mesh.intervals=20 ...]

Run it from a checkout (it imports that checkout's slipocp, old layout or new).  How it counts:

* **rooms**: each package of slipocp is one room, each top-level module another (the review's rooms;
  ``--modules``: every module its own room, to compare layouts module for module);
* **floors**: from the checkout's own module-level import graph with every room one node - a room
  stands one floor above the highest room it imports (longest path; the graph is acyclic at module
  level in both layouts);
* the solve is run once under ``sys.setprofile``; every Python call whose caller and callee lie in
  different rooms is a **move**.  Moves are counted once per (caller function, callee function) pair,
  in the order they first happen: a loop over points or stages does not inflate the count;
* a **climb** is a move to a room on a higher floor than the caller's (only callbacks, lazy imports or
  a layering fault do that); a **return** is a move into a room the walk had entered before from
  another room (back and forth between rooms).

Printed: rooms entered, moves, climbs, returns, and the rooms in the order first entered.
"""
from __future__ import annotations

import argparse
import ast
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path.cwd()
sys.path.insert(0, str(ROOT))
PKG = ROOT / "slipocp"


MODULES = "--modules" in sys.argv   # rooms = modules instead of packages


def room_of_path(path: str) -> str | None:
    try:
        rel = Path(path).resolve().relative_to(PKG.resolve())
    except ValueError:
        return None
    if not rel.parts:
        return None
    return ".".join(rel.with_suffix("").parts) if MODULES else rel.parts[0].removesuffix(".py")


def floors() -> dict[str, int]:
    """Room -> floor from the module-level import graph (imports inside functions left out)."""
    edges: dict[str, set] = {}
    for p in PKG.rglob("*.py"):
        room = room_of_path(str(p))
        mod = ".".join(p.relative_to(PKG.parent).with_suffix("").parts)
        edges.setdefault(room, set())
        for node in ast.parse(p.read_text()).body:
            targets = []
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = mod.split(".")[: -node.level] + ([node.module] if node.module else [])
                    base = ".".join(parts)
                else:
                    base = node.module or ""
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            for t in targets:
                parts = t.split(".")
                if parts[0] != "slipocp" or len(parts) < 2:
                    continue
                if MODULES:
                    while parts and not (PKG.parent.joinpath(*parts).with_suffix(".py").exists()
                                         or PKG.parent.joinpath(*parts, "__init__.py").exists()):
                        parts = parts[:-1]
                    name = ".".join(PKG.parent.joinpath(*parts).relative_to(PKG).parts) if len(parts) > 1 else None
                    if name and PKG.parent.joinpath(*parts, "__init__.py").exists():
                        name = name + ".__init__"
                    if name and name != room:
                        edges[room].add(name)
                elif parts[1] != room and ((PKG / parts[1]).is_dir() or (PKG / f"{parts[1]}.py").exists()):
                    edges[room].add(parts[1])
    memo: dict[str, int] = {}

    def floor(r, seen=()):
        if r in memo:
            return memo[r]
        if r in seen:
            return 0
        memo[r] = 1 + max((floor(t, seen + (r,)) for t in edges.get(r, ()) if t in edges), default=-1)
        return memo[r]

    return {r: floor(r) for r in edges}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--subject", default="subjects/subject2.yaml")
    ap.add_argument("--set", action="append", default=["mesh.intervals=20", "homotopy.coarse_intervals=10"])
    ap.add_argument("--modules", action="store_true", help="rooms = modules (default: packages + top-level modules)")
    args = ap.parse_args()
    os.environ.setdefault("SLIPOCP_NO_COMPILE", "nlp")
    fl = floors()
    seen_pairs, moves, order, entered_from = set(), [], [], {}
    climbs = returns = 0
    climbed: list = []

    def prof(frame, event, arg):
        nonlocal climbs, returns
        if event != "call":
            return
        callee = room_of_path(frame.f_code.co_filename)
        caller_frame = frame.f_back
        if callee is None or caller_frame is None:
            return
        caller = room_of_path(caller_frame.f_code.co_filename)
        if caller is None or caller == callee:
            return
        key = (caller_frame.f_code, frame.f_code)
        if key in seen_pairs:
            return
        seen_pairs.add(key)
        moves.append((caller, callee))
        if fl.get(callee, 0) > fl.get(caller, 0):
            climbs += 1
            climbed.append(f"{caller}:{caller_frame.f_code.co_name} -> {callee}:{frame.f_code.co_name}")
        if callee in entered_from and caller not in entered_from[callee]:
            returns += 1
        entered_from.setdefault(callee, set()).add(caller)
        if callee not in order:
            order.append(callee)

    with tempfile.TemporaryDirectory() as tmp:
        try:   # new layout: the library pipeline; old: the solve job
            from slipocp.pipelines import solve_dry as entry

            def run():
                return entry(args.subject, args.set, results_root=tmp)
        except ImportError:
            from slipocp.jobs.solve import solve as entry

            def run():
                return entry(args.subject, args.set, quiet=True, results_root=tmp)
        sys.setprofile(prof)
        try:
            run()
        finally:
            sys.setprofile(None)
    print(f"checkout {ROOT}: {len(fl)} rooms on {max(fl.values()) + 1} floors")
    print(f"walk of {args.subject} {' '.join('--set ' + s for s in args.set)}:")
    print(f"  rooms entered {len(order)}, moves {len(moves)}, climbs {climbs}, returns {returns}")
    for c in climbed:
        print(f"  climb: {c}")
    print("  rooms in order: " + " -> ".join(f"{r}({fl.get(r, '?')})" for r in order))


if __name__ == "__main__":
    main()
