"""The time integrators (solvers.integrators): order, stability, the compiled stages against numpy,
rk45 against rk4, the robot loop by stages, and bad input.

Order of convergence: ZNN (linear activation) on eq. (25) without its inequality rows is a linear
ODE whose solution is known in closed form: ε is affine in y, ε = M(t) y + c(t), and ZNN's
M ẏ = −∂ε/∂t − γε makes ε̇ = −γε, so y(t) = M(t)⁻¹(ε(0) e^{−γt} − c(t)). The errors below are
against that exact solution of the network's ODE (not against x*).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from solvers import (
    ALL_INTEGRATORS,
    INTEGRATORS,
    TVQP,
    ModelParams,
    Stepper,
    evaluate,
    get_integrator,
    make_noise,
    paper_eq25,
    simulate,
)

GAMMA = 2.0
T_ORDER = 2.0
ORDER_DTS = {"euler": (0.02, 0.01, 0.005, 0.0025), "rk4": (0.04, 0.02, 0.01, 0.005),
             "taylor-zhang": (0.02, 0.01, 0.005, 0.0025)}


def eq25_equality_only() -> TVQP:
    """Eq. (25)'s H, ρ, A, b (analytic derivatives) without C, d: a smooth problem, no kink."""
    P = paper_eq25()
    f, df = P._fn, P._dfn
    return TVQP(H=f["H"], rho=f["rho"], A=f["A"], b=f["b"], dH=df["H"], drho=df["rho"], dA=df["A"], db=df["b"])


def exact_znn(problem: TVQP, t: np.ndarray, y0: np.ndarray, gamma: float) -> np.ndarray:
    """The exact solution of ZNN's ODE on an equality-only TVQP (module docstring)."""
    size = y0.size
    eps0 = evaluate(problem.snapshot(0.0), y0.copy())[0].copy()
    out = np.empty((t.size, size))
    for k, tk in enumerate(t):
        eps, M = (a.copy() for a in evaluate(problem.snapshot(float(tk)), np.zeros(size))[:2])
        out[k] = np.linalg.solve(M, eps0 * math.exp(-gamma * tk) - eps)
    return out


@pytest.fixture(scope="module")
def smooth():
    return eq25_equality_only()


def test_registry():
    assert ALL_INTEGRATORS == ("euler", "rk4", "taylor-zhang", "rk45", "backward-euler")
    assert {k: v.order for k, v in INTEGRATORS.items()} == {"euler": 1, "rk4": 4, "taylor-zhang": 2}
    assert not INTEGRATORS["euler"].ours and INTEGRATORS["rk4"].ours and INTEGRATORS["taylor-zhang"].ours
    assert INTEGRATORS["rk4"].stages == 4 and INTEGRATORS["taylor-zhang"].startup == 2


@pytest.mark.parametrize("name", list(ORDER_DTS))
def test_order_of_convergence(smooth, name):
    """log–log slope of max_k |y_k − y(t_k)| against dt: 1 (euler), 4 (rk4), 2 (taylor-zhang), ±0.3."""
    dts = ORDER_DTS[name]
    errs = []
    for dt in dts:
        run = simulate(smooth, "znn", dt=dt, t_end=T_ORDER, integrator=name, gamma=GAMMA)
        errs.append(np.abs(run.y - exact_znn(smooth, run.t, np.zeros(3), GAMMA)).max())
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(slope - INTEGRATORS[name].order) <= 0.3, (name, errs, slope)
    assert errs[-1] > 1e-12  # above round-off: the slope measures truncation error


