"""The run folder: ``results/<subject>/<run-id>/`` with OpenSim files, summary.json and the resolved config.

A run is written into ``<run-id>.partial/`` and renamed when complete, so an interrupted or
crashed run never looks finished and never overwrites an earlier one; run ids are unique
(timestamp + kind, with a counter on collision).  Every folder carries the exact configuration
that produced it, the software versions, the git commit and the random seed (CONVENTIONS).
"""
from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any, Optional

import numpy as np
import yaml

from .errors import InputError
from .opensim_io import write_sto

RESULTS_ROOT = Path(__file__).resolve().parents[1] / "results"


def software_versions() -> dict[str, str]:
    import casadi
    import pinocchio
    import scipy

    from . import __version__

    return {
        "slipocp": __version__,
        "git_commit": git_commit(),
        "python": platform.python_version(),
        "casadi": casadi.__version__,
        "pinocchio": pinocchio.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
    }


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).resolve().parent, timeout=5)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, cwd=Path(__file__).resolve().parent, timeout=5)
        if out.returncode == 0:
            return out.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return "unknown"


def _jsonable(x: Any):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if np.isfinite(x) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, Path):
        return str(x)
    return x


class RunFolder:
    """A new, unique run folder.  Use as a context manager: files go to ``<id>.partial`` and the
    folder is renamed to ``<id>`` on exit - also when the run failed (its summary then says so),
    but not when it was interrupted, so a half-written run is always recognisable."""

    def __init__(self, subject: str, kind: str, root: Optional[Path] = None, run_id: Optional[str] = None):
        self.root = Path(root) if root else RESULTS_ROOT
        base = self.root / subject
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        rid = run_id or f"{stamp}-{kind}"
        candidate, n = rid, 1
        while (base / candidate).exists() or (base / f"{candidate}.partial").exists():
            n += 1
            candidate = f"{rid}-{n}"
        self.run_id = candidate
        self.final = base / candidate
        self.path = base / f"{candidate}.partial"
        self.path.mkdir(parents=True, exist_ok=False)

    def __enter__(self) -> "RunFolder":
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is None or not issubclass(exc_type, (KeyboardInterrupt, SystemExit)):
            self.finish()
        return False

    def finish(self) -> Path:
        if self.path.exists():
            os.replace(self.path, self.final)
            self.path = self.final
        return self.final

    def file(self, name: str) -> Path:
        p = self.path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def write_json(self, name: str, data: dict) -> Path:
        p = self.file(name)
        p.write_text(json.dumps(_jsonable(data), indent=2, sort_keys=False) + "\n")
        return p

    def write_config(self, config: dict, seed: Optional[int] = None, argv: Optional[list] = None) -> Path:
        doc = {"software": software_versions(), "seed": seed, "command": argv or sys.argv, **config}
        p = self.file("config.yaml")
        p.write_text(yaml.safe_dump(_jsonable(doc), sort_keys=False))
        return p

    def write_sto(self, name: str, time, columns: dict, *, in_degrees: bool, angle_columns=(), comments=()):
        return write_sto(self.file(name), time, columns, name=Path(name).stem, in_degrees=in_degrees,
                         angle_columns=angle_columns, comments=comments)


def open_run(path: str | Path) -> Path:
    """An existing, finished run folder (for re-running sweeps on it)."""
    path = Path(path)
    if path.name.endswith(".partial"):
        raise InputError("is an unfinished run (.partial)", path)
    if not (path / "summary.json").exists():
        raise InputError("not a slipocp run folder (no summary.json)", path)
    return path


def read_summary(path: str | Path) -> dict:
    p = Path(path) / "summary.json"
    try:
        return json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"cannot read summary: {exc}", p) from None


def remove_partial(path: Path) -> None:
    if path.name.endswith(".partial") and path.exists():
        shutil.rmtree(path)
