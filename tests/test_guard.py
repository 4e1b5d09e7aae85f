"""The command guard (ours): u saturated to eq. (27)'s bounds before q's Euler update; the network untouched."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robots.control import Experiment, ExperimentConfig
from robots.guard import apply_command
from robots.loading import load_robot
from robots.scenarios import scenario_config


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", offline=True)


def buffers(x):
    n = len(x)
    lo, hi = -np.ones(n), np.ones(n)
    q = np.zeros(n)
    d = np.concatenate([np.full(n, 0.5), np.full(n, 0.3)])  # d⁺ = 0.5, d⁻ = −0.3
    return q, np.zeros(n), np.asarray(x, float), np.zeros(n), d, lo, hi


def test_kernel_literal_and_guarded():
    q, qp, x, u, d, lo, hi = buffers([0.9, -0.9, 0.1])
    ok, viol, active, xmax = apply_command(q, qp, x, u, d, 0.01, lo, hi, False)
    assert ok and not active and viol == 0.0 and xmax == 0.9
    np.testing.assert_array_equal(u, x)
    np.testing.assert_allclose(q, 0.01 * x)
    q, qp, x, u, d, lo, hi = buffers([0.9, -0.9, 0.1])
    ok, viol, active, xmax = apply_command(q, qp, x, u, d, 0.01, lo, hi, True)
    assert ok and active and xmax == 0.9
    np.testing.assert_allclose(u, [0.5, -0.3, 0.1])  # saturated to [d⁻, d⁺]
    np.testing.assert_allclose(q, 0.01 * u)
    np.testing.assert_array_equal(x, [0.9, -0.9, 0.1])  # the command itself is untouched


def test_kernel_euler_step_lands_inside_the_limits():
    """With a step so large that dt·d⁺ overshoots, the (q⁺ − q)/dt cap puts q exactly on the limit."""
    q, qp, x, u, d, lo, hi = buffers([0.5])
    q[0] = 0.99
    ok, viol, active, _ = apply_command(q, qp, x, u, d, 1.0, lo, hi, True)
    assert ok and active and viol == 0.0 and q[0] <= hi[0]
    q[0] = 0.99
    ok, viol, _, _ = apply_command(q, qp, x, u, d, 1.0, lo, hi, False)
    assert ok and viol == pytest.approx(0.49)


def test_kernel_refuses_non_finite():
    for bad in (np.nan, np.inf):
        q, qp, x, u, d, lo, hi = buffers([0.1, bad])
        ok, *_ = apply_command(q, qp, x, u, d, 0.01, lo, hi, True)
        assert not ok and np.all(q == 0.0)  # nothing written


def test_limits_and_velocities_hold_where_the_literal_model_breaks_them(panda):
    """fast (Panda): literal SPTC-NT-ZNN commands up to 3.3 rad/s and takes joint 2 0.15 rad past its
    limit before it is stopped (t ≈ 1.4 s). Guarded, the same network keeps every joint inside its
    limits and every applied |q̇| ≤ q̇_max, at every step, even though its own state still blows up
    (|y| > 1e10 at t ≈ 1.42 s: the guard protects the arm, it does not fix the network)."""
    lit = Experiment(scenario_config("fast", model="sptc-nt-znn", duration=1.5), panda).run().summary()
    assert lit["max_joint_limit_violation_rad"] > 0.1 and lit["qdot_bound_exceeded"]
    assert lit["max_abs_qdot_rad_s"] > 2.0
    ex = Experiment(scenario_config("fast", model="sptc-nt-znn", duration=1.5, guard=True), panda)
    res = ex.run()
    s = res.summary()
    assert res.status == "diverged" and "state_limit" in res.message and 1.3 < res.steps * 1e-4 < 1.5
    v = res.valid[:-1]
    assert s["max_joint_limit_violation_rad"] == 0.0 and s["min_limit_margin_rad"] > 0.0
    assert np.all(np.abs(res.qdot[:-1][v]) <= 0.65 + 1e-12)
    assert not s["qdot_bound_exceeded"] and s["max_abs_qdot_rad_s"] <= 0.65
    assert s["max_unguarded_qdot_rad_s"] > 1.0  # the network still asks for more
    assert 0.05 < s["guard_active_fraction"] < 1.0
    # the applied q̇ also respects eq. (27)'s position-dependent bounds d±(q_k) at every step
    for k in range(0, res.steps, 97):
        dmin, dmax, _, _ = ex.kqp.velocity_bounds(res.q[k])
        assert np.all(res.qdot[k] <= dmax + 1e-12) and np.all(res.qdot[k] >= dmin - 1e-12)


def test_network_state_is_not_altered(panda):
    """One step from a pose beside a limit: the guard changes u and q, not the network's state y."""
    cfgs = [ExperimentConfig(model="sptc-an-foznn", duration=0.01, period=10.0, start_joint=1,
                             start_margin=2e-5, guard=g) for g in (False, True)]
    a, b = (Experiment(c, panda) for c in cfgs)
    for ex in (a, b):
        ex.stepper.y[:7] = 0.5  # a command towards joint 1's upper limit, 0.02 mrad away
        ex.step()
    assert b.guard_active and not a.guard_active
    np.testing.assert_array_equal(a.stepper.y, b.stepper.y)  # the same network state
    np.testing.assert_array_equal(a.command, b.command)
    assert b.qdot[0] < 0.5 == a.qdot[0] and b.q[0] <= b.q_upper[0] < a.q[0]
    assert b.guard_steps == 1 and b.max_unguarded_qdot == 0.5


def test_readouts_per_step(panda):
    ex = Experiment(ExperimentConfig(model="qp", duration=0.1, period=10.0, start_joint=6, start_side="lower",
                                     start_margin=0.002, guard=True), panda)
    ex.step()
    assert ex.in_band.dtype == bool and ex.in_band.shape == (7,)
    assert ex.in_band[5] and not ex.in_band[0]  # joint 6 starts inside its band (2 mrad from its limit)
    dmin, dmax, _, _ = ex.kqp.velocity_bounds(ex._q_prev)
    np.testing.assert_array_equal(ex.d_lower, dmin)
    np.testing.assert_array_equal(ex.d_upper, dmax)
    assert -0.65 < ex.d_lower[5] <= 0.0  # the bound towards the limit is reduced
    np.testing.assert_allclose(ex.limit_margin, np.minimum(ex.q - ex.q_lower, ex.q_upper - ex.q))


def test_json_reports(capsys, monkeypatch):
    from app.headless import main

    monkeypatch.setenv("TVQP_OFFLINE", "1")
    code = main(["--scenario", "fast", "--model", "sptc-nt-znn", "--duration", "1.5", "--guard", "--json"])
    s = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert code == 1 and s["status"] == "diverged"  # the network's state blows up (see above) ...
    assert s["guard"] is True and s["scenario"] == "fast"
    assert 0.05 < s["guard_active_fraction"] < 1.0 and s["max_unguarded_qdot_rad_s"] > 1.0
    assert s["max_abs_qdot_rad_s"] <= 0.65 and s["max_joint_limit_violation_rad"] == 0.0  # ... not the arm
