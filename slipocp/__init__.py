"""slipocp - passive slip simulations after heel contact (Mahboobin, Cham & Piazza 2010, J. Biomech.).

The data flow runs one way::

    subject YAML -> config -> data + model -> dynamics + contact -> problem -> solver -> results -> report

Quick access for other tools::

    import slipocp
    model = slipocp.load_model("subjects/subject1.yaml")   # a pinocchio.Model
"""
from __future__ import annotations

__version__ = "0.1.0"

from .errors import InputError  # noqa: E402


def load_model(subject_file):
    """Return the subject's planar 12-DOF ``pinocchio.Model`` (gravity along -y)."""
    from .config import load_subject
    from .model import build_model

    return build_model(load_subject(subject_file)).model


__all__ = ["InputError", "load_model", "__version__"]
