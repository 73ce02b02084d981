"""`slipocp animate`: watch a slip - a sagittal stick figure of a run's dry motion with slip trials overlaid.

People would rather watch a slip than read its angles.  Everything drawn comes from the run folder's
own files, placed by the Pinocchio model's forward kinematics:

* the dry motion: ``kinematics.mot`` + ``grf.mot`` of the run folder (the collocation solution);
* slip trials: ``<run>/<sweep folder>/motions/mu_<mu>_kinematics.mot`` + ``_grf.mot``, written by
  ``slipocp sweep`` (:func:`slipocp.slip.sweep._write_motions`); a μ without a saved motion is an error
  naming the μ values there are (nothing is re-simulated behind the user's back);
* the subject (model, shoe, contact elements) from the run's resolved ``config.yaml``.

Each frame draws trunk, pelvis, both legs and feet, each foot's contact elements (filled where they
are below the floor, i.e. loaded), and each foot's GRF as an arrow at its centre of pressure
(1 body weight = :data:`ARROW_M_PER_BW` m), with time and μ in the labels.  Motions are interpolated
linearly to common frame times (their samples: collocation points / 1 kHz).

Writers (by the extension of ``--out``): ``.mp4`` through ffmpeg from imageio-ffmpeg (optional extra
``video``), ``.gif`` through Pillow, ``.png`` one frame at ``--time`` (the README figure).
"""
from __future__ import annotations

import math
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
import pinocchio as pin
from tqdm import tqdm

from slipocp.config import Subject, read_yaml, validate
from slipocp.errors import InputError
from slipocp.formats.files import link_no_clobber, umask_mode
from slipocp.formats.kinematics import kinematics_to_si
from slipocp.formats.sto import read_sto
from slipocp.model.contact import foot_contacts
from slipocp.model.planar import build_model

#: GRF arrow length per body weight [m]
ARROW_M_PER_BW = 0.5
#: GRF below this is not drawn [N]
GRF_DRAW_N = 10.0
SLIP_COLOURS = ("tab:red", "tab:blue", "tab:orange", "tab:purple", "tab:green", "tab:brown")
_MOTION = re.compile(r"^mu_([0-9]+(?:\.[0-9]+)?)_kinematics\.mot$")


