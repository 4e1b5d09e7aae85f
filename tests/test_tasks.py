"""The tasks beyond eq. (26)–(27) (robots.tasks): log3 / Jlog3 against Pinocchio, every new row's time
derivative against central differences, pose with qp against Pinocchio, obstacle clearance."""

import os

import numpy as np
import pinocchio as pin
import pytest

from robots.kinematic_qp import KinematicQP
from robots.loading import load_robot
from robots.obstacles import parse_obstacles
from robots.paths import make_path
from robots.tasks.obstacles import standin_capsules
from robots.tasks.rotations import jlog3_into, log3_into

os.environ["TVQP_OFFLINE"] = "1"


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", offline=True)


def test_log3_and_jlog3_match_pinocchio():
    rng = np.random.default_rng(0)
    e, J = np.zeros(3), np.zeros((3, 3))
    for scale in (1e-9, 1e-5, 0.3, 1.5, 3.0):
        for _ in range(5):
            w = rng.normal(size=3)
            w *= scale / np.linalg.norm(w)
            R = pin.exp3(w)
            th = log3_into(R, e)
            np.testing.assert_allclose(e, pin.log3(R), rtol=1e-9, atol=1e-15)
            assert np.isclose(th, np.linalg.norm(pin.log3(R)), rtol=1e-9, atol=1e-15)
            jlog3_into(th, e, J)
            np.testing.assert_allclose(J, pin.Jlog3(R), rtol=1e-7, atol=1e-9)


def make_kqp(robot, **kw):
    path = make_path("heart", robot.fk(robot.q_home), 10.0, 0.025)
    return KinematicQP(robot.model, robot.ee_frame_id, path, robot.q_home, robot.q_lower, robot.q_upper,
                       0.65, 1.0, 0.8, 0.8, kw.pop("kp", 2.0), **kw)


FIELDS = ("A", "b", "C", "d")


def _rows(kqp, q, x, t):
    s = kqp.update(q, x, t)
    return {f: getattr(s, f).copy() for f in FIELDS}, {f: getattr(s, "d" + f).copy() for f in FIELDS}


@pytest.mark.parametrize("soft", [False, True])
def test_row_derivatives_match_central_differences(panda, soft):
    """Ȧ, ḃ, Ċ, ḋ of position + pose (k_p > 0: log3 and Jlog3 enter ḃ) + eq. (27) + acceleration + a static
    and a moving obstacle, against central differences along (q + h q̇, t + h): ≤ 1e-6 relative."""
    spheres = parse_obstacles("0.45,0.25,0.55,0.05;0.35,-0.25,0.45,0.04@0.1,0.2,-0.05")
    kqp = make_kqp(panda, track="pose", capsules=standin_capsules(panda.model, panda.ee_frame_id), spheres=spheres,
                   accel_max=20.0, task="soft" if soft else "hard")
    rng = np.random.default_rng(3)
    h = 1e-6
    worst = 0.0
    for trial in range(4):
        q = panda.q_home + rng.uniform(-0.4, 0.4, 7)
        x = rng.uniform(-0.6, 0.6, 7)
        t = 0.3 + trial
        kqp.hold_orientation(panda.q_home + rng.uniform(-0.3, 0.3, 7))  # a target ≠ R(q): e_R ≠ 0
        _, der = _rows(kqp, q, x, t)
        plus, _ = _rows(kqp, q + h * x, x, t + h)
        minus, _ = _rows(kqp, q - h * x, x, t - h)
        for f in FIELDS:
            fd = (plus[f] - minus[f]) / (2 * h)
            scale = max(np.abs(fd).max(), 1e-3)
            err = np.abs(der[f] - fd).max() / scale
            worst = max(worst, err)
            assert err <= 1e-6, (f, trial, err)
    assert kqp.layout.pairs == len(standin_capsules(panda.model, panda.ee_frame_id)) * 2
    assert worst > 0.0


