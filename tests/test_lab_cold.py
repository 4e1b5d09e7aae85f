"""A first start (numba compiling the kernels) shows its progress and never times out.

* robots.warmup: CompileWatch sees a real numba compile (and nothing once compiled); warm() runs the
  tiny experiment per model, reports progress, and skips what this process already warmed.
* The lab: a stepping child that compiles for longer than the parent's (patched, 2.5 s) timeout
  never raises a timeout; the page's status line shows "compiling the solver kernels, first start
  only: k of N (model)" while it compiles and nothing after; the runs then step in the child. A
  child whose step hangs as long (not compiling) still times out.
* The headless CLI prints one "compiling …" line on stderr when it compiles (a real numba
  compile), none when nothing compiles, and --json's stdout stays one JSON object.
"""

from __future__ import annotations

import dataclasses
import json
import threading
import time
import types

import numba
import pytest
from numba.core import event

from app.lab import remote as R
from app.lab import remote_child
from robots import warmup
from robots.config import ExperimentConfig
from robots.loading import load_robot

TIMEOUT_S = 2.5  # [s] the parent's timeout in these tests (30 s in the lab)
SLOW_S = 5.0  # [s] of a simulated compile (or a hung step) per model: it outlasts the timeout
MODELS = ["sptc-an-foznn", "qp"]


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", offline=True)


# ------------------------------------------------------------------ stepping children for the tests
def _fake_compile(seconds: float) -> None:
    """A compile as the child's CompileWatch sees it (numba's compile event) that lasts `seconds`."""
    with event.trigger_event(warmup.COMPILE_EVENT,
                             data={"dispatcher": types.SimpleNamespace(py_func=_fake_compile)}):
        time.sleep(seconds)


def slow_compiling_serve(conn) -> None:
    """The lab's child, whose warm-up compiles for SLOW_S s per model (then warms for real)."""
    real = warmup.warm

    def slow_warm(models, config=None, robot=None, progress=None, **kw):
        models = list(models)
        for i, m in enumerate(models):
            if progress is not None:
                progress(i, len(models), m)
            _fake_compile(SLOW_S)
        return real(models, config, robot, progress, **kw)

    warmup.warm = slow_warm
    remote_child.serve(conn)


def hanging_serve(conn) -> None:
    """The lab's child, whose steps hang for SLOW_S s (silent: no compile)."""
    from robots.control import Experiment

    Experiment.step_many = lambda self, n: time.sleep(SLOW_S) or 0
    remote_child.serve(conn)


# ------------------------------------------------------------------ robots.warmup
def test_compile_watch_sees_a_real_compile_only_once():
    f = numba.njit(lambda x: 2 * x + 1)  # a fresh function: its first call compiles
    seen: list[str] = []
    with warmup.CompileWatch(on_first=seen.append) as w:
        assert f(3) == 7
    assert w.compiles >= 1 and w.seconds > 0 and not w.compiling and seen == ["<lambda>"]
    with warmup.CompileWatch(on_first=seen.append) as w2:
        assert f(4) == 9  # compiled: nothing happens
    assert w2.compiles == 0 and w2.seconds == 0 and seen == ["<lambda>"]
    f(5.0)  # not watched any more (a new signature compiles unseen)
    assert w2.compiles == 0


def test_warm_config_is_the_same_run_for_three_steps():
    cfg = ExperimentConfig(model="qp", duration=7.0, period=7.0, dt=1e-4, noise="constant")
    tiny = warmup.warm_config(cfg, "znn")
    assert (tiny.model, tiny.steps, tiny.period, tiny.noise, tiny.dt) == ("znn", 3, 7.0, "constant", 1e-4)
    assert not tiny.check_reach
    assert warmup.warm_config(ExperimentConfig(period=10.0), "gnn").period == 10.0
    with pytest.raises(ValueError, match="model"):
        warmup.warm_config(cfg, "no-such-model")


