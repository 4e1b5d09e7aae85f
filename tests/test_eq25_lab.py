"""Issue 22 parts 3–4 without a browser: the eq. (25) page's runs are solvers.simulate's bit for bit;
its session paces and refuses bad settings; the problem field; the Problem switch; the Monte-Carlo's
sweep (spec, cancel, niced workers); ``python -m app --headless --problem eq25``."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import solvers
from app.lab import eq25_runs as E
from app.lab.eq25_runs import Eq25Runs, paper_s4
from robots.control import ExperimentConfig

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "TVQP_OFFLINE": "1", "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}


def s4(**kw) -> ExperimentConfig:
    return dataclasses.replace(paper_s4(ExperimentConfig()), **kw)


@pytest.mark.parametrize("integrator,noise,amp", [("euler", "white", 0.5), ("rk4", "cos", 0.2),
                                                  ("euler", "none", 0.0)])
def test_live_runs_are_simulate_bit_for_bit(monkeypatch, integrator, noise, amp):
    monkeypatch.setattr(E, "EARLY_STEPS", 10 ** 9)  # every step a sample, to compare every sample
    cfg = s4(duration=0.6, integrator=integrator, noise=noise, noise_amplitude=amp, seed=7)
    runs = Eq25Runs(cfg, ["sptc-an-foznn", "sptc-nt-znn"])
    assert runs.step(10 ** 6) == runs.steps + 1 and not runs.active
    v = runs.history.view()
    for j, m in enumerate(runs.models):
        ref = solvers.simulate(solvers.paper_eq25(), model=m, dt=cfg.dt, t_end=cfg.duration,
                               noise=solvers.make_noise(noise, amp), seed=7, integrator=integrator,
                               gamma=cfg.gamma, t_c=cfg.t_c, alpha=cfg.alpha, zeta=cfg.zeta)
        assert np.array_equal(v["t"], ref.t)
        assert np.array_equal(v["q"][:, j, :], ref.x) and np.array_equal(v["residual"][:, j], ref.residual)
        assert runs.runs[j].status == "done"
    xs = np.array([solvers.solve_snapshot(solvers.paper_eq25().snapshot(t))[:2] for t in v["t"][::50]])
    assert np.array_equal(v["w"][::50, :2], xs)  # x*(t) by daqp at the samples


def test_a_failing_network_stops_alone_with_nan_samples():
    cfg = s4(duration=0.2, dt=1e-3, gamma=1e12)  # absurd gain: the gradient network blows up
    runs = Eq25Runs(cfg, ["gnn", "sptc-an-foznn"])
    runs.step(10 ** 6)
    bad = [r for r in runs.runs if r.status not in ("done", "running")]
    for r in bad:
        assert r.message and np.isnan(r.x).all()
    assert runs.runs[1].status in ("done", "diverged", "singular")


def test_session_paces_to_real_time_and_refuses_bad_settings():
    from app.lab.eq25_session import Eq25Session

    clock = {"t": 0.0}
    state = {"cfg": s4(duration=10.0), "models": ["sptc-an-foznn", "sptc-nt-znn"]}
    s = Eq25Session(lambda: (state["cfg"], state["models"]), clock=lambda: clock["t"], step_budget=1e9)
    assert s.apply_settings(force=True)
    for _ in range(31):  # one simulated second of frames at 30 Hz
        s.advance()
        clock["t"] += 1 / 30
    assert s.sim_time == pytest.approx(1.0, abs=0.02) and s.runs.k == pytest.approx(1000, abs=20)
    state["cfg"] = s4(dt=20.0)  # dt ≥ duration: refused, the run goes on
    s.mark_dirty()
    clock["t"] += 1.0
    s.advance()
    assert "Not applied" in s.warning and "dt" in s.warning and s.config.dt == 1e-3 and s.runs.k > 1000
    with pytest.raises(ValueError, match="unknown lab command"):
        s.post("explode")


def test_problem_field_is_omitted_at_its_default_and_validated():
    from app.sweep.grid import config_hash

    assert "problem" not in ExperimentConfig().to_dict()
    assert ExperimentConfig(problem="eq25").to_dict()["problem"] == "eq25"
    assert config_hash(ExperimentConfig()) == config_hash(ExperimentConfig(problem="robot"))
    with pytest.raises(ValueError, match="unknown problem 'eq26'; valid: robot, eq25"):
        ExperimentConfig(problem="eq26").validate()


def test_montecarlo_spec_and_refusals():
    from app.lab.montecarlo import MonteCarlo, sweep_spec
    from app.sweep.grid import sweep_from_spec

    cfg = s4(noise="white", noise_amplitude=0.5)
    spec, skipped = sweep_spec(cfg, ["sptc-an-foznn", "qp"], 3)
    assert spec["axes"] == {"model": ["sptc-an-foznn", "qp"], "seed": [0, 1, 2]} and not skipped
    assert spec["fixed"] == {"problem": "eq25", "t_c": 1.0, "dt": 1e-3, "noise": "white", "noise_amplitude": 0.5}
    sw = sweep_from_spec(spec)
    assert [(c.model, c.seed) for c in sw.configs][:2] == [("sptc-an-foznn", 0), ("sptc-an-foznn", 1)]
    spec, skipped = sweep_spec(dataclasses.replace(cfg, model="znn", activation="sign-bi-power"),
                               ["znn", "sptc-nt-znn"], 2)
    assert spec["axes"]["model"] == ["znn"] and skipped == ["sptc-nt-znn"]
    for bad in (0, 1001, 2.5, True):
        with pytest.raises(ValueError, match=r"seeds \(N\) must be an integer in \[1, 1000\]"):
            sweep_spec(cfg, ["znn"], bad)
    mc = MonteCarlo(workers=1)
    assert not mc.start(dataclasses.replace(cfg, dt=-1.0), ["znn"], 3) and "dt must be" in mc.message
    with pytest.raises(ValueError, match="workers must be"):
        MonteCarlo(workers=0)


def test_renice_sets_every_thread_of_a_process():
    # (a thread may end between the listing of /proc/self/task and its getpriority: skipped, and the waiting
    # thread is a daemon released in a finally, so the child can never hang on a failed line)
    code = ("import threading, os, time\n"
            "from app.sweep.shipping import renice\n"
            "def prio(t):\n"
            "    try:\n"
            "        return os.getpriority(os.PRIO_PROCESS, int(t))\n"
            "    except ProcessLookupError:\n"
            "        return None\n"
            "ev = threading.Event(); th = threading.Thread(target=ev.wait, daemon=True); th.start()\n"
            "try:\n"
            "    renice(10)\n"
            "    late = threading.Thread(target=lambda: print('late', os.getpriority(os.PRIO_PROCESS, 0)))\n"
            "    late.start(); late.join()\n"
            "    print('all', sorted({p for p in map(prio, os.listdir('/proc/self/task')) if p is not None}))\n"
            "finally:\n"
            "    ev.set()\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "late 10" in r.stdout and "all [10]" in r.stdout, r.stdout


@pytest.mark.slow
def test_montecarlo_cancel_keeps_the_rows_stored(tmp_path):
    from app.lab.montecarlo import MonteCarlo

    mc = MonteCarlo(root=tmp_path, workers=1)
    assert mc.start(s4(noise="white", noise_amplitude=0.5, duration=10.0), ["sptc-an-foznn", "sptc-nt-znn"], 20)
    deadline = time.monotonic() + 300
    while mc.done < 1 and mc.running and time.monotonic() < deadline:
        time.sleep(0.2)
    assert mc.done >= 1, mc.message
    mc.cancel()
    assert mc.wait(120), "the cancelled Monte-Carlo did not end"
    assert mc.status == "cancelled" and mc.done < mc.total == 40, (mc.status, mc.message)
    rows = mc.result.values
    assert sum(len(v["max_error_after_tc"]) for v in rows.values()) == len(
        [ln for ln in (mc.folder / "results.csv").read_text().splitlines()[1:] if ln])
    name, blob = mc.zip_bytes()
    assert name.endswith(".zip") and len(blob) > 1000


def test_headless_problem_eq25_runs_the_s4_example():
    r = subprocess.run([sys.executable, "-m", "app", "--headless", "--problem", "eq25", "--duration", "2", "--json",
                        "--model", "sptc-an-foznn"], capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout)
    assert s["problem"] == "eq25" and s["status"] == "done" and s["steps"] == 2001
    assert s["config"]["t_c"] == 1.0 and s["config"]["dt"] == 1e-3 and s["config"]["duration"] == 2.0  # §4, T given
    assert 0 < s["max_error_after_tc"] < 5e-3 and 0 < s["median_residual_after_tc"] < 5e-3


@pytest.mark.slow
def test_problem_switch_from_the_robot_page_to_eq25_and_back_to_robot_settings():
    import viser

    from app.lab import Lab
    from app.lab.eq25_view import Eq25Lab
    from app.lab.server import LabLoop
    from tests.conftest import free_port

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        lab = Lab(server, ExperimentConfig(model="sptc-an-foznn", gamma=3.0, seed=4), ["sptc-an-foznn", "znn"],
                  playing=False)
        made = []

        def factory(problem, config, models):
            made.append((problem, config, models))
            if problem == "eq25":
                return Eq25Lab(server, config, models)
            return Lab(server, config, models, playing=False)

        loop = LabLoop(lab, threaded=False, factory=factory)
        loop.start()
        lab.dd_problem.value = "eq. (25) (§4)"  # as a browser's pick does (the guard's callback)
        deadline = time.monotonic() + 120
        while not isinstance(loop.lab, Eq25Lab) and time.monotonic() < deadline:
            time.sleep(0.1)
        page = loop.lab
        assert isinstance(page, Eq25Lab), "the loop did not switch to the eq. (25) page"
        problem, cfg, models = made[0]
        assert problem == "eq25" and models == ["sptc-an-foznn", "znn"] and cfg.seed == 4
        assert (cfg.t_c, cfg.dt, cfg.gamma, cfg.noise) == (1.0, 1e-3, 2.0, "cos")  # §4's preset
        while page.session.runs.k < 100 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert page.session.runs.k >= 100
        page.dd_problem.value = "robot (§5)"
        while not isinstance(loop.lab, Lab) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert isinstance(loop.lab, Lab)
        problem, cfg, models = made[1]
        assert problem == "robot" and (cfg.t_c, cfg.dt, cfg.noise) == (0.01, 1e-4, "cos+white")
        loop.stop()
        loop.join(5.0)
    finally:
        server.stop()


def test_a_networks_own_parameter_applies_live_on_the_eq25_page():
    """The eq. (25) page's network parameters (app.lab.netparams): the start value reaches the kernel's
    prm; a live change is written into prm without a restart; the header lists name=value."""
    import viser

    from app.lab.eq25_view import Eq25Lab
    from tests.conftest import free_port

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        cfg = s4(model="znn", activation="sign-bi-power", model_args=(("r", 0.3),))
        lab = Eq25Lab(server, cfg, ["znn", "sptc-nt-znn"], playing=False)
        s = lab.session
        run = s.runs.runs[0]
        assert run.stepper.prm[1] == 0.3 and ("znn", "r") in lab.netparams.handles
        s.single_step(100)
        for _ in range(200):  # the steps the frame budget does not cover are taken at the next frames
            s.advance()
        assert s.runs.k == 100
        h = lab.netparams.handles[("znn", "r")][0]
        h.value = 0.6  # as a browser's value does (the guard's callback, then on_change)
        s.advance()
        assert run.stepper.prm[1] == 0.6 and s.runs.k == 100 and s.run_id == 1  # live: no restart
        lab.push(force=True)
        assert "znn: gamma=2 (shared) · r=0.6" in lab.md_status.content and "set live" in lab.md_status.content
        h.value = 7.0  # outside [0, 1]: refused and reverted
        assert h.value == 0.6 and lab.controls.guard.count >= 1
    finally:
        server.stop()


@pytest.mark.slow
def test_montecarlo_of_the_robot_page_reports_max_tracking_error(tmp_path):
    from app.lab.montecarlo import MonteCarlo

    mc = MonteCarlo(root=tmp_path, workers=1)
    assert mc.start(ExperimentConfig(duration=0.05), ["sptc-an-foznn", "qp"], 2)
    assert mc.wait(600) and mc.status == "done", mc.message
    for m in ("sptc-an-foznn", "qp"):
        v = mc.result.values[m]
        assert len(v["max_tracking_error_m"]) == 2 and all(0 <= e < 0.05 for e in v["max_tracking_error_m"])
        assert len(v["median_residual_after_tc"]) == 2
    assert "max tracking error ‖p − w‖ [m]: median" in mc.result.table
    assert (mc.folder / "report.md").exists() and (mc.folder / "figures" / "montecarlo_lab.png").exists()
