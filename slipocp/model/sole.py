"""The shoe sole of the paper's contact model (§2, Fig. 2): its outline and contour, and where
the contact elements sit on it (pure numpy; the forces are :mod:`slipocp.model.contact`'s).

Geometry (shoe frame: x forward from the most posterior heel point, y up from the lowest sole
point, z lateral; all metres; :class:`slipocp.config.Shoe`)::

    half width w(x):  rounded heel (semicircle of radius heel_width/2)
                      -> smoothstep to ball_width/2 at x_b = toe_spring_start * L
                      -> elliptic toe, w(L) = 0
    contour y(x):     heel rounding, quarter circle of radius R behind x = R (y(0) = R)
                      -> heel-to-ball drop, smoothstep 0 -> heel_drop from x = R to x_b
                      -> toe spring, + toe_spring ((x - x_b) / (L - x_b))^2 up to the toe tip

Placement (:func:`sole_elements`): rows across the sole at ``spacing_m`` along x, centred on the
sole with a margin of spacing/4 at heel and toe; each row gets elements evenly spread across the
outline's width (cell-centred).  With ``elements_per_foot`` the per-row counts are the
largest-remainder (Hamilton) apportionment of the count in proportion to row width, at least one
per row, so the total is exact and the result deterministic.  Elements are 3-D (x, y(x), z); the
planar model only sees (x, y), so a row becomes one planar element with a *multiplicity* (its
element count); its force is the per-element force times the multiplicity.
"""
from __future__ import annotations

import math

import numpy as np

from slipocp.config import ContactParams, Shoe


def _smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def ball_x(shoe: Shoe) -> float:
    """x of the ball of the foot in the shoe frame [m] (widest point, end of drop, start of toe spring)."""
    return shoe.toe_spring_start * shoe.length_m


def sole_half_width(shoe: Shoe, x) -> np.ndarray:
    """Half width of the outline [m] at shoe-frame x [m] (array-like); 0 outside [0, L]."""
    x = np.asarray(x, float)
    L, xb = shoe.length_m, ball_x(shoe)
    rh, b = shoe.heel_width_m / 2, shoe.ball_width_m / 2
    heel = np.sqrt(np.clip(rh**2 - (rh - x) ** 2, 0.0, None))
    mid = rh + (b - rh) * _smoothstep((x - rh) / max(xb - rh, 1e-12))
    toe = b * np.sqrt(np.clip(1.0 - ((x - xb) / (L - xb)) ** 2, 0.0, None))
    w = np.where(x < rh, heel, np.where(x < xb, mid, toe))
    return np.where((x < 0) | (x > L), 0.0, w)


def sole_height(shoe: Shoe, x) -> np.ndarray:
    """Contour y(x) of the sole [m] at shoe-frame x [m]: heel rounding, heel-to-ball drop, toe spring.
    y = 0 at the lowest point (x = heel_radius_m)."""
    x = np.asarray(x, float)
    L, xb, R = shoe.length_m, ball_x(shoe), shoe.heel_radius_m
    heel = R - np.sqrt(np.clip(R**2 - (R - x) ** 2, 0.0, None))
    drop = shoe.heel_drop_m * _smoothstep((x - R) / max(xb - R, 1e-12))
    spring = shoe.toe_spring_m * (np.clip(x - xb, 0.0, None) / (L - xb)) ** 2
    return np.where(x < R, heel, drop + spring)


def element_rows(shoe: Shoe, params: ContactParams) -> tuple[np.ndarray, np.ndarray]:
    """Row positions x (n_rows,) [m] in the shoe frame and element counts per row (n_rows,) int.

    Rows sit ``spacing_m`` apart, centred on the sole with a margin of spacing/4 at both ends.
    Counts: width / spacing rounded (>= 1) when ``elements_per_foot`` is None; otherwise the
    largest-remainder apportionment of ``elements_per_foot`` proportional to row width with at
    least one element per row (fewer elements than rows -> that many rows, spread evenly)."""
    L, s = shoe.length_m, params.spacing_m
    margin = s / 4
    usable = L - 2 * margin
    n_rows = int(math.floor(usable / s + 1e-9)) + 1
    xs = L / 2 + (np.arange(n_rows) - (n_rows - 1) / 2) * s
    n = params.elements_per_foot
    if n is not None and n < n_rows:
        n_rows = n
        xs = np.array([L / 2]) if n == 1 else np.linspace(margin, L - margin, n)
    widths = 2 * sole_half_width(shoe, xs)
    if n is None:
        return xs, np.maximum(1, np.floor(widths / s + 0.5)).astype(int)
    return xs, _largest_remainder(n, widths)


def _largest_remainder(total: int, weights: np.ndarray) -> np.ndarray:
    """Integer counts >= 1 summing exactly to ``total`` (>= len(weights)), proportional to
    ``weights`` by the largest-remainder rule; ties go to the lower index (deterministic)."""
    k = len(weights)
    if total < k:
        raise ValueError(f"cannot give {k} rows at least one element each with {total} elements")
    quota = total * weights / weights.sum()
    counts = np.maximum(1, np.floor(quota)).astype(int)
    rest = quota - counts
    order = np.lexsort((np.arange(k), -rest))          # largest remainder first, then lower index
    deficit = total - int(counts.sum())
    while deficit > 0:
        for i in order[:deficit]:
            counts[i] += 1
        deficit = total - int(counts.sum())
        rest = quota - counts
        order = np.lexsort((np.arange(k), -rest))
    if deficit < 0:   # only possible when the minimum of one per row overshoots
        order = np.lexsort((np.arange(k), rest))       # smallest remainder first
        for i in order:
            if deficit == 0:
                break
            if counts[i] > 1:
                counts[i] -= 1
                deficit += 1
    assert counts.sum() == total
    return counts


def sole_elements(shoe: Shoe, params: ContactParams) -> tuple[np.ndarray, np.ndarray]:
    """All 3-D contact elements (3, N) [m] in the shoe frame, and each one's row index (N,).

    In each row, elements are cell-centred across the outline width: z_j = (j - (n-1)/2) width/n."""
    xs, counts = element_rows(shoe, params)
    pts, rows = [], []
    for i, (x, n) in enumerate(zip(xs, counts)):
        width = 2 * float(sole_half_width(shoe, x))
        z = (np.arange(n) - (n - 1) / 2) * (width / n)
        pts.append(np.vstack([np.full(n, x), np.full(n, float(sole_height(shoe, x))), z]))
        rows.append(np.full(n, i))
    return np.hstack(pts), np.concatenate(rows)
