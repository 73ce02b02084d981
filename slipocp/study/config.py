"""The study file (``slipocp study STUDY.yaml``): subjects x windows x model variants x seeds, the
solve and sweep settings, validated like the subject and problem files (:mod:`slipocp.config`):
frozen pydantic models, unknown keys rejected, every fault one line naming the file and the field.

A study file::

    name: sensitivity                       # the study folder results/studies/<name>/ (or --out)
    subjects: [../subjects/opensim_subject01.yaml]   # paths or globs, relative to this file
    windows:                                # optional; default: each subject file's own window
      - {name: left, leg: l, heel_contact_s: 1.245}
      - {name: right, leg: r, heel_contact_s: 0.618}
    solve: {set: [mesh.intervals=50]}       # --set overrides of every dry solve
    variants:                               # model variants: name -> --set overrides
      baseline: []
      passive_off: [passive.model=range_limit]
    seeds: [1]                              # swarm.seed of the rescue swarm (a task dimension)
    sweep:                                  # slip trials on every dry run (omit mu: the default sweep)
      mu: [1.0, 0.6, 0.3]
      critical_knee_rmse_deg: [3, 5, 7]     # critical mu under each criterion, from the same trials

A window is the subject's ``leading_leg`` plus its heel contact (``trial.heel_contact_s`` in file
time, or ``trial.heel_contact`` = the index-th detected contact of that leg): it becomes `--set`
overrides of the subject file, so every check of :mod:`slipocp.data` applies to it.
"""
from __future__ import annotations

import glob
from pathlib import Path
from typing import Annotated, Literal, Optional, Union

from pydantic import Field, field_validator, model_validator

from slipocp.config import (
    Float,
    Int,
    SafeName,
    SlipSweep,
    StrictModel,
    read_yaml,
    validate,
)
from slipocp.errors import InputError
from slipocp.slip.sweep import mu_values

Side = Literal["l", "r"]


class Window(StrictModel):
    """One analysis window: leading leg + heel contact (file time, or the index-th detected one)."""

    name: SafeName
    leg: Optional[Side] = None
    heel_contact_s: Optional[Annotated[Float, Field(ge=0)]] = None
    heel_contact_index: Optional[Annotated[Int, Field(ge=0, le=1000)]] = None

    @model_validator(mode="after")
    def _one_contact(self):
        if self.heel_contact_s is not None and self.heel_contact_index is not None:
            raise ValueError("give heel_contact_s or heel_contact_index, not both")
        if self.heel_contact_index is not None and self.leg is None:
            raise ValueError("heel_contact_index needs leg (the index counts that leg's contacts)")
        return self

    def overrides(self) -> list[str]:
        """The window as ``--set`` overrides of the subject file."""
        out = []
        if self.leg is not None:
            out.append(f"subject.leading_leg={self.leg}")
        if self.heel_contact_s is not None:
            out.append(f"subject.trial.heel_contact_s={self.heel_contact_s!r}")
        if self.heel_contact_index is not None:
            out.append(f"subject.trial.heel_contact={{leg: {self.leg}, index: {self.heel_contact_index}}}")
        return out


def _overrides_ok(items: list[str]) -> list[str]:
    for item in items:
        if "=" not in item or not item.split("=", 1)[0].strip():
            raise ValueError(f"expected a --set item key.path=value, got {item!r}")
    return items


SetList = Annotated[list[str], Field(default_factory=list)]


class SolveSettings(StrictModel):
    """Settings of every dry solve: ``--set`` overrides (problem fields, or ``subject.*``)."""

    set: SetList

    @field_validator("set")
    @classmethod
    def _items(cls, value):
        return _overrides_ok(value)


class SweepSettings(StrictModel):
    """The slip trials on every dry run: a mu list, or the default sweep of the problem file
    (``slip.mu_start``/``mu_step``/``mu_floor``, each overridable here)."""

    enabled: bool = True
    mu: Optional[list[Annotated[Float, Field(gt=0, le=2)]]] = Field(None, min_length=1)
    mu_start: Optional[Float] = Field(None, gt=0, le=2)
    mu_step: Optional[Float] = Field(None, gt=0, le=1)
    mu_floor: Optional[Float] = Field(None, gt=0, le=2)
    #: critical mu under each knee-RMSE criterion [deg], read from the same trials (no new trials)
    critical_knee_rmse_deg: list[Annotated[Float, Field(gt=0)]] = Field(default_factory=list)
    #: sweep dry runs that are not `converged` (the sweep is then marked as forced)
    force: bool = False

    @model_validator(mode="after")
    def _mu_or_range(self):
        if self.mu is not None and any(x is not None for x in (self.mu_start, self.mu_step, self.mu_floor)):
            raise ValueError("give a mu list or a range (mu_start/mu_step/mu_floor), not both")
        if self.mu is not None and len(set(self.mu)) != len(self.mu):
            raise ValueError("mu values must be distinct")
        return self

    def range_overrides(self) -> dict:
        return {k: getattr(self, k) for k in ("mu_start", "mu_step", "mu_floor") if getattr(self, k) is not None}


