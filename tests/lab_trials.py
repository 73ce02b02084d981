"""Other labs' trials made from the shared ones, for the issue-28 tests and benchmarks/other_models.py.

:func:`rajagopal_trial` writes what a lab using the Rajagopal et al. (2016) full-body model would
have for the subject01 walk: the model scaled to subject01's segment lengths and mass (per-segment
factors, as OpenSim's Scale tool applies them), and an OpenSim 4 IK file of that model - every one of
its 39 coordinates as ``/jointset/<joint>/<coordinate>/value`` in radians, the sagittal angles taken
from the planar subject01 IK with the sign each Rajagopal coordinate has (knee flexion positive:
``knee_angle`` flipped) and corrected so that the model's poses project onto the planar motion, the
rest at 0.  The GRF files are the subject01 ones.  Because the motion
and the segment lengths are subject01's, the data pipeline must give the same numbers as on the
planar trial: a known answer for reading a rotated-frame, flexion-positive model.

Why scaled: the generic Rajagopal model is 7 cm shorter in the leg than subject01; driven by
subject01's pelvis height its feet would float above the plate.  A lab runs IK on a model scaled to
its subject, so the scaled model is the realistic case (``scale=False`` gives the generic one).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from slipocp.formats.osim import read_osim
from slipocp.formats.sto import read_sto, write_sto
from slipocp.model.from_osim import from_osim
from slipocp.model.projection import project

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
SUBJECT01 = SHARED / "opensim_subject01"
GAIT2354 = SHARED / "opensim_gait2354_walk1"
RAJAGOPAL = SHARED / "rajagopal2016" / "Rajagopal2016.osim"


#: our coordinate -> (Rajagopal joint, its coordinate, sign: ours = sign x theirs), from the model's
#: README and XML (written out here, not read by the code under test: the test's independent answer)
RAJAGOPAL_COORDINATES = {"pelvis_tilt": ("ground_pelvis", "pelvis_tilt", 1), "pelvis_tx": ("ground_pelvis", "pelvis_tx", 1),
                         "pelvis_ty": ("ground_pelvis", "pelvis_ty", 1), "lumbar_extension": ("back", "lumbar_extension", 1)}
for _s in ("r", "l"):
    RAJAGOPAL_COORDINATES.update({f"hip_flexion_{_s}": (f"hip_{_s}", f"hip_flexion_{_s}", 1),
                                  f"knee_angle_{_s}": (f"walker_knee_{_s}", f"knee_angle_{_s}", -1),
                                  f"ankle_angle_{_s}": (f"ankle_{_s}", f"ankle_angle_{_s}", 1)})


def _length(skel, coord: str) -> float:
    return float(np.linalg.norm(np.asarray(skel.joints[coord][2])[:2]))


def segment_scales(target_osim: Path, source_osim: Path) -> dict[str, float]:
    """OpenSim body -> length factor taking ``source``'s planar lengths to ``target``'s: femur by
    hip-knee, tibia by knee-ankle, the foot (talus, calcn, toes) by ankle-MTP, the pelvis by its hip
    centre, the torso and arms by the height of the torso body's own COM above the lumbar joint."""
    target, source = from_osim(target_osim), from_osim(source_osim)
    torso = float(read_osim(target_osim).bodies["torso"].com[1] / read_osim(source_osim).bodies["torso"].com[1])
    out = {"pelvis": _length(target, "hip_flexion_r") / _length(source, "hip_flexion_r"), "torso": torso}
    for s in ("r", "l"):
        out[f"femur_{s}"] = out[f"patella_{s}"] = _length(target, f"knee_angle_{s}") / _length(source, f"knee_angle_{s}")
        out[f"tibia_{s}"] = _length(target, f"ankle_angle_{s}") / _length(source, f"ankle_angle_{s}")
        foot = target.length_scale / source.length_scale
        for b in ("talus", "calcn", "toes"):
            out[f"{b}_{s}"] = foot
        for b in ("humerus", "ulna", "radius", "hand"):
            out[f"{b}_{s}"] = out["torso"]
    return out


