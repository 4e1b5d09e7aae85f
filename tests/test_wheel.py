"""The wheel is the product (issue 16): built, installed into a fresh venv, its console scripts run
from a folder outside the checkout, with the wheel's own copy of the packages (not the checkout's).

The venv reuses the dependencies the running interpreter already has (no network; the wheel is
installed with ``--no-deps``): a ``.pth`` file in its site-packages adds the running interpreter's
purelib and platlib as site directories (their own ``.pth`` files run, as pin's cmeel prefix needs),
whatever that interpreter is: the system's, or a venv's (``--system-site-packages`` would reach the
*base* interpreter's packages instead, and miss a venv's). Those directories come after the venv's
own, and the checkout's editable install there could still shadow the wheel: every check says which
copy ran (``python -v`` lists the files each import came from).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import time
import urllib.request
import zipfile
from pathlib import Path

import pytest

from tests.conftest import free_port

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("app", "app.lab", "app.sweep", "robots", "solvers")
DATA = ("app/sweep/stability_map/map.json", "app/sweep/stability_map/stability_sptc-an-foznn.png",
        "robots/urdf/rizon4.urdf")
SCRIPTS = ("tvqp-lab", "tvqp-run", "tvqp-sweep", "tvqp-study")


def _run(cmd, cwd, env, timeout=600, check=True) -> subprocess.CompletedProcess:
    p = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if check and p.returncode != 0:
        raise AssertionError(f"{cmd} exited {p.returncode}\nstdout:\n{p.stdout[-3000:]}\nstderr:\n{p.stderr[-3000:]}")
    return p


def _outer_site_pth() -> str:
    """One ``.pth`` line: the running interpreter's purelib and platlib as site directories of the venv."""
    paths = sysconfig.get_paths()
    dirs = list(dict.fromkeys(str(Path(paths[k]).resolve()) for k in ("purelib", "platlib")))
    # one line, run by site.addpackage with exec: plain calls (a comprehension would not see ``site``)
    return "import site; " + "; ".join(f"site.addsitedir({d!r})" for d in dirs) + "\n"


