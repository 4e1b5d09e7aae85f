"""SO(3) helpers compiled with numba: log3 and its Jacobian (Pinocchio's ``pin.log3``, ``pin.Jlog3``).

    log3(R) = θ a,  θ = atan2(½‖vee(R − Rᵀ)‖, (tr R − 1)/2) ∈ [0, π],  [θ a]× = θ/(2 sin θ) (R − Rᵀ)
    Jlog3(R) = I + ½[ω]× + (1/θ² − (1 + cos θ)/(2θ sin θ)) [ω]×²,   ω = log3(R)

Jlog3 is the Jacobian of log3 under a right (local) perturbation: log3(R exp(δ)) ≈ log3(R) + Jlog3(R) δ
(Pinocchio's convention; tests/test_tasks.py checks both against Pinocchio). Near θ = 0 the Taylor
series are used (θ < 1e-4); near θ = π, log3 reads the axis from the diagonal of R + Rᵀ.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def log3_into(R, out):
    """out ← log3(R) (3,) for a 3×3 rotation R (row-major indexing R[i, j]). Returns θ."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    c = max(-1.0, min(1.0, 0.5 * (tr - 1.0)))
    vx, vy, vz = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    th = math.atan2(0.5 * math.sqrt(vx * vx + vy * vy + vz * vz), c)  # accurate at small θ too (acos is not)
    if th < 1e-4:
        f = 0.5 * (1.0 + th * th / 6.0)  # θ/(2 sin θ)
    elif th > math.pi - 1e-6:  # the axis from R + Rᵀ = 2 a aᵀ (1 − cos θ) + 2 cos θ I
        ax = math.sqrt(max(0.0, (R[0, 0] - c) / (1.0 - c)))
        ay = math.sqrt(max(0.0, (R[1, 1] - c) / (1.0 - c)))
        az = math.sqrt(max(0.0, (R[2, 2] - c) / (1.0 - c)))
        if vx < 0.0:
            ax = -ax
        if vy < 0.0:
            ay = -ay
        if vz < 0.0:
            az = -az
        out[0], out[1], out[2] = th * ax, th * ay, th * az
        return th
    else:
        f = th / (2.0 * math.sin(th))
    out[0], out[1], out[2] = f * vx, f * vy, f * vz
    return th


@njit(cache=True, nogil=True)
def jlog3_into(th, w, J):
    """J ← Jlog3 at ω = w = log3(R) with θ = ‖w‖ (3×3)."""
    if th < 1e-4:
        alpha = 1.0 / 12.0 + th * th / 720.0
    else:
        alpha = 1.0 / (th * th) - (1.0 + math.cos(th)) / (2.0 * th * math.sin(th))
    W = np.empty((3, 3))
    W[0, 0], W[0, 1], W[0, 2] = 0.0, -w[2], w[1]
    W[1, 0], W[1, 1], W[1, 2] = w[2], 0.0, -w[0]
    W[2, 0], W[2, 1], W[2, 2] = -w[1], w[0], 0.0
    for i in range(3):
        for j in range(3):
            w2 = W[i, 0] * W[0, j] + W[i, 1] * W[1, j] + W[i, 2] * W[2, j]
            J[i, j] = (1.0 if i == j else 0.0) + 0.5 * W[i, j] + alpha * w2
