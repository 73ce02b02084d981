"""Shared fixtures: the project root, the real trial in ../shared (skipped when absent)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

# The suite's NLPs run on CasADi's virtual machine: compiling each distinct problem structure's
# point Hessian takes minutes of gcc the first time (slipocp/codegen/compiled.py), and the many small
# problems of the suite would each pay it.  Simulators stay JIT-compiled (seconds, cached).
# tests/test_compiled.py turns compilation back on for itself and checks the compiled path against
# the VM; export SLIPOCP_NO_COMPILE=0 to run everything compiled.
os.environ.setdefault("SLIPOCP_NO_COMPILE", "nlp")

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


@pytest.fixture(scope="session")
def real_runs(shared_data, tmp_path_factory):
    """Dry solves of the real trial, cached per element count: ``real_runs(n) -> dict`` with the
    prepared problem, the solution, its evaluation and a written run folder."""
    from slipocp.pipelines import solve_dry

    cache = {}
    root = tmp_path_factory.mktemp("real_runs")

    def get(n: int) -> dict:
        if n not in cache:
            # the paper's coarse variant is 15 elements 4 cm apart (paper §4); the tool's own solve
            # (staged IPOPT, forward-simulation verdict, swarm rescue when not converged)
            over = [f"contact.elements_per_foot={n}"] + (["contact.spacing_m=0.04"] if n < 30 else [])
            run = solve_dry(ROOT / "subjects" / "opensim_subject01.yaml", over, results_root=root, kind=f"dry-N{n}")
            cache[n] = {"prep": run.prep, "sol": run.sol, "ev": run.evaluation, "run": run.folder}
        return cache[n]

    return get
