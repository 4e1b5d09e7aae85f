"""The lab's update loop keeps its memory flat (no browser: a real viser server with no clients).

Lab.update() is driven with a synthetic clock (1/30 s per frame at speed 1×, i.e. ~33 solver steps
per frame per model), long enough for several loops of a short run, so the ring buffers wrap and
the runs restart. Python allocations are measured with tracemalloc between a warm-up point and the
end; they must not grow with the number of frames.
"""

from __future__ import annotations

import socket
import tracemalloc

import numpy as np
import pytest

viser = pytest.importorskip("viser")

from app.lab import Lab  # noqa: E402
from robots.control import ExperimentConfig  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def lab():
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    # duration 3 s → the runs finish and loop many times; a small history so it wraps too
    cfg = ExperimentConfig(model="qp", duration=3.0)
    lab = Lab(server, cfg, ["qp", "znn"], history_capacity=100)  # < samples per run (~345)
    lab.loop_hold = 0.1
    yield lab
    server.stop()


def _frames(lab: Lab, n: int, t0: float) -> float:
    t = t0
    for _ in range(n):
        t += 1.0 / 30.0
        lab.update(now=t)
        lab.max_count = max(getattr(lab, "max_count", 0), lab.history.count)
    return t


def test_update_memory_is_flat(lab):
    t = _frames(lab, 400, 1000.0)  # warm-up: caches, numba, first loop, buffers full
    assert lab.max_count == lab.history.capacity  # the ring buffer filled (it wraps in each run)
    tracemalloc.start(10)
    try:
        t = _frames(lab, 300, t)
        mid, _ = tracemalloc.get_traced_memory()
        runs_before, pushes_before = lab.run_id, lab.pushes
        t = _frames(lab, 1500, t)
        end, peak = tracemalloc.get_traced_memory()
        snap = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    assert lab.pushes - pushes_before == 1500  # one push per update
    assert lab.run_id - runs_before >= 3  # the runs looped several times in between
    growth = end - mid
    top = "\n".join(str(s) for s in snap.statistics("lineno")[:5])
    # 1500 frames: a leak of even 1 kB/frame would be 1.5 MB
    assert growth < 300_000, f"memory grew by {growth} B over 1500 updates; top:\n{top}"
    # the history itself is bounded
    assert lab.max_count == lab.history.capacity
    assert np.all(np.diff(lab.history.view()["t"]) >= 0)
