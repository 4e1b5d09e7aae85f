"""The §5 control loop: every model on every robot, limits, failures, no NaN, bounded memory."""

import math

import numpy as np
import pytest

from robots.control import Experiment, ExperimentConfig
from robots.loading import ROBOTS, load_robot


@pytest.fixture(scope="module")
def robots():
    import os

    os.environ["TVQP_OFFLINE"] = "1"
    return {n: load_robot(n, offline=True) for n in ROBOTS}


@pytest.mark.slow
def test_qp_tracks_closely_and_returns(robots):
    """The exact QP baseline: sub-millimetre tracking, joints within limits, back near q0 (ρ term)."""
    cfg = ExperimentConfig(robot="rizon4", path="heart", model="qp")
    s = Experiment(cfg, robots["rizon4"]).run().summary()
    assert s["status"] == "done"
    assert s["max_tracking_error_m"] < 1e-4
    assert s["max_joint_limit_violation_rad"] == 0.0
    assert s["return_to_start_error_rad"] < 1e-2
    assert s["max_abs_qdot_rad_s"] <= 0.65 + 1e-9


@pytest.mark.slow
def test_paper_joint_limits_never_violated(robots):
    """§5.1's joint limits, full-length run with a network that finishes (sptc-nt-znn) and with qp."""
    for model in ("sptc-nt-znn", "qp"):
        cfg = ExperimentConfig(robot="rizon4", path="five-petal", model=model, joint_limits="paper")
        res = Experiment(cfg, robots["rizon4"]).run()
        assert res.status == "done", res.message
        v = res.valid
        assert np.all(res.q[v] <= res.q_upper) and np.all(res.q[v] >= res.q_lower)
        assert res.summary()["max_joint_limit_violation_rad"] == 0.0


def test_paper_limits_reject_panda_home(robots):
    # the Panda's home q4 = −135° lies below §5.1's q4⁻ = −107°
    with pytest.raises(ValueError, match="joint 4"):
        Experiment(ExperimentConfig(robot="panda", joint_limits="paper"), robots["panda"])


def test_tight_limit_is_respected_by_qp(robots):
    """A joint limit just beside q0: eq. (27)'s smoothed bounds keep the joint inside."""
    rob = robots["rizon4"]
    ex = Experiment(ExperimentConfig(robot="rizon4", path="five-petal", model="qp", duration=3.0), rob)
    # move joint 1's limits close to q0 on both sides and rebuild the bounds
    from robots.kinematic_qp import smoothing_zones

    ex.q_lower[0], ex.q_upper[0] = rob.q_home[0] - 0.02, rob.q_home[0] + 0.02
    k = ex.kqp
    k.q_lower[:], k.q_upper[:] = ex.q_lower, ex.q_upper
    k.xi1, k.xi2, k.xi3, k.xi4 = smoothing_zones(k.q_lower, k.q_upper, 0.8, 0.8)
    res = ex.run()
    v = res.valid
    assert res.status in ("done", "infeasible")
    assert np.all(res.q[v, 0] <= ex.q_upper[0] + 1e-12) and np.all(res.q[v, 0] >= ex.q_lower[0] - 1e-12)


def test_sptc_an_foznn_paper_preset_outcome(robots):
    """Documents the measured behaviour of the literal eq. (13) at §5's preset with dt = 1e-3 (t_c = 0.01,
    δ = cos t + n̄): the state blows up right after t_c; the loop reports it and q stays finite."""
    ex = Experiment(ExperimentConfig(robot="panda", duration=0.1, period=10.0, dt=1e-3), robots["panda"])
    res = ex.run()
    assert res.status == "diverged" and "diverged" in res.message
    assert 0.01 <= ex.t <= 0.02
    assert np.all(np.isfinite(ex.q))
    ex.step()  # no-op once finished
    assert ex.status == "diverged"


def test_sptc_an_foznn_default_dt_runs_past_tc(robots):
    """At the default dt = 1e-4 the literal model does not diverge (measured: 1.1e-4 m max error
    over the full 10 s path; here 0.3 s) and tracks within 2e-4 m."""
    ex = Experiment(ExperimentConfig(robot="panda", duration=0.3, period=10.0), robots["panda"])
    res = ex.run()
    assert ex.config.dt == 1e-4
    assert res.status == "done", res.message
    assert res.summary()["max_tracking_error_m"] < 2e-4


def test_step_many_and_reset_do_not_grow(robots):
    ex = Experiment(ExperimentConfig(robot="panda", model="sptc-nt-znn", duration=1.0, period=10.0, dt=1e-3),
                    robots["panda"])
    assert ex._rec is None
    assert ex.step_many(300) == 300 and ex.k == 300 and math.isclose(ex.t, 0.3)
    assert ex.w.shape == (3,) and ex.p.shape == (3,) and ex.tracking_error.shape == (3,)
    assert math.isfinite(ex.residual)
    assert ex.step_many(10_000) == 700 and ex.done and ex.status == "done"
    ex.reset()
    assert ex.k == 0 and ex.status == "running" and np.array_equal(ex.q, ex.q0)


def test_singular_pose_detected(robots):
    """σ_min(J) below singular_threshold stops the run with status 'singular', q finite.

    Neither arm's position Jacobian becomes exactly rank-deficient inside its limits (link offsets),
    so the mechanism is tested at the stretched Panda pose (σ_min ≈ 0.107) with a threshold above it."""
    rob = robots["panda"]
    cfg = ExperimentConfig(robot="panda", model="qp", duration=0.5, period=10.0, singular_threshold=0.11)
    ex = Experiment(cfg, rob)
    q = np.zeros(7)
    q[3] = -0.0699  # elbow almost straight, at its limit
    ex.kqp.update(q, np.zeros(7), 0.0)
    assert 0.1 < ex.kqp.sigma_min < 0.11
    assert np.isclose(ex.kqp.sigma_min, np.linalg.svd(ex.kqp.jacobian(q), compute_uv=False).min())
    ex.q[:] = q
    ex.step()
    assert ex.status == "singular" and "σ_min" in ex.message
    assert np.all(np.isfinite(ex.q))