@pytest.mark.parametrize("name", list(INTEGRATORS))
@pytest.mark.parametrize("model", ["znn", "sptc-an-foznn"])
def test_compiled_stages_equal_the_numpy_step(name, model):
    """The compiled stage loop (Stepper.step) and the plain-numpy Integrator.step give the same y_k."""
    problem, dt, K = paper_eq25(), 1e-3, 60
    noise = make_noise("cos", 0.2)
    st = Stepper(model, problem.dims, dt, noise=noise, integrator=name)
    ref = Stepper(model, problem.dims, dt, noise=make_noise("cos", 0.2))  # its derivative() is R(y, t)

    def rhs(y, t):
        ref.y[:] = y
        return ref.derivative(problem.snapshot(t), t).copy()

    integ = INTEGRATORS[name]
    y, hist = np.zeros(st.size), []
    for k in range(K):
        t = k * dt
        st.step(problem.snapshot(t), t, lambda ts, _y: problem.snapshot(ts))
        y = integ.step(y, rhs, t, dt, hist)
    np.testing.assert_allclose(st.y, y, rtol=1e-11, atol=1e-13)
    assert np.abs(y).max() > 1e-2  # the state moved


def test_rk45_matches_the_exact_solution(smooth):
    run = simulate(smooth, "znn", dt=0.01, t_end=T_ORDER, integrator="rk45", gamma=GAMMA, rtol=1e-10, atol=1e-12)
    err = np.abs(run.y - exact_znn(smooth, run.t, np.zeros(3), GAMMA)).max()
    assert err < 1e-8 and run.info["integrator"] == "rk45" and run.info["nfev"] > 0


# --- the Taylor–Zhang formula's stable range on ẏ = −γy, h = γτ ------------------------------------------

def tz_spectral_radius(h: float) -> float:
    """max |root| of y_{k+1} = (3/2 − h) y_k − y_{k−1} + ½ y_{k−2}: z³ − (3/2 − h) z² + z − ½."""
    return float(np.abs(np.roots([1.0, -(1.5 - h), 1.0, -0.5])).max())


def test_taylor_zhang_stable_range_from_the_roots():
    """Stable for 0 < h < 1 (the module docstring; Zhang et al. 2015): at h = 1 the polynomial is
    (z − ½)(z² + 1), roots ±i on the unit circle; beyond, a root leaves the disc; at h → 0, z = 1."""
    assert all(tz_spectral_radius(h) < 1.0 for h in np.linspace(1e-3, 0.999, 200))
    assert tz_spectral_radius(1.0) == pytest.approx(1.0, abs=1e-12)
    assert all(tz_spectral_radius(h) > 1.0 for h in (1.001, 1.1, 1.5, 2.0, 4.0))
    lo, hi = 0.5, 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if tz_spectral_radius(mid) < 1.0 else (lo, mid)
    assert lo == pytest.approx(1.0, abs=1e-9)
    hs = np.linspace(0.01, 0.99, 981)
    best = hs[np.argmin([tz_spectral_radius(h) for h in hs])]
    assert best == pytest.approx(0.24, abs=0.01)  # the fastest-decaying h (ρ ≈ 0.794)


@pytest.mark.parametrize("h", [0.24, 0.5, 0.9, 0.99, 1.01, 1.1, 1.5])
def test_taylor_zhang_stable_range_simulated(h):
    """The Stepper on a scalar TVQP (H = 1, ρ = 0): ZNN's ε = x obeys the test equation ε̇ = −γε exactly, so
    taylor-zhang with γ = h/τ is the scalar recursion above: its growth rate per step is the spectral radius."""
    tau = 1e-2
    problem = TVQP(H=lambda t: np.array([[1.0]]), rho=lambda t: np.zeros(1), dH=lambda t: np.zeros((1, 1)),
                   drho=lambda t: np.zeros(1))
    st = Stepper("znn", problem.dims, tau, ModelParams(gamma=h / tau), integrator="taylor-zhang",
                 state_limit=1e300)
    st.reset(np.array([1.0]))
    snap = problem.snapshot(0.0)
    eps = np.array([st.step(snap, k * tau) for k in range(1300)])
    rate = (eps[1200:1300].max() / eps[200:300].max()) ** (1 / 1000)
    assert rate == pytest.approx(tz_spectral_radius(h), rel=2e-3)
    assert (rate < 1.0) == (h < 1.0)  # decays inside (0, 1), grows beyond


