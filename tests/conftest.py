"""Shared fixtures: the project root, the real trial in ../shared (skipped when absent)."""
from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data" / "opensim_subject01"


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not (SHARED_DATA / "subject01_walk_IK.mot").exists():
        pytest.skip("real trial ../shared/data/opensim_subject01 not available")
    return SHARED_DATA
