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

The kernels are compiled with numba and write into caller-owned buffers, so a step allocates
nothing: :func:`fb_terms` (ε, ∂ε/∂t and the diagonals of Π₁, Π₂; what the structured solve of
``solvers.kkt_reduced`` needs; :func:`fb_residual` is its ε part) and :func:`kkt_terms` (the same
plus the dense M, the reference).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .tvqp import Snapshot


@njit(cache=True, fastmath=False)
def _row_dot(C, k, x):
    """C[k] · x, skipping zero coefficients (exact for finite x, see :func:`fb_residual`)."""
    s = 0.0
    for j in range(x.shape[0]):
        c = C[k, j]
        if c != 0.0:
            s += c * x[j]
    return s


@njit(cache=True, fastmath=False)
def _linear_rows(H, rho, A, b, C, y, out):
    """out[:n+m] = [H x + ρ + Aᵀφ + Cᵀψ; A x − b] (eq. 3 rows 1–2).

    The same map with (Ḣ, ρ̇, Ȧ, ḃ, Ċ) gives the first n + m rows of ∂ε/∂t = N y + σ (eq. 7).
    """
    n = H.shape[0]
    m = A.shape[0]
    p = C.shape[0]
    x = y[:n]
    phi = y[n:n + m]
    psi = y[n + m:]
    for i in range(n):
        s = rho[i]
        for j in range(n):
            h = H[i, j]
            if h != 0.0:
                s += h * x[j]
        for k in range(m):
            s += A[k, i] * phi[k]
        for k in range(p):
            c = C[k, i]
            if c != 0.0:
                s += c * psi[k]
        out[i] = s
    for k in range(m):
        s = -b[k]
        for j in range(n):
            s += A[k, j] * x[j]
        out[n + k] = s


@njit(cache=True, fastmath=False)
def fb_residual(H, rho, A, b, C, d, y, tau, eps, w1, w2):
    """Fill eps (=ε) and the FB diagonals w1 = 1 − Π₁, w2 = 1 − Π₂ (length p). Returns ‖ε‖₂.

    M is not formed: its complementarity rows are [−diag(w1) C, 0, diag(w2)] (eq. 7), which is all
    :func:`kkt_terms` (dense M) and ``solvers.kkt_reduced`` (structured solve) need.
    Zero coefficients are skipped (H = I, C = [I; −I] for the arms): y is finite, so a skipped term
    is an exact ±0 and every sum equals the full one.
    """
    n = H.shape[0]
    m = A.shape[0]
    p = C.shape[0]
    x = y[:n]
    psi = y[n + m:]
    _linear_rows(H, rho, A, b, C, y, eps)  # stationarity and equality row blocks
    for k in range(p):  # --- complementarity row block (perturbed Fischer–Burmeister) ---
        cx = _row_dot(C, k, x)
        u = d[k] - cx
        v = psi[k]
        nn = np.sqrt(u * u + v * v + tau)
        eps[n + m + k] = u + v - nn
        w1[k] = 1.0 - u / nn
        w2[k] = 1.0 - v / nn
    s = 0.0
    for i in range(n + m + p):
        s += eps[i] * eps[i]
    return np.sqrt(s)


@njit(cache=True, fastmath=False)
def fb_dedt(dH, drho, dA, db, dC, dd, y, w1, dedt):
    """Fill dedt (=∂ε/∂t = N y + σ of eq. 7), given w1 = 1 − Π₁ from :func:`fb_residual`."""
    n = dH.shape[0]
    m = dA.shape[0]
    p = dC.shape[0]
    x = y[:n]
    _linear_rows(dH, drho, dA, db, dC, y, dedt)  # N y + σ: the same blocks with Ḣ, ρ̇, Ȧ, ḃ, Ċ
    for k in range(p):  # (Π₁ − I) Ċ x + (I − Π₁) ḋ; −(1 − π) == π − 1 exactly in IEEE arithmetic
        dcx = _row_dot(dC, k, x)
        dedt[n + m + k] = -w1[k] * dcx + w1[k] * dd[k]


@njit(cache=True, fastmath=False)
def fb_terms(H, rho, A, b, C, d, dH, drho, dA, db, dC, dd, y, tau, eps, dedt, w1, w2):
    """:func:`fb_residual` and :func:`fb_dedt`: ε, ∂ε/∂t, 1 − Π₁, 1 − Π₂. Returns ‖ε‖₂."""
    norm = fb_residual(H, rho, A, b, C, d, y, tau, eps, w1, w2)
    fb_dedt(dH, drho, dA, db, dC, dd, y, w1, dedt)
    return norm


@njit(cache=True, fastmath=False)
def kkt_terms(H, rho, A, b, C, d, dH, drho, dA, db, dC, dd, y, tau, eps, M, dedt, w1, w2):
    """Fill eps (=ε), M (=∂ε/∂y, dense) and dedt (=∂ε/∂t = N y + σ) for the state y. Returns ‖ε‖₂.

    w1, w2 (length p) receive 1 − Π₁ and 1 − Π₂ (see :func:`fb_terms`).
    """
    n = H.shape[0]
    m = A.shape[0]
    p = C.shape[0]
    norm = fb_terms(H, rho, A, b, C, d, dH, drho, dA, db, dC, dd, y, tau, eps, dedt, w1, w2)
    M[:, :] = 0.0
    for i in range(n):
        for j in range(n):
            M[i, j] = H[i, j]
        for k in range(m):
            M[i, n + k] = A[k, i]
        for k in range(p):
            M[i, n + m + k] = C[k, i]
    for k in range(m):
        for j in range(n):
            M[n + k, j] = A[k, j]
    for k in range(p):
        r = n + m + k
        for j in range(n):
            M[r, j] = -w1[k] * C[k, j]  # (Π₁ − I) C; −(1 − π) == π − 1 exactly in IEEE arithmetic
        M[r, r] = w2[k]
    return norm


class KKTBuffers:
    """Preallocated ε, M, ∂ε/∂t for a problem of dimensions (n, m, p)."""

    __slots__ = ("eps", "M", "dedt", "w1", "w2", "dims")

    def __init__(self, n: int, m: int, p: int):
        size = n + m + p
        self.dims = (n, m, p)
        self.eps = np.zeros(size)
        self.M = np.zeros((size, size))
        self.dedt = np.zeros(size)
        self.w1 = np.zeros(p)
        self.w2 = np.zeros(p)


def evaluate(snap: Snapshot, y: np.ndarray, tau: float = 1e-8, buffers: KKTBuffers | None = None):
    """ε(y, t), M and ∂ε/∂t for the snapshot. Returns (eps, M, dedt, ‖ε‖₂) (views of the buffers)."""
    if buffers is None:
        buffers = KKTBuffers(*snap.dims)
    norm = kkt_terms(snap.H, snap.rho, snap.A, snap.b, snap.C, snap.d, snap.dH, snap.drho, snap.dA,
                     snap.db, snap.dC, snap.dd, y, tau, buffers.eps, buffers.M, buffers.dedt, buffers.w1, buffers.w2)
    return buffers.eps, buffers.M, buffers.dedt, norm


def residual(snap: Snapshot, y: np.ndarray, tau: float = 1e-8) -> np.ndarray:
    """ε(y, t) alone (a fresh array): convenient for tests and post-processing."""
    return evaluate(snap, np.ascontiguousarray(y, dtype=np.float64), tau)[0].copy()
