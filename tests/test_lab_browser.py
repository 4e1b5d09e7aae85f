"""Drive the lab in Debian's Chromium (Playwright, sync API) with three models in the row layout:
the three labels show the models' names, the arms stand apart (their bases a reach apart), the
error lens is drawn, switching to the overlay layout and back works from the page; change the
model and a slider and check that the server restarted the run with the new settings; a second
tab sees the same run; the 3D canvas is not blank; save a screenshot (to $LAB_SCREENSHOT_DIR or
pytest's tmp dir).

Skips (with the reason) when Chromium or Playwright is missing — except under env CI=true, where
it fails instead. Never runs `playwright install`.
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
# viser's client shows "Software WebGL rendering detected" (viser/client/src/BrowserWarning.tsx)
# when the renderer string of WebGL's WEBGL_debug_renderer_info extension names a software renderer,
# as swiftshader does here. The screenshots hide that extension from the page (viser then skips its
# check and logs "software rendering detection skipped"), so the notice is never shown.
NO_SOFTWARE_WEBGL_NOTICE = """(() => {
  for (const C of [self.WebGLRenderingContext, self.WebGL2RenderingContext]) {
    if (!C) continue;
    const get = C.prototype.getExtension;
    C.prototype.getExtension = function (name) {
      return name === "WEBGL_debug_renderer_info" ? null : get.call(this, name);
    };
  }
})();"""
SOFTWARE_WEBGL_NOTICE = "Software WebGL rendering detected"
MODELS = ["sptc-an-foznn", "sptc-nt-znn", "qp"]
IN_CI = os.environ.get("CI", "").lower() == "true"
ROOT = Path(__file__).resolve().parents[1]


def _require(ok: bool, reason: str) -> None:
    if ok:
        return
    if IN_CI:
        pytest.fail(f"CI=true but {reason}")
    pytest.skip(reason)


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
    from tests.conftest import free_port

    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    # Start paused: with software WebGL (swiftshader) a playing scene renders at a few frames/s and
    # Playwright's actions wait for frames.
    lab = Lab(server, ExperimentConfig(model="sptc-an-foznn"), MODELS, playing=False)
    loop = LabLoop(lab)
    loop.start()
    try:
        yield lab, f"http://127.0.0.1:{port}"
    finally:
        loop.stop()
        loop.join(5.0)
        server.stop()


@pytest.mark.browser
@pytest.mark.slow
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
            from app.lab.scene import display_name

            # 0) row layout: three arms a reach apart, each with its label and its error lens
            arms = lab.scene.arms
            assert [a.model for a in arms] == MODELS and lab.dd_layout.value == "row"
            bases = np.array([a.root.position for a in arms])
            gaps = np.linalg.norm(bases[:, None] - bases[None], axis=2)[np.triu_indices(3, 1)]
            assert gaps.min() >= lab.scene.spacing - 1e-9 and lab.scene.spacing > 0.8  # the Panda's reach
            for a in arms:
                assert a.label.visible and a.label_text.startswith(display_name(a.model))
                assert a.label.image.shape[0] > 50  # the label image was drawn
            for m in MODELS:  # the runs table in the page names every model
                wait_for(lambda m=m: page.locator("td").filter(has_text=display_name(m)).count() >= 1, 10,
                         f"{display_name(m)} in the runs table")
            lab.session.post("single_step")  # a few steps so the lens has a trace
            lab.session.post("single_step")
            wait_for(lambda: lab.runs[0].exp.k >= 2, 10, "two single steps")
            lab.session.single_step(300)
            wait_for(lambda: lab.runs[0].exp.k >= 300, 20, "300 steps")
            wait_for(lambda: all(a.lens_trace.visible and np.ptp(a.lens_trace.points.reshape(-1, 3), axis=0)[1:].max()
                                 > 0.01 * a.lens.width for a in lab.scene.arms), 10, "the error lens drawn")
            for a in arms:
                assert "lens: errors × " in a.label_text and a.lens_ref.visible
            log("row layout: labels, bases, lens")

            # 0b) the overlay layout and back, from the page
            page.get_by_label("Layout", exact=True).click()
            page.get_by_role("option", name="overlay", exact=True).click()
            wait_for(lambda: np.allclose([a.root.position for a in lab.scene.arms], 0.0)
                     and list(lab.scene.meshes[0].batched_scales) == [1.0, 0.0, 0.0], 10, "the overlay layout")
            # one base; the other models as skeletons (no coinciding surfaces), one label for all
            assert lab.scene.arms[1].skeleton.visible and not lab.scene.arms[1].label.visible
            wait_for(lambda: all(display_name(m) in lab.scene.arms[0].label_text for m in MODELS), 10,
                     "the overlay label to list every model")
            page.get_by_label("Layout", exact=True).click()
            page.get_by_role("option", name="row", exact=True).click()
            wait_for(lambda: np.allclose([a.root.position for a in lab.scene.arms], bases), 10, "back to rows")
            assert all(a.label.visible for a in lab.scene.arms)
            log("overlay and back")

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
            wait_for(lambda: lab.config is not None and lab.config.model == "znn"
                     and abs(lab.config.alpha - 0.45) < 1e-9
                     and lab.run_id > run_before, 10, "the run to restart with model znn, α = 0.45")
            log("server restarted the run")
            assert [r.model for r in lab.runs] == ["znn", "sptc-nt-znn", "qp"]
            assert lab.runs[0].exp.config.alpha == pytest.approx(0.45)
            # ... and the page shows it (the status markdown is pushed by the server)
            page.get_by_text("models: znn, sptc-nt-znn, qp", exact=False).first.wait_for(timeout=10_000)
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
            page2 = browser.new_page(viewport={"width": 1400, "height": 900})  # (a narrow tab docks the panel)
            page2.goto(url)
            try:
                page2.get_by_text("models: znn, sptc-nt-znn, qp", exact=False).first.wait_for(timeout=90_000)
            except Exception:
                page2.screenshot(path=str(out_dir / "tab2-not-ready.png"), timeout=120_000)
                print("tab 2 status:", page2.get_by_text("Run #", exact=False).all_text_contents(), flush=True)
                raise
            wait_for(lambda: len(lab.server.get_clients()) >= 2, 10, "two connected clients")
            log("second tab sees the same run")
            page2.close()
            wait_for(lambda: len(lab.server.get_clients()) == 1, 10, "the second client to leave")
            lab.toggle_play()
            t1 = lab.sim_time
            wait_for(lambda: lab.sim_time > t1 or not any(r.active for r in lab.runs), 10,
                     "the run to go on after a disconnect")
            assert lab.log.count == 0, lab.log.summaries()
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
            x1 = min(img.shape[1], x0 + int(box["width"]), 1200 - 440)  # left of the docked panels
            pixels = img[y0:y0 + int(box["height"]), x0:x1]
            assert pixels.shape[0] > 100 and pixels.shape[1] > 100
            assert pixels.std() > 5.0, "the 3D canvas looks uniform (blank)"
            # several distinct colours: arm, grid, path, background
            assert len(np.unique(pixels.reshape(-1, 3)[::97], axis=0)) > 20
            assert shot.stat().st_size > 10_000
            assert not errors, f"page errors: {errors}"
        finally:
            browser.close()
    assert lab.pushes > 0
