"""``slipocp init``: a subject file from another lab's OpenSim model, IK and GRF files.

Why a generator and not a documented template: every choice it makes (which IK column is which
coordinate, which force plate is which foot, when the leading heel strikes, how fast the belt runs,
the body mass) is read from the files with the same code ``inspect`` and ``solve`` use, so a file it
writes is one those commands accept - it is checked by running the data pipeline on it before it is
written.  What it cannot decide from the files (two plates under one foot, no heel contact) it
refuses in one line, never guesses.

The YAML is written by templating text (pyyaml drops comments), in the style of
``subjects/opensim_subject01.yaml``: ``[data]`` = read from the files, ``[ours]`` = our choice.
"""
from __future__ import annotations

import json
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from slipocp.config import load_subject
from slipocp.conventions import FEET, REQUIRED_COORDINATES, SIDE_NAME, other
from slipocp.data import (
    COORDINATES,
    close_columns,
    detect_heel_contacts,
    extract_window,
    grf_columns_from_xml,
    load_trial,
    loading_follows_foot,
    loading_mismatch,
)
from slipocp.data.events import MAX_LOADING_LAG_S, MIN_LOADING_CORRELATION
from slipocp.errors import InputError
from slipocp.formats.files import atomic_write_text
from slipocp.formats.kinematics import (
    coordinate_columns,
    kinematics_to_si,
    select_columns,
)
from slipocp.formats.sto import read_sto
from slipocp.model.from_osim import from_osim
from slipocp.model.planar import assemble, foot_x_function
from slipocp.model.skeleton import stature_estimate
from slipocp.reports.text import init_text

#: the repository's paper problem file, which a generated subject points to
PROBLEM_FILE = Path(__file__).resolve().parents[2] / "problems" / "paper_tracking.yaml"
#: shoe of the shipped 1.80 m subject, per unit of the generic foot length (ankle-MTP) scale
_SHOE_PER_FOOT_SCALE = {"length_m": 0.29 / 1.0271, "ball_width_m": 0.100 / 1.0271, "heel_width_m": 0.070 / 1.0271}
#: the paper's subject-1 contact stiffness a1 and body mass: a1 is scaled by body weight
_PAPER_A1, _PAPER_MASS_KG = 1.44e6, 69.0
#: CoP within this distance [m] of one foot's heel, and this much closer to it than to the other,
#: decides which foot a force plate's contact belongs to
_FOOT_MARGIN_M = 0.05


@dataclass(frozen=True)
class Plates:
    """Column prefixes of the two feet's force and point vectors, and how they were decided."""

    force: dict
    point: dict
    how: str


def _safe_name(stem: str) -> str:
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", stem).lstrip(".") or "subject"
    return name[:64]


def _rel(path: Path, start: Path) -> str:
    """A path relative to the subject file's folder, YAML-quoted (a path may hold ': ' or '#')."""
    return _q(os.path.relpath(Path(path).resolve(), start.resolve()))


def _q(text: str) -> str:
    """A YAML double-quoted scalar (JSON's string syntax is valid YAML)."""
    return json.dumps(str(text))


def _plates_in(grf_table) -> list[tuple[str, str]]:
    """(force prefix, point prefix) pairs of a GRF table: ``<p>vx/vy/vz`` with ``<q>px/py/pz``, where q is
    p with its final ``v`` replaced by ``p`` (OpenSim's ``ground_force_v`` / ``ground_force_p``)."""
    cols = set(grf_table.columns)
    out = []
    for c in grf_table.columns:
        if c.endswith("vy") and c[:-1] + "x" in cols:
            force = c[:-1]
            point = force[:-1] + "p" if force.endswith("v") else None
            if point and point + "x" in cols and point + "y" in cols:
                out.append((force, point))
    return out


