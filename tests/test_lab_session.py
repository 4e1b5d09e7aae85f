"""The lab's session without a browser, a server or a thread: a fake clock drives the pacing.

Checks pacing to real time (no drift, the speed factor), lock-step of several models, single
step, reset, debouncing, a bad setting keeping the previous run, and a robot load that does not
stall the loop.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from app.lab.session import SAMPLES_PER_SECOND, Session
from robots.control import ExperimentConfig
from robots.loading import load_robot

FRAME = 1.0 / 30.0


class FakeClock:
    def __init__(self, t: float = 100.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", offline=True)


def make(panda, models=("qp",), clock=None, dt=1e-3, **cfg):
    state = {"cfg": ExperimentConfig(model=models[0], dt=dt, duration=5.0, **cfg), "models": list(models)}
    clock = clock or FakeClock()
    s = Session(lambda: (state["cfg"], state["models"]), clock=clock, loader=lambda name: panda,
                background_load=False, debounce=0.25)
    assert s.apply_settings(force=True)
    return s, state, clock


def frames(s: Session, clock: FakeClock, n: int, dt: float = FRAME) -> None:
    for _ in range(n):
        clock.t += dt
        s.advance()


def test_pacing_follows_the_clock_without_drift(panda):
    s, _, clock = make(panda)
    s.advance()  # the first frame only starts the clock
    frames(s, clock, 30)  # 1 s of wall time at 1×, dt = 1 ms → 1000 steps
    assert s.runs[0].exp.k == 1000
    assert s.sim_time == pytest.approx(1.0, abs=1e-9)
    s.post("set_speed", "0.25×")
    frames(s, clock, 150)  # 5 s of wall time at 0.25× → 1.25 s simulated
    assert s.sim_time == pytest.approx(2.25, abs=1e-3)
    assert s.rtf == pytest.approx(0.25, rel=0.05)  # smoothed over ~1 s
    # a frame gap longer than 0.1 s (a stall) is not caught up in a burst
    clock.t += 5.0
    s.advance()
    assert s.sim_time == pytest.approx(2.25 + 0.25 * 0.1, abs=2e-3)


def test_lock_step_of_several_models(panda):
    s, _, clock = make(panda, ("sptc-an-foznn", "znn", "qp"), dt=1e-4)
    s.advance()
    for _ in range(12):
        frames(s, clock, 1, dt=0.0123)
        ks = {r.exp.k for r in s.runs}
        assert len(ks) == 1, ks  # every run took the same steps
    assert all(r.active for r in s.runs)
    assert s.sim_time == pytest.approx(12 * 0.0123, abs=1e-4)
    # the history has one time axis for all runs, ~SAMPLES_PER_SECOND rows per second after the start
    v = s.history.view()
    assert np.all(np.diff(v["t"]) > 0) and v["residual"].shape[1] == 3
    assert np.all(np.isfinite(v["error"]))
    assert len(v["t"]) <= 50 + SAMPLES_PER_SECOND * s.sim_time + 12 + 2  # + one row at the end of each frame


def test_a_run_that_stops_leaves_the_others_in_lock_step(panda):
    # the literal SPTC-AN-FOZNN diverges two steps after t_c at dt = 1e-3 (REPRODUCTION.md §5)
    s, _, clock = make(panda, ("sptc-an-foznn", "qp", "qp"), dt=1e-3)
    s.advance()
    frames(s, clock, 15)
    first, others = s.runs[0], s.runs[1:]
    assert first.status == "diverged" and first.stopped_at == pytest.approx(0.012)
    assert len(others) == 1 and others[0].active  # a model listed twice runs once
    assert others[0].exp.t == pytest.approx(s.sim_time) and s.sim_time > first.stopped_at
    v = s.history.view()
    assert np.isnan(v["error"][-1, 0]) and np.all(np.isfinite(v["error"][-1, 1:]))


def test_single_step_and_reset(panda):
    s, _, clock = make(panda, ("znn", "qp"))
    s.post("pause")
    frames(s, clock, 5)
    assert s.sim_time == 0.0 and not s.playing
    s.post("single_step")
    frames(s, clock, 1)
    assert [r.exp.k for r in s.runs] == [1, 1]
    s.single_step(3)
    frames(s, clock, 3)
    assert [r.exp.k for r in s.runs] == [4, 4] and not s.playing
    run_id = s.run_id
    s.post("play")
    frames(s, clock, 10)
    assert s.sim_time > 0.2
    s.post("reset")
    s.advance()  # the reset happens at the next frame, then this frame steps from t = 0
    assert s.run_id == run_id + 1
    assert s.sim_time <= FRAME + 1e-9
    assert s.history.last_t <= FRAME + 1e-9


def test_settings_apply_after_the_debounce(panda):
    s, state, clock = make(panda)
    frames(s, clock, 3)
    state["cfg"] = ExperimentConfig(model="qp", dt=1e-3, duration=5.0, gamma=3.0)
    s.mark_dirty()
    frames(s, clock, 3, dt=0.05)  # 0.15 s < debounce: not yet
    assert s.config.gamma == 2.0
    s.mark_dirty()  # the control moved again: the debounce restarts
    frames(s, clock, 5, dt=0.05)
    assert s.config.gamma == 2.0
    frames(s, clock, 2, dt=0.05)
    assert s.config.gamma == 3.0 and s.last_change == {"gamma": 3.0}


def test_bad_setting_keeps_the_previous_run(panda):
    s, state, clock = make(panda, ("sptc-an-foznn", "qp"))
    frames(s, clock, 10)
    runs, run_id, t = s.runs, s.run_id, s.sim_time
    state["cfg"] = ExperimentConfig(model="sptc-an-foznn", dt=0.02, duration=5.0)  # dt ≥ t_c: refused
    s.mark_dirty()
    frames(s, clock, 10)
    assert s.runs is runs and s.run_id == run_id and s.sim_time > t  # the old run goes on
    assert "Not applied" in s.warning and "dt" in s.warning
    state["cfg"] = ExperimentConfig(model="sptc-an-foznn", dt=1e-3, duration=5.0, zeta=1.0)  # ζ ≤ Δ = 2
    s.mark_dirty()
    frames(s, clock, 10)
    assert s.runs is runs and "zeta" in s.warning
    state["models"] = []
    s.mark_dirty()
    frames(s, clock, 10)
    assert s.runs is runs and "at least one model" in s.warning
    # a bug in the settings (not a user error) propagates to the loop boundary, run kept
    s.source = lambda: (None, ["qp"])
    s.mark_dirty()
    with pytest.raises(AttributeError):
        frames(s, clock, 10)
    assert s.runs is runs and not s.pending


def test_robot_load_does_not_stall_the_loop(panda):
    release = threading.Event()
    loads = []

    def slow_loader(name):
        loads.append(name)
        release.wait(10)
        return load_robot(name, offline=True)

    s, state, clock = make(panda)
    s.loader, s.background_load = slow_loader, True
    state["cfg"] = ExperimentConfig(model="qp", robot="rizon4", dt=1e-3, duration=5.0)
    s.mark_dirty()
    frames(s, clock, 20)  # the load blocks in its thread; the panda run goes on meanwhile
    assert loads == ["rizon4"] and s.robot.name == "panda" and "loading robot rizon4" in s.warning
    t = s.sim_time
    frames(s, clock, 5)
    assert s.sim_time > t
    acquired = s.lock.acquire(timeout=1.0)  # the lock is free while the robot loads
    assert acquired
    s.lock.release()
    release.set()
    for _ in range(200):
        frames(s, clock, 1)
        if s.robot.name == "rizon4":
            break
        threading.Event().wait(0.02)
    assert s.robot.name == "rizon4" and s.runs[0].exp.robot.name == "rizon4"


def test_a_failed_robot_load_is_logged_and_shown(panda):
    def broken(name):
        raise OSError(f"no URDF for {name}")

    s, state, clock = make(panda)
    s.loader, s.background_load = broken, True
    state["cfg"] = ExperimentConfig(model="qp", robot="rizon4", dt=1e-3, duration=5.0)
    s.mark_dirty()
    for _ in range(100):
        frames(s, clock, 1)
        if "could not load" in s.warning:
            break
        threading.Event().wait(0.02)
    assert "could not load robot 'rizon4'" in s.warning and "OSError" in s.warning
    assert s.robot.name == "panda" and s.log.count == 1 and s.log.entries[0].where == "load"
    assert "Traceback" in s.log.entries[0].traceback
