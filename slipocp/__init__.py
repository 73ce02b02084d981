"""slipocp - passive slip simulations after heel contact (Mahboobin, Cham & Piazza 2010, J. Biomech.).

The data flow runs one way::

    subject YAML -> config -> data + model -> dynamics + contact -> problem -> solver -> results -> report

Quick access for other tools::

    import slipocp
    model = slipocp.load_model("subjects/subject1.yaml")   # a pinocchio.Model
"""
from __future__ import annotations

import os as _os

# IPOPT's MUMPS and the BLAS bundled with CasADi spin OpenMP threads that only add system time on
# the small, sparse KKT systems of this problem (measured: 60 -> 48 ms per factorisation, and
# ~25 s of sys time per solve); parallelism is used across slip trials instead.
_os.environ.setdefault("OMP_NUM_THREADS", "1")
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from slipocp.errors import InputError  # noqa: E402
from slipocp.version import __version__  # noqa: E402


def load_model(subject_file):
    """Return the subject's planar 12-DOF ``pinocchio.Model`` (gravity along -y)."""
    from slipocp.config import load_subject
    from slipocp.model.planar import build_model

    return build_model(load_subject(subject_file)).model


__all__ = ["InputError", "load_model", "__version__"]
