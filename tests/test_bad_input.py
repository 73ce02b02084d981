"""Issue 11: bad input gives one line naming the file and the field (InputError, CLI exit 2) -
never a traceback, never a silent wrong result.  One regression test per defect found."""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import typing
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydantic import BaseModel

from slipocp import config
from slipocp.config import (
    Problem,
    Subject,
    apply_overrides,
    load_subject,
    parse_yaml,
    read_yaml,
    split_overrides,
    validate,
)
from slipocp.errors import MAX_MESSAGE, InputError
from slipocp.formats.kinematics import kinematics_to_si
from slipocp.formats.sto import header_line, read_sto, write_sto


# ----------------------------------------------------------------------------------------- helpers
def _one_line(exc: pytest.ExceptionInfo, *words: str) -> str:
    msg = str(exc.value)
    assert "\n" not in msg and len(msg) <= MAX_MESSAGE, msg
    for w in words:
        assert w in msg, (w, msg)
    return msg


@pytest.fixture(scope="module")
def subject_data(root) -> dict:
    return yaml.safe_load((root / "subjects" / "subject1.yaml").read_text())


@pytest.fixture(scope="module")
def problem_data(root) -> dict:
    return yaml.safe_load((root / "problems" / "paper_tracking.yaml").read_text())


def _subject(data: dict, *sets: str) -> Subject:
    return validate(Subject, apply_overrides(data, list(sets), Path("s.yaml")), Path("s.yaml"))


def _problem(data: dict, *sets: str) -> Problem:
    return validate(Problem, apply_overrides(data, list(sets), Path("p.yaml")), Path("p.yaml"))


def _copy_subject(folder: Path, root: Path, mutate_ik=None) -> Path:
    data = yaml.safe_load((root / "subjects" / "subject1.yaml").read_text())
    (folder / "data").mkdir(parents=True)
    for key in ("ik_file", "grf_file"):
        text = (root / "subjects" / data["trial"][key]).read_text()
        (folder / data["trial"][key]).write_text(mutate_ik(text) if key == "ik_file" and mutate_ik else text)
    shutil.copy(root / "problems" / "paper_tracking.yaml", folder / "problem.yaml")
    data["problem"] = "problem.yaml"
    path = folder / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "slipocp", *map(str, args)], capture_output=True, text=True)


def _clean_exit_2(proc, *words):
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and len(lines[0]) <= MAX_MESSAGE + 10, proc.stderr[:2000]
    for w in words:
        assert w in lines[0], (w, lines[0])


# ----------------------------------------------------------------------------------------- part 4
def _table(tmp_path, in_degrees: str, knee, hip, tilt=None) -> Path:
    n = len(knee)
    cols = ["knee_angle_l", "hip_flexion_l"] + (["pelvis_tilt"] if tilt is not None else [])
    rows = "".join(f"{0.01 * i}\t{knee[i]}\t{hip[i]}" + (f"\t{tilt[i]}" if tilt is not None else "") + "\n"
                   for i in range(n))
    path = tmp_path / "ik.mot"
    path.write_text(f"Coordinates\nversion=1\ninDegrees={in_degrees}\nendheader\ntime\t" + "\t".join(cols) + "\n" + rows)
    return path


def test_ik_in_radians_flagged_degrees_is_refused(tmp_path):
    t = np.linspace(0, 1, 50)
    path = _table(tmp_path, "yes", -0.6 - 0.5 * np.sin(6 * t), 0.4 * np.cos(6 * t))  # radians
    with pytest.raises(InputError) as exc:
        kinematics_to_si(read_sto(path), ["knee_angle_l", "hip_flexion_l"])
    _one_line(exc, str(path), "knee_angle_l", "hip_flexion_l", "set inDegrees=no")


def test_ik_in_degrees_flagged_radians_is_refused(tmp_path):
    t = np.linspace(0, 1, 50)
    path = _table(tmp_path, "no", -35 - 30 * np.sin(6 * t), 25 * np.cos(6 * t))  # degrees
    with pytest.raises(InputError) as exc:
        kinematics_to_si(read_sto(path), ["knee_angle_l", "hip_flexion_l"])
    _one_line(exc, str(path), "knee_angle_l", "hip_flexion_l", "set inDegrees=yes")


