"""What produced a result, recorded beside it (CONVENTIONS: every results folder carries the
software versions): slipocp's version, the git commit of the checkout (``-dirty`` with uncommitted
changes), Python and the numerical libraries.  Versions come from the installed distributions'
metadata, so recording them imports none of the libraries."""
from __future__ import annotations

import platform
import subprocess
from importlib import metadata
from pathlib import Path

from slipocp.version import __version__


def _installed(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def software_versions() -> dict[str, str]:
    return {
        "slipocp": __version__,
        "git_commit": git_commit(),
        "python": platform.python_version(),
        "casadi": _installed("casadi"),
        "pinocchio": _installed("pin"),
        "numpy": _installed("numpy"),
        "scipy": _installed("scipy"),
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