# --- rk45 against rk4 on eq. (25), noise-free ------------------------------------------------------------

@pytest.mark.parametrize("model, tol", [("sptc-nt-znn", 3e-6), ("sptc-an-foznn", 3e-5)])
def test_rk45_and_rk4_give_the_same_trajectory(model, tol):
    """Eq. (25), δ = 0, up to t = 0.99 s (the gains 1/(t_c − t) reach 100): rk4 at dt = 1e-4 and rk45 (rtol
    1e-10, sampled on the same grid, the same divisor floor dt) give the same y to ``tol`` (measured
    max |Δy|: 9.7e-7 and 1.24e-5). After t_c they part (1.1e-5 and 6.3e-4 by t = 1.05 s: rk4 at dt = 1e-4
    has not converged there, and SPTC-AN-FOZNN's noise-free ε grows after t_c: REPRODUCTION.md)."""
    problem = paper_eq25()
    a = simulate(problem, model, dt=1e-4, t_end=0.99, integrator="rk4")
    b = simulate(problem, model, dt=1e-4, t_end=0.99, integrator="rk45", rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a.y, b.y, rtol=0, atol=tol)
    assert np.abs(a.y).max() > 0.1 and b.residual[-1] < 1e-3


# --- bad input -------------------------------------------------------------------------------------------

def test_unknown_integrator_lists_the_valid_ones():
    with pytest.raises(ValueError, match=r"unknown integrator 'rk2'; valid: euler, rk4, taylor-zhang, rk45"):
        simulate(paper_eq25(), "znn", integrator="rk2", t_end=0.01)
    with pytest.raises(ValueError, match="unknown integrator 'heun'"):
        Stepper("znn", (2, 1, 4), integrator="heun")
    with pytest.raises(ValueError, match="runs through scipy in simulate"):
        Stepper("znn", (2, 1, 4), integrator="rk45")
    with pytest.raises(ValueError, match="qp is the exact per-step QP"):
        Stepper("qp", (2, 1, 4), integrator="rk4")


def test_rk45_refuses_white_noise():
    for noise in (make_noise("white", 0.5), make_noise("cos+white", 1.0)):
        with pytest.raises(ValueError, match="'rk45' cannot run with white noise"):
            simulate(paper_eq25(), "sptc-nt-znn", t_end=0.01, noise=noise, integrator="rk45")


@pytest.mark.parametrize("bad", [0.0, -1e-6, math.nan, math.inf, True, "1e-6"])
@pytest.mark.parametrize("name", ["rtol", "atol"])
def test_rk45_tolerances_must_be_positive_and_finite(name, bad):
    with pytest.raises(ValueError, match=f"{name} must be a finite number > 0"):
        simulate(paper_eq25(), "znn", t_end=0.01, integrator="rk45", **{name: bad})


def test_rk45_is_not_available_in_the_robot_loop():
    from robots.control import ExperimentConfig

    with pytest.raises(ValueError, match="unknown integrator 'rk45'; valid: euler, rk4, taylor-zhang"):
        ExperimentConfig(integrator="rk45").validate()
    with pytest.raises(ValueError, match="not available in the robot loop"):
        get_integrator("rk45", robot=True)


def test_study_tvqp_and_sweep_take_the_integrator():
    from app.study_tvqp import main, paper_cases
    from app.sweep.grid import build_sweep, config_hash

    assert {c.noise for c in paper_cases("rk45")} == {"none", "cos"}
    assert {c.noise for c in paper_cases("rk4")} == {"none", "cos", "white"}
    sw = build_sweep(["integrator=euler,rk4"], ["duration=0.01"])
    assert [c.integrator for c in sw.configs] == ["euler", "rk4"]
    assert len(set(sw.hashes())) == 2  # the row identity includes the integrator
    with pytest.raises(ValueError, match="integrator: unknown value 'rk45'; valid: euler, rk4, taylor-zhang"):
        build_sweep(["integrator=euler,rk45"])
    with pytest.raises(SystemExit):
        main(["--integrator", "rk45", "--rtol", "0", "--out", "/tmp/never"])
    assert config_hash(sw.configs[0]) != config_hash(sw.configs[1])


