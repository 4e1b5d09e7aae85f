"""app.lab.obstacles (no browser): the drag velocity, the runs' update, the readout's sentences."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from app.lab.obstacles import (
    SETTLE_AFTER,
    ObstacleSet,
    apply_to_runs,
    clearances,
    path_gaps,
    place_new,
    set_run_obstacles,
    why_infeasible,
)
from robots.obstacles import Sphere, parse_obstacles


def test_drag_velocity_from_successive_positions_and_sim_times():
    s = ObstacleSet([Sphere((0.5, 0.0, 0.5), 0.05)])
    s.move(0, (0.5, 0.0, 0.5), sim_t=1.0, wall_t=10.0)  # the first update of a drag: no velocity yet
    assert np.allclose(s.items[0].v, 0.0)
    s.move(0, (0.5, 0.02, 0.5), sim_t=1.1, wall_t=10.1)  # 0.2 m/s in y, smoothed by 0.5
    assert np.allclose(s.items[0].v, [0.0, 0.1, 0.0])
    s.move(0, (0.5, 0.04, 0.5), sim_t=1.2, wall_t=10.2)
    assert np.allclose(s.items[0].v, [0.0, 0.15, 0.0])
    # the runs' convention: c(t) = c₀ + v t is the gizmo's position now, moving at v
    sp = s.spheres()[0]
    assert np.allclose(sp.center_at(1.2), [0.5, 0.04, 0.5]) and sp.velocity == pytest.approx((0.0, 0.15, 0.0))
    # paused (sim time does not move): a jump, no velocity
    s.move(0, (0.6, 0.04, 0.5), sim_t=1.2, wall_t=10.3)
    assert np.allclose(s.items[0].v, 0.0) and np.allclose(s.positions(1.2)[0], [0.6, 0.04, 0.5])


def test_settle_and_restart_keep_the_position():
    s = ObstacleSet([Sphere((0.5, 0.0, 0.5), 0.05)])
    s.move(0, (0.5, 0.0, 0.5), 1.0, 0.0)
    s.move(0, (0.5, 0.1, 0.5), 1.1, 0.05)
    assert np.any(s.items[0].v != 0)
    assert not s.settle(1.1, 0.05 + SETTLE_AFTER / 2)
    p = s.positions(1.3)[0]
    assert s.settle(1.3, 0.05 + SETTLE_AFTER)  # at rest where it is at t = 1.3
    assert np.allclose(s.items[0].v, 0.0) and np.allclose(s.positions(5.0)[0], p)
    assert parse_obstacles(s.text(1.3))[0].center == pytest.approx(tuple(np.round(p, 6)), abs=1e-6)


def test_text_keeps_config_motion_and_validates():
    s = ObstacleSet.from_text("0.5,0,0.5,0.05@0,0.1,0;0.3,0.3,0.4,0.04")
    assert len(s) == 2 and s.text() == "0.5,0,0.5,0.05@0,0.1,0;0.3,0.3,0.4,0.04"
    assert np.allclose(s.positions(2.0)[0], [0.5, 0.2, 0.5])
    k = s.add((0.1, 0.2, 0.9), 0.03)
    assert k == 2 and s.count_version == 1 and parse_obstacles(s.text())[2].radius == 0.03
    s.remove(0)
    assert len(s) == 2 and s.count_version == 2
    with pytest.raises(ValueError, match="radius"):
        s.add((0, 0, 1), -0.1)
    with pytest.raises(ValueError, match="centre"):
        s.add((0, math.nan, 1))
    with pytest.raises(ValueError, match="index"):
        s.remove(7)
    s.move(0, (math.inf, 0, 0), 0.0)  # garbage from a browser: ignored
    assert np.all(np.isfinite(s.positions(0.0)))


class _Exp:
    def __init__(self, text, has_setter=True):
        self.config = SimpleNamespace(obstacles=text)
        self.got = None
        if has_setter:
            self.set_obstacles = lambda spheres: setattr(self, "got", spheres)


def test_apply_to_runs_reaches_the_runs_and_the_stepping_process():
    s = ObstacleSet.from_text("0.5,0,0.5,0.05")
    s.move(0, (0.5, 0.1, 0.5), 0.3, 0.0)
    sent = []
    remote = SimpleNamespace(set_obstacles=lambda which, spheres: sent.append((which, spheres)))
    runs = [SimpleNamespace(exp=_Exp("0.5,0,0.5,0.05")), SimpleNamespace(exp=_Exp("0.5,0,0.5,0.05;1,1,1,0.1"))]
    session = SimpleNamespace(runs=runs, remote=remote)
    s.pending = True
    assert apply_to_runs(session, s) == ""
    assert runs[0].exp.got == s.spheres() and runs[1].exp.got is None  # another count: its restart is pending
    assert sent == [([0], s.spheres())] and not s.pending and s.applied_move == s.move_version
    old = SimpleNamespace(runs=[SimpleNamespace(exp=_Exp("0.5,0,0.5,0.05", has_setter=False))], remote=None)
    assert "set_obstacles" in apply_to_runs(old, s)


def test_set_run_obstacles_goes_through_the_checked_experiment_method():
    """Experiment.set_obstacles (KinematicQP.set_obstacles) writes the run's obstacle block and checks the
    spheres: the run's count, finite values, radius > 0 (ValueError naming ``obstacles``)."""
    from robots.control import Experiment, ExperimentConfig

    exp = Experiment(ExperimentConfig(model="qp", duration=0.01, obstacles="0.6,0.4,0.9,0.04"))
    sp = (Sphere((0.5, 0.1, 0.5), 0.05, (0.0, 0.2, 0.0)),)
    set_run_obstacles(exp, sp)
    assert np.array_equal(exp.kqp._v["obs"][0], sp[0].as_array()) and exp.spheres == sp
    exp.set_obstacles([[0.6, 0.4, 0.9, 0.04, 0.0, 0.0, 0.0]])  # packed rows too
    assert exp.kqp._v["obs"][0, 3] == 0.04
    for bad, match in ((sp * 2, "obstacles: the run has 1 spheres, got 2"),
                       ([[0.5, math.nan, 0.5, 0.05, 0, 0, 0]], "obstacles: obstacle 1 must be finite"),
                       ([[0.5, 0.1, 0.5, 0.0, 0, 0, 0]], "obstacles: obstacle 1's radius must be > 0")):
        with pytest.raises(ValueError, match=match):
            exp.set_obstacles(bad)
    assert exp.kqp._v["obs"][0, 3] == 0.04  # a refused set leaves the block alone
    with pytest.raises(AttributeError, match="set_obstacles"):
        set_run_obstacles(SimpleNamespace(kqp=SimpleNamespace()), sp)


