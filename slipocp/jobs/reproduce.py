"""`slipocp reproduce`: the paper end to end, and results/REPRODUCTION.md generated from the runs.

For subject 1, subject 2 and the real OpenSim trial: the dry solve, the slip sweep, the
deterministic-vs-stochastic comparison, and the coarse-element variants (15 / 16 elements per
foot, 4 cm).  Every number of the report is read back from the runs' summary.json / sweep.json
files - nothing is typed in - next to the paper's values (:data:`PAPER`), and each one that
differs from the paper by more than its tolerance gets one line of explanation.
"""
from __future__ import annotations

import json
import re
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from slipocp.errors import InputError
from slipocp.pipelines import compare, solve_dry
from slipocp.pipelines.muscles import muscle_section_of
from slipocp.reports.recovery import recovery_figure, recovery_markdown
from slipocp.reports.reproduction import PAPER, write_report  # noqa: F401 (PAPER re-exported)
from slipocp.reports.sensitivity import Row, rows_from_study, section_markdown
from slipocp.results import results_root
from slipocp.slip import sweep
from slipocp.slip.sweep import check_mu
from slipocp.study import run as study
from slipocp.study.config import load_study
from slipocp.study.recovery_maps import maps_from_study

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data" / "opensim_subject01" / "subject01_walk_IK.mot"

@dataclass
class Case:
    key: str
    subject: str        # subject file stem
    overrides: tuple
    label: str


def cases(include_real: bool) -> list[Case]:
    out = [Case("subject1", "subject1", (), "subject 1 (89 elements)"),
           Case("subject2", "subject2", (), "subject 2 (72 elements)"),
           Case("subject1_coarse", "subject1", ("contact.elements_per_foot=15", "contact.spacing_m=0.04"),
                "subject 1 (15 elements, 4 cm)"),
           Case("subject2_coarse", "subject2", ("contact.elements_per_foot=16", "contact.spacing_m=0.04"),
                "subject 2 (16 elements, 4 cm)")]
    if include_real:
        out += [Case("real", "opensim_subject01", (), "real trial (89 elements)"),
                Case("real_coarse", "opensim_subject01", ("contact.elements_per_foot=15", "contact.spacing_m=0.04"),
                     "real trial (15 elements, 4 cm)")]
    return out


def run(root_dir: Optional[Path] = None, swarm_iterations: int = 200, paper_budget: bool = False,
        mu_floor: Optional[float] = None, only: Optional[list[str]] = None, with_compare: bool = True,
        report: Optional[Path] = None, log=print, sections: tuple = (), muscles: bool = False) -> Path:
    """Run everything, then write the report.  ``only``: case keys to run (a reduced reproduction)."""

    root = results_root(root_dir)
    include_real = SHARED.exists()
    todo = [c for c in cases(include_real) if only is None or c.key in only]
    iters = 5000 if paper_budget else swarm_iterations
    runs: dict = {}
    t0 = time.perf_counter()
    for c in todo:
        log(f"[{time.perf_counter() - t0:6.0f} s] {c.label}: dry solve")
        dry = solve_dry(ROOT / "subjects" / f"{c.subject}.yaml", list(c.overrides), results_root=root)
        folder, summary = dry.folder, dry.summary
        entry = {"dry": summary, "folder": str(folder)}
        if summary["status"] == "converged":
            log(f"[{time.perf_counter() - t0:6.0f} s] {c.label}: slip sweep")
            over = {"mu_floor": mu_floor} if mu_floor else {}
            sdir, swept = sweep.run(folder, over, quiet=True)
            entry["sweep"] = swept
            entry["figures"] = {"fig3": folder / "figures" / "fig3_tracking.png",
                                "fig4": folder / "figures" / "fig4_rcof.png",
                                "fig5": sdir / "fig5_slip_family.png"}
        runs[c.key] = entry
    if with_compare:
        for c in todo:
            if c.key.endswith("coarse") or "sweep" not in runs.get(c.key, {}):
                continue
            log(f"[{time.perf_counter() - t0:6.0f} s] {c.label}: deterministic vs stochastic (swarm {iters} iterations)")
            cdir, cs = compare(ROOT / "subjects" / f"{c.subject}.yaml", list(c.overrides), iters, root,
                                       quiet=True)
            runs[c.key]["compare"] = cs
            runs[c.key]["compare_folder"] = str(cdir)
            runs[c.key]["figures"].update({"fig7": cdir / "figures" / "fig7_moments.png",
                                           "cost": cdir / "figures" / "cost_vs_time.png"})
            per_iter = cs["swarm"]["wall_time_s"] / max(cs["swarm"]["iterations"], 1)
            runs[c.key]["projected_paper_budget_min"] = per_iter * 5000 / 60
    if muscles and runs.get("real", {}).get("sweep"):
        log(f"[{time.perf_counter() - t0:6.0f} s] real trial: muscle-driven runs and sweeps")
        sections = tuple(sections) + (muscle_section_of(Path(runs["real"]["folder"]), log),)
    total = time.perf_counter() - t0
    path = write_report(runs, include_real, iters, total, report or root / "REPRODUCTION.md", extra_sections=sections)
    log(f"[{total:6.0f} s] wrote {path}")
    return path


