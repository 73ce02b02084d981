"""Adversarial variants of the shared planar trial (issue 28 part B) and their errors against the raw files.

    python benchmarks/adversarial.py [--out DIR] [--only cop_garbage,...] [--short] [--json rows.json]

Each variant is a copy of ``../shared/data/opensim_subject01`` changed the way another lab's files
differ - never by hand afterwards: ``slipocp init`` writes its subject file, then ``inspect``,
``solve`` and ``sweep`` run on it as a user would.

* ``original``      - the shared files unchanged (the reference: what init makes of them);
* ``cop_garbage``   - the CoP columns hold hundreds of metres wherever a plate carries (almost) 0 N,
                      as OpenSim writes M / F for an unloaded plate;
* ``cop_zero``      - every CoP column is zero (a lab that exports forces only);
* ``right_first``   - the files start 2 ms after the right heel contact (0.618 s) and end at 1.5 s,
                      so the right (leading) foot is already loaded at the first sample, the left
                      (trailing) foot is in late stance there, and no data precede t = 0.

The table prints, per case, the solve's status and its errors against the raw files (at the files'
own sample times inside the window) beside the errors against the smoothed targets it tracked;
the shipped subjects (their default solves) are rows too unless ``--only`` leaves them out.
``--short`` solves on the short mesh of the slow tests (:data:`SHORT`).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Optional

import numpy as np

from slipocp.formats.sto import read_sto, write_sto

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data" / "opensim_subject01"
#: the short mesh of the slow tests (tests/test_against_raw.py), per case: 20 intervals; the right_first
#: variant also with 15 elements 4 cm apart - on 89 elements its residual stage does not finish in
#: 1000 iterations (failed, 6.5 min), the left-leading ones do not finish with 15 (measured, issue 28)
SHORT = {"right_first": ["mesh.intervals=20", "contact.elements_per_foot=15", "contact.spacing_m=0.04"]}
SHORT_DEFAULT = ["mesh.intervals=20"]
#: the right heel contact of the shared trial [s] (inspect) and the cut of ``right_first``
RIGHT_HC_S, RIGHT_END_S = 0.618, 1.5
#: an unloaded plate: below this vertical force [N] ``cop_garbage`` writes M / F garbage
GARBAGE_BELOW_N = 1.0

VARIANTS = ("original", "cop_garbage", "cop_zero", "right_first")


def _grf(shared: Path):
    g = read_sto(shared / "subject01_walk_grf.mot")
    return np.array(g.time, float), {n: np.array(g.column(n), float) for n in g.columns}


def _plates(cols: dict) -> list[str]:
    return [p for p in ("", "1_") if f"{p}ground_force_vy" in cols]


def write_variant(name: str, out: Path, shared: Path = SHARED) -> dict:
    """Write variant ``name``'s files into ``out``: {"osim", "ik", "grf", "xml", "leg"}."""
    out.mkdir(parents=True, exist_ok=True)
    t, cols = _grf(shared)
    ik = shared / "subject01_walk_IK.mot"
    leg = "l"
    if name == "original":
        pass
    elif name == "cop_garbage":
        for p in _plates(cols):
            fy = cols[f"{p}ground_force_vy"]
            dead = fy < GARBAGE_BELOW_N
            # what an unloaded plate's CoP = -M / F looks like: the moment's noise over a force of ~0
            f = np.maximum(np.abs(fy), 1e-3)
            for axis, m in (("x", f"{p}ground_torque_z"), ("z", f"{p}ground_torque_x")):
                junk = -(cols[m] + 0.05 * np.sin(37.0 * t)) / f
                junk = np.where(np.abs(junk) < 100.0, 100.0 + 400.0 * np.abs(np.sin(11.0 * t)), junk)
                cols[f"{p}ground_force_p{axis}"] = np.where(dead, junk, cols[f"{p}ground_force_p{axis}"])
    elif name == "cop_zero":
        for p in _plates(cols):
            for axis in "xyz":
                cols[f"{p}ground_force_p{axis}"] = np.zeros_like(t)
    elif name == "right_first":
        leg = "r"
        start = RIGHT_HC_S + 0.002
        keep = (t >= start) & (t <= RIGHT_END_S)
        t, cols = t[keep], {k: v[keep] for k, v in cols.items()}
        tab = read_sto(ik)
        t_ik = np.array(tab.time, float)
        first = t_ik[max(int(np.searchsorted(t_ik, start, side="right")) - 1, 0)]
        k_ik = (t_ik >= first) & (t_ik <= RIGHT_END_S)
        ik = write_sto(out / "ik.mot", t_ik[k_ik], {c: np.array(tab.column(c), float)[k_ik] for c in tab.columns},
                       name="ik", in_degrees=True, overwrite=True, comments=[f"subject01 IK cut at {first:g} s"])
    else:
        raise ValueError(f"unknown variant {name!r}; known: {', '.join(VARIANTS)}")
    grf = write_sto(out / "grf.mot", t, cols, name="grf", in_degrees=False, overwrite=True,
                    comments=[f"subject01 GRF, variant {name}"])
    xml = out / "grf.xml"
    xml.write_text((shared / "subject01_walk_grf.xml").read_text().replace("subject01_walk_grf.mot", "grf.mot"))
    return {"osim": shared / "subject01.osim", "ik": ik, "grf": grf, "xml": xml, "leg": leg}


