"""Two Chromium pages on one lab server (Playwright), and values no control may accept.

* An edit in page 1 shows in page 2.
* Typed into page 1's number fields: NaN, inf, 1e30, −1e30 and out-of-range numbers (the page's
  number field sends some, edits or drops others); the server always holds a valid value and both
  pages show it. Then a third, bare websocket client (``tests.viser_raw_client``: it sends what a
  browser sends, but any value) sends NaN, ±inf, ±1e30, out-of-range numbers and unknown dropdown
  options. Each is refused: the server keeps the last valid value and both pages show it. Neither
  page loses its connection (the server's client ids are the same, no new connection, and each
  page's panel still says "Connected").
* Seven models (the six Table 1 networks and qp) at 1400×900, and the README's four side by side:
  the 3D canvas is the size the layout geometry assumes (``app.lab.layout.CANVAS_PX``,
  tests/test_lab_layout.py), and a screenshot is saved without viser's "Software WebGL rendering"
  notice (to $LAB_SCREENSHOT_DIR, else pytest's tmp dir; ``LAB_SCREENSHOT_DIR=static`` retakes the
  README's static/screenshot-7models.png and static/screenshot.png).
"""

from __future__ import annotations

import math
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from tests.test_lab_browser import (
    CHROMIUM,
    CHROMIUM_ARGS,
    NO_SOFTWARE_WEBGL_NOTICE,
    SOFTWARE_WEBGL_NOTICE,
    _require,
    wait_for,
)

TABLE1_AND_QP = ["fo-gnn", "pragnn", "sptc-nt-znn", "nifznn", "ptc-foznn", "sptc-an-foznn", "qp"]
SIDE_BY_SIDE = ["sptc-an-foznn", "sptc-nt-znn", "ptc-foznn", "qp"]  # the README: python -m app --also …


def _playwright():
    _require(Path(CHROMIUM).exists() or shutil.which("chromium") is not None, f"Chromium not found at {CHROMIUM}")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _require(False, "playwright (python) is not installed")
    return sync_playwright


def _serve(models: list[str]):
    import viser

    from app.lab import Lab, LabLoop
    from robots.control import ExperimentConfig
    from tests.conftest import free_port

    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    lab = Lab(server, ExperimentConfig(model=models[0]), models, playing=False)  # paused: see test_lab_browser
    loop = LabLoop(lab)
    loop.start()
    return lab, loop, server, f"http://127.0.0.1:{port}"


@pytest.fixture()
def two_model_lab():
    lab, loop, server, url = _serve(["sptc-an-foznn", "qp"])
    try:
        yield lab, url
    finally:
        loop.stop()
        loop.join(5.0)
        server.stop()


LABELS = {"Noise amplitude": "noise_amplitude", "Seed": "seed", "dt [s]": "dt"}
HANDLES: dict = {}  # label → the lab's handle (the page's input has the handle's uuid as its id)


def _number(page, label: str):
    return page.locator(f"input[id='{HANDLES[label]._impl.uuid}']")


def _shown(page, label: str) -> float:
    text = _number(page, label).input_value(timeout=60_000).replace(",", "")
    return float(text) if text else math.nan


