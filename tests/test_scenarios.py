"""robots.scenarios: the interface, bad input, and each scenario's claim (measured with qp at dt = 1e-3).

The claims are about the path and the arm, not about a network, so the exact per-step QP checks
them (``qp`` is insensitive to dt here; dt = 1e-3 keeps the tests short). Bounds carry a margin.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robots.control import Experiment
from robots.loading import load_robot
from robots.scenarios import (
    OUTSIDE_SCENARIOS,
    PAPER_SCENARIOS,
    SCENARIOS,
    Scenario,
    describe,
    get_scenario,
    refusal,
    scenario_config,
)
from robots.specs import ROBOTS

QDOT_MAX = 0.65


@pytest.fixture(scope="module")
def robots():
    return {n: load_robot(n, offline=True) for n in ROBOTS}


def run(robots, name, robot, **kw):
    cfg = scenario_config(name, robot=robot, model="qp", dt=1e-3, **kw)
    return Experiment(cfg, robots[robot]).run()


def err(res):
    v = res.valid
    return res.t[v], np.linalg.norm(res.w[v] - res.p[v], axis=1)


# ------------------------------------------------------------------ interface and bad input
def test_interface():
    assert [f.name for f in dataclasses.fields(Scenario)] == ["name", "summary", "values", "robots"]
    assert PAPER_SCENARIOS == ("panda-heart", "panda-lissajous", "panda-five-petal", "rizon4-heart",
                               "rizon4-lissajous", "rizon4-five-petal")
    assert OUTSIDE_SCENARIOS == ("fast", "large", "near-limit", "off-path", "out-of-reach", "singular")
    assert tuple(SCENARIOS) == PAPER_SCENARIOS + OUTSIDE_SCENARIOS
    sc = get_scenario("fast")
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.name = "x"  # type: ignore[misc]
    with pytest.raises(TypeError):
        sc.values["period"] = 1.0  # type: ignore[index]
    for s in SCENARIOS.values():
        assert s.summary and set(s.robots) <= set(ROBOTS)
        for r in s.robots:  # every value is a field, valid on every robot it lists
            cfg = scenario_config(s.name, robot=r)
            assert all(getattr(cfg, k) == v for k, v in s.values.items() if k != "robot")
    assert "out-of-reach" in describe() and describe().count("\n") == len(SCENARIOS) - 1


def test_bad_input():
    with pytest.raises(ValueError, match="unknown scenario 'nope'; valid: panda-heart, .*singular"):
        get_scenario("nope")
    with pytest.raises(ValueError, match="cannot run on robot 'ur5': .*joint 6.*; it runs on panda, rizon4"):
        scenario_config("near-limit", robot="ur5")
    with pytest.raises(ValueError, match="cannot run on robot 'rizon4': it is the paper's case for the panda"):
        scenario_config("panda-heart", robot="rizon4")
    with pytest.raises(ValueError, match="unknown ExperimentConfig field"):
        scenario_config("fast", speed=2)
    for mu in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="task_weight"):
            scenario_config("fast", task="soft", task_weight=mu)
    assert refusal("fast", "ur5") is None
    assert scenario_config("fast", period=4.0).period == 4.0  # overrides win


def test_default_robot_is_allowed():
    for name in OUTSIDE_SCENARIOS:
        assert scenario_config(name).robot == "panda"


# ------------------------------------------------------------------ the claims
@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_paper_cases_stay_inside_the_envelope(robots, name):
    """The paper's paths are gentle (full 10 s): no band entered, every joint ≥ 0.49 rad from its limits
    (measured minimum 0.495 rad), |q̇| well below q̇_max (measured maximum 0.500 rad/s; both Panda five-petal)."""
    sc = get_scenario(name)
    s = run(robots, name, sc.robots[0]).summary()
    assert s["status"] == "done" and s["band_entered"] == []
    assert s["min_limit_margin_rad"] > 0.45
    assert s["max_abs_qdot_rad_s"] < 0.8 * QDOT_MAX


@pytest.mark.parametrize("robot", get_scenario("fast").robots)
def test_fast_bounds_bind(robots, robot):
    hard = run(robots, "fast", robot)
    assert hard.status == "infeasible" and 0.7 < hard.steps * 1e-3 < 1.0  # J q̇ = ẇ needs > q̇_max
    soft = run(robots, "fast", robot, task="soft")
    s = soft.summary()
    assert s["status"] == "done"
    assert QDOT_MAX - 1e-9 <= s["max_abs_qdot_rad_s"] <= QDOT_MAX + 1e-9  # the bound binds
    _, e = err(soft)
    assert e.max() > 0.02 and e[-1] < 1e-3  # lags, then catches up (k_p = 5)


@pytest.mark.parametrize("robot,joint", [("panda", 2), ("rizon4", 4)])
def test_large_enters_the_band(robots, robot, joint):
    res = run(robots, "large", robot)
    s = res.summary()
    assert s["status"] == "done" and joint in s["band_entered"]
    assert s["max_joint_limit_violation_rad"] == 0.0 and s["min_limit_margin_rad"] > 0.0
    assert s["max_tracking_error_m"] < 1e-3
    paper = run(robots, f"{robot}-lissajous", robot, duration=6.5).summary()
    assert paper["band_entered"] == []  # the same path unscaled stays out of it


@pytest.mark.parametrize("robot,closest", [("panda", 1e-3), ("rizon4", 0.045)])
def test_near_limit_is_pushed_towards_the_limit(robots, robot, closest):
    res = run(robots, "near-limit", robot)
    m = res.limit_margin()[res.valid, 5]  # joint 6
    assert abs(m[0] - 0.05) < 1e-12  # starts 0.05 rad from its lower limit
    assert 0.0 < m.min() < closest  # pushed closer, stopped by eq. (27) before the limit
    assert res.status == "done"
    d_lo = res.q[res.valid, 5] - res.q_lower[5]
    np.testing.assert_allclose(m, d_lo)  # it is the lower limit that is approached


@pytest.mark.parametrize("robot", get_scenario("off-path").robots)
def test_off_path_step_is_recovered(robots, robot):
    res = run(robots, "off-path", robot)
    t, e = err(res)
    assert abs(e[0] - 0.02) < 1e-9 and res.status == "done"
    assert e[-1] < 1e-4
    stuck = run(robots, "off-path", robot, kp=0.0)
    assert abs(err(stuck)[1][-1] - 0.02) < 1e-3  # without feedback the step is never made up


@pytest.mark.parametrize("robot", get_scenario("out-of-reach").robots)
def test_out_of_reach_is_reached_and_left(robots, robot):
    ex = Experiment(scenario_config("out-of-reach", robot=robot, model="qp", dt=1e-3), robots[robot])
    assert ex.status == "running"  # not rejected up front
    hard = ex.run()
    assert hard.status in ("infeasible", "singular")
    soft = run(robots, "out-of-reach", robot, task="soft", guard=True)
    t, e = err(soft)
    assert soft.status == "done"
    assert e.max() > 0.1  # the target is beyond the arm: it lags by > 10 cm at the far end
    assert e[-1] < 2e-3  # and catches up on the way back
    assert np.nanmin(soft.sigma_min) < 0.02  # the arm is stretched to (near) singular on the way


@pytest.mark.parametrize("robot", get_scenario("singular").robots)
def test_singular_approach(robots, robot):
    home = run(robots, f"{robot}-heart", robot, duration=0.01).sigma_min[0]
    res = run(robots, "singular", robot)
    s = res.summary()
    assert s["status"] == "done" and s["max_tracking_error_m"] < 1e-4
    assert s["min_sigma_min_J"] < 0.45 * home  # near a singular pose (the arm almost stretched)
    assert s["min_sigma_min_J"] > 0.05
