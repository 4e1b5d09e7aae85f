"""Paths of eq. (28)–(30): analytic derivatives, start point, plane, closure, bad names."""

import numpy as np
import pytest

from robots import paths as paths_mod
from robots.paths import PAPER_PATHS, PATHS, make_path

P0 = np.array([0.3, -0.1, 0.5])


@pytest.mark.parametrize("name", PATHS)
@pytest.mark.parametrize("scale", [1.0, 2.5])
def test_derivatives_match_finite_differences(name, scale):
    path = make_path(name, P0, 10.0, 0.025, scale=scale, offset=(0.0, 0.01, -0.02))
    h = 1e-5
    for t in np.linspace(0.0, 10.0, 23):
        w, wd, wdd = path.at(t)
        wp, wdp, _ = path.at(t + h)
        wm, wdm, _ = path.at(t - h)
        np.testing.assert_allclose(wd, (wp - wm) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(wdd, (wdp - wdm) / (2 * h), atol=1e-7)


@pytest.mark.parametrize("name", PATHS)
def test_starts_at_p0_planar_and_closed(name):
    path = make_path(name, P0, 10.0, 0.025)
    np.testing.assert_allclose(path.at(0.0)[0], P0, atol=1e-15)
    np.testing.assert_allclose(path.at(10.0)[0], P0, atol=1e-12)  # closed after one period T
    pts = path.points(200)
    assert np.all(pts[:, 2] == P0[2])  # plane z = z0
    assert np.ptp(pts[:, 0]) > 0.05 and np.ptp(pts[:, 1]) > 0.05


def test_paper_constants_lissajous_and_plum():
    liss = make_path("lissajous", np.zeros(3), 10.0, 0.025)
    pts = liss.points(4001)
    assert np.isclose(pts[:, 0].max() - pts[:, 0].min(), 2 * 0.06 * 1, atol=1e-4)  # A = 0.06 around the start
    plum = make_path("five-petal", np.zeros(3), 10.0, 0.025)
    # φ(0) = 0: s(0) = r(1 + 1/n, 0) = (0.12, 0), so w − p0 + s(0) has radius ≤ r(1 + 1/n)
    r = np.linalg.norm(plum.points(2001)[:, :2] + [0.12, 0.0], axis=1)
    assert np.isclose(r.max(), 0.12, atol=1e-6)


def test_heart_scale_and_speed():
    a = 0.025
    heart = make_path("heart", np.zeros(3), 10.0, a)
    assert np.isclose(heart.peak_speed(4001), 4 * a * 2 * np.pi / 10.0, rtol=1e-4)
    with pytest.raises(ValueError, match="heart_scale"):
        make_path("heart", np.zeros(3), 10.0, -1.0)


def test_unknown_path_names_choices():
    with pytest.raises(ValueError, match="heart, lissajous, five-petal"):
        make_path("circle", P0, 10.0, 0.025)
    with pytest.raises(ValueError, match="period"):
        make_path("heart", P0, 0.0, 0.025)


def test_registry():
    assert PATHS == tuple(paths_mod._REGISTRY) == ("heart", "lissajous", "five-petal", "reach")
    assert PAPER_PATHS == ("heart", "lissajous", "five-petal")
    for name in PATHS:
        assert make_path(name, P0, 10.0).name == name
    with pytest.raises(ValueError, match="registered twice"):
        paths_mod.register(paths_mod.Heart)


@pytest.mark.parametrize("name", PAPER_PATHS)
def test_scale_and_offset(name):
    base = make_path(name, P0, 10.0, 0.025)
    off = np.array([0.0, 0.0, 0.02])
    big = make_path(name, P0, 10.0, 0.025, scale=3.0, offset=off)
    for t in np.linspace(0.0, 10.0, 11):
        w0, wd0, wdd0 = base.at(t)
        w, wd, wdd = big.at(t)
        np.testing.assert_allclose(w, P0 + off + 3.0 * (w0 - P0), atol=1e-12)
        np.testing.assert_allclose(wd, 3.0 * wd0, atol=1e-12)
        np.testing.assert_allclose(wdd, 3.0 * wdd0, atol=1e-12)
    with pytest.raises(ValueError, match="path_scale"):
        make_path(name, P0, 10.0, scale=0.0)


def test_reach_path_goes_out_and_back():
    path = make_path("reach", P0, 8.0, reach_radius=1.1)
    r0 = np.hypot(P0[0], P0[1])
    w_mid = path.at(4.0)[0]
    assert np.isclose(np.hypot(w_mid[0], w_mid[1]), 1.1) and w_mid[2] == P0[2]
    np.testing.assert_allclose(w_mid[:2] / 1.1, P0[:2] / r0, atol=1e-12)  # radially outwards
    for t in (0.0, 8.0):
        w, wd, _ = path.at(t)
        np.testing.assert_allclose(w, P0, atol=1e-12)
        np.testing.assert_allclose(wd, 0.0, atol=1e-12)  # starts and ends at rest
    with pytest.raises(ValueError, match="reach_radius"):
        make_path("reach", P0, 8.0, reach_radius=0.1)