def test_lab_dropdown_labels_every_integrator_but_euler_ours():
    from app.lab import controls as C
    from robots.control import ExperimentConfig

    specs = {s.name: s for s in C.control_specs()}
    s = specs["integrator"]
    assert s.kind == "dropdown" and s.label == "Integrator"
    assert s.options() == ("euler", "rk4 (ours)", "taylor-zhang (ours)")
    assert s.choice("rk4 (ours)") == "rk4" and s.choice("euler") == "euler"
    line = C.status_line(ExperimentConfig(integrator="rk4"), list(specs.values()))
    assert "Integrator=rk4 (ours, not the paper)" in line
    assert "literal (paper)" in C.status_line(ExperimentConfig(), list(specs.values()))
    viser = pytest.importorskip("viser")
    from tests.conftest import free_port

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        ctl = C.Controls(server.gui, list(specs.values()), ExperimentConfig(), lambda: None,
                         auto_values={"zeta": lambda c: 10.0})
        for g in C.groups(list(specs.values())):
            ctl.build(g)
        h = ctl.handles["integrator"]
        assert h.options == ("euler", "rk4 (ours)", "taylor-zhang (ours)") and h.value == "euler"
        ctl.set_values({"integrator": "taylor-zhang"})
        assert h.value == "taylor-zhang (ours)" and ctl.config(ExperimentConfig()).integrator == "taylor-zhang"
        h.value = "rk4 (ours)"
        assert ctl.config(ExperimentConfig()).integrator == "rk4"
    finally:
        server.stop()


# --- the robot loop by stages ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def panda():
    from robots.loading import load_robot

    return load_robot("panda", offline=True)


@pytest.mark.parametrize("name", ["rk4", "taylor-zhang"])
def test_fused_stages_equal_the_reference_path(panda, name):
    """Experiment(fused=True) (four Pinocchio calls per RK4 step in compiled code) against the reference
    path (fused=False: KinematicQP.update at each stage state and Stepper.step with stage_snap), 300 steps
    with the §5 noise cos t + n̄(t): the same trajectory."""
    from robots.control import Experiment, ExperimentConfig

    cfg = ExperimentConfig(integrator=name, duration=0.03, period=10.0)
    a, b = Experiment(cfg, panda), Experiment(cfg, panda, fused=False)
    ra, rb = a.run(), b.run()
    assert a._fused is not None and b._fused is None
    assert ra.status == rb.status == "done" and a.k == b.k == 300
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.stepper.y, b.stepper.y, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(ra.q, rb.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ra.residual, rb.residual, rtol=1e-9, atol=1e-14)
    assert np.abs(a.q - a.q0).max() > 1e-5  # the arm moved


def test_reference_path_is_rk4_of_the_robot_ode(panda):
    """The reference path's rk4 step is plain RK4 (Integrator.step) of the robot ODE on Y = (q, y):
    q̇ = x, ẏ = R(y, t; J(q), J̇(q, x), p(q)), the kinematics at each stage state (noise cos t: a function of t)."""
    from robots.control import Experiment, ExperimentConfig

    cfg = ExperimentConfig(integrator="rk4", duration=0.01, period=10.0, noise="cos")
    ex, aux = Experiment(cfg, panda, fused=False), Experiment(cfg, panda, fused=False)
    n, dt = ex.n, cfg.dt

    def rhs(Y, t):
        snap = aux.kqp.update(Y[:n], Y[n:2 * n], t)
        aux.stepper.y[:] = Y[n:]
        return np.concatenate([Y[n:2 * n], aux.stepper.derivative(snap, t)])

    Y = np.concatenate([ex.q0, np.zeros(ex.stepper.size)])
    for k in range(20):
        ex.step()
        Y = INTEGRATORS["rk4"].step(Y, rhs, k * dt, dt)
    assert ex.status == "running" and ex.k == 20
    np.testing.assert_allclose(ex.q, Y[:n], rtol=0, atol=1e-13)
    np.testing.assert_allclose(ex.stepper.y, Y[n:], rtol=1e-10, atol=1e-12)
    assert np.abs(ex.stepper.y).max() > 1e-3