@pytest.mark.browser
@pytest.mark.slow
def test_two_pages_share_edits_and_survive_bad_values(two_model_lab, tmp_path):
    sync_playwright = _playwright()
    from tests.viser_raw_client import RawClient

    lab, url = two_model_lab
    h = lab.controls.handles
    HANDLES.update({label: h[name] for label, name in LABELS.items()})
    t_start = time.monotonic()

    def log(what: str) -> None:  # phase timings and the clients (shown with pytest -s)
        print(f"[{time.monotonic() - t_start:5.1f} s] {what} · clients {sorted(lab.server.get_clients())}", flush=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            errors: list[str] = []
            pages = []
            for size in ((1400, 900), (1000, 700)):  # one after the other: software WebGL on 2 cores
                page = browser.new_page(viewport={"width": size[0], "height": size[1]})
                page.on("pageerror", lambda e: errors.append(str(e)))
                page.goto(url)
                try:
                    page.get_by_text("Run #", exact=False).first.wait_for(timeout=120_000)
                except Exception:
                    page.screenshot(path=str(tmp_path / f"page{len(pages) + 1}-not-ready.png"), timeout=120_000)
                    raise
                pages.append(page)
            wait_for(lambda: len(lab.server.get_clients()) == 2, 20, "two connected clients")
            ids, seen = set(lab.server.get_clients()), lab.clients_seen
            log("two pages connected")
            p1, p2 = pages

            # an edit in page 1 shows in page 2 (and reaches the server)
            _number(p1, "Noise amplitude").fill("0.5")
            _number(p1, "Noise amplitude").press("Enter")
            wait_for(lambda: h["noise_amplitude"].value == 0.5, 10, "the server to take noise amplitude 0.5")
            log("page 1: noise amplitude 0.5")
            wait_for(lambda: _shown(p2, "Noise amplitude") == 0.5, 60, "page 2 to show 0.5")
            _number(p1, "Seed").fill("3")
            _number(p1, "Seed").press("Enter")
            log("page 2 shows it; page 1: seed 3")
            wait_for(lambda: h["seed"].value == 3.0, 10, "seed 3 on the server")
            log("server: seed 3")
            wait_for(lambda: _shown(p2, "Seed") == 3, 60, "seed 3 in page 2")
            log("page 2: seed 3")
            wait_for(lambda: lab.config.seed == 3 and lab.config.noise_amplitude == 0.5, 10, "the run to restart")

            # typed into page 1. The page's number field keeps some from being sent (NaN, inf: the
            # field then shows what was typed, nothing is applied) and edits others before it sends
            # them (it may drop an "e", clamps to the field's min on blur): whatever reaches the
            # server is checked. After each, the server holds a valid value; each field's last
            # edit is a number, after which both pages show what the server holds.
            names = {"Seed": "seed", "dt [s]": "dt"}
            specs = {s.name: s for s in lab.controls.specs}
            for label, text in [("Seed", "NaN"), ("Seed", "inf"), ("Seed", "-1e30"), ("Seed", "1e30"), ("Seed", "-5"),
                                ("dt [s]", "NaN"), ("dt [s]", "-1e30"), ("dt [s]", "0")]:
                name = names[label]
                box = _number(p1, label)
                box.fill(text)
                box.press("Enter")
                box.blur()
                time.sleep(1.0)
                assert lab.controls.refusal(specs[name], h[name].value) is None, (label, text, h[name].value)
                log(f"typed {text!r} into {label}: the server holds {h[name].value!r}; page 1 shows "
                    f"{_number(p1, label).input_value()!r}")
            for label, name in names.items():
                for k, page in enumerate(pages):
                    try:
                        # the page shows the value rounded to the field's display precision (7 decimals:
                        # dt = 1e-9, the field's minimum after a clamp, shows as 0.0000000)
                        wait_for(lambda page=page, label=label, name=name: _shown(page, label) == pytest.approx(
                            float(h[name].value), rel=1e-6, abs=1e-7), 60, f"{label} shown as the server holds it")
                    except Exception:
                        print("DEBUG page", k + 1, page.evaluate("() => [...document.querySelectorAll('label')]"
                                                                ".map(l => l.textContent).join('|')"))
                        page.screenshot(path=str(tmp_path / f"page{k + 1}-fail.png"), timeout=120_000)
                        raise
            lab.controls.set_values({"seed": 3, "noise_amplitude": 0.5, "dt": 1e-4})  # known valid values
            for page in pages:
                wait_for(lambda page=page: _shown(page, "Seed") == 3 and _shown(page, "Noise amplitude") == 0.5,
                         60, "both pages to show seed 3, noise amplitude 0.5")
            raw = RawClient(url)
            try:
                wait_for(lambda: len(lab.server.get_clients()) == 3, 10, "the bare client to connect")
                refused0 = lab.controls.guard.count
                bad = [("seed", 1e30), ("seed", -1e30), ("seed", math.nan), ("seed", math.inf), ("seed", 2.0 ** 64),
                       ("noise_amplitude", math.nan), ("noise_amplitude", -math.inf), ("noise_amplitude", -1.0),
                       ("alpha", 5.0), ("alpha", math.nan), ("gamma", 0.0), ("model", "kuka"), ("robot", "1e30"),
                       ("noise", "")]
                for name, value in bad:
                    raw.set_value(h[name], value)
                for handle, value in ((lab.dd_layout, "spiral"), (lab.dd_lens, "nan"), (lab.dd_speed, "1e30×")):
                    raw.set_value(handle, value)
                n_bad = len(bad) + 3
                wait_for(lambda: lab.controls.guard.count >= refused0 + n_bad, 10, "every bad value refused")
                assert raw.closed is None
            finally:
                raw.close()
            assert lab.controls.guard.count >= refused0 + n_bad  # (+ any late edit of page 1 refused meanwhile)
            assert h["seed"].value == 3.0 and h["noise_amplitude"].value == 0.5 and h["alpha"].value == 0.5
            assert (h["model"].value, h["robot"].value, h["noise"].value) == ("sptc-an-foznn", "panda", "cos+white")
            assert (lab.dd_layout.value, lab.dd_lens.value, lab.dd_speed.value) == ("row", "auto", "1×")
            for page in pages:
                wait_for(lambda page=page: _shown(page, "Seed") == 3 and _shown(page, "Noise amplitude") == 0.5, 60,
                         "both pages still show the last valid values")
                assert page.get_by_label("Model", exact=True).input_value() == "sptc-an-foznn"

            # both pages kept their connections: the same client ids, no new connection, "Connected"
            wait_for(lambda: len(lab.server.get_clients()) == 2, 10, "the bare client to leave")
            assert set(lab.server.get_clients()) == ids and lab.clients_seen == seen + 1  # + the bare client
            for page in pages:
                assert page.get_by_text("Connected", exact=True).first.is_visible()
            # ... and still share edits
            _number(p2, "Seed").fill("4")
            _number(p2, "Seed").press("Enter")
            wait_for(lambda: _shown(p1, "Seed") == 4, 60, "page 1 to show page 2's seed 4")
            assert lab.config is not None and lab.log.count == 0, lab.log.summaries()
            assert "refused" in lab.md_refused.content and lab.md_refused.visible
            assert not errors, errors
        finally:
            browser.close()


@pytest.mark.browser
@pytest.mark.slow
@pytest.mark.parametrize(("models", "steps", "name"), [(TABLE1_AND_QP, 3000, "screenshot-7models.png"),
                                                      (SIDE_BY_SIDE, 60000, "screenshot.png")],
                         ids=["seven-models", "side-by-side"])
def test_screenshots_at_1400x900(tmp_path, models, steps, name):
    sync_playwright = _playwright()
    from PIL import Image

    from app.lab import layout as L

    lab, loop, server, url = _serve(models)
    out_dir = Path(os.environ.get("LAB_SCREENSHOT_DIR", tmp_path))
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        lab.session.single_step(steps)  # 0.3 s (6 s) of the heart: a trace in every lens
        # (the stepping process compiles the models first when numba's cache is cold: minutes under load)
        wait_for(lambda: lab.runs[0].exp.k >= steps or not lab.runs[0].active, 600 + steps / 100, f"{steps} steps")
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            try:
                page = browser.new_page(viewport={"width": L.WINDOW_PX[0], "height": L.WINDOW_PX[1]})
                page.add_init_script(NO_SOFTWARE_WEBGL_NOTICE)
                page.goto(url)
                page.get_by_text("Run #", exact=False).first.wait_for(timeout=90_000)
                wait_for(lambda: len(lab.server.get_clients()) == 1, 20, "the client")
                box = page.evaluate("""() => {
                    let best = null;
                    for (const c of document.querySelectorAll('canvas')) {
                        const r = c.getBoundingClientRect();
                        if (!best || r.width * r.height > best.width * best.height)
                            best = {width: r.width, height: r.height};
                    }
                    return best; }""")
                # the canvas the layout test projects onto
                assert (round(box["width"]), round(box["height"])) == L.CANVAS_PX, box
                for m in models:  # the scoreboard lists every model
                    from app.lab.readouts import display_name

                    page.locator("td").filter(has_text=display_name(m)).first.wait_for(timeout=20_000)
                time.sleep(5)  # the label images and the lens traces arrive
                shot = out_dir / name
                assert page.get_by_text(SOFTWARE_WEBGL_NOTICE).count() == 0
                page.screenshot(path=str(shot), timeout=180_000)
            finally:
                browser.close()
        img = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
        assert img.shape[:2] == (L.WINDOW_PX[1], L.WINDOW_PX[0]) and img[:, :L.CANVAS_PX[0]].std() > 5.0
        assert all(a.label.visible and a.label_text for a in lab.scene.arms) and len(lab.scene.arms) == len(models)
    finally:
        loop.stop()
        loop.join(5.0)
        server.stop()
