"""Battery of bad inputs (issue 11): each case runs the CLI (``python -m slipocp``) in a fresh copy of
subject 1 in a temporary folder and is judged by what a user sees.

    python benchmarks/bad_input.py [--only SUBSTRING] [--keep]

Every case is bad input, so the expected outcome is exit code 2 with one short line on stderr
(``error: <file>: field '<f>': ...``).  A case is

* ``clean``       exit 2, one line of at most 1000 characters, no traceback;
* ``traceback``   a Python traceback on stderr (whatever the exit code);
* ``silent``      exit 0: the bad input was accepted (a wrong result or a run that fails later);
* ``other``       anything else (exit 1 - e.g. a solver failure caused by the input -, several lines,
                  or a single line too long to read);
* ``lost``        data lost: a file or folder that existed before the command is gone or changed
                  (part 25: ``runs --clean-stale`` outside the root, an overwritten animation ...);
* ``hang``        the command did not end within the case's time limit (killed).

Part 25 (issue 25: recover, init, study, animate, runs, the compiled cache) needs a converged dry
run; it is solved once (``solve subjects/subject2.yaml --set mesh.intervals=20``, ~1 min) with one
single-mu sweep, and every case works on its own copy.  Some of its cases are not bad input but
faults of the machine (an unwritable or damaged compiled-code cache, a full disk, a closed stderr
after Ctrl-C) or of earlier files (a stale recovery cache): each says what outcome is right
(``ok``: exit 0 with the right numbers; ``fail``: a non-zero exit with one line; ``interrupt``: the
signal's exit code).  Cases that need a private mount namespace (read-only or full file systems)
run under ``unshare -m`` and are ``skipped`` where that is not allowed.  ``--part 25`` runs only them.

Only cheap commands are used (``model``, ``inspect``, argument validation, ``sweep`` on fake run
folders that fail while loading); the ``solve`` cases must be refused before any optimisation.
The cases marked ``api`` (.sto round trips, part 9) call the library through ``python -c``: there
the expected outcome is exit 0 with ``ok`` printed (the comment read back as written, up to the
writer's documented whitespace normalisation) or a one-line InputError, both ``clean``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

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


# ----------------------------------------------------------------------------------------- part 25
@dataclass
class Case:
    """A part-25 case: argv after ``python -m slipocp`` (or ``-c CODE``), run with ``env`` added,
    after ``setup()``; ``expect`` is the right outcome (``refuse`` exit 2 + one line, ``ok`` exit 0,
    ``fail`` non-zero + one line, ``interrupt`` 130/143); ``check(proc) -> verdict or None`` looks at
    files afterwards (data lost, numbers wrong); ``prefix`` wraps the command (unshare ...)."""

    part: str
    name: str
    argv: list
    expect: str = "refuse"
    env: Optional[dict] = None
    setup: Optional[Callable] = None
    check: Optional[Callable] = None
    prefix: Optional[list] = None
    timeout: float = 240.0
    runner: Optional[Callable] = None
    cwd: Optional[Path] = None


class Fixture:
    """The converged dry run (solved once, lazily) and fresh copies of it."""

    def __init__(self, tmp: Path, env: dict):
        self.tmp, self.env, self._run, self.n = tmp, env, None, 0

    def run(self) -> Path:
        if self._run is None:
            res = self.tmp / "fixture"
            cmd = ["nice", sys.executable, "-m", "slipocp", "solve", "subjects/subject2.yaml", "--quiet",
                   "--set", "mesh.intervals=20", "--results", str(res)]
            p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=self.env)
            runs = [d for d in (res / "subject2").iterdir() if d.is_dir()] if (res / "subject2").is_dir() else []
            if p.returncode != 0 or len(runs) != 1 or runs[0].name.endswith(".partial"):
                raise SystemExit(f"fixture solve failed ({p.returncode}): {p.stderr[-1500:]}")
            p = subprocess.run(["nice", sys.executable, "-m", "slipocp", "sweep", str(runs[0]), "--mu", "0.5",
                                "--quiet"], capture_output=True, text=True, cwd=ROOT, env=self.env)
            if p.returncode != 0:
                raise SystemExit(f"fixture sweep failed: {p.stderr[-1500:]}")
            self._run = runs[0]
        return self._run

    def copy(self, name: str = "run") -> Path:
        """A copy of the run in its own results root: ``<tmp>/r<n>/subject2/<name>``."""
        self.n += 1
        dst = self.tmp / f"r{self.n:02d}" / "subject2" / name
        shutil.copytree(self.run(), dst, symlinks=True)
        return dst


def digest(path: Path) -> str:
    """SHA-256 of a file, or of every file below a folder (names and contents)."""
    import hashlib
    h = hashlib.sha256()
    path = Path(path)
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        h.update(str(f.relative_to(path) if path.is_dir() else f.name).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def scale_moments(run: Path, factor: float) -> None:
    z = dict(np.load(run / "solution.npz"))
    z["u"] = z["u"] * factor
    np.savez(run / "solution.npz", **z)


def recovery_cells(run: Path, name: str = "recovery") -> dict:
    """(mu, latency) -> the judged numbers of every cell of the newest map folder ``name*``."""
    folders = sorted((p for p in run.glob(f"{name}*") if (p / "recovery.json").is_file()),
                     key=lambda p: p.stat().st_mtime)
    if not folders:
        return {}
    cells = json.loads((folders[-1] / "recovery.json").read_text())["cells"]
    return {(c["mu"], c["latency_s"]): (c["status"], c["passive"]["slip_max_m"], c["passive"]["pelvis_drop_max_m"],
                                        c["effort_N2m2s"]) for c in cells}


def sweep_numbers(run: Path) -> list:
    """The newest sweep folder's per-trial numbers (knee/hip RMSE, heel slip)."""
    folders = sorted((p for p in run.iterdir() if (p / "sweep.json").is_file() and p.name != "mu-0.50"),
                     key=lambda p: p.stat().st_mtime)
    if not folders:
        return []
    s = json.loads((folders[-1] / "sweep.json").read_text())
    return [{k: v for k, v in t.items() if isinstance(v, (int, float))} for t in s.get("trials", [])]


