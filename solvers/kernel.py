"""One forward-Euler step of a network model as one compiled call, on one caller-owned workspace.

``euler_step(kind, family, kkt, t, H, rho, A, b, C, d, dH, drho, dA, db, dC, dd, ws, noise, row)``

* the twelve snapshot arrays (eq. 2 and their time derivatives);
* ``ws``, one float64 vector holding everything else (:func:`layout`): a header (dt, state limit,
  noise coefficients, dims), the resolved model parameters, the state y_k and y_{k−1}, ε, ∂ε/∂t,
  scratch, and the factorisation scratch of both KKT paths. One array instead of a dozen keeps
  the per-call dispatch cost of numba low (about 0.1 µs per array argument);
* ``noise[row]``, the white-noise row of this step (see below).

``kkt`` selects the linear algebra: KKT_DENSE (the reference: M formed, ``np.linalg.solve``) or
KKT_STRUCTURED (M never formed, the reduced system of ``solvers.kkt_reduced``). Both give
the same ε and ∂ε/∂t bit for bit, the same Mᵀε bit for bit, and the same ẏ of the zeroing models
up to the rounding of the two solves. The structured path allocates nothing.

Noise: every noise kind of ``solvers.noise`` except a user callable is δ_i(t) = c + a·cos t +
b·n̄_i(t), n̄ a row of the noise's block of uniform numbers in [−1, 1]. The kernel evaluates it from
the header's (c, a, b) and ``noise[row]``, with the same floating-point operations as
``Noise.sample`` (so the same values); a callable noise is sampled in Python and passed as
``noise`` with (c, a, b) = (0, 0, 1).
"""

from __future__ import annotations

import math

from numba import njit

from . import models as _m
from .kkt import fb_residual, fb_terms, kkt_terms
from .kkt_reduced import SOLVE_OK, mt_eps, reduced_solve

KKT_DENSE, KKT_STRUCTURED = 0, 1
KKT_MODES = {"dense": KKT_DENSE, "structured": KKT_STRUCTURED}
SHAPE = 4  # status: a snapshot array does not have the stepper's dimensions

# Header slots of the workspace.
(W_DT, W_LIMIT, W_NOISE_C, W_NOISE_COS, W_NOISE_WHITE, W_N, W_M, W_P, W_HEADER) = range(9)


@njit(cache=True)
def layout(n, m, p):
    """Offsets into the workspace: (prm, y, y_prev, eps, dedt, g, ydot, delta, w1, w2, K, total)."""
    size = n + m + p
    o_prm = W_HEADER
    o_y = o_prm + _m.P_SIZE
    o_yp = o_y + size
    o_eps = o_yp + size
    o_dedt = o_eps + size
    o_g = o_dedt + size
    o_ydot = o_g + size
    o_delta = o_ydot + size
    o_w1 = o_delta + size
    o_w2 = o_w1 + p
    o_K = o_w2 + p
    total = o_K + size * (size + 1)  # structured: the augmented reduced system; dense: M itself
    return o_prm, o_y, o_yp, o_eps, o_dedt, o_g, o_ydot, o_delta, o_w1, o_w2, o_K, total


@njit(cache=True)
def structured_rhs(kind, family, t, dt, y, y_prev, H, A, C, eps, w1, w2, dedt, delta, prm, g, out, K):
    """ẏ of model ``kind`` into ``out`` without forming M (``solvers.kkt_reduced``); cf. ``model_rhs``.

    Returns OK, SINGULAR (an exactly zero pivot: M is singular) or NONFINITE.
    """
    size = y.shape[0]
    if family == 0:
        mt_eps(H, A, C, w1, w2, eps, g)
        return _m.gradient_rhs(kind, t, dt, y, y_prev, eps, dedt, delta, prm, g, out)
    _m.zeroing_activation(kind, t, dt, eps, prm, g)
    for i in range(size):  # g ← −∂ε/∂t − γ(t)Φ(ε) + δ, the right-hand side of eq. (8) / (12)
        g[i] = -dedt[i] - g[i] + delta[i]
    if reduced_solve(H, A, C, w1, w2, g, K, out) != SOLVE_OK:
        return _m.SINGULAR
    for i in range(size):
        if not math.isfinite(out[i]):
            return _m.NONFINITE
    return _m.OK


@njit(cache=True)
def _shapes_ok(n, m, p, H, rho, A, b, C, d, dH, drho, dA, db, dC, dd):
    return (H.shape[0] == n and H.shape[1] == n and dH.shape[0] == n and dH.shape[1] == n
            and rho.shape[0] == n and drho.shape[0] == n
            and A.shape[0] == m and A.shape[1] == n and dA.shape[0] == m and dA.shape[1] == n
            and b.shape[0] == m and db.shape[0] == m
            and C.shape[0] == p and C.shape[1] == n and dC.shape[0] == p and dC.shape[1] == n
            and d.shape[0] == p and dd.shape[0] == p)


