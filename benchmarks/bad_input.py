"""Battery of bad inputs (issue 11): each case runs the CLI (``python -m slipocp``) in a fresh copy of
subject 1 in a temporary folder and is judged by what a user sees.

    python benchmarks/bad_input.py [--only SUBSTRING] [--keep]

Every case is bad input, so the expected outcome is exit code 2 with one short line on stderr
(``error: <file>: field '<f>': ...``).  A case is

* ``clean``       exit 2, one line of at most 1000 characters, no traceback;
* ``traceback``   a Python traceback on stderr (whatever the exit code);
* ``silent``      exit 0: the bad input was accepted (a wrong result or a run that fails later);
* ``other``       anything else (exit 1 - e.g. a solver failure caused by the input -, several lines,
                  or a single line too long to read).

Only cheap commands are used (``model``, ``inspect``, argument validation, ``sweep`` on fake run
folders that fail while loading); the ``solve`` cases must be refused before any optimisation.
The cases marked ``api`` (.sto round trips, part 9) call the library through ``python -c``: there
the expected outcome is exit 0 with ``ok`` printed (the comment read back as written, up to the
writer's documented whitespace normalisation) or a one-line InputError, both ``clean``.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
MAX_LINE = 1000


# ----------------------------------------------------------------------------------------- fixtures
def subject_copy(folder: Path, mutate=None, mutate_ik=None, raw_text=None) -> Path:
    """subject1.yaml + its data + the problem file copied into ``folder``; optional mutations."""
    folder.mkdir(parents=True, exist_ok=True)
    data = yaml.safe_load((ROOT / "subjects" / "subject1.yaml").read_text())
    (folder / "data").mkdir(exist_ok=True)
    for key in ("ik_file", "grf_file"):
        src = ROOT / "subjects" / data["trial"][key]
        text = src.read_text()
        if key == "ik_file" and mutate_ik:
            text = mutate_ik(text)
        (folder / data["trial"][key]).write_text(text)
    shutil.copy(ROOT / "problems" / "paper_tracking.yaml", folder / "problem.yaml")
    data["problem"] = "problem.yaml"
    if mutate:
        mutate(data)
    path = folder / "subject.yaml"
    path.write_text(raw_text(yaml.safe_dump(data)) if raw_text else yaml.safe_dump(data))
    return path


def ik_to_radians(text: str) -> str:
    """Angles converted to radians, header left at inDegrees=yes (the silent-wrong case)."""
    lines = text.split("\n")
    i = lines.index("endheader")
    cols = lines[i + 1].split("\t")
    angle = [j for j, c in enumerate(cols) if c not in ("time", "pelvis_tx", "pelvis_ty")]
    for k in range(i + 2, len(lines)):
        if lines[k].strip():
            cells = lines[k].split("\t")
            for j in angle:
                cells[j] = repr(float(np.deg2rad(float(cells[j]))))
            lines[k] = "\t".join(cells)
    return "\n".join(lines)


def billion_laughs(levels: int, width: int = 9) -> str:
    out = ['l0: &l0 "lol"']
    for k in range(1, levels + 1):
        out.append(f"l{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * width) + "]")
    return "\n".join(out) + "\n"


def fake_run(folder: Path) -> Path:
    """A run folder that looks finished (config.yaml, solution.npz, summary.json) - to be damaged."""
    sys.path.insert(0, str(ROOT))
    from slipocp.config import load_run_config, resolved_config

    folder.mkdir(parents=True)
    subject, problem = load_run_config(ROOT / "subjects" / "subject1.yaml")
    (folder / "config.yaml").write_text(yaml.safe_dump(resolved_config(subject, problem)))
    m, nq = 20, 12
    np.savez(folder / "solution.npz", method="ipopt", actuated=np.array(problem.controls.joints),
             t_nodes=np.linspace(0, 0.19, m), u=np.zeros((7, m)), q0=np.zeros(nq), v0=np.zeros(nq),
             t=np.linspace(0, 0.19, 5), q=np.zeros((nq, 5)), v=np.zeros((nq, 5)), grf=np.zeros((4, 5)))
    (folder / "summary.json").write_text(json.dumps({"status": "converged", "peak_rcof": {}}))
    return folder


# ----------------------------------------------------------------------------------------- cases
def cases(tmp: Path) -> list[tuple[str, str, list[str]]]:
    """(part, name, argv) with argv after ``python -m slipocp``; built lazily in ``tmp``."""
    out: list[tuple[str, str, list[str]]] = []
    n = [0]

    def d() -> Path:
        n[0] += 1
        return tmp / f"c{n[0]:02d}"

    def inspect_set(part, name, *sets):
        out.append((part, name, ["inspect", str(subject_copy(d())), *[a for s in sets for a in ("--set", s)]]))

    # --- part 4: silent wrong results
    out.append(("4", "IK in radians flagged inDegrees=yes",
                ["inspect", str(subject_copy(d(), mutate_ik=ik_to_radians))]))
    out.append(("4", "IK in degrees flagged inDegrees=no",
                ["inspect", str(subject_copy(d(), mutate_ik=lambda t: t.replace("inDegrees=yes", "inDegrees=no")))]))
    inspect_set("4", "grf_weight key typo sheer_l", "tracking.grf_weight.sheer_l=4")
    inspect_set("4", "rotation_weight unknown key", "tracking.rotation_weight.knee_l=2")
    inspect_set("4", "elements_per_foot=true (bool)", "contact.elements_per_foot=true")
    inspect_set("4", "controls.nodes=true (bool)", "controls.nodes=true")
    inspect_set("4", "contact.a1=true (bool)", "contact.a1=true")
    inspect_set("4", "kinematics_cutoff_hz=-5", "trial.kinematics_cutoff_hz=-5")
    inspect_set("4", "grf_cutoff_hz=0", "trial.grf_cutoff_hz=0")

    # --- part 5: tracebacks / exit 1
    folder = d()
    folder.mkdir(parents=True)
    out.append(("5", "subject file is a directory", ["model", str(folder)]))
    binary = d()
    binary.mkdir(parents=True)
    (binary / "s.yaml").write_bytes(bytes(range(256)) * 4)
    out.append(("5", "subject file is binary", ["model", str(binary / "s.yaml")]))
    out.append(("5", "problem file is a directory",
                ["inspect", str(subject_copy(d(), mutate=lambda s: s.update(problem=".")))]))
    inspect_set("5", "--set subject=3", "subject=3")
    inspect_set("5", "--set contact=3", "contact=3")
    inspect_set("5", "--set tracking=3", "tracking=3")
    inspect_set("5", "--set trial.ik_file.x=1", "trial.ik_file.x=1")
    for key in ("contact.a0=.nan", "contact.a1=.inf", "contact.a3=.nan", "contact.a6=.inf",
                "contact.floor_height_m=.nan", "contact.floor_height_m=.inf", "trial.belt_speed_m_s=.nan",
                "trial.kinematics_cutoff_hz=.nan", "trial.grf_cutoff_hz=.inf", "subject.mass_kg=.nan",
                "passive.mtp_rest_angle_deg=.inf", "tracking.rotation_weight.knee_angle_l=.nan",
                "ipopt.tol=.inf", "trial.heel_contact_s=.nan", "slip.mu_step=.nan"):
        inspect_set("5", f"non-finite {key}", key)
    inspect_set("5", "tracking.rotations unknown joint", "tracking.rotations=[knee_l]")
    inspect_set("5", "controls.joints unknown joint", "controls.joints=[knee_l]")
    inspect_set("5", "controls.joints pelvis (not actuated)", "controls.joints=[pelvis_tx]")
    inspect_set("5", "initial_state.fit unknown joint", "initial_state.fit=[foo]")
    res = d()
    out.append(("5", "ipopt.linear_solver=ma57 (solve)",
                ["solve", str(subject_copy(d())), "--quiet", "--results", str(res),
                 "--set", "ipopt.linear_solver=ma57", "--set", "ipopt.max_iter=5", "--set", "mesh.intervals=10"]))
    afile = d()
    afile.mkdir(parents=True)
    (afile / "f").write_text("x")
    out.append(("5", "--results is a file (solve)",
                ["solve", str(subject_copy(d())), "--quiet", "--results", str(afile / "f"),
                 "--set", "ipopt.max_iter=1", "--set", "mesh.intervals=10"]))
    out.append(("5", "--urdf unwritable /proc/x.urdf",
                ["model", str(ROOT / "subjects" / "subject1.yaml"), "--urdf", "/proc/x.urdf"]))
    out.append(("5", "--urdf in a file's folder",
                ["model", str(ROOT / "subjects" / "subject1.yaml"), "--urdf", str(afile / "f" / "x.urdf")]))
    inspect_set("5", "contact.a2=-1 (exponent)", "contact.a2=-1")
    inspect_set("5", "contact.a4=-0.8 (exponent)", "contact.a4=-0.8")
    inspect_set("5", "contact.a5=0 (exponent)", "contact.a5=0")
    inspect_set("5", "contact.a0=0", "contact.a0=0")
    inspect_set("5", "contact.a3=+16000 (adds energy)", "contact.a3=16000")
    inspect_set("5", "passive.knee_range_deg reversed", "passive.knee_range_deg=[10,-120]")
    inspect_set("5", "passive.knee_range_deg equal", "passive.knee_range_deg=[0,0]")

    # damaged run folders given to sweep
    def sweep_case(name, damage):
        folder = fake_run(d() / "run")
        damage(folder)
        out.append(("5", f"sweep: {name}", ["sweep", str(folder), "--quiet", "--mu", "0.5"]))

    sweep_case("config.yaml missing", lambda f: (f / "config.yaml").unlink())
    sweep_case("config.yaml garbled", lambda f: (f / "config.yaml").write_text("subject: [\n"))
    sweep_case("config.yaml binary", lambda f: (f / "config.yaml").write_bytes(b"\xff\xfe\x00" * 50))
    sweep_case("config.yaml a list", lambda f: (f / "config.yaml").write_text("- 1\n- 2\n"))
    sweep_case("config.yaml no subject", lambda f: (f / "config.yaml").write_text(
        yaml.safe_dump({"problem": yaml.safe_load((f / "config.yaml").read_text())["problem"]})))
    sweep_case("config.yaml bad subject", lambda f: (f / "config.yaml").write_text(
        (f / "config.yaml").read_text().replace("mass_kg: 69.0", "mass_kg: heavy")))
    sweep_case("config.yaml is a directory", lambda f: ((f / "config.yaml").unlink(), (f / "config.yaml").mkdir()))
    sweep_case("solution.npz missing", lambda f: (f / "solution.npz").unlink())
    sweep_case("solution.npz garbled", lambda f: (f / "solution.npz").write_bytes(b"PK\x03\x04garbage"))
    sweep_case("solution.npz text", lambda f: (f / "solution.npz").write_text("hello"))
    sweep_case("solution.npz lacks u", lambda f: np.savez(f / "solution.npz", q0=np.zeros(12)))
    sweep_case("solution.npz wrong shapes", lambda f: np.savez(
        f / "solution.npz", actuated=np.array(["hip_flexion_l"]), t_nodes=np.zeros(3), u=np.zeros((7, 20)),
        q0=np.zeros(3), v0=np.zeros(12), t=np.zeros(2), q=np.zeros((12, 2)), v=np.zeros((12, 2)),
        grf=np.zeros((4, 2))))
    sweep_case("summary.json garbled", lambda f: (f / "summary.json").write_text("{not json"))
    sweep_case("summary.json a list", lambda f: (f / "summary.json").write_text("[1, 2]"))
    sweep_case("summary.json missing", lambda f: (f / "summary.json").unlink())
    sweep_case("summary.json binary", lambda f: (f / "summary.json").write_bytes(b"\xff\xfe\x00{"))
    sweep_case("summary.json peak_rcof a list", lambda f: (f / "summary.json").write_text('{"peak_rcof": [1]}'))
    out.append(("5", "sweep: run is a file", ["sweep", str(afile / "f"), "--quiet", "--mu", "0.5"]))

    # --- part 6: paths
    for name in ("..", ".", ".hidden", "a/b", "x" * 300):
        inspect_set("6", f"subject name {name[:12]!r}", f"subject.name={name}")

    # --- part 8: bounded messages
    out.append(("8", "billion laughs (9^6) in description",
                ["model", str(subject_copy(d(), raw_text=lambda t: billion_laughs(6) + t.replace(
                    "description:", "description: *l6\nold_description:")))]))
    out.append(("8", "billion laughs (9^6) as unknown key",
                ["model", str(subject_copy(d(), raw_text=lambda t: billion_laughs(6) + t))]))
    out.append(("8", "2 MB name value",
                ["model", str(subject_copy(d(), mutate=lambda s: s.update(name="x" * 2_000_000)))]))
    out.append(("8", "2 MB comment (oversized file)",
                ["model", str(subject_copy(d(), raw_text=lambda t: t + "#" + "x" * 2_000_000 + "\n"))]))
    inspect_set("8", "--set with a 100 kB value", "mass_kg=" + "9" * 100_000)

    # --- part 9: .sto/.mot round trips (library, via python -c)
    rt = d()
    rt.mkdir(parents=True)
    for label, comment in (("\\x85", "a\x85b"), ("\\x0b", "a\x0bb"), ("\\u2028", "a\u2028inDegrees=no"),
                           ("\\x1c", "a\x1cb"), ("comment nRows=7", "nRows=7"),
                           ("comment inDegrees=no", "inDegrees=no"), ("comment endheader", "endheader"),
                           ("comment ' endheader '", " EndHeader ")):
        f = rt / f"t{len(out)}.sto"
        code = ("import sys, numpy as np\n"
                "from slipocp.formats.sto import write_sto, read_sto\n"
                "from slipocp.errors import InputError\n"
                f"c = {comment!r}\n"
                "t = np.array([0.0, 0.01]); x = np.array([1.0, 2.0])\n"
                "try:\n"
                f"    write_sto({str(f)!r}, t, {{'x': x}}, name='T', in_degrees=True, comments=[c])\n"
                "except InputError as e:\n"
                "    print('error:', e, file=sys.stderr); sys.exit(2)\n"
                f"r = read_sto({str(f)!r})\n"
                "c = ' '.join(c.split())  # the writer's documented normalisation of header text\n"
                "ok = r.comments == (c,) or r.header.get(c.partition('=')[0]) == c.partition('=')[2]\n"
                "ok = ok and np.array_equal(r.column('x'), x) and r.in_degrees is True\n"
                "print('ok' if ok else f'lost: {r.comments} {r.header}')\n"
                "sys.exit(0 if ok else 3)\n")
        out.append(("9", f"api: write/read comment {label}", ["-c", code]))
    bad_text = rt / "bad.sto"
    bad_text.write_text("T\nversion=1\nnRows=1\nendheader\ntime\tx\n0\t1\x0b2\n")
    code = ("import sys\nfrom slipocp.formats.sto import read_sto\nfrom slipocp.errors import InputError\n"
            f"try:\n    read_sto({str(bad_text)!r})\nexcept InputError as e:\n"
            "    print('error:', e, file=sys.stderr); sys.exit(2)\nprint('accepted'); sys.exit(0)\n")
    out.append(("9", "api: read a row split by \\x0b", ["-c", code]))
    return out


# ----------------------------------------------------------------------------------------- judge
def judge(part: str, argv: list[str], proc) -> str:
    err = proc.stderr.strip()
    if "Traceback" in proc.stderr:
        return "traceback"
    if argv[0] == "-c":  # library round trips: 0 + 'ok' is right, 2 + one line is a clean refusal
        if proc.returncode == 0 and proc.stdout.strip() == "ok":
            return "clean"
        if proc.returncode == 2 and len(err.splitlines()) == 1 and len(err) <= MAX_LINE:
            return "clean"
        return "silent" if proc.returncode in (0, 3) else "other"
    if proc.returncode == 0:
        return "silent"
    if proc.returncode == 2 and len(err.splitlines()) == 1 and len(err) <= MAX_LINE:
        return "clean"
    return "other"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default=None, help="run only cases whose name contains this")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="slipocp-bad-"))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    counts = {"tried": 0, "clean": 0, "traceback": 0, "silent": 0, "other": 0}
    print(f"{'part':4s} {'case':44s} {'exit':>4s} {'1 line':>6s} {'tb':>3s} {'chars':>9s}  verdict  first line")
    try:
        for part, name, argv in cases(tmp):
            if args.only and args.only not in name:
                continue
            t0 = time.perf_counter()
            proc = subprocess.run(["nice", sys.executable, *(argv if argv[0] == "-c" else ["-m", "slipocp", *argv])],
                                  capture_output=True, text=True, cwd=ROOT, env=env, timeout=600,
                                  errors="replace")
            verdict = judge(part, argv, proc)
            counts["tried"] += 1
            counts[verdict] += 1
            err = proc.stderr.strip()
            lines = err.splitlines()
            first = (lines[-1] if verdict == "traceback" else
                     (lines[0] if lines else proc.stdout.strip()[:80].replace("\n", " | ")))
            print(f"{part:4s} {name[:44]:44s} {proc.returncode:4d} {'yes' if len(lines) == 1 else 'no':>6s} "
                  f"{'yes' if 'Traceback' in err else 'no':>3s} {len(err):9d}  {verdict:8s} "
                  f"{first[:150]}  [{time.perf_counter() - t0:.1f} s]", flush=True)
    finally:
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    print(f"\ntried {counts['tried']} / clean {counts['clean']} / traceback {counts['traceback']} / "
          f"silent wrong {counts['silent']} / other {counts['other']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
