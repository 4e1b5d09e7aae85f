"""KKT residual ε (eq. 3–5), M = ∂ε/∂y and ∂ε/∂t = N y + σ (eq. 7) against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from solvers import TVQP, evaluate, paper_eq25, residual, simulate, solve_snapshot

TAU = 1e-8


def fd_jacobian(snap, y, h):
    """Central finite differences of ε(·, t) in y."""
    J = np.empty((y.size, y.size))
    for j in range(y.size):
        e = np.zeros(y.size)
        e[j] = h
        J[:, j] = (residual(snap, y + e, TAU) - residual(snap, y - e, TAU)) / (2 * h)
    return J


def fd_time(problem, y, t, h=1e-6):
    """Central finite difference of ε(y, ·) in t."""
    return (residual(problem.snapshot(t + h), y, TAU) - residual(problem.snapshot(t - h), y, TAU)) / (2 * h)


@pytest.mark.parametrize("seed", range(5))
def test_M_and_dedt_match_finite_differences_at_random_points(seed):
    rng = np.random.default_rng(seed)
    problem = paper_eq25()
    t = rng.uniform(0, 10)
    y = rng.normal(size=7)
    snap = problem.snapshot(t)
    eps, M, dedt, norm = evaluate(snap, y, TAU)
    assert norm == pytest.approx(np.linalg.norm(eps), rel=1e-14)
    np.testing.assert_allclose(M, fd_jacobian(snap, y, 1e-6), atol=1e-8)
    np.testing.assert_allclose(dedt, fd_time(problem, y, t), atol=1e-7)


@pytest.mark.parametrize("u,psi", [(0.0, 0.0), (1e-5, 0.0), (0.0, 1e-5), (-1e-4, 2e-4), (1e-3, 1e-3)])
def test_M_and_dedt_near_active_constraint(u, psi):
    """Row 0 of C x ≤ d (x₁ ≤ 1.3) at (or near) the kink of the Fischer–Burmeister function."""
    problem = paper_eq25()
    t = 2.3
    y = np.array([1.3 - u, -0.2, 0.4, psi, 0.0, 0.0, 0.0])
    snap = problem.snapshot(t)
    eps, M, dedt, _ = evaluate(snap, y, TAU)
    # FB curvature is ~1/√τ = 1e4 here, so a smaller FD step and a looser tolerance.
    np.testing.assert_allclose(M, fd_jacobian(snap, y, 1e-8), atol=2e-5)
    np.testing.assert_allclose(dedt, fd_time(problem, y, t, 1e-7), atol=1e-6)
    # Π₁, Π₂ ∈ (−1, 1): the complementarity diagonal 1 − Π₂ stays in (0, 2).
    assert 0.0 < M[3, 3] < 2.0


def test_tvqp_finite_difference_derivatives_match_analytic():
    analytic = paper_eq25()
    fns = {k: analytic._fn[k] for k in ("H", "rho", "A", "b", "C", "d")}
    numeric = TVQP(**fns)  # no d* callables → central differences
    for t in np.random.default_rng(1).uniform(0, 10, size=5):
        a, b = analytic.snapshot(t), numeric.snapshot(t)
        for name in ("dH", "drho", "dA", "db", "dC", "dd"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), atol=1e-7, err_msg=name)


def test_residual_vanishes_at_the_exact_optimum():
    problem = paper_eq25()
    for t in (0.0, 2.26, 5.0, 7.7):
        snap = problem.snapshot(t)
        y = solve_snapshot(snap)
        # FB perturbation: at an active constraint ε_i ≈ −τ/(2ψ_i); elsewhere ~machine precision.
        assert np.abs(residual(snap, y, TAU)).max() < 1e-6


def _unconstrained(with_eq: bool, with_ineq: bool) -> TVQP:
    kw = {}
    if with_eq:
        kw.update(A=lambda t: np.array([[1.0, np.sin(t)]]), b=lambda t: np.array([0.5 * np.cos(t)]))
    if with_ineq:
        kw.update(C=lambda t: np.vstack([np.eye(2), -np.eye(2)]), d=lambda t: np.full(4, 0.4))
    return TVQP(H=lambda t: np.array([[2.0, 0.3], [0.3, 1.0 + 0.5 * np.sin(t)]]),
                rho=lambda t: np.array([np.cos(2 * t), np.sin(t)]), **kw)


@pytest.mark.parametrize("with_eq,with_ineq,dims", [(False, False, (2, 0, 0)), (True, False, (2, 1, 0)),
                                                     (False, True, (2, 0, 4))])
def test_problems_without_equality_or_inequality_block(with_eq, with_ineq, dims):
    problem = _unconstrained(with_eq, with_ineq)
    assert problem.dims == dims
    size = sum(dims)
    rng = np.random.default_rng(3)
    y, t = rng.normal(size=size) * 0.3, 0.7
    snap = problem.snapshot(t)
    eps, M, dedt, _ = evaluate(snap, y, TAU)
    assert eps.shape == (size,) and M.shape == (size, size) and dedt.shape == (size,)
    np.testing.assert_allclose(M, fd_jacobian(snap, y, 1e-6), atol=1e-8)
    np.testing.assert_allclose(dedt, fd_time(problem, y, t), atol=1e-6)
    # The exact solver (fixed: quadprog with no constraints at all) and the ZNN-type models work.
    y_star = solve_snapshot(snap)
    assert y_star.shape == (size,) and np.abs(residual(snap, y_star, TAU)).max() < 1e-6
    for model in ("znn", "sptc-nt-znn", "ptc-foznn", "sptc-an-foznn", "gnn", "qp"):
        run = simulate(problem, model=model, dt=1e-3, t_end=1.2)
        assert run.y.shape == (1201, size) and np.all(np.isfinite(run.y))
    run = simulate(problem, model="sptc-nt-znn", dt=1e-3, t_end=1.2)
    assert run.residual[1000] < 1e-4
