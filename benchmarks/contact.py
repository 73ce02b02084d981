"""Time per call of both feet's contact forces (fext + grf) and of their Jacobian w.r.t. (q, v):
CasADi VM, one call and mapped over many states, for 15 and 89 elements per foot, exact and smoothed.

    python benchmarks/contact.py [--n 2000]

Compare ratios within one run: the machine is shared and noisy.
"""
from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np
from common import per_call

from slipocp.config import ContactParams, Shoe, Smoothing
from slipocp.model.contact import ContactModel
from slipocp.model.dynamics import SymbolicDynamics
from slipocp.model.planar import assemble
from slipocp.model.skeleton import anthropometric_skeleton

#: the smoothing widths these checks were written for (the code defaults before they were made equal to
#: problems/paper_tracking.yaml's 0.5 N / 5 N): kept, so the numbers stay the same
OLD_DEFAULT_WIDTHS = {"force_width_N": 0.05, "friction_width_N": 0.5}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=2000, help="states per mapped call")
    args = ap.parse_args()
    n = args.n

    pm = assemble(anthropometric_skeleton(69.0, 1.70))
    dyn = SymbolicDynamics(pm.model)
    shoe = Shoe(length_m=0.29, ball_width_m=0.100, heel_width_m=0.070)
    rng = np.random.default_rng(0)
    # states around standing: feet partly in contact, moderate velocities
    Q = np.zeros((dyn.nq, n))
    Q[pm.idx_q["pelvis_ty"]] = 0.905
    Q += rng.normal(0, 0.05, Q.shape)
    V = rng.normal(0, 0.5, (dyn.nv, n))
    MU = np.vstack([rng.uniform(0.2, 1.0, n), np.ones(n)])

    q, v, mu = ca.SX.sym("q", dyn.nq), ca.SX.sym("v", dyn.nv), ca.SX.sym("mu", 2)
    print(f"model: {dyn.nq} DOF; timings per state (best of 5)")
    print(f"{'case':34s} {'planar':>6s} {'instr':>7s} {'one call':>10s} {'mapped':>10s} "
          f"{'jac instr':>9s} {'jac one':>10s} {'jac mapped':>10s}")
    for count, spacing in ((15, 0.04), (89, 0.02)):
        params = ContactParams(a1=1.44e6, elements_per_foot=count, spacing_m=spacing)
        for label, smoothing in (("exact", None), ("smooth", Smoothing(**OLD_DEFAULT_WIDTHS))):
            t0 = time.perf_counter()
            cm = ContactModel(pm, dyn, shoe, params, smoothing)
            fext, grf, _ = cm.forces(q, v, mu)
            out = ca.vertcat(ca.vec(fext), grf)
            f = ca.Function("contact_fg", [q, v, mu], [out], ["q", "v", "mu"], ["fext_grf"], {"cse": True})
            jac = ca.Function("contact_fg_jac", [q, v, mu], [ca.jacobian(out, ca.vertcat(q, v))],
                              ["q", "v", "mu"], ["d_fext_grf_d_qv"], {"cse": True})
            build = time.perf_counter() - t0
            fm, jm = f.map(n), jac.map(n)
            t_one = per_call(lambda: f(Q[:, 0], V[:, 0], MU[:, 0]), 5000)
            t_map = per_call(lambda: fm(Q, V, MU), 5) / n
            tj_one = per_call(lambda: jac(Q[:, 0], V[:, 0], MU[:, 0]), 2000)
            tj_map = per_call(lambda: jm(Q, V, MU), 3) / n
            name = f"N={count:2d} ({spacing * 100:.0f} cm) {label} [build {build:.2f} s]"
            print(f"{name:34s} {cm.n_planar:6d} {f.n_instructions():7d} {t_one * 1e6:8.2f}us {t_map * 1e6:8.2f}us "
                  f"{jac.n_instructions():9d} {tj_one * 1e6:8.2f}us {tj_map * 1e6:8.2f}us")


if __name__ == "__main__":
    main()
