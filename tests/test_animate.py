"""`slipocp animate` (issue 18 item 1): frames decode to the expected count and size, the figure sits
where the contact model has the feet, bad input is one line and exit 2.

The run folder is made without a solve (seconds, not minutes): subject 1's tracked data (the trial
window's splines) as the "dry motion", its GRF from slipocp's exact contact on that motion, and a
"slip trial" in a sweep folder that differs from it - the animation only reads files, so this
exercises all of it.
"""
from __future__ import annotations

import shutil
import subprocess
import sys

import numpy as np
import pytest

from slipocp.errors import InputError
from slipocp.reports.animate import animate, ffmpeg_exe, figure_points, load_scene

N_FRAMES = 5


def _write_motion(folder, stem, t, q, plant, floor):
    from slipocp.conventions import TRANSLATIONS
    from slipocp.formats.external_loads import grf_columns
    from slipocp.formats.sto import write_sto

    names = plant.pm.coordinate_names
    v = np.gradient(q, t, axis=1)
    f = plant.contact(None).forces.map(len(t))
    _, grf, cop = (np.asarray(x) for x in f(q, v, np.ones((2, len(t)))))
    write_sto(folder / f"{stem}kinematics.mot", t, {n: q[plant.idx(n)] for n in names}, name="kinematics",
              in_degrees=True, angle_columns=[n for n in names if n not in TRANSLATIONS])
    write_sto(folder / f"{stem}grf.mot", t, grf_columns(grf, cop, floor), name="grf", in_degrees=False)
    return grf


@pytest.fixture(scope="module")
def run_folder(root, tmp_path_factory):
    from slipocp.checks.opensim import motion_of_window, stack
    from slipocp.config import load_run_config, resolved_config
    from slipocp.data import extract_window, load_trial
    from slipocp.model.planar import foot_x_function
    from slipocp.model.plant import Plant
    from slipocp.results import RunFolder

    subject, problem = load_run_config(root / "subjects" / "subject1.yaml", [])
    plant = Plant(subject, problem.controls.joints)
    fx = foot_x_function(plant.pm)
    window = extract_window(load_trial(subject, fx), subject, fx)
    t, qd, _, _ = motion_of_window(window, 40)
    q = stack(plant.pm, qd, len(t))
    floor = subject.contact.floor_height_m
    with RunFolder(subject.name, "dry", tmp_path_factory.mktemp("results")) as run:
        run.write_config(resolved_config(subject, problem))
        grf = _write_motion(run.path, "", t, q, plant, floor)
        slip = q.copy()
        slip[plant.idx("knee_angle_l")] -= 0.3 * t / t[-1]      # a made-up "slip": knee drifts into flexion
        (run.path / "sweep" / "motions").mkdir(parents=True)
        _write_motion(run.path / "sweep" / "motions", "mu_0.30_", t, slip, plant, floor)
        run.write_json("summary.json", {"kind": "dry_tracking", "status": "converged", "note": "test fixture"})
        run.finish("converged")
    assert grf[1].max() > 100          # the leading foot is loaded in the window
    return run.final, plant


def test_gif_decodes_to_the_frames_and_size(run_folder, tmp_path):
    from PIL import Image

    run, _ = run_folder
    info = animate(run, [0.3], tmp_path / "slip.gif", frames=N_FRAMES, fps=10, dpi=40)
    assert info["size"] == [240, 240] and len(info["motions"]) == 2
    with Image.open(tmp_path / "slip.gif") as im:
        assert im.n_frames == N_FRAMES and im.size == (240, 240)


@pytest.mark.skipif(ffmpeg_exe() is None, reason="no ffmpeg (pip install 'slipocp[video]')")
def test_mp4_decodes_to_the_frames_and_size(run_folder, tmp_path):
    import imageio_ffmpeg

    run, _ = run_folder
    animate(run, [0.3], tmp_path / "slip.mp4", frames=N_FRAMES, fps=10, dpi=40)
    reader = imageio_ffmpeg.read_frames(str(tmp_path / "slip.mp4"))
    meta = next(reader)
    frames = list(reader)
    assert tuple(meta["size"]) == (240, 240) and len(frames) == N_FRAMES
    assert len(frames[0]) == 240 * 240 * 3


def test_png_frame_and_cli(run_folder, tmp_path, root):
    run, _ = run_folder
    out = tmp_path / "frame.png"
    proc = subprocess.run([sys.executable, "-m", "slipocp", "animate", str(run), "--mu", "0.3", "--out", str(out),
                           "--time", "0.1", "--dpi", "50"], capture_output=True, text=True, cwd=root)
    assert proc.returncode == 0, proc.stderr
    from PIL import Image

    with Image.open(out) as im:
        assert im.size == (300, 300)