def same_numbers(a, b, rtol=1e-9) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_numbers(a[k], b[k], rtol) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same_numbers(x, y, rtol) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= rtol * max(1.0, abs(a), abs(b))
    return a == b


def in_namespace(script: str) -> list:
    """Run the command after ``script`` in a private mount namespace (nothing is visible outside)."""
    return ["unshare", "--mount", "--propagation", "private", "sh", "-c", script + ' && exec "$@"', "sh"]


def namespace_ok() -> bool:
    try:
        return subprocess.run(in_namespace("mount -t tmpfs -o size=1m tmpfs /mnt") + ["true"],
                              capture_output=True, timeout=20).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


def grf_shifted(src: Path, dst: Path, shift: float = 0.0, scale: float = 1.0, swap_names: bool = False) -> Path:
    """A copy of a GRF .mot with every time shifted / scaled (ms), or the two plates' names swapped."""
    lines = src.read_text().split("\n")
    end = next(k for k, ln in enumerate(lines) if ln.strip().lower().startswith("endheader"))
    head = lines[:end + 2]
    if swap_names:
        cols = head[-1].split("\t")
        head[-1] = "\t".join(c[2:] if c.startswith("1_") else ("1_" + c if c != "time" else c) for c in cols)
    out = head
    for ln in lines[end + 2:]:
        if ln.strip():
            cells = ln.split("\t")
            cells[0] = repr(float(cells[0]) * scale + shift)
            out.append("\t".join(cells))
    dst.write_text("\n".join(out) + "\n")
    return dst


def ik_cut(src: Path, dst: Path, rows: int) -> Path:
    lines = src.read_text().split("\n")
    end = next(k for k, ln in enumerate(lines) if ln.strip().lower().startswith("endheader"))
    head = [ln if not ln.lower().startswith("nrows") else f"nRows={rows}" for ln in lines[:end + 2]]
    dst.write_text("\n".join(head + lines[end + 2:end + 2 + rows]) + "\n")
    return dst


