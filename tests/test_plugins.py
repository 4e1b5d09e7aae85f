"""Network plugins (solvers.plugins): the example through the CLI, a one-worker sweep and the lab's
session; every bad input of issue 17 with the error it gets; the composition flags."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import solvers
from app.cli import apply_assignments, parse_assignments, preload_plugins
from robots.control import ExperimentConfig
from solvers.plugins import LOADED, PluginError, load, load_file, module_name_for, sources_fingerprint

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "my_znn.py"
ENV = {**os.environ, "TVQP_OFFLINE": "1"}


def write(tmp_path: Path, name: str, body: str) -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(body))
    return p


HEADER = "from numba import njit\nfrom solvers.network import ZEROING, Network, Param\n"


def plugin(body: str, name: str = "bad-znn", extra: str = "") -> str:
    return HEADER + textwrap.dedent(body) + f"""
NETWORK = Network("{name}", "Bad", ZEROING, "test", (1, 2, 3), activation{extra})
"""


GOOD_ACT = """
@njit(cache=True)
def activation(t, dt, eps, z, prm, g):
    for i in range(eps.shape[0]):
        g[i] = prm[0] * eps[i]
"""


# ------------------------------------------------------------------------------------------ bad input
def test_missing_file_names_the_path(tmp_path):
    with pytest.raises(PluginError, match=r"nope\.py: plugin file does not exist"):
        load_file(tmp_path / "nope.py")


def test_syntax_error_names_file_and_line(tmp_path):
    p = write(tmp_path, "syn.py", "x = 1\ndef f(:\n    pass\n")
    with pytest.raises(PluginError, match=r"syn\.py: syntax error at line 2"):
        load_file(p)


def test_no_network_field(tmp_path):
    p = write(tmp_path, "empty.py", "X = 1\n")
    with pytest.raises(PluginError, match=r"empty\.py: defines no NETWORK"):
        load_file(p)


def test_network_of_the_wrong_type(tmp_path):
    p = write(tmp_path, "wrong.py", "NETWORK = {'name': 'x'}\n")
    with pytest.raises(PluginError, match=r"wrong\.py: NETWORK must be a solvers.network.Network, got dict"):
        load_file(p)


def test_bad_family_names_file_line_and_choices(tmp_path):
    p = write(tmp_path, "fam.py", HEADER + GOOD_ACT + '\nNETWORK = Network("f-znn", "F", "zeroin", "s", (1, 2, 3), '
              'activation)\n')
    line = 1 + (HEADER + GOOD_ACT).count("\n") + 1
    with pytest.raises(PluginError, match=rf"fam\.py \(line {line}\): ValueError: f-znn: family must be one of "
                                          r"zeroing, gradient, got 'zeroin'"):
        load_file(p)


def test_activation_not_a_numba_function(tmp_path):
    body = "def activation(t, dt, eps, z, prm, g):\n    g[:] = eps\n"
    p = write(tmp_path, "plain.py", plugin(body))
    with pytest.raises(PluginError, match=r"plain\.py.*activation must be a numba @njit function, got function"):
        load_file(p)


def test_name_clashing_with_a_shipped_model(tmp_path):
    p = write(tmp_path, "clash.py", plugin(GOOD_ACT, name="sptc-an-foznn"))
    with pytest.raises(PluginError, match=r"clash\.py: model name 'sptc-an-foznn'.*clashes with a shipped model"):
        load_file(p)
    p = write(tmp_path, "clash2.py", plugin(GOOD_ACT, name="ft-znn"))  # the published ones too
    with pytest.raises(PluginError, match="clashes with a shipped model"):
        load_file(p)
    assert solvers.get_spec("sptc-an-foznn").file == ""


def test_activation_numba_cannot_compile(tmp_path):
    """A plain-Python helper called from the activation: numba's typing error, shortened, naming it."""
    body = """
    def helper(x):
        return x * 2.0

    @njit(cache=True)
    def activation(t, dt, eps, z, prm, g):
        for i in range(eps.shape[0]):
            g[i] = helper(eps[i])
    """
    p = write(tmp_path, "nocompile.py", plugin(body, name="nocomp-znn"))
    with pytest.raises(PluginError) as err:
        load_file(p, check=False, compile_kernel=True)
    msg = str(err.value)
    assert msg.startswith(str(p.resolve())) and "numba cannot compile activation (nocomp-znn)" in msg
    assert "Untyped global name 'helper'" in msg
    assert len(msg) < 700  # numba's message, shortened
    assert "nocomp-znn" not in solvers.MODELS  # not left registered