def test_rk4_at_dt_1e_4_tracks_the_panda_heart(panda):
    """rk4, dt = 1e-4, the §5 preset (cos t + n̄(t), seed 0), the first 1 s of the 10 s heart: it runs, and
    its tracking error is that of forward Euler's order (the noise sets it, ≈ dt·Δ: REPRODUCTION.md)."""
    from robots.control import Experiment, ExperimentConfig

    res = {}
    for name in ("euler", "rk4"):
        r = Experiment(ExperimentConfig(integrator=name, duration=1.0, period=10.0), panda).run()
        assert r.status == "done", r.message
        res[name] = r.summary()["max_tracking_error_m"]
    assert 5e-5 < res["rk4"] < 1.5e-4 and 0.5 < res["rk4"] / res["euler"] < 1.5, res


# --- the stability map's integrator axis ---------------------------------------------------------------

def _map_rows(integrator: str, bad_dt: float):
    from app.sweep.engine import make_row
    from app.sweep.grid import build_sweep, config_hash

    sw = build_sweep(["dt=1e-4,2e-4,5e-4,1e-3"], ["period=10", "duration=1", f"integrator={integrator}"])
    rows = []
    for c in sw.configs:
        status = "diverged" if c.dt >= bad_dt else "done"
        metrics = {"reached_end": status == "done", "max_tracking_error_m": 1e-4, "median_residual_after_tc": 1e-3,
                   "steps": c.steps, "simulated_time_s": 0.0098}
        rows.append(make_row(c.to_dict(), config_hash(c), status, "diverged", metrics, 0.5))
    return rows


def test_stability_map_judges_an_rk4_run_by_the_rk4_cells(tmp_path):
    import json

    from app.sweep.stability import build_map, dump_map, lookup, merge_maps
    from robots.control import ExperimentConfig

    euler = build_map(_map_rows("euler", 5e-4), "euler sweep")
    legacy = json.loads(dump_map(euler))
    for c in legacy["cells"]:  # a map made before the integrator existed: its cells were forward Euler
        del c["integrator"]
    p = tmp_path / "map.json"
    p.write_text(json.dumps(legacy))
    assert lookup(ExperimentConfig(dt=2e-4), p) is None
    a = lookup(ExperimentConfig(dt=2e-4, integrator="rk4"), p)
    assert a.kind == "outside" and "integrator = rk4 was not measured" in a.text and "(measured: euler)" in a.text
    merged = merge_maps(json.loads(p.read_text()), build_map(_map_rows("rk4", 2e-4), "rk4 sweep"))
    assert merged["command"] == "euler sweep && rk4 sweep" and len(merged["cells"]) == 8
    q = tmp_path / "merged.json"
    q.write_text(dump_map(merged))
    assert lookup(ExperimentConfig(dt=2e-4), q) is None  # euler at 2e-4: finishes
    a = lookup(ExperimentConfig(dt=2e-4, integrator="rk4"), q)
    assert a.kind == "fails" and a.cell["integrator"] == "rk4"
    assert a.text.startswith("measured: the literal SPTC-AN-FOZNN under rk4 (ours) diverges at dt = 2e-4")
    assert "it finishes at dt ≤ 1e-4, or with forward Euler (the paper's)" in a.text
    with pytest.raises(ValueError, match="cannot merge: the sweeps differ in gamma"):
        other = build_map(_map_rows("rk4", 2e-4))
        other["measured"] = other["measured"] | {"gamma": 3.0}
        merge_maps(merged, other)


