"""The run folder: ``results/<subject>/<run-id>/`` with OpenSim files, summary.json and the resolved config.

A run is written into ``<run-id>.partial/`` and gets a final name only through an explicit
:meth:`RunFolder.finish` call, made after summary.json is written - never on an exception, an
interrupt or a crash, so a folder without a final name is never mistaken for a result, and a
folder with one always says what happened.  The final name carries the status when it is not a
good one: ``<run-id>`` for "converged" (and "complete" for runs that are not dry solves),
``<run-id>-<status>`` otherwise (``20261215-001500-dry-left-failed``: a dry run's id carries the leading leg).  Run ids are unique even when
many processes start in the same second: the ``.partial`` folder is created atomically
(``mkdir`` without ``exist_ok``) with a counter on collision, and the final name is reserved the
same way before the rename, so nothing is ever overwritten.  A ``.partial`` folder holds an
``.owner`` file (pid, host, process start time) so ``slipocp runs --clean-stale`` can tell a
running job from the remains of a dead one.  Every folder carries the exact configuration that
produced it, the software versions, the git commit and the random seed (CONVENTIONS).

JSON written here never turns NaN or infinity into ``null`` silently: non-finite floats are
written as the strings ``"nan"``, ``"inf"`` and ``"-inf"`` (:func:`read_summary` turns them back
into floats).
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import os
import re
import shutil
import socket
import sys
from pathlib import Path
from typing import Any, Optional

import numpy as np
import yaml

from slipocp import interrupt
from slipocp.config.provenance import software_versions
from slipocp.conventions import SIDE_NAME
from slipocp.errors import InputError
from slipocp.formats.sto import write_sto

def results_root(root: Optional[Path] = None) -> Path:
    """The results root: ``root`` when given (``--results``), else ``./results`` of the current
    directory - what ``--help`` says, also for an installed wheel (never inside site-packages)."""
    return Path(root) if root else Path.cwd() / "results"


NONFINITE = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


def _jsonable(x: Any):
    """Plain JSON data; non-finite floats become "nan" / "inf" / "-inf" (not null: a NaN error or an
    infinite cost is a finding, and null would read as "not computed")."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (np.floating, float)):
        x = float(x)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return x
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, Path):
        return str(x)
    return x


