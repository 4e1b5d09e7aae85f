"""The lab's CSV / NPZ exports: their columns, their units, and values that agree with each other."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from app.lab import export
from app.lab.session import Session
from robots.control import ExperimentConfig
from robots.loading import load_robot


@pytest.fixture(scope="module")
def history():
    panda = load_robot("panda", offline=True)
    cfg = ExperimentConfig(model="sptc-an-foznn", dt=1e-4, duration=2.0)
    clock = [0.0]
    s = Session(lambda: (cfg, ["sptc-an-foznn", "qp"]), clock=lambda: clock[0], loader=lambda n: panda,
                background_load=False)
    s.apply_settings(force=True)
    for _ in range(16):
        clock[0] += 1 / 30
        s.advance()
    assert s.sim_time > 0.4
    return s, s.history.copy()


def test_csv_columns_units_and_values(history):
    s, hist = history
    text = export.to_csv(hist, {"models": s.models}).decode()
    lines = text.splitlines()
    assert lines[0].startswith("# TVQP lab run: ") and json.loads(lines[0][16:])["models"] == ["sptc-an-foznn", "qp"]
    names = lines[2].split(",")
    nq = 7
    per_model = 2 + 3 + 3 + nq
    assert len(names) == 4 + 2 * per_model
    assert names[:4] == ["t [s]", "w_x [m]", "w_y [m]", "w_z [m]"]
    assert names[4:4 + per_model] == (["sptc-an-foznn:residual [1]", "sptc-an-foznn:tracking_error [m]"]
                                      + [f"sptc-an-foznn:e_{a} [m]" for a in "xyz"]
                                      + [f"sptc-an-foznn:p_{a} [m]" for a in "xyz"]
                                      + [f"sptc-an-foznn:q{i} [rad]" for i in range(1, 8)])
    data = np.loadtxt(io.StringIO(text), delimiter=",", comments="#", skiprows=3)
    col = {n: data[:, i] for i, n in enumerate(names)}
    t = col["t [s]"]
    assert t[0] == pytest.approx(1e-4) and np.all(np.diff(t) > 0) and t[-1] == pytest.approx(s.sim_time)
    for m in ("sptc-an-foznn", "qp"):
        e = np.stack([col[f"{m}:e_{a} [m]"] for a in "xyz"], axis=1)
        w = np.stack([col[f"w_{a} [m]"] for a in "xyz"], axis=1)
        p = np.stack([col[f"{m}:p_{a} [m]"] for a in "xyz"], axis=1)
        np.testing.assert_allclose(e, w - p, atol=1e-9)  # e = w − p in metres
        np.testing.assert_allclose(col[f"{m}:tracking_error [m]"], np.linalg.norm(e, axis=1), rtol=1e-6, atol=1e-12)
        # metres, not millimetres: the end effector sits ~0.3–0.7 m from the Panda's base
        assert 0.2 < np.linalg.norm(p, axis=1).min() and np.linalg.norm(p, axis=1).max() < 1.0
        assert np.all(col[f"{m}:tracking_error [m]"] < 1e-2)  # both models track to < 1 cm
        q = np.stack([col[f"{m}:q{i} [rad]"] for i in range(1, 8)], axis=1)
        assert np.all(np.abs(q) < 3.8)  # radians (the Panda's limits are within ±3.75 rad)
        assert np.all(col[f"{m}:residual [1]"] >= 0)
    # the exact QP meets the KKT conditions to round-off; the network is at its noise floor
    assert np.median(col["qp:residual [1]"]) < 1e-6 < np.median(col["sptc-an-foznn:residual [1]"])


def test_npz_arrays_and_units(history):
    s, hist = history
    z = np.load(io.BytesIO(export.to_npz(hist, {"run": 1})))
    units = json.loads(str(z["units"]))
    assert units == {"t": "s", "w": "m", "p": "m", "e": "m", "tracking_error": "m", "residual": "1", "q": "rad"}
    k = len(z["t"])
    assert z["w"].shape == (k, 3) and z["p"].shape == (k, 2, 3) and z["e"].shape == (k, 2, 3)
    assert z["q"].shape == (k, 2, 7) and z["residual"].shape == (k, 2) and list(z["models"]) == s.models
    np.testing.assert_allclose(z["e"], z["w"][:, None, :] - z["p"])
    np.testing.assert_allclose(z["tracking_error"], np.linalg.norm(z["e"], axis=2), rtol=1e-9, atol=1e-15)
    assert json.loads(str(z["meta"])) == {"run": 1}