def test_shipped_map_has_rk4_cells():
    from app.sweep.stability import load_map, lookup, map_image
    from robots.control import ExperimentConfig

    m = load_map()
    integ = {(c["model"], c["integrator"]) for c in m["cells"]}
    for model in ("sptc-an-foznn", "sptc-nt-znn", "ptc-foznn"):
        assert {(model, "euler"), (model, "rk4")} <= integ
        assert map_image(model, integrator="rk4") is not None
    a = lookup(ExperimentConfig(dt=1e-3, integrator="rk4"))
    assert a is not None and a.kind == "fails" and a.cell["integrator"] == "rk4"


# --- stage times on t_c (a report for the lead: solvers/networks/*, the pre-t_c test) --------------------

@pytest.mark.parametrize("model", ["sptc-an-foznn", "sptc-nt-znn"])
@pytest.mark.parametrize("t_c, dt", [(0.01, 1e-4), (0.01, 2e-4), (1.0, 1e-3)])
def test_rk4_midpoint_stage_before_t_c_is_in_the_post_t_c_branch(model, t_c, dt):
    """An RK4 step from t_k = t_c − dt: its midpoint stages sit exactly on the networks' test t < t_c − dt/2,
    and solvers.kernel.stage_time puts them on the post-t_c side whatever the round-off (the stage's ẏ
    equals ẏ of the same state a hair later, i.e. in the post-t_c branch), at (t_c, dt) where round-off
    alone picked the pre-t_c branch ((0.01, 2e-4), (1, 1e-3)) and where it did not."""
    problem = paper_eq25()
    st = Stepper(model, problem.dims, dt, ModelParams(t_c=t_c), noise=make_noise("cos", 0.2), integrator="rk4")
    k = round(t_c / dt) - 1
    tk = k * dt
    st.y[:] = 0.1
    s0 = problem.snapshot(tk)
    ws, blk = st._ws, st._noise_block
    status, _ = st._kernel(0, tk, s0.H, s0.rho, s0.A, s0.b, s0.C, s0.d, s0.dH, s0.drho, s0.dA, s0.db, s0.dC,
                           s0.dd, ws, blk, 0)
    assert status == 5  # STAGE: the stage-1 state is now in st.y
    y1 = st.y.copy()
    ts = tk + 0.5 * dt + 1e-9 * dt
    s1 = problem.snapshot(ts)
    st._kernel(1, tk, s1.H, s1.rho, s1.A, s1.b, s1.C, s1.d, s1.dH, s1.drho, s1.dA, s1.db, s1.dC, s1.dd, ws, blk, 0)
    full = st.size
    k1 = ws[st._o["ks"] + full:st._o["ks"] + 2 * full].copy()
    ref = Stepper(model, problem.dims, dt, ModelParams(t_c=t_c), noise=make_noise("cos", 0.2))
    ref.y[:] = y1
    ref.y_prev[:] = y1
    b = ref.derivative(s1, tk + 0.5 * dt + 1e-6 * dt).copy()  # well inside the post-t_c side
    np.testing.assert_allclose(k1, b, rtol=1e-5, atol=1e-9)


def test_backward_euler_is_first_order_against_rk45_and_refuses_white_noise():
    """The stiff-capable reference (ours, solvers.stiff): y_{k+1} = y_k + dt ẏ(y_{k+1}) by Newton."""
    from solvers import make_noise, paper_eq25, simulate

    ref = simulate(paper_eq25(), model="sptc-nt-znn", dt=1e-3, t_end=0.3, integrator="rk45")
    errs = []
    for dt in (2e-3, 1e-3):
        run = simulate(paper_eq25(), model="sptc-nt-znn", dt=dt, t_end=0.3, integrator="backward-euler")
        step = int(round(dt / 1e-3))
        errs.append(float(np.abs(run.y - ref.y[::step]).max()))
        assert run.info["integrator"] == "backward-euler" and np.all(np.isfinite(run.y))
    assert 1.6 < errs[0] / errs[1] < 2.5  # order 1
    with pytest.raises(ValueError, match="white noise"):
        simulate(paper_eq25(), model="sptc-nt-znn", dt=1e-3, t_end=0.1, noise=make_noise("white", 0.5),
                 integrator="backward-euler")
