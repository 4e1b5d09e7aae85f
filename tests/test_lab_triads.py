"""app.lab.triads: the target orientation a triad shows and the angle between the two triads."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from app.lab.triads import orientation_angle, target_rotation, wxyz


def test_orientation_angle_and_quaternion():
    R = pin.rpy.rpyToMatrix(0.1, -0.2, 0.3)
    Rz = pin.rpy.rpyToMatrix(0.0, 0.0, 0.25)
    assert orientation_angle(R, R) == pytest.approx(0.0, abs=1e-12)
    assert orientation_angle(R, Rz @ R) == pytest.approx(0.25, abs=1e-12)
    w, x, y, z = wxyz(Rz)
    assert (w, z) == pytest.approx((np.cos(0.125), np.sin(0.125))) and abs(x) + abs(y) < 1e-12


def test_target_rotation_pose_task_or_start_orientation():
    from robots.loading import load_robot

    panda = load_robot("panda", offline=True)
    q0 = panda.q_home
    exp = SimpleNamespace(kqp=SimpleNamespace(), robot=panda, q0=q0)
    assert np.allclose(target_rotation(exp), panda.ee_pose(q0).rotation)  # position track: R(q₀)
    Rd = pin.rpy.rpyToMatrix(0.3, 0.0, 0.0)
    pose = SimpleNamespace(kqp=SimpleNamespace(_v={"Rd": Rd}, layout=SimpleNamespace(pose=True)), robot=panda, q0=q0)
    assert np.array_equal(target_rotation(pose), Rd)  # the pose task's R_d(t)