def _plates_by_heel(grf_table, ik_time, heel_x: dict, threshold: float, grf_file: Path) -> Plates:
    """Which plate is which foot when there is no ExternalLoads file: at each plate's heel contacts,
    its CoP lies under the foot that strikes - the foot whose heel (calcaneus) is nearest in x."""

    plates = _plates_in(grf_table)
    if len(plates) != 2:
        raise InputError(f"found {len(plates)} force/CoP column sets (<prefix>vx vy vz + px py pz), need exactly 2 "
                         "(one per foot): give --external-loads", grf_file)
    votes = {}
    for force, point in plates:
        fy = np.array(grf_table.column(force + "y"))
        cop = np.array(grf_table.column(point + "x"))
        score = {"l": 0, "r": 0}
        contacts = list(detect_heel_contacts(grf_table.time, fy, threshold))
        if fy[0] > threshold:  # a file that starts in stance: its first sample counts as a contact
            contacts.insert(0, float(grf_table.time[0]) - 0.02)
        for t in contacts:
            k = int(np.searchsorted(grf_table.time, t + 0.02))  # 20 ms in: the CoP is under the heel
            if k >= len(fy) or not (ik_time[0] <= grf_table.time[k] <= ik_time[-1]):
                continue
            d = {s: abs(cop[k] - float(np.interp(grf_table.time[k], ik_time, heel_x[s]))) for s in FEET}
            near, far = sorted(d, key=d.get)
            if d[far] - d[near] >= _FOOT_MARGIN_M:
                score[near] += 1
        votes[force] = score
    (fa, pa), (fb, pb) = plates
    a_left = votes[fa]["l"] - votes[fa]["r"]
    b_left = votes[fb]["l"] - votes[fb]["r"]
    if a_left > 0 > b_left:
        return Plates({"l": fa, "r": fb}, {"l": pa, "r": pb}, f"[data] the CoP of '{fa}' lies under the left heel "
                      f"at its contacts, '{fb}' under the right")
    if b_left > 0 > a_left:
        return Plates({"l": fb, "r": fa}, {"l": pb, "r": pa}, f"[data] the CoP of '{fb}' lies under the left heel "
                      f"at its contacts, '{fa}' under the right")
    raise InputError(f"cannot tell which force plate is which foot (CoP at heel contact vs heel position: {votes}); "
                     "give --external-loads", grf_file)


#: the IK file's time range must lie inside the GRF file's, up to this much [s] at either end
#: (a sample or two of a different rate); anything more is another trial, a cropped file or an offset
TIME_RANGE_TOLERANCE_S = 0.02


def _check_time_bases(ik_time: np.ndarray, grf_time: np.ndarray, ik: Path, grf: Path) -> None:
    """The force and motion files must share a time base: no unit mix-up (ms), and every IK sample
    inside the GRF file's range.  A GRF file shifted by half a stride still "shows" each plate under
    a foot - the other one - so this is checked before anything is decided from the data."""
    ik_span, grf_span = float(ik_time[-1] - ik_time[0]), float(grf_time[-1] - grf_time[0])
    if ik_span > 0 and grf_span > 50 * ik_span:
        raise InputError(f"time runs {grf_time[0]:g}-{grf_time[-1]:g}, {grf_span / ik_span:.0f} times the "
                         f"{ik_span:g} s of {ik.name}: milliseconds? (expected seconds)", grf, "time")
    if grf_span > 0 and ik_span > 50 * grf_span:
        raise InputError(f"time runs {ik_time[0]:g}-{ik_time[-1]:g}, {ik_span / grf_span:.0f} times the "
                         f"{grf_span:g} s of {grf.name}: milliseconds? (expected seconds)", ik, "time")
    tol = TIME_RANGE_TOLERANCE_S
    if ik_time[0] < grf_time[0] - tol or ik_time[-1] > grf_time[-1] + tol:
        raise InputError(f"covers {grf_time[0]:g}-{grf_time[-1]:g} s but {ik.name} runs {ik_time[0]:g}-"
                         f"{ik_time[-1]:g} s: the forces must cover every IK sample in the same time base "
                         "(another trial, a cropped file or a time offset? crop the IK file to the forces, or "
                         "shift the GRF times)", grf, "time")


def _check_plates_follow_feet(grf_table, force_of: dict, ik_time, heel_x: dict, threshold: float, grf: Path,
                              xml: Optional[Path]) -> None:
    """Each foot's plate must be loaded when that foot's motion says it stands (its heel moving back or
    standing still), within a few tens of ms: else the plates are swapped or the forces are out of step
    with the kinematics - the file would be written with a guess."""
    for side in FEET:
        fy = np.asarray(grf_table.column(force_of[side] + "y"), float)
        res = loading_follows_foot(ik_time, heel_x[side], grf_table.time, fy, threshold)
        other_res = loading_follows_foot(ik_time, heel_x[other(side)], grf_table.time, fy, threshold)
        swapped = np.isfinite(other_res["best"]) and other_res["corr0"] > res["corr0"] + 0.2
        if loading_mismatch(res) or swapped:
            source = f" (as {xml.name} maps it)" if xml is not None else ""
            raise InputError(
                f"the {SIDE_NAME[side]} foot's plate '{force_of[side]}'{source} is not loaded when the "
                f"{SIDE_NAME[side]} foot stands: its loading follows the {SIDE_NAME[side]} heel's motion with "
                f"correlation {res['corr0']:.2f} (best {res['best']:.2f} at {res['lag_s'] * 1000:+.0f} ms), the "
                f"{SIDE_NAME[other(side)]} heel's with {other_res['corr0']:.2f}; a plate under its foot gives > "
                f"{MIN_LOADING_CORRELATION:g} within {MAX_LOADING_LAG_S * 1000:.0f} ms - swapped plates, or forces "
                "out of step with the kinematics (a time offset)?", grf)


