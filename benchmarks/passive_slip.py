"""Issue 12: passive joint moments, braking-phase RCOF and slip realism on one subject file.

Solves the dry trial (or reuses a run folder), runs the default mu sweep on it and prints the
numbers of the issue: dry tracking errors and dynamic consistency, critical mu, the leading knee's
maximum extension over all mu, the hip/knee direction (sign of the difference from dry at the end
of the window) at mu = critical - 0.02 and mu = 0.05, the minimum total vertical GRF, foot lift,
and the experimental onset vs braking-phase peak RCOF.

    python benchmarks/passive_slip.py [SUBJECT.yaml] [--set key=value ...] [--run RUN_DIR] [--results DIR]

e.g. the previous passive model:  --set subject.passive.model=range_limit
     the right-leading window:    --set subject.leading_leg=r --set subject.trial.heel_contact_s=0.618
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's slipocp, not an installed one


def _trial(rows: list, mu: float) -> dict:
    return min(rows, key=lambda r: abs(r["mu"] - mu))


def _dirn(d: float, pos: str, neg: str) -> str:
    return f"{d:+6.1f} deg ({pos if d > 0 else neg})"


def report(run_dir: Path, dry: dict, sw: dict) -> str:
    e, dc, pr = dry["errors"]["summary"], dry["dynamic_consistency"], dry["peak_rcof"]
    ok = [r for r in sw["trials"] if r.get("success")]
    crit = sw["critical_mu"]
    real = sw.get("realism", {})
    lines = [f"run {run_dir}",
             f"dry: {dry['status']}, {dry['iterations']} iterations, {dry['wall_time_s']:.1f} s; worst rotation RMSE "
             f"{e['rotation_rmse_deg_max']:.2f} deg (max {e['rotation_max_abs_deg']:.2f}); shear / normal RMSE "
             f"{e['shear_rmse_N_max']:.1f} / {e['normal_rmse_N_max']:.1f} N (max {e['shear_max_abs_N']:.1f} / "
             f"{e['normal_max_abs_N']:.1f}); forward vs collocation max RMS {dc['max_rms_deg']:.3f} deg; "
             f"paper acceptance {dry['errors']['paper_acceptance']['all']}",
             f"peak RCOF: experimental onset {pr['experimental']:.3f} at {pr['experimental_time_s'] * 1e3:.0f} ms, "
             f"experimental braking {pr.get('experimental_braking', float('nan')):.3f} at "
             f"{(pr.get('experimental_braking_time_s') or float('nan')) * 1e3:.0f} ms ({pr.get('braking_rule')}); "
             f"simulated {pr['simulated']:.3f}, simulated braking {pr.get('simulated_braking', float('nan')):.3f}",
             f"critical mu {crit}; critical - onset RCOF {sw['critical_minus_peak_rcof_exp']}, critical - braking RCOF "
             f"{sw.get('critical_minus_peak_rcof_exp_braking')}, critical - simulated {sw['critical_minus_peak_rcof_sim']}",
             f"leading knee max extension over all mu: {real.get('knee_max_extension_deg', float('nan')):+.2f} deg "
             f"(mu = {real.get('knee_max_extension_mu')}); min total vertical GRF "
             f"{real.get('min_total_vertical_grf_N', float('nan')):.0f} N = "
             f"{real.get('min_total_vertical_grf_bw', float('nan')):.2f} BW (mu = {real.get('min_total_vertical_grf_mu')}); "
             f"leading-foot normal min after contact {real.get('leading_normal_min_after_contact_N', float('nan')):.0f} N; "
             f"lifted trials (mu, normal < {real.get('lift_threshold_N')} N): {real.get('lifted_trials_mu')}"]
    targets = ([crit - 0.02] if crit is not None else []) + [0.05]
    for mu in targets:
        r = _trial(ok, mu)
        lines.append(f"mu = {r['mu']:.2f}: hip {_dirn(r['hip_diff_end_deg'], 'flexion', 'extension')}, knee "
                     f"{_dirn(r['knee_diff_end_deg'], 'extension', 'flexion')} vs dry at the window end; "
                     f"knee max {r['knee_max_extension_deg']:+.1f} deg; knee RMSE {r['knee_rmse_deg']:.1f}, hip RMSE "
                     f"{r['hip_rmse_deg']:.1f}; min total Fy {r['min_total_vertical_grf_N']:.0f} N; "
                     f"leading normal min {r['leading_normal_min_after_contact_N']:.0f} N; "
                     f"heel slip max {r['heel_slip_max_m'] * 100:.1f} cm ({r['heel_travel']})")
    return "\n".join(lines)


def trace(run_dir: Path, mus: list) -> str:
    """Leading hip / knee difference from dry [deg] and total vertical GRF [N] at 80-190 ms."""
    import numpy as np

    from slipocp.model.plant import Plant
    from slipocp.results.load import load_run
    from slipocp.slip.trials import SlipStudy

    subject, problem, sol, _ = load_run(run_dir)
    plant = Plant(subject, tuple(str(j) for j in sol["actuated"]))
    leg = subject.leading_leg
    study = SlipStudy(plant, sol, leg, problem.slip, threads=1)
    times = (0.08, 0.10, 0.12, 0.14, 0.16, 0.18, 0.19)
    out = []
    for mu in mus:
        tr = study.trial(mu)
        out.append(f"mu = {mu:.2f}   t (ms): " + " ".join(f"{t * 1e3:6.0f}" for t in times))
        for name, label, sign in ((f"hip_flexion_{leg}", "hip (+ flexion)", 1), (f"knee_angle_{leg}", "knee (+ extension)", 1)):
            i = plant.idx(name)
            d = np.degrees(tr.q[i] - study.dry.q[i]) * sign
            out.append(f"  {label:22s}" + " ".join(f"{np.interp(t, tr.t, d):+6.1f}" for t in times))
        fy = tr.grf[1] + tr.grf[3]
        out.append(f"  {'total Fy (N)':22s}" + " ".join(f"{np.interp(t, tr.t, fy):6.0f}" for t in times))
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("subject", nargs="?", default=str(ROOT / "subjects" / "opensim_subject01.yaml"))
    ap.add_argument("--set", action="append", default=[], dest="overrides")
    ap.add_argument("--run", type=Path, help="reuse this dry run folder (no solve)")
    ap.add_argument("--results", type=Path, help="results root (default: a temporary folder)")
    ap.add_argument("--trace", type=float, action="append", default=[], metavar="MU",
                    help="also print the hip/knee difference from dry over time at this mu (repeatable)")
    a = ap.parse_args()
    from slipocp.pipelines import solve_dry
    from slipocp.results import read_summary
    from slipocp.slip import sweep

    if a.run is None:
        root = a.results or Path(tempfile.mkdtemp(prefix="passive_slip_"))
        r = solve_dry(a.subject, a.overrides or None, results_root=root)
        run_dir, dry = r.folder, r.summary
    else:
        run_dir, dry = a.run, read_summary(a.run)
    _, sw = sweep.run(run_dir, quiet=True)
    print(report(run_dir, dry, sw))
    if a.trace:
        print(trace(Path(run_dir), a.trace))


if __name__ == "__main__":
    main()
