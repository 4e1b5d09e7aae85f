"""The lab as a workbench, in Chromium (issue 22 parts 1 and 2): a plugin's parameter typed into its
control shows in the run header (live, and in the next run); a network file uploaded, good and bad
(``allow_upload_code``), with the runs stepping in the child process meanwhile."""

from __future__ import annotations

import shutil
import time
import uuid
from pathlib import Path

import pytest

from app.lab.netupload import UPLOAD_DIR
from tests.test_lab_browser import CHROMIUM, CHROMIUM_ARGS, _require, wait_for

ROOT = Path(__file__).resolve().parents[1]
GOOD = (ROOT / "examples" / "my_znn.py").read_text().replace('name="my-znn"', 'name="upload-znn"').replace(
    'display="My ZNN (tanh)"', 'display="Uploaded ZNN"')
BAD = 'from numba import njit\n\nNETWORK = Network(name="x"\n'  # a syntax error at line 3


@pytest.fixture()
def workbench():
    import viser

    from app.lab import Lab, LabLoop
    from robots.control import ExperimentConfig
    from solvers.plugins import load_file
    from tests.conftest import free_port

    load_file(ROOT / "examples" / "my_znn.py")
    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    lab = Lab(server, ExperimentConfig(model="my-znn"), ["my-znn"], playing=False, allow_upload_code=True)
    loop = LabLoop(lab)  # the runs step in the child process (app.lab.worker, app.lab.remote)
    loop.start()
    try:
        yield lab, f"http://127.0.0.1:{port}"
    finally:
        loop.stop()
        loop.join(5.0)
        server.stop()


@pytest.mark.browser
@pytest.mark.slow
def test_plugin_parameter_and_upload_in_chromium(workbench, tmp_path):
    _require(Path(CHROMIUM).exists() or shutil.which("chromium") is not None, f"Chromium not found at {CHROMIUM}")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _require(False, "playwright (python) is not installed")
    lab, url = workbench
    # a file name of its own: an upload of the same name and text is compiled from numba's cache in
    # well under a second, and its "load checks passed" line is replaced before the page shows it
    # (CI's full run uploads up.py earlier, in test_lab_netupload)
    good, bad = tmp_path / f"up_{uuid.uuid4().hex[:12]}.py", tmp_path / "broken.py"
    good.write_text(GOOD)
    bad.write_text(BAD)
    t0 = time.monotonic()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)
            page.get_by_text("Run #", exact=False).first.wait_for(timeout=60_000)
            wait_for(lambda: lab.session.worker is not None and lab.session.worker.ready.is_set(), 300,
                     "the stepping process")
            page.get_by_text("my-znn: gamma=2 (shared) · beta=1 · width=0.1", exact=False).first.wait_for(
                timeout=60_000)
            # 1) the plugin's β typed into its control: the kernel reads it, the header shows it
            beta = lab.netparams.handles[("my-znn", "beta")][0]
            field = page.locator(f"input[id='{beta._impl.uuid}']")
            field.fill("2.5")
            field.press("Enter")
            wait_for(lambda: lab.runs[0].exp.stepper.prm[1] == 2.5, 60, "β = 2.5 in the run's prm")
            page.get_by_text("beta=2.5", exact=False).first.wait_for(timeout=30_000)
            run_id = lab.run_id
            lab.session.post("reset")  # the next run keeps it
            wait_for(lambda: lab.run_id > run_id, 30, "the next run")
            page.get_by_text(f"Run #{lab.run_id}", exact=False).first.wait_for(timeout=30_000)
            assert "beta=2.5" in lab.md_status.content and lab.runs[0].exp.stepper.prm[1] == 2.5
            # ... and a refused value (β ≥ 0) is reverted in the page
            field.fill("-3")
            field.press("Enter")
            wait_for(lambda: field.input_value() == "2.5", 30, "−3 refused, 2.5 shown again")
            print(f"[{time.monotonic() - t0:5.1f} s] plugin parameter", flush=True)

            # 2) a bad upload: the file's line in the panel; the lab goes on
            uploads = page.locator("input[type='file']")
            net_input = uploads.nth(uploads.count() - 1)  # the last upload button: "Upload network (.py)"
            net_input.set_input_files(str(bad))
            page.get_by_text("broken.py not used", exact=False).first.wait_for(timeout=60_000)
            assert "line 3" in lab.md_net.content
            page.get_by_text("line 3", exact=False).first.wait_for(timeout=10_000)
            # 3) a good upload: compiled and checked in the stepping process, then in the model list
            lab.session.post("play")
            net_input.set_input_files(str(good))
            page.get_by_text("load checks passed", exact=False).first.wait_for(timeout=60_000)
            wait_for(lambda: lab.runs[0].exp.k > 0, 60, "the runs stepping during the check")
            page.get_by_text("added to the model list", exact=False).first.wait_for(timeout=600_000)
            assert "upload-znn" in lab.cb_models and lab.runs[0].status in ("running", "done")
            page.get_by_text("Uploaded ZNN", exact=False).first.wait_for(timeout=30_000)
            print(f"[{time.monotonic() - t0:5.1f} s] uploads", flush=True)
            page.screenshot(path=str(tmp_path / "workbench.png"))
            assert not errors, errors
            assert lab.log.count == 0, lab.log.summaries()
        finally:
            browser.close()
            (UPLOAD_DIR / good.name).unlink(missing_ok=True)
