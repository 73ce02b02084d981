"""Command line: parse, call the pipeline, print, exit codes.

Exit codes: 0 success / converged, 1 solver failed (results still saved, status 'failed'),
2 bad input (one line on stderr, no traceback), 130 interrupted.

argparse (standard library) is enough for a handful of sub-commands with ``--help`` text and
keeps the dependency list short.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .errors import InputError

EPILOG = """\
typical session:
  slipocp inspect subjects/subject1.yaml      check the trial before a long solve
  slipocp solve subjects/subject1.yaml        dry tracking (collocation + IPOPT)
  slipocp model subjects/subject1.yaml --urdf out.urdf   export the model
"""


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("subject", type=Path, help="subject YAML file (e.g. subjects/subject1.yaml)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one value of the problem (or subject.* of the subject) file, "
                        "e.g. --set mesh.intervals=50 --set contact.elements_per_foot=15; repeatable")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="slipocp",
        description="Passive slip simulations after heel contact (Mahboobin, Cham & Piazza 2010): "
                    "subject-specific planar gait model, Neptune foot-floor contact, dry tracking by "
                    "direct collocation + IPOPT or particle swarm, and friction sweeps.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    from . import __version__

    parser.add_argument("--version", action="version", version=f"slipocp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("model", help="build the subject's Pinocchio model; print it, export URDF",
                       description="Build the planar 10-segment, 12-DOF model of a subject file and print "
                                   "its segments; optionally write a URDF that pinocchio.buildModelFromUrdf "
                                   "loads back (set gravity to -y after loading, see README).")
    p.add_argument("subject", type=Path, help="subject YAML file")
    p.add_argument("--urdf", type=Path, help="write the model as URDF to this path")
    p.add_argument("--force", action="store_true", help="overwrite an existing URDF file")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_model)
    return parser


# ------------------------------------------------------------------------------------ commands
def cmd_model(args) -> int:
    from .config import load_subject
    from .model import build_model, write_urdf

    subject = load_subject(args.subject, check_files=False)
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
    if args.urdf:
        summary["urdf"] = str(write_urdf(pm, args.urdf, overwrite=args.force))
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{subject.name}: {summary['source']}")
        print(f"  {m.nq} DOF: {' '.join(summary['coordinates'])}")
        print(f"  total mass {pm.total_mass:.2f} kg")
        for name, s in summary["segments"].items():
            print(f"  {name:8s} {s['mass_kg']:7.3f} kg  COM ({s['com_m'][0]:+.4f}, {s['com_m'][1]:+.4f}) m")
        for name, val in summary["lengths_m"].items():
            print(f"  {name:22s} {val:.4f} m")
        if args.urdf:
            print(f"  URDF written to {summary['urdf']}")
    return 0


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
