"""Robustness panel of the dry solve (issue 10): every case with default settings must be
`converged` (IPOPT success AND forward simulation reproducing the collocation) and within the
paper's max errors (10 deg / 25 N / 100 N).

    python benchmarks/panel.py [--draws 10] [--only real_l,subject2] [--json panel.json]

Cases: the real trial's left heel contact (1.245 s) and right heel contacts (0.618 s, 1.852 s),
the synthetic known-answer subjects 1 and 2, the 15/16-element variants, and ``--draws`` seeded
draws of all tracking weights scaled by log-uniform factors in [0.5, 2] on the real left window.
Prints one row per case (status, rescue, iterations, wall time, worst RMSEs, max errors,
forward-vs-collocation) and the success rate.  Needs ../shared for the real-trial cases.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from slipocp.tracking.evaluate import evaluate_dry
from slipocp.tracking.prepare import prepare
from slipocp.tracking.track import track

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT / "subjects" / "opensim_subject01.yaml"
RIGHT = ["subject.leading_leg=r"]


def cases(draws: int) -> list[tuple[str, Path, list, int | None]]:
    """(name, subject file, overrides, weight-draw seed or None)."""
    out = [
        ("real_l_1.245", REAL, [], None),
        ("real_r_0.618", REAL, RIGHT + ["subject.trial.heel_contact_s=0.618"], None),
        ("real_r_1.852", REAL, RIGHT + ["subject.trial.heel_contact_s=1.852"], None),
        ("subject1", ROOT / "subjects" / "subject1.yaml", [], None),
        ("subject2", ROOT / "subjects" / "subject2.yaml", [], None),
        ("real_l_N15", REAL, ["contact.elements_per_foot=15", "contact.spacing_m=0.04"], None),
        ("subject1_N15", ROOT / "subjects" / "subject1.yaml", ["contact.elements_per_foot=15", "contact.spacing_m=0.04"], None),
        ("subject2_N16", ROOT / "subjects" / "subject2.yaml", ["contact.elements_per_foot=16", "contact.spacing_m=0.04"], None),
    ]
    out += [(f"real_l_weights_seed{s}", REAL, [], s) for s in range(draws)]
    return out


def drawn_weights(problem, seed: int):
    """All rotation and GRF weights multiplied by log-uniform factors in [0.5, 2] (seeded)."""
    rng = np.random.default_rng(seed)
    tr = problem.tracking
    rot = {n: tr.rotation_weight.get(n, 1.0) * float(np.exp(rng.uniform(np.log(0.5), np.log(2.0))))
           for n in tr.rotations}
    grf = {c: tr.grf_weight.get(c, 1.0) * float(np.exp(rng.uniform(np.log(0.5), np.log(2.0))))
           for c in ("shear_l", "normal_l", "shear_r", "normal_r")}
    return problem.model_copy(update={"tracking": tr.model_copy(update={"rotation_weight": rot, "grf_weight": grf})})


def run_case(name, subject, overrides, seed) -> dict:
    t0 = time.perf_counter()
    prep = prepare(subject, overrides)
    if seed is not None:
        prep = dataclasses.replace(prep, problem=drawn_weights(prep.problem, seed))
    res = track(prep, progress=False)
    ev = evaluate_dry(prep, res.sol, res.check)
    s, acc = ev["errors"]["summary"], ev["errors"]["paper_acceptance"]["all"]
    dc = ev["dynamic_consistency"]
    return {"case": name, "status": res.status, "paper_acceptance": acc, "ok": res.status == "converged" and acc,
            "rescue": res.rescue.get("needed", False), "rescue_detail": {k: v for k, v in res.rescue.items()},
            "iterations": res.sol.iterations, "wall_s": time.perf_counter() - t0, "solve_s": res.sol.wall_time_s,
            "rot_rmse": s["rotation_rmse_deg_max"], "shear_rmse": s["shear_rmse_N_max"],
            "normal_rmse": s["normal_rmse_N_max"], "rot_max": s["rotation_max_abs_deg"],
            "shear_max": s["shear_max_abs_N"], "normal_max": s["normal_max_abs_N"],
            "fwd_rot_rms": dc.get("max_rms_deg"), "fwd_grf_rms": dc.get("max_grf_rms_N")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--draws", type=int, default=10, help="seeded weight draws on the real left window")
    ap.add_argument("--only", default=None, help="comma-separated case names (prefix match)")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    args = ap.parse_args()
    todo = [c for c in cases(args.draws) if not args.only or any(c[0].startswith(p) for p in args.only.split(","))]
    print(f"{'case':24s} {'status':12s} {'paper':5s} {'rescue':6s} {'iters':>5s} {'wall s':>7s} "
          f"{'rotRMSE':>7s} {'shear':>6s} {'normal':>6s} {'rotMax':>6s} {'shMax':>6s} {'nrMax':>6s} {'fwd deg':>7s} {'fwd N':>6s}")
    rows = []
    for name, subject, overrides, seed in todo:
        try:
            r = run_case(name, subject, overrides, seed)
        except Exception as exc:  # a benchmark row, not a crash: report and go on
            r = {"case": name, "status": f"error: {type(exc).__name__}: {exc}"[:80], "ok": False}
            print(f"{name:24s} {r['status']}", flush=True)
            rows.append(r)
            continue
        rows.append(r)
        f = (lambda x, w=6, d=2: f"{x:{w}.{d}f}" if x is not None else " " * (w - 3) + "n/a")
        print(f"{name:24s} {r['status']:12s} {'yes' if r['paper_acceptance'] else 'NO':5s} "
              f"{'yes' if r['rescue'] else 'no':6s} {r['iterations']:5d} {r['wall_s']:7.1f} {f(r['rot_rmse'], 7)} "
              f"{f(r['shear_rmse'], 6, 1)} {f(r['normal_rmse'], 6, 1)} {f(r['rot_max'])} {f(r['shear_max'], 6, 1)} "
              f"{f(r['normal_max'], 6, 1)} {f(r['fwd_rot_rms'], 7)} {f(r['fwd_grf_rms'], 6, 1)}", flush=True)
    ok = sum(r["ok"] for r in rows)
    print(f"success: {ok}/{len(rows)} ({100 * ok / max(len(rows), 1):.0f} %) converged and within the paper's max errors; "
          f"swarm rescue needed in {sum(r.get('rescue', False) for r in rows)}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, default=str))


if __name__ == "__main__":
    main()
