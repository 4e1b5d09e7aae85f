"""`python -m app.study_robots`: the --set NAME=VALUE path (a TypeError before), its errors, and one tiny study."""

from __future__ import annotations

import csv
import json

import pytest

from app.study_robots import STUDY_MODELS, main, study_config
from solvers import MODELS, TABLE1, get_spec


def test_study_models_come_from_the_registry():
    assert STUDY_MODELS == TABLE1 + tuple(n for n, s in MODELS.items() if not s.is_network)


def test_set_overrides_and_conversions():
    cfg = study_config(None, None, ["dt=1e-3", "kp=5", "zeta=none", "stop_on_limit=true", "seed=3",
                                    "joint-limits=paper"])
    assert (cfg.dt, cfg.kp, cfg.zeta, cfg.stop_on_limit, cfg.seed, cfg.joint_limits) == (1e-3, 5.0, None, True, 3,
                                                                                          "paper")
    assert study_config(2.0, 1e-3, []).duration == 2.0


@pytest.mark.parametrize("args,match", [
    ((None, 1e-3, ["dt=1e-4"]), "dt given twice"),
    ((None, None, ["dt"]), "expected NAME=VALUE"),
    ((None, None, ["dtt=1e-3"]), "unknown parameter 'dtt'"),
    ((None, None, ["dt=fast"]), "dt: could not convert"),
    ((None, None, ["stop_on_limit=maybe"]), "stop_on_limit: expected a boolean"),
    ((None, None, ["kappa1=1.5"]), "kappa1 must be in"),
])
def test_set_errors_are_value_errors_naming_the_item(args, match):
    with pytest.raises(ValueError, match=match):
        study_config(*args)


def test_main_with_set_dt_runs_and_records_it(tmp_path, monkeypatch, capsys):
    """`--set dt=…` used to raise TypeError (dt passed twice to ExperimentConfig)."""
    monkeypatch.setenv("TVQP_OFFLINE", "1")
    code = main(["--out", str(tmp_path), "--robots", "rizon4", "--paths", "heart", "--models", "qp",
                 "--duration", "0.05", "--set", "dt=1e-3", "kp=2", "period=10", "--no-plots"])
    assert code == 0
    rows = json.loads((tmp_path / "results.json").read_text())
    assert len(rows) == 1 and rows[0]["status"] == "done"
    assert rows[0]["config"]["dt"] == 1e-3 and rows[0]["config"]["kp"] == 2.0 and rows[0]["steps"] == 50
    with open(tmp_path / "results.csv") as fh:
        assert next(csv.DictReader(fh))["model"] == "qp"  # machine name in the CSV
    assert f"| {get_spec('qp').display} |" in (tmp_path / "results.md").read_text()  # display name in the table


def test_main_bad_set_exits_2(tmp_path, capsys):
    assert main(["--out", str(tmp_path), "--set", "dt=1e-3", "--dt", "1e-3"]) == 2
    assert "dt given twice" in capsys.readouterr().err
