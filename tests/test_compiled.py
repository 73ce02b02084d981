"""The compiled path (slipocp/codegen/compiled.py): same numbers as CasADi's VM, a cache keyed by what the
code computes, and clean fallbacks.  Small functions, so each compile takes about a second."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import scipy.sparse as sp

from slipocp.codegen import compiled
from slipocp.codegen.structured import PointwiseNLP, point_derivatives
from slipocp.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
needs_cc = pytest.mark.skipif(compiled.compiler() is None, reason="no C compiler on the PATH")


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    """Every test gets an empty cache directory, an empty in-process memo and compilation on."""
    monkeypatch.setenv("SLIPOCP_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("SLIPOCP_NO_COMPILE", "0")
    monkeypatch.setattr(compiled, "_loaded", {})
    monkeypatch.setattr(compiled, "_warned", set())
    monkeypatch.setattr(compiled, "compile_log", [])
    monkeypatch.setattr(compiled, "background_log", [])
    monkeypatch.setattr(compiled, "_pending", set())
    monkeypatch.chdir(tmp_path)
    return tmp_path / "cache"


def toy_point(c: float = 1.0) -> ca.Function:
    """A point function with the structure PointwiseNLP needs: g affine in w with constant slope, phi free of w."""
    z, w, th = ca.SX.sym("z", 3), ca.SX.sym("w", 2), ca.SX.sym("theta", 2)
    g = ca.vertcat(z[0] * ca.sin(z[1]) + 2 * w[0] - w[1], c * z[2] ** 3 - ca.exp(0.3 * z[0]) * th[0] + w[1])
    phi = th[1] * (z[0] ** 2 + ca.cos(z[1] * z[2]) + ca.log(1 + z[2] ** 2))
    return ca.Function("point", [z, w, th], [g, phi], ["z", "w", "theta"], ["g", "phi"])


def _eval_all(fns, rng, n=20):
    out = []
    for _ in range(n):
        z, w, th = rng.normal(size=3), rng.normal(size=2), rng.normal(size=2)
        lam, sig = rng.normal(size=2), rng.normal()
        for f in fns:
            args = [z, w, th] + ([lam, sig] if f.n_in() == 5 else [])
            out += [np.asarray(ca.densify(v)) for v in (f(*args) if f.n_out() > 1 else [f(*args)])]
    return out


@needs_cc
def test_compiled_point_derivatives_match_vm():
    pt = toy_point()
    vm = point_derivatives(pt)
    cc = compiled.cached([pt], lambda: point_derivatives(pt), "test", with_jacobian=["pt_f"])
    assert all(isinstance(f, ca.Function) and f.is_a("External") for f in cc)
    for f_vm, f_cc in zip(vm, cc):
        assert f_vm.sparsity_out(0) == f_cc.sparsity_out(0)
    a = _eval_all(vm, np.random.default_rng(1))
    b = _eval_all(cc, np.random.default_rng(1))
    assert max(np.max(np.abs(x - y)) for x, y in zip(a, b)) < 1e-12
    # the exported jac_pt_f is what AD through the compiled point function uses
    z = ca.MX.sym("z", 3)
    grad_cc = ca.Function("g", [z], [ca.gradient(cc[0](z, ca.DM([0.1, 0.2]), ca.DM([1.0, 2.0]))[1], z)])
    grad_vm = ca.Function("g", [z], [ca.gradient(pt(z, ca.DM([0.1, 0.2]), ca.DM([1.0, 2.0]))[1], z)])
    zr = np.random.default_rng(2).normal(size=3)
    assert np.allclose(np.asarray(grad_cc(zr)), np.asarray(grad_vm(zr)), rtol=0, atol=1e-12)


def _small_nlp(threads):
    P, nz = 6, 3
    rng = np.random.default_rng(0)
    n_x = nz * P + 4
    zidx = np.arange(nz * P).reshape(P, nz).T
    W = sp.hstack([sp.csr_matrix((2 * P, nz * P)),                  # linear inputs act on the last 4 (like u)
                   sp.random(2 * P, 4, density=0.5, random_state=1)]).tocsr()
    theta = rng.normal(size=(2, P))
    D = sp.random(5, n_x, density=0.3, random_state=2, format="csr")
    Q = sp.diags(np.r_[np.zeros(nz * P), rng.uniform(1, 2, 4)]).tocsr()   # quadratic in "u" only
    return PointwiseNLP(toy_point(), zidx, W, theta, D, Q, rng.normal(size=n_x), n_x, threads)


@needs_cc
def test_assembled_nlp_derivatives_compiled_vs_vm(monkeypatch):
    """The whole sparse assembly (gradient, Jacobian, Hessian) agrees compiled/threaded vs VM/serial."""
    _, d_cc = _small_nlp(2).build()
    monkeypatch.setenv("SLIPOCP_NO_COMPILE", "1")
    _, d_vm = _small_nlp(1).build()
    rng = np.random.default_rng(3)
    for _ in range(10):
        x, lf, lg = rng.normal(size=22), rng.normal(), rng.normal(size=12 + 5)
        for name, args in (("grad_f", (x, [])), ("jac_g", (x, [])), ("hess_lag", (x, [], lf, lg))):
            a = [np.asarray(ca.densify(v)) for v in d_cc[name](*args)] if name != "hess_lag" else \
                [np.asarray(ca.densify(d_cc[name](*args)))]
            b = [np.asarray(ca.densify(v)) for v in d_vm[name](*args)] if name != "hess_lag" else \
                [np.asarray(ca.densify(d_vm[name](*args)))]
            for u, v in zip(a, b):
                assert np.max(np.abs(u - v)) <= 1e-12 * max(1.0, np.max(np.abs(v)))


@needs_cc
def test_cache_hit_and_miss_keys(private_cache, monkeypatch):
    pt = toy_point()
    compiled.cached([pt], lambda: [pt], "functions")
    assert len(compiled.compile_log) == 1 and len(list(private_cache.glob("*.so"))) == 1
    monkeypatch.setattr(compiled, "_loaded", {})          # a new process: the library is on disk
    calls = []
    f = compiled.cached([pt], lambda: calls.append(1) or [pt], "functions")
    assert len(compiled.compile_log) == 1 and not calls   # hit: nothing rebuilt or compiled
    assert float(f[0](ca.DM([0.1, 0.2, 0.3]), ca.DM([0, 0]), ca.DM([1, 1]))[1]) == \
        pytest.approx(float(pt([0.1, 0.2, 0.3], [0, 0], [1, 1])[1]), abs=1e-15)
    k = compiled.cache_key([pt], ("functions",), "gcc")
    assert compiled.cache_key([toy_point(1.0 + 1e-9)], ("functions",), "gcc") != k   # a constant changed
    assert compiled.cache_key([pt], ("other recipe",), "gcc") != k
    assert compiled.cache_key([pt], ("functions",), "clang") != k
    monkeypatch.setattr(ca, "__version__", "0.0.0")
    assert compiled.cache_key([pt], ("functions",), "gcc") != k
    assert not list(private_cache.parent.glob("jit_tmp*")) and not list(private_cache.parent.glob("*.o"))


def test_no_compiler_falls_back_with_one_warning(monkeypatch, private_cache):
    monkeypatch.setattr(compiled, "compiler", lambda: None)
    pt = toy_point()
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        f = compiled.cached([pt], lambda: [pt], "functions")
    assert f[0] is pt
    with warnings.catch_warnings():
        warnings.simplefilter("error")                    # the second time: silent
        compiled.cached([pt], lambda: point_derivatives(pt), "test")
    assert not private_cache.exists()


def test_disabled_by_environment(monkeypatch, private_cache):
    monkeypatch.setenv("SLIPOCP_NO_COMPILE", "1")
    pt = toy_point()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert compiled.cached([pt], lambda: [pt], "functions")[0] is pt
    assert not private_cache.exists()


@needs_cc
def test_failing_compile_falls_back(monkeypatch):
    monkeypatch.setattr(compiled, "FLAGS", ("-O1", "-fPIC", "-shared", "--no-such-flag"))
    pt = toy_point()
    with pytest.warns(RuntimeWarning, match="failed"):
        assert compiled.cached([pt], lambda: [pt], "functions")[0] is pt


def _oscillator(extra: dict) -> ca.Function:
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 2)
    ode = ca.vertcat(x[1], -p[0] * x[0] - p[1] * x[1] ** 3)
    return ca.integrator("osc", "cvodes", {"x": x, "p": p, "ode": ode}, 0.0, np.linspace(0.1, 2.0, 20),
                         {"abstol": 1e-10, "reltol": 1e-8, **extra})


@needs_cc
def test_jit_cached_integrator(private_cache, monkeypatch, tmp_path):
    base = _oscillator({})
    fast = compiled.jit_cached(base, _oscillator, "test-osc")
    assert fast is not base and len(compiled.compile_log) == 1
    ref = np.asarray(base(x0=[1.0, 0.0], p=[4.0, 0.5])["xf"])
    assert np.max(np.abs(np.asarray(fast(x0=[1.0, 0.0], p=[4.0, 0.5])["xf"]) - ref)) < 1e-12
    monkeypatch.setattr(compiled, "_loaded", {})
    again = compiled.jit_cached(base, _oscillator, "test-osc")       # from disk: no compile
    assert len(compiled.compile_log) == 1
    assert np.max(np.abs(np.asarray(again(x0=[1.0, 0.0], p=[4.0, 0.5])["xf"]) - ref)) < 1e-12
    leftovers = [p for p in tmp_path.iterdir() if p.name.startswith(("jit_tmp", "tmp_casadi"))]
    assert not leftovers and not list((private_cache / "scratch").glob("*/*"))
    assert not list(private_cache.glob("*.jit/*.c")) and len(list(private_cache.glob("*.jit/*.so"))) == 1


def test_disable_one_kind(monkeypatch):
    """SLIPOCP_NO_COMPILE=nlp keeps the NLP on the VM but lets simulators compile (the suite's setting)."""
    monkeypatch.setenv("SLIPOCP_NO_COMPILE", "nlp")
    assert not compiled.enabled("nlp") and compiled.enabled("simulator")
    pt = toy_point()
    assert compiled.cached([pt], lambda: [pt], "functions")[0] is pt
    monkeypatch.setenv("SLIPOCP_NO_COMPILE", "1")
    assert not compiled.enabled("nlp") and not compiled.enabled("simulator")
    monkeypatch.setenv("SLIPOCP_NO_COMPILE", "0")
    assert compiled.enabled("nlp") and compiled.enabled("simulator")
    monkeypatch.delenv("SLIPOCP_NO_COMPILE")
    # the default: simulators compiled before use, the NLP on the VM (opt in: SLIPOCP_COMPILE_NLP)
    monkeypatch.delenv("SLIPOCP_COMPILE_NLP", raising=False)
    assert compiled.mode("nlp") == "off" and compiled.mode("simulator") == "sync"
    monkeypatch.setenv("SLIPOCP_COMPILE_NLP", "background")
    assert compiled.mode("nlp") == "background" and compiled.mode("simulator") == "sync"
    monkeypatch.setenv("SLIPOCP_COMPILE_NLP", "fast")
    with pytest.raises(InputError, match="SLIPOCP_COMPILE_NLP"):
        compiled.mode("nlp")


def _wait_for(path, seconds=90.0):
    import time
    t0 = time.time()
    while not path.exists() and time.time() - t0 < seconds:
        time.sleep(0.2)
    return path.exists()


@needs_cc
def test_background_compile_then_hit(monkeypatch, private_cache):
    """SLIPOCP_COMPILE_NLP=background: a miss runs on the VM at once while a detached process compiles
    the library; the same process picks it up when it is there, and a new process hits the cache."""
    monkeypatch.delenv("SLIPOCP_NO_COMPILE")
    monkeypatch.setenv("SLIPOCP_COMPILE_NLP", "background")
    assert compiled.mode("nlp") == "background" and compiled.mode("simulator") == "sync"
    pt = toy_point(3.0)
    first = compiled.cached([pt], lambda: point_derivatives(pt), "bg-test", with_jacobian=["pt_f"])
    assert not any(f.is_a("External") for f in first) and not compiled.compile_log
    assert len(compiled.background_log) == 1
    key = compiled.background_log[0]["key"]
    assert _wait_for(private_cache / f"{key}.json"), (private_cache / "background.log")   # its manifest: last
    assert _wait_until_gone(private_cache / "background.lock")
    again = compiled.cached([pt], lambda: point_derivatives(pt), "bg-test", with_jacobian=["pt_f"])
    assert all(f.is_a("External") for f in again)
    a = _eval_all(first, np.random.default_rng(3))
    b = _eval_all(again, np.random.default_rng(3))
    assert max(np.max(np.abs(x - y)) for x, y in zip(a, b)) < 1e-12
    assert not list(private_cache.glob("*.bg_*")), "the build folder is removed"
    monkeypatch.setattr(compiled, "_loaded", {})       # a new process: a plain cache hit
    assert all(f.is_a("External") for f in compiled.cached([pt], lambda: 1 / 0, "bg-test", with_jacobian=["pt_f"]))


def _wait_until_gone(path, seconds=30.0):
    import time
    t0 = time.time()
    while path.exists() and time.time() - t0 < seconds:
        time.sleep(0.1)
    return not path.exists()


@needs_cc
def test_background_compile_one_at_a_time_and_failures_recorded(monkeypatch, private_cache):
    """A live lock (another process compiling) starts nothing; a failing compile leaves <key>.failed
    with the compiler's error and is not retried in the background."""
    monkeypatch.delenv("SLIPOCP_NO_COMPILE")
    monkeypatch.setenv("SLIPOCP_COMPILE_NLP", "background")
    private_cache.mkdir(parents=True)
    (private_cache / "background.lock").write_text(f"{os.getpid()} 0\n")   # alive: this process
    pt = toy_point(4.0)
    fns = compiled.cached([pt], lambda: point_derivatives(pt), "bg-lock")
    assert not any(f.is_a("External") for f in fns) and not compiled.background_log
    (private_cache / "background.lock").write_text("999999999 0\n")        # a dead process: stale
    monkeypatch.setenv("CC", str(private_cache / "bad_cc.sh"))
    (private_cache / "bad_cc.sh").write_text("#!/bin/sh\necho 'bad compiler' >&2\nexit 1\n")
    (private_cache / "bad_cc.sh").chmod(0o755)
    pt2 = toy_point(5.0)
    compiled.cached([pt2], lambda: point_derivatives(pt2), "bg-fail")
    assert len(compiled.background_log) == 1
    key = compiled.background_log[0]["key"]
    assert _wait_for(private_cache / f"{key}.failed")
    assert "bad compiler" in (private_cache / f"{key}.failed").read_text()
    assert _wait_until_gone(private_cache / "background.lock")
    monkeypatch.setattr(compiled, "_loaded", {})
    compiled.cached([pt2], lambda: point_derivatives(pt2), "bg-fail")
    assert len(compiled.background_log) == 1, "a recorded failure is not retried in the background"


# ----------------------------------------------------------------------------- fault injection (issue 25.3)
DAMAGED_LOAD = """
import json, sys, warnings
sys.path.insert(0, sys.argv[1]); sys.path.insert(0, sys.argv[2])
import numpy as np, casadi as ca
from slipocp.codegen import compiled
from slipocp.codegen.structured import point_derivatives
from test_compiled import toy_point, _oscillator, _eval_all
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    pt = toy_point(2.0)
    fns = compiled.cached([pt], lambda: point_derivatives(pt), "dmg", with_jacobian=["pt_f"])
    sim = compiled.jit_cached(_oscillator({}), _oscillator, "dmg-osc")
    xf = np.asarray(sim(x0=[1.0, 0.0], p=[4.0, 0.5])["xf"]).ravel().tolist()
print(json.dumps({"point": [np.asarray(v).ravel().tolist() for v in _eval_all(fns, np.random.default_rng(5), 3)],
                  "xf": xf, "compiled": [f.is_a("External") for f in fns], "rebuilt": len(compiled.compile_log),
                  "warnings": [str(w.message) for w in caught]}))
"""


def _vm_reference():
    pt = toy_point(2.0)
    vm = point_derivatives(pt)
    xf = np.asarray(_oscillator({})(x0=[1.0, 0.0], p=[4.0, 0.5])["xf"]).ravel()
    return [np.asarray(v).ravel() for v in _eval_all(vm, np.random.default_rng(5), 3)], xf


def _fill_cache():
    pt = toy_point(2.0)
    compiled.cached([pt], lambda: point_derivatives(pt), "dmg", with_jacobian=["pt_f"])
    compiled.jit_cached(_oscillator({}), _oscillator, "dmg-osc")
    assert len(compiled.compile_log) == 2


@needs_cc
@pytest.mark.parametrize("damage", ["truncated", "random bytes", "empty", "manifest garbage", "manifest missing",
                                    "serialized function garbage"])
def test_damaged_cache_is_rebuilt_never_loaded(private_cache, damage):
    """A truncated library was a SIGBUS (exit 135, no message), random bytes a RuntimeError and never
    rebuilt.  Now each entry is checked against its manifest before loading; a damaged one is built
    again, silently, with the numbers of the VM.  The load runs in a child: a SIGBUS kills only it."""
    _fill_cache()
    libs = sorted(private_cache.rglob("*.so"))
    assert len(libs) == 2, libs
    for so in libs:   # a new file (inode): this process still maps the old one
        content = so.read_bytes()
        so.unlink()
        so.write_bytes({"truncated": content[:4096], "random bytes": np.random.default_rng(0).bytes(len(content)),
                        "empty": b""}.get(damage, content))
    for manifest in private_cache.glob("*.json"):
        if damage == "manifest garbage":
            manifest.write_text("{not json")
        elif damage == "manifest missing":
            manifest.unlink()
    if damage == "serialized function garbage":
        for f in private_cache.glob("*.casadi"):
            f.write_bytes(b"garbage")
    proc = subprocess.run([sys.executable, "-c", DAMAGED_LOAD, str(ROOT), str(ROOT / "tests")], capture_output=True,
                          text=True, env={**os.environ, "SLIPOCP_CACHE": str(private_cache)})
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
    got = json.loads(proc.stdout)
    rebuilt = 1 if damage == "serialized function garbage" else 2      # (that damages the simulator's entry only)
    assert got["rebuilt"] == rebuilt and all(got["compiled"]) and got["warnings"] == [], got
    ref_point, ref_xf = _vm_reference()
    assert max(np.max(np.abs(np.asarray(a) - b)) for a, b in zip(got["point"], ref_point)) < 1e-12
    assert np.max(np.abs(np.asarray(got["xf"]) - ref_xf)) < 1e-10
    again = subprocess.run([sys.executable, "-c", DAMAGED_LOAD, str(ROOT), str(ROOT / "tests")], capture_output=True,
                           text=True, env={**os.environ, "SLIPOCP_CACHE": str(private_cache)})
    assert json.loads(again.stdout)["rebuilt"] == 0, "the rebuilt entries are hits"


@needs_cc
@pytest.mark.parametrize("where", ["a regular file", "below a regular file", "/proc"])
def test_unwritable_cache_one_warning_and_vm_numbers(tmp_path, monkeypatch, where):
    """SLIPOCP_CACHE where nothing can be written: was an OSError traceback; now one warning for the
    whole process and the CasADi VM, with the same numbers."""
    path = {"a regular file": tmp_path / "cache", "below a regular file": tmp_path / "cache" / "sub",
            "/proc": Path("/proc/slipocp-cache")}[where]
    (tmp_path / "cache").write_text("not a folder")
    monkeypatch.setenv("SLIPOCP_CACHE", str(path))
    ref_point, ref_xf = _vm_reference()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(2):
            pt = toy_point(2.0)
            fns = compiled.cached([pt], lambda: point_derivatives(pt), "ro", with_jacobian=["pt_f"])
            sim = compiled.jit_cached(_oscillator({}), _oscillator, "ro-osc")
            monkeypatch.setattr(compiled, "_loaded", {})
    msgs = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert len(msgs) == 1 and "cannot be used" in msgs[0] and str(path) in msgs[0], msgs
    assert not any(f.is_a("External") for f in fns)
    got = [np.asarray(v).ravel() for v in _eval_all(fns, np.random.default_rng(5), 3)]
    assert max(np.max(np.abs(a - b)) for a, b in zip(got, ref_point)) == 0.0
    assert np.max(np.abs(np.asarray(sim(x0=[1.0, 0.0], p=[4.0, 0.5])["xf"]).ravel() - ref_xf)) == 0.0


def test_a_planted_manifest_cannot_remove_files_outside_the_cache(tmp_path):
    """A manifest is data on disk: a damaged or planted one naming '../x' or '/x' fails the check,
    and removing the bad entry never reaches outside the cache."""
    from slipocp.codegen import entries

    cache = tmp_path / "cache"
    cache.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("someone's file")
    (cache / "k.so").write_bytes(b"lib")
    (cache / "k.json").write_text(json.dumps({"format": compiled.FORMAT, "files": {
        "../victim.txt": [1, "0" * 64], str(victim): [1, "0" * 64], "k.so": [3, "0" * 64]}}))
    assert entries.verified(cache, "k", compiled.FORMAT) is None
    assert victim.read_text() == "someone's file"
    assert not (cache / "k.json").exists() and not (cache / "k.so").exists()
