"""Property-based tests (hypothesis, seeded and bounded): whatever a user feeds the configuration
loader, the ``--set`` parser or the .sto/.mot reader, the outcome is a valid object or an
:class:`InputError` - never another exception - and the table writer's output reads back exactly.

``derandomize=True`` makes every run draw the same examples (reproducible in CI); the example
counts keep the file well under 30 s.
"""
from __future__ import annotations

import atexit
import copy
import math
import shutil
import tempfile
import typing
from pathlib import Path

import numpy as np
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from slipocp.config import (
    Problem,
    Subject,
    apply_overrides,
    load_problem,
    read_yaml,
    split_overrides,
    validate,
)
from slipocp.errors import MAX_MESSAGE, InputError
from slipocp.formats.sto import header_line, read_sto, write_sto

ROOT = Path(__file__).resolve().parents[1]
SUBJECT = yaml.safe_load((ROOT / "subjects" / "subject1.yaml").read_text())
PROBLEM = yaml.safe_load((ROOT / "problems" / "paper_tracking.yaml").read_text())
TMP = Path(tempfile.mkdtemp(prefix="slipocp-props-"))  # one folder for all examples, removed at exit
atexit.register(shutil.rmtree, TMP, True)

SETTINGS = settings(derandomize=True, max_examples=150, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _field_paths(cls: type[BaseModel], prefix: str = "") -> list[str]:
    """Every field path of a configuration class, sections and leaves (e.g. contact, contact.a0)."""
    out = []
    for name, field in cls.model_fields.items():
        if name == "source_file":
            continue
        out.append(prefix + name)
        tp = field.annotation
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            out += _field_paths(tp, f"{prefix}{name}.")
    return out


SUBJECT_PATHS = _field_paths(Subject)
PROBLEM_PATHS = _field_paths(Problem)


# YAML-like values: what a user (or a typo) can put in a field
SCALARS = (st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.integers()
           | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=30)
           | st.sampled_from(["auto", "gcv", "mumps", "ma57", "l", "r", "1e-6", "radau", "..", "knee_angle_l",
                              "shear_l", "sheer_l", "exact", "yes", "", ".nan"]))
#: the values that broke things before (issue 11), drawn often
TRICKY = st.sampled_from([math.nan, math.inf, -math.inf, True, False, 0, -1, 0.0, -0.0, 1e308, 5e-324, 10**400,
                          None, "", [], {}, [math.nan, 1.0], [10.0, -120.0], {"sheer_l": 1.0}, {"pelvis_tilt": math.nan},
                          ["knee_l"], ["pelvis_tx"], "..", ".", "a/b", "x" * 300])
VALUES = TRICKY | SCALARS | st.recursive(SCALARS, lambda c: st.lists(c, max_size=4) | st.dictionaries(
    st.text(max_size=12), c, max_size=4), max_leaves=10)


def _has(tp, kinds) -> bool:
    return tp in kinds or any(_has(a, kinds) for a in typing.get_args(tp))


def _check_valid(model: BaseModel) -> None:
    """What a valid configuration guarantees: finite numbers, no booleans in number fields,
    a subject name that is one safe path component."""
    for name, field in type(model).model_fields.items():
        value = getattr(model, name)
        if isinstance(value, BaseModel):
            _check_valid(value)
            continue
        items = list(value.values()) if isinstance(value, dict) else list(value) if isinstance(value, tuple) else [value]
        for v in items:
            if isinstance(v, float):
                assert math.isfinite(v), (name, v)
            if _has(field.annotation, (int, float)) and not _has(field.annotation, (bool,)):
                assert not isinstance(v, bool), (name, v)
    if isinstance(model, Subject):
        assert Path(model.name).name == model.name and not model.name.startswith(".") and len(model.name) <= 64


def _set(data: dict, path: str, value) -> dict:
    data = copy.deepcopy(data)
    node = data
    *parents, leaf = path.split(".")
    for p in parents:  # parents are sections: dicts, or absent (defaults)
        node = node.setdefault(p, {})
    node[leaf] = value
    return data


def _outcome(fn):
    """Run ``fn``; an InputError must be one bounded line.  Any other exception fails the test."""
    try:
        result = fn()
    except InputError as exc:
        msg = str(exc)
        assert "\n" not in msg and len(msg) <= MAX_MESSAGE, msg[:300]
        return None
    _check_valid(result)
    return result


# ----------------------------------------------------------------------------------------- config
@SETTINGS
@given(path=st.sampled_from(SUBJECT_PATHS), value=VALUES)
def test_subject_random_value_in_random_field(path, value):
    _outcome(lambda: validate(Subject, _set(SUBJECT, path, value), Path("s.yaml")))


