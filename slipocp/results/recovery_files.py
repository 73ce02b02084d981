"""What a recovery-map folder holds, written by one function for both of its producers - a
``slipocp recover`` map (:mod:`slipocp.recovery.map`) and a study's maps assembled from its recover
cells (:mod:`slipocp.study.recovery_maps`): ``recovery.json`` (the summary, written last),
``recovery_table.md``, ``recovery_map.png`` (the heat maps), ``RECOVERY.md`` (the literature section),
and whatever the producer adds first (``cells/``, ``motions/``).  Through
:class:`slipocp.results.folder.PartialDir`: the folder has its final name only when complete.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Optional

from slipocp.reports.recovery import recovery_figure, recovery_markdown, recovery_table
from slipocp.results.folder import PartialDir


def write_recovery_map(base: Path, name: str, summary: dict, extra: Optional[Callable[[Path], None]] = None,
                       replace: bool = False) -> Path:
    """``<base>/<name>[-n]`` (``-<status>`` unless the summary's status is complete); ``extra(folder)``
    writes the producer's own files first (and may add to ``summary``, e.g. the motions it wrote).
    ``replace``: the folder is derived data re-made from files (a study's maps): it keeps the plain
    name, whatever the status (recovery.json says it), and a previous one is swapped out."""
    folder = PartialDir(base, name)
    if extra is not None:
        extra(folder.path)
    folder.file("recovery_table.md").write_text(recovery_table(summary))
    recovery_figure(folder.file("recovery_map.png"), summary)
    folder.file("RECOVERY.md").write_text(recovery_markdown(summary))
    folder.write_json("recovery.json", summary)
    return folder.finish("complete" if replace else summary["status"], replace=replace)