def test_the_venv_sees_the_running_interpreters_packages(venv):
    bindir, site, env, run_dir, _ = venv
    code = "import json, viser, pinocchio, numba; print(json.dumps([viser.__file__, pinocchio.__file__]))"
    files = json.loads(_run([bindir / "python", "-c", code], cwd=run_dir, env=env).stdout)
    import pinocchio
    import viser

    ours = [viser.__file__, pinocchio.__file__]
    assert [Path(f).resolve() for f in files] == [Path(f).resolve() for f in ours]  # this interpreter's copies


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    """(bin dir, site-packages, env, run dir, wheel path): the wheel installed in a fresh venv."""
    root = tmp_path_factory.mktemp("wheel")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env.update(TVQP_OFFLINE="1", MPLBACKEND="Agg", PIP_DISABLE_PIP_VERSION_CHECK="1")
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", root / "dist", REPO], cwd=root, env=env)
    (whl,) = (root / "dist").glob("tvqp_lab-*.whl")
    _run([sys.executable, "-m", "venv", root / "venv"], cwd=root, env=env)
    bindir = root / "venv" / "bin"
    site = Path(_run([bindir / "python", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     cwd=root, env=env).stdout.strip())
    (site / "zz_running_interpreter.pth").write_text(_outer_site_pth())
    _run([bindir / "python", "-m", "pip", "install", "-q", "--no-deps", "--force-reinstall", whl], cwd=root, env=env)
    env["PATH"] = f"{bindir}{os.pathsep}{env.get('PATH', '')}"
    run_dir = root / "elsewhere"
    run_dir.mkdir()
    return bindir, site, env, run_dir, whl


def test_the_wheel_holds_every_package_and_the_run_time_data(venv):
    *_, whl = venv
    names = set(zipfile.ZipFile(whl).namelist())
    for pkg in PACKAGES:
        assert f"{pkg.replace('.', '/')}/__init__.py" in names, pkg
    on_disk = {p.relative_to(REPO).as_posix() for d in ("app", "robots", "solvers") for p in (REPO / d).rglob("*.py")}
    assert on_disk <= names, f"modules missing from the wheel: {sorted(on_disk - names)}"
    for f in DATA:
        assert f in names, f
    maps = {n for n in names if n.startswith("app/sweep/stability_map/")}
    assert maps == {f"app/sweep/stability_map/{p.name}" for p in (REPO / "app/sweep/stability_map").iterdir()}
    assert not any(n.startswith(("tests/", "benchmarks/")) for n in names)
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    text = zipfile.ZipFile(whl).read(entry).decode()
    for s in SCRIPTS:
        assert f"{s} = app.__main__:" in text


def test_the_imports_come_from_the_venv_not_the_checkout(venv):
    bindir, site, env, run_dir, _ = venv
    code = (f"import json, sys, {', '.join(PACKAGES)}; "
            f"print(json.dumps({{m: sys.modules[m].__file__ for m in {PACKAGES!r}}}))")
    files = json.loads(_run([bindir / "python", "-c", code], cwd=run_dir, env=env).stdout)
    for m, f in files.items():
        assert Path(f).is_relative_to(site), f"{m} imported from {f}, not from the venv's {site}"


@pytest.mark.slow  # a fresh venv compiles the numba kernels on first use: 44 s on a quiet machine, 240 s busy
def test_tvqp_run_from_outside_the_checkout(venv):
    bindir, site, env, run_dir, _ = venv
    h = _run([bindir / "tvqp-run", "--help"], cwd=run_dir, env=env)
    assert h.stdout.startswith("usage: tvqp-run") and "--duration" in h.stdout and "--period" in h.stdout
    # python -v on the console script itself: stderr names the file of every import
    p = _run([bindir / "python", "-v", bindir / "tvqp-run", "--duration", "0.05", "--json"], cwd=run_dir, env=env)
    summary = json.loads(p.stdout.strip().splitlines()[-1])
    assert summary["status"] == "done" and summary["message"] == "reached T = 0.05 s"
    assert summary["config"]["duration"] == 0.05 and summary["config"]["period"] == 10.0
    assert 0 < summary["max_tracking_error_m"] < 1e-3 and summary["steps"] == 500
    # "# code object from '…/x.py'" (compiled now) or "# …/x.cpython-311.pyc matches …/x.py" (cached)
    loaded = [ln for ln in p.stderr.splitlines()
              if ln.startswith("# ") and ("code object from" in ln or " matches " in ln)]
    for mod in ("app/headless", "app/__main__", "robots/control", "solvers/kkt"):
        pkg, name = mod.split("/")
        assert any(f"{site / pkg}/" in ln and f"{name}." in ln for ln in loaded), f"{mod} not loaded from {site}"
    # nothing from the checkout's packages (a venv made inside the checkout, as the README's
    # `python3 -m venv .venv` does, is under REPO too: its site-packages are not the checkout's sources)
    source = tuple(f"{REPO / pkg}/" for pkg in ("app", "robots", "solvers", "benchmarks", "examples"))
    from_checkout = [ln for ln in loaded if any(s in ln for s in source)]
    assert not from_checkout, from_checkout[:3]


def test_tvqp_lab_sweep_and_study_help(venv):
    bindir, _, env, run_dir, _ = venv
    for script, words in (("tvqp-lab", ("--port", "--also", "--period")), ("tvqp-sweep", ("--grid", "--scheduler")),
                          ("tvqp-study", ("tvqp", "robots"))):
        out = _run([bindir / script, "--help"], cwd=run_dir, env=env).stdout
        assert out.startswith(f"usage: {script}"), out[:200]
        for w in words:
            assert w in out, (script, w)
    out = _run([bindir / "tvqp-study", "tvqp", "--help"], cwd=run_dir, env=env).stdout
    assert "--t-end" in out
    bad = _run([bindir / "tvqp-study", "nope"], cwd=run_dir, env=env, check=False)
    assert bad.returncode == 2 and "study must be one of tvqp, robots; got 'nope'" in bad.stderr


def test_the_shipped_stability_map_is_found_in_site_packages(venv):
    bindir, site, env, run_dir, _ = venv
    code = ("import json; from app.sweep.stability import MAP_FILE, load_map, map_image, lookup; "
            "from robots.control import ExperimentConfig; m = load_map(); "
            "a = lookup(ExperimentConfig(dt=1e-3)); "
            "print(json.dumps([str(MAP_FILE), len(m['cells']), str(map_image('sptc-an-foznn')), a.kind, a.text]))")
    path, cells, png, kind, text = json.loads(_run([bindir / "python", "-c", code], cwd=run_dir, env=env).stdout)
    assert Path(path) == site / "app" / "sweep" / "stability_map" / "map.json"
    assert cells == len(json.loads((REPO / "app/sweep/stability_map/map.json").read_text())["cells"]) > 0
    assert Path(png).is_relative_to(site) and Path(png).stat().st_size > 1000
    assert kind == "fails" and text.startswith("measured: the literal SPTC-AN-FOZNN diverges at dt = 1e-3")


def test_tvqp_lab_serves_its_page_from_the_wheel(venv):
    bindir, _, env, run_dir, _ = venv
    port = free_port()
    proc = subprocess.Popen([str(bindir / "tvqp-lab"), "--port", str(port), "--paused", "--also", ""],
                            cwd=run_dir, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline, status = time.monotonic() + 120, None
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as r:
                    status, body = r.status, r.read()
                break
            except OSError:
                time.sleep(0.5)
        assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
        assert status == 200 and b"<html" in body.lower()
    finally:
        proc.terminate()
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
