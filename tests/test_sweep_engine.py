"""app.sweep on real Dask clusters: determinism across worker counts, error rows, a killed worker,
Ctrl-C and resumption, the loopback cluster (``dask scheduler`` + two ``dask worker``), an
unreachable scheduler. Tiny runs (≤ 0.5 s of simulated time); each test starts its own cluster."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from app.sweep.engine import open_client, run_sweep, worker_info
from app.sweep.grid import build_sweep
from app.sweep.store import ResultStore, read_rows

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
TIMING = ("task_wall_time_s", "task_compile_s", "wall_time_s", "steps_per_second")


def _env(**extra) -> dict:
    env = dict(os.environ, TVQP_OFFLINE="1", MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    env.pop("DASK_SCHEDULER_ADDRESS", None)
    env.update(extra)
    return env


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _sweep_cli(*args, env=None, timeout=240) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app.sweep", *args], cwd=ROOT, env=env or _env(),
                          capture_output=True, text=True, timeout=timeout)


def _deterministic(rows):
    return sorted(({k: v for k, v in r.items() if k not in TIMING} for r in rows), key=lambda r: r["config_hash"])


def _run(tmp_path, workers, sweep, **kw):
    with ResultStore(tmp_path, sweep.spec()) as st, open_client(workers) as client:
        infos = client.run(worker_info)
        counts = run_sweep(sweep, st, client, progress=False, **kw)
    return read_rows(tmp_path), counts, infos


def test_one_and_two_workers_give_identical_rows_and_errors_are_rows(tmp_path):
    # joint_limits=paper rejects the Panda's home pose: those tasks raise inside Experiment()
    sw = build_sweep(["model=sptc-an-foznn,sptc-nt-znn", "joint_limits=robot,paper", "seed=0..2"],
                     ["dt=1e-3", "duration=0.1", "period=10"])
    rows1, counts1, infos1 = _run(tmp_path / "w1", 1, sw)
    rows2, counts2, infos2 = _run(tmp_path / "w2", 2, sw)
    assert len(infos1) == 1 and len(infos2) == 2
    for info in infos2.values():  # workers are single-threaded in BLAS/OpenMP/numba
        assert info["numba_threads"] == 1 and set(info["env"].values()) == {"1"}
    assert len(rows1) == len(rows2) == 12
    assert _deterministic(rows1) == _deterministic(rows2)
    assert counts1 == counts2 == {"error": 6, "diverged": 3, "done": 3}
    errors = [r for r in rows1 if r["status"] == "error"]
    assert {r["joint_limits"] for r in errors} == {"paper"}
    assert all(r["message"].startswith("ValueError: the start pose violates joint_limits='paper'") for r in errors)
    an = [r for r in rows1 if r["status"] == "diverged"]
    assert {r["model"] for r in an} == {"sptc-an-foznn"}
    assert all(0.01 < r["simulated_time_s"] <= 0.015 for r in an)  # two or three steps after t_c


def test_a_killed_worker_loses_and_duplicates_nothing(tmp_path):
    sw = build_sweep(["seed=0..11"], ["dt=1e-4", "duration=0.3", "period=10", "model=sptc-nt-znn"])
    killed = {}

    def kill_busy_worker(row, client):
        if killed:
            return
        pids = client.run(os.getpid)
        busy = {a: keys for a, keys in client.processing().items() if keys}
        addr = next(iter(busy))
        killed.update(pid=pids[addr], keys=list(busy[addr]))
        os.kill(pids[addr], signal.SIGKILL)

    rows, counts, infos = _run(tmp_path, 2, sw, on_row=kill_busy_worker)
    assert killed["keys"], "the killed worker had a task in flight"
    hashes = [r["config_hash"] for r in rows]
    assert len(rows) == 12 and len(set(hashes)) == 12 and set(hashes) == set(sw.hashes())
    assert counts == {"done": 12}  # the killed worker's task was rerun elsewhere, not lost as an error
    assert {k.removeprefix("tvqp-run-") for k in killed["keys"]} <= set(hashes)


def test_workers_with_other_sources_are_refused(monkeypatch):
    import app.sweep.engine as engine
    import solvers.plugins

    monkeypatch.setattr(solvers.plugins, "LOADED", {})  # plugins an earlier test loaded here, not on the worker

    with open_client(1) as client:
        assert len(engine.check_workers(client)) == 1
        monkeypatch.setattr(engine, "project_fingerprint", lambda: "000000000000")  # this side only
        with pytest.raises(engine.EngineError, match="run different solvers/robots sources"):
            engine.check_workers(client)


# The sweep CLI, its main loop held after the HOLD-th stored row until the signal comes (an event, not
# the wall clock: the remaining tasks may finish meanwhile, but the loop cannot store them and end).
# SIGINT gets Python's default handler back: a job started in the background by a non-interactive
# shell inherits "ignore SIGINT" (so did the fresh-clone runs that hung here), a terminal never.
_HELD_SWEEP = """
import os, pathlib, signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal, even if our parent ignores SIGINT
from app.sweep import store
from app.sweep.__main__ import main
add, hold, marker = store.ResultStore.add, int(os.environ["HOLD"]), pathlib.Path(os.environ["MARKER"])
def held_add(self, row):
    add(self, row)
    if len(self.rows) == hold:
        marker.write_text("stored")
        while True:  # until SIGINT raises KeyboardInterrupt here, in the sweep's main loop
            time.sleep(0.05)
