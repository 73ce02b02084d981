"""Reading YAML (bounded size and alias expansion), one-line validation errors, --set overrides, loading
subject and problem files with their paths resolved."""
from __future__ import annotations

import difflib
import math
from pathlib import Path
from typing import Any, Optional, get_args, get_origin

import yaml
from pydantic import BaseModel, ValidationError

from slipocp.config.base import StrictModel, _short
from slipocp.config.problem import Problem
from slipocp.config.subject import Subject
from slipocp.errors import InputError

# ----------------------------------------------------------------------------------------- loading
#: a subject or problem file is a few kB; anything above this is not one (and is refused unread)
MAX_YAML_BYTES = 1_000_000
#: nodes of a YAML document after expanding aliases: the shipped files have ~200; a "billion
#: laughs" file of 9 nested aliases x 9 expands to 387 million
MAX_YAML_NODES = 100_000


class _BoundedLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses documents whose alias expansion is huge or recursive.

    PyYAML shares aliased nodes, so loading a bomb is cheap - but validating or quoting it is not.
    The node graph is measured (memoised by node) before it is turned into Python objects."""

    def construct_document(self, node):
        _expanded_size(node, {}, set())
        return super().construct_document(node)

    def construct_mapping(self, node, deep=False):
        """A key given twice in one mapping is an error: YAML's loaders keep the last one silently,
        so a study's second variant ``baseline:`` or a second ``mass_kg:`` would replace the first
        unseen.  (Merge keys ``<<:`` may still be overridden, as YAML intends.)"""
        seen = {}
        if isinstance(node, yaml.MappingNode):
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge" or not isinstance(key_node, yaml.ScalarNode):
                    continue
                key = self.construct_object(key_node)
                try:
                    first = seen.setdefault(key, key_node)
                except TypeError:   # an unhashable key: the base class reports it
                    continue
                if first is not key_node:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {_short(key)} (first at line {first.start_mark.line + 1}; "
                                    "YAML would keep only the last)", key_node.start_mark)
        return super().construct_mapping(node, deep)


class _YamlTooBig(Exception):
    pass


def _expanded_size(node, memo: dict, active: set) -> int:
    key = id(node)
    if key in memo:
        return memo[key]
    if key in active:
        raise _YamlTooBig("a recursive alias (an anchor used inside itself)")
    active.add(key)
    size = 1
    if isinstance(node, yaml.MappingNode):
        size += sum(_expanded_size(k, memo, active) + _expanded_size(v, memo, active) for k, v in node.value)
    elif isinstance(node, yaml.SequenceNode):
        size += sum(_expanded_size(v, memo, active) for v in node.value)
    active.discard(key)
    if size > MAX_YAML_NODES:
        raise _YamlTooBig(f"aliases expand to more than {MAX_YAML_NODES} values")
    memo[key] = size
    return size


def parse_yaml(text: str, source: Optional[Path] = None, what: str = "") -> Any:
    """``yaml.safe_load`` with bounded alias expansion and nesting; faults are :class:`InputError`."""
    try:
        return yaml.load(text, Loader=_BoundedLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise InputError(f"{what}not valid YAML{where}: {getattr(exc, 'problem', None) or exc}", source) from None
    except _YamlTooBig as exc:
        raise InputError(f"{what}refused: {exc}", source) from None
    except RecursionError:
        raise InputError(f"{what}refused: nested too deeply", source) from None
    except (ValueError, OverflowError) as exc:  # e.g. an integer of more than 4300 digits
        raise InputError(f"{what}not valid YAML: {exc}", source) from None


def read_yaml(path: Path) -> dict:
    """A YAML file whose top level is a mapping; a missing, oversized, binary or garbled file, or a
    folder, is an :class:`InputError` naming it (never a traceback)."""
    path = Path(path)
    if not path.exists():
        raise InputError("file not found", path)
    if path.is_dir():
        raise InputError("is a folder, expected a YAML file", path)
    if not path.is_file():  # a device (/dev/zero never ends), a FIFO (blocks until a writer comes), a socket
        raise InputError("is not a regular file (a device, FIFO or socket), expected a YAML file", path)
    try:
        size = path.stat().st_size
        if size > MAX_YAML_BYTES:
            raise InputError(f"file is {size} bytes, larger than the {MAX_YAML_BYTES} bytes a configuration "
                             "file may have", path)
        with open(path, "rb") as f:  # read at most the limit: a file may grow while it is read
            raw = f.read(MAX_YAML_BYTES + 1)
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", path) from None
    if len(raw) > MAX_YAML_BYTES:
        raise InputError(f"larger than the {MAX_YAML_BYTES} bytes a configuration file may have", path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("not a text file (cannot decode as UTF-8): expected a YAML file", path) from None
    data = parse_yaml(text, path)
    if not isinstance(data, dict):
        raise InputError(f"expected a mapping of fields at the top level, got {type(data).__name__}", path)
    return data


_TYPE_TAGS = {"float", "int", "str", "bool", "list", "dict", "tuple", "none"}


def _model_names() -> set[str]:
    """Class names of every configuration model: pydantic tags a union's model member with it."""
    out, todo = set(), [StrictModel]
    while todo:
        cls = todo.pop()
        out.add(cls.__name__)
        todo += cls.__subclasses__()
    return out