def test_activation_writing_outside_its_output(tmp_path):
    body = """
    @njit(cache=True)
    def activation(t, dt, eps, z, prm, g):
        for i in range(eps.shape[0] + 1):
            g[i] = eps[i % eps.shape[0]]
    """
    p = write(tmp_path, "shape.py", plugin(body, name="shape-znn"))
    with pytest.raises(PluginError, match=r"shape\.py: activation activation writes outside its output of "
                                          r"shape \(5,\)"):
        load_file(p)


def test_activation_leaving_entries_unset_or_nan(tmp_path):
    body = """
    @njit(cache=True)
    def activation(t, dt, eps, z, prm, g):
        for i in range(eps.shape[0] - 1):
            g[i] = eps[i]
    """
    p = write(tmp_path, "short.py", plugin(body, name="short-znn"))
    with pytest.raises(PluginError, match=r"short\.py: activation activation left entries \[4\] of its output"):
        load_file(p)
    body = """
    import math
    @njit(cache=True)
    def activation(t, dt, eps, z, prm, g):
        for i in range(eps.shape[0]):
            g[i] = math.log(eps[i])
    """
    p = write(tmp_path, "nan.py", plugin(body, name="nan-znn"))
    with pytest.raises(PluginError, match=r"nan\.py: activation activation (left entries|raised ValueError)"):
        load_file(p)


def test_activation_returning_instead_of_writing(tmp_path):
    body = """
    @njit(cache=True)
    def activation(t, dt, eps, z, prm, g):
        return eps * prm[0]
    """
    p = write(tmp_path, "ret.py", plugin(body, name="ret-znn"))
    with pytest.raises(PluginError, match=r"ret\.py: activation activation returns a value \(ndarray\)"):
        load_file(p)


def test_bad_module_and_cli_exit_code(tmp_path):
    with pytest.raises(PluginError, match="no_such_plugin_mod: cannot import"):
        load("no_such_plugin_mod")
    r = subprocess.run([sys.executable, "-m", "app", "--headless", "--plugin", str(tmp_path / "gone.py"),
                        "--model", "x"], capture_output=True, text=True, env=ENV, cwd=ROOT)
    assert r.returncode == 2 and "gone.py: plugin file does not exist" in r.stderr


def test_lab_flags_keep_a_broken_plugin_out(tmp_path):
    """preload in the lab's mode: the error is returned (the lab logs it), the good plugin still loads."""
    bad = write(tmp_path, "broken.py", "def f(:\n")
    nets, errors = preload_plugins(["--plugin", str(bad), "--plugin", str(EXAMPLE)], strict=False)
    assert [n.name for n in nets] == ["my-znn"]
    assert len(errors) == 1 and "broken.py: syntax error at line 1" in errors[0]


# ------------------------------------------------------------------------------------------ loading
def test_module_name_is_stable_and_follows_the_text(tmp_path):
    a = write(tmp_path, "m.py", plugin(GOOD_ACT, name="m-znn"))
    name = module_name_for(a, a.read_text())
    assert name == module_name_for(tmp_path / "elsewhere" / "m.py", a.read_text())  # the text decides
    assert name != module_name_for(a, a.read_text() + "\n# v2\n")
    nets = load_file(a)
    assert nets[0].file == str(a.resolve()) and sys.modules[name].NETWORK.name == "m-znn"
    assert load_file(a)[0].name == "m-znn"  # loading again: the same module, re-registered
    assert solvers.get_spec("m-znn").file == str(a.resolve())


