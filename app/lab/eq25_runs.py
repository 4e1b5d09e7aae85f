"""The paper's §4 numerical example, eq. (25), stepped live: the networks in lock-step beside x*(t).

No viser and no threads here (``app.lab.eq25_session`` paces it, ``app.lab.eq25_view`` draws it).
Each network is a :class:`solvers.Stepper` on the snapshots of ``solvers.paper_eq25()`` (eq. 25),
stepped exactly as :func:`solvers.simulate` steps it (same snapshot at t_k = k·Δt, same noise
stream from the seed), so a live run is bit for bit the headless one (tests/test_eq25_lab.py);
one snapshot per step serves every network (lock-step), and a multi-stage integrator's stage
snapshots are shared the same way. The exact solution x*(t) (daqp, ``solvers.exact``) is solved at
the recorded samples only.

Sample k (after the step at t_k): x_k (the state the step started from, ``Stepper.applied``),
‖ε(y_k, t_k)‖ and x*(t_k): the samples of ``simulate`` (k = 0 … round(T/Δt)). A network whose step
fails (diverged, M singular) stops with its message; its later samples are NaN; the others go on.

Settings: the ExperimentConfig fields that apply to eq. (25) (:data:`EQ25_FIELDS`); the others
(robot, path, the arm's) are unused. :data:`PAPER_S4` is §4's setting of the fields whose §5
defaults differ (the paper's "Paper preset (§4)").
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import solvers
from app.sweep.eq25 import PAPER_S4, PAPER_S5, paper_s4  # noqa: F401 - §4's preset (one home), re-exported
from robots.control import ExperimentConfig

from .history import History

# The fields a §4 run reads (the rest of ExperimentConfig is the robot's).
EQ25_FIELDS = ("model", "activation", "model_args", "duration", "dt", "integrator", "alpha", "t_c", "gamma", "zeta",
               "euler_clamp", "noise", "noise_amplitude", "seed")
EARLY_STEPS = 50  # every step is a sample for the first steps
SAMPLES_PER_SECOND = 200  # then a sample every 1/200 s of simulated time (every 5th step at Δt = 1e-3)


class Eq25Run:
    """One network on eq. (25) (its own Stepper, noise and seed)."""

    def __init__(self, config: ExperimentConfig, dims: tuple[int, int, int]):
        cfg = self.config = config
        self.model = cfg.model
        self.stepper = solvers.Stepper(cfg.solver_model, dims, cfg.dt, cfg.model_params(),
                                       solvers.make_noise(cfg.noise, cfg.noise_amplitude), cfg.seed,
                                       integrator=cfg.integrator)
        self.n = dims[0]
        self.reset()

    def reset(self) -> None:
        self.stepper.reset()
        self.status, self.message = "running", ""
        self.residual = math.nan
        self.stopped_at: float | None = None

    @property
    def active(self) -> bool:
        return self.status == "running"

    @property
    def exp(self) -> Eq25Run:
        """(The robot run's interface that app.lab.netparams reads: ``exp.config``, ``exp.stepper``.)"""
        return self

    @property
    def x(self) -> np.ndarray:
        """x_k of the last step (NaN once the run failed)."""
        return self.stepper.applied[: self.n] if self.status in ("running", "done") else np.full(self.n, np.nan)

    def step(self, snap, t: float, stage_snap) -> None:
        try:
            self.residual = float(self.stepper.step(snap, t, stage_snap))
        except (solvers.SolverError, ArithmeticError, np.linalg.LinAlgError) as exc:
            self.status = "singular" if isinstance(exc, solvers.SingularMatrixError) else "diverged"
            self.message, self.residual, self.stopped_at = str(exc), math.nan, t


class Eq25Runs:
    """The networks of one setting on eq. (25), in lock-step, with their history (see the module docstring)."""

    def __init__(self, config: ExperimentConfig, models: list[str], history_capacity: int = 20000,
                 args: dict[str, tuple] | None = None):
        """``args``: {model: model_args}, each network's own declared parameters (app.lab.netparams)."""
        if not models:
            raise ValueError("select at least one model")
        self.config = cfg = config.validate()
        if cfg.integrator not in solvers.INTEGRATORS:
            raise ValueError(f"integrator must be one of {', '.join(solvers.INTEGRATORS)}; got {cfg.integrator!r}")
        self.problem = solvers.paper_eq25()
        self.dims = self.problem.dims
        self.models = list(dict.fromkeys(models))
        args = args or {}
        self.runs = [Eq25Run(dataclasses.replace(cfg.for_model(m), model_args=args[m]).validate() if m in args
                             else cfg.for_model(m), self.dims) for m in self.models]
        self.steps = int(round(cfg.duration / cfg.dt))  # samples k = 0 … steps (simulate's grid)
        self.sample_every = max(1, int(round(1.0 / (SAMPLES_PER_SECOND * cfg.dt))))
        self.history = History(self.models, nq=self.dims[0], capacity=history_capacity)
        self._multi = self.runs[0].stepper.integrator.stages > 1
        self._stages: dict[float, object] = {}
        self._xstar_solver = solvers.QPSolver(self.dims)
        self.k = 0  # the next step's index
        self.total_steps = 0
        self.warm = False  # a first step was taken (the kernels are loaded)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        for r in self.runs:
            r.reset()
        self.k = 0
        self.history.clear()

    @property
    def t(self) -> float:
        """Simulated time of the last sample (0 before the first step)."""
        return max(self.k - 1, 0) * self.config.dt

    @property
    def active(self) -> bool:
        return self.k <= self.steps and any(r.active for r in self.runs)

    def _stage_snap(self, ts: float, _y):
        snap = self._stages.get(ts)
        if snap is None:
            snap = self._stages[ts] = self.problem.snapshot(ts)
        return snap

    # ------------------------------------------------------------------ stepping
    def step(self, n: int) -> int:
        """Up to n lock-step steps of every active network; records the samples. Returns steps taken."""
        dt, taken = self.config.dt, 0
        stage = self._stage_snap if self._multi else None
        while taken < n and self.active:
            k = self.k
            t = k * dt
            snap = self.problem.snapshot(t)
            self._stages.clear()
            for r in self.runs:
                if r.active:
                    r.step(snap, t, stage)
                    self.total_steps += 1
            self.k = k + 1
            taken += 1
            if k < EARLY_STEPS or k % self.sample_every == 0 or k == self.steps:
                self._record(t, snap)
        if self.k > self.steps:
            for r in self.runs:
                if r.active:
                    r.status, r.message = "done", f"reached T = {self.config.duration:g} s"
        return taken

    def _record(self, t: float, snap) -> None:
        try:
            xs = self._xstar_solver.solve(snap)[: self.dims[0]]
        except solvers.QPError:  # (eq. 25 is always feasible; a safeguard)
            xs = np.full(self.dims[0], np.nan)
        x = np.array([r.x for r in self.runs])
        err = np.abs(x - xs).max(axis=1)
        res = [r.residual if r.status in ("running", "done") else math.nan for r in self.runs]
        w = np.zeros(3)
        w[: self.dims[0]] = xs
        self.history.append(t, w, res, err, x, np.zeros((len(self.runs), 3)))

    def rows(self) -> list[dict]:
        """Per network: status, ‖ε‖ and max |x − x*| now, and the run's figures after t_c so far."""
        v = self.history.view()
        post = v["t"] > self.config.t_c
        out = []
        for j, r in enumerate(self.runs):
            res, err = v["residual"][:, j], v["error"][:, j]
            ok = post & np.isfinite(res)
            out.append({"model": r.model, "status": r.status, "message": r.message,
                        "residual": float(res[-1]) if len(res) else math.nan,
                        "error": float(err[-1]) if len(err) else math.nan,
                        "median_residual_after_tc": float(np.median(res[ok])) if ok.any() else math.nan,
                        "max_error_after_tc": float(np.max(err[ok])) if ok.any() else math.nan})
        return out
