"""One exception type for bad user input.

Every problem a user can fix (a malformed subject file, a missing data column, an impossible
friction range) is raised as :class:`InputError` with a single-line message that names the file
and the field.  The CLI turns it into ``error: <message>`` on stderr and exit code 2 - never a
traceback, never a silent guess.
"""
from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """Bad input: the message is one line naming the file (if any), the field and what was expected."""

    def __init__(self, message: str, path: str | Path | None = None, field: str | None = None):
        parts = []
        if path is not None:
            parts.append(str(path))
        if field is not None:
            parts.append(f"field '{field}'")
        prefix = ": ".join(parts)
        text = f"{prefix}: {message}" if prefix else message
        super().__init__(" ".join(text.split()))  # always one line
        self.path = path
        self.field = field