def test_why_infeasible_and_path_gaps():
    path = np.column_stack([np.full(101, 0.4), np.linspace(0.0, 0.1, 101), np.full(101, 0.5)])  # sampled
    centres, radii = np.array([[0.4, 0.05, 0.56], [1.0, 1.0, 1.0]]), np.array([0.05, 0.1])
    gaps = path_gaps(path, centres, radii)
    assert gaps[0] == pytest.approx(0.01) and gaps[1] > 0.5
    hard = why_infeasible(path, centres, radii, 0.02, "hard")
    assert "obstacle 1 (10 mm)" in hard and "infeasible" in hard and "task = soft" in hard
    assert "obstacle 2" not in hard
    assert "keeps the clearance" in why_infeasible(path, centres, radii, 0.02, "soft")
    assert why_infeasible(path, centres, radii, 0.005, "hard") == ""


def test_place_new_beside_the_path_clear_of_base_and_others():
    path = np.array([[0.4, 0.0, 0.5], [0.4, 0.1, 0.5], [0.45, 0.05, 0.55]])
    c1 = place_new(path, np.zeros((0, 3)), np.zeros(0))
    assert path_gaps(path, c1[None], np.array([0.05]))[0] >= 0.12 - 1e-9
    c2 = place_new(path, c1[None], np.array([0.05]))
    assert np.linalg.norm(c2 - c1) > 0.1 and np.linalg.norm(c2) > 0.2