def test_warm_reports_progress_and_skips_what_is_warm(panda):
    calls: list[tuple] = []
    cfg = ExperimentConfig(offline=True, seed=12345)  # a config no other test warmed
    rep = warmup.warm(MODELS, cfg, panda, progress=lambda *a: calls.append(a))
    assert calls == [(0, 2, MODELS[0]), (1, 2, MODELS[1]), (2, 2, "")]
    assert rep.models == MODELS and set(rep.compiled) <= set(MODELS) and rep.wall_s > 0
    calls.clear()
    again = warmup.warm(MODELS, cfg, panda, progress=lambda *a: calls.append(a))
    assert calls == [(2, 2, "")] and again.compiled == [] and again.compiles == 0
    with pytest.raises(ValueError, match="robot"):
        warmup.warm(MODELS, ExperimentConfig(robot="ur5"), panda)


# ------------------------------------------------------------------ the lab
@pytest.fixture()
def lab(panda, monkeypatch):
    import viser

    from app.lab import Lab
    from tests.conftest import free_port

    monkeypatch.setattr(R, "TIMEOUT", TIMEOUT_S)
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    lab = Lab(server, ExperimentConfig(model=MODELS[0], duration=100.0, period=10.0), MODELS,
              background_load=False, loader=lambda name: panda)
    try:
        yield lab
    finally:
        if lab.session.remote is not None:
            lab.session.remote.close()
        server.stop()


def test_a_slow_compile_shows_progress_and_never_times_out(lab):
    s = lab.session
    done = threading.Event()
    failure: list[BaseException] = []

    def start():  # what app.lab.worker.Worker does first
        try:
            s.use_remote(R.RemoteStepper(offline=True, on_progress=s.on_compile, target=slow_compiling_serve))
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            failure.append(exc)
        finally:
            done.set()

    th = threading.Thread(target=start)
    tic = time.monotonic()
    th.start()
    shown: list[str] = []
    while not done.is_set():  # the page goes on meanwhile: push and read the status lines
        lab.push()
        if lab.md_warning.content not in shown[-1:]:
            shown.append(lab.md_warning.content)
        time.sleep(0.05)
    th.join()
    elapsed = time.monotonic() - tic
    assert not failure, failure
    assert elapsed > 2 * SLOW_S >= 4 * R.TIMEOUT  # the compile outlasted the timeout several times
    assert lab.log.count == 0, lab.log.summaries()  # no timeout, no error line
    compiling = [c for c in shown if "compiling" in c]
    for k, m in enumerate(MODELS, 1):
        assert any(f"compiling the solver kernels, first start only: {k} of 2 ({m})" in c for c in compiling), shown
    assert s.remote is not None and s.remote.compiled and s.compiling == ""
    lab.push()
    assert "compiling" not in lab.md_warning.content and "error" not in lab.md_warning.content
    for _ in range(20):  # the runs now step in the child
        s.advance()
        time.sleep(0.01)
    assert s.total_steps > 0 and s.first_step_at is not None
    assert all(r.exp.k > 0 for r in s.runs) and lab.log.count == 0
    # a setting the runs refuse (the Panda's home pose is outside the paper's limits): warned, and
    # the child goes on (its warm-up does not fail the stepping process)
    good = s.source
    s.source = lambda: (dataclasses.replace(good()[0], joint_limits="paper"), MODELS)
    assert not s.apply_settings()
    assert "Not applied" in s.warning and s.remote is not None and lab.log.count == 0


def test_a_hanging_step_still_times_out(lab):
    remote = R.RemoteStepper(offline=True, target=hanging_serve)
    try:
        exps = [r.exp for r in lab.session.runs]
        remote.setup(exps)
        with pytest.raises(R.RemoteError, match=r"did not answer 'step' within 2.5 s \(and was not compiling\)"):
            remote.step(exps, [0, 1], 10)
    finally:
        remote.close()