def _figures_of(entry: dict) -> dict:
    """A case's figure files, found again from its run folder (REPRODUCTION.json does not keep them)."""
    folder = Path(entry["folder"])
    figs = {"fig3": folder / "figures" / "fig3_tracking.png", "fig4": folder / "figures" / "fig4_rcof.png",
            "fig5": folder / "sweep" / "fig5_slip_family.png"}
    cdir = entry.get("compare_folder")
    if cdir:
        figs.update({"fig7": Path(cdir) / "figures" / "fig7_moments.png", "cost": Path(cdir) / "figures" / "cost_vs_time.png"})
    return figs


def sensitivity_section(rows_file: Path) -> str:
    """The sensitivity table (issue 12 item 7) from a `slipocp study` folder (its table.csv) or a rows
    file: a JSON list of {window, variant, dry, sweep} (run folder paths; relative ones relative to the
    file); every cell is read from those folders."""


    rows_file = Path(rows_file)
    if rows_file.is_dir():   # a `slipocp study` folder: its table.csv names the runs

        if not (rows_file / "table.csv").exists():
            raise InputError("a study folder needs its table.csv (run `slipocp study` first)", rows_file)
        return section_markdown(rows_from_study(rows_file), "sensitivity study (real trial, `slipocp study`)",
                                f"Produced through `slipocp study` (`{rows_file}`; its study.yaml lists every "
                                "variant's --set overrides), one dry solve + default sweep per task.")
    try:
        items = json.loads(rows_file.read_text())
        base = rows_file.parent
        rows = [Row(str(r["window"]), str(r["variant"]), base / r["dry"], base / r["sweep"] if r.get("sweep") else None)
                for r in items]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"expected a JSON list of {{window, variant, dry, sweep}} ({exc})", rows_file) from None
    return section_markdown(rows)


def is_study_file(path: Path) -> bool:
    return Path(path).suffix in (".yaml", ".yml")


def run_study(study_file: Path, root: Optional[Path] = None, workers: int = 1, log=print) -> Path:
    """Run (or resume: finished tasks are read, not run) a study through :func:`slipocp.study.run.run`;
    its folder is ``<root>/<study name>`` (default ``results/studies/<name>``).  Returns the folder."""

    study_file = Path(study_file)
    if not study_file.is_file():
        raise InputError("study file not found", study_file)
    out = (Path(root) if root else results_root() / "studies") / load_study(study_file).name
    log(f"study {study_file} -> {out} (finished tasks are skipped)")
    res = study.run(study_file, workers=workers, out=out, progress=False, log=log)
    log(f"study {study_file}: {res['info']['statuses']}")
    return Path(res["out"])


