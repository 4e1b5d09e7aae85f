"""The plant seam (robots.plant): the kinematic plant unchanged bit for bit, the MuJoCo plant's behaviour."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from robots.config import ExperimentConfig
from robots.control import Experiment
from robots.loading import load_robot

mujoco = pytest.importorskip("mujoco")

SHORT = ExperimentConfig(duration=0.05)
# a sphere moving at 5 cm/s towards the Panda's elbow (link 4 at (−0.165, 0, 0.615) m at the home pose):
# it reaches the elbow's geometry at t ≈ 1.8 s (measured: the first contact) and would push into it
ELBOW_OBSTACLE = "-0.165,0.25,0.615,0.05@0,-0.05,0"


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def test_kinematic_plant_is_the_euler_update_bit_for_bit(panda):
    """Default plant: no plant object, q_{k+1} = q_k + dt·u_k exactly, no plant keys in the summary or
    the config dict (existing sweep row hashes unchanged)."""
    ex = Experiment(SHORT, panda)
    assert ex.plant is None
    r = ex.run()
    assert r.status == "done"
    np.testing.assert_array_equal(r.q[1:], r.q[:-1] + SHORT.dt * r.qdot[:-1])
    s = r.summary()
    for key in ("plant", "servo_error_rad", "max_torque_ratio", "contacts"):
        assert key not in s
    for key in ("plant", "physics_substeps", "servo_frequency", "scene_obstacles"):
        assert key not in SHORT.to_dict()
    # the same run again with the physics fields at their defaults written out: identical
    again = Experiment(replace(SHORT, plant="kinematic", physics_substeps=1, servo_frequency=20.0), panda).run()
    np.testing.assert_array_equal(r.q, again.q)
    np.testing.assert_array_equal(r.p, again.p)


def test_mujoco_plant_reads_the_simulated_arm(panda):
    cfg = replace(SHORT, plant="mujoco")
    ex = Experiment(cfg, panda)
    sc = ex.plant.scene
    assert sc.model.njnt == 7  # the fingers (locked) are not joints of the simulated arm
    assert sc.srdf is not None and sc.srdf.endswith("panda.srdf")
    np.testing.assert_array_equal(sc.effort, [87, 87, 87, 87, 12, 12, 12])
    r = ex.run()
    s = r.summary()
    assert r.status == "done"
    # q is the simulated arm's, not the integrated command: the two differ, by the servo error
    assert not np.array_equal(r.q[1:], r.q[:-1] + cfg.dt * r.qdot[:-1])
    np.testing.assert_array_equal(r.q[-1], ex.plant.data.qpos[sc.qpos_adr])
    assert 0.0 < s["servo_error_rad"] < 1e-3
    assert 0.0 < s["max_torque_ratio"] < 1.0
    assert s["contacts"] == 0 and s["velocity_clamp_steps"] == 0
    assert s["plant"] == "mujoco" and s["config"]["plant"] == "mujoco"


@pytest.mark.parametrize("model", ["sptc-an-foznn", "qp"])
def test_mujoco_panda_heart_tracks(panda, model):
    """The whole §5 preset (T = 10 s, dt = 1e-4) on the MuJoCo Panda. Measured here (app.study_physics):
    SPTC-AN-FOZNN 1.16e-4 m (kinematic plant 1.10e-4), qp 1.01e-5 m (kinematic 3.3e-6); the tolerance is
    the paper's "~1e-4 m" at 1.5e-4 (app.study_physics.C4_TOLERANCE)."""
    from app.study_physics import C4_TOLERANCE

    s = Experiment(ExperimentConfig(plant="mujoco").for_model(model), panda).run().summary()
    assert s["status"] == "done", s["message"]
    assert s["max_tracking_error_m"] < C4_TOLERANCE
    assert s["max_joint_limit_violation_rad"] == 0.0
    assert s["contacts"] == 0


def test_unstable_simulation_stops_with_a_message_never_nan(panda, monkeypatch):
    """A simulation that blows up (here: a NaN velocity injected at control step 50, as an unstable
    contact or gain would leave): MuJoCo's bad-acceleration reset is caught, the run stops as diverged
    with the plant's message, and the recorded rows stay finite."""
    real, calls = mujoco.mj_step, [0]

    def unstable(m, d, nstep=1):
        calls[0] += 1
        if calls[0] == 50:
            d.qvel[:] = np.nan
        real(m, d, nstep)

    monkeypatch.setattr(mujoco, "mj_step", unstable)
    r = Experiment(replace(SHORT, plant="mujoco", duration=0.02), panda).run()
    assert r.status == "diverged"
    assert r.message.startswith("the physics simulation diverged at t = 0.005 s"), r.message
    v = r.valid
    assert v.sum() == 50  # rows 0..49: the step that blew up is not recorded as a state
    assert np.all(np.isfinite(r.q[v])) and np.all(np.isfinite(r.p[v]))
    s = r.summary()
    assert s["diverged"] and math.isfinite(s["servo_error_rad"]) and math.isfinite(s["max_tracking_error_m"])


