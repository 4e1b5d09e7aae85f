"""The lab's update loop keeps its memory flat (no browser: a real viser server with no clients).

Lab.update() is driven with a synthetic clock (1/30 s per frame at speed 1×, i.e. ~33 solver steps
per frame per model) for 1600 frames, several loops of a short run, so the ring buffers wrap and
the runs restart. The resident size over 700 frames and the Python allocations (tracemalloc) over
another 500 must not grow with the number of frames.
"""

from __future__ import annotations

import os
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


def _rss() -> int:
    """Resident set size [B] (Linux /proc; 0 where unavailable)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        return 0


def test_update_memory_is_flat(lab):
    # 1) 1000 untraced frames: the resident size settles and then stays put
    t = _frames(lab, 300, 1000.0)  # warm-up: caches, numba, first loops, buffers full
    rss0 = _rss()
    runs0 = lab.run_id
    t = _frames(lab, 700, t)
    rss1 = _rss()
    assert lab.max_count == lab.history.capacity  # the ring buffer filled (it wraps in each run)
    assert lab.run_id - runs0 >= 3  # the runs looped several times
    assert rss1 - rss0 < 8_000_000, f"RSS grew {rss1 - rss0} B over 700 updates"

    # 2) Python allocations, traced (tracemalloc slows a frame ~5×: fewer frames)
    tracemalloc.start(1)
    try:
        t = _frames(lab, 100, t)
        mid, _ = tracemalloc.get_traced_memory()
        frames_before, pushes_before = lab.frames, lab.pushes
        t = _frames(lab, 500, t)
        end, _ = tracemalloc.get_traced_memory()
        snap = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    assert lab.frames - frames_before == 500
    assert lab.pushes - pushes_before > 400  # a frame is sent unless nothing changed (end hold)
    growth = end - mid
    top = "\n".join(str(s) for s in snap.statistics("lineno")[:5])
    # a leak of even 0.5 kB per frame would be 250 kB
    assert growth < 250_000, f"Python memory grew by {growth} B over 500 updates; top:\n{top}"
    assert np.all(np.diff(lab.history.view()["t"]) >= 0)
