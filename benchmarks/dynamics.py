"""Time per call of forward dynamics (ABA) and its Jacobian: CasADi VM (single and mapped), optional
JIT, beside pinocchio.aba (C++) in the same run.

    python benchmarks/dynamics.py [--jit] [--n 2000]

Compare ratios within one run: the machine is shared and noisy.
"""
from __future__ import annotations

import argparse

import casadi as ca
import numpy as np
import pinocchio as pin
from common import per_call

from slipocp.model.dynamics import SymbolicDynamics
from slipocp.model.planar import assemble
from slipocp.model.skeleton import anthropometric_skeleton


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=2000, help="states per mapped call")
    ap.add_argument("--jit", action="store_true", help="also JIT-compile with the system C compiler")
    args = ap.parse_args()

    model = assemble(anthropometric_skeleton(69.0, 1.70)).model
    data = model.createData()
    sd = SymbolicDynamics(model)
    rng = np.random.default_rng(0)
    n = args.n
    Q, V, T = (rng.standard_normal((model.nq, n)) for _ in range(3))
    q, v, tau = Q[:, 0], V[:, 0], T[:, 0]

    x = ca.SX.sym("x", 2 * model.nq)
    u = ca.SX.sym("u", model.nv)
    acc = sd.aba_expr(x[: model.nq], x[model.nq:], u)
    fd = ca.Function("fd", [x, u], [acc])
    jac = ca.Function("fd_jac", [x, u], [ca.jacobian(acc, ca.vertcat(x, u))])
    X = np.vstack([Q, V])
    rows = []
    rows.append(("pinocchio.aba (C++, one call)", per_call(lambda: pin.aba(model, data, q, v, tau), 20000)))
    rows.append(("casadi VM fd, one call", per_call(lambda: fd(X[:, 0], tau), 5000)))
    fd_map = fd.map(n)
    jac_map = jac.map(n)
    rows.append((f"casadi VM fd, mapped x{n} (per state)", per_call(lambda: fd_map(X, T), 5) / n))
    rows.append(("casadi VM fd Jacobian, one call", per_call(lambda: jac(X[:, 0], tau), 2000)))
    rows.append((f"casadi VM fd Jacobian, mapped x{n} (per state)", per_call(lambda: jac_map(X, T), 3) / n))
    if args.jit:
        opts = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O2"], "verbose": False}}
        fd_j = ca.Function("fd_jit", [x, u], [acc], opts).map(n)
        jac_j = ca.Function("fd_jac_jit", [x, u], [ca.jacobian(acc, ca.vertcat(x, u))], opts).map(n)
        rows.append((f"casadi JIT fd, mapped x{n} (per state)", per_call(lambda: fd_j(X, T), 5) / n))
        rows.append((f"casadi JIT fd Jacobian, mapped x{n} (per state)", per_call(lambda: jac_j(X, T), 3) / n))
    print(f"model: {model.nq} DOF, ABA SX instructions: {fd.n_instructions()}, Jacobian: {jac.n_instructions()}")
    for name, t in rows:
        print(f"{name:48s} {t * 1e6:9.2f} us")
    base = rows[0][1]
    print(f"ratio mapped VM fd / pinocchio.aba: {rows[2][1] / base:.1f}x")


if __name__ == "__main__":
    main()
