"""The configuration's one source of truth: every key documented beside its field (and so in
`slipocp fields`), and the shipped problem file holding only what the paper fixes or what differs
from the code defaults - over every section, so a default changed in code cannot be silently
contradicted (or duplicated) by the YAML."""
from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from slipocp.config import Problem, Subject, load_problem
from slipocp.config.fields import reference


@pytest.mark.parametrize("model", [Subject, Problem], ids=["subject", "problem"])
def test_every_key_is_documented(model):
    rows = reference(model)
    assert len(rows) > 30
    missing = [r.key for r in rows if r.type != "section" and not r.doc]
    assert not missing, f"undocumented keys (write a #: comment above the field): {missing}"


def _leaves(d: dict, prefix=""):
    for k, v in d.items():
        if isinstance(v, dict) and k not in ("rotation_weight", "grf_weight", "moment_rate_joint_factor", "heel_shift_m"):
            yield from _leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def _tagged(lines: list, leaf: str) -> bool:
    """Is the key's entry (its line and any continuation lines) marked [paper]?"""
    for i, line in enumerate(lines):
        if line.strip().startswith(f"{leaf}:"):
            block = [line] + [x for x in lines[i + 1:i + 4] if x.startswith(" ") and ":" not in x.split("#")[0]]
            return any("[paper" in x for x in block)
    return False


def test_problem_file_keeps_only_paper_values_and_differences(root):
    path = root / "problems" / "paper_tracking.yaml"
    lines = path.read_text().split("\n")
    data = yaml.safe_load(path.read_text())
    defaults = Problem().model_dump(mode="json")
    doubled = []
    for key, value in _leaves(data):
        default = defaults
        for part in key.split("."):
            default = default[part]
        same = (list(value) == list(default)) if isinstance(value, (list, tuple)) else value == default
        leaf = key.split(".")[-1]
        tagged = _tagged(lines, leaf)
        if same and not tagged and key not in ("name", "description"):
            doubled.append(key)
    assert not doubled, f"{path.name} repeats code defaults without a [paper] tag: {doubled}"
    # and the file still resolves to a valid problem whose paper values are the paper's (§2)
    p = load_problem(path)
    assert p.controls.nodes == 20 and len(p.controls.joints) == 7 and len(p.tracking.rotations) == 8
    assert (p.slip.mu_start, p.slip.mu_step) == (1.0, 0.01)
    assert (p.swarm.particles, p.swarm.iterations, p.swarm.nelder_mead_every, p.swarm.nelder_mead_particles) == (
        30, 5000, 50, 5)


def test_fields_command_lists_keys_with_defaults_units_and_ranges(root):
    out = subprocess.run([sys.executable, "-m", "slipocp", "fields", "problem"], capture_output=True, text=True,
                         cwd=root, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "mesh.intervals = 50   (>= 2, <= 2000)" in out.stdout
    assert "tracking.cop_threshold_fraction_bw = 0.1   (fraction of body weight, > 0, < 2)" in out.stdout
    md = subprocess.run([sys.executable, "-m", "slipocp", "fields", "subject", "--markdown"], capture_output=True,
                        text=True, cwd=root, timeout=60)
    assert md.returncode == 0 and "| `contact.a1` | float | required | > 0 |" in md.stdout