def test_degrees_of_a_real_gait_and_small_pelvis_tilt_pass(tmp_path):
    t = np.linspace(0, 1, 50)
    path = _table(tmp_path, "yes", -35 - 30 * np.sin(6 * t), 25 * np.cos(6 * t), 2 * np.sin(t))
    q = kinematics_to_si(read_sto(path), ["knee_angle_l", "hip_flexion_l", "pelvis_tilt"])
    assert np.max(np.abs(q["knee_angle_l"])) == pytest.approx(math.radians(65), rel=1e-2)
    # a table of pelvis tilt alone may stay within 3 deg: not enough to call it radians
    assert kinematics_to_si(read_sto(path), ["pelvis_tilt"])["pelvis_tilt"].max() < 0.05


def test_cli_inspect_refuses_radians_ik_flagged_degrees(tmp_path, root):
    def to_radians(text):
        lines = text.split("\n")
        i = lines.index("endheader")
        cols = lines[i + 1].split("\t")
        angle = [j for j, c in enumerate(cols) if c not in ("time", "pelvis_tx", "pelvis_ty")]
        for k in range(i + 2, len(lines)):
            if lines[k]:
                cells = lines[k].split("\t")
                for j in angle:
                    cells[j] = repr(math.radians(float(cells[j])))
                lines[k] = "\t".join(cells)
        return "\n".join(lines)

    _clean_exit_2(_cli("inspect", _copy_subject(tmp_path, root, to_radians)), "subject1_dry_IK.mot", "inDegrees=no")


@pytest.mark.parametrize("setting, words", [
    ("tracking.grf_weight.sheer_l=4", ["tracking.grf_weight", "sheer_l", "shear_l normal_l shear_r normal_r"]),
    ("tracking.rotation_weight.knee_l=2", ["tracking.rotation_weight", "knee_l", "pelvis_tilt"]),
])
def test_unknown_weight_keys(problem_data, setting, words):
    with pytest.raises(InputError) as exc:
        _problem(problem_data, setting)
    _one_line(exc, "p.yaml", *words)


def test_rotation_weight_must_be_a_tracked_rotation(problem_data):
    # mtp_angle_l is a coordinate, but not tracked here: its weight would be ignored
    with pytest.raises(InputError) as exc:
        _problem(problem_data, "tracking.rotation_weight.mtp_angle_l=2")
    _one_line(exc, "mtp_angle_l", "tracking.rotations")
    p = _problem(problem_data, "tracking.rotations=[mtp_angle_l]", "tracking.rotation_weight={mtp_angle_l: 2}")
    assert p.tracking.rotation_weight == {"mtp_angle_l": 2.0}
    assert config.GRF_CHANNELS == __import__("slipocp.conventions", fromlist=["GRF_CHANNELS"]).GRF_CHANNELS


@pytest.mark.parametrize("setting, where", [
    ("contact.elements_per_foot=true", "s"), ("contact.a1=yes", "s"), ("mass_kg=on", "s"),
    ("controls.nodes=true", "p"), ("ipopt.max_iter=false", "p"), ("tracking.grf_weight.shear_l=true", "p"),
])
def test_booleans_are_not_numbers(subject_data, problem_data, setting, where):
    with pytest.raises(InputError) as exc:
        _subject(subject_data, setting) if where == "s" else _problem(problem_data, setting)
    _one_line(exc, setting.split("=")[0], "boolean")


def test_numbers_written_loosely_still_load(subject_data, problem_data):
    # YAML 1.1 reads 1e-6 as a string and 15 as an int: both still mean numbers
    assert _problem(problem_data, "ipopt.tol=1e-6").ipopt.tol == 1e-6
    assert _subject(subject_data, "contact.elements_per_foot=15").contact.elements_per_foot == 15
    assert _subject(subject_data, "contact.a2=2").contact.a2 == 2.0