def test_unknown_obstacle_is_hit(panda):
    """scene_obstacles: in the physics scene only, unknown to the TVQP: the arm hits it (contacts)."""
    cfg = ExperimentConfig(plant="mujoco", duration=2.0, scene_obstacles=ELBOW_OBSTACLE)
    s = Experiment(cfg, panda).run().summary()
    assert s["contacts_obstacle"] > 0
    assert s["contacts_self"] == 0
    assert s["config"]["scene_obstacles"] == ELBOW_OBSTACLE


def _obstacles_built() -> bool:
    try:
        ExperimentConfig(obstacles=ELBOW_OBSTACLE).validate()
    except ValueError:
        return False
    return True


@pytest.mark.skipif(not _obstacles_built(), reason="the obstacle rows of the TVQP (branch tasks, guard "
                    "UNBUILT-OBSTACLES) are not merged: ExperimentConfig(obstacles=...).validate() raises")
def test_known_obstacle_is_not_hit(panda):
    """obstacles: in the TVQP and in the scene: the velocity damper keeps the arm off it."""
    cfg = ExperimentConfig(plant="mujoco", duration=2.0, obstacles=ELBOW_OBSTACLE)
    s = Experiment(cfg, panda).run().summary()
    assert s["contacts_obstacle"] == 0, s


@pytest.mark.parametrize("field, value, match", [
    ("physics_substeps", 0, r"physics_substeps must be an integer in \[1, 1000\]"),
    ("physics_substeps", 1001, r"physics_substeps must be an integer in \[1, 1000\]"),
    ("physics_substeps", 1.5, r"physics_substeps must be an integer"),
    ("servo_frequency", 0.0, r"servo_frequency must be a number in \[0.1, 1000\] Hz"),
    ("servo_frequency", float("nan"), r"servo_frequency"),
    ("scene_obstacles", "0,0,0,0.1", r"obstacle 1 .* contains the robot's base"),
    ("scene_obstacles", "1,2,3", r"obstacles: obstacle 1 position and radius needs 4"),
])
def test_bad_physics_fields(field, value, match):
    with pytest.raises(ValueError, match=match):
        replace(ExperimentConfig(plant="mujoco"), **{field: value}).validate()


def test_timestep_out_of_range():
    with pytest.raises(ValueError, match=r"physics_substeps: MuJoCo's timestep .* outside \[1e-06, 0.005\] s; "
                                         r"choose physics_substeps in \[2, 1000\]"):
        ExperimentConfig(plant="mujoco", dt=1e-2, duration=1.0).validate()
    with pytest.raises(ValueError, match=r"outside \[1e-06, 0.005\]"):
        ExperimentConfig(plant="mujoco", dt=1e-4, physics_substeps=1000).validate()
    ExperimentConfig(plant="kinematic", dt=1e-2, duration=1.0).validate()  # the kinematic plant has no timestep


ARM = """\
<robot name="two">
  <link name="base"/>
  <link name="l1">{inertial}
    <collision><geometry><mesh filename="{mesh}"/></geometry></collision>
  </link>
  <link name="l2">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.02" length="0.3"/></geometry></collision>
  </link>
  <link name="l3">
    <inertial><mass value="0.3"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.1 0 0"/><geometry><box size="0.2 0.03 0.03"/></geometry></collision>
  </link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="10" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="2"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="5" velocity="2"/></joint>
  <joint name="jt" type="fixed"><parent link="l3"/><child link="tip"/><origin xyz="0.2 0 0"/></joint>
</robot>
"""
INERTIAL = '<inertial><mass value="1"/><inertia ixx="1e-2" iyy="1e-2" izz="1e-2" ixy="0" ixz="0" iyz="0"/></inertial>'


def _urdf(tmp_path, inertial: str, mesh: str) -> str:
    p = tmp_path / "two.urdf"
    p.write_text(ARM.format(inertial=inertial, mesh=mesh))
    return str(p)


def test_urdf_without_inertia_is_refused(tmp_path):
    from robots.plant.scene import build_scene

    (tmp_path / "ok.stl").write_bytes(b"")
    urdf = _urdf(tmp_path, "", "missing.stl")
    from robots.loading import load_urdf

    robot = load_urdf(urdf, "tip")
    with pytest.raises(ValueError, match=r"links without <inertial> on the moving arm \(l1\)"):
        build_scene(robot)


