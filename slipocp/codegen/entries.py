"""The entries of the compiled-code cache (:mod:`slipocp.codegen.compiled`), each checked before it is loaded.

Why: ``dlopen`` of a truncated library is a SIGBUS - the process dies without a word (exit 135) -
and one of random bytes a loader error that, cached, never went away.  So every entry is recorded
when it is written: a manifest ``<key>.json`` with the size and SHA-256 of each of its files,
written last and atomically (an entry without one is incomplete).  A hit loads only files that
match it; anything else (no manifest, a changed or missing file, a manifest of another format) is
removed and built again.  Hashing the few MB of a library takes milliseconds, a compile seconds to
minutes.  Paths in a manifest are relative to the cache and never leave it: a planted manifest
cannot make a check remove files elsewhere.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
from pathlib import Path
from typing import Optional, Sequence


def file_record(path: Path) -> list:
    """[size, SHA-256] of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return [Path(path).stat().st_size, h.hexdigest()]


def manifest_path(root: Path, key: str) -> Path:
    return Path(root) / f"{key}.json"


def write_manifest(root: Path, key: str, files: Sequence[Path], fmt: str, **extra) -> None:
    """``<key>.json`` recording every file of the entry (paths relative to ``root``), atomically."""
    root = Path(root)
    doc = {"format": fmt, "files": {str(Path(f).relative_to(root)): file_record(Path(f)) for f in files}, **extra}
    path = manifest_path(root, key)
    tmp = path.with_name(f"{path.name}.{os.getpid()}")
    try:
        tmp.write_text(json.dumps(doc))
        os.replace(tmp, path)
    finally:
        remove(tmp)


def _inside(root: Path, name) -> Optional[Path]:
    """``root / name`` if ``name`` is a plain relative path below ``root``, else None."""
    if not isinstance(name, str) or not name or Path(name).is_absolute() or ".." in Path(name).parts:
        return None
    return Path(root) / name


def verified(root: Path, key: str, fmt: str) -> Optional[dict]:
    """The manifest of a complete, undamaged entry (every file present with its recorded size and
    hash), else None - and a damaged entry is removed, so that it is built again."""
    path = manifest_path(root, key)
    try:
        doc = json.loads(path.read_text())
        files = doc["files"]
        ok = doc.get("format") == fmt and isinstance(files, dict) and bool(files)
        for name, rec in (files.items() if ok else ()):
            where = _inside(root, name)
            if where is None or file_record(where) != list(rec):
                ok = False
                break
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        ok, doc = False, {}
    if ok:
        return doc
    discard(root, key, doc if isinstance(doc, dict) else {})
    return None


def remove(path: Path) -> None:
    """Unlink if possible (a missing file, or a path below a regular file, is nothing to remove)."""
    with contextlib.suppress(OSError):
        Path(path).unlink()


def discard(root: Path, key: str, doc: Optional[dict] = None) -> None:
    """Remove an entry: its manifest first, then its files (only those inside ``root``); a read-only
    cache keeps it (and the caller uses the VM)."""
    root = Path(root)
    files = (doc or {}).get("files")
    remove(manifest_path(root, key))
    for name in (files if isinstance(files, dict) else {}):
        where = _inside(root, name)
        if where is not None:
            remove(where)
    for suffix in (".so", ".names", ".casadi"):
        remove(root / f"{key}{suffix}")