# ------------------------------------------------------------------ the headless CLI
def test_headless_says_once_on_stderr_when_it_compiles(capsys, monkeypatch):
    from app import headless

    real = headless.Experiment

    class CompilingExperiment(real):  # a real numba compile before the run (as on a first run)
        def __init__(self, *a, **kw):
            assert numba.njit(lambda x: x + 1)(1) == 2
            assert numba.njit(lambda x: x - 1)(1) == 0
            super().__init__(*a, **kw)

    argv = ["--duration", "0.01", "--period", "10", "--json", "--offline"]
    monkeypatch.setattr(headless, "Experiment", CompilingExperiment)
    assert headless.main(argv) == 0
    out, err = capsys.readouterr()
    assert err.count(headless.COMPILE_NOTICE) == 1 and "first run only" in err
    assert json.loads(out)["status"] == "done"  # stdout: one JSON object, no notice
    monkeypatch.setattr(headless, "Experiment", real)
    assert headless.main(argv) == 0  # everything compiled now: no line
    out, err = capsys.readouterr()
    assert headless.COMPILE_NOTICE not in err and json.loads(out)["status"] == "done"


# ------------------------------------------------------------------ the arm's meshes, kept on disk
def test_link_meshes_are_kept_on_disk_and_a_bad_file_is_skipped(panda, tmp_path, monkeypatch):
    import numpy as np

    from app.lab import meshes as M

    monkeypatch.setenv("TVQP_CACHE_DIR", str(tmp_path))
    M.link_meshes.cache_clear()
    fresh = M.link_meshes(panda)
    files = list((tmp_path / "meshes").glob("panda-*.npz"))
    assert len(files) == 1
    M.link_meshes.cache_clear()
    tic = time.perf_counter()
    cached = M.link_meshes(panda)
    assert time.perf_counter() - tic < 1.0
    assert [(m.link, m.frame_id) for m in cached] == [(m.link, m.frame_id) for m in fresh]
    for a, b in zip(fresh, cached, strict=True):
        assert a.vertices.dtype == b.vertices.dtype == np.float32 and a.faces.dtype == b.faces.dtype == np.uint32
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.faces, b.faces)
    files[0].write_bytes(b"not an npz")  # a torn or foreign file: rebuilt (and rewritten)
    M.link_meshes.cache_clear()
    again = M.link_meshes(panda)
    assert [m.link for m in again] == [m.link for m in fresh]
    assert M._load_cached(panda, files[0]) is not None
    M.link_meshes.cache_clear()


def test_the_page_comes_before_the_runs(panda):
    """defer_runs (python -m app): the arms at their start pose, the GUI and the status are pushed
    before any Experiment exists (nothing compiles for them), the runs come at the first frame."""
    import numpy as np
    import viser

    from app.lab import Lab
    from tests.conftest import free_port

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        with warmup.CompileWatch() as watch:
            lab = Lab(server, ExperimentConfig(model=MODELS[0], duration=100.0, period=10.0), MODELS,
                      background_load=False, loader=lambda name: panda, defer_runs=True)
        assert lab.runs == [] and watch.compiles == 0
        assert [a.model for a in lab.scene.arms] == MODELS and lab.pushes == 1
        assert lab.md_status.content.startswith("**Starting** · panda") and "models: sptc-an-foznn, qp" in \
            lab.md_status.content
        bases = [np.asarray(a.root.position) for a in lab.scene.arms]
        assert np.linalg.norm(bases[1] - bases[0]) >= lab.scene.spacing - 1e-9  # placed side by side
        home = lab.scene.arms[0].link_pos.copy()
        assert np.ptp(home[:, 2]) > 0.3  # the links are posed (the Panda stands ~1 m tall), not all at 0
        s = lab.session
        s.on_compile(0, 2, MODELS[0], True)  # what the stepping process reports on a first start
        lab.push()
        assert "compiling the solver kernels, first start only: 1 of 2 (sptc-an-foznn)" in lab.md_warning.content
        s.on_compile(0, 0, "", False)
        lab.update()  # the first frame: the runs are built
        assert [r.model for r in lab.runs] == MODELS and lab.md_status.content.startswith("**Run #1**")
        np.testing.assert_allclose(lab.scene.arms[0].link_pos, home)  # the preview showed the start pose
        assert "compiling" not in lab.md_warning.content and lab.log.count == 0
    finally:
        server.stop()