@pytest.mark.parametrize("value", ["-5", "0", ".nan", ".inf", "-.inf", "1e9", "fast"])
@pytest.mark.parametrize("field", ["kinematics_cutoff_hz", "grf_cutoff_hz"])
def test_cutoffs_must_be_positive(subject_data, field, value):
    with pytest.raises(InputError) as exc:
        _subject(subject_data, f"trial.{field}={value}")
    _one_line(exc, f"trial.{field}")


def test_cutoffs_accept_numbers_and_gcv(subject_data):
    s = _subject(subject_data, "trial.kinematics_cutoff_hz=gcv", "trial.grf_cutoff_hz=12.5")
    assert s.trial.kinematics_cutoff_hz == "gcv" and s.trial.grf_cutoff_hz == 12.5


# ----------------------------------------------------------------------------------------- part 5
def test_folder_and_binary_as_subject_file(tmp_path):
    with pytest.raises(InputError) as exc:
        load_subject(tmp_path)
    _one_line(exc, str(tmp_path), "folder")
    binary = tmp_path / "s.yaml"
    binary.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(InputError) as exc:
        load_subject(binary)
    _one_line(exc, str(binary), "not a text file")


def test_problem_file_is_a_folder(tmp_path, root, subject_data):
    path = _copy_subject(tmp_path, root)
    data = yaml.safe_load(path.read_text())
    data["problem"] = "."
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError) as exc:
        config.load_run_config(path)
    _one_line(exc, "folder")


@pytest.mark.parametrize("item", ["subject=3", "subject={}", "subject.=3", "a..b=1", "=1", ".mesh=2"])
def test_set_without_a_field(item):
    with pytest.raises(InputError) as exc:
        subj, prob = split_overrides([item])
        apply_overrides({"a": {"b": 1}}, subj + prob, Path("x.yaml"))
    _one_line(exc, "--set")


def test_set_through_a_value_is_refused(subject_data):
    with pytest.raises(InputError) as exc:
        _subject(subject_data, "trial.ik_file.x=1")
    _one_line(exc, "trial.ik_file", "is a value, not a section")


@pytest.mark.parametrize("item", ["contact=3", "trial=[1, 2]", "shoe=null"])
def test_set_replacing_a_section_with_a_scalar(subject_data, item):
    with pytest.raises(InputError) as exc:
        _subject(subject_data, item)
    _one_line(exc, item.split("=")[0])


def _float_fields(cls: type[BaseModel], prefix: str = ""):
    """(dotted path, shape) of every float field of ``cls`` and its sections: shape is 'scalar',
    'pair' (tuple of 2), 'tuple' (variable tuple) or 'dict'."""
    def has_float(tp) -> bool:
        return tp is float or any(has_float(a) for a in typing.get_args(tp))

    for name, field in cls.model_fields.items():
        tp = field.annotation
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            yield from _float_fields(tp, f"{prefix}{name}.")
        elif has_float(tp):
            origin, args = typing.get_origin(tp), typing.get_args(tp)
            if origin is tuple:
                yield f"{prefix}{name}", "tuple" if Ellipsis in args else "pair"
            elif origin is dict:
                yield f"{prefix}{name}", "dict"
            else:
                yield f"{prefix}{name}", "scalar"


SUBJECT_FLOATS = list(_float_fields(Subject))
PROBLEM_FLOATS = list(_float_fields(Problem))


def test_float_fields_found():
    names = {p for p, _ in SUBJECT_FLOATS + PROBLEM_FLOATS}
    assert {"contact.a0", "contact.floor_height_m", "trial.belt_speed_m_s", "trial.grf_cutoff_hz",
            "passive.knee_range_deg", "tracking.grf_weight", "ipopt.tol", "smoothing.continuation"} <= names
    assert len(names) > 70


def _bad(path: str, shape: str, x: float) -> str:
    key = {"tracking.rotation_weight": "pelvis_tilt", "tracking.grf_weight": "shear_l"}.get(path, "k")
    text = ".nan" if math.isnan(x) else (".inf" if x > 0 else "-.inf")
    return {"scalar": f"{path}={text}", "pair": f"{path}=[{text}, 1.0]", "tuple": f"{path}=[{text}]",
            "dict": f"{path}={{{key}: {text}}}"}[shape]