class RecoverSettings(StrictModel):
    """Recovery cells (:mod:`slipocp.recovery.case`) on every dry run: mu x reaction latency.

    The cells use the dry run's own ``recovery:`` section (the problem file's, after the study's
    overrides) with ``set`` on top: ``recovery.*`` overrides of the cells only, so a new iteration
    budget re-runs the cells, not the dry solves.  ``refine_max_iter``: a cell whose verdict is solver
    trouble is solved once more with this IPOPT budget, warm-started from its own last iterate (as
    ``slipocp recover --refine-iterations``).  ``warm_start``: a cell starts from the solution of a
    neighbour when that one was recovered by a correction - ``larger_mu``: the same latency at the next
    larger mu of the list (as ``slipocp recover``'s map; the list must then go from largest to
    smallest), ``shorter_latency``: the same mu at the next shorter latency (its trajectory after the
    longer latency, on the same mesh points); ``none``: every cell starts from its passive run."""

    mu: list[Annotated[Float, Field(gt=0, le=2)]] = Field(min_length=1)
    latency_s: list[Annotated[Float, Field(ge=0, le=1)]] = Field(min_length=1)
    force: bool = False
    set: SetList
    refine_max_iter: Optional[Int] = Field(None, ge=1)
    warm_start: Literal["none", "larger_mu", "shorter_latency"] = "none"

    @field_validator("set")
    @classmethod
    def _recovery_items(cls, value):
        for item in _overrides_ok(value):
            if not item.split("=", 1)[0].strip().startswith("recovery."):
                raise ValueError(f"only recovery.* overrides here (the cells' settings), got {item!r}")
        return value

    @field_validator("mu", "latency_s")
    @classmethod
    def _distinct(cls, value):
        if len(set(value)) != len(value):
            raise ValueError("values must be distinct")
        return value


class Study(StrictModel):
    name: SafeName
    description: str = ""
    subjects: list[str] = Field(min_length=1)
    windows: Optional[list[Window]] = Field(None, min_length=1)
    solve: SolveSettings = SolveSettings()
    variants: dict[SafeName, list[str]] = Field(default_factory=lambda: {"baseline": []}, min_length=1)
    seeds: list[Annotated[Int, Field(ge=0)]] = Field(default_factory=lambda: [1], min_length=1)
    sweep: SweepSettings = SweepSettings()
    recover: Optional[RecoverSettings] = None
    #: absolute subject files after glob expansion (filled by :func:`load_study`)
    subject_files: tuple[Path, ...] = Field((), exclude=True)
    source_file: Optional[Path] = Field(None, exclude=True)

    @field_validator("variants")
    @classmethod
    def _variant_items(cls, value):
        for items in value.values():
            _overrides_ok(items)
        return value

    @field_validator("windows")
    @classmethod
    def _distinct_windows(cls, value):
        if value is not None and len({w.name for w in value}) != len(value):
            raise ValueError("window names must be distinct")
        return value

    @field_validator("seeds")
    @classmethod
    def _distinct_seeds(cls, value):
        if len(set(value)) != len(value):
            raise ValueError("seeds must be distinct")
        return value

    def window_list(self) -> list[Window]:
        return list(self.windows) if self.windows else [Window(name="default")]


def _expand_subjects(patterns: list[str], base: Path, path: Path) -> tuple[Path, ...]:
    """Subject files named by paths or globs (relative to the study file); each must match."""
    out: list[Path] = []
    for k, pat in enumerate(patterns):
        full = Path(pat).expanduser()
        full = full if full.is_absolute() else base / full
        if glob.has_magic(str(full)):
            hits = sorted(Path(p).resolve() for p in glob.glob(str(full)))
            if not hits:
                raise InputError(f"the glob {pat!r} matches no file", path, f"subjects[{k}]")
        else:
            if not full.is_file():
                raise InputError(f"file not found: {full}", path, f"subjects[{k}]")
            hits = [full.resolve()]
        out += [h for h in hits if h not in out]
    return tuple(out)


def load_study(path: Union[str, Path]) -> Study:
    """Read and validate a study file; subject paths/globs are resolved against its folder."""
    path = Path(path)
    study = validate(Study, read_yaml(path), path)
    files = _expand_subjects(study.subjects, path.resolve().parent, path)
    return study.model_copy(update={"subject_files": files, "source_file": path.resolve()})


def mu_list(study: Study, slip: SlipSweep, source: str) -> list[float]:
    """The mu values of a sweep task: the study's list, or the (overridden) default sweep."""

    if study.sweep.mu is not None:
        return [float(m) for m in study.sweep.mu]
    cfg = validate(SlipSweep, {**slip.model_dump(), **study.sweep.range_overrides()}, Path(source), "sweep")
    return [float(m) for m in mu_values(cfg)]
