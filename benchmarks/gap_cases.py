"""A way forward from `inconsistent` (issue 28 item 6), measured: solves that end `inconsistent` on
their first attempt, and what slipocp.tracking.gap made of them.

    python benchmarks/gap_cases.py [--only NAME,...] [--json rows.json] [--list]

Cases: the shipped subjects (default settings: converged, gap closing never runs - their solution
must not move) and variants made from them without touching their files: perturbed shoes (the left
heel 3 cm forward / back of the fitted placement, a 26 cm sole), truncated windows (0-100 ms and
0-150 ms instead of 0-190 ms), the adversarial trials of benchmarks/adversarial.py on the default
mesh, the paper's coarse 15-element feet, too coarse a mesh (10 intervals) and too wide a contact
smoothing (widths x10, as a user might loosen it for robustness).  One row per case: the first solve's status and its forward-vs-collocation gap (worst RMS over
its limit), the diagnosis (mesh or contact smoothing), each remedy step with its status, gap ratio
and time, the final status and the total wall time over the first solve's.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from slipocp.tracking.prepare import prepare
from slipocp.tracking.track import track

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import adversarial  # noqa: E402  (the variant builder)

REAL = ROOT / "subjects" / "opensim_subject01.yaml"
S1, S2 = ROOT / "subjects" / "subject1.yaml", ROOT / "subjects" / "subject2.yaml"


def cases() -> list[tuple[str, object, list]]:
    """(name, subject file or adversarial variant name, overrides)."""
    return [
        ("opensim_subject01", REAL, []),
        ("subject1", S1, []),
        ("subject2", S2, []),
        ("real_heel_fwd_3cm", REAL, ["shoe.heel_shift_m={l: 0.0}"]),
        ("real_heel_back_6cm", REAL, ["shoe.heel_shift_m={l: -0.06}"]),
        ("real_sole_26cm", REAL, ["shoe.length_m=0.26"]),
        ("subject1_heel_back_4cm", S1, ["shoe.heel_shift_m={l: -0.04}"]),
        ("real_window_100ms", REAL, ["trial.window_s=0.10", "trial.truncate_s=0.11"]),
        ("real_window_150ms", REAL, ["trial.window_s=0.15", "trial.truncate_s=0.16"]),
        ("subject2_window_100ms", S2, ["trial.window_s=0.10", "trial.truncate_s=0.11"]),
        ("right_first", "right_first", []),
        ("cop_zero", "cop_zero", []),
        ("real_N15", REAL, ["contact.elements_per_foot=15", "contact.spacing_m=0.04"]),
        ("subject2_mesh10", S2, ["mesh.intervals=10", "homotopy.coarse_intervals=10"]),
        ("real_mesh10", REAL, ["mesh.intervals=10", "homotopy.coarse_intervals=10"]),
        ("subject1_mesh10", S1, ["mesh.intervals=10", "homotopy.coarse_intervals=10"]),
        ("subject2_friction_x10", S2, ["smoothing.friction_width_N=50"]),
        ("real_friction_x10", REAL, ["smoothing.friction_width_N=50"]),
        ("real_smoothing_x10", REAL, ["smoothing.friction_width_N=50", "smoothing.force_width_N=5",
                                      "smoothing.depth_width_m=0.005", "smoothing.velocity_width_m_s=0.01"]),
    ]


def run_case(name: str, subject, overrides: list, work: Path) -> dict:
    if isinstance(subject, str):
        subject = adversarial.init_variant(subject, work / subject)
    t0 = time.perf_counter()
    prep = prepare(subject, overrides)
    res = track(prep, progress=False)
    gap = res.gap
    return {"case": name, "first_status": gap.get("status_before", res.status) if gap.get("needed") else
            ("converged" if res.status == "converged" and not res.rescue.get("needed") else res.rescue.get("status_before", res.status)),
            "first_solve_s": res.timing["solve_s"], "first_worst": gap.get("worst_before") or res.check.get("worst"),
            "diagnosis": gap.get("diagnosis"), "attempts": gap.get("attempts", []), "status": res.status,
            "worst": res.check.get("worst"), "iterations": res.sol.iterations, "objective": res.sol.objective,
            "wall_s": time.perf_counter() - t0, "gap_s": res.timing.get("gap_s"), "rescue": res.rescue,
            "advice": gap.get("advice")}


def show(r: dict) -> str:
    lines = [f"{r['case']:24s} first {r['first_status']:12s} ({r['first_solve_s']:5.1f} s) -> {r['status']:12s} "
             f"{r['iterations']:5d} it, objective {r['objective']:.6g}, {r['wall_s']:6.1f} s total"]
    if r["diagnosis"]:
        d = r["diagnosis"]
        lines.append(f"    first: {r['first_worst']}; gap {d['gap_ratio']:.2f} x limit, smoothed-contact forward "
                     f"{d['mesh_gap_ratio']:.2f} x -> cause: {d['cause']}")
        for a in r["attempts"]:
            lines.append(f"    {a['step']:32s} {a['status']:12s} gap {a['gap_ratio']:6.2f} x  {a['iterations']:4d} it "
                         f"{a['wall_time_s']:6.1f} s" + (f"  ({a['note']})" if a.get("note") else ""))
        lines.append(f"    advice: {r['advice']}")
    elif r["rescue"].get("needed"):
        lines.append(f"    swarm rescue: {r['rescue']}")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", default=None)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--work", type=Path, default=ROOT / "results" / "gap_cases")
    ap.add_argument("--list", action="store_true")
    args = ap.parse_args()
    todo = [c for c in cases() if not args.only or c[0] in args.only.split(",")]
    if args.list:
        print("\n".join(f"{n}: {s} {' '.join(o)}" for n, s, o in todo))
        return 0
    rows = []
    for name, subject, over in todo:
        rows.append(run_case(name, subject, over, args.work))
        print(show(rows[-1]), flush=True)
        if args.json:
            args.json.write_text(json.dumps(rows, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