def _check_out(out: Path, force: bool) -> Path:
    """The output's folder, checked before any work: an existing folder, a special file or a file
    without --force is refused, and the folder must take a new file (trying is the only reliable
    test: permission bits say nothing for root, a read-only mount or /proc)."""
    if out.is_dir():
        raise InputError("is a folder, expected the name of the subject file to write", out, "--out")
    if out.exists() and not out.is_file():
        raise InputError("is not a regular file (a device, FIFO or socket)", out, "--out")
    if out.exists() and not force:
        raise InputError("exists: give --force to overwrite", out, "--out")
    out_dir = out.resolve().parent
    if not out_dir.is_dir():
        raise InputError("is not an existing folder" if not out_dir.exists() else "is a file, not a folder",
                         out_dir, "--out")
    try:
        with tempfile.TemporaryFile(dir=out_dir):
            pass
    except OSError as exc:
        raise InputError(f"cannot write a file here: {exc.strerror or exc}", out_dir, "--out") from None
    return out_dir


def _coordinate_map(ik_table, skel, ik_file: Path) -> tuple[dict, list]:
    """(our name -> IK column, for every column not labelled with our own name; our names found).
    Signs are not written: ``load_trial`` takes them from the model's joint axes, as here."""

    by_coord = coordinate_columns(ik_table)
    own = {ours: coord for ours, (_, coord) in skel.osim_coordinates.items()}
    found, mapping = [], {}
    for ours in COORDINATES:
        for cand in (own.get(ours), ours):
            if cand is not None and cand in by_coord:
                found.append(ours)
                if by_coord[cand] != ours:
                    mapping[ours] = by_coord[cand]
                break
    missing = [c for c in REQUIRED_COORDINATES if c not in found]
    if missing:
        raise InputError(f"no column for coordinate {missing[0]}" + close_columns(own.get(missing[0], missing[0]),
                                                                                      ik_table.columns)
                         + "; add it to trial.coordinate_map by hand", ik_file)
    return mapping, found