def interrupted_closing_pipes(argv: list, env: dict, trigger: str, sig: int, close: tuple, timeout: float):
    """Start the command, send ``sig`` when ``trigger`` appears on stderr, then close the read ends of
    ``close`` ('stderr', 'stdout') at once - the terminal or the `| tee` going away."""
    import signal as _signal  # noqa: F401 - sig is a signal number
    proc = subprocess.Popen(["nice", sys.executable, "-m", "slipocp", *argv], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    buf, t0 = b"", time.monotonic()
    try:
        while trigger.encode() not in buf:
            chunk = os.read(proc.stderr.fileno(), 4096)
            if not chunk or time.monotonic() - t0 > timeout:
                break
            buf += chunk
        proc.send_signal(sig)
        for name in close:
            getattr(proc, name).close()
        rc = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise
    text = buf.decode(errors="replace")
    if "stderr" not in close:
        text += proc.stderr.read().decode(errors="replace")
    return subprocess.CompletedProcess(argv, rc, "", text)


def cases25(tmp: Path, fx: Fixture, can_mount: bool) -> list[Case]:
    """Every defect of issue 25 plus adversarial inputs for recover, init, study, animate, runs and the
    compiled-code cache."""
    out: list[Case] = []
    data = ROOT.parent / "shared" / "data" / "opensim_subject01"
    lab = tmp / "lab"
    lab.mkdir(exist_ok=True)
    n = [0]

    def d() -> Path:
        n[0] += 1
        p = tmp / f"k{n[0]:02d}"
        p.mkdir(parents=True, exist_ok=True)
        return p

    state: dict = {}

    def lazy_run(key: str) -> Callable[[], Path]:
        def get() -> Path:
            if key not in state:
                state[key] = fx.copy()
            return state[key]
        return get

    class RunArg:
        """An argv element filled in just before the case runs (the run copy is made then)."""

        def __init__(self, get, suffix: str = ""):
            self.get, self.suffix = get, suffix

        def __str__(self):
            return str(self.get()) + self.suffix

    # --- 1. the recover cache
    stale = lazy_run("stale")

    def stale_setup():
        run = stale()
        subprocess.run(["nice", sys.executable, "-m", "slipocp", "recover", str(run), "--mu", "0.9", "0.6",
                        "--latency", "0.05", "--quiet"], capture_output=True, cwd=ROOT, env=fx.env, check=True)
        scale_moments(run, 1.05)

    def stale_check(proc):
        run = stale()
        resumed = recovery_cells(run)
        subprocess.run(["nice", sys.executable, "-m", "slipocp", "recover", str(run), "--mu", "0.9", "0.6",
                        "--latency", "0.05", "--quiet", "--no-resume"], capture_output=True, cwd=ROOT, env=fx.env)
        fresh = recovery_cells(run)
        return None if resumed and same_numbers(resumed, fresh) else "silent"

    out.append(Case("25.1", "recover: cache after the run's u x 1.05", ["recover", RunArg(stale), "--mu", "0.9", "0.6",
                                                                        "--latency", "0.05", "--quiet"],
                    expect="ok", setup=stale_setup, check=stale_check))
    for label, damage in (("truncated", lambda p: p.write_bytes(p.read_bytes()[:100])),
                          ("a JSON list", lambda p: p.write_text("[1, 2]")),
                          ("binary", lambda p: p.write_bytes(b"\xff\xfe\x00" * 40)),
                          ("empty", lambda p: p.write_text(""))):
        get = lazy_run(f"cell-{label}")

        def setup(get=get, damage=damage):
            run = get()
            subprocess.run(["nice", sys.executable, "-m", "slipocp", "recover", str(run), "--mu", "0.9",
                            "--latency", "0.05", "--quiet"], capture_output=True, cwd=ROOT, env=fx.env, check=True)
            state[f"{run}-ref"] = recovery_cells(run)
            for cell in (run / ".recovery_cache").rglob("*.json"):
                damage(cell)

        def check(proc, get=get):
            run = get()
            return None if same_numbers(recovery_cells(run), state[f"{run}-ref"]) else "silent"

        out.append(Case("25.1", f"recover: cached cell {label}", ["recover", RunArg(get), "--mu", "0.9", "--latency",
                                                                  "0.05", "--quiet"], expect="ok", setup=setup,
                        check=check))
    get = lazy_run("cache-file")
    out.append(Case("25.1", "recover: .recovery_cache is a file", ["recover", RunArg(get), "--mu", "0.9", "--latency",
                                                                   "0.05", "--quiet"], expect="any",
                    setup=lambda get=get: (get() / ".recovery_cache").write_text("x")))

    # --- 2. init: which plate is which foot, time bases, units
    if (data / "subject01_walk_IK.mot").exists():
        osim, ik, grf, xml = (data / "subject01.osim", data / "subject01_walk_IK.mot", data / "subject01_walk_grf.mot",
                              data / "subject01_walk_grf.xml")

        def init(name, grf_file, ik_file=ik, extra=(), expect="refuse", check=None, setup=None, env=None,
                 prefix=None, out_file=None):
            o = out_file if out_file is not None else d() / "lab.yaml"

            def named(proc, check=check):   # a message naming init's own temporary draft names nothing real
                return "other" if ".slipocp-init-" in proc.stderr else (check(proc) if check else None)

            out.append(Case("25.2", name, ["init", "--osim", str(osim), "--ik", str(ik_file), "--grf", str(grf_file),
                                           "--out", str(o), *extra], expect=expect, check=named, setup=setup,
                            env=env, prefix=prefix))
            return o

        init("init: GRF time +0.5 s (plates swap)", grf_shifted(grf, lab / "grf_plus.mot", shift=0.5))
        init("init: GRF time -0.5 s", grf_shifted(grf, lab / "grf_minus.mot", shift=-0.5))
        init("init: GRF time +0.5 s, --external-loads", grf_shifted(grf, lab / "grf_plus.mot", shift=0.5),
             extra=("--external-loads", str(xml)))
        init("init: GRF +0.1 s (within the IK range)", grf_shifted(grf, lab / "grf_p01.mot", shift=0.1))

        def names(*words):
            def check(proc):
                return None if all(w in proc.stderr for w in words) else "other"
            return check

        init("init: GRF time in ms (message names GRF)", grf_shifted(grf, lab / "grf_ms.mot", scale=1000.0),
             check=names("grf_ms.mot"))
        init("init: plate names swapped + ExternalLoads", grf_shifted(grf, lab / "grf_swapped.mot", swap_names=True),
             extra=("--external-loads", str(xml)))
        init("init: IK cut short, --leg r (names IK)", grf, ik_file=ik_cut(ik, lab / "ik_short.mot", 30),
             extra=("--leg", "r"), check=names("ik_short.mot"))

        # file modes and outputs
        def mode_check(path, want=0o644):
            def check(proc):
                return None if path.exists() and (path.stat().st_mode & 0o777) == want else "silent"
            return check

        o = d() / "mode.yaml"
        init("init: YAML honours the umask (0644)", grf, expect="ok", out_file=o, check=mode_check(o))
        init("init: --out /proc/x.yaml", grf, out_file=Path("/proc/x.yaml"))
        existing = d() / "existing"
        (existing / "keep.txt").parent.mkdir(parents=True, exist_ok=True)
        (existing / "keep.txt").write_text("keep")
        init("init: --out an existing folder --force", grf, out_file=existing, extra=("--force",),
             check=lambda p, e=existing: None if (e / "keep.txt").exists() else "lost")
        init("init: --out in a missing folder", grf, out_file=d() / "no" / "such" / "x.yaml")
        afile = d() / "afile"
        afile.write_text("x")
        init("init: --out under a file", grf, out_file=afile / "x.yaml")
        if can_mount:
            ro = d()
            init("init: --out on a read-only mount", grf, out_file=ro / "x.yaml",
                 prefix=in_namespace(f"mount --bind -o ro {ro} {ro}"))
            full = d()
            init("init: --out on a full disk (ENOSPC)", grf, out_file=full / "x.yaml", expect="fail",
                 prefix=in_namespace(f"mount -t tmpfs -o size=16k tmpfs {full} && "
                                     f"(dd if=/dev/zero of={full}/fill bs=1024 2>/dev/null; true)"))

    # --- 3. the compiled-code cache (sweep compiles the slip integrator and the contact functions)
    vm = {"key": None}

    def vm_numbers():
        if vm["key"] is None:
            run = fx.copy()
            subprocess.run(["nice", sys.executable, "-m", "slipocp", "sweep", str(run), "--mu", "0.4", "--quiet"],
                           capture_output=True, cwd=ROOT, env={**fx.env, "SLIPOCP_NO_COMPILE": "1"}, check=True)
            vm["key"] = sweep_numbers(run)
        return vm["key"]

    def cache_case(name, make_cache, prefix=None):
        get = lazy_run(f"cache-{name}")
        cache = tmp / f"cache-{len(out)}"

        def check(proc, get=get):
            if proc.stderr.count("RuntimeWarning") > 1:
                return "other"
            return None if same_numbers(sweep_numbers(get()), vm_numbers(), rtol=1e-6) else "silent"

        out.append(Case("25.3", f"compiled cache: {name}", ["sweep", RunArg(get), "--mu", "0.4", "--quiet"],
                        expect="ok", env={"SLIPOCP_CACHE": str(make_cache(cache))}, check=check, prefix=prefix))

    def filled(cache: Path) -> Path:
        """A cache filled by one sweep (every library compiled)."""
        run = fx.copy()
        subprocess.run(["nice", sys.executable, "-m", "slipocp", "sweep", str(run), "--mu", "0.4", "--quiet"],
                       capture_output=True, cwd=ROOT, env={**fx.env, "SLIPOCP_CACHE": str(cache)}, check=True)
        return cache

    def damaged(how):
        def make(cache: Path) -> Path:
            filled(cache)
            for so in cache.rglob("*.so"):
                how(so)
            return cache
        return make

    cache_case("SLIPOCP_CACHE under /proc", lambda c: Path("/proc/slipocp-cache"))
    cache_case("SLIPOCP_CACHE is a regular file", lambda c: (c.write_text("x"), c)[1])
    cache_case("SLIPOCP_CACHE in a file's folder", lambda c: (c.write_text("x"), c / "sub")[1])
    cache_case("truncated .so", damaged(lambda p: p.write_bytes(p.read_bytes()[:4096])))
    cache_case("garbage .so", damaged(lambda p: p.write_bytes(np.random.default_rng(0).bytes(p.stat().st_size))))
    cache_case("empty .so", damaged(lambda p: p.write_bytes(b"")))
    cache_case("garbage .casadi", lambda c: (filled(c), [p.write_bytes(b"garbage") for p in c.glob("*.casadi")], c)[2])
    cache_case("garbage .names", lambda c: (filled(c), [p.write_text("no_such_function") for p in c.glob("*.names")],
                                            c)[2])
    cache_case("garbage manifest .json", lambda c: (filled(c), [p.write_text("{") for p in c.glob("*.json")], c)[2])
    if can_mount:
        ro = tmp / "cache-ro"
        ro.mkdir()
        cache_case("SLIPOCP_CACHE on a read-only mount", lambda c, ro=ro: ro,
                   prefix=in_namespace(f"mount --bind -o ro {ro} {ro}"))

    # --- 4. runs --clean-stale
    def stale_partial(folder: Path, owner: Optional[str] = '{"pid": 999999999, "host": "%s"}') -> Path:
        import socket
        folder.mkdir(parents=True)
        (folder / "precious.txt").write_text("keep me")
        if owner is not None:
            (folder / ".owner").write_text(owner % socket.gethostname() if "%s" in owner else owner)
        return folder

    root = d() / "results"
    elsewhere = d() / "elsewhere"
    stale_partial(elsewhere / "20260101-000000-dry.partial")
    root.mkdir()
    (root / "subject2").symlink_to(elsewhere)
    out.append(Case("25.4", "runs --clean-stale: <subject> a symlink", ["runs", "--results", str(root), "--clean-stale"],
                    expect="ok", check=lambda p, e=elsewhere: None if (e / "20260101-000000-dry.partial" /
                                                                        "precious.txt").exists() else "lost"))
    root = d() / "results"
    target = stale_partial(d() / "target")
    (root / "subject2").mkdir(parents=True)
    (root / "subject2" / "20260101-000000-dry.partial").symlink_to(target)
    out.append(Case("25.4", "runs --clean-stale: a .partial symlink", ["runs", "--results", str(root), "--clean-stale"],
                    expect="ok", check=lambda p, t=target: None if (t / "precious.txt").exists() else "lost"))
    for label, owner in (("pid 'abc'", '{"pid": "abc", "host": "%s"}'), ("a JSON list", "[1, 2]"),
                         ("pid -1", '{"pid": -1, "host": "%s"}'), ("pid 1e30", '{"pid": 1e30, "host": "%s"}'),
                         ("binary", "\udcff")):
        root = d() / "results"
        stale_partial(root / "subject2" / "20260101-000000-dry.partial", owner if label != "binary" else None)
        if label == "binary":
            (root / "subject2" / "20260101-000000-dry.partial" / ".owner").write_bytes(b"\xff\xfe{")
        out.append(Case("25.4", f"runs: .owner {label}", ["runs", "--results", str(root)], expect="ok"))
    root = d() / "results"
    (root / "subject2" / "x.partial").mkdir(parents=True)
    (root / "subject2" / "x.partial" / "summary.json").write_text("[1]")
    out.append(Case("25.4", "runs: summary.json a list", ["runs", "--results", str(root)], expect="ok"))
    plain = d() / "plain"
    plain.write_text("x")
    out.append(Case("25.4", "runs: --results is a file", ["runs", "--results", str(plain)]))

    # --- 5. unchecked flags and outputs
    shared_run = lazy_run("flags")
    for flag, vals in (("--latency", ("nan", "inf", "-0.05", "1e300", "0")), ("--mu", ("nan", "0", "-1", "inf")),
                       ("--horizon", ("nan", "-1", "1e300")), ("--refine-iterations", ("-1", "0"))):
        for v in vals:
            extra = [] if flag in ("--latency", "--mu") else ["--latency", "0.05"]
            extra += [] if flag == "--mu" else ["--mu", "0.9"]
            out.append(Case("25.5", f"recover {flag} {v}", ["recover", RunArg(shared_run), flag, v, *extra, "--quiet"],
                            expect="any" if (flag, v) == ("--refine-iterations", "0") else "refuse"))
    out.append(Case("25.5", "recover --latency 0.05 0.05 (dup)", ["recover", RunArg(shared_run), "--mu", "0.9",
                                                                 "--latency", "0.05", "0.05", "--quiet"],
                    expect="any"))
    out.append(Case("25.5", "sweep --mu-step 1e-300", ["sweep", RunArg(shared_run), "--mu-step", "1e-300", "--quiet"]))
    out.append(Case("25.5", "sweep --mu-step 1e-5 (cap)", ["sweep", RunArg(shared_run), "--mu-step", "1e-5", "--quiet"]))
    for flag, v in (("--dpi", "0"), ("--dpi", "100000"), ("--dpi", "-5"), ("--fps", "0"), ("--fps", "-1"),
                    ("--fps", "100000"), ("--frames", "0"), ("--frames", "100000000"), ("--time", "nan"),
                    ("--time", "inf"), ("--mu", "nan"), ("--mu", "0.123")):
        o = d() / "a.png" if flag in ("--time", "--dpi") else d() / "a.gif"
        out.append(Case("25.5", f"animate {flag} {v}", ["animate", RunArg(shared_run), flag, v, "--out", str(o),
                                                        "--quiet"], timeout=120))
    out.append(Case("25.5", "animate --out /proc/x.png", ["animate", RunArg(shared_run), "--out", "/proc/x.png"]))
    out.append(Case("25.5", "animate --out under a file", ["animate", RunArg(shared_run), "--out",
                                                           str(plain / "x.png")]))
    out.append(Case("25.5", "animate --out x.txt", ["animate", RunArg(shared_run), "--out", str(d() / "x.txt")]))
    study = d() / "study.yaml"
    study.write_text((ROOT / "studies" / "tiny.yaml").read_text().replace("../subjects", str(ROOT / "subjects")))
    sfile = d() / "afile"
    sfile.write_text("keep")
    out.append(Case("25.5", "study --out a file", ["study", str(study), "--out", str(sfile), "--workers", "1",
                                                   "--quiet"], check=lambda p, f=sfile: None if f.read_text() == "keep"
                    else "lost"))
    out.append(Case("25.5", "study --out /proc/x", ["study", str(study), "--out", "/proc/x", "--workers", "1",
                                                    "--quiet"]))
    out.append(Case("25.5", "study --workers 0", ["study", str(study), "--out", str(d() / "s"), "--workers", "0"]))
    out.append(Case("25.5", "study --workers -3", ["study", str(study), "--out", str(d() / "s"), "--workers", "-3"]))
    for dev in ("/dev/zero", "/dev/urandom"):
        out.append(Case("25.5", f"inspect {dev}", ["inspect", dev], timeout=60))
        out.append(Case("25.5", f"study {dev}", ["study", dev], timeout=60))
    fifo = d() / "fifo.yaml"
    os.mkfifo(fifo)
    out.append(Case("25.5", "inspect a FIFO", ["inspect", str(fifo)], timeout=60))
    if can_mount:
        get = lazy_run("enospc")
        full = tmp / "full"
        full.mkdir()

        # the run is copied onto a tmpfs that is then filled up but for 40 kB: the sweep runs out of space
        script = (f"mount -t tmpfs -o size=4m tmpfs {full} && cp -a {{run}} {full}/run && "
                  f"(dd if=/dev/zero of={full}/fill bs=4096 2>/dev/null; true) && truncate -s -40960 {full}/fill && "
                  f"(cd {full}/run && find . -type f | sort | xargs sha256sum > {full}/sums)")

        def enospc_setup(get=get, script=script):
            case = out[state["enospc_index"]]
            case.prefix = in_namespace(script.format(run=get()))
            wrapped = ["sh", "-c", f'"$@"; rc=$?; (cd {full}/run && sha256sum -c --quiet {full}/sums >/dev/null 2>&1)'
                       ' || echo DATA-LOST; exit $rc', "sh"]
            case.prefix = case.prefix + wrapped

        state["enospc_index"] = len(out)
        out.append(Case("25.5", "sweep on a full disk (ENOSPC)", ["sweep", f"{full}/run", "--mu-start", "0.6",
                                                                  "--mu-floor", "0.3", "--quiet"],
                        expect="fail", setup=enospc_setup,
                        check=lambda p: "lost" if "DATA-LOST" in p.stdout else None))

    # --- 6. interrupted runs whatever happens to their output streams
    import signal
    short = ["solve", "subjects/subject2.yaml", "--set", "mesh.intervals=10", "--set", "homotopy.coarse_intervals=10"]
    for sig, label in ((signal.SIGINT, "SIGINT"), (signal.SIGTERM, "SIGTERM")):
        for close in (("stderr",), ("stdout", "stderr")):
            res = d()
            out.append(Case("25.6", f"solve {label}, then {'+'.join(close)} closed", [*short, "--results", str(res)],
                            expect="interrupt", timeout=300,
                            runner=lambda env, a=[*short, "--results", str(res)], s=sig, c=close:
                            interrupted_closing_pipes(a, env, "stage 2/2", s, c, 300)))

    # --- 8. smaller ones
    dup = d() / "dup.yaml"
    dup.write_text(study.read_text().replace("  passive_off: [passive.model=range_limit]",
                                             "  passive_off: [passive.model=range_limit]\n  baseline: [contact.a1=2e6]"))
    out.append(Case("25.8", "study: duplicate variant names", ["study", str(dup), "--out", str(d() / "s"), "--workers",
                                                               "1", "--quiet"]))
    dup2 = d() / "dup2.yaml"
    dup2.write_text((ROOT / "subjects" / "subject1.yaml").read_text().replace("problem:", "mass_kg: 90\nproblem:")
                    .replace("../problems", str(ROOT / "problems")).replace("data/", str(ROOT / "subjects" / "data") + "/"))
    out.append(Case("25.8", "subject file: duplicate key mass_kg", ["inspect", str(dup2)]))
    anim_run = lazy_run("anim")
    keep = d() / "keep.png"

    def keep_setup(keep=keep):
        keep.write_bytes(b"precious")

    out.append(Case("25.8", "animate --out existing, no --force", ["animate", RunArg(anim_run), "--out", str(keep)],
                    setup=keep_setup, check=lambda p, k=keep: None if k.read_bytes() == b"precious" else "lost"))

    def default_anim_setup(get=anim_run):
        run = get()
        for name in ("animation.gif", "animation.mp4"):   # the default is .mp4 with ffmpeg, .gif without
            (run / name).write_bytes(b"precious")

    out.append(Case("25.8", "animate: default out exists in the run", ["animate", RunArg(anim_run), "--frames", "2",
                                                                       "--quiet"],
                    setup=default_anim_setup,
                    check=lambda p, g=anim_run: None if not any((g() / n).exists() and (g() / n).read_bytes() !=
                                                                b"precious" for n in ("animation.gif",
                                                                                      "animation.mp4")) else "lost"))
    out.append(Case("25.8", "recover --set names --set", ["recover", RunArg(shared_run), "--mu", "0.9", "--latency",
                                                          "0.05", "--set", "recovery.max_iter=abc"],
                    check=lambda p: None if "--set" in p.stderr and "config.yaml" not in p.stderr else "other"))
    out.append(Case("25.8", "recover --set unknown key", ["recover", RunArg(shared_run), "--mu", "0.9", "--latency",
                                                          "0.05", "--set", "recovery.max_iters=400"],
                    check=lambda p: None if "config.yaml" not in p.stderr else "other"))
    subj = subject_copy(d())
    for v in ("1e300", "1e308", "-1e300"):
        out.append(Case("25.8", f"inspect --set contact.a1={v}", ["inspect", str(subj), "--set", f"contact.a1={v}"]))
    out.append(Case("25.8", "inspect --set contact.a0=1e300", ["inspect", str(subj), "--set", "contact.a0=1e300"]))
    out.append(Case("25.8", "inspect --set subject.mass_kg=1e300", ["inspect", str(subj), "--set", "mass_kg=1e300"]))
    for label, value in (("'abc'", '"abc"'), ("a list", "[1]"), ("true", "true"), ("null", "null")):
        get = lazy_run(f"rcof-{label}")

        def rcof_setup(get=get, value=value):
            run = get()
            s = json.loads((run / "summary.json").read_text())
            s["peak_rcof"]["simulated"] = json.loads(value)
            (run / "summary.json").write_text(json.dumps(s))

        expect = "any" if label == "null" else "refuse"
        out.append(Case("25.8", f"sweep: peak_rcof.simulated {label}", ["sweep", RunArg(get), "--mu", "0.4", "--quiet"],
                        expect=expect, setup=rcof_setup))
        out.append(Case("25.8", f"recover: peak_rcof.simulated {label}", ["recover", RunArg(get), "--mu", "0.9",
                                                                          "--latency", "0.05", "--quiet"],
                        expect=expect))
    modes = lazy_run("modes")

    def modes_check(proc, get=modes):
        bad = [p.name for p in get().rglob("*") if p.is_file() and p.suffix in (".mot", ".sto", ".json", ".yaml",
                                                                               ".csv", ".md")
               and (p.stat().st_mode & 0o777) != 0o644]
        return "silent" if bad else None

    out.append(Case("25.8", "sweep/recover files honour the umask", ["recover", RunArg(modes), "--mu", "0.9",
                                                                     "--latency", "0.05", "--quiet"],
                    expect="ok", check=modes_check))
    return out


def judge25(case: Case, proc) -> str:
    err = proc.stderr.strip()
    if "Traceback" in proc.stderr:
        return "traceback"
    one_line = len(err.splitlines()) == 1 and len(err) <= MAX_LINE
    rc = proc.returncode
    if case.expect == "refuse":
        verdict = "clean" if rc == 2 and one_line else ("silent" if rc == 0 else "other")
    elif case.expect == "ok":
        verdict = "clean" if rc == 0 else "other"
    elif case.expect == "fail":
        verdict = "clean" if rc in (1, 2) and one_line else ("silent" if rc == 0 else "other")
    elif case.expect == "interrupt":
        verdict = "clean" if rc in (130, 143) else ("silent" if rc == 0 else "other")
    else:  # any: exit 0, or a clean refusal
        verdict = "clean" if rc == 0 or (rc == 2 and one_line) else "other"
    if case.check is not None:
        found = case.check(proc)
        if found in ("lost", "silent") or (found and verdict == "clean"):
            verdict = found
    return verdict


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


def _row(part, name, proc, verdict, seconds) -> None:
    err = proc.stderr.strip()
    lines = err.splitlines()
    first = (lines[-1] if verdict == "traceback" else
             (lines[0] if lines else proc.stdout.strip()[:80].replace("\n", " | ")))
    print(f"{part:4s} {name[:44]:44s} {proc.returncode:4d} {'yes' if len(lines) == 1 else 'no':>6s} "
          f"{'yes' if 'Traceback' in err else 'no':>3s} {len(err):9d}  {verdict:8s} "
          f"{first[:150]}  [{seconds:.1f} s]", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default=None, help="run only cases whose name contains this")
    ap.add_argument("--part", default=None, help="run only this part (e.g. 25)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="slipocp-bad-"))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    counts = {"tried": 0, "clean": 0, "traceback": 0, "silent": 0, "lost": 0, "hang": 0, "other": 0, "skipped": 0}
    print(f"{'part':4s} {'case':44s} {'exit':>4s} {'1 line':>6s} {'tb':>3s} {'chars':>9s}  verdict  first line")

    def wanted(part, name):
        return (not args.only or args.only in name) and (not args.part or part.split(".")[0] == args.part)

    try:
        for part, name, argv in cases(tmp / "old"):
            if not wanted(part, name):
                continue
            t0 = time.perf_counter()
            proc = subprocess.run(["nice", sys.executable, *(argv if argv[0] == "-c" else ["-m", "slipocp", *argv])],
                                  capture_output=True, text=True, cwd=ROOT, env=env, timeout=600,
                                  errors="replace")
            verdict = judge(part, argv, proc)
            counts["tried"] += 1
            counts[verdict] += 1
            _row(part, name, proc, verdict, time.perf_counter() - t0)
        fx = Fixture(tmp / "p25", env)
        (tmp / "p25").mkdir(parents=True, exist_ok=True)
        can_mount = namespace_ok()
        for case in cases25(tmp / "p25", fx, can_mount):
            if not wanted(case.part, case.name):
                continue
            t0 = time.perf_counter()
            if case.setup is not None:
                case.setup()
            argv = [str(a) for a in case.argv]
            case_env = {**env, **(case.env or {})}
            try:
                if case.runner is not None:
                    proc = case.runner(case_env)
                else:
                    cmd = [*(case.prefix or []), "nice", sys.executable,
                           *(argv if argv[0] == "-c" else ["-m", "slipocp", *argv])]
                    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=case.cwd or ROOT, env=case_env,
                                          timeout=case.timeout, errors="replace")
                verdict = judge25(case, proc)
            except subprocess.TimeoutExpired as exc:
                proc = subprocess.CompletedProcess(argv, -9, "", (exc.stderr or b"").decode(errors="replace")
                                                   if isinstance(exc.stderr, bytes) else (exc.stderr or ""))
                verdict = "hang"
            counts["tried"] += 1
            counts[verdict] += 1
            _row(case.part, case.name, proc, verdict, time.perf_counter() - t0)
    finally:
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            print(f"kept {tmp}")
    print(f"\ntried {counts['tried']} / clean {counts['clean']} / traceback {counts['traceback']} / "
          f"silent wrong {counts['silent']} / data lost {counts['lost']} / hang {counts['hang']} / "
          f"other {counts['other']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
