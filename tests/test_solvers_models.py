"""The models on eq. (25) at the paper's settings (§4), asserted AS MEASURED.

Runs are 3 s (t_c = 1 s, dt = 1e-3, y₀ = 0). The bounds below are the values measured with this
code (noted next to each) with a margin of ≈ 2–5×; they document behaviour, including where it
differs from the paper's claims (see REPRODUCTION.md): e.g. SPTC-AN-FOZNN's noise-free residual
GROWS after t_c, and the gradient-type models do not track eq. (25) at γ = 2.
"""

from __future__ import annotations

import numpy as np
import pytest

from solvers import WhiteNoise, evaluate, make_noise, paper_eq25, simulate, solve_snapshot

T_END = 3.0
NOISES = {"none": lambda: None, "cos": lambda: make_noise("cos", 0.2), "white": lambda: make_noise("white", 0.5)}


@pytest.fixture(scope="module")
def problem():
    return paper_eq25()


@pytest.fixture(scope="module")
def runs(problem):
    cache = {}

    def get(model, noise):
        if (model, noise) not in cache:
            cache[model, noise] = simulate(problem, model=model, dt=1e-3, t_end=T_END, noise=NOISES[noise](), seed=0)
        return cache[model, noise]

    return get


@pytest.fixture(scope="module")
def x_star(problem):
    t = np.arange(int(round(T_END / 1e-3)) + 1) * 1e-3
    return np.array([solve_snapshot(problem.snapshot(tk))[:2] for tk in t])


def post(run):
    return run.t > 1.0 + 5e-4  # samples strictly after t_c