def test_obstacle_row_is_the_velocity_damper(panda):
    """The obstacle row's d equals ξ(d − d_s) + n̂·ċ and C q̇ = −ḋ + n̂·ċ (ḋ by central differences)."""
    spheres = parse_obstacles("0.4,0.2,0.5,0.05@0.1,0,0")
    caps = standin_capsules(panda.model, panda.ee_frame_id)
    kqp = make_kqp(panda, capsules=caps, spheres=spheres, obstacle_gain=3.0, safety_distance=0.02)
    q, x, t = panda.q_home + 0.1, np.linspace(-0.3, 0.4, 7), 0.7
    s = kqp.update(q, x, t)
    r0 = kqp.layout.obstacle_row0
    dist = kqp._v["dist"].copy()
    h = 1e-6
    kqp.update(q + h * x, x, t + h)
    dp = kqp._v["dist"].copy()
    kqp.update(q - h * x, x, t - h)
    dm = kqp._v["dist"].copy()
    ddot = (dp - dm) / (2 * h)
    s = kqp.update(q, x, t)
    Cx = s.C[r0:r0 + len(caps)] @ x
    nc = s.d[r0:r0 + len(caps)] - 3.0 * (dist - 0.02)  # n̂·ċ
    np.testing.assert_allclose(Cx, nc - ddot, atol=1e-7)


def test_pose_with_qp_holds_the_orientation(panda):
    """``pose`` with qp on the §5 heart: the orientation error, computed independently with Pinocchio from
    the recorded q, stays tiny, while ``position`` lets the hand's orientation drift."""
    from robots.control import Experiment, ExperimentConfig

    out = {}
    for track in ("position", "pose"):
        r = Experiment(ExperimentConfig(model="qp", duration=1.0, track=track)).run()
        assert r.status == "done"
        R0 = panda.ee_pose(r.q0).rotation
        err = []
        data = panda.model.createData()
        for qk in r.q[::10]:
            pin.framesForwardKinematics(panda.model, data, qk)
            err.append(np.linalg.norm(pin.log3(data.oMf[panda.ee_frame_id].rotation.T @ R0)))
        out[track] = max(err)
        s = r.summary()
        assert np.isclose(s["max_orientation_error_rad"], max(np.nanmax(r.orientation_error), 0), rtol=1e-12)
        assert s["max_orientation_error_rad"] >= out[track] - 1e-12
        assert s["max_tracking_error_m"] < 1e-5
    assert out["position"] > 5e-3  # the hand turns when only its position is tracked
    assert out["pose"] < 1e-5


@pytest.mark.parametrize("obstacle", ["static", "moving"])
def test_clearance_kept_static_and_moving(panda, obstacle):
    """A sphere the position-only arm passes through: with the obstacle rows, the clearance (measured on
    the capsules after the run) stays ≥ d_s − 1 mm; without them it is violated."""
    from robots.control import Experiment, ExperimentConfig

    # beside the wrist, in the way of its motion (3 cm clear at the start); one coming at it at 0.1 m/s
    text = {"static": "0.445,0.072,0.682,0.05", "moving": "0.541,0.110,0.675,0.05@-0.093,-0.037,0.007"}[obstacle]
    base = ExperimentConfig(model="qp", duration=2.0, safety_distance=0.02)
    ex = Experiment(base.__class__(**{**base.__dict__, "obstacles": text}))
    r = ex.run()
    assert r.status == "done", r.message
    s = r.summary()
    # on the capsules the rows use, and on the URDF's meshes (coal; the capsules enclose them)
    assert s["min_capsule_clearance_m"] >= 0.02 - 1e-3, s["min_capsule_clearance_m"]
    assert s["min_obstacle_clearance_m"] >= s["min_capsule_clearance_m"] - 1e-9
    assert s["max_tracking_error_m"] < 1e-5  # the redundant arm clears it and still tracks
    # the same geometry measured along the run without the obstacle rows
    from robots.tasks import measure

    free = Experiment(base).run()
    assert np.nanmin(measure.clearances(panda, ex.capsules, ex.spheres, free.t, free.q)) < 0.02 - 1e-3