def test_clearances_per_run_on_the_meshes():
    from robots.collision import min_obstacle_clearance
    from robots.loading import load_robot

    robot = load_robot("panda", offline=True)
    qs = [robot.q_home, robot.q_home + 0.1, np.full(robot.nv, np.nan)]
    out = clearances(robot, qs, np.array([[0.5, 0.3, 0.5]]), np.array([0.05]))
    assert out[0][0] == pytest.approx(min_obstacle_clearance(robot, qs[0][None], [Sphere((0.5, 0.3, 0.5), 0.05)],
                                                             [0.0]))
    assert out[0][1].startswith("panda_") and out[0][2] == 1 and out[0][0] != out[1][0]
    assert math.isnan(out[2][0])


class FakeClock:
    def __init__(self, t: float = 100.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


def test_lab_drag_reaches_the_running_experiment():
    """A Lab (no browser): a sphere from the config is dragged while the run plays; the run's obstacle
    rows get the gizmo's position and the drag's velocity, without a restart. Needs the obstacle rows
    of the TVQP (robots.tasks, the tasks work): skipped without them."""
    pytest.importorskip("robots.tasks", reason="the obstacle rows of the TVQP (robots.tasks) are not in this tree")
    import viser

    from app.lab import Lab
    from robots.control import ExperimentConfig
    from tests.conftest import free_port

    clock = FakeClock()
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        cfg = ExperimentConfig(model="qp", dt=1e-3, obstacles="0.3,0.45,0.5,0.05")
        lab = Lab(server, cfg, ["qp"], playing=True, background_load=False, clock=clock, debounce=0.0)
        for _ in range(3):
            clock.t += 1 / 30
            lab.update()
        run_id, exp = lab.run_id, lab.runs[0].exp
        assert exp.t > 0 and len(lab.obstacles._balls[0]) == 1
        holder = lab.obstacles._balls[0][0][0]
        for _ in range(4):  # drag +1 cm in x per frame
            holder.position = tuple(np.asarray(holder.position) + [0.01, 0.0, 0.0])
            lab.obstacles._on_drag(0, holder)
            clock.t += 1 / 30
            lab.update()
        clock.t += 1 / 30
        lab.update()  # the last drag's command, applied before this frame's steps
        assert lab.run_id == run_id and lab.runs[0].exp is exp  # no restart
        sp = exp.spheres[0]
        ob = lab.obstacles.set.items[0]
        assert np.allclose(sp.center_at(ob.last_sim), holder.position)
        assert sp.velocity[0] > 0.05 and abs(sp.velocity[1]) < 1e-12  # the drag's velocity, in x
        block = exp.kqp._v["obs"]
        assert np.allclose(block[0], sp.as_array())
        assert "QP (exact):" in lab.obstacles.md_clearance.content
        # the run's own rows see the dragged sphere: its capsule distance is the one at the gizmo's position
        from robots.collision import arm_capsules, sphere_capsule_distance

        clock.t += 1 / 30
        lab.update()
        d = sphere_capsule_distance(exp.robot.model, arm_capsules(exp.robot), exp.q_config,
                                    sp.center_at(exp.t), sp.radius)[0].min()
        assert exp.kqp.min_distance == pytest.approx(d, abs=2e-3)  # (its last update is a step or so earlier)
    finally:
        server.stop()


def test_remote_stepping_process_takes_the_drag():
    """The lab's stepping child (app.lab.remote) gets the dragged spheres: its steps, mirrored back,
    match an in-process Experiment given the same spheres at the same step, bit for bit."""
    pytest.importorskip("robots.tasks", reason="the obstacle rows of the TVQP (robots.tasks) are not in this tree")
    from app.lab.remote import RemoteStepper
    from robots.control import Experiment, ExperimentConfig
    from robots.loading import load_robot

    panda = load_robot("panda", offline=True)
    cfg = ExperimentConfig(model="qp", dt=1e-3, duration=1.0, obstacles="0.3,0.45,0.5,0.05")
    mirrored, local = Experiment(cfg, panda), Experiment(cfg, panda)
    remote = RemoteStepper(offline=True)
    try:
        remote.setup([mirrored])
        remote.step([mirrored], [0], 50)
        local.step_many(50)
        moved = (Sphere((0.3, 0.35, 0.5), 0.05, (0.0, -0.2, 0.0)),)
        remote.set_obstacles([0], moved)
        set_run_obstacles(local, moved)
        remote.step([mirrored], [0], 100)
        local.step_many(100)
        np.testing.assert_array_equal(mirrored.kqp._v["obs"][0], moved[0].as_array())
        np.testing.assert_array_equal(mirrored.q, local.q)
        assert mirrored.kqp.min_distance == local.kqp.min_distance
        unmoved = Experiment(cfg, panda)
        unmoved.step_many(150)
        assert abs(unmoved.kqp.min_distance - mirrored.kqp.min_distance) > 0.05  # the move mattered
    finally:
        remote.close()


def test_lab_goes_on_when_a_drag_makes_the_task_infeasible():
    """Dragged onto the target path, a sphere makes the hard task infeasible: the lab keeps stepping
    and pushing, and the readout says why (and what relaxes it)."""
    pytest.importorskip("robots.tasks", reason="the obstacle rows of the TVQP (robots.tasks) are not in this tree")
    import viser

    from app.lab import Lab
    from robots.control import ExperimentConfig
    from tests.conftest import free_port

    clock = FakeClock()
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        cfg = ExperimentConfig(model="qp", dt=1e-3, obstacles="0.3,0.45,0.5,0.05")
        lab = Lab(server, cfg, ["qp"], playing=True, background_load=False, clock=clock, debounce=0.0)
        for _ in range(3):
            clock.t += 1 / 30
            lab.update()
        holder = lab.obstacles._balls[0][0][0]
        w = lab.runs[0].exp.path.at(lab.sim_time + 0.2)[0]  # where the target is about to be
        holder.position = tuple(w)
        lab.obstacles._on_drag(0, holder)
        pushes = lab.pushes
        for _ in range(40):
            clock.t += 1 / 30
            lab.update()  # never raises
        assert lab.pushes > pushes
        text = lab.obstacles.md_clearance.content
        assert "infeasible" in text and "task = soft" in text, text
    finally:
        server.stop()


def test_a_refused_add_is_a_refused_value_not_an_error():
    """The "Add obstacle" button past the set's limit: the lab refuses the click (the panel's refused-values
    note says why), raises nothing into viser's thread, and logs no error."""
    import viser

    from app.lab import Lab
    from app.lab.obstacles import MAX_OBSTACLES
    from robots.control import ExperimentConfig
    from tests.conftest import free_port

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        lab = Lab(server, ExperimentConfig(model="qp", dt=1e-3), ["qp"], playing=False, background_load=False,
                  clock=FakeClock(), debounce=0.0)
        for i in range(MAX_OBSTACLES):
            lab.obstacles.add(center=(0.5, -0.6 + 0.15 * i, 0.9))
        before = lab.controls.guard.count
        lab.obstacles._add_clicked()  # the button's handler
        assert len(lab.obstacles.set) == MAX_OBSTACLES
        assert lab.controls.guard.count == before + 1
        assert f"at most {MAX_OBSTACLES} obstacles" in lab.controls.guard.latest[-1]
        assert lab.log.count == 0
    finally:
        server.stop()


def test_snapshot_reads_centres_and_radii_together_while_another_thread_adds_and_removes():
    # the abuse bench's loop error: centres and radii read apart, an "Add obstacle" between them
    import threading

    s = ObstacleSet([Sphere((0.5, 0.0, 0.5), 0.05)])
    stop = threading.Event()

    def churn():
        while not stop.is_set():
            s.add((0.4, 0.1, 0.3), 0.02)
            s.remove(len(s) - 1)

    th = threading.Thread(target=churn, daemon=True)
    th.start()
    try:
        for _ in range(20_000):
            pos, radii = s.snapshot(0.3)
            assert pos.shape == (len(radii), 3)
    finally:
        stop.set()
        th.join(5.0)
