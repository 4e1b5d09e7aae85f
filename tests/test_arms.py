"""Your own arm (issue 15): any fixed-base serial URDF, continuous joints (nq ≠ nv), bad inputs, and
every fixed-base serial arm of example-robot-data on the heart path with qp and SPTC-AN-FOZNN."""

from __future__ import annotations

import collections
import glob
import importlib.metadata
import json
import math
import os

import numpy as np
import pinocchio as pin
import pytest

from app.headless import main as headless
from robots import arms
from robots.control import Experiment, ExperimentConfig
from robots.loading import SPECS, load_arm, load_robot, load_urdf

SHARE = str(importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share"))
ERD = os.path.join(SHARE, "example-robot-data", "robots")
KINOVA = os.path.join(ERD, "kinova_description", "robots", "kinova.urdf")
KINOVA_EE = "j2s6s200_end_effector"

# example-robot-data URDFs of fixed-base serial chains that are not registry entries of their own:
# the same arm as a registry entry (run below with that entry's end effector and home pose), or why not
VARIANTS = {
    "ur_description/urdf/ur3_joint_limited_robot.urdf": "ur3",
    "ur_description/urdf/ur3_gripper.urdf": "ur3",
    "ur_description/urdf/ur5_joint_limited_robot.urdf": "ur5",
    "ur_description/urdf/ur5_gripper.urdf": "ur5",
    "ur_description/urdf/ur10_joint_limited_robot.urdf": "ur10",
}
NOT_ARMS = {"hextilt_description/urdf/hextilt_flying_arm_5.urdf":
            "an arm under a drone: example-robot-data loads it on a free-flyer base"}


@pytest.fixture(autouse=True)
def offline_env(monkeypatch):
    monkeypatch.setenv("TVQP_OFFLINE", "1")


def _serial_fixed_base_urdfs() -> list[str]:
    """Every URDF of the wheel that Pinocchio parses as a fixed-base chain without branches, ≥ 3 joints."""
    out = []
    for f in sorted(glob.glob(os.path.join(ERD, "*", "*", "*.urdf"))):
        try:
            m = pin.buildModelFromUrdf(f)
        except ValueError:
            continue  # ur3.urdf: no robot name (does not parse)
        kids = collections.Counter(m.parents[j] for j in range(1, m.njoints))
        free = any("FreeFlyer" in m.joints[j].shortname() or "Planar" in m.joints[j].shortname()
                   for j in range(1, m.njoints))
        if m.njoints - 1 >= 3 and not free and max(kids.values()) == 1:
            out.append(os.path.relpath(f, ERD))
    return out


def test_registry_covers_every_serial_fixed_base_arm_of_the_wheel():
    registry = {SPECS[n].offline_urdf.removeprefix("robots/") for n in SPECS
                if SPECS[n].offline_base == "example-robot-data"}
    found = _serial_fixed_base_urdfs()
    assert len(found) >= 15
    missing = [f for f in found if f not in registry and f not in VARIANTS and f not in NOT_ARMS]
    assert missing == []
    assert "panda_description/urdf/panda.urdf" in registry  # branched (two fingers), locked


def test_shipped_arms_load_with_their_joint_kinds():
    kinova = load_robot("kinova")
    assert (kinova.nq, kinova.nv) == (9, 6)
    assert kinova.joint_kinds == ("continuous", "revolute", "revolute", "continuous", "revolute", "continuous")
    assert np.all(np.isinf(kinova.q_lower[[0, 3, 5]])) and np.all(np.isfinite(kinova.q_lower[[1, 2, 4]]))
    assert np.allclose(kinova.v_max, [0.6283185307, 0.6283185307, 0.6283185307, 0.837758041, 0.837758041,
                                      0.837758041])
    so100 = load_robot("so100")  # the jaw (its joint named like its link) is locked: 5 arm joints
    assert so100.nv == 5 and "gripper" not in so100.joint_names
    z1 = load_robot("z1")
    assert z1.joint_names == [f"joint{i}" for i in range(1, 7)]  # jointGripper is off the chain: locked
    for name in SPECS:
        r = load_robot(name)
        assert r.nv >= 3 and np.all((r.q_lower < r.q_home) & (r.q_home < r.q_upper))


def test_urdf_loads_like_the_registry_entry():
    a = load_robot("kinova")
    b = load_urdf(KINOVA, KINOVA_EE)
    assert b.joint_names == a.joint_names and b.nq == a.nq and b.nv == a.nv
    q = a.q_home + 0.3
    assert np.array_equal(a.fk(q), b.fk(q))
    assert b.source == f"URDF {KINOVA}"


def test_configuration_of_continuous_joints_and_meshes_agree_with_pinocchio():
    r = load_robot("kinova")
    q = np.array([2.5, 1.3, 1.1, -2.9, 2.0, 4.0])  # beyond ±π on continuous joints: an angle, unwrapped
    c = r.configuration(q)
    assert c.shape == (9,)
    assert np.allclose(c[[0, 1]], [math.cos(2.5), math.sin(2.5)]) and c[2] == 1.3
    # yourdfpy takes the continuous joint's angle: its forward kinematics agrees with Pinocchio's
    r.urdf.update_cfg(r.urdf_cfg(q))
    T = r.urdf.get_transform("j2s6s200_end_effector", r.urdf.base_link)
    assert np.allclose(T[:3, 3], r.fk(q), atol=1e-9)


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _chain_urdf(joint_type="revolute", n=3, base=""):
    links = "".join(f'<link name="l{i}"/>' for i in range(n + 1))
    joints = "".join(
        f'<joint name="j{i}" type="{joint_type}"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<origin xyz="0 0 0.3"/><axis xyz="{"0 1 0" if i else "0 0 1"}"/>'
        f'<limit lower="-2" upper="2" velocity="1.5" effort="1"/></joint>' for i in range(n))
    return f'<robot name="chain">{base}{links}{joints}</robot>'


def test_bad_urdfs_get_errors_naming_the_file_and_the_problem(tmp_path):
    bad = _write(tmp_path, "broken.urdf", "<robot name='x'><link name='a'/><joint")
    with pytest.raises(ValueError, match=r"broken\.urdf: not valid XML"):
        load_urdf(bad, "a")
    with pytest.raises(ValueError, match="no such file"):
        load_urdf(str(tmp_path / "none.urdf"), "a")
    floating = _write(tmp_path, "floating.urdf", _chain_urdf(base='<link name="world"/><joint name="fb" '
                      'type="floating"><parent link="world"/><child link="l0"/></joint>'))
    with pytest.raises(ValueError, match=r"floating\.urdf: joint 'fb' is floating: a floating or planar base"):
        load_urdf(floating, "l3")
    ok = _write(tmp_path, "chain.urdf", _chain_urdf())
    with pytest.raises(ValueError, match=r"ee_frame 'tip' is not a frame of .*chain\.urdf; its frames: .*l3"):
        load_urdf(ok, "tip")
    two = _write(tmp_path, "two.urdf", _chain_urdf(n=2))
    with pytest.raises(ValueError, match=r"two\.urdf: the chain to 'l2' has 2 DOF \(j0, j1\); the position task "
                                         r"needs at least 3"):
        load_urdf(two, "l2")
    with pytest.raises(ValueError, match="arm_joints: joint 'j2' does not move the end-effector frame 'l2'"):
        load_urdf(ok, "l2", arm_joints=("j0", "j1", "j2"))
    with pytest.raises(ValueError, match="list each joint once, root to tip: j0, j1, j2"):
        load_urdf(ok, "l3", arm_joints=("j1", "j0", "j2"))
    with pytest.raises(ValueError, match=r"locked: .* has no joint\(s\) \['jx'\]"):
        load_urdf(ok, "l3", locked={"jx": 0.0})
    r = load_urdf(ok, "l3")
    assert r.joint_names == ["j0", "j1", "j2"] and np.array_equal(r.v_max, [1.5, 1.5, 1.5])


def test_bad_start_poses_are_refused_with_the_numbers():
    base = dict(robot="kinova", duration=0.01, dt=1e-4, offline=True)
    with pytest.raises(ValueError, match=r"q0 has 3 values, the arm kinova has 6 joints \(j2s6s200_joint_1"):
        Experiment(ExperimentConfig(**base, q0="0,1,2"))
    with pytest.raises(ValueError, match=r"joint 2 \(j2s6s200_joint_2\) q0 = 0\.0° outside \[47\.0°, 313\.0°\]"):
        Experiment(ExperimentConfig(**base, q0="0,0,1,0,1,0"))
    with pytest.raises(ValueError, match=r"q0: item 2 \('x'\) is not a number"):
        Experiment(ExperimentConfig(**base, q0="0,x,1,0,1,0"))
    # a straight finger is singular: refused, with σ_min
    with pytest.raises(ValueError, match=r"the start pose is singular: σ_min\(J\(q0\)\) = [0-9.e-]+ m/rad < "
                                         r"0\.001 m/rad"):
        Experiment(ExperimentConfig(robot="finger-edu", q0="0,0,0", duration=0.01, offline=True))
    # a continuous joint may start anywhere
    ex = Experiment(ExperimentConfig(**base, q0="4,1.3,1.1,-4,2,7"))
    assert np.allclose(ex.q_config[:2], [math.cos(4), math.sin(4)])


def test_urdf_config_needs_an_ee_frame():
    with pytest.raises(ValueError, match="ee_frame: give the end-effector frame of urdf"):
        ExperimentConfig(urdf=KINOVA).validate()


def test_continuous_joints_get_the_velocity_bound_only_and_q_advances_by_pin_integrate():
    cfg = ExperimentConfig(robot="kinova", model="qp", duration=1.0, period=5.0, dt=1e-3, offline=True)
    ex = Experiment(cfg)
    assert ex._fused is not None  # nq ≠ nv: the fused path too (issue 23; tests/test_fused_nqnv.py)
    assert np.all(ex.kqp.xi1[[0, 3, 5]] == -np.inf) and np.all(ex.kqp.xi2[[0, 3, 5]] == np.inf)
    for q in ([-50.0, 1.3, 1.1, 50.0, 2.0, 0.0], [3.0, 1.3, 1.1, -3.0, 2.0, 1e3]):
        lo, hi, _, _ = ex.kqp.velocity_bounds(q, np.ones(6))
        assert np.all(lo[[0, 3, 5]] == -0.65) and np.all(hi[[0, 3, 5]] == 0.65)
    res = ex.run()
    assert res.status == "done"
    q = ex.q
    assert np.abs(q[[0, 3, 5]] - ex.q0[[0, 3, 5]]).max() > 1e-3  # the continuous joints moved
    # Pinocchio's configuration went by pin.integrate; it is the configuration of the angles (to rounding)
    assert np.allclose(ex.q_config, ex.robot.configuration(q), atol=1e-12, rtol=0)
    assert ex.q_config is not ex.q
    # and the end effector it gives is the recorded one
    assert np.allclose(ex.robot.fk(res.q[-1]), res.p[-1], atol=1e-12)


def test_qdot_max_urdf_takes_each_joints_velocity_limit():
    r = load_robot("kinova")
    ex = Experiment(ExperimentConfig(robot="kinova", qdot_max="urdf", duration=0.01, offline=True), r)
    assert np.array_equal(ex.kqp.vmax, r.v_max) and np.array_equal(ex.kqp.vmin, -r.v_max)
    ex = Experiment(ExperimentConfig(robot="kinova", duration=0.01, offline=True), r)
    assert np.all(ex.kqp.vmax == 0.65)


def test_nq_equal_nv_arms_stay_on_the_fused_path_and_agree_with_the_reference_path():
    cfg = ExperimentConfig(robot="xarm7", model="sptc-an-foznn", duration=0.05, period=10.0, dt=1e-4, offline=True)
    r = load_robot("xarm7")
    fused, ref = Experiment(cfg, r), Experiment(cfg, r, fused=False)
    assert fused._fused is not None and ref._fused is None
    a, b = fused.run(), ref.run()
    assert a.status == b.status == "done"
    assert np.array_equal(a.q, b.q) and np.array_equal(a.p, b.p)


def test_preloaded_robot_must_match_the_config():
    with pytest.raises(ValueError, match="preloaded robot"):
        Experiment(ExperimentConfig(robot="ur3", offline=True), load_robot("ur10"))


def test_arm_joints_and_locked_on_a_shipped_arm():
    cfg = ExperimentConfig(robot="xarm7", arm_joints="joint1,joint2,joint3,joint4,joint5,joint6",
                           locked="joint7=0.5", offline=True, duration=0.01)
    r = load_arm(cfg)
    assert r.nv == 6 and r.locked == {"joint7": 0.5}
    full = load_robot("xarm7")
    q = r.q_home
    assert np.allclose(r.fk(q), full.fk(np.append(q, 0.5)), atol=1e-12)  # joint 7 locked at 0.5 rad
    Experiment(cfg, r)  # its key matches


# --- must show: every fixed-base serial arm of example-robot-data, 1 s of the heart, qp and SPTC-AN-FOZNN
def _arm_cases():
    cases = [(name, None) for name in SPECS if SPECS[name].offline_base == "example-robot-data"]
    cases += [(SPECS[v].name, f) for f, v in VARIANTS.items()]
    return cases


HEART_ERRORS: dict = {}  # (arm, model) → max tracking error [m] (printed for the README table)


@pytest.mark.parametrize("model", ["qp", "sptc-an-foznn"])
@pytest.mark.parametrize(("name", "variant"), _arm_cases(), ids=lambda v: v if isinstance(v, str) else "")
def test_every_arm_tracks_one_second_of_the_heart(name, variant, model):
    base = dict(model=model, path="heart", duration=1.0, period=10.0, dt=1e-4, offline=True)
    if variant is None:
        cfg = ExperimentConfig(robot=name, **base)
    else:
        spec = SPECS[name]
        q0 = ",".join(repr(float(v)) for v in load_robot(name).q_home)
        cfg = ExperimentConfig(urdf=os.path.join(ERD, variant), ee_frame=spec.ee_frame, q0=q0, **base)
    res = Experiment(cfg).run()
    s = res.summary()
    assert s["status"] == "done", s["message"]
    assert s["max_joint_limit_violation_rad"] == 0.0
    assert not s["qdot_bound_exceeded"]
    bound = 2e-6 if model == "qp" else 2e-4  # qp: exact per step; the network: its t_c transient
    assert s["max_tracking_error_m"] < bound
    HEART_ERRORS[(variant or name, model)] = s["max_tracking_error_m"]
    print(json.dumps({"arm": variant or name, "model": model, "max_err_m": s["max_tracking_error_m"],
                      "rms_err_m": s["rms_tracking_error_m"], "min_sigma": s["min_sigma_min_J"]}))


def test_headless_runs_a_urdf_from_the_wheel(capsys):
    code = headless(["--headless", "--urdf", KINOVA, "--ee-frame", KINOVA_EE, "--duration", "0.2", "--period", "10",
                     "--json"][1:])
    out = json.loads(capsys.readouterr().out)
    assert code == 0, out
    assert out["status"] == "done" and out["robot_source"] == f"URDF {KINOVA}"
    assert out["config"]["urdf"] == KINOVA and out["max_joint_limit_violation_rad"] == 0.0


def test_robot_list(capsys):
    assert headless(["--robot", "list"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert len(lines) == 1 + len(SPECS)
    kinova = next(ln for ln in lines if ln.startswith("kinova"))
    assert "6 (nq 9)" in kinova and "3 continuous" in kinova and KINOVA_EE in kinova and kinova.endswith(KINOVA)


def test_default_pose_is_the_urdf_zero_moved_inside_the_limits():
    r = load_robot("kinova")
    lo, hi = r.q_lower, r.q_upper
    expected = [0.0, lo[1] + 0.1 * (hi[1] - lo[1]), lo[2] + 0.1 * (hi[2] - lo[2]), 0.0,
                lo[4] + 0.1 * (hi[4] - lo[4]), 0.0]  # joints 2, 3, 5 have 0 below their range
    assert np.allclose(r.q_home, expected, atol=1e-15)
    x = load_robot("xarm7")
    assert x.q_home[3] == pytest.approx(x.q_lower[3] + 0.1 * (x.q_upper[3] - x.q_lower[3]))  # joint 4: [−0.19, 3.93]
    assert np.count_nonzero(x.q_home) == 1
    assert arms.default_pose(list(x.joints)).tolist() == x.q_home.tolist()
