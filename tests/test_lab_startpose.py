"""The lab's start pose and an uploaded URDF's arm joints (app.lab.startpose; issue 22 part 5), no browser."""

from __future__ import annotations

import math

import numpy as np
import pytest

viser = pytest.importorskip("viser")

from app.lab import Lab  # noqa: E402
from robots.control import ExperimentConfig  # noqa: E402
from robots.loading import load_robot  # noqa: E402
from tests.conftest import free_port  # noqa: E402


class FakeClock:
    def __init__(self, t: float = 1000.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


@pytest.fixture()
def lab(monkeypatch):
    monkeypatch.setenv("TVQP_OFFLINE", "1")
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    lab = Lab(server, ExperimentConfig(model="qp", duration=1.0, dt=1e-3), ["qp"], clock=FakeClock(),
              background_load=False, playing=False)
    yield lab
    server.stop()


def _apply(lab: Lab) -> None:
    lab.session._dirty_at = -1e9
    lab.session.clock.t += 0.1
    lab.update()


def test_a_slider_per_arm_joint_moves_the_start_and_the_path(lab):
    _apply(lab)
    sp, exp = lab.startpose, lab.runs[0].exp
    assert len(sp.sliders) == exp.n == 7
    assert sp.bounds == [(float(a), float(b)) for a, b in zip(exp.q_lower, exp.q_upper, strict=True)]
    assert np.allclose([h.value for h in sp.sliders], exp.q0)
    p0, w0 = exp.p0.copy(), exp.path.at(0.0)[0].copy()
    run_id = lab.run_id
    sp.sliders[0].value = float(exp.q0[0]) + 0.3
    _apply(lab)
    new = lab.runs[0].exp
    assert lab.run_id > run_id and new.q0[0] == pytest.approx(exp.q0[0] + 0.3, abs=1e-6)
    assert np.linalg.norm(new.p0 - p0) > 0.01  # the end effector moved ...
    assert np.allclose(new.path.at(0.0)[0], new.p0, atol=1e-9)  # ... and the path starts there
    assert not np.allclose(new.path.at(0.0)[0], w0)
    # guarded: NaN, inf and beyond the joint's limit are refused (and reverted)
    refused, hi = lab.controls.guard.count, sp.bounds[1][1]
    for bad in (math.nan, math.inf, hi + 0.5):
        sp.sliders[1].value = bad
    assert lab.controls.guard.count == refused + 3 and sp.sliders[1].value == pytest.approx(new.q0[1])
    # Home pose: q0 none again
    sp.on_change(None)
    _apply(lab)
    assert lab.config.q0 is None and np.allclose(lab.runs[0].exp.q0, exp.q0)
    # another arm: its own sliders, from its home pose (the pose is kept for its own arm only)
    sp.sliders[0].value = float(exp.q0[0]) + 0.2
    lab.controls.handles["robot"].value = "ur5"
    _apply(lab)
    assert lab.session.robot.name.lower().startswith("ur5") and lab.config.q0 is None
    assert len(sp.sliders) == lab.runs[0].exp.n == 6


def test_uploaded_urdf_arm_joints_and_locked(lab):
    kinova = load_robot("kinova")
    with open(kinova.urdf_path, "rb") as fh:
        content = fh.read()
    assert lab.upload_urdf("kinova.urdf", content, "j2s6s200_end_effector")
    _apply(lab)
    names = lab.session.robot.joint_names
    assert lab.tx_arm_joints.value == ",".join(names) and not lab.tx_arm_joints.disabled
    assert lab.base_config.arm_joints is None  # showing the arm did not change it
    # the last arm joint locked at 0.5 rad: a 5-joint arm
    lab.tx_locked.value = f"{names[-1]}=0.5"
    lab.tx_arm_joints.value = ",".join(names[:-1])
    _apply(lab)
    assert lab.session.robot.nv == 5 and lab.config.arm_joints == ",".join(names[:-1])
    assert len(lab.startpose.sliders) == 5
    lab.use_shipped_arm()
    _apply(lab)
    assert lab.config.urdf is None and lab.config.arm_joints is None and lab.tx_arm_joints.disabled