store.ResultStore.add = held_add
sys.exit(main(sys.argv[1:]))
"""


def test_ctrl_c_keeps_rows_and_the_same_command_resumes(tmp_path):
    out, marker, hold = tmp_path / "o", tmp_path / "stored", 3
    args = ["--grid", "seed=0..23", "--set", "dt=1e-4", "--set", "duration=0.5", "--set", "period=10",
            "--workers", "2", "--out", str(out), "--no-progress"]
    proc = subprocess.Popen([sys.executable, "-c", _HELD_SWEEP, *args], cwd=ROOT,
                            env=_env(HOLD=str(hold), MARKER=str(marker)), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    # a safety net only: on a cold numba cache (a fresh clone) both workers compile first, minutes under load
    deadline = time.monotonic() + 900
    while not marker.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert marker.exists(), f"no row stored (exit {proc.poll()})"
    os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C in a terminal: the whole process group, workers too
    try:
        _, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    assert proc.returncode == 130, err
    assert "interrupted" in err and "re-run the same command to resume" in err
    assert "KeyboardInterrupt" not in err  # the workers ignore SIGINT; the sweep stops them
    kept = read_rows(out)
    assert len(kept) == hold  # exactly the rows stored before the signal
    import pyarrow.parquet as pq

    assert pq.read_table(out / "results.parquet").num_rows == len(kept)  # written on the way out
    r = _sweep_cli(*args)
    assert r.returncode == 0, r.stderr
    assert f"{len(kept)} already in" in r.stdout
    rows = read_rows(out)
    assert len(rows) == 24 and len({x["config_hash"] for x in rows}) == 24
    assert [x["config_hash"] for x in rows[: len(kept)]] == [x["config_hash"] for x in kept]
    assert _sweep_cli(*args, "--grid", "dt=1e-4").returncode == 2  # another sweep in the same OUT: refused


def test_loopback_cluster_via_scheduler_flag_and_env(tmp_path):
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = _env()
    procs = [subprocess.Popen(["dask", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              env=env, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                ["dask", "worker", addr, "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard"],
                env=dict(env, NUMBA_NUM_THREADS="1"), cwd=tmp_path, stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL))
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:  # the scheduler needs a moment to listen
            try:
                with Client(addr, timeout=2) as c:
                    c.wait_for_workers(2, timeout=60)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        grid = ["--grid", "model=sptc-an-foznn,sptc-nt-znn", "--grid", "dt=5e-4,1e-3",
                "--set", "duration=0.1", "--set", "period=10", "--no-progress"]
        r = _sweep_cli(*grid, "--scheduler", addr, "--out", str(tmp_path / "a"))
        assert r.returncode == 0, r.stderr
        assert f"scheduler {addr}" in r.stdout
        rows = read_rows(tmp_path / "a")
        assert len(rows) == 4
        assert {(x["model"], x["dt"], x["status"]) for x in rows} == {
            ("sptc-an-foznn", 5e-4, "diverged"), ("sptc-an-foznn", 1e-3, "diverged"),
            ("sptc-nt-znn", 5e-4, "done"), ("sptc-nt-znn", 1e-3, "done")}
        r = _sweep_cli(*grid, "--out", str(tmp_path / "b"), env=dict(env, DASK_SCHEDULER_ADDRESS=addr))
        assert r.returncode == 0 and f"scheduler {addr}" in r.stdout, r.stderr
        assert _deterministic(read_rows(tmp_path / "b")) == _deterministic(rows)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_unreachable_scheduler_is_a_clear_error_within_10_s(tmp_path):
    addr = f"tcp://127.0.0.1:{_free_port()}"
    tic = time.monotonic()
    r = _sweep_cli("--grid", "dt=1e-3", "--set", "duration=0.1", "--scheduler", addr, "--out", str(tmp_path / "o"))
    assert time.monotonic() - tic < 10
    assert r.returncode == 1
    assert f"cannot reach the Dask scheduler at {addr}" in r.stderr and "dask scheduler" in r.stderr
    assert "Traceback" not in r.stderr
