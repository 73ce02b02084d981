"""One exception type for bad user input.

Every problem a user can fix (a malformed subject file, a missing data column, an impossible
friction range) is raised as :class:`InputError` with a single-line message that names the file
and the field.  The CLI turns it into ``error: <message>`` on stderr and exit code 2 - never a
traceback, never a silent guess.
"""
from __future__ import annotations

from pathlib import Path

#: longest message an InputError carries: a message quoting a YAML alias bomb was once 398 MB
MAX_MESSAGE = 1000


def _clip(text: str, limit: int) -> str:
    """``text`` on one line, at most ``limit`` characters (head and tail kept, the middle elided)."""
    if len(text) > 4 * limit:  # bound the work of the whitespace normalisation below, too
        text = text[:2 * limit] + " " + text[-2 * limit:]
    text = " ".join(text.split())
    if len(text) <= limit:
        return text
    keep = limit - 5
    return f"{text[:keep * 2 // 3]} ... {text[-(keep - keep * 2 // 3):]}"


class InputError(Exception):
    """Bad input: the message is one line naming the file (if any), the field and what was expected."""

    def __init__(self, message: str, path: str | Path | None = None, field: str | None = None):
        parts = []
        if path is not None:
            parts.append(_clip(str(path), 300))
        if field is not None:
            parts.append(f"field '{_clip(str(field), 200)}'")
        prefix = ": ".join(parts)
        text = f"{prefix}: {message}" if prefix else message
        super().__init__(_clip(text, MAX_MESSAGE))  # always one line, bounded
        self.message = message
        self.path = path
        self.field = field