def test_fingerprint_covers_the_plugin_text(tmp_path, monkeypatch):
    from app.sweep.engine import project_fingerprint

    monkeypatch.setattr("solvers.plugins.LOADED", {})
    base = project_fingerprint()
    import solvers.plugins as sp

    sp.LOADED["tvqp_plugin_x_1"] = ("x.py", "v1")
    v1 = project_fingerprint()
    sp.LOADED["tvqp_plugin_x_1"] = ("x.py", "v2")
    v2 = project_fingerprint()
    assert len({base, v1, v2}) == 3 and sources_fingerprint() != ""


def test_entry_points_group(monkeypatch):
    """An installed package's entry point (group tvqp_lab.models) naming a module is registered."""
    from importlib import metadata

    ep = metadata.EntryPoint("demo", "solvers.networks.ft_znn", "tvqp_lab.models")
    monkeypatch.setattr(metadata, "entry_points", lambda group: [ep] if group == "tvqp_lab.models" else [])
    from solvers import plugins

    nets, errors = plugins.load_entry_points()
    assert nets == [] and "clashes with a shipped model" in errors[0]  # ft-znn ships: refused, reported
    bad = metadata.EntryPoint("nope", "no_such_mod_x:NETWORK", "tvqp_lab.models")
    monkeypatch.setattr(metadata, "entry_points", lambda group: [bad])
    nets, errors = plugins.load_entry_points()
    assert nets == [] and "nope" in errors[0]


# ------------------------------------------------------------------------------------------ config / --set
def test_set_routes_declared_parameters_into_model_args():
    load_file(EXAMPLE)
    v = parse_assignments(["model=my-znn", "beta=2.5", "dt=1e-4"])
    assert v == {"model": "my-znn", "dt": 1e-4, "model_args": (("beta", 2.5),)}
    with pytest.raises(ValueError, match="unknown parameter 'bogus'.*or a parameter of my-znn: gamma, beta, width"):
        parse_assignments(["model=my-znn", "bogus=1"])
    cfg = apply_assignments(ExperimentConfig(model="znn", activation="sign-bi-power"), ["r=0.3"])
    assert cfg.solver_model == "znn/sign-bi-power" and cfg.model_params().extra == (("r", 0.3),)
    cfg.validate()
    with pytest.raises(ValueError, match=r"r must be in \(0, 1\), got 1.5"):
        apply_assignments(cfg, ["r=1.5"]).validate()
    with pytest.raises(ValueError, match="activation applies to model znn or gnn"):
        ExperimentConfig(model="sptc-an-foznn", activation="power").validate()
    with pytest.raises(ValueError, match="unknown activation 'sigmoidal'"):
        ExperimentConfig(model="znn", activation="sigmoidal").validate()
    # the config hash of a run without them is unchanged (the keys are left out)
    assert "activation" not in ExperimentConfig().to_dict() and "model_args" not in ExperimentConfig().to_dict()
    d = cfg.to_dict()
    assert ExperimentConfig(**d).model_params() == cfg.model_params()


def test_sweep_grid_over_a_network_parameter():
    from app.sweep.grid import build_sweep
    from app.sweep.store import make_row

    sw = build_sweep(["r=0.3,0.5", "seed=0,1"], ["model=ft-znn", "duration=0.05"])
    assert [(c.model_args, c.seed) for c in sw.configs] == [((("r", 0.3),), 0), ((("r", 0.3),), 1),
                                                          ((("r", 0.5),), 0), ((("r", 0.5),), 1)]
    assert len(set(sw.hashes())) == 4
    sw = build_sweep(["r=lin:0.2:0.6:3"], ["model=znn", "activation=sign-bi-power", "gamma=3"])
    assert [c.model_params().extra for c in sw.configs] == [(("r", 0.2),), (("r", 0.4),), (("r", 0.6),)]
    assert sw.configs[0].solver_model == "znn/sign-bi-power" and sw.configs[0].model_params().gamma == 3.0
    row = make_row(sw.configs[1].to_dict(), "h", "done", "")
    assert row["model_args"] == "r=0.4" and row["r"] == 0.4
    with pytest.raises(ValueError, match="unknown field 'q'.*or a parameter of ft-znn: gamma, r"):
        build_sweep(["q=1,2"], ["model=ft-znn"])
    with pytest.raises(ValueError, match=r"r must be in \(0, 1\), got 1.5 \(grid point r=1.5\)"):
        build_sweep(["r=1.5"], ["model=ft-znn"])


