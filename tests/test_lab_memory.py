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
    print(f"RSS growth over 700 updates: {rss1 - rss0} B; traced Python growth over 500: {growth} B")
    top = "\n".join(str(s) for s in snap.statistics("lineno")[:5])
    # a leak of even 0.5 kB per frame would be 250 kB
    assert growth < 250_000, f"Python memory grew by {growth} B over 500 updates; top:\n{top}"
    assert np.all(np.diff(lab.history.view()["t"]) >= 0)


def test_lab_survives_abuse(lab, tmp_path, monkeypatch):
    """Bad settings warn and keep the old run; a diverging model stops alone; robot switch works."""
    import app.lab as lab_module

    monkeypatch.setattr(lab_module, "REPLAY_DIR", tmp_path / "replays")
    t = _frames(lab, 10, 0.0)

    def apply(**controls):
        nonlocal t
        for handle, value in controls.items():
            getattr(lab, handle).value = value
        lab._dirty_at = -1e9  # past the debounce
        t = _frames(lab, 5, t)

    # a diverging side-by-side model (gnn, huge γ): it stops, the others go on, the server stays up
    lab.cb_models["gnn"].value = True
    apply(nb_gamma=1e6)
    assert [r.model for r in lab.runs] == ["qp", "gnn", "znn"]  # first the dropdown's, then in menu order
    t = _frames(lab, 20, t)
    gnn = lab.runs[1]
    assert gnn.status in ("diverged", "singular") and gnn.exp.message
    assert lab.runs[0].status == "running" and lab.runs[0].exp.t > gnn.exp.t
    assert "gnn" in lab.md_runs.content and "diverged" in lab.md_runs.content

    # inconsistent settings: a visible warning (qp, gnn, znn have no t_c: dt ≥ t_c runs, warned)
    apply(nb_dt=0.02)
    assert "dt = 0.02 s ≥ t_c" in lab.warning and lab.md_warning.content == lab.warning
    # ... and for a prescribed-time model the Experiment refuses: the previous run is kept
    run_id, runs = lab.run_id, lab.runs
    apply(dd_model="sptc-an-foznn")
    assert "Not applied" in lab.warning and "dt" in lab.warning
    assert lab.run_id == run_id and lab.runs is runs and lab.md_warning.content == lab.warning
    apply(nb_dt=0.001, cb_zeta_rule=False, nb_zeta=1.0)  # ζ ≤ Δ = 2
    assert "Not applied" in lab.warning and "zeta" in lab.warning
    apply(cb_zeta_rule=True, nb_gamma=2.0, dd_model="qp")
    assert lab.warning == "" and lab.config.gamma == 2.0

    # switch robot and path mid-run
    apply(dd_robot="rizon4", dd_path="five-petal")
    assert lab._robot.name == "rizon4" and lab.config.path == "five-petal"
    assert len(lab.scene.arms) == 3 and all(a.robot is lab._robot for a in lab.scene.arms)
    t = _frames(lab, 10, t)
    assert lab.sim_time > 0

    # exports and the HTML replay
    for kind, magic in (("csv", b"# TVQP lab"), ("npz", b"PK"), ("png", b"\x89PNG")):
        name, content = lab.export(kind)
        assert name.endswith("." + kind) and content.startswith(magic)
    lab.start_replay(None, seconds=0.5)
    t = _frames(lab, 20, t)
    assert lab.last_replay is not None and lab.last_replay.parent == tmp_path / "replays"
    html = lab.last_replay.read_text()
    assert "__VISER_EMBED_DATA__" in html and len(html) > 100_000
