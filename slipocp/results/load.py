"""An existing run read back for a follow-up job (a sweep replays a dry run's moments): the resolved
configuration, ``solution.npz`` and summary.json, each file checked - keys, shapes, finiteness -
before anything is built, because the follow-up job trusts these arrays blindly.  A damaged run
folder is an :class:`~slipocp.errors.InputError` naming the file.
"""
from __future__ import annotations

import json
import zipfile
import zlib
from pathlib import Path

import numpy as np

from slipocp.config import Problem, Subject, read_yaml, validate
from slipocp.conventions import COORDINATES
from slipocp.errors import InputError
from slipocp.results.folder import NONFINITE, open_run


def read_run_config(path: Path) -> tuple[Subject, Problem]:
    """The resolved subject and problem of a run folder's ``config.yaml`` (a dry run's or a muscle-driven
    run's), each section validated; a missing or damaged section is an InputError naming the file."""
    cfg = read_yaml(path)
    for key in ("subject", "problem"):
        if not isinstance(cfg.get(key), dict):
            raise InputError("missing section (expected the resolved configuration of the run)", path, key)
    return validate(Subject, cfg["subject"], path, "subject"), validate(Problem, cfg["problem"], path, "problem")


def load_run(run_dir: Path) -> tuple[Subject, Problem, dict, dict]:
    """The resolved subject and problem a run was made with, its solution arrays and summary.

    A damaged run folder (a file missing, garbled or of the wrong shape) is an :class:`InputError`
    naming the file, before anything is built: the sweep trusts these arrays blindly."""
    run_dir = open_run(run_dir)
    subject, problem = read_run_config(run_dir / "config.yaml")
    sol = _load_solution(run_dir / "solution.npz")
    path = run_dir / "summary.json"
    try:  # read_summary lets a non-UTF-8 file through as UnicodeDecodeError
        summary = json.loads(path.read_bytes())
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read summary: {exc}", path) from None
    if not isinstance(summary, dict) or not isinstance(summary.get("peak_rcof", {}), dict):
        raise InputError("expected a JSON object (with 'peak_rcof' an object, if present)", path)
    summary["peak_rcof"] = _numbers(summary.get("peak_rcof", {}), path, "peak_rcof")
    return subject, problem, sol, summary


def _numbers(section: dict, path: Path, where: str) -> dict:
    """A summary section of numbers (null, or "nan"/"inf"/"-inf" as written by :func:`dumps`), decoded;
    anything else (``"abc"``, a list, true) is a damaged summary, refused naming the field - a sweep
    computes with these values.  Keys ending in ``_rule`` or ``_from`` hold text (the rule, the source)."""
    out = {}
    for key, value in section.items():
        if str(key).endswith(("_rule", "_from")):
            out[key] = value
        elif value is None or (isinstance(value, (int, float)) and not isinstance(value, bool)):
            out[key] = value
        elif isinstance(value, str) and value in NONFINITE:
            out[key] = NONFINITE[value]
        else:
            raise InputError(f"expected a number or null, got {repr(value)[:80]}", path, f"{where}.{key}")
    return out


def _load_solution(path: Path) -> dict:
    """``solution.npz`` as name -> array, with the keys and shapes the sweep uses checked."""
    if not path.is_file():
        raise InputError("file not found" if not path.exists() else "not a file", path)
    try:
        with np.load(path, allow_pickle=False) as z:
            sol = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, KeyError, AttributeError, TypeError, zipfile.BadZipFile, zlib.error):
        # np.load on a non-npz file: ValueError (pickle), BadZipFile, or an ndarray without .files
        raise InputError("not a readable numpy .npz archive (damaged run folder?)", path) from None
    need = ("actuated", "t_nodes", "u", "q0", "v0", "t", "q")
    missing = [k for k in need if k not in sol]
    if missing:
        raise InputError(f"missing array{'s' if len(missing) > 1 else ''} {', '.join(missing)}", path)
    nq, nu, m, n = len(COORDINATES), sol["actuated"].size, sol["t_nodes"].size, sol["t"].size
    shapes = {"actuated": (nu,), "t_nodes": (m,), "u": (nu, m), "q0": (nq,), "v0": (nq,), "t": (n,), "q": (nq, n)}
    for key, shape in shapes.items():
        if sol[key].shape != shape:
            raise InputError(f"array '{key}' has shape {sol[key].shape}, expected {shape}", path)
    joints = [c for c in COORDINATES if not c.startswith("pelvis")]
    if sol["actuated"].dtype.kind != "U" or not set(sol["actuated"].tolist()) <= set(joints):
        raise InputError(f"array 'actuated' must name joints among {' '.join(joints)}", path)
    for key in need[1:]:
        if sol[key].dtype.kind not in "fi" or not np.all(np.isfinite(sol[key])):
            raise InputError(f"array '{key}' is not all finite numbers", path)
    if m < 2 or n < 2 or np.any(np.diff(sol["t_nodes"]) <= 0) or np.any(np.diff(sol["t"]) <= 0):
        raise InputError("times 't_nodes' and 't' must be increasing with at least 2 values", path)
    return sol