@pytest.mark.parametrize("x", [float("nan"), float("inf"), -float("inf")], ids=["nan", "inf", "-inf"])
def test_no_float_field_takes_nan_or_inf(subject_data, problem_data, x):
    for path, shape in SUBJECT_FLOATS:
        with pytest.raises(InputError) as exc:
            _subject(subject_data, _bad(path, shape, x))
        _one_line(exc, path)
    for path, shape in PROBLEM_FLOATS:
        with pytest.raises(InputError) as exc:
            _problem(problem_data, _bad(path, shape, x))
        _one_line(exc, path)


@pytest.mark.parametrize("setting, words", [
    ("tracking.rotations=[knee_l]", ["tracking.rotations", "knee_l", "knee_angle_l"]),
    ("tracking.rotations=[pelvis_tx]", ["tracking.rotations", "pelvis_tx"]),
    ("tracking.rotations=[knee_angle_l, knee_angle_l]", ["twice"]),
    ("controls.joints=[knee_l]", ["controls.joints", "knee_l", "hip_flexion_l"]),
    ("controls.joints=[pelvis_tilt]", ["controls.joints", "pelvis_tilt"]),
    ("controls.joints=[]", ["controls.joints", "at least one"]),
    ("initial_state.fit=[foo]", ["initial_state.fit", "foo"]),
    ("initial_state.fit=['speed:knee_l']", ["initial_state.fit", "speed:knee_l"]),
    ("initial_state.fit=['mtp_angle_{other}']", ["initial_state.fit", "placeholder"]),
])
def test_unknown_joint_names(problem_data, setting, words):
    with pytest.raises(InputError) as exc:
        _problem(problem_data, setting)
    _one_line(exc, "p.yaml", *words)


def test_joint_names_are_the_models(problem_data):
    from slipocp.conventions import COORDINATES

    p = _problem(problem_data, "initial_state.fit=['speed:mtp_angle_{leading}', pelvis_tx]")
    assert p.initial_state.fit[0] == "speed:mtp_angle_{leading}"
    from slipocp.config.problem import _model_rotations

    assert set(_model_rotations()) == set(COORDINATES) - {"pelvis_tx", "pelvis_ty"}


def test_unavailable_linear_solver(problem_data):
    assert config.linear_solver_available("mumps")  # the casadi wheel ships it
    with pytest.raises(InputError) as exc:
        _problem(problem_data, "ipopt.linear_solver=wsmp")
    _one_line(exc, "ipopt.linear_solver", "'mumps'")
    if config.linear_solver_available("ma57"):
        pytest.skip("HSL MA57 is installed here")
    with pytest.raises(InputError) as exc:
        _problem(problem_data, "ipopt.linear_solver=ma57")
    _one_line(exc, "ipopt.linear_solver", "ma57", "not available")


@pytest.mark.parametrize("setting, words", [
    ("contact.a2=-1", ["contact.a2", "[1, 4]", "2.2"]),
    ("contact.a4=-0.8", ["contact.a4", "(0, 3)", "0.8"]),
    ("contact.a5=0", ["contact.a5", "(0, 3]", "1.5"]),
    ("contact.a3=16000", ["contact.a3", "<= 0"]),
    ("contact.a0=0", ["contact.a0"]),
    ("contact.a6=0", ["contact.a6"]),
    ("passive.knee_range_deg=[10, -120]", ["passive.knee_range_deg", "min < max"]),
    ("passive.knee_range_deg=[0, 0]", ["passive.knee_range_deg", "min < max"]),
])
def test_out_of_range_values(subject_data, setting, words):
    with pytest.raises(InputError) as exc:
        _subject(subject_data, setting)
    _one_line(exc, "s.yaml", *words)


def test_paper_contact_values_are_valid(subject_data):
    c = _subject(subject_data).contact  # Neptune et al. (2000): a2 2.2, a4 0.8, a5 1.5
    assert (c.a2, c.a4, c.a5, c.a3) == (2.2, 0.8, 1.5, -16000.0)


