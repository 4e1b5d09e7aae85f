"""A network file uploaded in the lab (app.lab.netupload; issue 22 part 2), no browser: a real viser
server, the check in a thread of the lab process (no stepping child here; the browser test has one)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

viser = pytest.importorskip("viser")

import solvers  # noqa: E402
from app.lab import Lab  # noqa: E402
from app.lab.netupload import read_upload  # noqa: E402
from robots.control import ExperimentConfig  # noqa: E402
from tests.conftest import free_port  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
GOOD = (ROOT / "examples" / "my_znn.py").read_text().replace('name="my-znn"', 'name="upload-znn"')

BAD_INDEX = '''from numba import njit
from solvers.network import ZEROING, Network, Param


@njit(cache=True)
def activation(t, dt, eps, z, prm, g):
    for i in range(eps.shape[0] + 1):
        g[i] = prm[0] * eps[i]


NETWORK = Network(name="bad-upload", display="Bad", family=ZEROING, color=(200, 0, 0), source="bad",
                  activation=activation, params=(Param("gamma", 2.0, lo=0.0, lo_open=True),))
'''


class FakeClock:
    def __init__(self, t: float = 1000.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


def _lab(allow: bool) -> Lab:
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    cfg = ExperimentConfig(model="znn", duration=2.0, dt=1e-3)
    return Lab(server, cfg, ["znn"], clock=FakeClock(), background_load=False, allow_upload_code=allow)


def _until(lab: Lab, pred, timeout: float = 600.0) -> None:
    end = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < end, "timed out"
        lab.session.clock.t += 1.0 / 30.0
        lab.update()
        time.sleep(0.05)


def test_read_upload_refuses_what_is_not_a_network_file():
    for name, content, why in (("net.txt", b"x", "Python file"), ("net.py", b"\xff\xfe", "UTF-8"),
                               ("net.py", b"#" * 300_000, "bytes")):
        with pytest.raises(ValueError, match=why):
            read_upload(name, content)


def test_upload_is_off_without_the_flag():
    lab = _lab(False)
    try:
        assert "--allow-upload-code" in lab.md_net.content and not hasattr(lab, "up_net")
        assert not lab.upload_network("up.py", GOOD.encode())
        assert "upload-znn" not in solvers.MODELS
    finally:
        lab.server.stop()


@pytest.mark.slow
def test_upload_good_bad_and_again(tmp_path):
    lab = _lab(True)
    try:
        _until(lab, lambda: lab.runs and lab.runs[0].exp.k > 0, 30)
        # bad: refused at once with the file's line (step 1, the load checks); the lab goes on
        assert not lab.upload_network("broken.py", b"def f(:\n")
        assert "broken.py not used" in lab.md_net.content and "line 1" in lab.md_net.content
        assert not lab.upload_network("bad_index.py", BAD_INDEX.encode())
        assert "writes outside its output" in lab.md_net.content and "(line 8)" in lab.md_net.content
        assert "bad-upload" not in solvers.MODELS and lab.runs[0].status == "running"
        # good: checked (compile + ẏ vs numpy), then in the model list
        assert lab.upload_network("up.py", GOOD.encode())
        assert "⏳" in lab.md_net.content
        k0 = lab.runs[0].exp.k
        _until(lab, lambda: lab.session.upload_id >= 1)
        assert lab.runs[0].exp.k > k0  # the runs went on during the check
        assert "✅" in lab.md_net.content and "ẏ vs numpy" in lab.md_net.content, lab.md_net.content
        assert "upload-znn" in solvers.MODELS and "upload-znn" in lab.cb_models
        assert "upload-znn" in tuple(lab.controls.handles["model"].options)
        lab.cb_models["upload-znn"].value = True
        lab.session._dirty_at = -1e9
        _until(lab, lambda: "upload-znn" in lab.session.models, 120)
        settings = lab.session.settings_id
        # the same file again, another default: it replaces the network under the same name
        assert lab.upload_network("up.py", GOOD.replace('Param("beta", 1.0', 'Param("beta", 3.0').encode())
        _until(lab, lambda: lab.session.upload_id >= 2)
        assert "replaced" in lab.md_net.content, lab.md_net.content
        _until(lab, lambda: lab.session.settings_id > settings, 120)  # its runs restarted with the new code
        run = next(r for r in lab.runs if r.model == "upload-znn")
        assert run.exp.stepper.prm[1] == 3.0 and "beta=3" in lab.md_status.content
    finally:
        lab.server.stop()
        solvers.MODELS.pop("upload-znn", None)
