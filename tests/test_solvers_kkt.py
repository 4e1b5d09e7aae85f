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


def moving_constraints() -> TVQP:
    """Every matrix of eq. (2) moves, C(t) and d(t) included (eq. 25's C and d are constant)."""
    C0 = np.array([[1.0, 0.2], [-0.3, 1.0], [-1.0, 0.0], [0.4, -1.0]])
    C1 = np.array([[0.0, 0.5], [0.7, 0.0], [0.2, -0.6], [0.0, 0.3]])
    d0, d1 = np.array([1.0, 0.8, 1.2, 0.9]), np.array([0.3, -0.2, 0.25, 0.4])
    return TVQP(
        H=lambda t: np.array([[2.0 + np.sin(t), 0.3 * np.cos(t)], [0.3 * np.cos(t), 1.5]]),
        rho=lambda t: np.array([np.cos(2 * t), np.sin(t)]),
        A=lambda t: np.array([[1.0, np.sin(t)]]), b=lambda t: np.array([0.5 * np.cos(t)]),
        C=lambda t: C0 + np.sin(3 * t) * C1, d=lambda t: d0 + np.cos(2 * t) * d1,
        dH=lambda t: np.array([[np.cos(t), -0.3 * np.sin(t)], [-0.3 * np.sin(t), 0.0]]),
        drho=lambda t: np.array([-2 * np.sin(2 * t), np.cos(t)]),
        dA=lambda t: np.array([[0.0, np.cos(t)]]), db=lambda t: np.array([-0.5 * np.sin(t)]),
        dC=lambda t: 3 * np.cos(3 * t) * C1, dd=lambda t: -2 * np.sin(2 * t) * d1)


@pytest.mark.parametrize("seed", range(6))
def test_dedt_with_time_varying_C_and_d_matches_central_differences(seed):
    """∂ε/∂t = N y + σ with the (Π₁ − I)Ċ x and (I − Π₁)ḋ terms of eq. (7), by central differences in t."""
    problem = moving_constraints()
    rng = np.random.default_rng(seed)
    t = rng.uniform(0, 6)
    snap = problem.snapshot(t)
    y = rng.normal(size=7) * 0.7
    y[3:5] = rng.uniform(-0.05, 0.05, size=2)  # two multipliers ψ₁, ψ₂ near 0
    _, _, dedt, _ = evaluate(snap, y, TAU)
    fd = fd_time(problem, y, t, 1e-6)
    np.testing.assert_allclose(dedt, fd, rtol=0, atol=2e-7)
    # the Ċ and ḋ terms matter here: dropping either breaks the agreement by > 500× the tolerance
    for name in ("dC", "dd"):
        z = problem.snapshot(t)
        getattr(z, name)[...] = 0.0
        assert np.abs(evaluate(z, y, TAU)[2] - fd).max() > 1e-4, name
    # and the TVQP's own central differences (no analytic dC, dd given) agree too
    numeric = TVQP(**{k: problem._fn[k] for k in ("H", "rho", "A", "b", "C", "d")})
    np.testing.assert_allclose(evaluate(numeric.snapshot(t), y, TAU)[2], fd, rtol=0, atol=2e-7)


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
    # The exact solver (quadprog with no constraints at all) and the models work without either block.
    y_star = solve_snapshot(snap)
    assert np.abs(residual(snap, y_star, TAU)).max() < 1e-6
    for model, (at_tc, after) in NO_BLOCK_BOUNDS.items():
        r = simulate(problem, model=model, dt=1e-3, t_end=1.2).residual
        assert r[1000] < at_tc and r[1001:].max() < after, model


# model: bounds on ‖ε(t_c)‖ and max ‖ε‖ over (t_c, 1.2 s]; measured maxima over the three problems above
NO_BLOCK_BOUNDS = {
    "znn": (0.3, 0.3),  # 0.151, 0.151 (exponential, not predefined-time)
    "sptc-nt-znn": (1.2e-8, 3e-3),  # 3.8e-9, 1.1e-3
    "ptc-foznn": (8e-6, 3e-3),  # 2.5e-6, 1.1e-3
    "sptc-an-foznn": (8e-6, 5e-3),  # 2.4e-6, 1.7e-3 (ζ = 0: grows after t_c)
    "gnn": (0.8, 0.8),  # 0.415, 0.415
    "qp": (1e-6, 1e-4),  # 4.2e-8, 2.3e-5 (the FB perturbation τ at an active row)
}
