"""The command line: inspect on the shipped subject, bad trial data -> one line and exit 2."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys

import yaml


def _run(*args):
    return subprocess.run([sys.executable, "-m", "slipocp", *map(str, args)], capture_output=True, text=True)


def test_help_lists_commands():
    proc = _run("--help")
    assert proc.returncode == 0
    for cmd in ("model", "inspect", "solve", "sweep", "paper", "synthesize", "runs"):
        assert cmd in proc.stdout


def test_inspect_shipped_subject(root):
    proc = _run("inspect", root / "subjects" / "subject1.yaml", "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert info["elements_per_foot"] == {"l": 89, "r": 89}
    assert abs(info["window"]["t0_file_s"] - 0.1) < 0.03          # synthetic trial: contact ~0.1 s in
    assert 0.1 < info["peak_rcof_experimental"]["leading"] < 0.4
    assert abs(info["body_weight_N"] - 69.0 * 9.80665) < 1e-6
    assert "SYNTHETIC" in info["note"]


def _copy_subject(tmp_path, root, mutate_ik=None, mutate_grf=None):
    data = yaml.safe_load((root / "subjects" / "subject1.yaml").read_text())
    (tmp_path / "data").mkdir()
    for key, mutate in (("ik_file", mutate_ik), ("grf_file", mutate_grf)):
        src = root / "subjects" / data["trial"][key]
        text = src.read_text()
        (tmp_path / data["trial"][key]).write_text(mutate(text) if mutate else text)
    shutil.copy(root / "problems" / "paper_tracking.yaml", tmp_path / "problem.yaml")
    data["problem"] = "problem.yaml"
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _replace_value(text, row, col, value):
    lines = text.splitlines()
    start = lines.index("endheader") + 2
    cells = lines[start + row].split("\t")
    cells[col] = value
    lines[start + row] = "\t".join(cells)
    return "\n".join(lines) + "\n"


def test_bad_trial_data_exits_2(tmp_path, root):
    cases = {
        "nan": dict(mutate_ik=lambda t: _replace_value(t, 5, 3, "nan")),
        "missing column": dict(mutate_ik=lambda t: t.replace("knee_angle_l", "knee_l")),
        "no degrees flag": dict(mutate_ik=lambda t: t.replace("inDegrees=yes\n", "")),
        "time goes back": dict(mutate_grf=lambda t: _replace_value(t, 10, 0, "0.001")),
    }
    for name, kw in cases.items():
        folder = tmp_path / name.replace(" ", "_")
        folder.mkdir()
        path = _copy_subject(folder, root, **kw)
        proc = _run("inspect", path)
        assert proc.returncode == 2, (name, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in proc.stderr, (name, proc.stderr)
        assert "dry_" in lines[0], (name, lines[0])  # names the file


def test_no_heel_contact_exits_2(tmp_path, root):
    # zero the leading (left) vertical force: no heel contact anywhere in the file
    def zero_left(text):
        lines = text.splitlines()
        i = lines.index("endheader")
        cols = lines[i + 1].split("\t")
        k = cols.index("1_ground_force_vy")
        for j in range(i + 2, len(lines)):
            cells = lines[j].split("\t")
            cells[k] = "0"
            lines[j] = "\t".join(cells)
        return "\n".join(lines) + "\n"

    path = _copy_subject(tmp_path, root, mutate_grf=zero_left)
    proc = _run("inspect", path)
    assert proc.returncode == 2 and "heel contact" in proc.stderr


def test_model_set_scales_the_segments_and_refuses_problem_keys(root):
    """`slipocp model --set` overrides the subject file (segment masses follow the body mass, as the
    anthropometric tables scale); a problem key is a one-line error, exit 2."""
    base = json.loads(_run("model", root / "subjects" / "subject1.yaml", "--json").stdout)
    proc = _run("model", root / "subjects" / "subject1.yaml", "--json", "--set", "mass_kg=138")
    assert proc.returncode == 0, proc.stderr
    heavy = json.loads(proc.stdout)
    assert abs(heavy["total_mass_kg"] - 138.0) < 1e-9
    for seg, s in heavy["segments"].items():
        assert abs(s["mass_kg"] - 2 * base["segments"][seg]["mass_kg"]) < 1e-9, seg
    bad = _run("model", root / "subjects" / "subject1.yaml", "--set", "mesh.intervals=3")
    assert bad.returncode == 2 and "subject fields only" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
