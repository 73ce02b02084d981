"""OpenSim .sto/.mot and ExternalLoads .xml: real files, lossless round trips, one-line errors."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from slipocp.errors import InputError
from slipocp.formats.external_loads import read_external_loads, side_of_body
from slipocp.formats.kinematics import kinematics_to_si
from slipocp.formats.sto import read_sto, write_sto

GOOD_HEADER = "Coordinates\nversion=1\nnRows=3\nnColumns=3\ninDegrees=yes\nendheader\n"
GOOD_COLUMNS = "time\tpelvis_tx\tknee_angle_l\n"
GOOD_ROWS = "0\t0.5\t-10\n0.01\t0.51\t-12\n0.02\t0.52\t-14\n"


def _write(tmp_path: Path, text: str, name: str = "bad.mot") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _input_error(path: Path, call=read_sto) -> str:
    """The message of the InputError ``call(path)`` raises; it must be one line naming the file."""
    with pytest.raises(InputError) as info:
        call(path)
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message
    return message


# ----------------------------------------------------------------------------------------- real files
def test_reads_real_ik_file(shared_data):
    table = read_sto(shared_data / "subject01_walk_IK.mot")
    assert table.name == "Coordinates"
    assert table.in_degrees is True
    assert len(table) == 151 and table.values.shape == (151, 10)
    assert table.columns[0] == "pelvis_tilt" and "knee_angle_l" in table and "mtp_angle_l" not in table
    assert table.time[0] == 0.0 and table.time[-1] == pytest.approx(2.5)
    assert "Angles are in degrees." in table.comments
    assert table.column("pelvis_tx")[0] == pytest.approx(0.61213494)
    assert table.column("knee_angle_r")[1] == pytest.approx(-6.95176330)


def test_reads_real_grf_file_with_trailing_tabs(shared_data):
    table = read_sto(shared_data / "subject01_walk_grf.mot")
    assert table.name == "subject01_walk1_grf.mot"
    assert table.values.shape == (1501, 18)
    assert table.column("1_ground_force_vy")[1] == pytest.approx(28.77852948)


def test_real_ik_to_si_radians(shared_data):
    table = read_sto(shared_data / "subject01_walk_IK.mot")
    q = kinematics_to_si(table, ["pelvis_tx", "knee_angle_l"])
    np.testing.assert_array_equal(q["pelvis_tx"], table.column("pelvis_tx"))  # metres untouched
    np.testing.assert_allclose(q["knee_angle_l"], np.deg2rad(table.column("knee_angle_l")), rtol=0, atol=0)
    assert np.max(np.abs(q["knee_angle_l"])) < 2.0  # rad: the knee flexes about 65 deg in swing


def test_real_external_loads(shared_data):
    specs = read_external_loads(shared_data / "subject01_walk_grf.xml")
    assert set(specs) == {"left", "right"}
    left = specs["left"]
    assert left.applied_to_body == "calcn_l" and side_of_body(left.applied_to_body) == "l"
    assert (left.force_identifier, left.point_identifier, left.torque_identifier) == (
        "1_ground_force_v", "1_ground_force_p", "1_ground_torque_")
    assert left.force_expressed_in_body == "ground" and left.point_expressed_in_body == "ground"
    assert left.datafile == (shared_data / "subject01_walk_grf.mot").resolve()
    assert specs["right"].force_identifier == "ground_force_v" and not specs["right"].disabled


# ----------------------------------------------------------------------------------------- header parsing
def test_header_key_values_free_text_and_no_name(tmp_path):
    text = "version=1\nsome free text = with spaces\nmodel=gait10dof\ninDegrees=no\nendheader\n"
    table = read_sto(_write(tmp_path, text + "time x\n0 1\n1 2\n", "h.sto"))
    assert table.name == ""
    assert table.header == {"version": "1", "model": "gait10dof", "inDegrees": "no"}
    assert table.comments == ("some free text = with spaces",)
    assert table.in_degrees is False and table.columns == ("x",)  # whitespace-separated is accepted


def test_missing_in_degrees_is_none(tmp_path):
    table = read_sto(_write(tmp_path, "t\nendheader\ntime\tx\n0\t1\n", "n.sto"))
    assert table.in_degrees is None


def test_table_is_read_only_and_column_errors_name_file(tmp_path):
    path = _write(tmp_path, GOOD_HEADER + GOOD_COLUMNS + GOOD_ROWS, "ok.mot")
    table = read_sto(path)
    with pytest.raises(ValueError):
        table.values[0, 0] = 1.0
    message = _input_error(path, lambda p: read_sto(p).column("hip_flexion_l"))
    assert "hip_flexion_l" in message


def test_to_radians_only_once(tmp_path):
    table = read_sto(_write(tmp_path, GOOD_HEADER + GOOD_COLUMNS + GOOD_ROWS, "ok.mot"))
    rad = table.to_radians(["knee_angle_l"])
    assert rad.in_degrees is False
    assert rad.column("knee_angle_l")[0] == pytest.approx(math.radians(-10.0))
    assert rad.column("pelvis_tx")[0] == 0.5
    with pytest.raises(ValueError):
        rad.to_radians(["knee_angle_l"])


# ----------------------------------------------------------------------------------------- bad files
BAD_FILES = {
    "no endheader": (GOOD_HEADER.replace("endheader\n", "") + GOOD_COLUMNS + GOOD_ROWS, "endheader"),
    "no time column": (GOOD_HEADER + GOOD_COLUMNS.replace("time", "t") + GOOD_ROWS, "no 'time' column"),
    "ragged row": (GOOD_HEADER + GOOD_COLUMNS + GOOD_ROWS.replace("0.51\t-12", "0.51"), "ragged row"),
    "non-numeric": (GOOD_HEADER + GOOD_COLUMNS + GOOD_ROWS.replace("-12", "abc"), "not a number"),
    "nan": (GOOD_HEADER + GOOD_COLUMNS + GOOD_ROWS.replace("-12", "nan"), "'knee_angle_l' is nan at time 0.01"),
    "inf": (GOOD_HEADER + GOOD_COLUMNS + GOOD_ROWS.replace("0.52", "inf"), "'pelvis_tx' is inf at time 0.02"),
    "non-monotonic": (GOOD_HEADER + GOOD_COLUMNS + GOOD_ROWS.replace("0.02\t", "0.005\t"),
                      "not increasing at line 10: 0.005 s after 0.01 s"),
    "repeated time": (GOOD_HEADER + GOOD_COLUMNS + GOOD_ROWS.replace("0.02\t", "0.01\t"), "not increasing"),
    "duplicate column": (GOOD_HEADER + GOOD_COLUMNS.replace("pelvis_tx", "knee_angle_l") + GOOD_ROWS,
                         "duplicate column name 'knee_angle_l'"),
    "contradictory degrees": (GOOD_HEADER.replace("endheader", "inDegrees=no\nendheader") + GOOD_COLUMNS + GOOD_ROWS,
                              "contradictory inDegrees"),
    "bad degrees word": (GOOD_HEADER.replace("inDegrees=yes", "inDegrees=maybe") + GOOD_COLUMNS + GOOD_ROWS,
                         "inDegrees must be"),
    "truncated file": (GOOD_HEADER + GOOD_COLUMNS + GOOD_ROWS.rsplit("0.02", 1)[0], "nRows=3 but the file has 2"),
    "wrong nColumns": (GOOD_HEADER.replace("nColumns=3", "nColumns=4") + GOOD_COLUMNS + GOOD_ROWS, "nColumns=4"),
    "no rows": (GOOD_HEADER.replace("nRows=3\n", "") + GOOD_COLUMNS, "no data rows"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_file_is_one_line_input_error(tmp_path, case):
    text, expected = BAD_FILES[case]
    message = _input_error(_write(tmp_path, text))
    assert expected in message


def test_missing_file(tmp_path):
    assert "file not found" in _input_error(tmp_path / "absent.mot")


def test_good_file_reads(tmp_path):
    """The bad cases above are single edits of this file, which must itself be fine."""
    table = read_sto(_write(tmp_path, GOOD_HEADER + GOOD_COLUMNS + GOOD_ROWS))
    np.testing.assert_array_equal(table.time, [0.0, 0.01, 0.02])


# ----------------------------------------------------------------------------------------- degrees flag
def test_kinematics_missing_degrees_flag(tmp_path):
    path = _write(tmp_path, GOOD_HEADER.replace("inDegrees=yes\n", "") + GOOD_COLUMNS + GOOD_ROWS)
    message = _input_error(path, lambda p: kinematics_to_si(read_sto(p), ["knee_angle_l"]))
    assert "inDegrees missing: cannot tell degrees from radians" in message
    # translations alone need no flag
    assert kinematics_to_si(read_sto(path), ["pelvis_tx"])["pelvis_tx"][0] == 0.5


def test_kinematics_radians_flag_with_degree_values(tmp_path):
    rows = GOOD_ROWS.replace("-14", "-65")  # a knee at -65 "rad" is degrees
    path = _write(tmp_path, GOOD_HEADER.replace("inDegrees=yes", "inDegrees=no") + GOOD_COLUMNS + rows)
    message = _input_error(path, lambda p: kinematics_to_si(read_sto(p), ["knee_angle_l"]))
    assert "inDegrees=no" in message and "knee_angle_l" in message and "degrees" in message


def test_kinematics_missing_column(tmp_path):
    path = _write(tmp_path, GOOD_HEADER + GOOD_COLUMNS + GOOD_ROWS)
    message = _input_error(path, lambda p: kinematics_to_si(read_sto(p), ["knee_angle_l", "hip_flexion_r"]))
    assert "missing column 'hip_flexion_r'" in message


# ----------------------------------------------------------------------------------------- writing
def _awkward_values(rng, n):
    """Values that a %.6f or %g writer would not bring back exactly."""
    x = rng.normal(size=n) * 10.0 ** rng.integers(-300, 300, size=n)
    x[:4] = [0.1 + 0.2, -0.0, 5e-324, np.nextafter(1.0, 2.0)]
    return x


def test_write_read_is_lossless(tmp_path):
    rng = np.random.default_rng(0)
    time = np.cumsum(rng.uniform(1e-4, 1e-2, size=50))
    columns = {"pelvis_tx": _awkward_values(rng, 50), "knee_angle_l": rng.normal(size=50),
               "knee_angle_l_moment": _awkward_values(rng, 50)}
    path = write_sto(tmp_path / "out.sto", time, columns, name="Results", in_degrees=False,
                     angle_columns=["knee_angle_l"], comments=["seed=7", "written by a test"])
    table = read_sto(path)
    np.testing.assert_array_equal(table.time, time)
    for key, values in columns.items():
        np.testing.assert_array_equal(table.column(key), values)
    assert np.signbit(table.column("pelvis_tx")[1])  # -0.0 survives
    assert table.name == "Results" and table.in_degrees is False
    assert table.header["seed"] == "7" and table.comments == ("written by a test",)


def test_write_header_is_opensim_layout(tmp_path):
    path = write_sto(tmp_path / "q.mot", [0.0, 0.01], {"pelvis_tx": [1.0, 2.0], "hip_flexion_l": [0.1, 0.2]},
                     name="Coordinates", in_degrees=True, angle_columns=["hip_flexion_l"])
    lines = path.read_text().splitlines()
    assert lines[:6] == ["Coordinates", "version=1", "nRows=2", "nColumns=3", "inDegrees=yes", "endheader"]
    assert lines[6] == "time\tpelvis_tx\thip_flexion_l"
    assert lines[7].split("\t")[0] == "0"


def test_degrees_honoured_both_ways(tmp_path):
    time = np.linspace(0.0, 0.19, 20)
    knee = np.linspace(-1.2, 0.1, 20)  # rad
    tx = np.linspace(0.5, 0.7, 20)  # m
    path = write_sto(tmp_path / "deg.mot", time, {"pelvis_tx": tx, "knee_angle_l": knee}, name="Coordinates",
                     in_degrees=True, angle_columns=["knee_angle_l"])
    table = read_sto(path)
    assert table.in_degrees is True
    np.testing.assert_array_equal(table.column("knee_angle_l"), np.rad2deg(knee))  # stored in degrees
    np.testing.assert_array_equal(table.column("pelvis_tx"), tx)  # translations never converted
    q = kinematics_to_si(table, ["pelvis_tx", "knee_angle_l"])
    np.testing.assert_allclose(q["knee_angle_l"], knee, rtol=1e-15, atol=1e-16)
    np.testing.assert_array_equal(q["pelvis_tx"], tx)


def test_refuses_to_overwrite(tmp_path):
    path = write_sto(tmp_path / "r.sto", [0.0, 1.0], {"x": [1.0, 2.0]}, name="r", in_degrees=False)
    before = path.read_text()
    with pytest.raises(InputError, match="refusing to overwrite"):
        write_sto(path, [0.0, 1.0], {"x": [3.0, 4.0]}, name="r", in_degrees=False)
    assert path.read_text() == before
    write_sto(path, [0.0, 1.0], {"x": [3.0, 4.0]}, name="r", in_degrees=False, overwrite=True)
    np.testing.assert_array_equal(read_sto(path).column("x"), [3.0, 4.0])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.sto"]  # no temporary files left behind


@pytest.mark.parametrize("time, columns", [
    ([0.0, 0.0], {"x": [1.0, 2.0]}),           # time not increasing
    ([0.0, 1.0], {"x": [1.0]}),                # wrong length
    ([0.0, 1.0], {"x": [1.0, np.nan]}),        # would not read back
    ([0.0, 1.0], {"a b": [1.0, 2.0]}),         # whitespace in a name
])
def test_write_rejects_unreadable_tables(tmp_path, time, columns):
    with pytest.raises(ValueError):
        write_sto(tmp_path / "x.sto", time, columns, name="x", in_degrees=False)
    assert not (tmp_path / "x.sto").exists()


def test_write_into_missing_folder(tmp_path):
    with pytest.raises(InputError, match="output folder does not exist"):
        write_sto(tmp_path / "nope" / "x.sto", [0.0], {"x": [1.0]}, name="x", in_degrees=False)


# ----------------------------------------------------------------------------------------- ExternalLoads
XML = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="30000"><ExternalLoads name="grf"><objects>
  <ExternalForce name="left"><applied_to_body>calcn_l</applied_to_body>
    <force_identifier>{force}</force_identifier><point_identifier>1_p</point_identifier></ExternalForce>
</objects><datafile>grf.mot</datafile></ExternalLoads></OpenSimDocument>
"""


