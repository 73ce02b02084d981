"""Issue 28 known answer: the subject01 walk through the planar model and through 3-D models, side by side.

Each case is run as a new user would, with no hand edits - ``slipocp init`` (except the shipped planar
subject file, run as it is) -> ``solve`` -> ``sweep`` - at the default mesh, and one table is printed:
segment lengths and masses of the planar model each path builds, the tracking errors (RMSE, against the
raw files at their own sample times, as ``summary.json`` reports them since issue 28B), the forward check, the CoP error, the critical mu and
slip-onset mu of the sweep, and the wall time.

Cases:
  planar shipped   subjects/opensim_subject01.yaml (shoe fitted to this IK by hand, ID file)
  planar init      opensim_subject01: gait10dof18musc-type planar model + its planar IK
  2354 sagittal    opensim_gait2354_walk1: the 3-D gait2354 model + its 3-D IK, sagittal columns as they
                   are, non-sagittal coordinates dropped (``trial.three_d_kinematics: sagittal``: the
                   behaviour before issue 28)
  2354 projected   the same, each 3-D pose projected on the sagittal plane (the default)
  rajagopal        the Rajagopal 2016 model scaled to subject01 + subject01's motion on its
                   coordinates (tests/lab_trials.py), knee flexion-positive
With ``--factorial`` (``fact <model>M+<IK>IK``, p = planar, 3 = gait2354): the shipped subject's settings
with only the model and the IK swapped, which separates what the model does from what the IK does.

    python benchmarks/other_models.py [--cases a,b,...] [--factorial] [--out DIR] [--set key=value ...]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from lab_trials import GAIT2354, SUBJECT01, rajagopal_trial  # noqa: E402

from slipocp.model.planar import build_model  # noqa: E402
from slipocp.config import load_subject  # noqa: E402


def run(*args) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "slipocp", *map(str, args)], capture_output=True, text=True, cwd=ROOT)
    if proc.returncode not in (0, 1):
        raise SystemExit(f"slipocp {' '.join(map(str, args))} failed:\n{proc.stderr}")
    return proc


def init(out: Path, osim, ik, grf, xml) -> Path:
    run("init", "--osim", osim, "--ik", ik, "--grf", grf, "--external-loads", xml, "--out", out, "--force")
    return out


def with_trial(path: Path, **trial) -> Path:
    data = yaml.safe_load(path.read_text())
    data["trial"].update(trial)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def cases(work: Path, factorial: bool) -> dict[str, Path]:
    out = {"planar shipped": ROOT / "subjects" / "opensim_subject01.yaml"}
    out["planar init"] = init(work / "planar_init.yaml", SUBJECT01 / "subject01.osim", SUBJECT01 / "subject01_walk_IK.mot",
                                SUBJECT01 / "subject01_walk_grf.mot", SUBJECT01 / "subject01_walk_grf.xml")
    g = dict(osim=GAIT2354 / "subject01_simbody.osim", ik=GAIT2354 / "subject01_walk1_ik.mot",
             grf=GAIT2354 / "subject01_walk1_grf.mot", xml=GAIT2354 / "subject01_walk1_grf.xml")
    out["2354 sagittal"] = with_trial(init(work / "g2354_sagittal.yaml", **g), three_d_kinematics="sagittal")
    out["2354 projected"] = init(work / "g2354.yaml", **g)
    raj = rajagopal_trial(work / "rajagopal")
    out["rajagopal"] = init(work / "rajagopal.yaml", raj["osim"], raj["ik"], raj["grf"], raj["external_loads"])
    if factorial:
        base = yaml.safe_load(out["planar shipped"].read_text())
        models = {"p": SUBJECT01 / "subject01.osim", "3": g["osim"]}
        iks = {"p": SUBJECT01 / "subject01_walk_IK.mot", "3": g["ik"]}
        for mname, osim in models.items():
            for iname, ik in iks.items():
                d = json.loads(json.dumps(base))
                d["name"] = f"factorial_{mname}{iname}"
                d["model"] = {"source": "osim", "osim_file": str(osim)}
                for k in ("ik_file", "grf_file", "external_loads_file", "id_file", "cmc_controls_file"):
                    d["trial"][k] = str((ROOT / "subjects" / d["trial"][k]).resolve())
                d["trial"]["ik_file"] = str(ik)
                d["problem"] = str(ROOT / "problems" / "paper_tracking.yaml")
                p = work / f"{d['name']}.yaml"
                p.write_text(yaml.safe_dump(d, sort_keys=False))
                out[f"fact {mname}M+{iname}IK"] = p
    return out


def model_facts(subject: Path) -> dict:
    skel = build_model(load_subject(subject)).skeleton
    length = {k: float(np.linalg.norm(np.asarray(skel.joints[c][2])[:2])) for k, c in
              (("thigh", "knee_angle_l"), ("shank", "ankle_angle_l"), ("hip below pelvis", "hip_flexion_l"),
               ("lumbar above pelvis", "lumbar_extension"))}
    length["foot (ankle-MTP)"] = float(np.linalg.norm((np.asarray(skel.joints["mtp_angle_l"][2]) - skel.calcn_origin["l"])[:2]))
    mass = {"total": sum(s.mass for s in skel.segments.values()), "torso": skel.segments["torso"].mass,
            "pelvis": skel.segments["pelvis"].mass, "thigh": skel.segments["femur_l"].mass,
            "shank": skel.segments["tibia_l"].mass, "foot": skel.segments["calcn_l"].mass + skel.segments["toes_l"].mass}
    izz = {"torso Izz": float(skel.segments["torso"].inertia[2, 2]), "thigh Izz": float(skel.segments["femur_l"].inertia[2, 2])}
    return {"length_m": length, "mass_kg": mass, "inertia_kgm2": izz}


def solve_and_sweep(subject: Path, results: Path, overrides: list[str]) -> dict:
    t0 = time.perf_counter()
    sets = [a for o in overrides for a in ("--set", o)]
    proc = run("solve", subject, "--quiet", "--results", results, *sets)
    t_solve = time.perf_counter() - t0
    name = yaml.safe_load(subject.read_text())["name"]
    runs = sorted((results / name).iterdir(), key=lambda p: p.stat().st_mtime)
    folder = runs[-1]
    summary = json.loads((folder / "summary.json").read_text())
    sweep = {}
    if summary["status"] == "converged":
        run("sweep", folder, "--quiet")
        sweep = json.loads((folder / "sweep" / "sweep.json").read_text())
    ch = summary["errors"]["channels"]
    rot = {k: v["rmse"] for k, v in ch.items() if not k.startswith(("shear", "normal"))}
    worst = max(rot, key=rot.get)
    return {"status": summary["status"], "worst_rotation": (worst, rot[worst]),
            "rotation_rmse_all": summary["errors"]["summary"]["rotation_rmse_deg_all"],
            "grf_rmse": {k: ch[k]["rmse"] for k in ("shear_l", "normal_l", "shear_r", "normal_r")},
            "forward_max_rms_deg": summary["dynamic_consistency"]["max_rms_deg"],
            "cop_rmse_cm": 100 * summary["cop_error"][summary["leading_leg"]]["rmse_m"]
            if summary.get("cop_error") and summary["cop_error"].get(summary["leading_leg"]) else float("nan"),
            "belt_m_s": summary["belt_speed_m_s"], "critical_mu": sweep.get("critical_mu"),
            "slip_onset_mu": sweep.get("slip_onset_mu"), "solve_s": t_solve, "folder": str(folder),
            "exit": proc.returncode}


def table(rows: dict) -> str:
    names = list(rows)
    w = max(max(len(n) for n in names), 18) + 1
    first = rows[names[0]]
    lines = ["".ljust(28) + "".join(n.rjust(w) for n in names)]

    def line(label, fmt, get):
        vals = []
        for n in names:
            try:
                v = get(rows[n])
                vals.append((fmt.format(v) if v is not None else "-").rjust(w))
            except (KeyError, TypeError):
                vals.append("-".rjust(w))
        lines.append(label.ljust(28) + "".join(vals))

    for k in first["model"]["length_m"]:
        line(f"{k} [m]", "{:.4f}", lambda r, k=k: r["model"]["length_m"][k])
    for k in first["model"]["mass_kg"]:
        line(f"mass {k} [kg]", "{:.3f}", lambda r, k=k: r["model"]["mass_kg"][k])
    for k in first["model"]["inertia_kgm2"]:
        line(f"{k} [kg m2]", "{:.4f}", lambda r, k=k: r["model"]["inertia_kgm2"][k])
    line("status", "{}", lambda r: r["run"]["status"])
    line("worst rotation RMSE [deg]", "{}", lambda r: f"{r['run']['worst_rotation'][1]:.2f} "
         f"{r['run']['worst_rotation'][0].replace('_angle', '').replace('_flexion', '').replace('_extension', '')}")
    line("all rotations RMSE [deg]", "{:.2f}", lambda r: r["run"]["rotation_rmse_all"])
    for k in ("shear_l", "normal_l", "shear_r", "normal_r"):
        line(f"{k} RMSE [N]", "{:.1f}", lambda r, k=k: r["run"]["grf_rmse"][k])
    line("forward check worst [deg]", "{:.2f}", lambda r: r["run"]["forward_max_rms_deg"])
    line("leading CoP RMSE [cm]", "{:.1f}", lambda r: r["run"]["cop_rmse_cm"])
    line("belt speed [m/s]", "{:.3f}", lambda r: r["run"]["belt_m_s"])
    line("critical mu", "{}", lambda r: r["run"]["critical_mu"])
    line("slip-onset mu", "{}", lambda r: r["run"]["slip_onset_mu"])
    line("solve wall time [s]", "{:.0f}", lambda r: r["run"]["solve_s"])
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", default="", help="comma-separated case names to run (default all)")
    ap.add_argument("--factorial", action="store_true")
    ap.add_argument("--out", type=Path, default=Path("/tmp/slipocp-other-models"))
    ap.add_argument("--set", dest="overrides", action="append", default=[], help="problem/subject override for every solve")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    todo = cases(args.out, args.factorial)
    if args.cases:
        keep = [c.strip() for c in args.cases.split(",")]
        todo = {k: v for k, v in todo.items() if k in keep}
    rows = {}
    for name, subject in todo.items():
        print(f"... {name}: {subject}", flush=True)
        rows[name] = {"model": model_facts(subject), "run": solve_and_sweep(subject, args.out / "results", args.overrides)}
    (args.out / "other_models.json").write_text(json.dumps(rows, indent=1, default=str))
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
