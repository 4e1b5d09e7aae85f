"""The lab's obstacles in Debian's Chromium (Playwright): press "Add obstacle" in the page; the
server has the sphere and its gizmo, the page draws it (red pixels appear in the 3D canvas), the
clearance readout names the model and a distance, the clearance tab opens; "Remove obstacle"
takes it away. A screenshot goes to $LAB_SCREENSHOT_DIR (or pytest's tmp dir) as
screenshot-obstacles.png.

Skips (with the reason) when Chromium or Playwright is missing, except under CI=true.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.test_lab_browser import CHROMIUM, CHROMIUM_ARGS, _require, wait_for


@pytest.fixture()
def lab_server():
    import viser

    from app.lab import Lab, LabLoop
    from robots.control import ExperimentConfig
    from tests.conftest import free_port

    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    lab = Lab(server, ExperimentConfig(model="qp"), ["qp"], playing=False)  # paused: software WebGL is slow
    loop = LabLoop(lab)
    loop.start()
    try:
        yield lab, f"http://127.0.0.1:{port}"
    finally:
        loop.stop()
        loop.join(5.0)
        server.stop()


def _canvas_box(page) -> dict:
    return page.evaluate("""() => {
        let best = null;
        for (const c of document.querySelectorAll('canvas')) {
            const r = c.getBoundingClientRect();
            if (!best || r.width * r.height > best.width * best.height)
                best = {x: r.x, y: r.y, width: r.width, height: r.height};
        }
        return best; }""")


def _red_pixels(path: Path, box: dict, right_edge: int) -> int:
    from PIL import Image

    img = np.asarray(Image.open(path).convert("RGB"), dtype=float)
    x0, y0 = int(box["x"]), int(box["y"])
    px = img[y0:y0 + int(box["height"]), x0:min(img.shape[1], x0 + int(box["width"]), right_edge)]
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    return int(np.count_nonzero((r > g + 50) & (r > b + 50)))


@pytest.mark.browser
@pytest.mark.slow
def test_add_obstacle_in_chromium(lab_server, tmp_path):
    _require(Path(CHROMIUM).exists() or shutil.which("chromium") is not None, f"Chromium not found at {CHROMIUM}")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _require(False, "playwright (python) is not installed")
    lab, url = lab_server
    out_dir = Path(os.environ.get("LAB_SCREENSHOT_DIR", tmp_path))
    out_dir.mkdir(parents=True, exist_ok=True)
    width, height = 1400, 900
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)
            page.get_by_text("Run #", exact=False).first.wait_for(timeout=60_000)
            page.get_by_text("no obstacles", exact=False).first.wait_for(timeout=20_000)
            box = _canvas_box(page)
            before = out_dir / "before-obstacle.png"
            page.screenshot(path=str(before), timeout=180_000)
            red0 = _red_pixels(before, box, width - 440)

            page.get_by_role("button", name="Add obstacle", exact=True).click()
            wait_for(lambda: len(lab.obstacles.set) == 1 and len(lab.obstacles._balls[0]) == 1, 20,
                     "the server to add the obstacle and its gizmo")
            holder, ball = lab.obstacles._balls[0][0]
            assert np.allclose(holder.position, lab.obstacles.set.positions(0.0)[0])
            assert ball.opacity is not None and ball.opacity < 1.0  # translucent
            # the readout in the page: the model, a distance in mm, on the collision meshes
            page.get_by_text("Clearance", exact=False).first.wait_for(timeout=20_000)
            page.get_by_text("QP (exact):", exact=False).first.wait_for(timeout=20_000)
            text = lab.obstacles.md_clearance.content
            assert " mm** now (panda_" in text and "obstacle 1" in text, text
            d_now = lab.obstacles.last[0][0]
            assert 0.0 < d_now < 1.0
            # the orientation triads are there: the end effector's and the target's
            assert len(lab.triads.nodes) == 1 and lab.triads.nodes[0][1].visible

            def drawn():
                shot = out_dir / "with-obstacle.png"
                page.screenshot(path=str(shot), timeout=180_000)
                return _red_pixels(shot, box, width - 440) > red0 + 200

            wait_for(drawn, 30, "the red sphere in the 3D canvas", interval=1.0)
            page.get_by_role("tab", name="clearance").click()
            shot = out_dir / "screenshot-obstacles.png"
            page.screenshot(path=str(shot), timeout=180_000)
            assert shot.stat().st_size > 10_000

            page.get_by_role("button", name="Remove obstacle", exact=True).click()
            wait_for(lambda: len(lab.obstacles.set) == 0 and not lab.obstacles._balls[0], 20, "the removal")
            page.get_by_text("no obstacles", exact=False).first.wait_for(timeout=20_000)
            assert not errors, f"page errors: {errors}"
            assert lab.log.count == 0, lab.log.summaries()
        finally:
            browser.close()