def render(*, name: str, osim: Path, ik: Path, grf: Path, xml: Optional[Path], plates: Optional[Plates], leg: str,
           mass_kg: float, stature_m: float, foot_scale: float, coordinate_map: dict, zero_filled: list,
           heel_note: str, belt_note: str, out_dir: Path, leg_note: str = "", signs: Optional[dict] = None,
           dropped: Optional[dict] = None) -> str:
    """The subject YAML text (comments included).  About 70 lines because it is a template: one line
    (with its comment) per field of the file, in the file's order."""
    side = SIDE_NAME[leg]
    shoe = {k: round(v * foot_scale, 3) for k, v in _SHOE_PER_FOOT_SCALE.items()}
    a1 = round(_PAPER_A1 * mass_kg / _PAPER_MASS_KG, -3)
    lines = [
        f"# Written by `slipocp init` from {osim.name}, {ik.name} and {grf.name}.",
        "# [data] = read from the trial's files; [ours] = our choice. Check with `slipocp inspect` before `solve`.",
        f"name: {name}",
        f"description: {name}, {side} leg leading (generated by slipocp init)",
        f"mass_kg: {mass_kg:.2f}            # [data] sum of the .osim body masses (another value scales every segment's mass)",
        f"# height_m: not needed with an .osim model (its lengths are the subject's; thigh + shank imply ~{stature_m:.2f} m)",
        f"leading_leg: {leg}           # {leg_note or '[ours] the slipping leg (the paper' + chr(39) + 's is the left one)'}",
        "",
        "model:",
        "  source: osim",
        f"  osim_file: {_rel(osim, out_dir)}",
        "",
        f"shoe:                    # [ours] the shipped 1.80 m subject's shoe scaled by foot length (x{foot_scale:.3f})",
        f"  length_m: {shoe['length_m']}",
        f"  ball_width_m: {shoe['ball_width_m']}",
        f"  heel_width_m: {shoe['heel_width_m']}",
        "",
        "contact:",
        "  a0: 0.0684",
        f"  a1: {a1:.1f}          # [ours] the paper's subject-1 value scaled by body weight ({mass_kg:.1f} / 69)",
        "  a2: 2.2",
        "  a3: -16000.0",
        "  a4: 0.8",
        "  a5: 1.5",
        "  a6: 3000.0",
        "  elements_per_foot: 89  # [ours] as the paper's subject 1 (2 cm)",
        "  spacing_m: 0.02",
        "",
        "passive:",
        "  model: anderson1999    # [published] Anderson (1999) passive joint moments, defaults of slipocp/model/passive.py",
        "",
        "trial:",
        f"  ik_file: {_rel(ik, out_dir)}",
        f"  grf_file: {_rel(grf, out_dir)}",
    ]
    if xml is not None:
        lines.append(f"  external_loads_file: {_rel(xml, out_dir)}   # [data] which GRF columns act on which foot")
    else:
        lines += [f"  grf_columns:            # {plates.how}",
                  f"    l: {{force: {_q(plates.force['l'])}, point: {_q(plates.point['l'])}}}",
                  f"    r: {{force: {_q(plates.force['r'])}, point: {_q(plates.point['r'])}}}"]
    if coordinate_map:
        lines.append("  coordinate_map:         # [data] our coordinate: the IK file's column (from the model's names)")
        lines += [f"    {k}: {_q(v)}" for k, v in coordinate_map.items()]
    else:
        lines.append("  # coordinate_map: not needed, the IK columns carry our coordinate names")
    flipped = [c for c, v in (signs or {}).items() if v < 0]
    if flipped:
        lines.append(f"  # [data] sign -1 from the model's joint axes (our angle = -1 x the column): {' '.join(flipped)}; "
                     "override with {name: <column>, sign: 1}")
    if zero_filled:
        lines.append(f"  # not in the IK file, taken as 0: {' '.join(zero_filled)}")
    if dropped:
        lines.append(f"  # [data] the model's coordinates the planar model has not ({len(dropped)}; "
                     "`slipocp inspect` shows their IK ranges):")
        by_why: dict = {}
        for c, why in dropped.items():
            by_why.setdefault(why, []).append(c)
        lines += [f"  #   {why}: {' '.join(cs)}" for why, cs in by_why.items()]
    lines += [
        f"  heel_contact_s: auto    # [data] {heel_note}",
        "  contact_threshold_N: 20.0",
        "  window_s: 0.19",
        "  truncate_s: 0.20",
        "  resample_hz: 100.0",
        f"  belt_speed_m_s: auto    # [data] {belt_note}",
        f"  note: {_q(f'Generated by slipocp init from {ik.name} and {grf.name}.')}",
        "",
        f"problem: {_rel(PROBLEM_FILE, out_dir)}",
        "",
    ]
    return "\n".join(lines)