@SETTINGS
@given(path=st.sampled_from(PROBLEM_PATHS), value=VALUES)
def test_problem_random_value_in_random_field(path, value):
    _outcome(lambda: validate(Problem, _set(PROBLEM, path, value), Path("p.yaml")))


@SETTINGS
@given(doc=st.dictionaries(st.sampled_from([p.split(".")[0] for p in PROBLEM_PATHS]) | st.text(max_size=8),
                           VALUES, max_size=5))
def test_problem_file_random_document(doc):
    path = TMP / "problem.yaml"
    path.write_text(yaml.safe_dump(doc, allow_unicode=True))
    _outcome(lambda: load_problem(path))


YAML_TEXT = st.text(max_size=200) | st.lists(
    st.sampled_from(["a: 1", "b: [1, 2", "&x [1]", "*x", "c: *x", "- 1", "{", "}", "!!binary AAAA", "d: !!set {1}",
                     "? [1]\n: 2", "e: &y [*y]", "name: ..", "mesh: {intervals: true}", "'\\x00'", "\t", "%YAML 1.1",
                     "---", "...", "f: 0x1F", "g: 1_000", "h: .inf", "<<: {a: 1}", "i: !!python/object:os.system x"]),
    max_size=8).map("\n".join)


@SETTINGS
@given(text=YAML_TEXT)
def test_random_yaml_text(text):
    path = TMP / "text.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        data = read_yaml(path)
    except InputError as exc:
        assert "\n" not in str(exc) and len(str(exc)) <= MAX_MESSAGE
        return
    assert isinstance(data, dict)
    _outcome(lambda: validate(Problem, data, path))


@SETTINGS
@given(blob=st.binary(max_size=300))
def test_random_bytes_as_yaml_file(blob):
    path = TMP / "blob.yaml"
    path.write_bytes(blob)
    try:
        assert isinstance(read_yaml(path), dict)
    except InputError as exc:
        assert "\n" not in str(exc) and len(str(exc)) <= MAX_MESSAGE


# ----------------------------------------------------------------------------------------- --set
KEY_PART = st.sampled_from([p.split(".")[-1] for p in SUBJECT_PATHS + PROBLEM_PATHS] + ["subject", "", "x", " "])
KEYS = (st.sampled_from(["subject", "subject.", "contact", "trial.ik_file.x", "a..b", "", "tracking",
                         "subject.name", "contact.elements_per_foot", "ipopt.linear_solver", "trial.grf_cutoff_hz"])
        | st.lists(KEY_PART, min_size=1, max_size=4).map(".".join)
        | st.sampled_from(SUBJECT_PATHS + PROBLEM_PATHS + [f"subject.{p}" for p in SUBJECT_PATHS]) | st.text(max_size=20))
RAW = (st.text(max_size=40) | st.sampled_from(["true", "no", ".nan", "-.inf", "3", "[1, 2]", "{a: 1}", "&a [*a]",
                                                  "[", "null", "~", "1e-6", "0", "-5", "..", "ma57", "sheer_l"]))


@SETTINGS
@given(items=st.lists(st.tuples(KEYS, RAW).map(lambda kv: f"{kv[0]}={kv[1]}") | st.text(max_size=20), max_size=4))
def test_set_parser(items):
    def run():
        subj, prob = split_overrides(items)
        subject = validate(Subject, apply_overrides(SUBJECT, subj, Path("s.yaml")), Path("s.yaml"))
        problem = validate(Problem, apply_overrides(PROBLEM, prob, Path("p.yaml")), Path("p.yaml"))
        _check_valid(problem)
        return subject
    _outcome(run)


# ----------------------------------------------------------------------------------------- tables
FLOATS = st.floats(allow_nan=False, allow_infinity=False) | st.sampled_from(
    [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, -1.7976931348623157e308, 1e-300,
     0.1, 1 / 3])
COLUMN = st.text(st.characters(codec="utf-8"), min_size=1, max_size=12) | st.sampled_from(
    ["knee_angle_l", "1_ground_force_vy", "x", "=", "endheader", "nRows", "#"])
HEADER = st.text(max_size=40) | st.sampled_from(
    ["seed=1", "a\x85b", "a\u2028inDegrees=no", "\x0b", "  ", "x=y=z", "Angles are in degrees.", "key = value"])


@st.composite
def tables(draw):
    n = draw(st.integers(1, 6))
    time = np.array(sorted(set(draw(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=n, max_size=n)))))
    names = draw(st.lists(COLUMN, max_size=4, unique=True))
    columns = {c: np.array(draw(st.lists(FLOATS, min_size=len(time), max_size=len(time)))) for c in names}
    return time, columns