@dataclass
class Motion:
    """One motion to draw: label, colour, samples t (n,), q (nq, n) [SI], grf (4, n), cop_x (2, n)."""

    label: str
    colour: str
    t: np.ndarray
    q: np.ndarray
    grf: np.ndarray
    cop_x: np.ndarray

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, grf, cop_x) linearly interpolated at t (held at the ends)."""
        def lerp(x):
            return np.array([np.interp(t, self.t, row) for row in x])
        return lerp(self.q), lerp(self.grf), lerp(self.cop_x)


def read_motion(kin: Path, grf: Path, pm, label: str, colour: str) -> Motion:
    """A kinematics .mot (degrees or radians per its header) + its GRF .mot in the run-folder layout
    (right ``ground_force_*``, left ``1_ground_force_*``)."""

    for f in (kin, grf):
        if not f.is_file():
            raise InputError("file not found (expected the motion's kinematics and GRF files)", f)
    table = read_sto(kin)
    missing = [c for c in pm.coordinate_names if c not in table]
    if missing:
        raise InputError(f"missing coordinate column(s) {' '.join(missing)}", kin)
    named = kinematics_to_si(table, list(pm.coordinate_names))
    q = np.vstack([named[c] for c in pm.coordinate_names])
    g = read_sto(grf)
    cols = {}
    for side, prefix in (("l", "1_"), ("r", "")):
        for key in ("vx", "vy", "px"):
            name = f"{prefix}ground_force_{key}"
            if name not in g:
                raise InputError(f"missing column {name}", grf)
            cols[side, key] = np.interp(table.time, g.time, g.column(name))
    forces = np.vstack([cols["l", "vx"], cols["l", "vy"], cols["r", "vx"], cols["r", "vy"]])
    cop = np.vstack([cols["l", "px"], cols["r", "px"]])
    return Motion(label, colour, np.asarray(table.time, float), q, forces, cop)


def sweep_motions(run: Path) -> dict[float, tuple[Path, Path]]:
    """μ -> (kinematics, grf) of every slip trial saved under the run's sweep folders (the first
    folder in name order wins when two hold the same μ)."""
    out: dict[float, tuple[Path, Path]] = {}
    for folder in sorted(p for p in run.glob("*/motions") if p.is_dir()):
        for f in sorted(folder.iterdir()):
            m = _MOTION.match(f.name)
            if m:
                out.setdefault(round(float(m.group(1)), 6), (f, f.with_name(f.name.replace("_kinematics", "_grf"))))
    return out


def load_scene(run: Path, mus: Sequence[float] = ()):
    """(subject, PlanarModel, feet, motions): the run's dry motion first, then one per requested μ.
    ``run``: a dry run folder (the job checks it with :func:`slipocp.results.open_run` first)."""
    for name in ("kinematics.mot", "grf.mot"):
        if not (run / name).is_file():
            raise InputError(f"no dry motion: {name} not found (expected a dry run folder of `slipocp solve`)", run)
    cfg_path = run / "config.yaml"
    cfg = read_yaml(cfg_path)
    if not isinstance(cfg.get("subject"), dict):
        raise InputError("missing section (expected the resolved configuration of the run)", cfg_path, "subject")
    subject = validate(Subject, cfg["subject"], cfg_path, "subject")
    pm = build_model(subject)
    feet = foot_contacts(pm, subject.shoe, subject.contact)
    motions = [read_motion(run / "kinematics.mot", run / "grf.mot", pm, "dry (solved, μ = 1)", "black")]
    saved = sweep_motions(run)
    for k, mu in enumerate(mus):
        key = round(float(mu), 6)
        if key not in saved:
            have = " ".join(f"{m:g}" for m in sorted(saved)) or "none (run `slipocp sweep RUN` first)"
            raise InputError(f"no slip trial saved for mu = {mu:g}; saved: {have}", run, "--mu")
        kin, grf = saved[key]
        motions.append(read_motion(kin, grf, pm, f"slip, leading foot μ = {mu:g}", SLIP_COLOURS[k % len(SLIP_COLOURS)]))
    return subject, pm, feet, motions


# ------------------------------------------------------------------------------- geometry
def figure_points(pm, feet, q: np.ndarray) -> dict:
    """Sagittal points [m] (x, y) of one pose, by Pinocchio forward kinematics: ``lines`` (list of
    (2, k) polylines: trunk, pelvis, legs, feet) and ``elements`` side -> (2, K) contact elements."""

    model, data = pm.model, pm.model.createData()
    pin.forwardKinematics(model, data, q)

    def at(joint: str, local=(0.0, 0.0, 0.0)) -> np.ndarray:
        return data.oMi[pm.joint_of[joint]].act(np.asarray(local, float))[:2]

    torso = pm.skeleton.segments["torso"]
    head = 2.0 * np.asarray(torso.com, float)                   # trunk line to twice the HAT's COM
    lines = [np.column_stack([at("pelvis"), at("torso"), at("torso", head)])]
    elements = {}
    for s in ("l", "r"):
        foot = feet[s]
        pts = np.column_stack([data.oMi[int(j)].act(p)[:2] for j, p in zip(foot.joint_ids, foot.local_points.T)])
        elements[s] = pts
        heel, toe = pts[:, 0], pts[:, -1]          # element rows run heel -> toe (contact.foot_contacts)
        lines.append(np.column_stack([at("torso"), at("pelvis"), at(f"femur_{s}"), at(f"tibia_{s}"),
                                      at(f"calcn_{s}"), heel, at(f"toes_{s}"), toe]))
        lines.append(np.column_stack([at(f"calcn_{s}"), at(f"toes_{s}")]))
    return {"lines": lines, "elements": elements}


def _bounds(pm, feet, motions: Sequence[Motion], times: np.ndarray) -> tuple[tuple, tuple]:
    pts = []
    for m in motions:
        for t in (times[0], times[len(times) // 2], times[-1]):
            fp = figure_points(pm, feet, m.at(t)[0])
            pts += [ln for ln in fp["lines"]] + list(fp["elements"].values())
    allp = np.hstack(pts)
    x0, x1 = allp[0].min() - 0.25, allp[0].max() + 0.45
    y0, y1 = min(allp[1].min(), 0.0) - 0.08, allp[1].max() + 0.1
    return (x0, x1), (y0, y1)


# ------------------------------------------------------------------------------- drawing
class Scene:
    """The figure and its artists, updated in place for each frame (matplotlib.animation)."""

    def __init__(self, subject, pm, feet, motions: Sequence[Motion], times: np.ndarray, dpi: int = 100,
                 size_in: tuple = (6.0, 6.0)):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        self.pm, self.feet, self.motions, self.times = pm, feet, list(motions), times
        self.floor = float(subject.contact.floor_height_m)
        self.bw = pm.total_mass * 9.80665
        self.fig, self.ax = plt.subplots(figsize=size_in, dpi=dpi)
        (x0, x1), (y0, y1) = _bounds(pm, feet, motions, times)
        ax = self.ax
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.axhline(self.floor, color="0.4", lw=1.5)
        ax.fill_between([x0, x1], [y0, y0], [self.floor, self.floor], color="0.9", zorder=0)
        ax.set_xlabel(f"x (m, anterior)\narrows: GRF at the CoP ({ARROW_M_PER_BW:g} m = 1 body weight); "
                      "filled dots: contact elements below the floor", fontsize=8)
        ax.set_ylabel("y (m, up)")
        self.artists = []
        for m in self.motions:
            # trunk, leading leg + foot solid, the other leg dashed
            lead = 1 if subject.leading_leg == "l" else 3
            dry = m is self.motions[0]       # the dry motion on top, thin, so the slips show beneath it
            lines = [ax.plot([], [], "-o" if i in (0, lead, lead + 1) else "--o", color=m.colour,
                             lw=1.5 if dry else 2.5, ms=2.5, zorder=4 if dry else 3,
                             alpha=(0.9 if dry else 0.7) * (1.0 if i in (0, lead, lead + 1) else 0.6),
                             label=m.label if i == 0 else None)[0] for i in range(5)]
            dots = {s: ax.scatter([], [], s=10, color=m.colour, alpha=0.8) for s in ("l", "r")}
            arrows = {s: ax.quiver([0], [0], [0], [0], color=m.colour, angles="xy", scale_units="xy", scale=1,
                                   width=0.006, alpha=0.9, zorder=5) for s in ("l", "r")}
            self.artists.append((lines, dots, arrows))
        ax.legend(loc="upper right", fontsize=8)
        self.name = subject.name
        self.title = ax.set_title(f"{self.name}: t = 000.0 ms after heel contact")  # sized for tight_layout
        self.fig.tight_layout()

    def draw(self, k: int):
        t = float(self.times[k])
        for m, (lines, dots, arrows) in zip(self.motions, self.artists):
            q, grf, cop = m.at(t)
            fp = figure_points(self.pm, self.feet, q)
            for ln, pts in zip(lines, fp["lines"]):
                ln.set_data(pts[0], pts[1])
            for i, s in enumerate(("l", "r")):
                e = fp["elements"][s]
                loaded = e[1] < self.floor
                dots[s].set_offsets(e.T)
                dots[s].set_facecolors([m.colour if x else "none" for x in loaded])
                dots[s].set_edgecolors(m.colour)
                fx, fy = grf[2 * i], grf[2 * i + 1]
                on = fy > GRF_DRAW_N
                k_ = ARROW_M_PER_BW / self.bw
                arrows[s].set_offsets([[cop[i], self.floor]])
                arrows[s].set_UVC([fx * k_ if on else 0.0], [fy * k_ if on else 0.0])
        self.title.set_text(f"{self.name}: t = {t * 1000:5.1f} ms after heel contact")
        return [a for lines, dots, arrows in self.artists for a in (*lines, *dots.values(), *arrows.values())]


# ------------------------------------------------------------------------------- writing
def ffmpeg_exe() -> Optional[str]:
    """ffmpeg from imageio-ffmpeg (the optional ``video`` extra), or None."""
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:
        return None


def default_output(run: Path) -> Path:
    return Path(run) / ("animation.mp4" if ffmpeg_exe() else "animation.gif")


#: the accepted ranges of the frame options: beyond them a frame or a video is absurd, and some
#: values hung (--fps 0 divides by zero inside the writer, 1e5 fps a GIF of 0-ms frames) or would
#: allocate gigabytes (--dpi 100000 is a 600,000-pixel-wide frame)
FRAMES_RANGE, FPS_RANGE, DPI_RANGE = (1, 10_000), (1, 240), (10, 1000)


def _whole(value, low: int, high: int, flag: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise InputError(f"must be a whole number in [{low}, {high}], got {value!r}", field=flag)
    return value


def check_output(out: Path, force: bool = False) -> str:
    """The output file's kind (.mp4 / .gif / .png), checked before anything is drawn: a folder, a
    special file, an existing file without ``force`` (never overwritten: a previous animation may be
    someone's figure) or a folder that cannot take a new file is an InputError."""
    kind = out.suffix.lower()
    if kind not in (".mp4", ".gif", ".png"):
        raise InputError(f"unknown extension {out.suffix!r}: expected .mp4 (ffmpeg), .gif (Pillow) or .png (one frame)",
                         out, "--out")
    if kind == ".mp4" and ffmpeg_exe() is None:
        raise InputError("MP4 needs ffmpeg from imageio-ffmpeg (pip install 'slipocp[video]'); or write a .gif",
                         out, "--out")
    if out.is_dir():
        raise InputError("is a folder, expected a file name", out, "--out")
    if out.exists() and not out.is_file():
        raise InputError("is not a regular file (a device, FIFO or socket)", out, "--out")
    if out.exists() and not force:
        raise InputError("exists: give --force to overwrite", out, "--out")
    folder = out.resolve().parent
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    try:
        if not probe.is_dir():
            raise NotADirectoryError(20, "Not a directory", str(probe))
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        raise InputError(f"cannot write a file here: {exc.strerror or exc}", out, "--out") from None
    return kind


def animate(run: Path, mus: Sequence[float] = (), out: Optional[Path] = None, frames: int = 96, fps: int = 24,
            time_s: Optional[float] = None, dpi: int = 100, progress: bool = False, force: bool = False) -> dict:
    """Render the run's dry motion and the slip trials at ``mus`` to ``out`` (default
    ``<run>/animation.mp4``, ``.gif`` without ffmpeg); ``.png`` draws one frame at ``time_s``.
    The frame is 6 x 6 in at ``dpi`` (600 x 600 pixels at 100).  An existing ``out`` is replaced
    only with ``force``; the file is written under a temporary name and renamed when complete, so
    an interrupted or failed animation leaves nothing half-written."""
    import matplotlib.pyplot as plt
    from matplotlib import animation

    out = Path(out) if out is not None else default_output(run)
    kind = check_output(out, force)
    frames = _whole(frames, *FRAMES_RANGE, "--frames")
    fps = _whole(fps, *FPS_RANGE, "--fps")
    dpi = _whole(dpi, *DPI_RANGE, "--dpi")
    for mu in mus:
        if not (isinstance(mu, (int, float)) and math.isfinite(mu) and 0 < mu <= 2):
            raise InputError(f"mu must be a number in (0, 2], got {mu!r}", field="--mu")
    if time_s is not None and not (isinstance(time_s, (int, float)) and math.isfinite(time_s)):
        raise InputError(f"must be a finite time [s], got {time_s!r}", field="--time")
    subject, pm, feet, motions = load_scene(Path(run), mus)
    t_end = min(float(m.t[-1]) for m in motions)
    times = np.linspace(0.0, t_end, frames)
    if kind == ".png":
        t = t_end / 2 if time_s is None else float(time_s)
        if not 0.0 <= t <= t_end:
            raise InputError(f"must lie in [0, {t_end:g}] s, got {time_s!r}", field="--time")
        times = np.array([t])
    scene = Scene(subject, pm, feet, motions, times, dpi=dpi)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.{os.getpid()}.partial{out.suffix}")   # the writer picks the format by suffix
    try:
        _render(scene, kind, tmp, times, fps, dpi, progress, plt, animation)
        tmp.chmod(umask_mode())
        if force:
            os.replace(tmp, out)
        else:
            link_no_clobber(str(tmp), out)
        w, h = scene.fig.canvas.get_width_height()
    finally:
        plt.close(scene.fig)
        if tmp.exists():
            tmp.unlink()
    return {"out": str(out), "frames": len(times), "size": [int(w), int(h)], "t_end_s": t_end,
            "motions": [m.label for m in motions], "fps": fps}


def _render(scene: Scene, kind: str, out: Path, times: np.ndarray, fps: int, dpi: int, progress: bool, plt,
            animation) -> None:
    """Every frame into ``out`` by the writer of ``kind``."""
    if kind == ".png":
        scene.draw(0)
        scene.fig.savefig(out, dpi=dpi)
    else:
        if kind == ".mp4":
            plt.rcParams["animation.ffmpeg_path"] = ffmpeg_exe()
            writer = animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
        else:
            writer = animation.PillowWriter(fps=fps)
        bar = tqdm(total=len(times), desc="frames", unit="frame", disable=not progress, leave=False)
        with writer.saving(scene.fig, str(out), dpi):
            for k in range(len(times)):
                scene.draw(k)
                writer.grab_frame()
                bar.update()
        bar.close()