@pytest.fixture
def fake_run(tmp_path, root):
    """A run folder that looks finished, with arrays of the right shapes (no solve needed)."""
    from slipocp.config import load_run_config, resolved_config

    folder = tmp_path / "run"
    folder.mkdir()
    subject, problem = load_run_config(root / "subjects" / "subject1.yaml")
    (folder / "config.yaml").write_text(yaml.safe_dump(resolved_config(subject, problem)))
    np.savez(folder / "solution.npz", method="ipopt", actuated=np.array(problem.controls.joints),
             t_nodes=np.linspace(0, 0.19, 20), u=np.zeros((7, 20)), q0=np.zeros(12), v0=np.zeros(12),
             t=np.linspace(0, 0.19, 5), q=np.zeros((12, 5)), v=np.zeros((12, 5)), grf=np.zeros((4, 5)))
    (folder / "summary.json").write_text(json.dumps({"status": "converged"}))
    return folder


def _npz(**arrays):
    def damage(f):
        good = dict(np.load(f / "solution.npz"))
        np.savez(f / "solution.npz", **{**good, **arrays})
    return damage


DAMAGE = {
    "config missing": ("config.yaml", lambda f: (f / "config.yaml").unlink()),
    "config garbled": ("config.yaml", lambda f: (f / "config.yaml").write_text("subject: [\n")),
    "config binary": ("config.yaml", lambda f: (f / "config.yaml").write_bytes(b"\xff\xfe\x00" * 9)),
    "config a list": ("config.yaml", lambda f: (f / "config.yaml").write_text("- 1\n")),
    "config no subject": ("config.yaml", lambda f: (f / "config.yaml").write_text("problem: {}\n")),
    "config bad subject": ("config.yaml", lambda f: (f / "config.yaml").write_text(
        (f / "config.yaml").read_text().replace("mass_kg: 69.0", "mass_kg: heavy"))),
    "config a folder": ("config.yaml", lambda f: ((f / "config.yaml").unlink(), (f / "config.yaml").mkdir())),
    "solution missing": ("solution.npz", lambda f: (f / "solution.npz").unlink()),
    "solution garbled": ("solution.npz", lambda f: (f / "solution.npz").write_bytes(b"PK\x03\x04garbage")),
    "solution text": ("solution.npz", lambda f: (f / "solution.npz").write_text("hello")),
    "solution npy": ("solution.npz", lambda f: np.save(f / "x.npy", np.zeros(3)) or (f / "x.npy").rename(
        f / "solution.npz")),
    "solution lacks u": ("solution.npz", lambda f: np.savez(f / "solution.npz", q0=np.zeros(12))),
    "solution u shape": ("solution.npz", _npz(u=np.zeros((7, 3)))),
    "solution q0 shape": ("solution.npz", _npz(q0=np.zeros(3))),
    "solution nan": ("solution.npz", _npz(u=np.full((7, 20), np.nan))),
    "solution time back": ("solution.npz", _npz(t_nodes=np.linspace(0.19, 0, 20))),
    "solution bad joint": ("solution.npz", _npz(actuated=np.array(["knee_l"] * 7))),
    "solution pelvis joint": ("solution.npz", _npz(actuated=np.array(["pelvis_tilt"] * 7))),
    "summary garbled": ("summary.json", lambda f: (f / "summary.json").write_text("{not json")),
    "summary a list": ("summary.json", lambda f: (f / "summary.json").write_text("[1]")),
    "summary missing": ("summary.json", lambda f: (f / "summary.json").unlink()),
    "summary binary": ("summary.json", lambda f: (f / "summary.json").write_bytes(b"\xff\xfe\x00{")),
    "summary peak_rcof list": ("summary.json", lambda f: (f / "summary.json").write_text('{"peak_rcof": [1]}')),
    # issue 25.8: a damaged value inside peak_rcof was a TypeError in the sweep's arithmetic
    "summary peak_rcof.simulated abc": ("peak_rcof.simulated", lambda f: (f / "summary.json").write_text(
        '{"status": "converged", "peak_rcof": {"simulated": "abc"}}')),
    "summary peak_rcof.experimental true": ("peak_rcof.experimental", lambda f: (f / "summary.json").write_text(
        '{"status": "converged", "peak_rcof": {"experimental": true}}')),
}


