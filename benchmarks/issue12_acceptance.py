"""Issue 12's acceptance numbers of finished dry runs (and their default sweeps), one row per run,
every number read from the run's summary.json and sweep/sweep.json.

    python benchmarks/issue12_acceptance.py RUN_DIR [RUN_DIR ...]

Acceptance per window: every tracked rotation RMSE <= 2 deg (its scale, the honest limit) with
status `converged`, normal-GRF RMSE <= 15 N, leading CoP RMS <= 2 cm, leading hip and knee vs ID
<= 20 N m, critical mu within 0.02 of the braking-phase RCOF, knee max extension <= 5 deg
(`slipocp sweep RUN` first; a run without sweep/ shows '-').  'paper' is the paper's max-error
acceptance (< 10 deg / 25 N / 100 N), which tests/test_solve.py also asserts.
"""
from __future__ import annotations

import json
from pathlib import Path

LIMITS = {"rot": 2.0, "normal": 15.0, "cop_cm": 2.0, "moment": 20.0, "mu": 0.02, "knee_ext": 5.0}


def row(run: Path) -> dict:
    s = json.loads((run / "summary.json").read_text())
    rot = {k: v["rmse"] for k, v in s["errors"]["channels"].items() if not k.startswith(("shear", "normal"))}
    worst = max(rot, key=rot.get)
    lead = s["leading_leg"]
    mv = (s.get("moments_vs_id") or {}).get("joints", {})
    out = {"run": run.name, "leading": lead, "status": s["status"], "worst_rotation": worst,
           "worst_rotation_deg": rot[worst], "normal_N": s["errors"]["summary"]["normal_rmse_N_max"],
           "shear_N": s["errors"]["summary"]["shear_rmse_N_max"], "cop_cm": 100 * s["cop_error"][lead]["rmse_m"],
           "hip_Nm": mv.get("leading_hip", {}).get("rmse_Nm"), "knee_Nm": mv.get("leading_knee", {}).get("rmse_Nm"),
           "braking_rcof": s["peak_rcof"].get("experimental_braking"),
           "paper": s["errors"]["paper_acceptance"]["all"], "shear_max_N": s["errors"]["summary"]["shear_max_abs_N"]}
    sweep = run / "sweep" / "sweep.json"
    if sweep.is_file():
        w = json.loads(sweep.read_text())
        out.update(critical_mu=w["critical_mu"], mu_minus_braking=w.get("critical_minus_peak_rcof_exp_braking"),
                   knee_max_ext_deg=w["realism"].get("knee_max_extension_deg"))
    return out


def passes(r: dict) -> bool:
    ok = (r["status"] == "converged" and r["worst_rotation_deg"] <= LIMITS["rot"] and r["normal_N"] <= LIMITS["normal"]
          and r["cop_cm"] <= LIMITS["cop_cm"] and (r["hip_Nm"] or 1e9) <= LIMITS["moment"]
          and (r["knee_Nm"] or 1e9) <= LIMITS["moment"])
    if "critical_mu" in r:
        ok = ok and abs(r["mu_minus_braking"]) <= LIMITS["mu"] + 1e-9 and r["knee_max_ext_deg"] <= LIMITS["knee_ext"]
    return ok


def main(runs: list[str]) -> None:
    print(f"{'run':34s} {'lead':4s} {'status':11s} {'worst rotation':>24s} {'normal':>7s} {'shear':>6s} {'CoP cm':>6s} "
          f"{'hip':>6s} {'knee':>6s} {'crit mu':>7s} {'braking':>7s} {'knee ext':>8s}  pass  paper (max shear)")
    for path in runs:
        r = row(Path(path))
        sw = (f"{r['critical_mu']:7.2f} {r['braking_rcof']:7.3f} {r['knee_max_ext_deg']:8.2f}" if "critical_mu" in r
              else f"{'-':>7s} {r['braking_rcof']:7.3f} {'-':>8s}")
        print(f"{r['run']:34s} {r['leading']:4s} {r['status']:11s} {r['worst_rotation']:>16s} {r['worst_rotation_deg']:6.2f}  "
              f"{r['normal_N']:6.1f} {r['shear_N']:6.1f} {r['cop_cm']:6.2f} {r['hip_Nm']:6.1f} {r['knee_Nm']:6.1f} {sw}  "
              f"{'yes' if passes(r) else 'no'}{'' if 'critical_mu' in r else ' (no sweep)'}  "
              f"{'yes' if r['paper'] else 'no'} ({r['shear_max_N']:.1f} N)")


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("runs", nargs="+", metavar="RUN_DIR", help="finished dry run folders (with sweep/ for the slip numbers)")
    main(ap.parse_args().runs)
