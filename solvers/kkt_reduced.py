"""The structured KKT solve: M ẏ = r without forming M, by eliminating complementarity rows.

With w₁ = 1 − Π₁ and w₂ = 1 − Π₂ (the diagonals of eq. 7, computed by ``kkt.fb_terms``), M is

    M = [[ H,          Aᵀ, Cᵀ        ],          ẏ = [ẋ; φ̇; ψ̇],   r = [r₁; r₂; r₃]
         [ A,          0,  0         ],
         [ −diag(w₁)C, 0,  diag(w₂)  ]]

Since τ > 0, n_ = √(u² + v² + τ) > |u|, |v|, so 0 < w₁, w₂ < 2: the bottom-right block is diagonal
and invertible, and row k of the last block, −w₁ₖ (C ẋ)ₖ + w₂ₖ ψ̇ₖ = r₃ₖ, gives

    ψ̇ₖ = (r₃ₖ + w₁ₖ (C ẋ)ₖ) / w₂ₖ                                               (back-substitution)

Put into the first block row (H ẋ + Aᵀφ̇ + Cᵀψ̇ = r₁), this is the Schur complement of diag(w₂):

    K [ẋ; φ̇] = [r₁ − Cᵀ(r₃ ⊘ w₂); r₂],   K = [[G, Aᵀ], [A, 0]],   G = H + Cᵀ diag(w₁ ⊘ w₂) C,

of size (n + m) (10 × 10 for a 7-dof arm with a 3-D position task, against 24 × 24 for M), and
det M = det K · Π w₂ₖ: K is singular exactly when M is.

Which rows are eliminated (stability). Eliminating row k uses w₂ₖ as a pivot. On an inactive row
(u ≫ ψ) w₂ ≈ 1 and w₁ ≈ τ/(2u²): a perfect pivot. On an active row near the optimum (ψ ≫ u ≈ 0)
w₁ ≈ 1 but w₂ ≈ τ/(2ψ²) ~ 1e-8: M is still well conditioned (the row pins (C ẋ)ₖ), but the
elimination divides by a pivot 1e8 times smaller than its row, G gains a 1e8 term, and ψ̇ₖ comes
out of a cancellation; measured: 1e-9 relative error against 3e-16 for the dense LU. So only the
rows with w₂ₖ ≥ w₁ₖ are eliminated (set I; there w₂ ≥ 1 − 1/√2 because w₁ + w₂ ≥ 2 − √2, and
w₁/w₂ ≤ 1, so G = H + Σ_I (w₁/w₂) cₖcₖᵀ grows by at most |cₖ|² per row). The other rows (set J,
the active-like ones, typically a few joints at their limits) stay in the system as they are in M:

    K = [[G_I, Aᵀ, C_Jᵀ], [A, 0, 0], [−diag(w₁)_J C_J, 0, diag(w₂)_J]],   rhs = [r₁ − C_Iᵀ(r₃ ⊘ w₂)_I; r₂; r₃_J]

of size n + m + |J|. This also covers 1 − ψ/n_ rounding to exactly 0 (ψ ≳ 1e4 at τ = 1e-8).

Which factorisation. With H symmetric, G_I is symmetric and, H being positive semidefinite,
positive definite whenever H is. K is a saddle-point matrix: for m + |J| > 0 it is indefinite (and,
with J rows as in M, not symmetric), so a Cholesky of K does not exist. Hence:

* m = 0, J = ∅ and H symmetric: K = G_I, definite in every case of interest → Cholesky. Should it
  break down (a pivot ≤ 0: H indefinite), the LU below is used instead.
* otherwise: LU with partial pivoting of K. A symmetric-indefinite LDLᵀ would need Bunch–Kaufman
  pivoting to be stable and saves ~0.1 µs at this size; the range-space variant (Cholesky of G,
  then of A G⁻¹ Aᵀ) fails whenever G is singular although K is not (e.g. H = 0).
* A pivot that is exactly zero reports SINGULAR, as LAPACK's gesv does for the dense reference.

The same structure gives the gradient models' Mᵀε without M (:func:`mt_eps`), summed in the order
of the dense product so that the gradient family is bitwise identical on both paths.

All kernels work in caller-owned scratch (``K`` of shape (size, size + 1), size = n + m + p, the
augmented system) and allocate nothing.
"""

from __future__ import annotations

import numpy as np
from numba import njit

SOLVE_OK, SOLVE_SINGULAR = 0, 1


@njit(cache=True)
def mt_eps(H, A, C, w1, w2, eps, g):
    """g = Mᵀε, with M of eq. (7) given by its blocks (same summation order as the dense product)."""
    n = H.shape[0]
    m = A.shape[0]
    p = C.shape[0]
    for j in range(n):  # zero coefficients skipped: exact, as in kkt.fb_residual
        s = 0.0
        for i in range(n):
            h = H[i, j]
            if h != 0.0:
                s += h * eps[i]
        for k in range(m):
            s += A[k, j] * eps[n + k]
        for k in range(p):
            c = C[k, j]
            if c != 0.0:
                s += (-w1[k] * c) * eps[n + m + k]
        g[j] = s
    for k in range(m):
        s = 0.0
        for i in range(n):
            s += A[k, i] * eps[i]
        g[n + k] = s
    for k in range(p):
        s = 0.0
        for i in range(n):
            c = C[k, i]
            if c != 0.0:
                s += c * eps[i]
        s += w2[k] * eps[n + m + k]
        g[n + m + k] = s


