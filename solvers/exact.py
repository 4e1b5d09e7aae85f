"""Exact solution of one TVQP snapshot by an established QP solver (quadprog, Goldfarb–Idnani).

Used as the ground truth x*(t) of the §4 study and as the ``qp`` baseline of the robot loop.
quadprog solves  min ½xᵀGx − aᵀx  s.t.  Cqᵀx ≥ bq  (first ``meq`` rows equalities), so eq. (2)
maps to G = H, a = −ρ, Cq = [Aᵀ, −Cᵀ], bq = [b, −d]. Its multipliers λ ≥ 0 give eq. (3)'s
φ = −λ_eq and ψ = λ_ineq, so y* = [x*; φ*; ψ*] zeroes the KKT residual up to the FB perturbation τ.
"""

from __future__ import annotations

import numpy as np
import quadprog

from .tvqp import Snapshot


class QPError(ValueError):
    """The snapshot's QP has no solution (inconsistent constraints) or H is not positive definite."""


def solve_snapshot(snap: Snapshot) -> np.ndarray:
    """y* = [x*; φ*; ψ*] of the snapshot's QP."""
    n, m, p = snap.dims
    Cq = np.empty((n, m + p))
    Cq[:, :m] = snap.A.T
    Cq[:, m:] = -snap.C.T
    bq = np.concatenate([snap.b, -snap.d])
    try:
        if m + p == 0:  # quadprog cannot index an empty constraint matrix: pass none
            x, _, _, _, lagr, _ = quadprog.solve_qp(snap.H, -snap.rho)
        else:
            x, _, _, _, lagr, _ = quadprog.solve_qp(snap.H, -snap.rho, Cq, bq, m)
    except ValueError as exc:
        raise QPError(f"QP has no solution: {exc}") from exc
    y = np.empty(n + m + p)
    y[:n] = x
    y[n:n + m] = -lagr[:m]
    y[n + m:] = lagr[m:]
    return y