@njit(cache=True)
def euler_step(kind, family, kkt, t, H, rho, A, b, C, d, dH, drho, dA, db, dC, dd, ws, noise, row):
    """y ← y + dt·ẏ(y, t) for model ``kind`` on the snapshot. Returns (status, ‖ε(y_k, t_k)‖₂).

    Status SHAPE: a snapshot array does not match the workspace's (n, m, p) (nothing is touched).
    Status LIMIT: some |y_i| exceeds the header's state limit after the step.
    """
    n = int(ws[W_N])
    m = int(ws[W_M])
    p = int(ws[W_P])
    if not _shapes_ok(n, m, p, H, rho, A, b, C, d, dH, drho, dA, db, dC, dd):
        return SHAPE, math.nan
    size = n + m + p
    o_prm, o_y, o_yp, o_eps, o_dedt, o_g, o_ydot, o_delta, o_w1, o_w2, o_K, _ = layout(n, m, p)
    dt = ws[W_DT]
    prm = ws[o_prm:o_y]
    y = ws[o_y:o_yp]
    y_prev = ws[o_yp:o_eps]
    eps = ws[o_eps:o_dedt]
    dedt = ws[o_dedt:o_g]
    g = ws[o_g:o_ydot]
    ydot = ws[o_ydot:o_delta]
    delta = ws[o_delta:o_w1]
    w1 = ws[o_w1:o_w2]
    w2 = ws[o_w2:o_K]
    c0 = ws[W_NOISE_C]
    ccos = ws[W_NOISE_COS] * math.cos(t)
    cw = ws[W_NOISE_WHITE]
    for i in range(size):
        delta[i] = c0 + ccos + cw * noise[row, i]
    if kkt == KKT_DENSE:
        M = ws[o_K:o_K + size * size].reshape((size, size))
        res = kkt_terms(H, rho, A, b, C, d, dH, drho, dA, db, dC, dd, y, prm[_m.P_TAU], eps, M, dedt, w1, w2)
        status = _m.model_rhs(kind, family, t, dt, y, y_prev, eps, M, dedt, delta, prm, g, ydot)
    else:
        K = ws[o_K:o_K + size * (size + 1)].reshape((size, size + 1))
        res = fb_terms(H, rho, A, b, C, d, dH, drho, dA, db, dC, dd, y, prm[_m.P_TAU], eps, dedt, w1, w2)
        status = structured_rhs(kind, family, t, dt, y, y_prev, H, A, C, eps, w1, w2, dedt, delta, prm, g,
                                ydot, K)
    if status != _m.OK:
        return status, res
    limit = ws[W_LIMIT]
    big = 0.0
    for i in range(size):
        y_prev[i] = y[i]
        v = y[i] + dt * ydot[i]
        if not math.isfinite(v):
            return _m.NONFINITE, res
        y[i] = v
        big = max(big, abs(v))
    if big > limit:
        return _m.LIMIT, res
    return _m.OK, res


@njit(cache=True)
def qp_finish(H, rho, A, b, C, d, x, lam, ws):
    """The ``qp`` model's step after the QP solve: y_k = y_{k−1} = [x*; φ*; ψ*]. Returns ‖ε(y*, t)‖₂."""
    n = int(ws[W_N])
    m = int(ws[W_M])
    p = int(ws[W_P])
    if not (H.shape[0] == n and H.shape[1] == n and rho.shape[0] == n and A.shape[0] == m and A.shape[1] == n
            and b.shape[0] == m and C.shape[0] == p and C.shape[1] == n and d.shape[0] == p
            and x.shape[0] == n and lam.shape[0] == m + p):
        return math.nan
    size = n + m + p
    o_prm, o_y, o_yp, o_eps, o_dedt, o_g, o_ydot, o_delta, o_w1, o_w2, o_K, _ = layout(n, m, p)
    y = ws[o_y:o_yp]
    y_prev = ws[o_yp:o_eps]
    for i in range(n):
        y[i] = x[i]
    for i in range(m + p):
        y[n + i] = lam[i]
    for i in range(size):
        y_prev[i] = y[i]
    return fb_residual(H, rho, A, b, C, d, y, ws[o_prm + _m.P_TAU], ws[o_eps:o_dedt], ws[o_w1:o_w2], ws[o_w2:o_K])
