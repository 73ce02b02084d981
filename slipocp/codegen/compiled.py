"""CasADi functions compiled to C once and cached on disk, keyed by what they compute.

Why: the NLP's per-point derivative functions and the slip trials' ODE run ~5x faster as
compiled C than in CasADi's virtual machine, but compiling the point Hessian takes tens of seconds.
The code depends only on the problem's *structure* (model, contact layout, smoothing, scheme,
goals), so we pay the compile once per structure: the cache key is a SHA-256 of CasADi's own
serialization of the functions (every operation and constant of the expression graph), the CasADi
version, the compiler and its flags.  A hit is a ``dlopen`` (milliseconds).

Where: ``$SLIPOCP_CACHE`` or ``$XDG_CACHE_HOME/slipocp`` (default ``~/.cache/slipocp``) - never the
repository or the working directory (CasADi's own ``jit`` option writes ``jit_tmp*.c`` and
``tmp_casadi_compiler_shell*.o`` into the cwd; we do not use it).

Fallbacks: ``SLIPOCP_NO_COMPILE=1`` (or ``enabled=False``) keeps the CasADi VM; no C compiler on
the PATH, a failing compile or a cache that cannot be written (under /proc, a regular file, a
read-only or full file system) keeps it too, with one warning per process.  Results are the same
either way (checked to 1e-12 in tests/test_compiled.py).

A damaged cache is never loaded: each entry is checked against the manifest written with it
(:mod:`slipocp.codegen.entries`) and built again when it does not match.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Callable, Optional, Sequence

import casadi as ca

from slipocp.codegen import entries
from slipocp.errors import InputError

#: compiler flags: -O1 compiles the ~1e5-operation point Hessian in a fraction of -O2's time and
#: runs within ~10 % of it (benchmarks/compile.py)
FLAGS = ("-O1", "-fPIC", "-shared")
#: bump when the way libraries are generated changes (invalidates every cached library);
#: 2 = one unit per function, compiled in parallel; 3 = every entry verified by its manifest
FORMAT = "3"

_warned: set = set()
_loaded: dict = {}
#: keys whose library a background process is compiling (this process uses the VM meanwhile)
_pending: set = set()
#: wall time of every compile of this process [s] (benchmarks report the first-run cost)
compile_log: list = []
#: background compiles started by this process (key, pid, start time)
background_log: list = []


def mode(kind: str = "") -> str:
    """How functions of ``kind`` are compiled: ``"sync"`` (compiled before use), ``"background"`` (a
    cache miss runs on CasADi's VM while a detached, niced process compiles the library for the next
    run) or ``"off"`` (VM).

    ``SLIPOCP_NO_COMPILE``: unset (default) = simulators (CVODES, ``simulator``) sync and the NLP's
    point derivatives (``nlp``) as ``SLIPOCP_COMPILE_NLP`` says (default ``off``); ``0`` = everything
    sync; ``1`` = nothing; a comma list of kinds = those off, the rest sync.
    ``SLIPOCP_COMPILE_NLP``: ``off`` (default), ``background`` or ``sync``.

    Why the NLP is not compiled by default: its library is keyed by every constant of the problem
    (mass, weights, contact layout), so each new subject or variant needs a gcc compile of minutes
    (178 s in the background at nice 19, 318 s before use, under load; benchmarks/solve.py) for a
    solve ~1.7x faster afterwards - a loss for a first solve or a study over variants, and a
    ``background`` compile is a process that outlives the command (unwelcome on shared/HPC nodes).
    Opt in for repeated solves of one subject: ``SLIPOCP_COMPILE_NLP=background``."""
    value = os.environ.get("SLIPOCP_NO_COMPILE", "").strip().lower()
    if value == "":
        if kind != "nlp":
            return "sync"
        nlp = os.environ.get("SLIPOCP_COMPILE_NLP", "off").strip().lower() or "off"
        if nlp not in ("off", "background", "sync"):
            raise InputError(f"SLIPOCP_COMPILE_NLP={nlp!r}: expected off, background or sync",
                             field="SLIPOCP_COMPILE_NLP")
        return nlp
    if value == "0":
        return "sync"
    if value in ("1", "yes", "true", "all"):
        return "off"
    return "off" if kind in [v.strip() for v in value.split(",")] else "sync"


def enabled(kind: str = "") -> bool:
    """Whether functions of ``kind`` run compiled when their library is cached (:func:`mode` not off)."""
    return mode(kind) != "off"


def cache_dir() -> Path:
    """The user cache directory of compiled libraries (created on demand)."""
    root = os.environ.get("SLIPOCP_CACHE")
    if root:
        return Path(root).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "slipocp"


def compiler() -> Optional[str]:
    """The C compiler to use: ``$CC``, else gcc, else cc, if on the PATH."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def _warn_once(msg: str, key: Optional[str] = None) -> None:
    """One warning per ``key`` (default: the message) and process."""
    key = key or msg
    if key not in _warned:
        _warned.add(key)
        warnings.warn(msg, RuntimeWarning, stacklevel=3)


