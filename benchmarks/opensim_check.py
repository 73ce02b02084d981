"""OpenSim as an independent reference on a solved run (issue 18 item 3): prints the per-joint agreement
of OpenSim's inverse dynamics with slipocp's (Pinocchio RNEA), in N m (N for the pelvis translations).

    python benchmarks/opensim_check.py RUN_DIR [MU]

RUN_DIR: a dry run folder of the real trial (`slipocp solve subjects/opensim_subject01.yaml`; a short one:
--set mesh.intervals=20 --set contact.elements_per_foot=15 --set contact.spacing_m=0.04); MU: a slip trial
saved by `slipocp sweep RUN_DIR` (default: the lowest one saved).  Needs opensim (pip install 'slipocp[opensim]').

1. round trip of the exported .osim (mass, coordinates, ranges, body origins, contact markers);
2. InverseDynamicsSolver, exact accelerations, on the exported model and on the shared subject01.osim
   (MTP held at 0: that model welds it; GRF from the real motion), and on subject01.osim with its knee
   translation splines frozen at 0 deg;
3. InverseDynamicsTool on the run's own files (model.osim, kinematics.mot, grf.xml) and on a slip
   trial's 1 kHz motions/ files.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from slipocp.checks import opensim as R
from slipocp.model.from_osim import _function_value
from slipocp.model.to_osim import write_osim
from slipocp.reports.animate import sweep_motions

ROOT = Path(__file__).resolve().parents[1]
SUBJECT01 = ROOT.parent / "shared" / "data" / "opensim_subject01" / "subject01.osim"


def table(title: str, res: dict, key: str = "max_abs_diff", rms: str = "rms_diff") -> None:
    print(f"\n{title}")
    print(f"  {'coordinate':18s} {'max|diff|':>10s} {'RMS diff':>10s} {'peak |ID|':>10s}")
    for n, j in res["joints"].items():
        print(f"  {n:18s} {j[key]:10.2e} {j[rms]:10.2e} {j['peak_abs']:10.2f}")


def knee_translation_mm(q_knee: np.ndarray) -> float:
    """Largest tibia displacement of subject01's knee splines from their 0 deg value over the motion."""
    import xml.etree.ElementTree as ET

    root = ET.parse(SUBJECT01).getroot()
    joint = next(j for j in root.iter("CustomJoint") if j.get("name") == "knee_l")
    worst = 0.0
    for ax in joint.iter("TransformAxis"):
        if not (ax.get("name") or "").startswith("translation"):
            continue
        fn = next((e for e in ax if e.get("name") == "function"), None)
        vals = [_function_value(fn, float(x), "knee_l", SUBJECT01) for x in (0.0, *q_knee)]
        worst = max(worst, max(abs(v - vals[0]) for v in vals[1:]))
    return 1000 * worst


def main() -> None:
    run = Path(sys.argv[1])
    plant, t, q, v, a = R.motion_of_run(run)
    pm = plant.pm
    tmp = Path(tempfile.mkdtemp(prefix="slipocp-check-"))
    osim = run / "model.osim" if (run / "model.osim").is_file() else write_osim(pm, tmp / "model.osim", plant.feet)
    rt = R.round_trip(pm, osim, plant.feet)
    print(f"round trip {osim}: mass OpenSim {rt['mass_kg']['opensim']:.6f} kg vs slipocp {rt['mass_kg']['slipocp']:.6f}; "
          f"ranges max diff {rt['range_max_abs_diff']:.1e}; body origins {rt['body_origin_max_m']:.1e} m; "
          f"{rt['markers']} contact markers {rt['marker_max_m']:.1e} m")
    table(f"InverseDynamicsSolver on the exported model, solved motion ({len(t)} collocation points), "
          "contact GRF via grf.mot + grf.xml (mtp: toe forces on calcn in both)",
          R.compare_inverse_dynamics(plant, osim, t, q, v, a), "max_abs_diff_grf_on_calcn", "rms_diff_grf_on_calcn")
    q0, v0, a0 = R.zero_coordinates(pm, (q, v, a), ["mtp_angle_l", "mtp_angle_r"])
    if SUBJECT01.is_file():
        for label, f in (("subject01.osim", SUBJECT01),
                         ("subject01.osim, knee translations frozen at 0 deg",
                          R.freeze_knee_translations(SUBJECT01, tmp / "frozen.osim"))):
            table(f"InverseDynamicsSolver on {label} (MTP held at 0, GRF of the solved motion)",
                  R.compare_inverse_dynamics(plant, f, t, q0, v0, a0, loads_from=(q, v)))
        print(f"  knee_l range {np.degrees(q[pm.idx_q['knee_angle_l']]).min():.1f} .. "
              f"{np.degrees(q[pm.idx_q['knee_angle_l']]).max():.1f} deg: subject01's splines move the tibia by up "
              f"to {knee_translation_mm(q[pm.idx_q['knee_angle_l']]):.2f} mm from its 0 deg place")
    table("InverseDynamicsTool on the run folder's files (kinematics.mot at the collocation points)",
          R.compare_motion_files(plant, osim, run / "kinematics.mot", run / "grf.mot", edge=2))
    saved = sweep_motions(run)
    if saved:
        mu = float(sys.argv[2]) if len(sys.argv) > 2 else min(saved)
        kin, grf = saved[round(mu, 6)]
        table(f"InverseDynamicsTool on the slip trial mu = {mu:g} ({kin.parent}, 1 kHz; 10 samples at each end "
              "left out)", R.compare_motion_files(plant, osim, kin, grf))


if __name__ == "__main__":
    main()
