"""KKT residual of the TVQP with the perturbed Fischer–Burmeister function (eq. 3–5, 7).

For y = [x; φ; ψ] ∈ R^{n+m+p} (primal, equality and inequality multipliers):

    ε(y, t) = [ H x + ρ + Aᵀφ + Cᵀψ ;            (stationarity, eq. 3 row 1)
                A x − b ;                          (eq. 3 row 2)
                ψ_FB^τ(d − C x, ψ) ]               (complementarity, eq. 3 row 3, eq. 4)

with ψ_FB^τ(u, v) = u + v − √(u⊙u + v⊙v + τ). Eq. (5) writes this as f = P(t) y + q(t), but its q
holds d − n with n = √(m⊙m + ψ⊙ψ + τ), m = d − Cx, which depends on y: the Fischer–Burmeister rows
are not linear in y, and M = ∂ε/∂y below is not eq. (5)'s P (its last block row is
[(Π₁ − I)C, 0, I − Π₂], not [−C, 0, I]). Only the first two row blocks are affine in y.

The Jacobian and the partial time derivative are the M(t), N(t), σ(t) of eq. (7):

    M = ∂ε/∂y = [[H, Aᵀ, Cᵀ], [A, 0, 0], [(Π₁ − I)C, 0, I − Π₂]]
    ∂ε/∂t = N y + σ,  N = [[Ḣ, Ȧᵀ, Ċᵀ], [Ȧ, 0, 0], [(Π₁ − I)Ċ, 0, 0]],  σ = [ρ̇; −ḃ; (I − Π₁)ḋ]

where m_ = d − Cx, n_ = √(m_⊙m_ + ψ⊙ψ + τ), Π₁ = diag(m_ ⊘ n_), Π₂ = diag(ψ ⊘ n_).
Since τ > 0, n_ > 0 and no division is singular.

The hot-path kernel :func:`kkt_terms` is compiled with numba and writes into caller-owned
buffers, so evaluating ε, M and ∂ε/∂t allocates nothing.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .tvqp import Snapshot


@njit(cache=True, fastmath=False)
def kkt_terms(H, rho, A, b, C, d, dH, drho, dA, db, dC, dd, y, tau, eps, M, dedt):
    """Fill eps (=ε), M (=∂ε/∂y) and dedt (=∂ε/∂t = N y + σ) for the state y. Returns ‖ε‖₂."""
    n = H.shape[0]
    m = A.shape[0]
    p = C.shape[0]
    x = y[:n]
    phi = y[n:n + m]
    psi = y[n + m:]
    M[:, :] = 0.0
    # --- stationarity row block ---
    for i in range(n):
        s = rho[i]
        ds = drho[i]
        for j in range(n):
            s += H[i, j] * x[j]
            ds += dH[i, j] * x[j]
            M[i, j] = H[i, j]
        for k in range(m):
            s += A[k, i] * phi[k]
            ds += dA[k, i] * phi[k]
            M[i, n + k] = A[k, i]
        for k in range(p):
            s += C[k, i] * psi[k]
            ds += dC[k, i] * psi[k]
            M[i, n + m + k] = C[k, i]
        eps[i] = s
        dedt[i] = ds
    # --- equality row block ---
    for k in range(m):
        s = -b[k]
        ds = -db[k]
        for j in range(n):
            s += A[k, j] * x[j]
            ds += dA[k, j] * x[j]
            M[n + k, j] = A[k, j]
        eps[n + k] = s
        dedt[n + k] = ds
    # --- complementarity row block (perturbed Fischer–Burmeister) ---
    for k in range(p):
        cx = 0.0
        dcx = 0.0
        for j in range(n):
            cx += C[k, j] * x[j]
            dcx += dC[k, j] * x[j]
        u = d[k] - cx
        v = psi[k]
        nn = np.sqrt(u * u + v * v + tau)
        pi1 = u / nn
        pi2 = v / nn
        r = n + m + k
        eps[r] = u + v - nn
        for j in range(n):
            M[r, j] = (pi1 - 1.0) * C[k, j]
        M[r, r] = 1.0 - pi2
        dedt[r] = (pi1 - 1.0) * dcx + (1.0 - pi1) * dd[k]
    s = 0.0
    for i in range(n + m + p):
        s += eps[i] * eps[i]
    return np.sqrt(s)


class KKTBuffers:
    """Preallocated ε, M, ∂ε/∂t for a problem of dimensions (n, m, p)."""

    __slots__ = ("eps", "M", "dedt", "dims")

    def __init__(self, n: int, m: int, p: int):
        size = n + m + p
        self.dims = (n, m, p)
        self.eps = np.zeros(size)
        self.M = np.zeros((size, size))
        self.dedt = np.zeros(size)


def evaluate(snap: Snapshot, y: np.ndarray, tau: float = 1e-8, buffers: KKTBuffers | None = None):
    """ε(y, t), M and ∂ε/∂t for the snapshot. Returns (eps, M, dedt, ‖ε‖₂) (views of the buffers)."""
    if buffers is None:
        buffers = KKTBuffers(*snap.dims)
    norm = kkt_terms(snap.H, snap.rho, snap.A, snap.b, snap.C, snap.d, snap.dH, snap.drho, snap.dA,
                     snap.db, snap.dC, snap.dd, y, tau, buffers.eps, buffers.M, buffers.dedt)
    return buffers.eps, buffers.M, buffers.dedt, norm


def residual(snap: Snapshot, y: np.ndarray, tau: float = 1e-8) -> np.ndarray:
    """ε(y, t) alone (a fresh array): convenient for tests and post-processing."""
    return evaluate(snap, np.ascontiguousarray(y, dtype=np.float64), tau)[0].copy()
