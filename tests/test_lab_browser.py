"""Drive the lab in Debian's Chromium (Playwright, sync API): change the model and a slider, check
that the server restarted the run with the new settings, that the 3D canvas is not blank, and save
a screenshot (to $LAB_SCREENSHOT_DIR or pytest's tmp dir; with TVQP_UPDATE_SCREENSHOT=1 also to
static/screenshot.png).

Skips (with the reason) when Chromium or Playwright is missing — except under env CI=true, where
it fails instead. Never runs `playwright install`.
"""

from __future__ import annotations

import os
import shutil
import socket
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                 "--use-angle=swiftshader", "--disable-background-networking"]
IN_CI = os.environ.get("CI", "").lower() == "true"
ROOT = Path(__file__).resolve().parents[1]


def _require(ok: bool, reason: str) -> None:
    if ok:
        return
    if IN_CI:
        pytest.fail(f"CI=true but {reason}")
    pytest.skip(reason)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(pred, timeout: float, what: str, interval: float = 0.1):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = pred()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


@pytest.fixture()
def lab_server():
    import viser

    from app.lab import Lab, LabLoop
    from robots.control import ExperimentConfig

    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    # Start paused, plots folded: with software WebGL (swiftshader) a playing scene renders at
    # ~2 frames/s and three open uPlot charts slow the idle page to a few frames/s; Playwright's
    # actions wait for frames. (The plots are exercised by tests/test_lab_memory.py's pushes.)
    lab = Lab(server, ExperimentConfig(model="sptc-an-foznn"), ["sptc-an-foznn", "qp"], playing=False,
              plots_expanded=False)
    loop = LabLoop(lab)
    loop.start()
    try:
        yield lab, f"http://127.0.0.1:{port}"
    finally:
        loop.stop()
        loop.join(5.0)
        server.stop()


def test_lab_in_chromium(lab_server, tmp_path):
    _require(Path(CHROMIUM).exists() or shutil.which("chromium") is not None,
             f"Chromium not found at {CHROMIUM}")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _require(False, "playwright (python) is not installed")
    from PIL import Image

    lab, url = lab_server
    out_dir = Path(os.environ.get("LAB_SCREENSHOT_DIR", tmp_path))
    out_dir.mkdir(parents=True, exist_ok=True)
    t_start = time.monotonic()

    def log(what: str) -> None:  # phase timings (shown with pytest -s)
        print(f"[{time.monotonic() - t_start:5.1f} s] {what}", flush=True)

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 800})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)
            log("page loaded")
            # the GUI arrived: the status line names the run and the models
            page.get_by_text("Run #", exact=False).first.wait_for(timeout=30_000)
            wait_for(lambda: lab.clients_seen >= 1, 10, "the client to connect")
            run_before = lab.run_id
            log("GUI ready")

            # 1) change the model (Mantine Select: open the combobox, pick the option)
            page.get_by_label("Model", exact=True).click()
            log("model combobox open")
            page.get_by_role("option", name="znn", exact=True).click()
            log("znn picked")
            # 2) move the α slider one step (keyboard on the thumb: 0.5 → 0.45)
            thumb = page.get_by_role("slider").first
            thumb.focus()
            thumb.press("ArrowLeft")
            log("α slider moved")

            # the server restarted the run with the new settings ...
            wait_for(lambda: lab.config.model == "znn" and abs(lab.config.alpha - 0.45) < 1e-9
                     and lab.run_id > run_before, 10, "the run to restart with model znn, α = 0.45")
            log("server restarted the run")
            assert [r.model for r in lab.runs] == ["znn", "qp"]
            assert lab.runs[0].exp.config.alpha == pytest.approx(0.45)
            # ... and the page shows it (the status markdown is pushed by the server)
            page.get_by_text("models: znn, qp", exact=False).first.wait_for(timeout=10_000)
            page.get_by_text("α=0.45", exact=False).first.wait_for(timeout=10_000)
            assert lab.sim_time == 0.0  # paused: the new run waits at t = 0

            # 3) press Play in the page: the run plays, simulated time advances
            assert not lab.playing
            page.get_by_role("button", name="Play", exact=True).click()
            wait_for(lambda: lab.playing, 10, "the lab to play")
            log("page shows the new run")
            # the run is playing: simulated time advances
            t0 = lab.sim_time
            wait_for(lambda: lab.sim_time > t0 or not any(r.active for r in lab.runs), 10,
                     "the simulated time to advance")

            # 3b) a second tab sees the same run, then disconnects; the server goes on. Paused
            #     meanwhile: with software WebGL on 2 cores a second page loads slowly next to a
            #     playing one.
            lab.toggle_play()
            page2 = browser.new_page(viewport={"width": 900, "height": 600})
            page2.goto(url)
            page2.get_by_text("models: znn, qp", exact=False).first.wait_for(timeout=90_000)
            wait_for(lambda: len(lab.server.get_clients()) >= 2, 10, "two connected clients")
            log("second tab sees the same run")
            page2.close()
            wait_for(lambda: len(lab.server.get_clients()) == 1, 10, "the second client to leave")
            lab.toggle_play()
            t1 = lab.sim_time
            wait_for(lambda: lab.sim_time > t1 or not any(r.active for r in lab.runs), 10,
                     "the run to go on after a disconnect")
            assert lab.loop_errors == []
            log("second tab closed; the loop goes on")

            # 4) the 3D canvas is not blank: the largest canvas is the three.js viewport (the
            #    others are uPlot charts); cut it out of the page screenshot
            box = page.evaluate("""() => {
                let best = null;
                for (const c of document.querySelectorAll('canvas')) {
                    const r = c.getBoundingClientRect();
                    if (!best || r.width * r.height > best.width * best.height)
                        best = {x: r.x, y: r.y, width: r.width, height: r.height};
                }
                return best; }""")
            assert box and box["width"] > 300 and box["height"] > 300, box
            shot = out_dir / "lab.png"
            page.screenshot(path=str(shot))
            log(f"screenshot saved: {shot}")
            img = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
            x0, y0 = int(box["x"]), int(box["y"])
            x1 = min(img.shape[1], x0 + int(box["width"])) - 420  # minus the control panel
            pixels = img[y0:y0 + int(box["height"]), x0:x1]
            assert pixels.shape[0] > 100 and pixels.shape[1] > 100
            assert pixels.std() > 5.0, "the 3D canvas looks uniform (blank)"
            # several distinct colours: arm, grid, path, background
            assert len(np.unique(pixels.reshape(-1, 3)[::97], axis=0)) > 20
            assert shot.stat().st_size > 10_000
            if os.environ.get("TVQP_UPDATE_SCREENSHOT") == "1":
                shutil.copy(shot, ROOT / "static" / "screenshot.png")
            assert not errors, f"page errors: {errors}"
        finally:
            browser.close()
    assert lab.pushes > 0
