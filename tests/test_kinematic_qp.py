"""The eq. (26)–(27) snapshot: J̇ and ḋ against finite differences, limits, structure."""

import numpy as np
import pytest

from robots.kinematic_qp import KinematicQP, smoothing_zones
from robots.loading import load_robot
from robots.paths import make_path


@pytest.fixture(scope="module", params=["panda", "rizon4"])
def robot(request):
    import os

    os.environ["TVQP_OFFLINE"] = "1"
    return load_robot(request.param, offline=True)


def make_kqp(robot, kp=0.0, iota=1.0):
    path = make_path("heart", robot.fk(robot.q_home), 10.0, 0.025)
    return KinematicQP(robot.model, robot.ee_frame_id, path, robot.q_home, robot.q_lower, robot.q_upper,
                       0.65, iota, 0.8, 0.8, kp)


def test_snapshot_structure(robot):
    kqp = make_kqp(robot)
    q = robot.q_home + 0.05
    x = np.linspace(-0.3, 0.3, 7)
    s = kqp.update(q, x, 1.0)
    s.check()
    assert s.dims == (7, 3, 14)
    np.testing.assert_array_equal(s.H, np.eye(7))
    np.testing.assert_array_equal(s.C, np.vstack([np.eye(7), -np.eye(7)]))
    np.testing.assert_allclose(s.rho, q - robot.q_home)  # ι = 1
    np.testing.assert_allclose(s.drho, x)
    np.testing.assert_allclose(s.A, kqp.jacobian(q), atol=1e-14)
    np.testing.assert_allclose(kqp.p, robot.fk(q), atol=1e-14)
    w, wd, _ = kqp.path.at(1.0)
    np.testing.assert_allclose(s.b, wd)
    assert np.isclose(kqp.sigma_min, np.linalg.svd(s.A, compute_uv=False).min(), rtol=1e-8)
    assert s is kqp.update(q, x, 2.0)  # one preallocated snapshot, filled in place


def test_jdot_matches_finite_differences(robot):
    kqp = make_kqp(robot)
    rng = np.random.default_rng(1)
    for _ in range(3):
        q = robot.q_home + rng.uniform(-0.3, 0.3, 7)
        x = rng.uniform(-0.6, 0.6, 7)
        dA = kqp.update(q, x, 0.0).dA.copy()
        h = 1e-6
        fd = (kqp.jacobian(q + h * x) - kqp.jacobian(q - h * x)) / (2 * h)
        np.testing.assert_allclose(dA, fd, atol=1e-8)


def test_ddot_matches_finite_differences(robot):
    kqp = make_kqp(robot)
    lo, hi = kqp.q_lower, kqp.q_upper
    # q inside the smoothing zones of every joint (near the upper, then the lower limit)
    for frac in (0.93, 0.07):
        q = lo + frac * (hi - lo)
        x = np.linspace(-0.5, 0.5, 7)
        s = kqp.update(q, x, 0.0)
        d, dd = s.d.copy(), s.dd.copy()
        assert np.any(dd != 0)
        h = 1e-7
        dp = kqp.update(q + h * x, x, 0.0).d.copy()
        dm = kqp.update(q - h * x, x, 0.0).d.copy()
        np.testing.assert_allclose(dd, (dp - dm) / (2 * h), atol=1e-6)
        assert np.all(d >= 0) and np.all(d <= 0.65)


def test_db_with_feedback_matches_finite_differences(robot):
    """b = ẇ + k_p(w − f(q)) and ḃ = ẅ + k_p(ẇ − J q̇) along q̇ = x."""
    kqp = make_kqp(robot, kp=5.0)
    q = robot.q_home + 0.1
    x = np.linspace(-0.4, 0.4, 7)
    t, h = 2.0, 1e-6
    db = kqp.update(q, x, t).db.copy()
    bp = kqp.update(q + h * x, x, t + h).b.copy()
    bm = kqp.update(q - h * x, x, t - h).b.copy()
    np.testing.assert_allclose(db, (bp - bm) / (2 * h), atol=1e-6)


def test_eq27_values_at_limits():
    lo, hi = np.array([-2.0, -3.0]), np.array([2.0, -0.1])  # joint 2 does not straddle 0
    xi1, xi2, xi3, xi4 = smoothing_zones(lo, hi, 0.8, 0.8, "paper")
    np.testing.assert_allclose(xi1[0], 0.8 * -2.0)  # literal eq. (27): ξ₁ = κ₁ q⁻
    np.testing.assert_allclose(xi2[0], 0.8 * 2.0)
    mid = -1.55
    np.testing.assert_allclose(xi2[1], mid + 0.8 * (-0.1 - mid))  # generalised: from the midpoint
    assert lo[1] < xi1[1] < xi2[1] < hi[1]
    with pytest.raises(ValueError, match="kappa1"):
        smoothing_zones(lo, hi, 1.5, 0.8)
    with pytest.raises(ValueError, match="limit_center"):
        smoothing_zones(lo, hi, 0.8, 0.8, "zero")


def test_bounds_fall_to_zero_at_the_limits(robot):
    kqp = make_kqp(robot)
    dmin, dmax, _, _ = kqp.velocity_bounds(kqp.q_upper)
    np.testing.assert_allclose(dmax, 0.0, atol=1e-15)
    np.testing.assert_allclose(dmin, -0.65)
    dmin, dmax, _, _ = kqp.velocity_bounds(kqp.q_lower)
    np.testing.assert_allclose(dmin, 0.0, atol=1e-15)
    dmin, dmax, _, _ = kqp.velocity_bounds(0.5 * (kqp.q_lower + kqp.q_upper))
    np.testing.assert_allclose(dmax, 0.65)