def test_unreadable_mesh_falls_back_to_a_sphere_naming_the_file(tmp_path):
    from robots.loading import load_urdf
    from robots.plant.scene import FALLBACK_RADIUS, build_scene

    (tmp_path / "broken.stl").write_bytes(b"not an stl")
    for mesh in ("missing.stl", "broken.stl", "visual.dae"):
        urdf = _urdf(tmp_path, INERTIAL, mesh)
        sc = build_scene(load_urdf(urdf, "tip"))
        assert len(sc.warnings) == 1 and mesh in sc.warnings[0], sc.warnings
        assert f"a sphere of radius {FALLBACK_RADIUS} m" in sc.warnings[0]
        assert sc.model.nmesh == 0 and sc.srdf is None


def test_urdf_arm_runs_on_the_mujoco_plant(tmp_path):
    urdf = _urdf(tmp_path, INERTIAL, "missing.stl")
    cfg = ExperimentConfig(urdf=urdf, ee_frame="tip", plant="mujoco", duration=0.2, model="qp",
                           heart_scale=0.01)
    ex = Experiment(cfg)
    assert any("missing.stl" in w for w in ex.warnings)
    s = ex.run().summary()
    assert s["status"] == "done", s["message"]
    assert s["self_collision_filter"] == "adjacency"


def test_locked_joint_stays_locked_at_its_value():
    """A locked Panda finger at 0.03 m: no joint in MuJoCo, its body moved by 0.03 m along the axis."""
    cfg = ExperimentConfig(locked="panda_finger_joint1=0.03", plant="mujoco", duration=0.01)
    ex = Experiment(cfg)
    m, d = ex.plant.model, ex.plant.data
    assert m.njnt == 7
    left, hand = d.xpos[m.body("panda_leftfinger").id], d.xpos[m.body("panda_hand").id]
    right = d.xpos[m.body("panda_rightfinger").id]
    assert abs(np.linalg.norm(left - hand) - math.hypot(0.0584, 0.03)) < 1e-3
    assert abs(np.linalg.norm(right - hand) - 0.0584) < 1e-3  # finger 2 at locked_value 0


def test_headless_cli_plant_flag(capsys):
    import json

    from app.headless import main

    assert main(["--plant", "mujoco", "--duration", "0.02", "--physics-substeps", "2", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["status"] == "done" and s["plant"] == "mujoco" and s["physics_substeps"] == 2
    assert s["physics_timestep_s"] == pytest.approx(5e-5)


def test_sweep_rows_carry_the_plant_columns(tmp_path):
    """A sweep with a plant axis: the plant's summary keys are columns, also when the first row is kinematic."""
    from app.sweep.engine import run_task
    from app.sweep.store import ResultStore
    from robots.plant import SUMMARY_KEYS

    spec = {"axes": {"plant": ["kinematic", "mujoco"]}, "fixed": {"duration": 0.02, "model": "qp"}, "scenario": None}
    with ResultStore(tmp_path, spec) as store:
        for plant in ("kinematic", "mujoco"):
            store.add(run_task(ExperimentConfig(plant=plant, duration=0.02, model="qp").to_dict()))
    header = (tmp_path / "results.csv").read_text().splitlines()[0].split(",")
    assert set(SUMMARY_KEYS) <= set(header)
    rows = store.rows
    assert [r["status"] for r in rows] == ["done", "done"]
    assert rows[0].get("servo_error_rad") is None and rows[1]["servo_error_rad"] > 0


@pytest.mark.parametrize("model", ["sptc-an-foznn", "qp"])
def test_mujoco_plant_fused_and_reference_paths_agree(panda, model):
    """The fused step (FusedLoop.run_plant) and the reference step (robots.reference) drive the same plant
    the same way: the same trajectory, bit for bit."""
    cfg = ExperimentConfig(plant="mujoco", duration=0.05, model=model)
    a, b = Experiment(cfg, panda).run(), Experiment(cfg, panda, fused=False).run()
    assert a.status == b.status == "done"
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.p, b.p)


def test_mujoco_plant_with_rk4(panda):
    s = Experiment(ExperimentConfig(plant="mujoco", duration=0.05, integrator="rk4"), panda).run().summary()
    assert s["status"] == "done" and s["max_tracking_error_m"] < 1e-4


def test_scene_obstacles_on_the_kinematic_plant_warn(panda):
    ex = Experiment(replace(SHORT, scene_obstacles=ELBOW_OBSTACLE), panda)
    assert ex.plant is None and any("no effect on the kinematic plant" in w for w in ex.warnings)
