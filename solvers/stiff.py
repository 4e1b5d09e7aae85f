"""A stiff-capable reference integrator for §4 (ours): backward Euler with Newton on the compiled ẏ.

Why: after t_c the networks' ODE is stiff (eq. 8's and eq. 13's gains, the divisors floored at dt) and,
worse for an error-controlled method, not Lipschitz at ε = 0: |ε|^p sign(ε) (p = 0.5, SPTC-NT-ZNN)
and ζ sign-type terms (ζ = 5Δ > 0 under noise) drive ε to 0 in finite time and then hold it there
(a sliding mode). scipy's adaptive ``rk45`` takes > 40 min for such a 10 s run of eq. (25), and —
measured here — so do its implicit methods (Radau, BDF, LSODA at rtol 1e-5 … 1e-9, even when
restarted at the gains' breakpoints): their step-size control shrinks the step to resolve the
chattering of ε about 0.

``backward-euler`` (ours) takes the implicit step on a fixed grid of h = dt / ``substeps``:

    y_{k+1} = y_k + h ẏ(y_{k+1}, t_{k+1}),

solved by Newton's method with a Jacobian by forward finite differences of the compiled ẏ (the
``derivative`` of the model's kernel, as rk45 uses; :func:`fd_jacobian`, h_j = √eps · max(|y_j|, 1)),
backtracking when a Newton step does not lower ‖G‖∞. It is L-stable, and on a sign-type term it lands on
the sliding manifold instead of chattering across it, so it finishes where the adaptive methods crawl.
Order 1 in h: a reference of *stability*, not of high accuracy; ``substeps`` > 1 refines it (the
gains' divisor floors keep the grid's dt, as for rk45). Sampled on the dt grid; noise kinds that are
functions of t only (white noise refused, as for rk45). Choices of ours, in one place:
NEWTON_TOL (‖G‖∞ ≤ NEWTON_TOL · (1 + ‖y‖∞)), NEWTON_ITERS, BACKTRACKS, JAC_AT (the Newton iterations
that refresh the Jacobian; the others reuse it); an unconverged step is kept
(the count is reported in ``Run.info["unconverged"]``).
"""

from __future__ import annotations

import math

import numpy as np

STIFF_INTEGRATORS = ("backward-euler",)
NEWTON_TOL, NEWTON_ITERS, BACKTRACKS, JAC_AT = 1e-12, 8, 4, tuple(range(8))
FD_STEP = math.sqrt(np.finfo(float).eps)


def fd_jacobian(f, t: float, y: np.ndarray, f0: np.ndarray | None = None) -> np.ndarray:
    """∂f/∂y at (t, y) by forward differences of ``f`` (one evaluation per column)."""
    y = np.array(y, dtype=np.float64)
    f0 = f(t, y) if f0 is None else f0
    jac = np.empty((f0.size, y.size))
    for j in range(y.size):
        h = FD_STEP * max(abs(y[j]), 1.0)
        yj = y[j]
        y[j] = yj + h
        jac[:, j] = (f(t, y) - f0) / h
        y[j] = yj
    return jac