def cli(*args, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "slipocp", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def init_variant(name: str, out: Path, shared: Path = SHARED) -> Path:
    """The variant's files and the subject file ``slipocp init`` writes for them (no hand edits)."""
    files = write_variant(name, out, shared)
    subject = out / f"{name}.yaml"
    proc = cli("init", "--osim", files["osim"], "--ik", files["ik"], "--grf", files["grf"], "--external-loads",
               files["xml"], "--leg", files["leg"], "--out", subject, "--force")
    if proc.returncode != 0:
        raise RuntimeError(f"init {name}: {proc.stderr.strip()}")
    return subject


def solve(subject: Path, results: Path, overrides: list) -> tuple[int, Optional[dict], str]:
    """`slipocp solve` -> (exit code, summary.json or None, stdout + stderr)."""
    sets = [a for o in overrides for a in ("--set", o)]
    proc = cli("solve", subject, *sets, "--quiet", "--results", results)
    runs = sorted((p for p in results.rglob("summary.json") if ".partial" not in str(p)), key=lambda p: p.stat().st_mtime)
    summary = json.loads(runs[-1].read_text()) if runs else None
    return proc.returncode, summary, proc.stdout + proc.stderr


def row(name: str, summary: dict) -> dict:
    """The numbers of one case: status, worst rotation / shear / normal RMSE and max |error|, raw and smoothed."""
    out = {"case": name, "status": summary["status"], "iterations": summary["iterations"],
           "objective": summary["objective"], "samples": (summary["errors"].get("files") or {})}
    for label, key in (("raw", "errors"), ("smoothed", "errors_smoothed_targets")):
        e = summary.get(key)
        if e is None:
            continue
        s = e["summary"]
        out[label] = {"rotation_rmse_deg": s["rotation_rmse_deg_max"], "rotation_max_deg": s["rotation_max_abs_deg"],
                      "shear_rmse_N": s["shear_rmse_N_max"], "shear_max_N": s["shear_max_abs_N"],
                      "normal_rmse_N": s["normal_rmse_N_max"], "normal_max_N": s["normal_max_abs_N"],
                      "paper_acceptance": e["paper_acceptance"]["all"]}
    lead = (summary.get("cop_error") or {}).get(summary["leading_leg"]) or {}
    out["cop_rmse_cm"] = None if lead.get("rmse_m") is None else 100 * lead["rmse_m"]
    return out


def table(rows: list) -> str:
    head = (f"{'case':24s} {'status':12s} {'it':>5s} | {'raw: rot deg':>13s} {'shear N':>12s} {'normal N':>12s} {'acc':>3s} "
            f"| {'smoothed: rot':>13s} {'shear N':>12s} {'normal N':>12s} {'acc':>3s} | CoP cm | objective")
    lines = [head, "  (each cell: worst channel's RMSE / max |error|)"]
    for r in rows:
        cells = []
        for label in ("raw", "smoothed"):
            e = r.get(label)
            if e is None:
                cells.append(f"{'n/a':>13s} {'':>12s} {'':>12s} {'':>3s}")
                continue
            cells.append(f"{e['rotation_rmse_deg']:6.2f}/{e['rotation_max_deg']:6.2f} "
                         f"{e['shear_rmse_N']:5.1f}/{e['shear_max_N']:6.1f} {e['normal_rmse_N']:5.1f}/{e['normal_max_N']:6.1f} "
                         f"{'yes' if e['paper_acceptance'] else 'no':>3s}")
        cop = "none" if r["cop_rmse_cm"] is None else f"{r['cop_rmse_cm']:.1f}"
        lines.append(f"{r['case']:24s} {r['status']:12s} {r['iterations']:5d} | {cells[0]} | {cells[1]} | {cop:>6s} "
                     f"| {r['objective']:.10g}")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "adversarial")
    ap.add_argument("--only", default=None, help="comma-separated cases (variants and/or shipped subject names)")
    ap.add_argument("--short", action="store_true", help="the slow tests' short mesh")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    shipped = ["opensim_subject01", "subject1", "subject2"]
    names = args.only.split(",") if args.only else list(VARIANTS) + shipped
    rows = []
    for name in names:
        folder = args.out / name
        subject = ROOT / "subjects" / f"{name}.yaml" if name in shipped else init_variant(name, folder)
        over = SHORT.get(name, SHORT_DEFAULT) if args.short else []
        code, summary, text = solve(subject, folder / "results", over)
        if summary is None:
            print(f"{name}: no summary (exit {code}): {text.strip().splitlines()[-1:]}", file=sys.stderr)
            continue
        rows.append(row(name, summary))
        print(table(rows[-1:]).splitlines()[-1], flush=True)
    print(table(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
