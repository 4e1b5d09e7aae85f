"""The eq. (27) limits (paper §5): joint-position limits entering as smooth velocity bounds.

    C = [I; −I],   d = [d⁺(q); −d⁻(q)],   ḋ = chain rule of eq. (27) along q̇,   Ċ = 0

2n inequality rows, the first of C q̇ ≤ d (robots.kinematic_qp's docstring has d±(q) and the
centre rule; re-exported there). Compiled in :func:`_bounds_into`; the command guard (robots.guard)
reads these rows.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

NAME = "joint_limits"
LIMIT_CENTERS = ("paper", "midpoint")


def rows(n: int) -> int:
    return 2 * n


def smoothing_zones(q_lower, q_upper, kappa1: float, kappa2: float, limit_center: str = "paper"):
    """(ξ₁, ξ₂, ξ₃, ξ₄) of eq. (27) per joint, with the centre rule of ``limit_center``."""
    lo = np.asarray(q_lower, dtype=np.float64)
    hi = np.asarray(q_upper, dtype=np.float64)
    if lo.shape != hi.shape or not np.all(hi > lo):
        raise ValueError("joint limits must satisfy q_lower < q_upper for every joint")
    if not (0.0 < kappa1 < 1.0):
        raise ValueError(f"kappa1 must be in (0, 1), got {kappa1}")
    if not (0.0 < kappa2 < 1.0):
        raise ValueError(f"kappa2 must be in (0, 1), got {kappa2}")
    if limit_center not in LIMIT_CENTERS:
        raise ValueError(f"unknown limit_center {limit_center!r}; valid: {', '.join(LIMIT_CENTERS)}")
    free = ~(np.isfinite(lo) & np.isfinite(hi))  # a joint without position limits (continuous)
    lo_f, hi_f = np.where(free, -1.0, lo), np.where(free, 1.0, hi)
    mid = 0.5 * (lo_f + hi_f)
    if limit_center == "paper":
        c = np.where((lo_f < 0.0) & (hi_f > 0.0), 0.0, mid)
    else:
        c = mid
    xi1 = c + kappa1 * (lo_f - c)
    xi2 = c + kappa2 * (hi_f - c)
    xi3, xi4 = lo_f - xi1, hi_f - xi2
    if free.any():  # no smoothing zone: (q − ξ)/ξ_w = −∞ for every finite q, so ϱ = 0 and d± = q̇±
        xi1, xi2 = np.where(free, -np.inf, xi1), np.where(free, np.inf, xi2)
        xi3, xi4 = np.where(free, -1.0, xi3), np.where(free, 1.0, xi4)
    return xi1, xi2, xi3, xi4


@njit(cache=True)
def _rho_and_slope(x, xi, xi_w):
    """ϱ(x) = sin²(½π sin²(½π(x − ξ)/ξ_w)) of eq. (27) and dϱ/dx, for (x − ξ)/ξ_w ∈ [0, 1]."""
    s = (x - xi) / xi_w
    if s <= 0.0:
        return 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0
    u = 0.5 * math.pi * s
    v = 0.5 * math.pi * math.sin(u) ** 2
    val = math.sin(v) ** 2
    # dϱ/dx = sin 2v · dv/dx,  dv/dx = ½π sin 2u · du/dx,  du/dx = ½π/ξ_w
    slope = math.sin(2.0 * v) * 0.5 * math.pi * math.sin(2.0 * u) * 0.5 * math.pi / xi_w
    return val, slope


@njit(cache=True)
def _bounds_into(q, qd, vmin, vmax, xi1, xi2, xi3, xi4, d, dd):
    """Fill d = [d⁺; −d⁻] and ḋ (eq. 27 and its chain rule along q̇ = qd)."""
    n = q.shape[0]
    for i in range(n):
        r2, g2 = _rho_and_slope(q[i], xi2[i], xi4[i])
        d[i] = vmax[i] * (1.0 - r2)
        dd[i] = -vmax[i] * g2 * qd[i]
        r1, g1 = _rho_and_slope(q[i], xi1[i], xi3[i])
        d[n + i] = -vmin[i] * (1.0 - r1)
        dd[n + i] = vmin[i] * g1 * qd[i]