def test_cli_flags_track_obstacle_safety_distance(capsys, monkeypatch):
    """--track, --obstacle (repeatable, appended to --obstacles), --safety-distance reach the run; summary keys."""
    import json

    from app.headless import main

    monkeypatch.setenv("TVQP_OFFLINE", "1")
    code = main(["--model", "qp", "--duration", "0.3", "--track", "pose", "--obstacles", "0.6,0.4,0.9,0.04",
                 "--obstacle", "0.445,0.072,0.682,0.05", "--obstacle", "0.5,-0.3,0.8,0.03@0,0.05,0",
                 "--safety-distance", "0.015", "--json"])
    s = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert code == 0, s
    assert s["config"]["track"] == "pose" and s["config"]["safety_distance"] == 0.015
    assert s["config"]["obstacles"] == "0.6,0.4,0.9,0.04;0.445,0.072,0.682,0.05;0.5,-0.3,0.8,0.03@0,0.05,0"
    assert s["min_capsule_clearance_m"] >= 0.015 - 1e-3
    assert s["max_orientation_error_rad"] < 1e-6


def test_obstacle_on_the_path_is_refused_or_relaxed():
    """An obstacle within d_s of the end-effector path: refused before the start with where and when; the soft
    task runs, keeps the clearance and reports the lag."""
    from robots.control import Experiment, ExperimentConfig

    on_path = "0.2,0.2,0.2,0.05;0.307,-0.1,0.487,0.01"  # obstacle 2 sits on the heart's path at t = 5 s
    with pytest.raises(ValueError, match=r"obstacle 2 at t = \d+\.\d s, -?\d+ mm from the end-effector path"):
        Experiment(ExperimentConfig(model="qp", duration=6.0, obstacles=on_path))
    ex = Experiment(ExperimentConfig(model="qp", duration=6.0, obstacles=on_path, task="soft", abort_error=0.3))
    assert any("obstacle 2" in w for w in ex.warnings)
    s = ex.run().summary()
    assert s["status"] == "done", s["message"]
    assert s["min_capsule_clearance_m"] >= 0.02 - 1e-3
    assert s["task_lag_s"] > 0.5  # the hand goes round it (the soft task's slack), then catches up


@pytest.mark.parametrize("bad, match", [("obstacle_gain", "obstacle_gain"), ("accel_max", "accel_max"),
                                        ("track", "track")])
def test_bad_task_fields(bad, match):
    from robots.control import ExperimentConfig

    value = {"obstacle_gain": -1.0, "accel_max": float("nan"), "track": "orientation"}[bad]
    with pytest.raises(ValueError, match=match):
        ExperimentConfig(**{bad: value}).validate()


