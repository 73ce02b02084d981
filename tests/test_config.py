"""Bad subject files give one line naming the file and the field; the CLI exits 2, no traceback."""
from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from slipocp.config import load_subject
from slipocp.errors import InputError


def _subject_dict(root):
    return yaml.safe_load((root / "subjects" / "subject1.yaml").read_text())


def _write(tmp_path, root, data, touch_files=True):
    (tmp_path / "data").mkdir(exist_ok=True)
    if touch_files:
        for key in ("ik_file", "grf_file"):
            (tmp_path / data["trial"][key]).write_text("")
    (tmp_path / "problem.yaml").write_text("{}\n")
    data["problem"] = "problem.yaml"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_valid_subject_resolves_relative_paths(tmp_path, root):
    path = _write(tmp_path, root, _subject_dict(root))
    s = load_subject(path)
    assert s.trial.ik_file == (tmp_path / "data" / "subject1_dry_IK.mot").resolve()
    assert s.problem == (tmp_path / "problem.yaml").resolve()


CASES = {
    "missing field": (lambda d: d.pop("mass_kg"), "mass_kg", "missing"),
    "unknown key": (lambda d: d.update(weight_kg=70), "weight_kg", "unknown key"),
    "negative mass": (lambda d: d.update(mass_kg=-3), "mass_kg", "greater than"),
    "wrong type": (lambda d: d["contact"].update(a1="stiff"), "contact.a1", "number"),
    "bad leg": (lambda d: d.update(leading_leg="left"), "leading_leg", "'l' or 'r'"),
    "nested unknown": (lambda d: d["shoe"].update(colour="red"), "shoe.colour", "unknown key"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_subject_one_line(tmp_path, root, case):
    mutate, field, words = CASES[case]
    data = _subject_dict(root)
    mutate(data)
    path = _write(tmp_path, root, data)
    with pytest.raises(InputError) as exc:
        load_subject(path)
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg and f"'{field}'" in msg and words in msg


def test_missing_data_file(tmp_path, root):
    path = _write(tmp_path, root, _subject_dict(root), touch_files=False)
    with pytest.raises(InputError) as exc:
        load_subject(path)
    assert "trial.ik_file" in str(exc.value) and "file not found" in str(exc.value)


def test_cli_exits_2_without_traceback(tmp_path, root):
    data = _subject_dict(root)
    data["mass_kg"] = -3
    path = _write(tmp_path, root, data)
    proc = subprocess.run([sys.executable, "-m", "slipocp", "model", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "mass_kg" in lines[0] and str(path) in lines[0]


def test_cli_model_writes_loadable_urdf(tmp_path, root):
    out = tmp_path / "s1.urdf"
    proc = subprocess.run([sys.executable, "-m", "slipocp", "model", str(root / "subjects" / "subject1.yaml"),
                           "--urdf", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    from slipocp.model.urdf import load_urdf

    assert load_urdf(out).nq == 12
    again = subprocess.run([sys.executable, "-m", "slipocp", "model", str(root / "subjects" / "subject1.yaml"),
                            "--urdf", str(out)], capture_output=True, text=True)
    assert again.returncode == 2 and "overwrite" in again.stderr  # never silently overwritten
