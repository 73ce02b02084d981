"""Figures drawn by a helper process while the caller goes on (issue 15: a sweep command spent ~1/3
of its wall time importing matplotlib and drawing two PNGs, on one core while the other idled).

:class:`FigureWorker` starts ``python -c 'serve()'`` at once (a fresh interpreter: no fork of a
process that may hold CasADi's or Dask's threads); it imports :mod:`slipocp.reports.plots` (matplotlib,
Agg) while the caller loads, integrates and writes, then draws each :meth:`FigureWorker.draw` job
(a :mod:`slipocp.reports.plots` function name and its arguments, pickled over the pipe) in order.
:meth:`FigureWorker.finish` waits for it and raises :class:`FigureError` naming the first figure
that failed, so a figure error still fails the run as it did in-process.  The helper ignores
SIGINT (Ctrl-C reaches the whole process group; the caller decides) and exits when its pipe closes.
When the helper cannot start, figures are drawn in-process (same files).
"""
from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
from pathlib import Path
from typing import Optional

from slipocp.reports import plots

_ROOT = str(Path(__file__).resolve().parents[2])   # the folder holding this slipocp package


class FigureError(RuntimeError):
    """A figure could not be drawn (the message names it)."""


class FigureWorker:
    """A helper process drawing :mod:`slipocp.reports.plots` figures in order; ``finish`` waits for them."""

    def __init__(self, enabled: bool = True):
        self.proc: Optional[subprocess.Popen] = None
        self._jobs: list = []
        if enabled:
            try:
                self.proc = subprocess.Popen(
                    [sys.executable, "-c", f"import sys; sys.path.insert(0, {_ROOT!r}); "
                                           "from slipocp.results.figure_worker import serve; serve()"],
                    stdin=subprocess.PIPE, stdout=subprocess.PIPE)
            except OSError:
                self.proc = None

    def draw(self, name: str, *args, **kwargs) -> None:
        """Queue ``slipocp.reports.plots.<name>(*args, **kwargs)``."""
        job = (name, args, kwargs)
        if self.proc is None:
            self._jobs.append(job)
            return
        try:
            pickle.dump(job, self.proc.stdin)
            self.proc.stdin.flush()
        except OSError:   # the helper died: draw this and the rest here
            self._jobs.append(job)

    def finish(self) -> None:
        """Wait until every queued figure is written; FigureError if one failed."""
        errors = []
        if self.proc is not None:
            try:
                self.proc.stdin.close()
                errors = pickle.load(self.proc.stdout)
            except (OSError, EOFError, pickle.UnpicklingError):
                errors = [] if self.proc.wait() == 0 else [f"figure helper exited with {self.proc.returncode}"]
            self.proc.wait()
            self.proc = None
        errors += _draw_all(self._jobs)
        self._jobs = []
        if errors:
            raise FigureError(errors[0])

    def close(self) -> None:
        """Stop the helper without waiting for its figures (an error or interrupt in the caller)."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self.proc = None


def _draw_all(jobs) -> list[str]:
    if not jobs:   # nothing queued here: do not import matplotlib for nothing
        return []

    errors = []
    for name, args, kwargs in jobs:
        try:
            getattr(plots, name)(*args, **kwargs)
        except Exception as exc:   # noqa: BLE001 - reported to the caller, which fails the run
            errors.append(f"{name} -> {args[0] if args else ''}: {type(exc).__name__}: {exc}")
    return errors


def serve() -> None:
    """The helper's loop: import matplotlib now, then draw each job read from stdin until EOF;
    write the list of error messages to the original stdout (anything printed goes to stderr)."""

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    plots.pyplot()   # matplotlib's import, beside the caller's work
    result = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)

    errors: list[str] = []
    while True:
        try:
            job = pickle.load(sys.stdin.buffer)
        except EOFError:
            break
        errors += _draw_all([job])
    pickle.dump(errors, result)
    result.flush()