def test_user_task_file_floor_limit(panda):
    """The worked example of docs/TASKS.md: a user limit's rows (reference path), their derivatives against
    central differences, and a qp run that keeps the hand above the floor while the free run goes below."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from examples.floor_limit import FloorLimit
    from robots.control import Experiment, ExperimentConfig

    floor = FloorLimit(z_min=0.47)
    kqp = make_kqp(panda, user_tasks=(floor,))
    assert kqp.dims == (7, 3, 15)
    q, x, h = panda.q_home + 0.1, np.linspace(-0.4, 0.3, 7), 1e-6
    _, der = _rows(kqp, q, x, 0.5)
    plus, _ = _rows(kqp, q + h * x, x, 0.5 + h)
    minus, _ = _rows(kqp, q - h * x, x, 0.5 - h)
    for f in ("C", "d"):
        fd = (plus[f][14:] - minus[f][14:]) / (2 * h)
        assert np.abs(der[f][14:] - fd).max() <= 1e-6 * max(np.abs(fd).max(), 1e-3)
    cfg = ExperimentConfig(model="qp", duration=1.0, target_offset=-0.03, kp=20.0, task="soft")  # target 3 cm down
    ex = Experiment(cfg, tasks=[floor])
    assert ex._fused is None  # a user task: the reference path
    r = ex.run()
    free = Experiment(cfg).run()
    assert np.nanmin(free.p[:, 2]) < 0.47 - 0.01
    assert np.nanmin(r.p[:, 2]) >= 0.47 - 1e-4


NEAR = "0.445,0.072,0.682,0.05;0.541,0.110,0.675,0.05@-0.093,-0.037,0.007"  # rows that bind
FAR = "0.6,0.4,0.9,0.04;0.5,-0.3,0.8,0.03@0,0.05,0"  # rows computed every step, not binding
ONE_FAR = "0.5,-0.3,0.8,0.03@0,0.05,0"


@pytest.mark.parametrize("model, integrator, track, obstacles", [
    ("qp", "euler", "pose", NEAR), ("sptc-an-foznn", "euler", "position", NEAR),
    ("sptc-an-foznn", "euler", "pose", ONE_FAR), ("znn", "rk4", "position", FAR)])
def test_fused_equals_reference_with_every_task(model, integrator, track, obstacles):
    """pose + acceleration limit (qp) + a static and a moving obstacle: the fused step (compiled rows, Pinocchio's
    Data read in place for every capsule's joint) gives the reference path's trajectory bit for bit.
    (The zeroing networks diverge at t_c on pose with two spheres, even far ones, and under the acceleration
    limit: an open problem, measured in app.study_tasks; these cases run through.)"""
    from robots.control import Experiment, ExperimentConfig

    accel = 200.0 if model == "qp" else None  # the zeroing networks diverge at t_c under it (docs/TASKS.md)
    cfg = ExperimentConfig(model=model, integrator=integrator, duration=0.3, track=track, accel_max=accel,
                           obstacles=obstacles)
    fused = Experiment(cfg)
    assert fused._fused is not None
    a = fused.run()
    b = Experiment(cfg, fused=False).run()
    assert a.status == b.status and a.steps == b.steps >= 100, (a.status, a.message)  # znn/rk4: diverges at 0.11 s
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.qdot, b.qdot)
    rows = (28 if accel else 14) + len(fused.spheres) * len(fused.capsules)
    assert fused.kqp.dims == (7, 6 if track == "pose" else 3, rows)


def test_sweep_grid_takes_the_task_fields():
    """track, obstacles ("|" between values: the text holds commas), safety_distance, obstacle_gain,
    accel_max are grid axes; a config at its defaults keeps its hash (to_dict omits the new fields)."""
    from app.sweep.grid import parse_values
    from robots.control import ExperimentConfig

    assert parse_values("track", "position,pose") == ["position", "pose"]
    assert parse_values("obstacles", "0.4,0,0.6,0.05|0.5,0,0.6,0.05@0,0.1,0") == [
        "0.4,0,0.6,0.05", "0.5,0,0.6,0.05@0,0.1,0"]
    assert parse_values("safety_distance", "0.01,0.02") == [0.01, 0.02]
    assert parse_values("obstacle_gain", "2,5") == [2.0, 5.0]
    assert parse_values("accel_max", "none,50") == [None, 50.0]
    d = ExperimentConfig().to_dict()
    assert not {"track", "obstacles", "safety_distance", "obstacle_gain", "accel_max"} & set(d)
    assert ExperimentConfig(track="pose", accel_max=50.0).to_dict()["accel_max"] == 50.0


def test_a_plugin_network_runs_every_task_fused():
    """A network plugin (examples/my_znn.py) on pose + obstacles: compiled into the same fused step, and the
    reference path's trajectory bit for bit."""
    from pathlib import Path

    from robots.control import Experiment, ExperimentConfig
    from solvers.plugins import load

    (net,) = load(str(Path(__file__).resolve().parents[1] / "examples" / "my_znn.py"))
    cfg = ExperimentConfig(model=net.name, duration=0.2, track="position", obstacles=FAR)
    ex = Experiment(cfg)
    assert ex._fused is not None
    a, b = ex.run(), Experiment(cfg, fused=False).run()
    assert a.status == "done"
    np.testing.assert_array_equal(a.q, b.q)