def scale_osim(src: Path, dst: Path, scales: dict[str, float], mass_kg: float) -> Path:
    """A copy of ``src`` with each body's lengths (its offset frames' translations, COM, the knee's
    translation functions in the femur) x its factor, masses x mass_kg / total, inertias x mass
    factor x length factor^2: OpenSim's Scale tool with given factors ("preserve mass distribution")."""
    tree = ET.parse(src)
    root = tree.getroot()
    total = sum(float(b.findtext("mass")) for b in root.iter("Body"))
    km = mass_kg / total
    for b in root.iter("Body"):
        k = scales.get(b.get("name"), 1.0)
        b.find("mass").text = repr(float(b.findtext("mass")) * km)
        com = np.array(b.findtext("mass_center").split(), float) * k
        b.find("mass_center").text = " ".join(repr(float(v)) for v in com)
        inertia = np.array(b.findtext("inertia").split(), float) * km * k ** 2
        b.find("inertia").text = " ".join(repr(float(v)) for v in inertia)
    for j in root.find(".//JointSet/objects"):
        for f in j.iter("PhysicalOffsetFrame"):
            body = (f.findtext("socket_parent") or "").split("/")[-1]
            k = scales.get(body, 1.0)
            t = np.array(f.findtext("translation").split(), float) * k
            f.find("translation").text = " ".join(repr(float(v)) for v in t)
        parent = next((f for f in j.iter("PhysicalOffsetFrame") if f.get("name") == j.findtext("socket_parent_frame")), None)
        k = scales.get((parent.findtext("socket_parent") or "").split("/")[-1], 1.0) if parent is not None else 1.0
        for ax in j.iter("TransformAxis"):
            if not (ax.get("name") or "").startswith("translation"):
                continue
            for fn in ax.iter():
                if fn.tag in ("SimmSpline", "NaturalCubicSpline", "PiecewiseLinearFunction"):
                    y = np.array(fn.findtext("y").split(), float) * k
                    fn.find("y").text = " ".join(repr(float(v)) for v in y)
                elif fn.tag == "Constant":
                    fn.find("value").text = repr(float(fn.findtext("value")) * k)
    tree.write(dst, encoding="UTF-8", xml_declaration=True)
    return Path(dst)


def rajagopal_trial(out: Path, scale: bool = True, consistent: bool = True) -> dict[str, Path]:
    """Write the Rajagopal-model trial of subject01 into ``out`` (module docstring); its paths.

    ``consistent``: the sagittal coordinates are corrected (fixed-point iteration, to 1e-6 rad) until the
    Rajagopal poses, projected on the sagittal plane (:func:`slipocp.model.projection.project`, what the
    data pipeline does with a 3-D IK), give back the planar IK's angles - as an IK of the same markers with
    this model would: its walker knee turns the shank out of the plane as it flexes, so the planar angles
    written into its coordinates as they are describe a slightly different sagittal motion (up to 1.6 deg
    at 58 deg of knee flexion)."""
    out.mkdir(parents=True, exist_ok=True)
    planar = from_osim(SUBJECT01 / "subject01.osim")
    model = out / "rajagopal_subject01.osim"
    if scale:
        mass = sum(seg.mass for seg in planar.segments.values())
        scale_osim(RAJAGOPAL, model, segment_scales(SUBJECT01 / "subject01.osim", RAJAGOPAL), mass)
    else:
        model.write_bytes(RAJAGOPAL.read_bytes())
    doc = read_osim(model)
    ik = read_sto(SUBJECT01 / "subject01_walk_IK.mot")
    t = np.array(ik.time)
    columns = {}
    for name, c in doc.coordinates.items():
        columns[f"/jointset/{c.joint}/{name}/value"] = np.full(t.shape, c.default if c.locked else 0.0)
    target = {}
    for ours, (joint, coord, sign) in RAJAGOPAL_COORDINATES.items():
        v = np.array(ik.column(ours), float)
        target[ours] = v if ours in ("pelvis_tx", "pelvis_ty") else np.deg2rad(v)
        columns[f"/jointset/{joint}/{coord}/value"] = sign * target[ours]
    if consistent:
        values = {coord: columns[f"/jointset/{joint}/{coord}/value"] for joint, coord, _ in RAJAGOPAL_COORDINATES.values()}
        for _ in range(20):
            planar = project(doc, values).coordinates
            miss = {ours: target[ours] - planar[ours] for ours in RAJAGOPAL_COORDINATES}
            for ours, (joint, coord, sign) in RAJAGOPAL_COORDINATES.items():
                values[coord] = values[coord] + sign * miss[ours]
            if max(float(np.max(np.abs(m))) for m in miss.values()) < 1e-6:
                break
        for joint, coord, _ in RAJAGOPAL_COORDINATES.values():
            columns[f"/jointset/{joint}/{coord}/value"] = values[coord]
    ik_file = write_sto(out / "rajagopal_subject01_ik.mot", t, columns, name="IKResults", in_degrees=False,
                        comments=["subject01 walk (planar IK) on the Rajagopal 2016 model's coordinates"],
                        overwrite=True)
    grf, xml = out / "subject01_walk_grf.mot", out / "subject01_walk_grf.xml"
    grf.write_bytes((SUBJECT01 / "subject01_walk_grf.mot").read_bytes())
    xml.write_bytes((SUBJECT01 / "subject01_walk_grf.xml").read_bytes())
    return {"osim": model, "ik": ik_file, "grf": grf, "external_loads": xml}
