"""The field reference of the subject and problem files, generated from the config models themselves
(`slipocp fields`), so it can never drift from what the loader accepts.

For every key: its dotted name, type, default (or "required"), the range the validator enforces, the
unit (from the name's suffix, the project's convention: ``_m``, ``_s``, ``_N``, ``_deg`` ...) and the
documentation written beside the field in :mod:`slipocp.config.subject` / :mod:`slipocp.config.problem`
(the ``#:`` comment lines above it, or the comment at the end of its line).  Those comments are the one
place a setting is explained; this module only reads them (``ast`` + ``tokenize`` on the source).
"""
from __future__ import annotations

import ast
import inspect
import io
import tokenize
import typing
from dataclasses import dataclass
from functools import lru_cache

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

#: unit of a field from the end of its name (longest suffix first)
UNITS = (("_fraction_bw", "fraction of body weight"), ("_Nm_per_rad_s", "N m s/rad"), ("_Nm_per_rad", "N m/rad"),
         ("_Nm_per_s", "N m/s"), ("_m_s", "m/s"), ("_Nm", "N m"), ("_deg", "deg"), ("_rad", "rad"), ("_kg", "kg"),
         ("_Hz", "Hz"), ("_ms", "ms"), ("_N", "N"), ("_m", "m"), ("_s", "s"))


@dataclass(frozen=True)
class FieldDoc:
    key: str
    type: str
    default: str
    limits: str
    unit: str
    doc: str


@lru_cache(maxsize=None)
def _comments(cls: type) -> dict[str, str]:
    """field name -> its documentation comment in the class source (``#:`` lines above, else the
    comment ending its line)."""
    try:
        lines, start = inspect.getsourcelines(cls)
    except (OSError, TypeError):
        return {}
    src = "".join(lines)
    inline: dict[int, str] = {}
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.COMMENT:
            inline[tok.start[0]] = tok.string
    tree = ast.parse(src.lstrip() if src[:1].isspace() else src)
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    out = {}
    for node in body:
        if not (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)):
            continue
        above, k = [], node.lineno - 1
        while k >= 1 and lines[k - 1].strip().startswith("#:"):
            above.insert(0, lines[k - 1].strip()[2:].strip())
            k -= 1
        text = " ".join(above)
        if not text:
            c = inline.get(node.end_lineno, "")
            text = c.lstrip("#").strip()
        out[node.target.id] = text
    return out


def _limits(info) -> str:
    parts = []
    for m in info.metadata:
        for name, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
            v = getattr(m, name, None)
            if v is not None:
                parts.append(f"{sym} {v:g}" if isinstance(v, (int, float)) else f"{sym} {v}")
    return ", ".join(parts)


def _type_name(t) -> str:
    """A readable type: Annotated metadata dropped, Optional as '| None', Literal as its choices."""
    origin, args = typing.get_origin(t), typing.get_args(t)
    if origin is typing.Annotated:
        return _type_name(args[0])
    if origin is typing.Literal:
        return " | ".join(repr(a) for a in args)
    if origin is typing.Union or str(origin) == "<class 'types.UnionType'>":
        names = [_type_name(a) for a in args if a is not type(None)]
        return " | ".join(names) + (" | None" if type(None) in args else "")
    if origin in (tuple, list):
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {_type_name(args[0])}"
        return f"({', '.join(_type_name(a) for a in args)})"
    if origin is dict:
        return f"{{{_type_name(args[0])}: {_type_name(args[1])}}}"
    return getattr(t, "__name__", str(t)).replace("PosixPath", "path").replace("Path", "path")


def _default(info) -> str:
    if info.is_required():
        return "required"
    if info.default_factory is not None:
        value = info.default_factory()
    elif info.default is PydanticUndefined:
        return "required"
    else:
        value = info.default
    if isinstance(value, BaseModel):
        return "(section)"
    return repr(value)


def _unit(name: str) -> str:
    return next((u for suffix, u in UNITS if name.endswith(suffix)), "")


def _submodel(annotation):
    """The section model of a field, when the field is a (optional) section."""
    for a in (annotation, *typing.get_args(annotation)):
        if isinstance(a, type) and issubclass(a, BaseModel):
            return a
    return None


def reference(cls: type[BaseModel], prefix: str = "") -> list[FieldDoc]:
    """Every key of ``cls`` (sections expanded), in declaration order."""
    out = []
    docs = {}
    for klass in reversed(cls.__mro__):
        if isinstance(klass, type) and issubclass(klass, BaseModel) and klass is not BaseModel:
            docs.update(_comments(klass))
    for name, info in cls.model_fields.items():
        if name == "source_file":
            continue
        key = f"{prefix}{name}"
        sub = _submodel(info.annotation)
        if sub is not None:
            own = sub.__dict__.get("__doc__") or ""
            doc = docs.get(name) or " ".join(own.split("\n\n")[0].split())
            out.append(FieldDoc(key, "section", _default(info), "", "", doc))
            out += reference(sub, key + ".")
            continue
        out.append(FieldDoc(key, _type_name(info.annotation), _default(info), _limits(info), _unit(name),
                            docs.get(name, "")))
    return out


def markdown(title: str, rows: list[FieldDoc]) -> str:
    def cell(x: str) -> str:
        return x.replace("|", "\\|").replace("\n", " ")

    lines = [f"### {title}", "", "| key | type | default | range | unit | meaning |", "|---|---|---|---|---|---|"]
    lines += [f"| `{r.key}` | {cell(r.type)} | {cell(r.default)} | {cell(r.limits)} | {r.unit} | {cell(r.doc)} |"
              for r in rows]
    return "\n".join(lines) + "\n"


def text(title: str, rows: list[FieldDoc]) -> str:
    out = [title, "=" * len(title)]
    for r in rows:
        if r.type == "section":
            out.append(f"\n[{r.key}]  {r.doc}")
            continue
        extra = ", ".join(x for x in (r.unit, r.limits) if x)
        out.append(f"  {r.key} = {r.default}" + (f"   ({extra})" if extra else "") + (f"\n      {r.doc}" if r.doc else ""))
    return "\n".join(out) + "\n"