def test_external_loads_defaults(tmp_path):
    spec = read_external_loads(_write(tmp_path, XML.format(force="1_v"), "el.xml"))["left"]
    assert spec.force_expressed_in_body == "ground" and spec.torque_identifier is None
    assert spec.datafile == (tmp_path / "grf.mot").resolve()


@pytest.mark.parametrize("text, expected", [
    (XML.format(force=""), "has no <force_identifier>"),
    (XML.format(force="1_v").replace("</OpenSimDocument>", ""), "not valid XML"),
    ("<OpenSimDocument/>", "no <ExternalLoads>"),
])
def test_bad_external_loads(tmp_path, text, expected):
    message = _input_error(_write(tmp_path, text, "el.xml"), read_external_loads)
    assert expected in message


def test_side_of_body():
    assert side_of_body("calcn_l") == "l" and side_of_body("toes_r") == "r"
    with pytest.raises(InputError, match="pelvis"):
        side_of_body("pelvis")


# ------------------------------------------------------------------------------------------ issue 25.8
def test_sto_and_mot_files_honour_the_umask(tmp_path):
    """Issue 25.8: .mot/.sto were written with mkstemp's 0600 (others on a shared results folder
    could not read them); now 0666 & ~umask, as any file the user writes."""
    import os

    old = os.umask(0o022)
    try:
        p = write_sto(tmp_path / "a.mot", np.array([0.0, 0.01]), {"x": np.array([1.0, 2.0])}, name="a", in_degrees=False)
        assert (p.stat().st_mode & 0o777) == 0o644
        os.umask(0o007)
        p = write_sto(tmp_path / "b.sto", np.array([0.0, 0.01]), {"x": np.array([1.0, 2.0])}, name="b", in_degrees=False)
        assert (p.stat().st_mode & 0o777) == 0o660
    finally:
        os.umask(old)


