"""The run folder, one owner for every kind of run (dry solve, sweep, comparison, and later ones).

* :mod:`.folder` - creating and naming a run (``<run-id>.partial`` -> ``<run-id>[-<status>]``),
  the JSON encoding, config.yaml, listing and cleaning stale folders.
* :mod:`.dry` - what a dry run folder holds: the OpenSim files, figures and ``solution.npz``
  (written and read back).
* :mod:`.load` - an existing run read back for a follow-up job (a sweep on a dry run), every
  file checked before it is trusted.
* :mod:`.sweep_files` - what a sweep folder holds (sweep.csv/json, Table 1, Figs. 5-6, motions).

Every name of :mod:`.folder` is re-exported here: ``from slipocp.results import RunFolder``.
"""
from slipocp.results.folder import (GOOD_STATUS, NONFINITE, OWNER, PARTIAL, PartialDir, RunFolder,  # noqa: F401
                     dumps, list_runs, open_run, owner_of, partial_state, read_summary, remove_partial, results_root,
                     status_suffix)