def test_model_choices_follow_the_registry():
    from dataclasses import fields

    ch = {f.name: f for f in fields(ExperimentConfig)}["model"].metadata["choices"]
    load_file(EXAMPLE)
    assert "my-znn" in ch and "my-znn" in list(ch) and "nt-znn" in ch and "znn/power" in ch
    assert "no-such" not in ch


# ------------------------------------------------------------------------------------------ the example
def test_example_passes_the_check():
    r = subprocess.run([sys.executable, "-m", "robots.check", str(EXAMPLE)], capture_output=True, text=True,
                       env=ENV, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    assert sum(ln.startswith("PASS") for ln in lines) == 4 and lines[-1] == "all passed"


def test_check_fails_on_a_broken_plugin(tmp_path):
    p = write(tmp_path, "brk.py", "NETWORK = 3\n")
    r = subprocess.run([sys.executable, "-m", "solvers.check", str(p)], capture_output=True, text=True, env=ENV,
                       cwd=ROOT)
    assert r.returncode == 1 and "FAIL" in r.stdout and "NETWORK must be a solvers.network.Network" in r.stdout


def test_example_through_the_cli():
    r = subprocess.run([sys.executable, "-m", "app", "--headless", "--plugin", str(EXAMPLE), "--model", "my-znn",
                        "--json", "--duration", "0.2", "--period", "10", "--set", "beta=2"],
                       capture_output=True, text=True, env=ENV, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout)
    assert s["model"] == "my-znn" and s["robot"] == "panda" and s["path"] == "heart" and s["status"] == "done"
    assert s["steps"] == 2000 and s["config"]["model_args"] == [["beta", 2.0]]
    assert 0 < s["max_tracking_error_m"] < 0.05


def test_example_through_a_one_worker_sweep(tmp_path):
    out = tmp_path / "sweep"
    r = subprocess.run([sys.executable, "-m", "app.sweep", "--plugin", str(EXAMPLE), "--grid", "seed=0,1",
                        "--set", "model=my-znn", "--set", "beta=2", "--set", "duration=0.05", "--set", "period=10",
                        "--workers", "1", "--out", str(out), "--no-progress"],
                       capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=900)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    from app.sweep.store import read_rows

    rows = read_rows(out)
    assert [r["status"] for r in rows] == ["done", "done"] and {r["model"] for r in rows} == {"my-znn"}
    assert [r["steps"] for r in rows] == [500, 500] and {r["model_args"] for r in rows} == {"beta=2"}


def test_example_in_the_lab_session():
    """The lab's Session runs the plugin model beside qp: in this process, and in the stepping child
    process (the lab's default), which receives the plugin's text."""
    from app.lab.remote import RemoteStepper
    from app.lab.session import Session
    from robots.loading import load_robot

    load_file(EXAMPLE)
    panda = load_robot("panda", offline=True)
    state = {"cfg": ExperimentConfig(model="my-znn", dt=1e-3, duration=5.0, period=10.0), "models": ["my-znn", "qp"]}

    def session():
        clock = {"t": 100.0}
        s = Session(lambda: (state["cfg"], state["models"]), clock=lambda: clock["t"], loader=lambda name: panda,
                    background_load=False, debounce=0.25)
        assert s.apply_settings(force=True)
        return s, clock

    def frames(s, clock, n=10):
        s.advance()
        for _ in range(n):
            clock["t"] += 1 / 30
            s.advance()

    s, clock = session()
    assert [r.model for r in s.runs] == ["my-znn", "qp"]
    frames(s, clock)
    assert s.runs[0].exp.k > 100 and s.runs[0].exp.status in ("running", "done")
    local = s.runs[0].exp.stepper.y.copy()
    k = s.runs[0].exp.k
    s, clock = session()
    remote = RemoteStepper(offline=True)
    try:
        s.use_remote(remote)  # raises if the child built a different experiment (or lacks the model)
        frames(s, clock)
        assert s.remote is remote, [e.summary for e in s.log.entries]
        assert s.runs[0].exp.k == k
        np.testing.assert_array_equal(s.runs[0].exp.stepper.y, local)  # the child steps it the same
    finally:
        s.use_remote(None)
        remote.close()
    assert any(w.endswith("my_znn.py") for w, _ in LOADED.values())


def test_lab_starts_without_a_broken_plugin_and_says_why(tmp_path):
    """`python -m app --plugin bad.py --plugin examples/my_znn.py --also my-znn,qp`: the page is served,
    the broken plugin is named with its problem, the example is in the lab."""
    import time

    from conftest import free_port

    bad = write(tmp_path, "bad.py", "def f(:\n")
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "app", "--plugin", str(bad), "--plugin", str(EXAMPLE),
                             "--also", "my-znn,qp", "--port", str(port), "--paused"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV, cwd=ROOT)
    try:
        deadline = time.monotonic() + 240
        line = ""
        while time.monotonic() < deadline and proc.poll() is None:
            line = proc.stdout.readline()
            if "serving at" in line:
                break
        assert "serving at" in line, (proc.poll(), line)
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    assert "plugin not loaded" in err and "bad.py: syntax error at line 1" in err
    assert "my-znn" not in err.split("plugin not loaded")[1].split("\n")[0]