def _loc_parts(loc) -> list[str]:
    names = _model_names()
    return [str(p) for p in loc if not (isinstance(p, str) and (p in _TYPE_TAGS or "[" in p or "-" in p or p in names))]


def _clean_loc(loc) -> str:
    """Field path without pydantic's union-member tags (``float``, ``literal['auto']``, a model's name...)."""
    return ".".join(_loc_parts(loc)) or "(top level)"


def _as_model(ann):
    """The configuration model an annotation holds (``Optional[X]``, ``Annotated[X, ...]``), or None."""
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for arg in get_args(ann):
        found = _as_model(arg)
        if found is not None:
            return found
    return None


def _model_at(ann, parts: list[str]):
    """The model a field path leads to from ``ann`` (dict values and union members followed), or None."""
    if not parts:
        return _as_model(ann)
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        f = ann.model_fields.get(parts[0])
        return _model_at(f.annotation, parts[1:]) if f is not None else None
    if get_origin(ann) is dict:
        return _model_at(get_args(ann)[1], parts[1:])
    for arg in get_args(ann):
        found = _model_at(arg, parts)
        if found is not None:
            return found
    return None


def _unknown_key(cls, parts: list[str]) -> str:
    """'unknown key (did you mean X? fields here: a, b, c)' - the section's own fields listed."""
    section = _model_at(cls, parts[:-1]) if cls is not None else None
    if section is None:
        return "unknown key (not a field of this section)"
    fields = [f for f in section.model_fields if f != "source_file"]
    close = difflib.get_close_matches(parts[-1] if parts else "", fields, n=1, cutoff=0.6)
    hint = f"did you mean {close[0]}? " if close else ""
    return f"unknown key ({hint}fields here: {', '.join(fields)})"


def _validation_error(exc: ValidationError, path: Path, prefix: str = "", cls=None) -> InputError:
    """The first problem as one line naming ``path`` and the field (:func:`_validation_parts`)."""
    msg, loc = _validation_parts(exc, prefix, cls)
    return InputError(msg, path, loc)


def _validation_parts(exc: ValidationError, prefix: str = "", cls=None) -> tuple[str, str]:
    """(message, field path) of the first problem; the alternatives of a union are joined with 'or'; an
    unknown key lists the section's fields.  The bad value is quoted through a bounded repr (at most ~200
    characters).  A mapping given to a union of a string and a section is judged as the section."""
    errs = exc.errors(include_url=False)
    deeper = [_clean_loc(e["loc"]) for e in errs]
    errs = [e for e in errs if not (isinstance(e.get("input"), dict) and e["type"].endswith("_type")
                                    and any(d.startswith(_clean_loc(e["loc"]) + ".") for d in deeper))] or errs
    errs.sort(key=lambda e: e["type"] != "extra_forbidden")  # a misspelt key first: it explains a 'missing'
    loc = _clean_loc(errs[0]["loc"])
    same = [e for e in errs if _clean_loc(e["loc"]) == loc]
    msgs = []
    for e in same:
        if e["type"] == "extra_forbidden":
            msgs.append(_unknown_key(cls, _loc_parts(e["loc"])))
        elif e["type"] == "missing":
            msgs.append("missing required field")
        else:
            msgs.append(e["msg"].removeprefix("Value error, "))
    msg = " or ".join(dict.fromkeys(msgs))
    e = same[0]
    if (e["type"] not in ("missing", "extra_forbidden", "value_error") and "input" in e
            and not isinstance(e["input"], dict)):
        msg = f"{msg} (got {_short(e['input'])})"
    rest = len(errs) - len(same)
    more = f" (and {rest} more problem{'s' if rest > 1 else ''})" if rest else ""
    loc = f"{prefix}.{loc}" if prefix and loc != "(top level)" else (prefix or loc)
    return msg + more, loc


def validate(cls, data: Any, path: Path, prefix: str = ""):
    """``cls.model_validate(data)`` with any fault as one-line :class:`InputError` naming ``path``."""
    try:
        return cls.model_validate(data)
    except ValidationError as exc:
        raise _validation_error(exc, path, prefix, cls) from None


def validate_overridden(cls, data: dict, overrides: Optional[list[str]], path: Path, prefix: str = ""):
    """``--set`` overrides applied to ``data`` (read from ``path``), then validated as ``cls``.  A fault
    in a field an override set names the override (``--set recovery.max_iter=abc: field ...``), not
    the file: the value came from the command line, and the file is fine."""
    merged = apply_overrides(data, overrides or [], path)
    try:
        return cls.model_validate(merged)
    except ValidationError as exc:
        msg, loc = _validation_parts(exc, prefix, cls)
    for item in reversed(overrides or []):      # the last override of a key is the one that counts
        key = item.split("=", 1)[0].strip()
        full = f"{prefix}.{key}" if prefix else key
        if loc == full or loc.startswith(full + "."):
            raise InputError(msg, f"--set {item.strip()}", loc) from None
    inside = [item for item in overrides or [] if loc == "(top level)" or
              (f"{prefix}.{item.split('=', 1)[0].strip()}" if prefix else item.split("=", 1)[0].strip())
              .startswith(loc + ".")]
    if inside and _valid(cls, data):           # a section check that only the overrides broke
        raise InputError(msg, f"--set {inside[-1].strip()}", loc) from None
    raise InputError(msg, path, loc) from None