def _expected_header(name: str, comments: list[str]) -> tuple[str, tuple[str, ...], dict]:
    keys, texts = {}, []
    for c in map(header_line, comments):
        k, sep, v = c.partition("=")
        if sep and k.strip() and (k.strip()[0].isalpha() or k.strip()[0] == "_") and all(
                ch.isascii() and (ch.isalnum() or ch in "_.") for ch in k.strip()):
            keys[k.strip()] = v.strip()
        elif c:
            texts.append(c)
    return header_line(name), tuple(texts), keys


@SETTINGS
@given(table=tables(), name=HEADER, comments=st.lists(HEADER, max_size=3), in_degrees=st.booleans())
def test_table_round_trip_is_lossless(table, name, comments, in_degrees):
    time, columns = table
    path = TMP / "t.sto"
    try:
        write_sto(path, time, columns, name=name, in_degrees=in_degrees, comments=comments, overwrite=True)
    except ValueError:  # programming errors the writer refuses: a bad column name
        assert any(not c.isprintable() or any(ch.isspace() for ch in c) or c.lower() == "time" for c in columns)
        return
    except InputError as exc:  # header text that would change the table when read back
        assert "\n" not in str(exc)
        return
    read = read_sto(path)
    np.testing.assert_array_equal(read.time, time)
    assert read.columns == tuple(columns) and read.in_degrees is in_degrees
    for j, (c, v) in enumerate(columns.items()):
        assert np.array_equal(read.values[:, j], v) and np.array_equal(np.signbit(read.values[:, j]), np.signbit(v))
    exp_name, exp_comments, exp_keys = _expected_header(name, comments)
    assert read.name == exp_name and read.comments == exp_comments
    assert {k: read.header[k] for k in exp_keys} == exp_keys


@SETTINGS
@given(table=tables())
def test_angles_written_in_degrees_read_back_as_radians(table):
    from slipocp.conventions import TRANSLATIONS
    from slipocp.formats.kinematics import kinematics_to_si

    time, columns = table
    # hip/knee names are left out (tiny angles in them are refused as radians flagged degrees), and
    # so are the pelvis translations (never angles).  Hypothesis also draws names from the string
    # constants of the loaded modules, so "pelvis_tx" does come up.
    columns = {c: np.clip(v, -3.0, 3.0) for c, v in columns.items()
               if c.isidentifier() and c.lower() != "time" and c not in TRANSLATIONS
               and not c.startswith(("hip_flexion_", "knee_angle_"))}
    assume(columns)
    path = TMP / "deg.mot"
    write_sto(path, time, columns, name="Coordinates", in_degrees=True, angle_columns=list(columns), overwrite=True)
    q = kinematics_to_si(read_sto(path), list(columns))
    for c, v in columns.items():
        np.testing.assert_allclose(q[c], v, rtol=1e-15, atol=1e-300)


TABLE_LINE = st.sampled_from(["endheader", "EndHeader", "time\tx", "time x y", "x\ty", "0\t1", "0 1 2", "0.1\t2",
                              "nRows=2", "nRows=x", "inDegrees=yes", "inDegrees=maybe", "inDegrees=no", "nan\t1",
                              "0\tinf", "1e999\t1", "\t\t", "0\t1\t", "1_0\t2", "0\t\u0661", "0\t1\x0b2", "", " ",
                              "\r", "time\ttime", "version=1", "datarows=1", "\x00", "time\t\x85"]) | st.text(max_size=15)


@SETTINGS
@given(lines=st.lists(TABLE_LINE, max_size=10), sep=st.sampled_from(["\n", "\r\n", "\r", "\x85", "\u2028"]))
def test_garbage_tables_only_raise_input_error(lines, sep):
    path = TMP / "g.sto"
    path.write_text(sep.join(lines), encoding="utf-8", errors="surrogatepass", newline="")
    try:
        table = read_sto(path)
    except InputError as exc:
        assert "\n" not in str(exc) and len(str(exc)) <= MAX_MESSAGE
        return
    assert np.all(np.isfinite(table.values)) and np.all(np.diff(table.time) > 0) and len(table) >= 1


@SETTINGS
@given(blob=st.binary(max_size=200))
def test_garbage_bytes_only_raise_input_error(blob):
    path = TMP / "b.sto"
    path.write_bytes(blob)
    try:
        read_sto(path)
    except InputError as exc:
        assert "\n" not in str(exc) and len(str(exc)) <= MAX_MESSAGE
