"""The networks' own parameters as lab controls (app.lab.netparams; issue 22 part 1), no browser:
a real viser server, a fake clock, the runs stepped in process."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

viser = pytest.importorskip("viser")

import solvers  # noqa: E402
from app.lab import Lab  # noqa: E402
from app.lab.netparams import control_kind, refusal  # noqa: E402
from robots.control import ExperimentConfig  # noqa: E402
from solvers.network import Param  # noqa: E402
from tests.conftest import free_port  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SBP = "znn/sign-bi-power"


class FakeClock:
    def __init__(self, t: float = 1000.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


def test_control_kind_and_refusal_from_the_declaration():
    assert control_kind(Param("r", 0.5, lo=0.0, hi=1.0, lo_open=True, hi_open=True)) == "slider"
    assert control_kind(Param("k", 1.0, lo=1e-3, hi=10.0)) == "log"  # four decades
    assert control_kind(Param("k", 1.0, lo=1.0, hi=50.0)) == "slider"  # under two decades
    assert control_kind(Param("beta", 1.0, lo=0.0)) == "number"  # open-ended
    r = Param("r", 0.5, lo=0.0, hi=1.0, lo_open=True, hi_open=True)
    for bad in (math.nan, math.inf, -math.inf, 0.0, 1.0, 1.5, "x", True):
        assert refusal(r, "slider", bad) is not None, bad
    assert refusal(r, "slider", 0.25) is None
    k = Param("k", 1.0, lo=1e-3, hi=10.0)
    assert refusal(k, "log", 0.5) is None  # 10^0.5
    assert "k must be in" in refusal(k, "log", 2.0)  # 100 > 10


@pytest.fixture()
def lab():
    from solvers.plugins import load_file

    load_file(ROOT / "examples" / "my_znn.py")
    solvers.get_spec(SBP)  # the composed network, registered on first use
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    cfg = ExperimentConfig(model="my-znn", duration=2.0, dt=1e-3)
    lab = Lab(server, cfg, ["my-znn", SBP, "qp"], clock=FakeClock(), background_load=False, playing=True)
    yield lab
    server.stop()


def run_of(lab: Lab, model: str):
    return next(r for r in lab.runs if r.model == model)


def _frames(lab: Lab, n: int) -> None:
    for _ in range(n):
        lab.session.clock.t += 1.0 / 30.0
        lab.update()


def test_each_declared_parameter_is_a_control_live_and_guarded(lab):
    _frames(lab, 3)
    np_ = lab.netparams
    h = {k: v[0] for k, v in np_.handles.items()}
    # every own parameter of both networks; γ is the shared control (no second γ)
    assert set(h) == {("my-znn", "beta"), ("my-znn", "width"), (SBP, "r")}
    assert h[("my-znn", "beta")].label == "beta" and "height β" in h[("my-znn", "beta")].hint
    assert np_.handles[(SBP, "r")][2] == "slider" and np_.handles[("my-znn", "beta")][2] == "number"
    assert np_.folders["my-znn"].visible and np_.folders[SBP].visible
    status = lab.md_status.content
    assert "my-znn: gamma=2 (shared) · beta=1 · width=0.1" in status
    assert f"{SBP}: gamma=2 (shared) · r=0.5" in status

    # live: the value enters the kernel's prm, the run goes on (same run id, time advances)
    run_id, t0 = lab.run_id, lab.sim_time
    h[("my-znn", "beta")].value = 2.5
    _frames(lab, 3)
    my = lab.runs[0]
    assert my.exp.stepper.prm[1] == 2.5 and my.exp.config.model_args == (("beta", 2.5),)
    assert lab.run_id == run_id and lab.sim_time > t0
    assert "beta=2.5" in lab.md_status.content and "set live at t =" in lab.md_status.content
    assert run_of(lab, SBP).exp.stepper.prm[1] == 0.5  # the other network's r is its own

    # guarded: NaN, inf, out of range or an open end refused and reverted; nothing changes
    refused = lab.controls.guard.count
    for bad in (math.nan, math.inf, -1.0):
        h[("my-znn", "width")].value = bad
    h[(SBP, "r")].value = 1.0  # r ∈ (0, 1): the open end
    assert lab.controls.guard.count == refused + 4
    assert h[("my-znn", "width")].value == 0.1 and h[(SBP, "r")].value == 0.5
    _frames(lab, 2)
    assert lab.runs[0].exp.stepper.prm[2] == 0.1 and lab.run_id == run_id

    # live off: a change starts a new run whose header shows it
    np_.cb_live.value = False
    h[(SBP, "r")].value = 0.25
    lab.session._dirty_at = -1e9
    _frames(lab, 3)
    assert lab.run_id > run_id and run_of(lab, SBP).exp.stepper.prm[1] == 0.25
    assert dict(run_of(lab, SBP).exp.config.model_args) == {"r": 0.25}
    assert "r=0.25" in lab.md_status.content and "beta=2.5" in lab.md_status.content

    # a network leaving the run hides its folder
    lab.cb_models[SBP].value = False
    lab.session._dirty_at = -1e9
    _frames(lab, 3)
    assert sorted(lab.session.models) == ["my-znn", "qp"]
    assert not np_.folders[SBP].visible and np_.folders["my-znn"].visible
