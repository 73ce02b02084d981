"""Recovery maps read from a study folder (issue 16's map produced through issue 17's study path).

A study with a ``recover:`` section has one ``recover`` task per dry run x mu x latency
(:mod:`slipocp.study.tasks`); each writes ``<dry run>/<id>[-status]/result.json`` (the cell of
:func:`slipocp.recovery.case.recovery_cell`, without its trajectory) and its motion files.  Here those
cells are gathered per dry run into the summary dict that :mod:`slipocp.reports.recovery` renders
(table, heat map, literature comparison) - the same shape as a ``slipocp recover`` map's
``recovery.json`` - read from the files alone, so a resumed study and an uninterrupted one give the
same maps.  Cells still to run are listed with status ``missing`` (the map says how many).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import numpy as np

from slipocp.conventions import other
from slipocp.errors import InputError
from slipocp.recovery.map import cell_counts, try_critical
from slipocp.results import read_summary
from slipocp.results.recovery_files import write_recovery_map
from slipocp.study.tasks import Task, state

BULKY = ("solution", "t_nodes", "motion", "du_nodes")


def _tasks(out: Path) -> list:

    path = Path(out) / "tasks.json"
    try:
        items = json.loads(path.read_text())["tasks"]
        return [Task(**{**t, "deps": tuple(t["deps"])}) for t in items]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"not a study folder's task list ({exc}; run `slipocp study` first)", path) from None


def group_name(labels: dict) -> str:
    return f"{labels['subject']}-{labels['window']}-{labels['variant']}-seed{labels['seed']}"


def maps_from_study(out: Path, tasks: Optional[list] = None, recs: Optional[dict] = None) -> dict[str, dict]:
    """{group name: recovery-map summary} for every dry run of the study that has recover tasks."""

    out = Path(out)
    tasks = tasks if tasks is not None else _tasks(out)
    recs = recs if recs is not None else state(tasks, out)
    by_dry: dict[str, list] = {}
    for t in tasks:
        if t.kind == "recover":
            by_dry.setdefault(t.deps[0], []).append(t)
    dry = {t.id: t for t in tasks if t.kind == "dry"}
    return {group_name(dry[d].labels): _summary(out, dry[d], cells, recs) for d, cells in by_dry.items()}


def _summary(out: Path, dry, tasks: list, recs: dict) -> dict:
    """One map: the cells' result.json files (missing ones as status 'missing') in run_map's layout."""
    drec = recs.get(dry.id, {})
    run = out / drec["folder"] if drec.get("folder") else None
    cells, joints, horizon = [], None, None
    for t in tasks:
        r = recs.get(t.id, {})
        if r.get("folder") and (out / r["folder"] / "result.json").is_file():
            res = read_summary(out / r["folder"], "result.json")
            joints, horizon = joints or res.get("joints"), horizon or res.get("horizon_s")
            cell = {k: v for k, v in res.items() if k not in BULKY}
            cell.update({"task_id": t.id, "folder": r["folder"]})
        else:
            cell = {"mu": t.params["args"]["mu"], "latency_s": t.params["args"]["latency_s"], "status": "missing",
                    "reason": None, "method": None, "detail": f"not run ({r.get('status', 'pending')})",
                    "effort_N2m2s": None, "peaks": {}, "task_id": t.id}
        cells.append(cell)
    criterion = tasks[0].params["args"]["recovery"]
    leg = dry.labels["leg"]
    joints = joints or [j.format(leading=leg, trailing=other(leg)) for j in criterion["joints"]]
    for c in cells:
        if c["status"] == "missing":
            c["peaks"] = {j: {"peak_abs_Nm": 0.0, "peak_time_s": 0.0, "sign_at_peak": 0, "mean_Nm": 0.0}
                          for j in joints}
    counts = cell_counts(cells)
    counts["missing"] = sum(c["status"] == "missing" for c in cells)
    return {"kind": "recovery_map", "source": "slipocp study", "study": str(out), "run": str(run),
            "subject": dry.labels["subject"], "leading_leg": leg, "labels": dry.labels,
            "dry_status": drec.get("status"), "joints": joints,
            "mu": sorted({c["mu"] for c in cells}, reverse=True),
            "latency_s": sorted({c["latency_s"] for c in cells}), "horizon_s": horizon or criterion["horizon_s"],
            "criterion": criterion, "critical_mu": try_critical(run) if run else None,
            "beyond_window": _beyond(run), "counts": counts, "cells": cells,
            "status": "complete" if counts["undecided"] == counts["missing"] == 0 else
                      ("incomplete" if counts["missing"] else "solver_trouble")}


def _beyond(run: Optional[Path]) -> str:
    try:
        t_end = float(np.load(run / "solution.npz")["t_nodes"][-1])
    except (OSError, KeyError, TypeError, ValueError):
        return "dry moments held at their last node up to the horizon"
    return f"dry moments held at their last node ({t_end:.3f} s) up to the horizon"


def write_maps(out: Path, tasks: Optional[list] = None, recs: Optional[dict] = None) -> list[Path]:
    """``<study>/recovery/<group>/`` per dry run with recover tasks, through
    :func:`slipocp.results.recovery_files.write_recovery_map` (re-made from the cells' files on every
    study run: the previous map of a group is replaced); returns the folders' key files."""
    written = []
    for name, summary in maps_from_study(out, tasks, recs).items():
        folder = write_recovery_map(Path(out) / "recovery", name, summary, replace=True)
        written += [folder / "recovery.json", folder / "recovery_map.png"]
    return written
