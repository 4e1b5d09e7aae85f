"""The per-step QP of the ``qp`` model: daqp (the default) against quadprog (the cross-check).

Same y* = [x*; φ*; ψ*] to 1e-9, multipliers in eq. (3)'s signs (H x + ρ + Aᵀφ + Cᵀψ = 0, ψ ≥ 0),
on eq. (25), on robot-like snapshots with joints at their limits and on random QPs; infeasible or
non-convex snapshots raise QPError with both.
"""

from __future__ import annotations

import numpy as np
import pytest

from solvers import QP_SOLVERS, QPError, QPSolver, Snapshot, Stepper, paper_eq25, residual, solve_snapshot

TOL = 1e-9


def snapshot(H, rho, A, b, C, d) -> Snapshot:
    z = np.zeros_like
    return Snapshot(H, rho, A, b, C, d, z(H), z(rho), z(A), z(b), z(C), z(d)).check()


def robot_like(rng, bound) -> Snapshot:
    n, m = 7, 3
    A = rng.normal(size=(m, n))
    b = A @ rng.uniform(-0.8 * bound, 0.8 * bound, size=n)  # feasible
    return snapshot(np.eye(n), rng.normal(size=n), A, b, np.vstack([np.eye(n), -np.eye(n)]), np.full(2 * n, bound))


def random_qp(rng, n, m, p) -> Snapshot:
    B = rng.normal(size=(n, n))
    A = rng.normal(size=(m, n))
    C = rng.normal(size=(p, n))
    x0 = rng.normal(size=n)
    return snapshot(B @ B.T / n + 0.1 * np.eye(n), rng.normal(size=n) * 3, A, A @ x0, C,
                    C @ x0 + rng.uniform(0.0, 1.0, size=p))


def assert_agree(snap):
    yd, yq = solve_snapshot(snap, "daqp"), solve_snapshot(snap, "quadprog")
    scale = max(1.0, float(np.abs(yq).max()))
    assert np.abs(yd - yq).max() <= TOL * scale, np.abs(yd - yq).max()
    n, m, _ = snap.dims
    psi = yd[n + m:]
    assert np.all(psi >= -1e-12)  # eq. (3): ψ ≥ 0
    stat = snap.H @ yd[:n] + snap.rho + snap.A.T @ yd[n:n + m] + snap.C.T @ psi
    assert np.abs(stat).max() < 1e-9 * scale  # eq. (3) row 1 with daqp's φ, ψ
    return yd


def test_eq25_over_time():
    problem = paper_eq25()
    active = 0
    for t in np.linspace(0.0, 10.0, 101):
        y = assert_agree(problem.snapshot(t))
        active += int(np.any(y[3:] > 1e-9))
    assert active > 10  # the bounds x ≤ 1.3, x ≥ −1.3 are active in part of [0, 10] s


def test_robot_like_with_joints_at_limits():
    rng = np.random.default_rng(0)
    n_active = 0
    for i in range(200):
        snap = robot_like(rng, bound=0.05 if i % 2 else 0.65)
        y = assert_agree(snap)
        n_active += int(np.sum(y[10:] > 1e-9))
        # the exact optimum zeroes the KKT residual up to the FB perturbation: |ψ_FB^τ| ≤ √τ (u = ψ = 0)
        assert np.abs(residual(snap, y, 1e-8)).max() <= np.sqrt(1e-8) * (1 + 1e-9)
    assert n_active > 200  # many rows active: the multiplier mapping is exercised


def test_random_qps_all_shapes():
    rng = np.random.default_rng(1)
    for _ in range(300):
        n = int(rng.integers(1, 9))
        assert_agree(random_qp(rng, n, int(rng.integers(0, n)), int(rng.integers(0, 12))))


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_infeasible_and_nonconvex_raise_qperror(solver):
    infeasible = snapshot(np.eye(2), np.zeros(2), np.array([[1.0, 0.0]]), np.array([2.0]), np.array([[1.0, 0.0]]),
                          np.array([1.0]))  # x₁ = 2 and x₁ ≤ 1
    with pytest.raises(QPError, match="no solution"):
        solve_snapshot(infeasible, solver)
    nonconvex = snapshot(np.diag([1.0, -1.0]), np.ones(2), np.zeros((0, 2)), np.zeros(0),
                         np.vstack([np.eye(2), -np.eye(2)]), np.ones(4))
    with pytest.raises(QPError):
        solve_snapshot(nonconvex, solver)


def test_qp_stepper_uses_the_chosen_solver():
    rng = np.random.default_rng(2)
    snap = robot_like(rng, 0.05)
    ys = {}
    for solver in QP_SOLVERS:
        st = Stepper("qp", snap.dims, qp_solver=solver)
        res = st.step(snap)
        ys[solver] = st.y.copy()
        assert res == pytest.approx(np.linalg.norm(residual(snap, st.y, 1e-8)), rel=1e-12)
    assert np.abs(ys["daqp"] - ys["quadprog"]).max() < TOL
    with pytest.raises(ValueError, match="qp_solver must be one of daqp, quadprog"):
        Stepper("qp", snap.dims, qp_solver="osqp")
    with pytest.raises(ValueError, match="mismatched shapes"):
        QPSolver((2, 1, 4), "daqp").solve(snap)