def test_fake_run_loads(fake_run):
    from slipocp.results.load import load_run

    subject, problem, sol, summary = load_run(fake_run)
    assert subject.name == "subject1" and sol["u"].shape == (7, 20) and summary["status"] == "converged"


@pytest.mark.parametrize("case", list(DAMAGE))
def test_damaged_run_folder(fake_run, case):
    from slipocp.results.load import load_run

    name, damage = DAMAGE[case]
    damage(fake_run)
    with pytest.raises(InputError) as exc:
        load_run(fake_run)
    _one_line(exc, str(fake_run), name if name != "summary.json" or case != "summary missing" else "")


def test_results_root_that_is_a_file(tmp_path, root, capsys):
    from slipocp.cli import main

    f = tmp_path / "f"
    f.write_text("x")
    for bad in (f, f / "sub"):
        assert main(["solve", str(root / "subjects" / "subject1.yaml"), "--results", str(bad)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "--results" in err and str(bad) in err


def test_unwritable_urdf(root, tmp_path):
    from slipocp.model.planar import build_model
    from slipocp.model.urdf import write_urdf

    pm = build_model(load_subject(root / "subjects" / "subject1.yaml", check_files=False))
    f = tmp_path / "f"
    f.write_text("x")
    for bad in (Path("/proc/x.urdf"), f / "x.urdf", tmp_path):
        with pytest.raises(InputError) as exc:
            write_urdf(pm, bad)
        _one_line(exc, str(bad))


@pytest.mark.parametrize("case", ["folder", "set subject", "urdf", "sweep"])
def test_cli_exit_2_one_line(tmp_path, root, fake_run, case):
    """End to end through ``python -m slipocp``: exit 2 and one line, for cases that used to print
    a traceback (cheap ones: they fail before any model or solve)."""
    subject = root / "subjects" / "subject1.yaml"
    (fake_run / "solution.npz").write_text("hello")
    args = {"folder": ("model", tmp_path), "set subject": ("inspect", subject, "--set", "subject=3"),
            "urdf": ("model", subject, "--urdf", "/proc/x.urdf"), "sweep": ("sweep", fake_run, "--mu", "0.5")}[case]
    words = {"folder": [str(tmp_path)], "set subject": ["subject.mass_kg"], "urdf": ["/proc/x.urdf"],
             "sweep": ["solution.npz"]}[case]
    _clean_exit_2(_cli(*args), *words)


# ----------------------------------------------------------------------------------------- part 6
@pytest.mark.parametrize("name", ["..", ".", ".hidden", "a/b", "a\\b", "x" * 65, "", "a b", "../x"])
def test_unsafe_subject_names(subject_data, name):
    with pytest.raises(InputError) as exc:
        _subject({**subject_data, "name": name})
    _one_line(exc, "name")


@pytest.mark.parametrize("name", ["subject1", "opensim_subject01", "s-1.v2", "x" * 64, "_a"])
def test_safe_subject_names(subject_data, name):
    assert _subject({**subject_data, "name": name}).name == name


# ----------------------------------------------------------------------------------------- part 8
def _bomb(levels: int, width: int = 9) -> str:
    out = ['l0: &l0 "lol"']
    out += [f"l{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * width) + "]" for k in range(1, levels + 1)]
    return "\n".join(out) + "\n"


def test_yaml_alias_bomb_is_refused_quickly(tmp_path, root):
    text = (root / "subjects" / "subject1.yaml").read_text()
    path = tmp_path / "bomb.yaml"
    path.write_text(_bomb(9) + text.replace("description:", "description: *l9\nold_description:"))
    with pytest.raises(InputError) as exc:
        load_subject(path)
    _one_line(exc, str(path), "aliases expand")


def test_small_alias_use_is_fine():
    assert parse_yaml("a: &x [1, 2]\nb: *x\n") == {"a": [1, 2], "b": [1, 2]}


@pytest.mark.parametrize("text", ["a: &a [*a]\n", "&a {b: *a}\n"])
def test_recursive_alias(text):
    with pytest.raises(InputError, match="recursive"):
        parse_yaml(text)


def test_deep_nesting():
    with pytest.raises(InputError, match="nested too deeply"):
        parse_yaml("[" * 100_000)


def test_oversized_yaml(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text("name: s\n#" + "x" * 1_100_000 + "\n")
    with pytest.raises(InputError) as exc:
        read_yaml(path)
    _one_line(exc, str(path), "larger than")


def test_messages_quoting_big_values_are_bounded(subject_data):
    for value in ["9" * 100_000, "[" + ", ".join(["1"] * 50_000) + "]"]:
        with pytest.raises(InputError) as exc:
            _subject(subject_data, f"mass_kg={value}")
        assert len(_one_line(exc, "mass_kg")) < 600
    with pytest.raises(InputError) as exc:
        _subject(subject_data, f"{'k' * 100_000}=1")
    _one_line(exc)


def test_input_error_is_one_bounded_line():
    e = InputError("x\n" * 10**6, "/some/file\n.yaml", "a" * 10**5)
    assert "\n" not in str(e) and len(str(e)) <= MAX_MESSAGE and str(e).startswith("/some/file .yaml: field 'aaa")


# ----------------------------------------------------------------------------------------- part 9
T, X = np.array([0.0, 0.01]), np.array([1.0, 2.0])


@pytest.mark.parametrize("comment", ["a\x85b", "a\x0bb", "a\x0cb", "a\x1cb\x1dc\x1ed", "a\u2028inDegrees=no",
                                     "a\u2029b", "  padded  ", "line\r\nbreak", "tab\there"])
def test_header_text_with_line_separators_round_trips(tmp_path, comment):
    path = write_sto(tmp_path / "x.sto", T, {"x": X}, name="T\x85name", in_degrees=False, comments=[comment])
    table = read_sto(path)
    assert table.comments == (header_line(comment),) and table.name == "T name"
    assert table.in_degrees is False and table.header["nRows"] == "2"
    np.testing.assert_array_equal(table.column("x"), X)


@pytest.mark.parametrize("comment", ["nRows=7", "inDegrees=no", "indegrees = yes", "nColumns=1", "version=2",
                                     "endheader", " EndHeader ", "end\x85header"])
def test_comments_that_would_break_the_table(tmp_path, comment):
    if comment == "end\x85header":  # becomes "end header": harmless text
        write_sto(tmp_path / "x.sto", T, {"x": X}, name="T", in_degrees=False, comments=[comment])
        assert read_sto(tmp_path / "x.sto").comments == ("end header",)
        return
    with pytest.raises(InputError) as exc:
        write_sto(tmp_path / "x.sto", T, {"x": X}, name="T", in_degrees=False, comments=[comment])
    _one_line(exc, str(tmp_path / "x.sto"))
    assert not (tmp_path / "x.sto").exists()


def test_name_and_duplicate_keys_and_unencodable(tmp_path):
    for kwargs in ({"name": "a=b"}, {"name": "T", "comments": ["seed=1", "seed=2"]},
                   {"name": "T", "comments": ["bad \ud800"]}):
        with pytest.raises(InputError):
            write_sto(tmp_path / "x.sto", T, {"x": X}, in_degrees=False, **kwargs)
    with pytest.raises(ValueError):
        write_sto(tmp_path / "x.sto", T, {"x\ud800": X}, name="T", in_degrees=False)
    path = write_sto(tmp_path / "x.sto", T, {"x": X}, name="T", in_degrees=False, comments=["seed=1", "ok"])
    assert read_sto(path).header["seed"] == "1" and read_sto(path).comments == ("ok",)


def test_reader_splits_lines_only_at_newlines(tmp_path):
    path = tmp_path / "r.sto"
    path.write_text("T\nnote\x85endheader\nversion=1\r\ninDegrees=no\r\nendheader\r\ntime\tx\r\n0\t1\r\n0.1\t2\r\n",
                    newline="")
    table = read_sto(path)
    assert table.comments == ("note\x85endheader",) and table.in_degrees is False
    np.testing.assert_array_equal(table.column("x"), [1, 2])


@pytest.mark.parametrize("row", ["0\t1\x0b2", "0\t1_0", "0\t\u0661", "0\t1\x85"])
def test_reader_refuses_odd_numbers(tmp_path, row):
    path = tmp_path / "r.sto"
    path.write_text("T\nendheader\ntime\tx\n" + row + "\n")
    with pytest.raises(InputError) as exc:
        read_sto(path)
    _one_line(exc, str(path), "line 4")


def test_binary_summary_is_a_one_line_input_error(tmp_path):
    """A summary.json that is not text (a copied binary, a truncated download) names the file."""
    from slipocp.results.folder import read_summary

    (tmp_path / "summary.json").write_bytes(b"\xff\xfe\x00\x81 not json")
    with pytest.raises(InputError, match="summary.json"):
        read_summary(tmp_path)


# ----------------------------------------------------------------------------------------- issue 25
@pytest.mark.parametrize("setting, words", [
    ("contact.a1=1e300", ["a0 a1", "element stiffness"]), ("contact.a0=1e300", ["a0 a1"]),
    ("contact.a1=1", ["a0 a1", "[100"]), ("contact.a6=1e300", ["a0 a6"]), ("contact.a3=-1e300", ["a0 |a3|"]),
])
def test_contact_coefficients_that_overflow_are_refused(subject_data, setting, words):
    """Issue 25.8: contact.a1: 1e300 passed validation, then overflowed the contact forces (a
    traceback in the initial fit, or a zero GRF accepted); the element's own coefficients a0 a1,
    a0 |a3|, a0 a6 are now bounded to where a shoe stands on a floor."""
    with pytest.raises(InputError) as exc:
        _subject(subject_data, setting)
    _one_line(exc, "contact", *words)


def test_contact_values_of_the_shipped_and_test_subjects_pass(subject_data):
    assert _subject(subject_data, "contact.a1=1.0e9").contact.a1 == 1.0e9     # tests/test_data.py's stiff subject


@pytest.mark.parametrize("text, key", [("a: 1\nb: 2\na: 3\n", "'a'"),
                                       ("variants:\n  baseline: []\n  x: [a=1]\n  baseline: [b=2]\n", "'baseline'")])
def test_duplicate_yaml_keys_are_refused(text, key):
    """Issue 25.8: YAML keeps the last of two equal keys silently - a study's second variant
    'baseline' replaced the first unseen.  Merge keys (<<) may still be overridden."""
    with pytest.raises(InputError) as exc:
        parse_yaml(text)
    _one_line(exc, "duplicate key", key)
    assert parse_yaml("b: &b {x: 1}\nc:\n  <<: *b\n  x: 2\n") == {"b": {"x": 1}, "c": {"x": 2}}


@pytest.mark.parametrize("kind", ["/dev/zero", "fifo"])
def test_special_files_as_yaml_are_refused_not_read(tmp_path, root, kind):
    """Issue 25.5: `inspect /dev/zero` read forever (stat size 0), a FIFO blocked forever."""
    path = Path("/dev/zero") if kind == "/dev/zero" else tmp_path / "fifo.yaml"
    if kind == "fifo":
        os.mkfifo(path)
    proc = subprocess.run([sys.executable, "-m", "slipocp", "inspect", str(path)], capture_output=True, text=True,
                          cwd=root, timeout=60)
    _clean_exit_2(proc, str(path), "not a regular file")


@pytest.mark.parametrize("item, field", [("ipopt.max_iter=abc", "ipopt.max_iter"), ("ipopt.max_itr=3", "ipopt.max_itr"),
                                         ("contact.a1=1e300", "contact")])
def test_set_errors_name_the_override_not_the_file(root, item, field):
    """Issue 25.8: a bad --set value was reported against the (fine) file."""
    proc = _cli("inspect", root / "subjects" / "subject1.yaml", "--set", item)
    _clean_exit_2(proc, f"--set {item}", field)
    assert "paper_tracking.yaml" not in proc.stderr and "subject1.yaml" not in proc.stderr