def _unusable_cache(exc: BaseException) -> None:
    """The one warning of a cache that cannot be written: the VM is used from here on."""
    _warn_once(f"slipocp: the compiled-code cache {cache_dir()} cannot be used ({_reason(exc)}); using CasADi's "
               "virtual machine (same results, slower; set SLIPOCP_CACHE to a writable folder)", key="cache")


def _reason(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror + (f": {exc.filename}" if exc.filename else "")
    return str(exc)[-300:]


def _verified(key: str) -> Optional[dict]:
    return entries.verified(cache_dir(), key, FORMAT)


def _discard(key: str) -> None:
    entries.discard(cache_dir(), key, _manifest(key))


def _manifest(key: str) -> Optional[dict]:
    try:
        doc = json.loads(entries.manifest_path(cache_dir(), key).read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _manifest_path(key: str) -> Path:
    return entries.manifest_path(cache_dir(), key)


def _write_manifest(key: str, files: Sequence[Path], root: Optional[Path] = None, **extra) -> None:
    entries.write_manifest(root or cache_dir(), key, files, FORMAT, **extra)


_remove = entries.remove


def cache_key(functions: Sequence[ca.Function], extra: Sequence[str] = (), cc: str = "") -> str:
    """SHA-256 over the functions' serialized graphs, ``extra`` strings, CasADi's version, compiler, flags."""
    h = hashlib.sha256()
    for part in (FORMAT, ca.__version__, os.path.basename(cc), " ".join(FLAGS), ",".join(extra)):
        h.update(part.encode())
        h.update(b"\0")
    for f in functions:
        h.update(f.name().encode())
        h.update(f.serialize().encode())
        h.update(b"\0")
    return h.hexdigest()[:32]


def _build(functions, with_jacobian, cc: str, target: Path) -> dict:
    """Generate one C file per function (with its requested Jacobian), compile the files to objects
    in parallel (one gcc per core) and link them into ``target``; returns each unit's compile time [s].

    Why units: gcc's time grows faster than linearly with the size of one translation unit, and the
    point Hessian, Jacobian and function compile independently; each generated file keeps its
    helpers ``static``, so only the entry points (``pt_hess``, ``jac_pt_f``, ...) are exported."""
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="build_", dir=target.parent) as tmp:
        units = []
        for k, f in enumerate(functions):
            cg = ca.CodeGenerator(f"u{k}.c", {"with_header": False})
            cg.add(f)
            if f.name() in with_jacobian:
                cg.add(f.jacobian())  # named jac_<name>: what casadi.external looks for
            cg.generate(tmp + os.sep)
            units.append((f.name(), Path(tmp) / f"u{k}.c"))
        # the largest units first, so the long compiles start at once
        units.sort(key=lambda u: -u[1].stat().st_size)
        times = _compile_units(cc, units, tmp)
        out = Path(tmp) / "lib.so"
        proc = subprocess.run([cc, *FLAGS, *[str(u[1].with_suffix(".o")) for u in units], "-o", str(out), "-lm"],
                              capture_output=True, text=True, cwd=tmp)
        if proc.returncode != 0:
            raise RuntimeError(f"{os.path.basename(cc)} failed: {proc.stderr.strip()[-500:]}")
        os.replace(out, target)  # atomic: a concurrent process sees the whole library or none
    return times


def _compile_units(cc: str, units: list, cwd: str) -> dict:
    """``cc -c`` every unit, at most one process per core at a time; {function name: seconds}."""
    flags = [f for f in FLAGS if f != "-shared"]
    todo, running, times = list(units), [], {}
    jobs = max(1, min(os.cpu_count() or 1, len(units)))
    while todo or running:
        while todo and len(running) < jobs:
            name, src = todo.pop(0)
            proc = subprocess.Popen([cc, *flags, "-c", str(src), "-o", str(src.with_suffix(".o"))],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=cwd)
            running.append((name, proc, time.perf_counter()))
        done = next((r for r in running if r[1].poll() is not None), None)
        if done is None:
            time.sleep(0.05)
            continue
        running.remove(done)
        name, proc, t0 = done
        err = proc.communicate()[1]
        times[name] = time.perf_counter() - t0
        if proc.returncode != 0:
            for _, other, _ in running:
                other.kill()
            raise RuntimeError(f"{os.path.basename(cc)} failed on {name}: {err.strip()[-500:]}")
    return times


def threads() -> int:
    """Worker threads of mapped evaluations: ``$SLIPOCP_THREADS`` or every core."""
    env = os.environ.get("SLIPOCP_THREADS", "").strip()
    return max(1, int(env)) if env.isdigit() else (os.cpu_count() or 1)


def cached(key_functions: Sequence[ca.Function], build: Callable[[], Sequence[ca.Function]], tag: str,
           with_jacobian: Sequence[str] = (), use: Optional[bool] = None, kind: str = "nlp") -> list[ca.Function]:
    """The functions ``build()`` returns, compiled and cached under a key of ``key_functions`` (whose
    graphs determine ``build``'s result) and ``tag`` (names the recipe; change it with the recipe).
    On a cache hit ``build`` is not called - the symbolic differentiation is skipped too.
    Disabled (``use=False`` / ``SLIPOCP_NO_COMPILE``) or impossible (one warning): ``build()`` as is.
    In ``background`` :func:`mode` a miss returns ``build()`` and starts :func:`_compile_in_background`;
    a later call of this process picks the library up once it exists.  A cached library is loaded
    only when it matches its manifest (:func:`_verified`); a damaged one is built again."""
    how = mode(kind) if use is None else ("sync" if use else "off")
    cc = compiler() if how != "off" else None
    if cc is None and how != "off":
        _warn_once("slipocp: no C compiler on the PATH (gcc/cc/$CC); using CasADi's virtual machine "
                   "(same results, ~5x slower derivatives)")
    key = cache_key(key_functions, (tag, *with_jacobian), cc or "vm")
    if key in _loaded and not (key in _pending and _manifest_path(key).exists()):
        return list(_loaded[key])
    if cc is None:
        _loaded[key] = list(build())
        return list(_loaded[key])
    target = cache_dir() / f"{key}.so"
    hit = _verified(key)
    _pending.discard(key)
    if hit is not None:
        functions = _external(key, target, hit.get("names"))
        if functions is not None:
            _loaded[key] = functions
            return list(functions)
    functions = list(build())
    _loaded[key] = functions
    if how == "background":
        if _compile_in_background(functions, with_jacobian, cc, target, tag):
            _pending.add(key)
        return list(functions)
    t0 = time.perf_counter()
    try:
        units = _build(functions, with_jacobian, cc, target)
        _write_manifest(key, [target], names=[f.name() for f in functions], tag=tag)
    except OSError as exc:      # the cache cannot be written: not the compiler's fault
        _discard(key)
        _unusable_cache(exc)
        return list(functions)
    except RuntimeError as exc:
        _warn_once(f"slipocp: compiling CasADi functions failed ({exc}); using the virtual machine")
        return list(functions)
    compile_log.append({"tag": tag, "key": key, "functions": [f.name() for f in functions],
                        "wall_time_s": time.perf_counter() - t0, "units_s": units})
    loaded = _external(key, target, [f.name() for f in functions])
    if loaded is None:           # just built and still refused by the loader: keep the VM
        _warn_once(f"slipocp: a freshly compiled library {target.name} does not load; using the virtual machine")
        return list(functions)
    _loaded[key] = loaded
    return list(loaded)


def _external(key: str, target: Path, names) -> Optional[list]:
    """The library's functions (``casadi.external``), or None (entry removed) if it does not load."""
    if not (isinstance(names, list) and names and all(isinstance(n, str) for n in names)):
        _discard(key)
        return None
    try:
        return [ca.external(name, str(target)) for name in names]
    except RuntimeError:
        _discard(key)
        return None


#: one background compile per cache directory at a time (gcc on the point Hessian needs ~1 GB and
#: minutes; a study over many variants must not start dozens); older locks are stale
_LOCK_STALE_S = 3 * 3600


def _take_lock(lock: Path) -> bool:
    """Create ``lock`` exclusively (pid, time); a lock of a dead process or older than the stale age
    is removed and taken."""
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(lock.read_text().split()[0])
                os.kill(pid, 0)
                alive = time.time() - lock.stat().st_mtime < _LOCK_STALE_S
            except (OSError, ValueError, IndexError):
                alive = False
            if alive:
                return False
            lock.unlink(missing_ok=True)
            continue
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()} {time.time():.0f}\n")
        return True
    return False


