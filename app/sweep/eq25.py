"""A sweep task of the §4 numerical example (``problem=eq25``): one network on eq. (25), headless.

The run is :func:`solvers.simulate` on ``solvers.paper_eq25()`` with the configuration's network,
Δt, T, integrator, noise, seed and (γ, t_c, α, ζ) — the run the lab's eq. (25) page steps live,
bit for bit (``app.lab.eq25_runs``) — and its figures are ``app.study_tvqp.series_metrics``'
against the exact x*(t) (daqp, solved once per grid in each worker process). Row metrics:

  max_error_after_tc        max over the samples after t_c of max_i |x_i − x*_i|
  median_residual_after_tc  median ‖ε‖ after t_c (the robot rows' column of the same name)
  eps_tc, eps_end, eps_max_post, err_med_post, t_first_*/t_stay_*   as in app.study_tvqp
  steps, wall_time_s, steps_per_second

Status: ``done``, or ``diverged`` / ``singular`` (solvers.SolverError) with its message.

§4's setting (:data:`PAPER_S4`, the one home of the preset the lab's eq. (25) page, its "Paper
preset (§4)" button and ``python -m app [--headless] --problem eq25`` start from): the fields whose
§5 defaults (ExperimentConfig's) differ from §4's.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from robots.control import ExperimentConfig

# §4: "γ = 2, t_c = 1 s, ... forward Euler with Δt = 1e-3 s", T = 10 s; of its three noises the
# middle one, δ = 0.2 cos t, is the start (choice: the panel runs one noise at a time; none and
# white 0.5 are one dropdown away). γ = 2 and α = 0.5 are ExperimentConfig's defaults already.
PAPER_S4: dict = {"t_c": 1.0, "dt": 1e-3, "duration": 10.0, "noise": "cos", "noise_amplitude": 0.2,
                  "gamma": 2.0, "alpha": 0.5, "zeta": None}
# §5's values of the same fields (ExperimentConfig's defaults): what the robot page starts from.
PAPER_S5: dict = {k: ExperimentConfig.__dataclass_fields__[k].default for k in PAPER_S4}


def paper_s4(config: ExperimentConfig, keep: tuple[str, ...] = ()) -> ExperimentConfig:
    """``config`` with §4's values (PAPER_S4) for the fields not in ``keep``, and problem = eq25."""
    return dataclasses.replace(config, problem="eq25", **{k: v for k, v in PAPER_S4.items() if k not in keep})


def flag_given(argv: list[str], name: str) -> bool:
    """``--t-c`` / ``--t_c`` (or ``--t-c=…``) among argv."""
    forms = {"--" + name, "--" + name.replace("_", "-")}
    return any(a in forms or a.split("=", 1)[0] in forms for a in argv)


def start_config(config: ExperimentConfig, argv: list[str]) -> ExperimentConfig:
    """``--problem eq25`` on a command line: §4's values (PAPER_S4) for the fields not given as flags."""
    return paper_s4(config, keep=tuple(k for k in PAPER_S4 if flag_given(argv, k)))

_XSTAR: dict[tuple[float, float], np.ndarray] = {}  # (dt, T) → x*(t_k), per worker process
_XSTAR_KEPT = 4


def _exact(problem, t: np.ndarray, dt: float, t_end: float) -> np.ndarray:
    from app.study_tvqp import exact_states

    key = (dt, t_end)
    if key not in _XSTAR:
        if len(_XSTAR) >= _XSTAR_KEPT:
            _XSTAR.pop(next(iter(_XSTAR)))
        _XSTAR[key] = exact_states(problem, t)
    return _XSTAR[key]


def simulate_config(cfg):
    """The §4 run of ``cfg`` (an ExperimentConfig with problem = eq25): a solvers.Run."""
    import solvers

    p = cfg.model_params()
    return solvers.simulate(solvers.paper_eq25(), model=cfg.solver_model, dt=cfg.dt, t_end=cfg.duration,
                            noise=solvers.make_noise(cfg.noise, cfg.noise_amplitude), seed=cfg.seed,
                            integrator=cfg.integrator, gamma=p.gamma, t_c=p.t_c, alpha=p.alpha, zeta=p.zeta,
                            euler_clamp=p.euler_clamp, extra=p.extra)


def warm(cfg) -> None:
    """Compile (or load) the network's kernel: one short run (no figures)."""
    import dataclasses

    simulate_config(dataclasses.replace(cfg, duration=min(cfg.duration, 20 * cfg.dt)))


def run(cfg) -> tuple[str, str, dict]:
    """(status, message, metrics) of the §4 run of ``cfg``."""
    import solvers
    from app.study_tvqp import series_metrics

    tic = time.perf_counter()
    try:
        r = simulate_config(cfg)
    except solvers.SolverError as exc:
        status = "singular" if isinstance(exc, solvers.SingularMatrixError) else "diverged"
        return status, str(exc), {"steps": exc.step, "t_stopped": exc.t}
    wall = time.perf_counter() - tic
    m = series_metrics(r.t, r.residual, r.x, _exact(solvers.paper_eq25(), r.t, cfg.dt, cfg.duration), cfg.t_c)
    out = {"max_error_after_tc": m["err_max_post"], "median_residual_after_tc": m["eps_med_post"],
           **{k: v for k, v in m.items() if k not in ("err_max_post", "eps_med_post")},
           "steps": int(r.t.size), "wall_time_s": wall, "steps_per_second": r.t.size / wall if wall > 0 else None}
    return "done", f"reached T = {cfg.duration:g} s", out
