"""A study's results: the tidy table (one row per task) and the summary figures.

Every cell is read back from the task folders (summary.json / sweep.json / result.json), never
from what a worker returned, so a resumed study and an uninterrupted one give the same table.
CSV always; Parquet too when pyarrow is installed (optional: ``pip install pyarrow``).
"""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Optional

import numpy as np

from slipocp.results import dumps
from slipocp.study.recovery_maps import write_maps
from slipocp.study.tasks import KINDS, Task

#: columns that differ between runs of the same inputs (timing, who ran it) - not results
VOLATILE = ("solve_wall_s",)


def rows(tasks: list[Task], recs: dict, out: Path) -> list[dict]:
    """One row per task: its study coordinates, kind, status, folder and the kind's key figures."""
    table = []
    for t in tasks:
        r = recs[t.id]
        row = {"task_id": t.id, "kind": t.kind, **{k: v for k, v in t.labels.items() if k != "aliases"},
               "aliases": " ".join(t.labels.get("aliases", [])), "depends_on": " ".join(t.deps),
               "status": r["status"], "note": r.get("note") or "", "folder": r.get("folder") or ""}
        if t.kind == "dry":
            row["overrides"] = " ".join(t.params["overrides"])
        if t.kind in ("sweep", "muscle_sweep"):
            row["mu_list"] = " ".join(f"{m:g}" for m in t.params["mu"])
            dep = recs.get(t.deps[0], {})
            row["dry_status"] = dep.get("status")
        if r.get("folder"):
            row.update(KINDS[t.kind].figures(out / r["folder"], t))
        table.append(row)
    return table


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


def write_table(table: list[dict], out: Path) -> list[Path]:
    cols: list[str] = []
    for row in table:
        cols += [k for k in row if k not in cols]
    path = out / "table.csv"
    tmp = path.with_name("table.csv.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for row in table:
            w.writerow([_cell(row.get(c)) for c in cols])
    tmp.replace(path)
    written = [path]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    data = {c: [_parquet(row.get(c)) for row in table] for c in cols}
    try:
        arrow = pa.table(data)
    except (pa.ArrowInvalid, pa.ArrowTypeError):   # a column mixing types: all columns as text
        arrow = pa.table({c: [None if v is None else str(v) for v in vals] for c, vals in data.items()})
    pq.write_table(arrow, out / "table.parquet")
    return written + [out / "table.parquet"]


def _parquet(v):
    return v if isinstance(v, (int, float, bool)) or v is None else str(v)


def critical_mu_figure(table: list[dict], path: Path, title: str) -> Optional[Path]:
    """Critical mu by variant (x) for each subject/window (bars), with the braking-phase
    experimental peak RCOF of the same dry run as a tick: the paper's claim is that the two agree."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sweeps = [r for r in table if r["kind"] in ("sweep", "muscle_sweep") and r.get("folder")]
    if not sweeps:
        return None
    dry = {r["task_id"]: r for r in table if r["kind"] == "dry"}
    for r in table:   # a muscle-driven run's braking RCOF is its torque run's (the same trial)
        if r["kind"] == "muscle_dry" and r["depends_on"] in dry:
            dry[r["task_id"]] = dry[r["depends_on"]]
    variants = list(dict.fromkeys(r["variant"] for r in sweeps))
    groups = list(dict.fromkeys((r["subject"], r["window"], r["seed"]) for r in sweeps))
    width = 0.8 / len(groups)
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(variants) + 2), 4.2))
    for g, key in enumerate(groups):
        xs, ys, ref = [], [], []
        for i, v in enumerate(variants):
            hit = [r for r in sweeps if (r["subject"], r["window"], r["seed"]) == key and r["variant"] == v]
            if not hit:
                continue
            xs.append(i - 0.4 + width * (g + 0.5))
            ys.append(hit[0].get("critical_mu") if hit[0].get("critical_mu") is not None else np.nan)
            ref.append((dry.get(hit[0]["depends_on"]) or {}).get("braking_rcof_exp"))
        label = f"{key[0]} / {key[1]}" + (f" / seed {key[2]}" if len({k[2] for k in groups}) > 1 else "")
        bars = ax.bar(xs, ys, width=width * 0.9, label=label)
        for x, y in zip(xs, ref):
            if y is not None:
                ax.plot([x - width * 0.45, x + width * 0.45], [y, y], color="k", lw=1.5)
        for x, y in zip(xs, ys):
            if not np.isfinite(y):
                ax.text(x, 0.005, "none", ha="center", va="bottom", fontsize=7, rotation=90,
                        color=bars.patches[0].get_facecolor())
    ax.set_xticks(range(len(variants)), variants, rotation=30, ha="right")
    ax.set_ylabel("critical μ (knee RMSE criterion)")
    ax.set_title(title + "  (black tick: braking-phase experimental peak RCOF)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_outputs(tasks: list[Task], recs: dict, out: Path, info: dict) -> list[Path]:
    """The study folder's outputs, all from the task folders' files (so a resumed study and an
    uninterrupted one write the same): ``table.csv`` [``table.parquet``], ``figures/critical_mu.png``,
    the recovery maps, and ``study.json`` (the run's timing and statuses) last."""
    table = rows(tasks, recs, out)
    paths = write_table(table, out)
    fig = critical_mu_figure(table, out / "figures" / "critical_mu.png", info.get("study", ""))
    paths += [fig] if fig else []
    if any(t.kind == "recover" for t in tasks):   # the recovery maps (results/recovery_files)
        paths += write_maps(out, tasks, recs)
    tmp = out / "study.json.tmp"
    tmp.write_text(dumps(info))
    tmp.replace(out / "study.json")
    return paths + [out / "study.json"]