def _compile_in_background(functions, with_jacobian, cc: str, target: Path, tag: str) -> bool:
    """Save ``functions`` (CasADi serialization) and start a detached ``nice -n 19`` process
    (``python -m slipocp.codegen.compiled``) that generates and compiles them into ``target`` + its names file,
    atomically, then removes its build folder and the lock.  It outlives this process (a solve that
    ends first leaves it running) and takes only idle CPU.  A failed compile leaves ``<key>.failed``
    (its compiler error) so later runs do not retry it; ``SLIPOCP_NO_COMPILE=0`` compiles in the
    foreground and reports the error.  Returns whether a compile was started."""

    root = target.parent
    try:
        root.mkdir(parents=True, exist_ok=True)
        if target.with_suffix(".failed").exists():
            return False
        lock = root / "background.lock"
        if not _take_lock(lock):
            return False
    except OSError as exc:
        _unusable_cache(exc)
        return False
    build_dir = None
    try:
        build_dir = Path(tempfile.mkdtemp(prefix=f"{target.stem}.bg_", dir=root))
        for k, f in enumerate(functions):
            f.save(str(build_dir / f"{k:02d}.casadi"))
        (build_dir / "with_jacobian").write_text("\n".join(with_jacobian))
        log = open(build_dir / "log.txt", "w")
        proc = subprocess.Popen([sys.executable, "-m", "slipocp.codegen.compiled", str(build_dir), str(target), cc,
                                 str(lock)], stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True, cwd=str(build_dir),
                                env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])})
        log.close()
    except (OSError, RuntimeError) as exc:
        if build_dir is not None:
            shutil.rmtree(build_dir, ignore_errors=True)
        lock.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            _unusable_cache(exc)
        return False
    try:
        lock.write_text(f"{proc.pid} {time.time():.0f}\n")  # the compiler process owns the lock now
    except OSError:
        pass
    background_log.append({"tag": tag, "key": target.stem, "pid": proc.pid, "started": time.time()})
    return True


