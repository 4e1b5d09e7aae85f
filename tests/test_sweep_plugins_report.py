"""Issue 22 part 6: ``python -m app.sweep report OUT`` on a sweep made with ``--plugin``.

The sweep folder keeps the text of every plugin it used (OUT/plugins/), so the report loads them even
when the original file is gone; a folder without them (made before this) reports with ``--plugin``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "my_znn.py"
ENV = {**os.environ, "TVQP_OFFLINE": "1", "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}


def run(*args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app.sweep", *args], capture_output=True, text=True, env=ENV,
                          cwd=ROOT, timeout=timeout)


def test_report_of_a_plugin_sweep_loads_the_kept_plugin_and_accepts_plugin_flag(tmp_path):
    plugin = tmp_path / "mine" / "my_znn.py"
    plugin.parent.mkdir()
    shutil.copy(EXAMPLE, plugin)
    out = tmp_path / "sweep"
    r = run("--plugin", str(plugin), "--grid", "seed=0,1", "--grid", "model=my-znn,qp", "--set", "duration=0.05",
            "--workers", "1", "--out", str(out), "--no-progress")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    index = json.loads((out / "plugins" / "plugins.json").read_text())
    assert [e["where"] for e in index] == [str(plugin.resolve())]
    assert (out / "plugins" / index[0]["file"]).read_text() == EXAMPLE.read_text()

    plugin.unlink()  # the original file is gone: the report loads the sweep's own copy
    r = run("report", str(out))
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    assert "my-znn" in r.stdout and "qp" in r.stdout
    table = (out / "report.md").read_text()
    assert table.count("| my-znn |") == 1 and "100 %" in table
    assert (out / "figures" / "montecarlo.png").exists()

    shutil.rmtree(out / "plugins")  # a folder from before the sweep kept its plugins
    r = run("report", str(out))
    assert r.returncode == 2 and "unknown model 'my-znn'" in r.stderr
    r = run("report", str(out), "--plugin", str(EXAMPLE))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "| my-znn |" in (out / "report.md").read_text()


def test_report_refuses_a_broken_kept_plugin_with_its_file(tmp_path):
    from app.sweep.store import save_plugins, stored_plugins

    text = "NETWORK = 1 +\n"
    stored = save_plugins(tmp_path, [("/nowhere/broken.py", text)])
    assert stored_plugins(tmp_path) == [("/nowhere/broken.py", text)]
    save_plugins(tmp_path, [("/nowhere/broken.py", text)])  # again: one entry
    assert len(json.loads((tmp_path / "plugins" / "plugins.json").read_text())) == 1
    (tmp_path / "sweep.json").write_text(json.dumps({"axes": {"seed": [0]}, "fixed": {}, "scenario": None}))
    r = run("report", str(tmp_path), timeout=300)
    assert r.returncode == 2 and "syntax error at line 1" in r.stderr, r.stderr
    assert stored[0].name.startswith("tvqp_plugin_broken_")
