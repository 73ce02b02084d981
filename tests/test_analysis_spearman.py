"""analysis.spearman is written out (importing scipy.stats costs ~1 s of a sweep command): it must
be scipy.stats.spearmanr's statistic, ties and non-finite pairs included."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import spearmanr

from slipocp.analysis import spearman


@pytest.mark.parametrize("seed", range(6))
def test_equals_scipy_with_ties(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 120))
    x = np.round(rng.normal(size=n), 1)          # rounded: many ties
    y = np.round(x * rng.uniform(-2, 2) + rng.normal(size=n), int(rng.integers(0, 3)))
    assert spearman(x, y) == pytest.approx(spearmanr(x, y).statistic, abs=1e-12)


def test_sweep_like_and_nonfinite():
    mu = np.round(np.arange(1.0, 0.049, -0.01), 10)
    knee = np.where(mu > 0.14, 0.5 + 0.1 * mu, 30 - 100 * mu)
    knee[[3, 40]] = np.nan                       # failed trials are skipped, as scipy would need them removed
    ok = np.isfinite(knee)
    assert spearman(mu, knee) == pytest.approx(spearmanr(mu[ok], knee[ok]).statistic, abs=1e-12)
    assert spearman(mu, -mu) == pytest.approx(-1.0)
    assert np.isnan(spearman([1.0, 2.0, 3.0], [5.0, 5.0, 5.0]))   # constant input: undefined (scipy: nan)