def recovery_section(source: Path, report: Path) -> str:
    """The recovery map's 'beyond the paper' section (slipocp.reports.recovery) from a `slipocp recover`
    map's recovery.json or from a `slipocp study` folder (its recover tasks, read from their files);
    the heat map goes next to the report (figures/recovery_map[-<group>].png)."""


    source = Path(source)
    figs = Path(report).parent / "figures"
    if source.is_dir():

        maps = maps_from_study(source)
        if not maps:
            raise InputError("this study has no recover tasks (a 'recover:' section)", source / "study.yaml")
        parts = []
        for name, summary in maps.items():
            fname = "recovery_map.png" if len(maps) == 1 else f"recovery_map-{name}.png"
            figs.mkdir(parents=True, exist_ok=True)
            recovery_figure(figs / fname, summary)
            parts.append(recovery_markdown(summary, figure=f"figures/{fname}"))
        return "\n".join(parts)
    try:
        summary = json.loads(source.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read a recovery map ({exc})", source) from None
    fig = source.parent / "recovery_map.png"
    rel = None
    if fig.exists():
        dst = figs / "recovery_map.png"
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(fig, dst)
        rel = "figures/recovery_map.png"
    return recovery_markdown(summary, figure=rel)


def rebuild(runs_json: Path, report: Path, sections: tuple = (), swarm_iterations: int = 200) -> Path:
    """Rewrite the report from a previous reproduction's REPRODUCTION.json (no solve), with extra sections."""

    try:
        runs = json.loads(Path(runs_json).read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read a reproduction's runs ({exc})", runs_json) from None
    for entry in runs.values():
        entry["figures"] = _figures_of(entry)

    old = Path(runs_json).with_suffix(".md")
    made = re.search(r"git commit `([0-9a-f]+)`", old.read_text()) if old.exists() else None
    provenance = (f"**Rewritten** by `slipocp reproduce --from-runs` from the runs of an earlier reproduction"
                  f"{f' made at git commit `{made.group(1)}`' if made else ''} (`{runs_json}`): the numbers are those "
                  "runs' and the configuration each ran with is its folder's `config.yaml`, which may differ from "
                  "today's defaults; the commit below is the one that wrote this file.")
    return write_report(runs, "real" in runs, swarm_iterations, 0.0, report, extra_sections=sections,
                        provenance=provenance)


def main(args) -> int:
    known = {c.key for c in cases(True)}
    for key in args.only or []:
        if key not in known:
            raise InputError(f"unknown case {key!r}; choose from {' '.join(sorted(known))}", field="--only")
    if args.swarm_iterations < 1:
        raise InputError(f"must be >= 1, got {args.swarm_iterations}", field="--swarm-iterations")
    if args.mu_floor is not None:
        check_mu(args.mu_floor, "--mu-floor", upper=1.0)
    if args.paper_budget:
        print("paper budget: 5000 swarm iterations per subject, projected ~20-25 min each on 2 cores "
              "(benchmarks/swarm.py measures it)", file=sys.stderr)
    report = args.report or results_root(args.results) / "REPRODUCTION.md"
    log = lambda m: print(m, file=sys.stderr)   # noqa: E731
    if args.study_workers < 1:
        raise InputError(f"must be >= 1, got {args.study_workers}", field="--study-workers")

    def folder(item: Path) -> Path:   # a study file is run (or resumed) first, then read like its folder
        return run_study(item, args.study_root, args.study_workers, log) if is_study_file(item) else item

    sections = []
    sections += [sensitivity_section(folder(item)) for item in args.sensitivity]
    muscle_run = getattr(args, "muscles", None)
    if muscle_run is not None and muscle_run != "real":
        sections.append(muscle_section_of(Path(muscle_run), log))
    if args.recovery:
        sections.append(recovery_section(folder(args.recovery), report))
    if args.from_runs:
        path = rebuild(args.from_runs, report, tuple(sections), args.swarm_iterations)
    else:
        path = run(args.results, args.swarm_iterations, args.paper_budget, args.mu_floor, args.only,
                   not args.no_compare, report, log=log, sections=tuple(sections), muscles=muscle_run == "real")
    print(f"-> {path}")
    return 0
