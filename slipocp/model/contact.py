"""Foot-floor contact of the paper (§2, eqs. 1-2, Fig. 2): the sole's elements attached to the feet,
and the exact and smoothed Neptune et al. (2000) spring elements as named CasADi functions.

Sole geometry and element placement (shoe frame): :mod:`slipocp.model.sole`.

Attachment (:func:`foot_contacts`): the shoe origin sits in the rear-foot (ankle) joint frame at
``calcn_origin + length_scale * heel_in_calcn_m``; elements behind the MTP joint go to the
rear-foot joint, the rest to the toes joint in toe-frame coordinates (the paper split its scan in
rear and front parts the same way).

Force law per element (paper eqs. 1-2; units settled below), with v = floor - y >= 0 the
penetration depth [m], ydot / xdot the element's vertical / horizontal velocity [m/s]::

    F_V = max(0, a0 (a1 v^a2 + a3 v^a4 spow(ydot, a5)))        spow(x, e) = sign(x)|x|^e
    F_H = clip(-a0 a6 xdot, -mu F_V, +mu F_V)                   (quasi-Coulomb)

and F_V = F_H = 0 out of contact.  a3 < 0: while compressing (ydot < 0) damping adds force; on
rebound it subtracts, and the clamp keeps the floor from pulling.

Units.  The paper (and the Neptune source, not at hand) gives no units.  With v in metres and
forces in N per element, quiet standing of the 69 kg subject 1 on 2 x 89 elements sinks the sole
13.6 mm at its lowest point, 25.5 mm on 2 x 15 (17.5 / 33.8 mm on one foot; the 55 kg subject 2
with a1 = 1.45e6 on 72 elements: 13.5 mm - the paper's "a1 scaled to body weight" equalises the
sink); ``tests/test_contact.py`` finds and prints the equilibrium.  v in mm would give
micrometres, and the damping term (a0 a3 v^a4 |ydot|^a5 ~ 27 N per element at 1 cm and 1 m/s
against an elastic 3.9 N) is only commensurate with the elastic one in metres.

Smoothed law (:class:`slipocp.config.Smoothing`; every piece exactly 0 out of contact, so an
unloaded element carries no force at all):

* F_V clamp: pos_w(F) = 0 (F <= 0), w h(F/w) (0 < F < w), F (F >= w), h(t) = 6t^3 - 8t^4 + 3t^5, C2;
* v^a4 (infinite slope at 0): d^a4 ((3 - a4) s^2 + (a4 - 2) s^3), s = v/d on [0, d], exact beyond, C1;
* spow(x, e) -> x (x^2 + w^2)^((e-1)/2), C-infinity (the exact one is C1 with a NaN Hessian at rest);
* clip(x, L) -> x - relu_w(x - L) + relu_w(-x - L), relu_w(z) = (z + sqrt(z^2 + w^2))/2, which is
  odd, increasing, -> +-L for |x| -> inf and exactly 0 when L = mu F_V = 0;
* v^a2 (a2 = 2.2 > 2) is already C2 at v = 0 and is left exact.

μ is a symbolic input per foot, ordered (l, r), so friction sweeps never rebuild a function.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import casadi as ca
import numpy as np

from slipocp.config import ContactParams, Shoe, Smoothing
from slipocp.conventions import (
    FEET,  # the order of the ``mu`` input, the ``grf`` and ``cop_x`` outputs
)
from slipocp.model.sole import sole_elements

#: guard of the CoP denominator [N]: an unloaded foot reports the mean x of its elements
COP_GUARD_N = 1e-6
#: floor under powers so that derivatives stay finite where a mask zeroes them
_TINY = 1e-300


# ============================================================================ attachment
@dataclass(frozen=True)
class FootContact:
    """One foot's planar contact elements.

    ``joint_ids`` (K,) Pinocchio joint carrying each planar element (rear-foot = ankle joint, or
    toes); ``local_points`` (3, K) [m] in that joint's frame; ``multiplicity`` (K,) how many 3-D
    elements share that (x, y); ``body_names`` (K,) ``calcn_<side>`` / ``toes_<side>``;
    ``n_elements`` = sum of multiplicities (the paper's count); ``shoe_points`` (3, N) [m] the 3-D
    elements in the shoe frame (plots); ``shoe_x`` (K,) [m] each planar element's shoe-frame x;
    ``shoe_origin`` (3,) [m] the shoe frame's origin in the rear-foot joint frame."""

    side: str
    joint_ids: np.ndarray
    local_points: np.ndarray
    multiplicity: np.ndarray
    body_names: tuple[str, ...]
    n_elements: int
    shoe_points: np.ndarray
    shoe_x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    shoe_origin: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def n_rear(self) -> int:
        """3-D elements on the rear-foot."""
        return int(sum(m for m, b in zip(self.multiplicity, self.body_names) if b.startswith("calcn")))

    @property
    def n_toes(self) -> int:
        return self.n_elements - self.n_rear


def foot_contacts(pm, shoe: Shoe, params: ContactParams,
                  sides: Sequence[str] = FEET) -> dict[str, FootContact]:
    """Elements of both feet attached to a :class:`slipocp.model.planar.PlanarModel` ``pm``.

    Shoe origin in the rear-foot joint frame: ``calcn_origin[side] + length_scale * heel_in_calcn_m``
    (x, y; z = the calcaneus origin's z plus the element's z, lateral = +z on the right, -z on the
    left), plus the foot's unscaled ``shoe.heel_shift_m`` along x with the sole lengthened by as much
    (``shoe.for_side``: toe tip fixed).  Elements with x < ``mtp_location[side]`` x go to
    ``joint_of['calcn_<side>']``, the rest to ``joint_of['toes_<side>']`` with the MTP location subtracted."""
    out = {}
    for side in sides:
        shoe_s = shoe.for_side(side)          # per-foot heel placement (Shoe.heel_shift_m)
        pts, rows = sole_elements(shoe_s, params)
        hx, hy = shoe_s.heel_in_calcn_m
        c = np.asarray(pm.calcn_origin[side], float)
        origin = c + pm.skeleton.length_scale * np.array([hx, hy, 0.0]) + np.array([shoe.heel_shift_m.get(side, 0.0), 0, 0])
        lateral = 1.0 if side == "r" else -1.0
        mtp = np.asarray(pm.mtp_location[side], float)
        jids, local, mult, names, sx = [], [], [], [], []
        for r in np.unique(rows):
            sel = rows == r
            x, y = pts[0, sel][0], pts[1, sel][0]
            p = origin + np.array([x, y, lateral * float(np.mean(pts[2, sel]))])
            if p[0] < mtp[0]:
                jids.append(pm.joint_of[f"calcn_{side}"])
                names.append(f"calcn_{side}")
                local.append(p)
            else:
                jids.append(pm.joint_of[f"toes_{side}"])
                names.append(f"toes_{side}")
                local.append(p - mtp)
            mult.append(int(sel.sum()))
            sx.append(x)
        out[side] = FootContact(side, np.array(jids, int), np.array(local).T, np.array(mult, int), tuple(names),
                                int(sum(mult)), pts.copy(), np.array(sx), origin)
    return out


# ============================================================================ force laws
def _mask(cond, x):
    """x where cond else exactly 0 (a NaN or inf in the unused branch cannot leak)."""
    return ca.if_else(cond, x, 0)


def _pos_pow(x, e):
    """max(x, 0)^e, exactly 0 for x <= 0, finite derivatives everywhere."""
    return _mask(x > 0, ca.power(ca.fmax(x, _TINY), e))


def _spow(x, e):
    """sign(x)|x|^e."""
    return ca.sign(x) * ca.power(ca.fabs(x), e)


def _spow_smooth(x, e, w):
    """x (x^2 + w^2)^((e-1)/2): C-infinity, odd, -> sign(x)|x|^e for |x| >> w."""
    return x * ca.power(x * x + w * w, (e - 1) / 2)


def _pos_pow_c1(x, e, d):
    """C1 regularisation of max(x, 0)^e (0 < e < 3) over [0, d]: 0 below, the cubic
    d^e ((3-e) s^2 + (e-2) s^3), s = x/d, on [0, d] (value and slope match at both ends), exact above."""
    s = x / d
    cubic = d**e * ((3 - e) * s * s + (e - 2) * s * s * s)
    return ca.if_else(x <= 0, 0, ca.if_else(x < d, cubic, ca.power(ca.fmax(x, _TINY), e)))


def smooth_pos(x, w):
    """C2 max(x, 0): 0 for x <= 0, w (6t^3 - 8t^4 + 3t^5) with t = x/w on (0, w), x for x >= w.
    Never above max(x, 0); its largest gap is 0.2 w (at t = 0.34)."""
    t = x / w
    quintic = w * t * t * t * (6 - 8 * t + 3 * t * t)
    return ca.if_else(x <= 0, 0, ca.if_else(x < w, quintic, x))


def smooth_relu(z, w):
    """(z + sqrt(z^2 + w^2)) / 2."""
    return (z + ca.sqrt(z * z + w * w)) / 2


def smooth_clip(x, limit, w):
    """Smooth clip of x to [-limit, limit] (limit >= 0): exactly 0 when limit = 0."""
    return x - smooth_relu(x - limit, w) + smooth_relu(-x - limit, w)


def element_forces(depth, ydot, xdot, mu, params: ContactParams, smoothing: Optional[Smoothing] = None):
    """Vertical and horizontal force [N] on ONE element (paper eqs. 1-2), exact or smoothed.

    depth: penetration floor - y [m] (any sign; <= 0 is out of contact), ydot / xdot: the element's
    vertical / horizontal velocity [m/s], mu: friction coefficient [-].  CasADi SX/MX/DM scalars or
    matching column vectors (elementwise).  Returns (F_V >= 0, F_H) as force of floor on foot."""
    p = params
    if smoothing is None:
        elastic = _pos_pow(depth, p.a2)
        damping = _pos_pow(depth, p.a4) * _spow(ydot, p.a5)
        fv = _mask(depth > 0, ca.fmax(p.a0 * (p.a1 * elastic + p.a3 * damping), 0))
        viscous = -p.a0 * p.a6 * xdot
        limit = mu * fv
        fh = ca.fmin(ca.fmax(viscous, -limit), limit)
        return fv, fh
    s = smoothing
    elastic = _pos_pow(depth, p.a2)                 # v^2.2 is C2 at 0 already
    damping = _pos_pow_c1(depth, p.a4, s.depth_width_m) * _spow_smooth(ydot, p.a5, s.velocity_width_m_s)
    fv = smooth_pos(p.a0 * (p.a1 * elastic + p.a3 * damping), s.force_width_N)
    fh = smooth_clip(-p.a0 * p.a6 * xdot, mu * fv, s.friction_width_N)
    return fv, fh


def element_law(params: ContactParams, smoothing: Optional[Smoothing] = None) -> ca.Function:
    """``contact_law(depth, ydot, xdot, mu) -> (fv, fh)``: :func:`element_forces` for one element
    (scalars [m, m/s, m/s, -] -> [N, N]); ``.map(n)`` for many."""
    d, yd, xd, mu = (ca.SX.sym(n) for n in ("depth", "ydot", "xdot", "mu"))
    fv, fh = element_forces(d, yd, xd, mu, params, smoothing)
    name = "contact_law_exact" if smoothing is None else "contact_law_smooth"
    return ca.Function(name, [d, yd, xd, mu], [fv, fh], ["depth", "ydot", "xdot", "mu"], ["fv", "fh"])


def spring_energy_per_element(depth, params: ContactParams):
    """Elastic energy [J] stored in one element at penetration ``depth`` [m]:
    integral of a0 a1 v^a2 dv = a0 a1 v^(a2+1) / (a2+1) (for energy balance checks)."""
    return params.a0 * params.a1 * _pos_pow(depth, params.a2 + 1) / (params.a2 + 1)


# ============================================================================ the model
class ContactModel:
    """Both feet's contact forces as named CasADi functions of the model state.

    ``ContactModel(pm, dyn, shoe, params, smoothing=None)``: pm a
    :class:`slipocp.model.planar.PlanarModel`, dyn a :class:`slipocp.model.dynamics.SymbolicDynamics` of
    ``pm.model``; ``smoothing=None`` is the exact law.  Built once; μ is an input.

    Functions (q (nq,) [m, rad], v (nv,) [m/s, rad/s], mu (2,) ordered (l, r)):

    * ``forces(q, v, mu) -> (fext (6, njoints-1), grf (4,), cop_x (2,))`` - fext: local-frame
      spatial forces for ``dyn.rnea`` / ``dyn.aba``; grf [N] = [shear_l, normal_l, shear_r, normal_r],
      force of floor on foot; cop_x [m] = [l, r] lab-frame x of the centre of pressure on the floor
      (moment of the shear about the floor included; an unloaded foot reports its elements' mean x);
    * ``elements(q, v, mu) -> (pos (3,K), vel (3,K), force (3,K), depth (K,))`` - per planar
      element, world frame; force includes the multiplicity (divide by ``multiplicity`` for one element);
    * ``spring_energy(q) -> E`` [J] elastic energy stored in all elements (energy checks).

    :meth:`expressions` gives the same as SX expressions of caller-supplied SX q, v, mu (for
    transcriptions; SX only - the kinematics are SX - use the Functions above with MX).
    ``feet`` may be passed instead of being built from ``pm`` (any subset of sides; a missing foot
    has zero GRF and cop_x 0), e.g. for a model of one foot.  Attributes: ``feet`` (side -> :class:`FootContact`), ``joint_ids``,
    ``local_points``, ``multiplicity``, ``side_of`` (K,) over the concatenated elements (l then r).
    """

    def __init__(self, pm, dyn, shoe: Shoe, params: ContactParams, smoothing: Optional[Smoothing] = None,
                 feet: Optional[dict[str, FootContact]] = None):
        self.pm, self.dyn, self.shoe, self.params, self.smoothing = pm, dyn, shoe, params, smoothing
        self.feet = feet if feet is not None else foot_contacts(pm, shoe, params)
        present = [s for s in FEET if s in self.feet]
        self.joint_ids = np.concatenate([self.feet[s].joint_ids for s in present]).astype(int)
        self.local_points = np.hstack([self.feet[s].local_points for s in present])
        self.multiplicity = np.concatenate([self.feet[s].multiplicity for s in present]).astype(float)
        self.side_of = np.concatenate([[s] * len(self.feet[s].joint_ids) for s in present])
        self.n_planar = len(self.joint_ids)
        self.law = element_law(params, smoothing)

        q = ca.SX.sym("q", dyn.nq)
        v = ca.SX.sym("v", dyn.nv)
        mu = ca.SX.sym("mu", 2)
        ex = self.expressions(q, v, mu)
        kind = "exact" if smoothing is None else "smooth"
        opts = {"cse": True}
        self.forces = ca.Function(f"contact_forces_{kind}", [q, v, mu], [ex["fext"], ex["grf"], ex["cop_x"]],
                                  ["q", "v", "mu"], ["fext", "grf", "cop_x"], opts)
        self.elements = ca.Function(f"contact_elements_{kind}", [q, v, mu],
                                    [ex["pos"], ex["vel"], ex["force"], ex["depth"]],
                                    ["q", "v", "mu"], ["pos", "vel", "force", "depth"], opts)
        self.spring_energy = ca.Function("contact_spring_energy", [q], [ex["spring_energy"]], ["q"], ["E"], opts)

    def expressions(self, q, v, mu) -> dict:
        """SX expressions for SX q (nq,), v (nv,), mu (2,) [l, r]: keys fext (6, njoints-1),
        grf (4,), cop_x (2,), pos / vel / force (3, K), depth (K,), spring_energy (scalar) [SI]."""
        p = self.params
        pos, vel = self.dyn.points_expr(q, v, self.joint_ids, self.local_points)
        depth = p.floor_height_m - pos[1, :].T
        mu_k = ca.vertcat(*[mu[FEET.index(s)] for s in self.side_of]) if self.n_planar else ca.SX(0, 1)
        fv1, fh1 = element_forces(depth, vel[1, :].T, vel[0, :].T, mu_k, p, self.smoothing)
        m = ca.DM(self.multiplicity)
        fv, fh = fv1 * m, fh1 * m
        force = ca.vertcat(fh.T, fv.T, ca.SX.zeros(1, self.n_planar))
        fext = self.dyn.fext_from_point_forces(q, self.joint_ids, self.local_points, force)
        grf, cop = [], []
        for s in FEET:
            sel = np.flatnonzero(self.side_of == s)
            if len(sel) == 0:
                grf += [ca.SX(0), ca.SX(0)]
                cop.append(ca.SX(0))
                continue
            x, y = pos[0, sel].T, pos[1, sel].T
            n_s, h_s = ca.sum1(fv[sel]), ca.sum1(fh[sel])
            moment = ca.sum1(x * fv[sel] - (y - p.floor_height_m) * fh[sel])
            x_ref = ca.sum1(x) / len(sel)
            grf += [h_s, n_s]
            cop.append((moment + COP_GUARD_N * x_ref) / (n_s + COP_GUARD_N))
        energy = ca.sum1(spring_energy_per_element(depth, p) * m) if self.n_planar else ca.SX(0)
        return {"fext": fext, "grf": ca.vertcat(*grf), "cop_x": ca.vertcat(*cop), "pos": pos, "vel": vel,
                "force": force, "depth": depth, "spring_energy": energy}

    def n_elements(self, side: str) -> int:
        """The paper's element count of one foot (sum of multiplicities)."""
        return self.feet[side].n_elements