def _valid(cls, data: dict) -> bool:
    try:
        cls.model_validate(data)
    except ValidationError:
        return False
    return True


def _resolve(base: Path, p: Optional[Path]) -> Optional[Path]:
    if p is None:
        return None
    p = Path(p).expanduser()
    return p if p.is_absolute() else (base / p).resolve()


def _with_paths(model: BaseModel, base: Path, path: Path, prefix: str = "", check: bool = True) -> dict:
    """Rebuild the model's data with every Path field resolved against ``base`` (and checked)."""
    out: dict[str, Any] = {}
    for name in type(model).model_fields:
        value = getattr(model, name)
        field = f"{prefix}{name}"
        if isinstance(value, BaseModel):
            out[name] = type(value)(**_with_paths(value, base, path, field + ".", check))
        elif isinstance(value, Path) and name != "source_file":
            resolved = _resolve(base, value)
            if check and not resolved.exists():
                raise InputError(f"file not found: {resolved}", path, field)
            if check and resolved.is_dir():  # every path field names a file (data, model, problem)
                raise InputError(f"is a folder, expected a file: {resolved}", path, field)
            out[name] = resolved
        else:
            out[name] = value
    return out


def apply_overrides(data: dict, overrides: list[str], path: Path) -> dict:
    """Apply ``--set a.b=value`` overrides (value parsed as YAML) to a nested dict.

    A key path must name fields (no empty parts), and it may not reach *through* a value
    (``--set trial.ik_file.x=1``): that used to replace the value by a section silently."""
    data = dict(data)
    for item in overrides or []:
        if "=" not in item:
            raise InputError(f"--set expects key.path=value, got {_short(item)}")
        key, raw = item.split("=", 1)
        key = key.strip()
        parts = key.split(".")
        if not all(parts):
            raise InputError(f"--set {_short(key)}: expected a dotted field path like mesh.intervals")
        value = parse_yaml(raw, what=f"--set {_short(key)}: value ")
        node = data
        for depth, part in enumerate(parts[:-1]):
            nxt = node.get(part)
            if nxt is not None and not isinstance(nxt, dict):
                raise InputError(f"--set {_short(key)}: '{'.'.join(parts[:depth + 1])}' is a value, not a section "
                                 f"(it is {_short(nxt)})", path)
            nxt = dict(nxt) if isinstance(nxt, dict) else {}
            node[part] = nxt
            node = nxt
        node[parts[-1]] = value
    return data


def _validated(cls, path: Path, overrides: Optional[list[str]]):
    """Read a YAML file, apply ``--set`` overrides and validate it as ``cls`` (one-line errors)."""
    return validate_overridden(cls, read_yaml(path), overrides, path)


def load_subject(path: str | Path, overrides: Optional[list[str]] = None, check_files: bool = True) -> Subject:
    """Read a subject YAML file; raise :class:`InputError` (one line) on any problem."""
    path = Path(path)
    subject = _validated(Subject, path, overrides)
    resolved = _with_paths(subject, path.resolve().parent, path, check=check_files)
    resolved["source_file"] = path.resolve()
    return Subject(**resolved)


def load_problem(path: str | Path, overrides: Optional[list[str]] = None) -> Problem:
    path = Path(path)
    problem = _validated(Problem, path, overrides)
    return Problem(**{**problem.model_dump(), "source_file": path.resolve()})


def split_overrides(overrides: Optional[list[str]]) -> tuple[list[str], list[str]]:
    """Route ``--set`` items: ``subject.x=..`` (or a subject field) to the subject, the rest to the problem."""
    subj, prob = [], []
    subject_keys = set(Subject.model_fields)
    for item in overrides or []:
        key = item.split("=", 1)[0].strip()
        head = key.split(".", 1)[0]
        if head == "subject":
            if "." not in key:  # --set subject=3 would replace the whole subject file
                raise InputError(f"--set {_short(key)}: name a field of the subject file, e.g. subject.mass_kg=70")
            subj.append(item.split(".", 1)[1])
        elif head in subject_keys and head not in Problem.model_fields:
            subj.append(item)
        else:
            prob.append(item)
    return subj, prob


def load_run_config(subject_file: str | Path, overrides: Optional[list[str]] = None) -> tuple[Subject, Problem]:
    """The subject and the problem file it names, with ``--set`` overrides applied to either."""
    subj_over, prob_over = split_overrides(overrides)
    subject = load_subject(subject_file, subj_over)
    problem = load_problem(subject.problem, prob_over)
    return subject, problem


def resolved_config(subject: Subject, problem: Problem) -> dict:
    """Everything needed to rerun: both configurations, fully resolved, as plain data."""
    return {
        "subject": subject.model_dump(mode="json"),
        "problem": problem.model_dump(mode="json"),
    }


def finite(x: float) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)