def test_drawn_elements_are_where_the_contact_model_has_them(run_folder):
    """The figure's contact elements (Pinocchio forward kinematics) equal the contact model's own
    element positions (CasADi point kinematics) at a pose of the motion."""
    run, plant = run_folder
    subject, pm, feet, motions = load_scene(run, [0.3])
    q = motions[1].at(0.1)[0]
    pts = figure_points(pm, feet, q)["elements"]
    pos = np.asarray(plant.contact(None).elements(q, np.zeros_like(q), np.ones(2))[0])
    side = plant.contact(None).side_of
    for s in ("l", "r"):
        assert np.allclose(pts[s], pos[:2, side == s], atol=1e-12)


def test_bad_input_is_one_line_exit_2(run_folder, tmp_path, root):
    run, _ = run_folder
    bare = tmp_path / "bare"
    shutil.copytree(run, bare)
    (bare / "kinematics.mot").unlink()
    cases = [([str(bare)], "no dry motion"), ([str(run), "--mu", "0.55"], "saved: 0.3"),
             ([str(run), "--out", str(tmp_path / "x.avi")], "unknown extension")]
    for args, expect in cases:
        proc = subprocess.run([sys.executable, "-m", "slipocp", "animate", *args, "--quiet"], capture_output=True,
                              text=True, cwd=root)
        assert proc.returncode == 2, (args, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
        assert expect in proc.stderr, proc.stderr
    with pytest.raises(InputError):
        animate(run, [], tmp_path / "f.png", time_s=5.0)


@pytest.mark.parametrize("args, expect", [
    (["--fps", "0"], "--fps"), (["--fps", "100000"], "--fps"), (["--fps", "-1"], "--fps"),
    (["--dpi", "0"], "--dpi"), (["--dpi", "100000"], "--dpi"), (["--frames", "100000000"], "--frames"),
    (["--time", "nan"], "--time"), (["--mu", "nan"], "--mu"), (["--out", "/proc/x.png"], "cannot write"),
])
def test_frame_options_and_outputs_are_checked(run_folder, tmp_path, root, args, expect):
    """Issue 25.5: --fps 0 hung or divided by zero, --dpi 0 / 100000 and /proc outputs were tracebacks,
    --fps 100000 hung (a GIF of 0-ms frames); now one line, exit 2, before anything is drawn."""
    run, _ = run_folder
    out = ["--out", str(tmp_path / "a.gif")] if "--out" not in args else []
    proc = subprocess.run([sys.executable, "-m", "slipocp", "animate", str(run), *args, *out, "--quiet"],
                          capture_output=True, text=True, cwd=root, timeout=120)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert len(proc.stderr.strip().splitlines()) == 1 and expect in proc.stderr, proc.stderr
    assert not (tmp_path / "a.gif").exists()


def test_existing_output_is_never_overwritten_without_force(run_folder, tmp_path, root):
    """Issue 25.8: animate replaced an existing --out, and rewrote <run>/animation.* of a finished run
    folder, without being asked.  Now refused (exit 2) unless --force; --force replaces it whole."""
    run, _ = run_folder
    out = tmp_path / "keep.gif"
    out.write_bytes(b"someone's figure")
    cmd = [sys.executable, "-m", "slipocp", "animate", str(run), "--frames", "2", "--quiet"]
    proc = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True, cwd=root)
    assert proc.returncode == 2 and "--force" in proc.stderr and out.read_bytes() == b"someone's figure"
    own = tmp_path / "run"
    shutil.copytree(run, own)
    default = own / ("animation.mp4" if ffmpeg_exe() else "animation.gif")
    default.write_bytes(b"the first animation")
    proc = subprocess.run([*cmd[:4], str(own), *cmd[5:]], capture_output=True, text=True, cwd=root)
    assert proc.returncode == 2 and default.read_bytes() == b"the first animation", proc.stderr
    proc = subprocess.run([*cmd, "--out", str(out), "--force"], capture_output=True, text=True, cwd=root)
    assert proc.returncode == 0, proc.stderr
    from PIL import Image

    with Image.open(out) as im:
        assert im.n_frames == 2
    assert (out.stat().st_mode & 0o777) == 0o666 & ~_umask()
    assert not [p for p in tmp_path.iterdir() if ".partial" in p.name], "no temporary file is left"


def _umask() -> int:
    import os

    mask = os.umask(0)
    os.umask(mask)
    return mask