def test_composition_flags_through_the_cli():
    """`--model znn --activation sign-bi-power --set r=0.5`: a ZNN with the library's Φ, no file."""
    r = subprocess.run([sys.executable, "-m", "app", "--headless", "--model", "znn", "--activation", "sign-bi-power",
                        "--set", "r=0.5", "--duration", "0.05", "--period", "10", "--json"],
                       capture_output=True, text=True, env=ENV, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout)
    assert s["model"] == "znn/sign-bi-power" and s["status"] == "done" and s["steps"] == 500
    assert s["config"]["activation"] == "sign-bi-power" and s["config"]["model_args"] == [["r", 0.5]]
    r = subprocess.run([sys.executable, "-m", "app", "--headless", "--model", "znn", "--activation", "sign-bi-power",
                        "--set", "r=2", "--json"], capture_output=True, text=True, env=ENV, cwd=ROOT)
    assert r.returncode == 2 and "r must be in (0, 1), got 2.0" in r.stdout


def test_cli_names_a_function_numba_cannot_compile(tmp_path):
    """At the first compile of a run (no check run before): exit 2, numba's message shortened."""
    body = """
    def helper(x):
        return x * 2.0

    @njit(cache=True)
    def activation(t, dt, eps, z, prm, g):
        for i in range(eps.shape[0]):
            g[i] = helper(eps[i])
    """
    p = write(tmp_path, "cli_nocomp.py", plugin(body, name="clinocomp-znn"))
    r = subprocess.run([sys.executable, "-m", "app", "--headless", "--plugin", str(p), "--model", "clinocomp-znn",
                        "--duration", "0.01", "--period", "10"], capture_output=True, text=True, env=ENV, cwd=ROOT)
    assert r.returncode == 2
    err = r.stderr.splitlines()[-1] if r.stderr.strip() else ""
    assert "cli_nocomp.py: numba cannot compile activation (clinocomp-znn): Untyped global name 'helper'" in r.stderr
    assert "Traceback" not in r.stderr and len(err) < 700


def test_a_lineup_keeps_the_network_parameters_with_their_model():
    """The lab and --compare run other models on the same config: activation and model_args stay with
    the config's own model (a shipped model would refuse them)."""
    load_file(EXAMPLE)
    cfg = ExperimentConfig(model="my-znn", model_args=(("beta", 2.0),))
    other = cfg.for_model("sptc-an-foznn")
    assert other.model_args == () and other.activation is None and other.validate()
    assert cfg.for_model("my-znn") is cfg
    with pytest.raises(ValueError, match="sptc-an-foznn has no model parameters of its own"):
        ExperimentConfig(model="sptc-an-foznn", model_args=(("beta", 2.0),)).validate()
    comp = ExperimentConfig(model="znn", activation="power")
    assert comp.for_model("qp").solver_model == "qp"