def _background_main(build_dir: str, target: str, cc: str, lock: str) -> int:
    """The detached compile of :func:`_compile_in_background` (run as ``python -m slipocp.codegen.compiled``)."""
    build, target_p, lock_p = Path(build_dir), Path(target), Path(lock)
    try:
        os.nice(19)
    except OSError:
        pass
    try:
        functions = [ca.Function.load(str(f)) for f in sorted(build.glob("*.casadi"))]
        with_jacobian = [n for n in (build / "with_jacobian").read_text().split("\n") if n]
        t0 = time.perf_counter()
        units = _build(functions, with_jacobian, cc, target_p)
        _write_manifest(target_p.stem, [target_p], root=target_p.parent, names=[f.name() for f in functions],
                        tag="background")
        (target_p.parent / "background.log").open("a").write(
            f"{target_p.stem} compiled in {time.perf_counter() - t0:.1f} s (units: "
            f"{', '.join(f'{k} {v:.1f} s' for k, v in units.items())})\n")
        return 0
    except Exception as exc:  # noqa: BLE001 - recorded for the next run, never raised into a solve
        target_p.with_suffix(".failed").write_text(str(exc)[-2000:])
        return 1
    finally:
        shutil.rmtree(build, ignore_errors=True)
        lock_p.unlink(missing_ok=True)


