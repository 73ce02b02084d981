"""`slipocp model`: build the subject's planar 12-DOF Pinocchio model, describe it, export URDF / OpenSim .osim."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

from slipocp.config import load_subject, split_overrides
from slipocp.errors import InputError
from slipocp.model.contact import foot_contacts
from slipocp.model.planar import build_model
from slipocp.model.to_osim import write_osim
from slipocp.model.urdf import write_urdf
from slipocp.reports.text import model_text


def model_summary(subject_file, urdf: Optional[Path] = None, force: bool = False, osim: Optional[Path] = None,
                  overrides: Optional[list[str]] = None) -> dict:
    """Segments (mass, COM), coordinates, total mass and leg lengths; writes the URDF / .osim when asked.
    ``overrides`` are ``--set`` items of the subject file (the model needs no problem file)."""
    subj, prob = split_overrides(overrides)
    if prob:
        raise InputError(f"--set {prob[0].split('=', 1)[0]}: `slipocp model` takes subject fields only "
                         "(e.g. mass_kg, height_m, contact.*, shoe.*)", subject_file)
    subject = load_subject(subject_file, subj, check_files=False)
    pm = build_model(subject)
    m = pm.model
    summary = {
        "subject": subject.name,
        "source": pm.skeleton.source,
        "nq": m.nq,
        "coordinates": list(pm.coordinate_names),
        "total_mass_kg": pm.total_mass,
        "segments": {name: {"mass_kg": float(m.inertias[pm.joint_of[name]].mass),
                            "com_m": [float(x) for x in m.inertias[pm.joint_of[name]].lever[:2]]}
                     for name in ("torso", "pelvis", "femur_r", "tibia_r", "calcn_r", "toes_r",
                                  "femur_l", "tibia_l", "calcn_l", "toes_l")},
        "lengths_m": {
            "thigh (hip-knee)": float(abs(pm.skeleton.joints["knee_angle_r"][2][1])),
            "shank (knee-ankle)": float(abs(pm.skeleton.joints["ankle_angle_r"][2][1])),
            "rear-foot (ankle-MTP)": float(abs(pm.mtp_location["r"][0])),
        },
    }
    if urdf:
        summary["urdf"] = str(write_urdf(pm, urdf, overwrite=force))
    if osim:

        feet = foot_contacts(pm, subject.shoe, subject.contact)
        summary["osim"] = str(write_osim(pm, osim, feet=feet, overwrite=force))
    return summary


def main(args) -> int:
    summary = model_summary(args.subject, args.urdf, args.force, args.osim, args.overrides)
    print(json.dumps(summary, indent=2) if args.json else model_text(summary))
    return 0