def test_unreachable_and_too_fast_paths(robots):
    ex = Experiment(ExperimentConfig(robot="panda", heart_scale=2.0), robots["panda"])
    assert ex.status == "unreachable" and "reach" in ex.message
    assert ex.step_many(10) == 0
    s = ex.run().summary()
    assert s["status"] == "unreachable"
    # a 0.5 s period makes the heart far faster than the joint-velocity bounds allow
    res = Experiment(ExperimentConfig(robot="panda", model="qp", duration=0.5, period=0.5, heart_scale=0.05),
                     robots["panda"]).run()
    assert res.status in ("infeasible", "diverged")
    assert np.all(np.isfinite(res.q[res.valid]))


def test_config_errors_name_choices(robots):
    with pytest.raises(ValueError, match="panda, rizon4, ur5"):
        ExperimentConfig(robot="kuka").validate()
    with pytest.raises(ValueError, match="heart, lissajous, five-petal"):
        ExperimentConfig(path="circle").validate()
    with pytest.raises(ValueError, match="sptc-an-foznn"):
        ExperimentConfig(model="foo").validate()
    with pytest.raises(ValueError, match="kappa1"):
        ExperimentConfig(kappa1=1.0).validate()
    with pytest.raises(ValueError, match="dt"):
        ExperimentConfig(dt=-1.0).validate()
    with pytest.raises(ValueError, match=r"dt must be < t_c"):
        Experiment(ExperimentConfig(dt=0.01, t_c=0.01), robots["panda"])
    with pytest.raises(ValueError, match="config.robot"):
        Experiment(ExperimentConfig(robot="rizon4"), robots["panda"])


def test_model_params_mapping():
    p = ExperimentConfig(alpha=0.7, t_c=0.02, gamma=3.0, zeta=12.0).model_params()
    assert (p.alpha, p.t_c, p.gamma, p.zeta) == (0.7, 0.02, 3.0, 12.0)
    assert ExperimentConfig().model_params().zeta is None  # → rule ζ = 5Δ


def test_recorded_qdot_is_what_was_applied(robots):
    """qd[k] is the q̇ applied over [t_k, t_k+1); at t_K nothing is applied (NaN), and the network's
    never-applied final state does not enter max |q̇| (issue 7 §3)."""
    ex = Experiment(ExperimentConfig(model="sptc-nt-znn", duration=0.05, period=10.0), robots["panda"])
    res = ex.run()
    K = res.steps
    assert np.all(np.isnan(res.qdot[K])) and np.all(np.isfinite(res.qdot[:K]))
    np.testing.assert_allclose(res.q[1:] - res.q[:-1], ex.config.dt * res.qdot[:-1], atol=1e-15)
    s = res.summary()
    assert s["max_abs_qdot_rad_s"] == float(np.abs(res.qdot[:K]).max())
    final_state = np.abs(ex.stepper.y[:7]).max()  # y_K: computed, never applied
    assert final_state != s["max_abs_qdot_rad_s"]


def test_one_pinocchio_data_per_experiment(robots):
    rob = robots["panda"]
    a = Experiment(ExperimentConfig(model="qp", duration=0.01, period=10.0), rob)
    b = Experiment(ExperimentConfig(model="qp", duration=0.01, period=10.0, path="lissajous"), rob)
    assert a.kqp.data is a.data and b.kqp.data is b.data and a.data is not b.data
    assert not hasattr(rob, "_data")  # the (shared) Robot holds none
    a.step_many(5)
    p_b = b.p.copy()
    rob.fk(rob.q_home + 0.3)  # a scratch Data: neither experiment sees it
    b.step()
    np.testing.assert_allclose(b.p, p_b, atol=1e-12)
    np.testing.assert_allclose(b.p, rob.fk(rob.q_home), atol=1e-12)


def test_start_pose_beside_a_limit(robots):
    rob = robots["rizon4"]
    for side, lim in (("upper", rob.q_upper), ("lower", rob.q_lower)):
        ex = Experiment(ExperimentConfig(robot="rizon4", model="qp", duration=0.01, start_joint=3, start_side=side,
                                         start_margin=0.07), rob)
        assert abs(abs(ex.q0[2] - lim[2]) - 0.07) < 1e-12
        np.testing.assert_array_equal(np.delete(ex.q0, 2), np.delete(rob.q_home, 2))
        np.testing.assert_allclose(ex.p0, rob.fk(ex.q0))  # the path starts at f(q0)
    with pytest.raises(ValueError, match="start_margin"):
        Experiment(ExperimentConfig(start_joint=1, start_margin=10.0), robots["panda"])
    with pytest.raises(ValueError, match="start_joint"):
        ExperimentConfig(start_joint=-1).validate()


def test_the_seed_is_an_integer_in_0_to_2_pow_32_minus_1():
    # the lab's abuse bench: a seed of 1e30 was accepted (and 2**70 reached the page's field)
    from robots.config import SEED_MAX

    assert SEED_MAX == 2**32 - 1
    for ok in (0, 7, 3.0, SEED_MAX):
        assert ExperimentConfig(seed=ok).validate().seed == ok
    for bad in (-1, 2.5, SEED_MAX + 1, 1e30, math.nan, math.inf, True):
        with pytest.raises(ValueError, match=r"seed must be an integer in \[0, 4294967295\]"):
            ExperimentConfig(seed=bad).validate()
