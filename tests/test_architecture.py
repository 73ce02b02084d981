"""The house plan (README "How the code is laid out"): imports point down only.

The graph is built statically from every ``import`` in ``slipocp/``, *including* imports inside
functions (they are the ones that hide cycles), so a lazy import cannot smuggle an upward arrow or
a cycle past this test.  Rooms are the packages and the few top-level modules; :data:`FLOORS` lists
them bottom-up.  A module may import its own room or a lower floor, never a room on its own floor
or above.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "slipocp"

#: bottom-up; rooms on one floor do not import each other
FLOORS = (
    ("conventions", "errors", "interrupt", "version"),
    ("config",),
    ("formats",),
    ("codegen",),
    ("model",),
    ("muscles",),
    ("data",),
    ("analysis",),
    ("ocp",),
    ("swarm",),
    ("tracking",),
    ("reports",),
    ("results",),
    ("slip",),
    ("recovery", "checks"),
    ("pipelines",),
    ("study",),
    ("jobs",),
    ("cli",),
    ("__main__",),
)
#: optional or heavy third-party modules that may be imported inside a function (STYLE habit 10)
LAZY_ALLOWED = ("matplotlib", "dask", "distributed", "opensim", "pyarrow", "imageio_ffmpeg", "PIL",
                "scipy.stats")
#: the one place a slipocp module is imported inside a function on purpose: the CLI's job dispatch
#: (importlib, not an import statement) and the package face's ``load_model`` (keeps ``import
#: slipocp`` light for other tools)
LAZY_INTERNAL_ALLOWED = {"slipocp"}


def _modules() -> dict[str, Path]:
    out = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _room(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "slipocp"


def _floor(room: str) -> int:
    for k, rooms in enumerate(FLOORS):
        if room in rooms:
            return k
    raise AssertionError(f"room {room!r} is not on any floor of tests/test_architecture.FLOORS")


def _imports(module: str, path: Path):
    """(target, lazy, lineno) for every import in the file; targets resolved to absolute names."""
    tree = ast.parse(path.read_text())
    is_pkg = path.name == "__init__.py"
    lazy_nodes = {id(sub) for node in ast.walk(tree) if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
                  for sub in ast.walk(node) if isinstance(sub, (ast.Import, ast.ImportFrom))}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, id(node) in lazy_nodes, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = module.split(".")
                if not is_pkg:
                    parts = parts[:-1]
                parts = parts[: len(parts) - (node.level - 1)]
                base = ".".join(parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            names = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in MODULES]
            for t in names or [base]:
                yield t, id(node) in lazy_nodes, node.lineno


def _internal(target: str) -> str | None:
    if target.split(".")[0] != "slipocp":
        return None
    while target not in MODULES and "." in target:
        target = target.rsplit(".", 1)[0]
    return target


def _graph():
    edges, problems = {}, []
    for m, p in MODULES.items():
        edges[m] = set()
        for target, lazy, line in _imports(m, p):
            t = _internal(target)
            where = f"{p.relative_to(PKG.parent)}:{line}"
            if t is None:
                if lazy and not target.startswith(LAZY_ALLOWED) and target.split(".")[0] not in _STDLIB_OK:
                    problems.append(f"{where}: '{target}' imported inside a function (only optional heavy "
                                    f"dependencies may be: {', '.join(LAZY_ALLOWED)})")
                continue
            if t == m:
                continue
            edges[m].add(t)
            if lazy and m not in LAZY_INTERNAL_ALLOWED:
                problems.append(f"{where}: '{t}' imported inside a function (import it at the top)")
    return edges, problems


#: nothing of the standard library needs a lazy import: listed empty on purpose
_STDLIB_OK: frozenset = frozenset()


def test_every_room_is_on_a_floor():
    rooms = {_room(m) for m in MODULES} - {"slipocp"}
    missing = sorted(r for r in rooms if not any(r in f for f in FLOORS))
    assert not missing, f"rooms not on any floor: {missing}"


def test_imports_point_down_only():
    edges, _ = _graph()
    up = []
    for m, targets in edges.items():
        if m == "slipocp":  # the package face (load_model) stands above everything
            continue
        for t in targets:
            rm, rt = _room(m), _room(t)
            if rt == "slipocp":
                up.append(f"{m} -> {t} (the package face is the top floor; import the module itself)")
            elif rm != rt and _floor(rt) >= _floor(rm):
                up.append(f"{m} (floor {_floor(rm)}) -> {t} (floor {_floor(rt)})")
    assert not up, "imports that do not point down:\n" + "\n".join(sorted(up))


def test_no_import_cycle():
    edges, _ = _graph()
    state, stack, cycles = {}, [], []

    def visit(v):
        state[v] = 1
        stack.append(v)
        for w in sorted(edges.get(v, ())):
            if state.get(w) == 1:
                cycles.append(stack[stack.index(w):] + [w])
            elif w not in state:
                visit(w)
        stack.pop()
        state[v] = 2

    for v in sorted(edges):
        if v not in state:
            visit(v)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_imports_inside_functions_only_for_optional_dependencies():
    _, problems = _graph()
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("init", sorted(str(p.relative_to(PKG.parent)) for p in PKG.rglob("__init__.py")))
def test_package_faces_export_public_names_only(init):
    tree = ast.parse((PKG.parent / init).read_text())
    private = [a.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) for a in node.names
               if a.name.startswith("_") and a.name not in ("__version__",)]
    assert not private, f"{init} re-exports private names {private}"


def test_top_level_stays_small():
    top = sorted(p.name for p in PKG.glob("*.py"))
    assert len(top) <= 10, f"{len(top)} modules at the top of slipocp/: {top}"