def test_opensim_checks_never_write_beside_the_input_data(tmp_path, monkeypatch):
    """Issue 25.8: running the OpenSim cross-checks left opensim.log in the user's data folder
    (OpenSim's Logger opens it in the working directory, and loading a model moves the working
    directory to the model's folder).  The worker runs in the request's temporary folder and points
    the log there before anything is logged."""
    import subprocess
    import sys
    import types

    from slipocp.checks import opensim as osim_check
    from slipocp.checks import opensim_worker

    sinks = []
    fake = types.SimpleNamespace(Logger=types.SimpleNamespace(removeFileSink=lambda: sinks.append(None),
                                                               addFileSink=lambda p: sinks.append(p)))
    monkeypatch.setitem(sys.modules, "opensim", fake)
    opensim_worker._log_beside(str(tmp_path))
    assert sinks == [None, str(tmp_path / "opensim.log")]
    seen = {}

    def fake_run(cmd, **kw):
        seen.update(kw)
        with open(cmd[-1], "w") as fh:
            fh.write("{}")
        return subprocess.CompletedProcess(cmd, 0, "", "")

    monkeypatch.setattr(osim_check, "opensim_available", lambda: True)
    monkeypatch.setattr(osim_check.subprocess, "run", fake_run)
    assert osim_check.run_worker({"kind": "facts"}) == {}
    assert seen.get("cwd") and Path(seen["cwd"]).name.startswith("slipocp-osim-")
