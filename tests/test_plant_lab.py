"""The MuJoCo plant in the lab: the stepping process mirrors the plant's state (the commanded pose and the
statistics), the lab draws the simulated arm solid and the commanded pose as a ghost; a screenshot."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from robots.control import Experiment, ExperimentConfig
from robots.loading import load_robot

pytest.importorskip("mujoco")
PHYS = ExperimentConfig(plant="mujoco", duration=10.0)
MODELS = ["sptc-an-foznn", "qp"]


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", offline=True)


def test_remote_mirrors_the_plant(panda):
    from app.lab.remote import RemoteStepper

    remote = RemoteStepper(offline=True)
    try:
        mirrored = [Experiment(PHYS.for_model(m), panda) for m in MODELS]
        local = [Experiment(PHYS.for_model(m), panda) for m in MODELS]
        remote.setup(mirrored)
        assert remote.step(mirrored, [0, 1], 300) == {}
        for a, b in zip(mirrored, local, strict=True):
            b.step_many(300)
            np.testing.assert_array_equal(a.q, b.q)  # the simulated arm's q, the same in the child
            np.testing.assert_array_equal(a.plant.q_cmd, b.plant.q_cmd)
            assert a.plant.servo_error == b.plant.servo_error > 0
            assert not np.array_equal(a.plant.q_cmd, a.q)
    finally:
        remote.close()


def _lab(port, cfg=PHYS):
    import viser

    from app.lab import Lab

    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    return server, Lab(server, cfg, MODELS, playing=False)


def test_lab_draws_the_command_as_a_ghost():
    from app.lab import LabLoop
    from tests.conftest import free_port

    server, lab = _lab(free_port())
    loop = LabLoop(lab, threaded=False)
    loop.start()
    try:
        lab.session.single_step(200)
        end = time.monotonic() + 60
        while time.monotonic() < end and not (lab.runs[0].exp.k >= 200 and lab.scene.arms[0].command.visible):
            time.sleep(0.1)
        assert lab.runs[0].exp.plant is not None
        assert all(a.command.visible for a in lab.scene.arms)
        assert np.ptp(lab.scene.arms[0].command.points.reshape(-1, 3), axis=0).max() > 0.3  # a whole arm
    finally:
        loop.stop()
        loop.join(5.0)
        server.stop()


def test_lab_plant_dropdown_switches_the_runs():
    """The "Plant" control (the field's lab=True): choosing mujoco restarts the runs on the MuJoCo plant."""
    from app.lab import LabLoop
    from tests.conftest import free_port

    server, lab = _lab(free_port(), ExperimentConfig(duration=10.0))
    loop = LabLoop(lab, threaded=False)
    loop.start()
    try:
        assert lab.runs[0].exp.plant is None and "plant" in lab.controls.handles
        run_id = lab.run_id
        lab.controls.set_values({"plant": "mujoco"})
        end = time.monotonic() + 120
        while time.monotonic() < end and lab.run_id == run_id:
            time.sleep(0.1)
        assert lab.run_id != run_id
        assert all(r.exp.plant is not None and r.exp.config.plant == "mujoco" for r in lab.runs)
    finally:
        loop.stop()
        loop.join(5.0)
        server.stop()


@pytest.mark.browser
@pytest.mark.slow
def test_lab_physics_screenshot(tmp_path):
    """The lab on the MuJoCo plant in Chromium; the screenshot goes to $LAB_SCREENSHOT_DIR (or tmp)."""
    from tests.test_lab_browser import CHROMIUM, CHROMIUM_ARGS

    if not (Path(CHROMIUM).exists() or shutil.which("chromium")):
        pytest.skip(f"Chromium not found at {CHROMIUM}")
    sync_api = pytest.importorskip("playwright.sync_api")
    from app.lab import LabLoop
    from tests.conftest import free_port

    port = free_port()
    # a sphere unknown to the TVQP pushes the elbow from t ≈ 1.8 s: the simulated arm leaves its commanded pose
    from tests.test_plant import ELBOW_OBSTACLE

    server, lab = _lab(port, ExperimentConfig(plant="mujoco", duration=10.0, scene_obstacles=ELBOW_OBSTACLE))
    loop = LabLoop(lab)
    loop.start()
    out = Path(os.environ.get("LAB_SCREENSHOT_DIR", tmp_path))
    out.mkdir(parents=True, exist_ok=True)
    try:
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 860})
            page.goto(f"http://127.0.0.1:{port}")
            page.get_by_text("Run #", exact=False).first.wait_for(timeout=120_000)
            end = time.monotonic() + 300
            while time.monotonic() < end and lab.sim_time <= 0.0:  # the stepping process is up
                lab.session.single_step(2000)
                time.sleep(1.0)
            lab.session.single_step(21000 - lab.runs[0].exp.k)  # t = 2.1 s: pushed, before the abort at 2.28 s
            while time.monotonic() < end and lab.runs[0].exp.k < 21000:
                time.sleep(0.5)
            assert lab.runs[0].exp.k >= 21000 and all(a.command.visible for a in lab.scene.arms)
            assert all(a.obstacles[0].visible for a in lab.scene.arms)
            assert lab.runs[0].exp.plant.servo_error > 1e-3  # pushed: the ghost stands apart from the arm
            notice = page.locator(".mantine-Notification-closeButton")  # the "Software WebGL" notice
            for i in range(notice.count()):
                notice.nth(i).click()
            assert page.get_by_text("Plant", exact=True).count() >= 1  # the plant dropdown
            time.sleep(3.0)
            page.screenshot(path=str(out / "screenshot-physics.png"), timeout=300_000)
            browser.close()
    finally:
        loop.stop()
        loop.join(5.0)
        server.stop()
