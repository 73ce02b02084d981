"""Writing a file whole or not at all, with the permissions any other file of the user would get.

Why not ``tempfile.mkstemp`` + ``os.replace`` alone: mkstemp creates the file with mode 0600 (it is
meant for secrets), and the rename keeps that mode, so every ``.mot``/``.sto`` and generated subject
file was readable by its owner only - others on a shared results folder could not open them.  Here
the temporary file gets ``0666 & ~umask`` before it is renamed, exactly what ``open(path, "w")``
would give.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from slipocp.errors import InputError


def umask_mode(base: int = 0o666) -> int:
    """``base`` with the process umask applied (the mode a plain ``open(..., "w")`` creates)."""
    mask = os.umask(0)
    os.umask(mask)
    return base & ~mask


def atomic_write_text(path: Path, text: str, overwrite: bool = True, fsync: bool = True) -> Path:
    """Write ``text`` to ``path`` through a temporary file in its folder: readers see the old file or
    the whole new one.  ``overwrite=False`` never replaces an existing file (also one created
    meanwhile): an :class:`InputError` then.  OSError (no such folder, no space, read-only) propagates."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, umask_mode())
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        if overwrite:
            os.replace(tmp, path)
        else:
            link_no_clobber(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def link_no_clobber(tmp: str, path: Path) -> None:
    """Move ``tmp`` to ``path`` only if ``path`` does not exist, without a check-then-write race."""
    try:
        os.link(tmp, path)  # atomic, fails if path exists
    except FileExistsError:
        raise InputError("file exists; refusing to overwrite (give --force)", path) from None
    except OSError:  # file system without hard links: fall back to check + replace
        if path.exists():
            raise InputError("file exists; refusing to overwrite (give --force)", path) from None
        os.replace(tmp, path)