@contextlib.contextmanager
def _cwd(d: Path, remove: bool):
    """Run in directory ``d``: CasADi's JIT writes ``jit_tmp*.c`` and ``tmp_casadi_compiler_shell*``
    files into the cwd (never the user's cwd); ``remove``: delete ``d`` afterwards."""
    d.mkdir(parents=True, exist_ok=True)
    cwd = os.getcwd()
    os.chdir(d)
    try:
        yield
    finally:
        os.chdir(cwd)
        if remove:
            shutil.rmtree(d, ignore_errors=True)


def jit_cached(base: ca.Function, build: Callable[[dict], ca.Function], tag: str,
               use: Optional[bool] = None, kind: str = "simulator") -> ca.Function:
    """``build(options)`` JIT-compiled by CasADi (for functions such as integrators whose internal
    derivative functions CasADi generates itself), cached on disk as a serialized function linked to
    its compiled library: a hit is a deserialization and a dlopen, no compiler needed.
    ``base`` = ``build({})``, the uncompiled function: its graph is the key, and it is the fallback
    (one warning) when the cache cannot be written or the compile fails.  An entry is loaded only
    when its serialized function and library match the manifest written with them."""
    if not (enabled(kind) if use is None else use):
        return base
    cc = compiler()
    if cc is None:
        _warn_once("slipocp: no C compiler on the PATH (gcc/cc/$CC); simulations use CasADi's virtual machine "
                   "(same results, ~5x slower)")
        return base
    key = cache_key([base], (tag, "jit-link"), cc)
    if key in _loaded:
        return _loaded[key]
    target = cache_dir() / f"{key}.casadi"
    fn = None
    if _verified(key) is not None:
        try:
            with tempfile.TemporaryDirectory(prefix="slipocp-load-") as scratch, _cwd(Path(scratch), remove=False):
                fn = ca.Function.load(str(target))
        except (RuntimeError, OSError):   # refused after all: rebuild
            _discard(key)
            fn = None
    if fn is None:
        fn = _jit_build(key, target, build, tag, base)
        if fn is None:
            return base
    _loaded[key] = fn
    return fn


def _announce(message: str) -> None:
    """A progress line on a terminal's stderr only: a first compile can take minutes (the muscle replay
    of 18 muscles: ~3 min) and would otherwise look like a hang; piped or captured output stays clean."""
    try:
        if sys.stderr is not None and sys.stderr.isatty():
            print(message, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass


def _jit_build(key: str, target: Path, build, tag: str, base: ca.Function) -> Optional[ca.Function]:
    """Compile, save and record one JIT entry; None (after one warning) when that is impossible.
    The library stays in ``<key>.<pid>.jit/`` and the saved function links to it (jit_serialize
    'link': a load is a dlopen, nothing is written, so concurrent loads cannot race)."""
    build_dir = cache_dir() / f"{key}.{os.getpid()}.jit"
    tmp = target.with_suffix(f".casadi.{os.getpid()}")
    t0 = time.perf_counter()
    _announce(f"slipocp: compiling {tag} once for this model (cached in {cache_dir()}; a large model takes minutes)")
    try:
        build_dir.mkdir(parents=True, exist_ok=True)
        with _cwd(build_dir, remove=False):
            fn = build({"jit": True, "compiler": "shell", "jit_serialize": "link", "jit_cleanup": False,
                        "jit_options": {"flags": list(FLAGS[:1]), "verbose": False, "cleanup": False,
                                        "compiler": compiler()}})
        for junk in list(build_dir.glob("*.c")) + list(build_dir.glob("*.o")):
            junk.unlink()
        fn.save(str(tmp))
        os.replace(tmp, target)
        _write_manifest(key, [target, *sorted(build_dir.iterdir())], tag=tag)
    except OSError as exc:
        _discard(key)
        shutil.rmtree(build_dir, ignore_errors=True)
        _remove(tmp)
        _unusable_cache(exc)
        return None
    except RuntimeError as exc:
        shutil.rmtree(build_dir, ignore_errors=True)
        _remove(tmp)
        _warn_once(f"slipocp: JIT compilation failed ({str(exc)[-300:]}); using the virtual machine")
        return None
    compile_log.append({"tag": tag, "key": key, "functions": [base.name()], "wall_time_s": time.perf_counter() - t0})
    return fn


if __name__ == "__main__":
    import sys

    sys.exit(_background_main(*sys.argv[1:5]))