def test_readme_simulate_call_records_each_state_and_its_residual(problem):
    """The README's call: run.residual[k] is ‖ε(y_k, t_k)‖ of the recorded y_k, on the grid t_k = k·dt."""
    run = simulate(problem, model="sptc-an-foznn", dt=1e-3, t_end=10.0, noise=make_noise("white", 0.5), seed=0,
                   y0=None, gamma=2.0, t_c=1.0, alpha=0.5)
    n = problem.dims[0]
    np.testing.assert_allclose(run.t, np.arange(10001) * 1e-3, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(run.x, run.y[:, :n])
    np.testing.assert_array_equal(run.y[0], 0.0)  # y0=None → zeros
    for k in (0, 1, 999, 1000, 5000, 10000):
        eps = evaluate(problem.snapshot(run.t[k]), run.y[k])[0]
        assert run.residual[k] == pytest.approx(np.linalg.norm(eps), rel=1e-12)
    assert run.bound == 0.5 and run.params.zeta is None  # the rule ζ = 5Δ applies
    # measured: ‖ε(t_c)‖ = 1.3e-3, median over (t_c, 10 s] 1.3e-3
    assert run.residual[1000] < 4e-3 and np.median(run.residual[1001:]) < 4e-3


# ---------------------------------------------------------------- zeroing type, measured
# (model, noise): (max ‖ε(t_c)‖, max median ‖ε‖ over (t_c, T]); measured values in comments.
ZNN_BOUNDS = {
    ("sptc-nt-znn", "none"): (5e-6, 2e-4),  # 6.4e-7, 4.3e-5
    ("ptc-foznn", "none"): (1e-3, 2e-4),  # 1.6e-4, 4.7e-5
    ("sptc-an-foznn", "none"): (5e-5, None),  # 1.3e-5, grows after t_c (separate test)
    ("sptc-nt-znn", "cos"): (5e-6, 4e-3),  # 6.6e-7, 1.6e-3
    ("ptc-foznn", "cos"): (3e-2, 3e-2),  # 8.9e-3, 8.6e-3 (not anti-noise)
    ("sptc-an-foznn", "cos"): (1e-5, 1.5e-3),  # 1.5e-6, 5.1e-4
    ("sptc-nt-znn", "white"): (4e-3, 1e-2),  # 1.2e-3, 3.9e-3
    ("ptc-foznn", "white"): (6e-3, 8e-3),  # 2.0e-3, 2.9e-3
    ("sptc-an-foznn", "white"): (4e-3, 4e-3),  # 1.3e-3, 1.35e-3
}


@pytest.mark.parametrize("model,noise", list(ZNN_BOUNDS))
def test_zeroing_models_residual_at_and_after_tc(runs, model, noise):
    run = runs(model, noise)
    at_tc, med_post = ZNN_BOUNDS[model, noise]
    assert run.residual[1000] < at_tc
    if med_post is not None:
        assert np.median(run.residual[post(run)]) < med_post
        # the largest post-t_c value is the transient where x₁ reaches its bound (t ≈ 2.26 s): ≈ 1.2e-2,
        # except PTC-FOZNN (no noise term) under cos noise: 6.1e-2 at t = 3 s and rising with cos t
        assert run.residual[post(run)].max() < (0.15 if (model, noise) == ("ptc-foznn", "cos") else 3e-2)


def test_sptc_an_foznn_noise_free_residual_grows_after_tc(runs):
    """Measured: with Δ = 0 the rule gives ζ = 0, t_p = t_c; the x/(t_p − t) term then amplifies the
    discretisation error (ε̇ = +ε/(t − t_p) − …): ‖ε‖ is 1.3e-5 at t_c and 0.21 at t = 3 s."""
    run = runs("sptc-an-foznn", "none")
    r = run.residual
    assert r[1000] < 5e-5
    assert r[-1] > 1e3 * r[1000] and r[-1] > 0.05
    assert np.median(r[post(run)]) > 1e-2  # measured 0.105


def test_sptc_an_foznn_zeta_positive_keeps_noise_free_residual_small(problem):
    """The same model with an explicit ζ = 0.1 > Δ = 0 (not the rule): median 5e-5 over (1, 3] s."""
    run = simulate(problem, model="sptc-an-foznn", dt=1e-3, t_end=T_END, zeta=0.1)
    assert np.median(run.residual[post(run)]) < 3e-4


@pytest.mark.parametrize("model,noise", [(m, nz) for m in ("sptc-nt-znn", "sptc-an-foznn", "ptc-foznn") for nz in NOISES
                                         if (m, nz) != ("sptc-an-foznn", "none")])  # that one: the test below
def test_zeroing_states_agree_with_quadprog_after_tc(runs, x_star, model, noise):
    run = runs(model, noise)
    err = np.abs(run.x - x_star).max(axis=1)[post(run)]
    # measured max 1.2e-2 … 6.8e-2 (ptc-foznn under cos noise), median 3e-5 … 4.7e-3
    assert err.max() < (0.15 if model == "ptc-foznn" else 0.05)
    assert np.median(err) < (1.5e-2 if model == "ptc-foznn" else 5e-3)


def test_sptc_an_foznn_noise_free_states_drift_from_quadprog(runs, x_star):
    run = runs("sptc-an-foznn", "none")
    err = np.abs(run.x - x_star).max(axis=1)
    assert err[1000] < 1e-3 and err[post(run)].max() > 0.1  # measured 0.40


# ---------------------------------------------------------------- gradient type, measured
# (model, noise): measured (median, min, max) of ‖ε‖ over (t_c, 3 s]. At γ = 2 the gradient-type models
# lag the moving solution of eq. (25) (‖ε‖ ≈ 1 for GNN, FO-GNN, PRAGNN; ≈ 0.14 for NIFZNN). For scale:
# a model that never moves (y ≡ 0) has ‖ε‖ = √(1 + sin² 2t) ∈ [1, 1.41].
GRADIENT_MEASURED = {
    ("gnn", "none"): (0.997, 0.740, 1.488), ("gnn", "cos"): (1.016, 0.697, 1.502),
    ("gnn", "white"): (0.999, 0.738, 1.489),
    ("fo-gnn", "none"): (0.984, 0.726, 1.467), ("fo-gnn", "cos"): (0.999, 0.685, 1.484),
    ("fo-gnn", "white"): (0.985, 0.724, 1.468),
    ("pragnn", "none"): (0.997, 0.740, 1.488), ("pragnn", "cos"): (0.981, 0.680, 1.481),
    ("pragnn", "white"): (0.967, 0.513, 1.390),
    ("nifznn", "none"): (0.136, 0.053, 0.369), ("nifznn", "cos"): (0.163, 0.088, 0.485),
    ("nifznn", "white"): (0.139, 0.062, 0.371),
}


@pytest.mark.parametrize("model,noise", list(GRADIENT_MEASURED))
def test_gradient_models_residual_range_on_eq25(runs, model, noise):
    """The measured median, min and max of ‖ε‖ after t_c, each within ±20 %."""
    r = runs(model, noise).residual[post(runs(model, noise))]
    for got, want in zip((np.median(r), r.min(), r.max()), GRADIENT_MEASURED[model, noise], strict=True):
        assert 0.8 * want < got < 1.2 * want, (got, want)


def test_znn_converges_exponentially_not_in_predefined_time(runs):
    run = runs("znn", "none")
    assert 0.05 < run.residual[1000] < 0.3  # measured 0.134 at t_c
    assert np.median(run.residual[post(run)]) < 5e-2  # measured 1.8e-2


def test_pragnn_equals_gnn_without_noise(runs):
    """With Δ = 0 the rule gives γ₃ = ζ = 0 and γ₂ = 0: PRAGNN's k(t) = γ makes it a GNN."""
    np.testing.assert_array_equal(runs("pragnn", "none").y, runs("gnn", "none").y)


# ---------------------------------------------------------------- determinism and noise
def test_white_noise_determinism_under_seed(problem):
    kw = dict(model="sptc-an-foznn", dt=1e-3, t_end=0.5)
    a = simulate(problem, noise=make_noise("white", 0.5), seed=7, **kw)
    b = simulate(problem, noise=make_noise("white", 0.5), seed=7, **kw)
    c = simulate(problem, noise=make_noise("white", 0.5), seed=8, **kw)
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.residual, b.residual)
    assert np.abs(a.y - c.y).max() > 1e-6
    # the same Noise object reused gives the same run again (reset re-seeds it)
    nz = WhiteNoise(0.5)
    np.testing.assert_array_equal(simulate(problem, noise=nz, seed=7, **kw).y,
                                  simulate(problem, noise=nz, seed=7, **kw).y)


@pytest.mark.parametrize("model", ["gnn", "znn", "sptc-an-foznn"])
def test_callable_noise_is_added_to_every_component(problem, model):
    fn = lambda t: 0.3 + t  # noqa: E731
    run = simulate(problem, model=model, dt=1e-3, t_end=0.01, noise=fn)
    ref = simulate(problem, model=model, dt=1e-3, t_end=0.01)
    assert run.bound == pytest.approx(0.31)  # max |δ(t_k)| over the grid
    diff = run.y[1] - ref.y[1]  # first step from the same y₀ = 0: Δy = dt · (δ term)
    if model == "gnn":  # explicit: ẏ = … + δ
        np.testing.assert_allclose(diff, 1e-3 * 0.3, rtol=1e-9)
    else:  # implicit (eq. 8 / 12): M ẏ = … + δ  →  Δy = dt · M⁻¹ δ
        _, M, _, _ = evaluate(problem.snapshot(0.0), np.zeros(7))
        np.testing.assert_allclose(diff, 1e-3 * np.linalg.solve(M, np.full(7, 0.3)), rtol=1e-7, atol=1e-15)