@njit(cache=True)
def lu_solve_aug(F, nr, out):
    """Solve the augmented system F[:nr, :nr] z = F[:nr, nr] by LU with partial pivoting (in place).

    Writes z into out[:nr]. Returns SOLVE_SINGULAR on an exactly zero pivot, else SOLVE_OK.
    """
    for c in range(nr):
        piv = c
        big = abs(F[c, c])
        for r in range(c + 1, nr):
            v = abs(F[r, c])
            if v > big:
                big = v
                piv = r
        if big == 0.0:
            return SOLVE_SINGULAR
        if piv != c:
            for j in range(c, nr + 1):
                tmp = F[c, j]
                F[c, j] = F[piv, j]
                F[piv, j] = tmp
        inv = 1.0 / F[c, c]
        for r in range(c + 1, nr):
            f = F[r, c] * inv
            if f != 0.0:
                for j in range(c + 1, nr + 1):
                    F[r, j] -= f * F[c, j]
    for i in range(nr - 1, -1, -1):
        s = F[i, nr]
        for j in range(i + 1, nr):
            s -= F[i, j] * out[j]
        out[i] = s / F[i, i]
    return SOLVE_OK


# (its back-substitution is alike lu_solve_aug's by shape: one loop each, inlined for numba's speed)
@njit(cache=True)
def cholesky_solve_aug(F, nr, out):
    """Solve F[:nr, :nr] z = F[:nr, nr] for symmetric F by Cholesky (lower triangle, in place).

    Returns False (and leaves F partly overwritten) if a pivot is ≤ 0, i.e. F is not definite.
    """
    for j in range(nr):
        s = F[j, j]
        for k in range(j):
            s -= F[j, k] * F[j, k]
        if not s > 0.0:
            return False
        ljj = np.sqrt(s)
        F[j, j] = ljj
        for i in range(j + 1, nr):
            t = F[i, j]
            for k in range(j):
                t -= F[i, k] * F[j, k]
            F[i, j] = t / ljj
    for i in range(nr):  # L z = b
        s = F[i, nr]
        for k in range(i):
            s -= F[i, k] * out[k]
        out[i] = s / F[i, i]
    for i in range(nr - 1, -1, -1):  # Lᵀ x = z
        s = out[i]
        for k in range(i + 1, nr):
            s -= F[k, i] * out[k]
        out[i] = s / F[i, i]
    return True


@njit(cache=True)
def _eliminated(w1, w2, k):
    """Row k is eliminated (set I) when its pivot w₂ₖ is at least its row scale w₁ₖ."""
    return w2[k] > 0.0 and w2[k] >= w1[k]


@njit(cache=True)
def _assemble(H, A, C, w1, w2, r, K):
    """K[:nr, :nr+1] = [K | rhs] of the module docstring. Returns nr = n + m + |J|."""
    n = H.shape[0]
    m = A.shape[0]
    p = C.shape[0]
    nj = 0
    for k in range(p):
        if not _eliminated(w1, w2, k):
            nj += 1
    nr = n + m + nj
    for i in range(n):
        for j in range(n):
            K[i, j] = H[i, j]
        for k in range(m):
            K[i, n + k] = A[k, i]
        K[i, nr] = r[i]
    for k in range(m):
        for j in range(n):
            K[n + k, j] = A[k, j]
        for j in range(n, nr):
            K[n + k, j] = 0.0
        K[n + k, nr] = r[n + k]
    q = n + m  # next row/column of a kept (J) complementarity row
    for k in range(p):
        rk = r[n + m + k]
        if _eliminated(w1, w2, k):  # zero entries of C skipped (C = [I; −I] for the arms: p·1 terms)
            wk = w1[k] / w2[k]
            sk = rk / w2[k]
            for i in range(n):
                ci = C[k, i]
                if ci == 0.0:
                    continue
                K[i, nr] -= ci * sk
                cw = ci * wk
                for j in range(n):
                    cj = C[k, j]
                    if cj != 0.0:
                        K[i, j] += cw * cj
        else:
            for i in range(n):
                K[i, q] = C[k, i]
                K[q, i] = -w1[k] * C[k, i]
            for j in range(n, nr):  # (the A rows and the other J rows zero column q themselves)
                K[q, j] = 0.0
            K[q, q] = w2[k]
            K[q, nr] = rk
            q += 1
    return nr


@njit(cache=True)
def reduced_solve(H, A, C, w1, w2, r, K, out):
    """Solve M out = r (M of eq. 7 by its blocks) by the partial elimination above; ``r`` is kept.

    Returns SOLVE_OK or SOLVE_SINGULAR. Non-finite entries of ``out`` are left to the caller.
    """
    n = H.shape[0]
    m = A.shape[0]
    p = C.shape[0]
    nr = _assemble(H, A, C, w1, w2, r, K)
    done = False
    if nr == n:  # m = 0 and every row eliminated: K = G_I, definite if H is
        sym = True
        for i in range(n):
            for j in range(i + 1, n):
                if H[i, j] != H[j, i]:
                    sym = False
        if sym:
            done = cholesky_solve_aug(K, nr, out)
            if not done:  # not definite: rebuild and use the LU
                _assemble(H, A, C, w1, w2, r, K)
    if not done:
        if lu_solve_aug(K, nr, out) != SOLVE_OK:
            return SOLVE_SINGULAR
    # out[:nr] = [ẋ; φ̇; ψ̇_J]: scatter ψ̇_J to their rows (backwards, in place), then ψ̇_I
    q = nr
    for k in range(p - 1, -1, -1):
        if not _eliminated(w1, w2, k):
            q -= 1
            out[n + m + k] = out[q]
    for k in range(p):
        if _eliminated(w1, w2, k):  # ψ̇ₖ = (r₃ₖ + w₁ₖ (C ẋ)ₖ) / w₂ₖ
            cx = 0.0
            for j in range(n):
                c = C[k, j]
                if c != 0.0:
                    cx += c * out[j]
            out[n + m + k] = (r[n + m + k] + w1[k] * cx) / w2[k]
    return SOLVE_OK
