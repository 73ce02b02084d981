"""Why a dry run's joint moments differ from OpenSim's inverse dynamics (issue 12): one decomposition.

    python benchmarks/moments_vs_id.py RUN_DIR [RUN_DIR ...] [--json OUT.json]

RUN_DIR: a dry run folder of a subject that names ``trial.id_file`` (the real trial,
`slipocp solve subjects/opensim_subject01.yaml`).  Every case is pinocchio.rnea on the run's own
model (slipocp/checks/inverse_dynamics.py); the inputs differ:

  data                       the data's filtered kinematics + plate GRF at the plate CoP (ExternalLoads)
  data_kin_fit_offsets       the same, the pose moved by the initial-state fit's pelvis offsets
  solved_kin_plate_grf       solved kinematics + plate GRF
  data_kin_solved_grf        data kinematics + the solved GRF at the solved CoP
  data_kin_solved_force_plate_cop   data kinematics + the solved force at the plate CoP
  solved                     solved kinematics + solved contact elements (= solved active + passive)
  solved_active              the solved moments (what summary.json's moments_vs_id compares)
  *_static                   v = a = 0 (gravity + foot loads only; the rest of a case is inertial)

The RMSEs are over the run's dynamics points (P - 1 collocation points), so they differ slightly
from summary.json's 20-sample values, which are printed beside them.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from slipocp.analysis import ID_JOINTS  # noqa: E402
from slipocp.checks.inverse_dynamics import RunInverseDynamics, compare, rms  # noqa: E402

CASES = ("data", "data_kin_fit_offsets", "solved_kin_plate_grf", "data_kin_solved_grf",
         "data_kin_solved_force_plate_cop", "solved", "solved_active", "data_static", "solved_static",
         "solved_static_plate_grf")
#: the impact transient is over by then (leading-hip RMSE is also given over t >= LATE_S)
LATE_S = 0.04
#: (label, {case: coefficient}): the RMS of the combination is a part of the gap
PARTS = (("model + filtering vs OpenSim (data - ID)", {"data": 1, "ID": -1}),
         ("kinematics, plate GRF (solved_kin_plate - data)", {"solved_kin_plate_grf": 1, "data": -1}),
         ("  of it: pose (static solved_kin_plate - data)", {"solved_static_plate_grf": 1, "data_static": -1}),
         ("  of it: inertial (dynamic - static, solved - data)", {"solved_kin_plate_grf": 1, "solved_static_plate_grf": -1,
                                                                 "data": -1, "data_static": 1}),
         ("  pose of the fit's pelvis offsets alone (fit_offsets - data)", {"data_kin_fit_offsets": 1, "data": -1}),
         ("GRF, solved kinematics (solved - solved_kin_plate)", {"solved": 1, "solved_kin_plate_grf": -1}),
         ("GRF, data kinematics (data_kin_solved_grf - data)", {"data_kin_solved_grf": 1, "data": -1}),
         ("  of it: force alone (solved force at plate CoP - data)", {"data_kin_solved_force_plate_cop": 1, "data": -1}),
         ("passive moments (solved - solved_active)", {"solved": 1, "solved_active": -1}))


def decompose(run: Path) -> dict:
    R = RunInverseDynamics.from_run(run)
    cases, ref = R.cases(), R.opensim_id()
    summary = json.loads((run / "summary.json").read_text())
    lead = R.plant.subject.leading_leg
    trail = "r" if lead == "l" else "l"
    joints = {role: p.format(lead=lead, trail=trail) for role, p in ID_JOINTS}
    out = {"run": str(run), "leading_leg": lead, "status": summary.get("status"),
           "normal_scale_fraction_bw": R.problem.tracking.normal_scale_fraction_bw,
           "consistency": R.consistency(cases), "fit_pelvis_offsets": {}, "cases": {}, "parts": {}, "geometry": {},
           "summary_rmse": {role: j["rmse_Nm"] for role, j in (summary.get("moments_vs_id") or {}).get("joints", {}).items()}}
    for n in ("pelvis_tx", "pelvis_ty", "pelvis_tilt"):
        out["fit_pelvis_offsets"][n] = float(R.pelvis_offsets()[R.plant.idx(n)])
    get = lambda case, name: ref[name] if case == "ID" else cases[case][R.plant.idx(name)]  # noqa: E731
    for case in CASES:
        out["cases"][case] = {role: compare(get(case, n), ref[n]) for role, n in joints.items() if n in ref}
    late = R.t >= LATE_S
    out["leading_hip_rmse_late_Nm"] = {case: rms(get(case, joints["leading_hip"])[late] - ref[joints["leading_hip"]][late])
                                       for case in CASES}
    for label, combo in PARTS:
        out["parts"][label] = {role: rms(sum(c * get(case, n) for case, c in combo.items()))
                               for role, n in joints.items() if n in ref}
    qs, qd = R.solved_kinematics()[0], R.data_kinematics()[0]
    for side in (lead, trail):
        d = R.joint_x(qs, f"hip_flexion_{side}") - R.joint_x(qd, f"hip_flexion_{side}")
        out["geometry"][f"hip_{side}_x_solved_minus_data_m"] = {"mean": float(d.mean()), "rms": rms(d)}
    return out


def print_report(d: dict) -> None:
    roles = [r for r, _ in ID_JOINTS]
    print(f"\n=== {d['run']}  (leading {d['leading_leg']}, status {d['status']}, "
          f"normal scale {d['normal_scale_fraction_bw']} BW)")
    c = d["consistency"]
    print(f"rnea(solved kinematics, solved contact) - (solved moments + passive): max {c['max_abs_actuated_Nm']:.1e} N m "
          f"(actuated), {c['max_abs_pelvis']:.1e} (pelvis, no residuals)")
    off = d["fit_pelvis_offsets"]
    print(f"initial-state fit pelvis offsets: tx {100 * off['pelvis_tx']:+.1f} cm, ty {100 * off['pelvis_ty']:+.1f} cm, "
          f"tilt {np.degrees(off['pelvis_tilt']):+.2f} deg;  hip centre x solved - data: " + ", ".join(
              f"{k.split('_x')[0]} mean {100 * v['mean']:+.1f} cm (RMS {100 * v['rms']:.1f})" for k, v in d["geometry"].items()))
    print("\nRMSE vs OpenSim ID [N m]" + " " * 27 + "".join(f"{r:>15s}" for r in roles))
    for case, js in d["cases"].items():
        print(f"  {case:48s}" + "".join(f"{js[r]['rmse_Nm']:15.1f}" if r in js else f"{'-':>15s}" for r in roles))
    if d["summary_rmse"]:
        print(f"  {'summary.json (20 samples, solved_active)':48s}" + "".join(
            f"{d['summary_rmse'].get(r, float('nan')):15.1f}" for r in roles))
    late = d["leading_hip_rmse_late_Nm"]
    print(f"  leading hip RMSE over t >= {1000 * LATE_S:.0f} ms: " + ", ".join(f"{k} {v:.1f}" for k, v in late.items()
                                                                           if k in ("data", "solved_kin_plate_grf", "solved")))
    print("\npeak / r vs ID (leading hip, leading knee)")
    for case, js in d["cases"].items():
        h, k = js["leading_hip"], js["leading_knee"]
        print(f"  {case:48s} hip {h['peak_Nm']:7.1f} (ID {h['peak_ref_Nm']:6.1f}) r {h['r']:+.2f}   "
              f"knee {k['peak_Nm']:7.1f} (ID {k['peak_ref_Nm']:6.1f}) r {k['r']:+.2f}")
    print("\nparts of the gap, RMS of the difference [N m]" + " " * 6 + "".join(f"{r:>15s}" for r in roles))
    for label, js in d["parts"].items():
        print(f"  {label[:58]:58s}" + "".join(f"{js[r]:15.1f}" if r in js else f"{'-':>15s}" for r in roles))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("runs", nargs="+", type=Path, help="dry run folders")
    ap.add_argument("--json", type=Path, help="also write the numbers as JSON")
    args = ap.parse_args(argv)
    results = [decompose(r) for r in args.runs]
    for d in results:
        print_report(d)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
