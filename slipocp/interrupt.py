"""Ctrl-C and SIGTERM that end a run honestly: exit 130 / 143, the run folder left ``.partial``.

Why not Python's default SIGINT handler: it raises KeyboardInterrupt at whatever bytecode runs
next, and much of a run is spent inside CasADi (IPOPT, CVODES in a multi-threaded map), which
calls back into Python (the IPOPT iteration callback, its own signal checks).  A KeyboardInterrupt
raised there is caught by CasADi and comes back as an IPOPT return status (the run was then saved
as a complete run marked "failed"), a RuntimeError or a SystemError ("returned a result with an
exception set").  And the default SIGTERM handler kills the process without any cleanup.

So while :func:`guard` is active (the CLI installs it for every command; :func:`run_swarm` for
library use) SIGINT and SIGTERM are handled here:

* the signal is always *recorded* (:func:`requested`), so whatever exception surfaces afterwards
  can be recognised as the consequence of an interrupt (``cli.main`` maps it to 128 + signal);
* outside :func:`deferred` regions the handler raises :class:`Interrupted` at once, like the
  default handler (pure Python code is safe to interrupt anywhere);
* inside a :func:`deferred` region (around calls into CasADi) it only records the signal; the
  IPOPT iteration callback sees the flag and asks IPOPT to stop, CVODES trials finish their
  chunk, and leaving the region raises :class:`Interrupted`.  A second Ctrl-C while one is
  pending raises at once (the escape hatch when a long C call does not return).
"""
from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator, Optional

SIGNALS = tuple(s for s in (getattr(signal, "SIGINT", None), getattr(signal, "SIGTERM", None)) if s is not None)


class Interrupted(KeyboardInterrupt):
    """The run was stopped by a signal; ``exit_code`` = 128 + signal number (130 SIGINT, 143 SIGTERM).

    A KeyboardInterrupt subclass, so code that already treats Ctrl-C as "stop, do not save as
    finished" (``except KeyboardInterrupt``) treats SIGTERM the same way."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = int(signum)
        self.exit_code = 128 + self.signum


_pending: Optional[int] = None   # first signal received while the guard is active
_depth = 0                       # nesting of deferred() regions
_installed = False


def requested() -> Optional[int]:
    """The signal number of a pending interrupt, or None."""
    return _pending


def check() -> None:
    """Raise :class:`Interrupted` if a signal has been received (a safe point to stop)."""
    if _pending is not None:
        raise Interrupted(_pending)


def exit_code(exc: BaseException) -> Optional[int]:
    """The exit code an exception should give if it is (the consequence of) an interrupt, else None."""
    if isinstance(exc, Interrupted):
        return exc.exit_code
    if _pending is not None:
        return 128 + _pending
    if isinstance(exc, KeyboardInterrupt):
        return 128 + signal.SIGINT
    return None


def _handler(signum, frame) -> None:
    global _pending
    again = _pending is not None
    if _pending is None:
        _pending = signum
    if _depth == 0 or (again and signum == signal.SIGINT):
        raise Interrupted(_pending)


@contextmanager
def guard() -> Iterator[None]:
    """Handle SIGINT/SIGTERM as described in the module docstring for the duration of a block.

    Reentrant (an inner guard is a no-op) and a no-op outside the main thread, where Python
    cannot install signal handlers."""
    global _installed, _pending
    if _installed or threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.getsignal(s) for s in SIGNALS}
    _pending = None
    for s in SIGNALS:
        signal.signal(s, _handler)
    _installed = True
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        _installed = False
        _pending = None


@contextmanager
def deferred() -> Iterator[None]:
    """A call into C code (CasADi) during which a signal is only recorded; on leaving the block a
    recorded signal raises :class:`Interrupted` (chained to whatever CasADi raised because of it)."""
    global _depth
    _depth += 1
    try:
        yield
    except BaseException as exc:
        _depth -= 1
        if _pending is not None and not isinstance(exc, Interrupted):
            raise Interrupted(_pending) from exc
        raise
    else:
        _depth -= 1
        if _depth == 0:
            check()
