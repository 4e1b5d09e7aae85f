"""The fused step on an arm with continuous joints (nq ≠ nv, issue 23 part 5): the Kinova Jaco 2 (joints 1,
4, 6 continuous, nq = 9, nv = 6) takes the fused path, and its trajectory is the reference path's bit for
bit, Pinocchio's configuration included (robots.joint_config is pin.integrate's arithmetic)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robots import fused as F
from robots.control import Experiment, ExperimentConfig
from robots.joint_config import config_map, config_of, integrate_config
from robots.loading import load_robot


@pytest.fixture(scope="module")
def kinova():
    return load_robot("kinova", offline=True)


def test_integrate_config_is_pin_integrate_bit_for_bit(kinova):
    """The compiled update of Pinocchio's configuration against pin.integrate, on random states and
    commands (large ones too: an angle step beyond π)."""
    model, n = kinova.model, kinova.nv
    ls = np.zeros(F.loop_size(n))
    b = F.loop_blocks(n)
    q, u, qc, qmap = (ls[b[k][0]:b[k][0] + b[k][1]] for k in ("q", "u", "qc", "qmap"))
    qmap[:] = config_map(kinova.joints)
    rng = np.random.default_rng(3)
    for scale in (1e-4, 1e-2, 1.0, 5.0):
        for _ in range(50):
            angles = rng.uniform(-7.0, 7.0, n)
            qc[:model.nq] = kinova.configuration(angles)
            before = qc[:model.nq].copy()
            u[:] = rng.normal(0.0, 1.0, n)
            q[:] = angles + scale * u  # the update of q that apply_command made (q + dt·u)
            integrate_config(q, u, qc, qmap, scale)
            want = pin.integrate(model, before, scale * u)
            assert np.array_equal(qc[:model.nq], want)
    # config_of (after a plant set q) is robots.arms.configuration
    q[:] = rng.uniform(-7.0, 7.0, n)
    config_of(q, qc, qmap)
    assert np.array_equal(qc[:model.nq], kinova.configuration(q.copy()))


@pytest.mark.parametrize("model", ["qp", "sptc-an-foznn", "gnn"])
def test_kinova_fused_path_is_its_reference_path(kinova, model):
    cfg = ExperimentConfig(robot="kinova", model=model, duration=0.3, period=5.0, dt=1e-4, offline=True)
    a, b = Experiment(cfg, kinova), Experiment(cfg, kinova, fused=False)
    assert a._fused is not None and b._fused is None
    assert a.fused_check is not None and a.fused_check <= 1e-12
    ra, rb = a.run(), b.run()
    assert ra.status == rb.status == "done"
    assert np.array_equal(ra.q, rb.q) and np.array_equal(ra.p, rb.p)
    assert np.array_equal(ra.qdot, rb.qdot, equal_nan=True)
    assert np.array_equal(a.q_config, b.q_config)
    assert np.abs(ra.q[-1, [0, 3, 5]] - a.q0[[0, 3, 5]]).max() > 1e-3  # the continuous joints moved
    # Pinocchio's configuration is that of the joint coordinates, to rounding, and gives the recorded p
    assert np.allclose(a.q_config, kinova.configuration(a.q), atol=1e-12, rtol=0)
    assert np.allclose(kinova.fk(ra.q[-1]), ra.p[-1], atol=1e-12)


def test_kinova_fused_guard_and_reset(kinova):
    """The guard (ours) on, a second run after reset: still the reference path's trajectory."""
    cfg = ExperimentConfig(robot="kinova", model="sptc-an-foznn", duration=0.1, period=5.0, dt=1e-4, guard=True,
                           offline=True)
    a, b = Experiment(cfg, kinova), Experiment(cfg, kinova, fused=False)
    a.run()
    ra, rb = a.run(), b.run()  # run() resets first
    assert np.array_equal(ra.q, rb.q) and np.array_equal(a.q_config, b.q_config)


@pytest.mark.parametrize("integrator", ["rk4", "taylor-zhang"])
def test_kinova_multistage_and_multistep_integrators(kinova, integrator):
    """rk4's stage configurations integrate(qc, dt·Σ_j a_j x_j) (both paths), the multistep term: the
    fused path is the reference path, bit for bit."""
    cfg = ExperimentConfig(robot="kinova", model="sptc-an-foznn", duration=0.1, period=5.0, dt=1e-4,
                           integrator=integrator, offline=True)
    a, b = Experiment(cfg, kinova), Experiment(cfg, kinova, fused=False)
    assert a._fused is not None
    ra, rb = a.run(), b.run()
    assert ra.status == rb.status == "done"
    assert np.array_equal(ra.q, rb.q) and np.array_equal(a.q_config, b.q_config)
    assert np.allclose(a.q_config, kinova.configuration(a.q), atol=1e-12, rtol=0)


def test_kinova_fused_with_the_mujoco_plant_is_its_reference_path(kinova):
    """A plant sets q after each step: qc is then the configuration of q (config_of), as on the reference path."""
    pytest.importorskip("mujoco")
    cfg = ExperimentConfig(robot="kinova", model="qp", duration=0.05, period=5.0, dt=1e-3, plant="mujoco",
                           offline=True)
    a, b = Experiment(cfg, kinova), Experiment(cfg, kinova, fused=False)
    assert a._fused is not None and a.plant is not None
    ra, rb = a.run(), b.run()
    assert ra.status == rb.status == "done"
    assert np.array_equal(ra.q, rb.q) and np.array_equal(a.q_config, b.q_config)
    assert np.array_equal(a.q_config, kinova.configuration(a.q))
