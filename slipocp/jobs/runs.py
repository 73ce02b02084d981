"""`slipocp runs`: list the run folders (final, running, stale `.partial`); remove stale ones only when asked."""
from __future__ import annotations

import json
from pathlib import Path

from slipocp.reports.text import runs_text
from slipocp.results import list_runs, remove_partial, results_root


def main(args) -> int:
    rows = list_runs(args.results)
    removed = []
    if args.clean_stale:
        root = results_root(args.results)
        for r in rows:
            if r["state"] == "stale":
                remove_partial(Path(r["path"]), root)
                if not Path(r["path"]).exists():
                    removed.append(r["path"])
    print(json.dumps({"runs": rows, "removed": removed}, indent=2) if args.json else runs_text(rows, removed))
    return 0
