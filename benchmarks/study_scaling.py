"""Study engine scaling (issue 17): the same study run serially (a LocalCluster of 1 worker) and on
a LocalCluster of N workers, one after the other in one run of this script, each into a fresh study
folder; prints both wall times, the ratio, and whether the two tables agree (status and critical mu
of every task).

    python benchmarks/study_scaling.py studies/sensitivity.yaml [--windows left] \
        [--variants baseline passive_off ...] [--workers 2]

``--windows`` / ``--variants`` keep a subset of the study file's entries (a shorter measurement
of the same tasks); the subset file is written next to the result folders and printed.
"""
from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def subset_file(study: Path, windows: list[str] | None, variants: list[str] | None, out: Path) -> Path:
    """A copy of ``study`` keeping only the named windows/variants, subject paths made absolute."""
    doc = yaml.safe_load(study.read_text())
    doc["subjects"] = [str((study.parent / s).resolve()) for s in doc["subjects"]]
    if windows:
        doc["windows"] = [w for w in doc.get("windows", []) if w.get("name") in windows]
    if variants:
        doc["variants"] = {k: v for k, v in doc.get("variants", {}).items() if k in variants}
    doc["name"] = f"{doc['name']}_scaling"
    path = out / f"{doc['name']}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def run_study(study: Path, out: Path, workers: int) -> float:
    cmd = [sys.executable, "-m", "slipocp", "study", str(study), "--workers", str(workers),
           "--out", str(out), "--quiet"]
    t0 = time.perf_counter()
    rc = subprocess.run(cmd, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}).returncode
    wall = time.perf_counter() - t0
    print(f"  workers={workers}: {wall:.1f} s wall, exit {rc}, folder {out}")
    return wall


def table(out: Path) -> dict[str, tuple[str, str]]:
    with open(out / "table.csv", newline="") as fh:
        return {r["task_id"]: (r["status"], r.get("critical_mu", "")) for r in csv.DictReader(fh)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("study", type=Path)
    ap.add_argument("--windows", nargs="+")
    ap.add_argument("--variants", nargs="+")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--out", type=Path, default=None, help="parent folder of the two study folders")
    ap.add_argument("--serial-first", action="store_true",
                    help="run the 1-worker study first (default: the N-worker one first, so the serial run, "
                         "not the parallel one, gets any warm compile cache: a conservative ratio)")
    args = ap.parse_args()
    base = args.out or Path(tempfile.mkdtemp(prefix="study_scaling_"))
    base.mkdir(parents=True, exist_ok=True)
    study = subset_file(args.study.resolve(), args.windows, args.variants, base)
    print(f"study {study} (load average before: {os.getloadavg()[0]:.2f})")
    order = [1, args.workers] if args.serial_first else [args.workers, 1]
    walls = {w: run_study(study, base / f"workers{w}", w) for w in order}
    wall_1, wall_n = walls[1], walls[args.workers]
    same = table(base / "workers1") == table(base / f"workers{args.workers}")
    print(f"serial {wall_1:.1f} s vs {args.workers} workers {wall_n:.1f} s: ratio {wall_1 / wall_n:.2f}x; "
          f"tables (status, critical mu per task) {'identical' if same else 'DIFFER'}; "
          f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
