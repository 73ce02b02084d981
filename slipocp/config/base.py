"""Shared field types of the configuration: numbers that are not booleans, safe names, the strict base model."""
from __future__ import annotations

import re
import reprlib
from typing import Annotated, Literal, Union

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field

Side = Literal["l", "r"]


def _not_bool(value):
    """YAML reads ``true``/``yes``/``on`` as booleans and pydantic would take them as 1 / 1.0
    (``elements_per_foot: true`` -> one contact element): a number field must get a number."""
    if isinstance(value, bool):
        raise ValueError(f"expected a number, got the boolean {value}")
    return value


#: a number that is not a boolean; NaN and inf are refused for every model (``allow_inf_nan=False``)
Float = Annotated[float, BeforeValidator(_not_bool)]
Int = Annotated[int, BeforeValidator(_not_bool)]
#: a cutoff frequency [Hz]: positive (0 or less has no meaning and divides by zero in the spline)
CutoffHz = Union[Annotated[Float, Field(gt=0, le=1000)], Literal["gcv"]]
#: a subject name becomes the folder ``results/<name>/``: one safe path component - no '/', not
#: '.' or '..', no leading dot (hidden folders), at most 64 characters
_SAFE_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,63}")


def _safe_name(value: str) -> str:
    if not _SAFE_NAME.fullmatch(value):
        raise ValueError("the name becomes the folder results/<name>/: use 1-64 letters, digits, '_', '-' or '.', "
                         f"not starting with '.' (got {_short(value)})")
    return value


SafeName = Annotated[str, AfterValidator(_safe_name)]

#: bounded repr of a user's value in a message: a YAML alias bomb once printed a 398 MB line
_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother = 3, 80, 80
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 6


def _names(values) -> str:
    """A few names for a message: 'a', 'b' (and N more)."""
    values = list(values)
    text = ", ".join(_short(v) for v in values[:6])
    return text + (f" (and {len(values) - 6} more)" if len(values) > 6 else "")


def _short(value) -> str:
    """``repr(value)`` cut to at most ~200 characters, without building the full repr first."""
    text = _REPR.repr(value)
    return text if len(text) <= 200 else text[:197] + "..."




class StrictModel(BaseModel):
    # allow_inf_nan=False: a NaN or inf in any float field (YAML .nan / .inf) is refused at load
    # time; unchecked, it surfaced as "residuals are not finite" deep in the solver or passed silently
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