def init_subject(osim: Path, ik: Path, grf: Path, external_loads: Optional[Path] = None, leg: Optional[str] = None,
                 out: Optional[Path] = None, force: bool = False) -> tuple[Path, dict]:
    """Write a subject YAML for these files and return (path, what was found).  ``leg`` None: the
    paper's left leg when its heel contact is usable, else the right one (said in the file)."""

    for what, p in (("--osim", osim), ("--ik", ik), ("--grf", grf), ("--external-loads", external_loads)):
        if p is not None and not Path(p).is_file():
            raise InputError("file not found", p, what)
    if leg is not None and leg not in FEET:
        raise InputError(f"must be l or r, got {leg!r}", field="--leg")
    osim, ik, grf = Path(osim), Path(ik), Path(grf)
    out = Path(out) if out is not None else Path(f"{_safe_name(osim.stem)}.yaml")
    out_dir = _check_out(out, force)
    skel = from_osim(osim)
    pm = assemble(skel)
    ik_table = read_sto(ik)
    mapping, found = _coordinate_map(ik_table, skel, ik)
    grf_table = read_sto(grf)
    ik_time = np.array(ik_table.time)
    _check_time_bases(ik_time, np.array(grf_table.time), ik, grf)
    labels = {ours: mapping.get(ours, ours) for ours in found}
    coords = kinematics_to_si(select_columns(ik_table, labels), found)
    coords = {c: skel.signs.get(c, 1.0) * v for c, v in coords.items()}
    coords.update({c: np.zeros_like(ik_table.time) for c in pm.coordinate_names if c not in coords})
    foot_x = foot_x_function(pm)
    heel_x = {s: foot_x(s, coords, ik_time) for s in FEET}
    plates = None
    if external_loads is None:
        plates = _plates_by_heel(grf_table, ik_time, heel_x, 20.0, grf)
        force_of = plates.force
    else:
        force_of = {side: cols.force for side, cols in grf_columns_from_xml(external_loads).items()}
    _check_plates_follow_feet(grf_table, force_of, ik_time, heel_x, 20.0, grf, external_loads)

    zero_filled = [c for c in COORDINATES if c not in found]
    mass = float(sum(seg.mass for seg in skel.segments.values()))
    text_args = dict(name=_safe_name(out.stem), osim=osim, ik=ik, grf=grf, xml=external_loads, plates=plates,
                     mass_kg=mass, stature_m=stature_estimate(skel), foot_scale=skel.length_scale,
                     coordinate_map=mapping, zero_filled=zero_filled, out_dir=out_dir,
                     signs={c: v for c, v in skel.signs.items() if c in found}, dropped=skel.dropped)
    # first pass with placeholders, run the pipeline on it, then write the file with what it found
    leg, leg_note, (subject, window) = _leading_leg(leg, text_args, out, foot_x)
    text_args.update(leg=leg, leg_note=leg_note)
    side = SIDE_NAME[leg]
    heel_note = f"{side} heel contact at {window.heel_contact_s:.4f} s"
    if any("already loaded at the first sample" in n for n in window.notes):
        heel_note += " (the file starts during loading response: t = 0 at its first sample)"
    others = [f"{x:.3f}" for x in window.heel_contacts[leg] if abs(x - window.heel_contact_s) > 1e-9]
    if others:
        heel_note += f"; its other contacts {', '.join(others)} s (pick one with trial.heel_contact: {{leg: {leg}, index: N}})"
    v = window.belt_speed_m_s
    belt_note = (f"{v:.3f} m/s estimated from the stance foot (treadmill)" if v != 0.0
                 else "0: the stance foot stands still in the lab (overground)")
    text = render(**text_args, heel_note=heel_note, belt_note=belt_note)
    _write(out, text, force)
    return out, {"heel_contact_s": window.heel_contact_s, "belt_speed_m_s": v, "leading_leg": leg,
                 "mass_kg": mass, "coordinate_map": mapping, "grf_columns": plates.force if plates else "external_loads",
                 "notes": list(window.notes), "leg_note": leg_note, "dropped": dict(skel.dropped),
                 "flipped": [c for c, v in text_args["signs"].items() if v < 0]}


def _leading_leg(leg: Optional[str], text_args: dict, out: Path, foot_x):
    """(leg, its comment, (subject, window)): the given leg, or the paper's left one when its heel contact
    is usable, else the right one; neither: the left leg's error, saying the right has none either."""
    if leg is not None:
        return leg, "", _check(dict(text_args, leg=leg), out, foot_x)
    try:
        return "l", "", _check(dict(text_args, leg="l"), out, foot_x)
    except InputError as left:
        try:
            checked = _check(dict(text_args, leg="r"), out, foot_x)
        except InputError:
            raise InputError(f"{left} (the right foot has no usable heel contact either)") from None
        why = str(left).split(": ", 1)[-1]
        return "r", f"[data] the right leg: the left one cannot lead ({_short(why, 160)})", checked


def _short(text: str, n: int) -> str:
    return text if len(text) <= n else text[:n - 3] + "..."


def _check(text_args: dict, out: Path, foot_x):
    """Load a draft as ``inspect`` would.  The draft lives in a temporary folder (nothing is written
    beside the output before the real file) with its paths relative to that folder; a fault it shows
    names the file to be written (the temporary draft is gone when the message is read)."""
    with tempfile.TemporaryDirectory(prefix="slipocp-init-") as tmp:
        draft = Path(tmp) / out.name
        draft.write_text(render(**dict(text_args, out_dir=Path(tmp)), heel_note="", belt_note=""))
        try:
            subject = load_subject(draft)
            trial = load_trial(subject, foot_x)
            return subject, extract_window(trial, subject, foot_x)
        except InputError as exc:
            if exc.path is not None and Path(exc.path) == draft:
                raise InputError(exc.message, f"{out} (not written)", exc.field) from None
            raise


def _write(out: Path, text: str, force: bool) -> None:
    """Write atomically, with the umask's permissions; without ``force`` never replace a file (also
    one created meanwhile)."""
    atomic_write_text(out, text, overwrite=force, fsync=True)


def main(args) -> int:

    out, found = init_subject(args.osim, args.ik, args.grf, args.external_loads, args.leg, args.out, args.force)
    print(init_text(out, found))
    return 0
