"""What a muscle-driven run folder holds (issue 27), ``<dry run>/muscles[-n]/`` beside the torque-driven
dry run it started from: ``config.yaml`` (the resolved subject and problem, ``actuation: muscles``),
``solution.npz`` (the arrays a muscle sweep replays), ``excitations.sto`` (the control nodes as an
OpenSim controls file: one column per muscle, then the joint moments), ``activations.sto``,
``muscle_forces.sto``, ``kinematics.mot``, ``forward_dry.mot`` (the verdict's excitation replay),
the figures, and summary.json (written last by the caller); read back by :func:`load_muscle_run`.
"""
from __future__ import annotations

import json
import sys
import zipfile
import zlib
from pathlib import Path
from typing import Optional

import numpy as np
import yaml

from slipocp.config import Problem, Subject
from slipocp.config.provenance import software_versions
from slipocp.conventions import SIDE_NAME, TRANSLATIONS
from slipocp.errors import InputError
from slipocp.formats.sto import write_sto
from slipocp.reports import muscles as muscle_reports
from slipocp.results.folder import PartialDir, _jsonable
from slipocp.results.load import read_run_config

#: arrays every muscle solution.npz holds (and their checks in :func:`load_muscle_run`)
NEEDED = ("actuated", "muscles", "t_nodes", "e", "u", "q0", "v0", "muscle_state0", "t", "q", "v", "grf", "act")


def write_config(folder: PartialDir, config: dict, torque_run: Path) -> None:
    doc = {"software": software_versions(), "seed": None, "command": sys.argv, "torque_run": str(torque_run),
           **config}
    folder.file("config.yaml").write_text(yaml.safe_dump(_jsonable(doc), sort_keys=False))


def write_muscle_run(folder: PartialDir, prep, tracked, cmc: Optional[dict]) -> None:
    """Files and figures of a muscle-driven dry run (summary.json is the caller's, last)."""
    sol, plant, s, w = tracked.sol, tracked.plant, prep.subject, prep.window
    names = plant.pm.coordinate_names
    angles = [n for n in names if n not in TRANSLATIONS]
    note = [f"slipocp muscle-driven dry tracking of {s.name} ({plant.nm} muscles of {Path(plant.osim_file).name}, "
            f"De Groote 2016 curves, {plant.cfg.tendon} tendon); t = 0 at {SIDE_NAME[s.leading_leg]} heel contact "
            f"({w.heel_contact_s:.4f} s)"]
    arrays = {"actuated": np.array(plant.actuated), "muscles": np.array(plant.muscles.names),
              "reserve_joints": np.array(plant.reserve_joints), "t_nodes": sol.t_nodes, "e": sol.e, "u": sol.u,
              "q0": sol.q0, "v0": sol.v0, "muscle_state0": sol.muscle_state0, "t": sol.t, "q": sol.q, "v": sol.v,
              "grf": sol.grf, "act": sol.act, "t_dyn": sol.t_dyn, "forces": sol.forces, "tau_muscles": sol.tau_muscles,
              "lt": sol.lt, "vt": sol.vt}
    if sol.ft is not None:
        arrays["ft"] = sol.ft
    np.savez(folder.file("solution.npz"), **arrays)
    controls = {m: sol.e[k] for k, m in enumerate(plant.muscles.names)}
    controls.update({f"{j}_{'reserve' if j in plant.reserve_joints else 'moment'}": sol.u[k]
                     for k, j in enumerate(plant.actuated)})
    write_sto(folder.file("excitations.sto"), sol.t_nodes, controls, name="controls", in_degrees=False,
              comments=note + ["excitation nodes (0-1) and joint moments [N m], linear interpolation in between"])
    write_sto(folder.file("activations.sto"), sol.t, {m: sol.act[k] for k, m in enumerate(plant.muscles.names)},
              name="activations", in_degrees=False, comments=note + ["activations at the collocation points"])
    write_sto(folder.file("muscle_forces.sto"), sol.t_dyn, {m: sol.forces[k] for k, m in enumerate(plant.muscles.names)},
              name="muscle_forces", in_degrees=False, comments=note + ["tendon forces [N] at the dynamics points"])
    write_sto(folder.file("kinematics.mot"), sol.t, {n: sol.q[plant.idx(n)] for n in names}, name="kinematics",
              in_degrees=True, angle_columns=angles, comments=note)
    fwd = tracked.check.get("forward")
    if fwd is not None and fwd.success:
        write_sto(folder.file("forward_dry.mot"), fwd.t, {n: fwd.q[plant.idx(n)] for n in names}, name="forward_dry",
                  in_degrees=True, angle_columns=angles,
                  comments=note + ["excitation replay: activation + contraction dynamics, exact contact, mu = 1"])
    if cmc is not None:
        muscle_reports.cmc_figure(folder.file("figures/excitations_vs_cmc.png"), cmc["t"], cmc["series"],
                                  list(plant.muscles.names), cmc["muscles"], title=f"{s.name}: excitations vs OpenSim CMC")
    comp = tracked.comparison
    muscle_reports.net_moments_figure(folder.file("figures/net_moments.png"), comp, title=f"{s.name}: net joint moments")


def is_muscle_run(folder: Path) -> bool:
    """Whether ``folder`` is a muscle-driven run (its summary.json says so)."""
    try:
        return json.loads((Path(folder) / "summary.json").read_bytes()).get("kind") == "muscle_dry_tracking"
    except (OSError, ValueError, AttributeError):
        return False


def load_muscle_run(folder: Path) -> tuple[Subject, Problem, dict, dict]:
    """The resolved subject and problem of a muscle-driven run, its solution arrays and summary; a
    damaged folder is an InputError naming the file."""
    folder = Path(folder)
    path = folder / "config.yaml"
    if not path.is_file():
        raise InputError("not a muscle-driven run folder (no config.yaml)", folder)
    subject, problem = read_run_config(path)
    if problem.actuation != "muscles":
        raise InputError("the run is not muscle-driven (problem.actuation is not 'muscles')", path, "actuation")
    npz = folder / "solution.npz"
    try:
        with np.load(npz, allow_pickle=False) as z:
            sol = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error):
        raise InputError("not a readable numpy .npz archive (damaged run folder?)", npz) from None
    missing = [k for k in NEEDED if k not in sol]
    if missing:
        raise InputError(f"missing arrays {', '.join(missing)}", npz)
    nm, m = sol["muscles"].size, sol["t_nodes"].size
    if sol["e"].shape != (nm, m) or sol["u"].shape != (sol["actuated"].size, m):
        raise InputError(f"arrays 'e' {sol['e'].shape} / 'u' {sol['u'].shape} do not match {nm} muscles x {m} nodes",
                         npz)
    for k in NEEDED[2:]:
        if not np.all(np.isfinite(sol[k])):
            raise InputError(f"array '{k}' is not all finite numbers", npz)
    try:
        summary = json.loads((folder / "summary.json").read_bytes())
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read summary: {exc}", folder / "summary.json") from None
    return subject, problem, sol, summary
