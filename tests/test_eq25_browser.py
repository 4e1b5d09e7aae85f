"""Issue 22 parts 3–4 in Debian's Chromium (Playwright): the eq. (25) page with two networks advancing,
and a 3-seed Monte-Carlo from its button to the box plot. Saves the README's screenshots to
$LAB_SCREENSHOT_DIR (default: pytest's tmp dir): screenshot-eq25.png, screenshot-montecarlo.png.

Skips (with the reason) when Chromium or Playwright is missing, except under CI=true.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import pytest

from tests.test_lab_browser import CHROMIUM, CHROMIUM_ARGS, _require, wait_for

MODELS = ["sptc-an-foznn", "sptc-nt-znn"]
PANEL = {"x": 870, "y": 0, "width": 630, "height": 950}  # the docked panel (the page shows no robot)


def _input(page, handle):
    return page.locator(f"input[id='{handle._impl.uuid}']")


@pytest.fixture()
def eq25_server(tmp_path):
    import viser

    from app.lab.eq25_runs import paper_s4
    from app.lab.eq25_view import Eq25Lab
    from app.lab.montecarlo import MonteCarlo
    from app.lab.server import LabLoop
    from robots.control import ExperimentConfig
    from tests.conftest import free_port

    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    # §4's third noise, δ = 0.5 n̄(t): random, so the seeds of the Monte-Carlo differ
    cfg = dataclasses.replace(paper_s4(ExperimentConfig()), noise="white", noise_amplitude=0.5)
    # started paused (as tests/test_lab_browser.py): with software WebGL a page whose charts update renders
    # a few frames per second, and Playwright's screenshots wait for frames; the test plays it from the page
    # and its charts at 1 Hz, readouts at 2 Hz (the page's defaults: 4 and 8 Hz), at 4× (t > t_c sooner)
    lab = Eq25Lab(server, cfg, MODELS, montecarlo=MonteCarlo(root=tmp_path / "mc", workers=1), playing=False,
                  plot_hz=1.0, label_hz=2.0, speed="4×")
    loop = LabLoop(lab)
    loop.start()
    try:
        yield lab, f"http://127.0.0.1:{port}"
    finally:
        lab.montecarlo.mc.cancel()
        lab.montecarlo.mc.wait(60)
        loop.stop()
        loop.join(5.0)
        server.stop()


@pytest.mark.browser
@pytest.mark.slow
def test_eq25_page_and_montecarlo_in_chromium(eq25_server, tmp_path):
    _require(Path(CHROMIUM).exists(), f"Chromium not found at {CHROMIUM}")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _require(False, "playwright (python) is not installed")
    import numpy as np

    from app.lab.readouts import display_name

    lab, url = eq25_server
    out_dir = Path(os.environ.get("LAB_SCREENSHOT_DIR", tmp_path))
    out_dir.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1500, "height": 950})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)
            # the header names eq. (25); the status line names the run and both networks
            page.get_by_text("the paper's eq. (25)", exact=False).first.wait_for(timeout=60_000)
            page.get_by_text("models: sptc-an-foznn, sptc-nt-znn", exact=False).first.wait_for(timeout=60_000)
            for m in MODELS:
                wait_for(lambda m=m: page.locator("td").filter(has_text=display_name(m)).count() >= 1, 30,
                         f"{display_name(m)} in the runs table")
            assert page.get_by_text("Problem", exact=True).count() >= 1  # the robot / eq. (25) switch

            # two networks advancing (Play from the page): both runs step in lock-step, the page's sim time moves
            runs = lab.session.runs
            def cells(m: str) -> list[str]:  # the runs table's row of network m in the page
                row = page.locator("tr").filter(has=page.locator("td", has_text=display_name(m))).first
                return row.locator("td").all_inner_texts()

            shown0 = {m: cells(m) for m in MODELS}
            page.get_by_role("button", name="Play", exact=True).click()
            wait_for(lambda: runs.k > 200, 120, "the runs to take 200 steps")
            k0 = [r.stepper.k for r in runs.runs]
            time.sleep(2.0)
            k1 = [r.stepper.k for r in runs.runs]
            assert all(b > a for a, b in zip(k0, k1, strict=True)) and k1[0] == k1[1]
            assert all(r.status == "running" for r in runs.runs)
            for m in MODELS:  # each network's ‖ε‖ and error cells change in the page
                wait_for(lambda m=m: cells(m)[2:4] != shown0[m][2:4], 90, f"{m}'s row to change in the page", 1.0)
            v = runs.history.view()
            assert np.isfinite(v["q"]).all() and np.isfinite(v["residual"]).all()  # both networks, x and ‖ε‖
            assert np.isfinite(v["w"][:, :2]).all()  # x*(t) from daqp
            wait_for(lambda: lab.session.sim_time > 4.0, 60, "t > 4 s (past t_c = 1 s) for the screenshot")
            lab.session.post("pause")  # (from here: a playing page with software WebGL answers slowly)
            wait_for(lambda: not lab.session.playing, 30, "the pause")
            page.get_by_role("button", name="Play", exact=True).wait_for(timeout=90_000)  # the page is paused
            time.sleep(2.0)
            page.screenshot(path=str(out_dir / "screenshot-eq25.png"), timeout=120_000, clip=PANEL)

            # a 3-seed Monte-Carlo from the button to its box plot
            n_input = _input(page, lab.montecarlo.n)
            n_input.scroll_into_view_if_needed()
            n_input.fill("3")
            n_input.press("Enter")
            wait_for(lambda: int(lab.montecarlo.n.value) == 3, 20, "N = 3 to reach the server")
            page.get_by_role("button", name="Run N seeds").click()
            mc = lab.montecarlo.mc
            wait_for(lambda: mc.status in ("starting", "running"), 20, "the Monte-Carlo to start")
            lab.session.post("play")  # the live runs go on beside the sweep
            wait_for(lambda: mc.done >= 1 or not mc.running, 600, "the first Monte-Carlo run", 1.0)
            steps0 = lab.session.total_steps
            time.sleep(2.0)
            assert lab.session.total_steps > steps0  # the live runs go on meanwhile
            wait_for(lambda: mc.status in ("done", "error", "cancelled"), 600, "the Monte-Carlo to end", 1.0)
            lab.session.post("pause")
            assert mc.status == "done", mc.message
            res = mc.result
            assert sorted(res.values) == sorted(MODELS)
            for m in MODELS:
                errs = res.values[m]["max_error_after_tc"]
                assert len(errs) == 3 and len(set(errs)) == 3  # three seeds, three different runs (white noise)
            img = page.locator("img").last
            img.wait_for(timeout=60_000)
            img.scroll_into_view_if_needed()
            page.get_by_text("median ‖ε‖ after t_c", exact=False).first.wait_for(timeout=30_000)
            assert not page.get_by_role("button", name="Download the sweep folder (zip)").is_disabled()
            sent: list = []  # the zip the click sends to this browser (viser's send_file_download)
            original = lab.montecarlo.download

            def download(client) -> None:
                name, blob = lab.montecarlo.mc.zip_bytes()
                sent.append((client.client_id if client is not None else None, name, len(blob)))
                original(client)

            lab.montecarlo.download = download
            page.get_by_role("button", name="Download the sweep folder (zip)").click()
            wait_for(lambda: sent, 60, "the click on the zip download")
            assert sent[0][0] is not None and sent[0][1].endswith(".zip") and sent[0][2] > 1000
            assert not lab.log.count, lab.log.summaries(3)
            time.sleep(1.0)
            page.set_viewport_size({"width": 1500, "height": 1500})  # room for the folder in the panel
            time.sleep(2.0)
            img.scroll_into_view_if_needed()
            page.screenshot(path=str(out_dir / "screenshot-montecarlo.png"), timeout=120_000,
                            clip={**PANEL, "height": 1500})
            assert not errors, errors
        finally:
            browser.close()
