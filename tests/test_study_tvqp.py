"""The §4 study's metrics (REPRODUCTION.md rests on them) on a synthetic series with known answers,
and the study's case list and colours drawn from the registry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.study_tvqp import case_styles, first_below, paper_cases, series_metrics, stays_below
from solvers import FIG1_ALPHAS, NETWORKS, PROPOSED, TABLE1, get_spec

DT, K = 0.01, 301  # t = 0, 0.01, …, 3.00


def synthetic(t_c: float = 1.0):
    """Known answers, with k_c = round(t_c/dt) = 100:

    pre-t_c  r_k = 10^(−(k + ½)/25), decreasing: r_100 = 10^(−4.02); first below 1e-3 at k = 75;
    post     r = (199.5 − i)·1e-6 for k = 101 + i, i = 0…199 (median 1e-4, max 1.995e-4 at k = 101,
             last 0.5e-6), except a spike 5e-5 at k = 295 (below the median, so it stays 1e-4):
             first below 1e-5 at k = 291 (9.5e-6), below for good from k = 296;
    states   |x − x*| = 1 on the first component before t_c (must not count), 2e-3 after, and a
             single −0.05 on the second component at k = 150.
    """
    t = np.arange(K) * DT
    r = np.empty(K)
    r[:101] = 10.0 ** (-(np.arange(101) + 0.5) / 25)
    r[101:] = (199.5 - np.arange(200)) * 1e-6
    r[295] = 5e-5
    x_star = np.random.default_rng(0).normal(size=(K, 2))
    e = np.zeros((K, 2))
    e[:101, 0] = 1.0
    e[101:, 0] = 2e-3
    e[150, 1] = -0.05
    return t, r, x_star + e, x_star


@pytest.mark.parametrize("t_c", [1.0, 1.004])  # off the grid: the sample nearest t_c, index 100
def test_series_metrics_known_answers(t_c):
    m = series_metrics(*synthetic(), t_c)
    assert m["eps_tc"] == pytest.approx(10 ** -4.02, rel=1e-12)
    assert m["eps_min_pre"] == pytest.approx(10 ** -4.02, rel=1e-12)
    assert m["eps_med_post"] == pytest.approx(1e-4, rel=1e-12)
    assert m["eps_max_post"] == pytest.approx(1.995e-4, rel=1e-12)
    assert m["eps_end"] == pytest.approx(0.5e-6, rel=1e-12)
    assert m["t_first_0.001"] == pytest.approx(0.75) and m["t_stay_0.001"] == pytest.approx(0.75)
    assert m["t_first_1e-05"] == pytest.approx(2.91) and m["t_stay_1e-05"] == pytest.approx(2.96)
    assert m["err_med_post"] == pytest.approx(2e-3, rel=1e-9)
    assert m["err_max_post"] == pytest.approx(0.05, rel=1e-9)


def test_threshold_times_never_and_ending_above():
    t = np.arange(5) * 0.5
    assert math.isnan(first_below(t, np.ones(5), 0.5)) and math.isnan(stays_below(t, np.ones(5), 0.5))
    r = np.array([1.0, 0.1, 0.1, 0.1, 1.0])  # dips below, ends above
    assert first_below(t, r, 0.5) == 0.5 and math.isnan(stays_below(t, r, 0.5))
    assert stays_below(t, np.full(5, 0.1), 0.5) == 0.0


def test_paper_cases_come_from_the_registry():
    cases = [c for c in paper_cases() if c.noise == "none"]
    assert [c.model for c in cases] == list(TABLE1) + [PROPOSED] * len(FIG1_ALPHAS) + [
        m for m in NETWORKS if m not in TABLE1]
    assert [c.params.get("alpha") for c in cases if c.params] == list(FIG1_ALPHAS)
    assert all(c.label.startswith(get_spec(c.model).display) for c in cases)
    colors, dashes = case_styles(cases)
    for c in cases:  # one model, one colour; its variants are shades of it
        if c.model != PROPOSED:
            assert colors[c.label] == pytest.approx(tuple(v / 255 for v in get_spec(c.model).color))
    shades = [colors[c.label] for c in cases if c.model == PROPOSED]
    assert len(set(shades)) == len(shades) == 1 + len(FIG1_ALPHAS)
    assert len({dashes[c.label] for c in cases if c.model == PROPOSED}) == len(shades)