def _decode(x: Any):
    """Inverse of the non-finite encoding of :func:`_jsonable`."""
    if isinstance(x, dict):
        return {k: _decode(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_decode(v) for v in x]
    if isinstance(x, str) and x in NONFINITE:
        return NONFINITE[x]
    return x


def dumps(data: Any) -> str:
    """JSON text of ``data`` with the non-finite encoding; ``allow_nan=False`` makes any float that
    escaped it an error instead of invalid JSON."""
    return json.dumps(_jsonable(data), indent=2, sort_keys=False, allow_nan=False) + "\n"


# ----------------------------------------------------------------------------- run folders
PARTIAL = ".partial"
OWNER = ".owner"
#: statuses that give the plain final name; anything else is appended to it
GOOD_STATUS = {"dry": ("converged",), "other": ("converged", "complete")}
_STATUS_RE = re.compile(r"[a-z][a-z_]*")


def status_suffix(status: str) -> str:
    """A status as a name suffix: lower case letters and underscores only, so ``<id>-<status>``
    can never be mistaken for a counter (``<id>-2``)."""
    s = re.sub(r"[^a-z_]+", "_", str(status).strip().lower()).strip("_")
    return s if s and s[0].isalpha() else "status_" + (s or "unknown")


def _proc_start(pid: int) -> Optional[str]:
    """The process start time (clock ticks since boot, from /proc) - guards against pid reuse."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat[stat.rindex(")") + 2:].split()[19]
    except (OSError, ValueError, IndexError):
        return None


def _alive(pid: int, start: Optional[str]) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    if start is not None:
        now = _proc_start(pid)
        if now is not None and now != start:
            return False  # the pid now belongs to another process
    return True


class PartialDir:
    """A new folder ``<base>/<name>[-n].partial`` that becomes ``<base>/<name>[-n][-<status>]`` only
    through :meth:`finish`.  Creation and the final rename are atomic and never clobber: the id is
    taken by ``mkdir(<id>.partial)`` (which fails if another process got there first) and
    re-checked against finished folders of the same id, and the final name is reserved by
    ``mkdir`` before the folder is renamed onto it."""

    good = GOOD_STATUS["other"]

    def __init__(self, base: Path, name: str):
        self.base = Path(base)
        self.base.mkdir(parents=True, exist_ok=True)
        n = 1
        while True:
            candidate = name if n == 1 else f"{name}-{n}"
            path = self.base / f"{candidate}{PARTIAL}"
            if not self._finished(candidate):
                try:
                    path.mkdir(exist_ok=False)
                except FileExistsError:
                    pass
                else:
                    # A process that finished <candidate> between the check and the mkdir has renamed
                    # its .partial away; its final folder exists now, so the re-check sees it.
                    if not self._finished(candidate):
                        break
                    path.rmdir()
            n += 1
        self.run_id = candidate
        self.path = path
        self.final = self.base / candidate          # the name a good run will get
        self.finished = False
        self.status: Optional[str] = None
        (path / OWNER).write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                              "start": _proc_start(os.getpid()),
                                              "created": _dt.datetime.now().isoformat(timespec="seconds")}) + "\n")

    def _finished(self, rid: str) -> bool:
        """Is there a finished folder of this id (plain or with a status suffix)?"""
        if (self.base / rid).exists():
            return True
        prefix = rid + "-"
        return any(p.name.startswith(prefix) and _STATUS_RE.fullmatch(p.name[len(prefix):])
                   for p in self.base.iterdir())

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        """Nothing: leaving the block, normally or by an exception, never finishes the folder."""
        return False

    def final_name(self, status: str) -> str:
        return self.run_id if status in self.good else f"{self.run_id}-{status_suffix(status)}"

    def finish(self, status: str, replace: bool = False) -> Path:
        """Give the folder its final name; call after everything, summary included, is written.
        A pending Ctrl-C / SIGTERM wins: the folder then stays ``.partial``.  ``replace``: for a
        folder that is derived data re-made from files (a study's recovery maps): a finished folder
        of the same final name is swapped out (renamed aside, then removed) instead of numbered."""
        if self.finished:
            return self.final
        interrupt.check()
        if replace:
            target = self.base / self.final_name(status)
            old = None
            if target.exists():
                old = self.base / f"{target.name}.replaced-{os.getpid()}"
                os.rename(target, old)
            (self.path / OWNER).unlink(missing_ok=True)
            os.rename(self.path, target)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
            self.path = self.final = target
            self.finished, self.status = True, status
            return target
        target = self.base / self.final_name(status)
        k = 1
        while True:
            try:
                target.mkdir(exist_ok=False)       # reserve the name ...
                break
            except FileExistsError:                # (only if someone made a folder of our id by hand)
                k += 1
                target = self.base / f"{self.final_name(status)}-{k}"
        (self.path / OWNER).unlink(missing_ok=True)
        os.rename(self.path, target)               # ... and replace the empty folder we own
        self.path = self.final = target
        self.finished, self.status = True, status
        return target

    def file(self, name: str) -> Path:
        p = self.path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def write_json(self, name: str, data: dict) -> Path:
        """Written through a temporary file and os.replace: a summary is whole or absent."""
        p = self.file(name)
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_text(dumps(data))
        os.replace(tmp, p)
        return p


class RunFolder(PartialDir):
    """A new, unique run folder ``<root>/<subject>/<stamp>-<kind>[-<leading leg>][-n].partial``; see the module
    docstring for the naming and :meth:`finish` rule.  Still usable as a context manager, but
    leaving the block does not finish it."""

    def __init__(self, subject: str, kind: str, root: Optional[Path] = None, run_id: Optional[str] = None,
                 leading_leg: Optional[str] = None):
        self.root = results_root(root)
        self.kind = kind
        self.good = GOOD_STATUS["dry"] if kind.startswith("dry") else GOOD_STATUS["other"]
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        # the leading leg in the id (<stamp>-<kind>-left): two runs of one subject with either leg
        # leading are told apart by name, not only by their config.yaml
        leg = f"-{SIDE_NAME[leading_leg]}" if leading_leg in SIDE_NAME else ""
        super().__init__(self.root / subject, run_id or f"{stamp}-{kind}{leg}")

    def write_config(self, config: dict, seed: Optional[int] = None, argv: Optional[list] = None) -> Path:
        doc = {"software": software_versions(), "seed": seed, "command": argv or sys.argv, **config}
        p = self.file("config.yaml")
        p.write_text(yaml.safe_dump(_jsonable(doc), sort_keys=False))
        return p

    def write_sto(self, name: str, time, columns: dict, *, in_degrees: bool, angle_columns=(), comments=()):
        return write_sto(self.file(name), time, columns, name=Path(name).stem, in_degrees=in_degrees,
                         angle_columns=angle_columns, comments=comments)


def open_run(path: str | Path) -> Path:
    """An existing, finished run folder (``<id>`` or ``<id>-<status>``), e.g. for a sweep on it."""
    path = Path(path)
    if path.name.endswith(PARTIAL):
        raise InputError("is an unfinished run (.partial): interrupted, crashed or still running", path)
    if not (path / "summary.json").exists():
        raise InputError("not a slipocp run folder (no summary.json)", path)
    return path


def read_summary(path: str | Path, name: str = "summary.json") -> dict:
    p = Path(path) / name
    try:
        return _decode(json.loads(p.read_text()))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"cannot read summary (expected a JSON file): {exc}", p) from None


def remove_partial(path: Path, root: Optional[Path] = None) -> None:
    """Remove a ``.partial`` run folder - never through a symbolic link, and never outside ``root``
    (the results root ``slipocp runs`` lists): a link may point at anyone's data."""
    path = Path(path)
    if not path.name.endswith(PARTIAL) or path.is_symlink() or not path.is_dir():
        return
    if root is not None and not _inside(path, root):
        return
    shutil.rmtree(path)


def _inside(path: Path, root: Path) -> bool:
    """Is ``path`` (its real location, every link resolved) below ``root``'s real location?"""
    try:
        return Path(os.path.realpath(path)).is_relative_to(os.path.realpath(root))
    except (OSError, ValueError):
        return False


# ----------------------------------------------------------------------------- listing (slipocp runs)
def owner_of(partial: Path) -> Optional[dict]:
    """The ``.owner`` record ({pid, host, start, created}) when it is one (a JSON object whose pid
    is a positive integer), else None."""
    try:
        own = json.loads((Path(partial) / OWNER).read_bytes())
    except (OSError, ValueError):
        return None
    if not isinstance(own, dict):
        return None
    pid = own.get("pid")
    if not (isinstance(pid, int) and not isinstance(pid, bool) and 0 < pid < 2 ** 31):
        return None
    return own


def partial_state(partial: Path) -> str:
    """"running" (owner alive), "stale" (owner gone on this host, or no owner file), "unknown"
    (owned by a process on another host) or "bad owner" (an ``.owner`` file that is not a record
    of a process: nobody can tell, so it is reported and never removed)."""
    partial = Path(partial)
    own = owner_of(partial)
    if own is None:
        return "bad owner" if os.path.lexists(partial / OWNER) else "stale"
    if own.get("host") != socket.gethostname():
        return "unknown"
    start = own.get("start")
    return "running" if _alive(own["pid"], start if isinstance(start, str) else None) else "stale"


def list_runs(root: Optional[Path] = None) -> list[dict]:
    """Every run folder under ``root`` (``<root>/<subject>/<name>``) and the sweep folders inside
    them: name, kind and status from summary.json / sweep.json, and the folder state
    ("final", "running", "stale", "unknown", "bad owner", or "link" for a symbolic link, which is
    listed but never followed: what it points at is not this results root's to judge or remove)."""
    root = results_root(root)
    rows = []
    if not root.is_dir():
        return rows
    for subject in sorted(p for p in root.iterdir() if p.is_dir() and p.name != "figures"):
        if subject.is_symlink():
            rows.append(_link_row(subject.name, subject))
            continue
        for run in sorted(p for p in subject.iterdir() if p.is_dir()):
            if run.is_symlink():
                rows.append(_link_row(subject.name, run))
                continue
            rows.append(_row(subject.name, run, "summary.json"))
            if run.name.endswith(PARTIAL):
                continue
            for sub in sorted(p for p in run.iterdir() if p.is_dir() and not p.is_symlink()
                              and p.name.startswith(("sweep", "mu-"))):
                rows.append(_row(subject.name, sub, "sweep.json"))
    return rows


def _link_row(subject: str, path: Path) -> dict:
    return {"subject": subject, "name": path.name, "path": str(path), "kind": None, "status": None,
            "state": "link", "target": os.readlink(path)}


def _row(subject: str, path: Path, summary_name: str) -> dict:
    partial = path.name.endswith(PARTIAL)
    info = {"subject": subject, "name": path.name, "path": str(path), "kind": None, "status": None,
            "state": partial_state(path) if partial else "final"}
    try:
        s = json.loads((path / summary_name).read_bytes())
    except (OSError, ValueError):
        s = None
    if isinstance(s, dict):
        info["kind"], info["status"] = (v if isinstance(v, str) else None for v in (s.get("kind"), s.get("status")))
    if partial:
        own = owner_of(path) or {}
        info["pid"] = own.get("pid")
    return info
