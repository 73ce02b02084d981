"""The sweep's figure helper process (issue 15): the same PNG as drawn in-process, errors reported
as FigureError naming the figure, and a helper that is never left behind."""
from __future__ import annotations

import numpy as np
import pytest

from slipocp.results.figure_worker import FigureError, FigureWorker


def _args(path):
    t = np.linspace(0, 0.19, 40)
    return (path, t, [(0.5, 0.01 * t), (0.1, 0.3 * t ** 2)])


def test_helper_draws_the_same_png(tmp_path):
    from slipocp.reports import plots

    w = FigureWorker()
    assert w.proc is not None
    w.draw("heel_slip_figure", *_args(tmp_path / "helper.png"), title="subject: leading heel slip")
    w.finish()
    plots.heel_slip_figure(*_args(tmp_path / "here.png"), title="subject: leading heel slip")
    assert (tmp_path / "helper.png").read_bytes() == (tmp_path / "here.png").read_bytes()


def test_helper_error_names_the_figure(tmp_path):
    w = FigureWorker()
    w.draw("heel_slip_figure", tmp_path / "ok.png", np.zeros(3), [])
    w.draw("heel_slip_figure", tmp_path / "bad.png", np.zeros(3), [(0.5, np.zeros(7))])   # length mismatch
    with pytest.raises(FigureError, match="heel_slip_figure.*bad.png"):
        w.finish()
    assert (tmp_path / "ok.png").is_file()


def test_in_process_fallback_and_close(tmp_path):
    w = FigureWorker(enabled=False)
    w.draw("heel_slip_figure", *_args(tmp_path / "a.png"))
    w.finish()
    assert (tmp_path / "a.png").is_file()
    helper = FigureWorker()
    proc = helper.proc
    helper.close()   # an error in the caller: stopped without waiting
    assert proc.poll() is not None and helper.proc is None
