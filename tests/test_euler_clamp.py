"""The overshoot-free Euler clamp (``euler_clamp``): an improvement beyond the paper, off by default."""

import numpy as np
import pytest

from robots.control import Experiment, ExperimentConfig
from solvers import WhiteNoise, paper_eq25, simulate


def test_clamp_is_off_by_default():
    """Default runs are the literal model: identical to euler_clamp=False, different from the clamp."""
    P = paper_eq25()
    kw = dict(model="sptc-an-foznn", t_end=1.5, noise=WhiteNoise(0.5), seed=0)
    default = simulate(P, **kw)
    np.testing.assert_array_equal(default.y, simulate(P, euler_clamp=False, **kw).y)
    assert np.abs(default.y - simulate(P, euler_clamp=True, **kw).y).max() > 1e-4


def test_clamp_changes_nothing_for_models_without_overshoot():
    # ZNN with γ·dt = 2e-3 never overshoots: the clamp must leave the run bit-identical.
    P = paper_eq25()
    a = simulate(P, model="znn", t_end=1.0)
    b = simulate(P, model="znn", t_end=1.0, euler_clamp=True)
    np.testing.assert_array_equal(a.y, b.y)


def test_clamp_lowers_the_noisy_residual_after_tc():
    # measured: white noise 0.5, median ‖ε‖ over (t_c, T]: literal 1.36e-3, clamped 7.6e-4
    P = paper_eq25()
    lit = simulate(P, model="sptc-an-foznn", t_end=3.0, noise=WhiteNoise(0.5), seed=0)
    clp = simulate(P, model="sptc-an-foznn", t_end=3.0, noise=WhiteNoise(0.5), seed=0, euler_clamp=True)
    after = lit.t > 1.0
    assert np.median(clp.residual[after]) < 0.8 * np.median(lit.residual[after])


@pytest.mark.parametrize("path", ["heart", "lissajous"])
def test_clamp_keeps_the_paper_preset_robot_run_finite(monkeypatch, path):
    # At dt = 1e-3 the literal model diverges right after t_c = 0.01 s at the §5 preset; the clamp finishes.
    monkeypatch.setenv("TVQP_OFFLINE", "1")
    lit = Experiment(ExperimentConfig(path=path, duration=0.5, period=10.0, dt=1e-3))
    lit.step_many(500)
    assert lit.status == "diverged"
    assert np.all(np.isfinite(lit.q))
    ex = Experiment(ExperimentConfig(path=path, duration=0.5, period=10.0, dt=1e-3, euler_clamp=True))
    ex.step_many(500)
    assert ex.status == "done"
    assert np.linalg.norm(ex.tracking_error) < 5e-3  # measured ≈ 1–2 mm