def simulate_stiff(problem, model: str, dt: float, times: np.ndarray, nz, seed: int, y0, params,
                   rtol: float, atol: float, integrator: str = "backward-euler", substeps: int = 1):
    """``solvers.simulate`` with ``integrator`` "backward-euler" (called from there; a Run). rtol/atol are
    unused (a fixed-step method; accepted so that simulate's signature serves every ODE integrator)."""
    from .kkt import evaluate
    from .stepping import DivergenceError, Run, _ode_stepper

    if integrator not in STIFF_INTEGRATORS:
        raise ValueError(f"unknown stiff integrator {integrator!r}; valid: {', '.join(STIFF_INTEGRATORS)}")

    del rtol, atol
    st = _ode_stepper(integrator, problem, model, dt, nz, seed, y0, params)
    state, y_prev = st._state, st.y_prev

    snap: list = [None, None]  # (t, snapshot): every Newton evaluation of a step is at the same t

    def f(t, Y):
        state[:] = Y
        y_prev[:] = st.y
        if st._sampled:
            st._noise_block[0] = nz.sample(t, 0)
        if snap[0] != t:
            snap[:] = [t, problem.snapshot(t)]
        return st.derivative(snap[1], t).copy()

    Y, stats = backward_euler(f, times, state.copy(), substeps)
    if not np.all(np.isfinite(Y)) or float(np.abs(Y).max()) > st.state_limit:
        bad = int(np.argmax(~np.all(np.isfinite(Y), axis=1) | (np.abs(Y).max(axis=1) > st.state_limit)))
        raise DivergenceError(f"{model}: {integrator} diverged at t = {times[bad]:.6g} s", model, float(times[bad]),
                              bad)
    ys = np.ascontiguousarray(Y[:, :st.size])
    res = np.array([evaluate(problem.snapshot(t), ys[k].copy(), params.tau, st.buf)[3] for k, t in enumerate(times)])
    return Run(model, times, ys, res, problem.dims, st.params, nz.describe(), nz.bound,
               {"integrator": integrator, "substeps": substeps, **stats})


def backward_euler(f, times: np.ndarray, y0: np.ndarray, substeps: int = 1) -> tuple[np.ndarray, dict]:
    """Backward Euler of ẏ = f(t, y) on ``times`` (uniform) with ``substeps`` steps per interval.

    Returns (Y of shape (K, size), {"nfev", "njev", "unconverged", "newton_iters"})."""
    if not (isinstance(substeps, int) and substeps >= 1):
        raise ValueError(f"substeps must be an integer ≥ 1, got {substeps!r}")
    h = float(times[1] - times[0]) / substeps
    ys = np.empty((times.size, y0.size))
    y = np.array(y0, dtype=np.float64)
    ys[0] = y
    stats = {"nfev": 0, "njev": 0, "unconverged": 0, "newton_iters": 0}
    eye = np.eye(y.size)
    for k in range(1, times.size):
        for s in range(substeps):
            t1 = float(times[k - 1]) + (s + 1) * h if s + 1 < substeps else float(times[k])
            y = _implicit_step(f, t1, y, h, eye, stats)
        ys[k] = y
    return ys, stats


def _implicit_step(f, t1: float, y_k: np.ndarray, h: float, eye: np.ndarray, stats: dict) -> np.ndarray:
    """Solve G(Y) = Y − y_k − h f(t1, Y) = 0 by Newton from Y = y_k (with backtracking)."""
    y = y_k.copy()
    fy = f(t1, y)
    stats["nfev"] += 1
    g = y - y_k - h * fy
    gn = float(np.abs(g).max())
    lhs = eye
    for it in range(NEWTON_ITERS):
        if gn <= NEWTON_TOL * (1.0 + float(np.abs(y).max())):
            return y
        if it in JAC_AT:
            lhs = eye - h * fd_jacobian(f, t1, y, fy)
            stats["nfev"] += y.size
            stats["njev"] += 1
        stats["newton_iters"] += 1
        try:
            dy = np.linalg.solve(lhs, -g)
        except np.linalg.LinAlgError:
            break
        lam = 1.0
        for _ in range(BACKTRACKS + 1):
            y_new = y + lam * dy
            f_new = f(t1, y_new)
            stats["nfev"] += 1
            g_new = y_new - y_k - h * f_new
            gn_new = float(np.abs(g_new).max()) if np.all(np.isfinite(g_new)) else math.inf
            if gn_new < gn:
                break
            lam *= 0.5
        if not gn_new < gn:
            break
        y, fy, g, gn = y_new, f_new, g_new, gn_new
    if gn > NEWTON_TOL * (1.0 + float(np.abs(y).max())):
        stats["unconverged"] += 1
    return y
