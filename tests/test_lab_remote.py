"""The lab's stepping process (app.lab.remote) and stepping thread (app.lab.worker).

The child steps copies of the session's Experiments; after every command the parent's copies hold
the child's state: the same trajectory as stepping in process, bit for bit, with the statuses and
messages. The thread + process pair drives a session in real time and stops cleanly.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from app.lab.remote import RemoteStepper
from app.lab.session import Session
from app.lab.worker import Worker
from robots.control import Experiment, ExperimentConfig
from robots.loading import load_robot


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", offline=True)


@pytest.fixture(scope="module")
def remote():
    r = RemoteStepper(offline=True)
    yield r
    r.close()
    assert not r.alive


def test_remote_steps_like_local(panda, remote):
    cfgs = [ExperimentConfig(model=m, duration=1.0, period=10.0) for m in ("sptc-an-foznn", "qp")]
    cfgs.append(ExperimentConfig(model="sptc-an-foznn", dt=1e-3, duration=1.0, period=10.0))  # diverges after t_c
    mirrored = [Experiment(c, panda) for c in cfgs]
    local = [Experiment(c, panda) for c in cfgs]
    remote.setup(mirrored)
    for chunk in (1, 49, 250):
        which = [i for i, e in enumerate(mirrored) if e.status == "running"]
        assert remote.step(mirrored, which, chunk) == {}
        for i in which:
            local[i].step_many(chunk)
    for a, b in zip(mirrored, local, strict=True):
        assert (a.status, a.message, a.k, a.stepper.k) == (b.status, b.message, b.k, b.stepper.k)
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.stepper.y, b.stepper.y)
        assert a.residual == b.residual or (np.isnan(a.residual) and np.isnan(b.residual))
        np.testing.assert_array_equal(a.p, b.p)
    assert mirrored[2].status == "diverged" and mirrored[0].k == 300
    remote.reset(mirrored, [0, 1, 2])
    assert all(e.k == 0 and e.status == "running" for e in mirrored)
    np.testing.assert_array_equal(mirrored[0].q, mirrored[0].q0)


def test_worker_drives_a_session_in_real_time(panda):
    state = {"cfg": ExperimentConfig(model="sptc-an-foznn", duration=100.0), "models": ["sptc-an-foznn", "qp"]}
    s = Session(lambda: (state["cfg"], state["models"]), loader=lambda name: panda, background_load=False)
    s.apply_settings(force=True)
    worker = Worker(s)
    worker.start()
    try:
        assert worker.ready.wait(120.0)
        assert s.remote is not None, [e.summary for e in s.log.entries]
        time.sleep(1.5)
        k = [r.exp.k for r in s.runs]
        assert min(k) > 1000 and k[0] == k[1]  # lock-step, about real time (dt = 1e-4)
        s.post("pause")
        time.sleep(0.3)
        paused = s.runs[0].exp.k
        time.sleep(0.3)
        assert s.runs[0].exp.k == paused and not s.playing
        state["models"] = ["qp"]
        s.mark_dirty()  # a new setting applies after the debounce, in the child too
        time.sleep(s.debounce + 0.5)
        assert s.models == ["qp"] and s.runs[0].exp.k == 0
        s.post("play")
        time.sleep(0.5)
        assert s.runs[0].exp.k > 0 and s.runs[0].exp.status == "running"
    finally:
        worker.stop()
    assert not worker.is_alive() and s.remote is None and s.worker is None
    assert worker.errors == 0 and not [e for e in s.log.entries if e.where in ("step", "loop")]
