"""Time stepping: forward Euler (§4: "discretized using the forward Euler method, Δt = 1e-3 s"), and ours.

:class:`Stepper` advances one model one step at a time on snapshots handed over by the caller; it
serves both :func:`simulate` (snapshots from a :class:`~solvers.tvqp.TVQP`) and the robot loop of
``robots.control`` (snapshots from Pinocchio). Nothing is simulated twice.

    y_{k+1} = y_k + dt · ẏ(y_k, t_k),   t_k = k · dt          (integrator "euler", the default)

The other integrators (rk4, taylor-zhang; rk45 through scipy in :func:`simulate`) are in
``solvers.integrators``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import kernel as _k
from . import models as _m
from .codegen import kernel_module
from .exact import QPError, QPSolver
from .integrators import INTEGRATORS, TABLEAU_SIZE, get_integrator
from .kkt import KKTBuffers, evaluate, fb_residual
from .noise import Noise, as_noise
from .params import ModelParams, UnknownParameterError
from .tvqp import TVQP, Snapshot


class SolverError(RuntimeError):
    """A run that cannot go on. ``model``, ``t`` and ``step`` say where."""

    def __init__(self, message: str, model: str, t: float, step: int):
        super().__init__(message)
        self.model, self.t, self.step = model, t, step


class DivergenceError(SolverError):
    """ẏ (or its right-hand side, or the new state) became non-finite, or |y| exceeded ``state_limit``."""


class SingularMatrixError(SolverError):
    """M(t) is singular: the solve of M ẏ = r failed although M and r are finite (zeroing-type
    models); for ``qp``, the snapshot's QP has no solution."""


class Stepper:
    """One model, stepped one step at a time by an integrator (``solvers.integrators``).

    Parameters
    ----------
    model : a name of ``solvers.MODELS``.
    dims : (n, m, p) of the problem.
    dt : step [s], in (0, t_c) for the models that use t_c.
    params : a :class:`~solvers.params.ModelParams` (defaults: §4's values).
    noise : a :class:`~solvers.noise.Noise` (None: no noise). Its ``bound`` is Δ.
    seed : seed of the noise generator.
    state_limit : a |y_i| beyond this counts as divergence (a safeguard, not in the paper).
    kkt : the linear algebra of the network models: "structured" (default; M is never formed, the
        complementarity rows are eliminated, ``solvers.kkt_reduced``) or "dense" (the reference:
        the dense M of eq. 7 and ``np.linalg.solve``). Same model, same ε; ẏ agrees to rounding.
    qp_solver : the QP solver of the ``qp`` model, one of ``solvers.exact.QP_SOLVERS``: "daqp"
        (default) or "quadprog" (the cross-check). Ignored by the network models.
    integrator : "euler" (default, the paper's), "rk4" or "taylor-zhang" (ours; ``solvers.integrators``).
        A multi-stage integrator needs the problem at the stage states: :meth:`step`'s ``stage_snap``.

    The network step is one compiled call per stage (the network's generated ``stage``,
    ``solvers.codegen``) on a workspace owned by the stepper: no allocation per step.
    """

    def __init__(self, model: str, dims: tuple[int, int, int], dt: float = 1e-3,
                 params: ModelParams | None = None, noise: Noise | None = None, seed: int = 0,
                 state_limit: float = 1e10, kkt: str = "structured", qp_solver: str = "daqp",
                 integrator: str = "euler"):
        self.spec = _m.get_spec(model)
        self.model = model
        n, m, p = (int(v) for v in dims)
        if n <= 0 or m < 0 or p < 0:
            raise ValueError(f"dims must be (n ≥ 1, m ≥ 0, p ≥ 0), got {dims}")
        if kkt not in _k.KKT_MODES:
            raise ValueError(f"kkt must be one of {', '.join(_k.KKT_MODES)}, got {kkt!r}")
        integ = get_integrator(integrator)
        if integ is None:
            raise ValueError(f"integrator {integrator!r} runs through scipy in simulate() only; a Stepper takes "
                             f"one of {', '.join(INTEGRATORS)}")
        self.integrator = integ
        self.dims = (n, m, p)
        self.size = n + m + p
        self.dt = float(dt)
        self.params = params if params is not None else ModelParams()
        self.noise = noise if noise is not None else as_noise(None)
        self.seed = seed
        self.state_limit = float(state_limit)
        self.kkt = kkt
        if not self.dt > 0 or not math.isfinite(self.dt):
            raise ValueError(f"dt must be > 0, got {dt}")
        if self.spec.is_network:
            prm = _m.resolve(self.spec, self.params, self.noise.bound, self.dt)
            self._qp = None
            integral = self.spec.integral
        else:
            if not self.params.tau > 0:
                raise ValueError(f"tau must be > 0, got {self.params.tau}")
            if integ.name != "euler":
                raise ValueError(f"qp is the exact per-step QP (no ODE to integrate): integrator must be euler, "
                                 f"got {integ.name!r}")
            prm = np.zeros(1)
            integral = False
            self._qp = QPSolver(self.dims, qp_solver)
        self.qp_solver = qp_solver
        ws, o = _k.layout(n, m, p, prm.size, integ.stages, integral)
        ws[_k.W_DT], ws[_k.W_LIMIT], ws[_k.W_TAU] = self.dt, self.state_limit, self.params.tau
        ws[_k.W_CLAMP] = 1.0 if self.params.euler_clamp else 0.0
        ws[_k.W_NHIST] = len(integ.beta)
        ws[o["tab"]:o["tab"] + TABLEAU_SIZE] = integ.packed()
        self._ws, self._o = ws, o
        self.prm = ws[o["prm"]:o["prm"] + prm.size]
        self.prm[:] = prm
        full = self.size * (2 if integral else 1)
        self.y = ws[o["y"]:o["y"] + self.size]
        self.z = ws[o["y"] + self.size:o["y"] + full]  # the extra state (empty unless the network declares it)
        self.y_prev = ws[o["yp"]:o["yp"] + self.size]
        self._state = ws[o["y"]:o["y"] + full]
        self._ydot_view = ws[o["ks"]:o["ks"] + self.size]
        self.buf = KKTBuffers(n, m, p)
        if self._qp is None:
            mod = kernel_module(self.spec)  # type: ignore[arg-type]
            self._module = mod
            self._kernel = mod.stage if kkt == "structured" else mod.stage_dense
            self._derivative = mod.derivative if kkt == "structured" else mod.derivative_dense
        self._c = integ.c
        self.k = 0
        self.reset()

    @property
    def bound(self) -> float:
        """Δ, the noise bound the model was configured with."""
        return self.noise.bound

    def reset(self, y0: np.ndarray | None = None) -> None:
        """Back to step 0 with state y0 (None: zeros), the extra state 0, and the noise re-seeded."""
        if y0 is None:
            self.y[:] = 0.0
        else:
            y0 = np.asarray(y0, dtype=np.float64).reshape(-1)
            if y0.shape != (self.size,):
                raise ValueError(f"mismatched shapes: y0 has shape {y0.shape}, expected ({self.size},) = n+m+p")
            if not np.all(np.isfinite(y0)):
                raise ValueError("y0 contains NaN or inf")
            self.y[:] = y0
        self.z[:] = 0.0
        self.y_prev[:] = self.y
        o = self._o
        self._ws[o["hist"]:o["K"]] = 0.0  # the integrator's past increments
        self._ws[_k.W_K] = 0.0
        self.k = 0
        nz = self.noise
        nz.reset(self.size, self.seed)
        form = nz.kernel_form()
        self._sampled = form is None  # a noise not of the form c + a cos t + b n̄: sampled in Python
        self._next_row = nz.next_row if form is not None and form[2] != 0.0 else None
        block = nz.block if self._next_row is not None else None
        self._noise_block: np.ndarray = block if block is not None else np.zeros((1, self.size))
        self._ws[_k.W_NOISE_C], self._ws[_k.W_NOISE_COS], self._ws[_k.W_NOISE_WHITE] = (
            form if form is not None else (0.0, 0.0, 1.0))

    @property
    def t(self) -> float:
        return self.k * self.dt

    @property
    def applied(self) -> np.ndarray:
        """The state y_k that the last step started from (its x is the q̇ a robot should apply)."""
        return self.y_prev

    @property
    def rhs(self) -> np.ndarray:
        """ẏ(y_k, t_k) of the last step of a network model (its first stage; a view of the kernel's buffer).

        Undefined for ``qp`` (it has no ẏ: its state is the QP solution of each snapshot).
        """
        return self._ydot_view

    def step(self, snap: Snapshot, t: float | None = None, stage_snap=None) -> float:
        """Advance y by one step on ``snap`` (the problem at t_k). Returns ‖ε(y_k, t_k)‖₂.

        ``stage_snap(t_s, y_s) -> Snapshot``: the problem at a later stage's time and state (needed by a
        multi-stage integrator; for a TVQP given as functions of t, ``lambda ts, y: problem.snapshot(ts)``).
        """
        k = self.k
        if t is None:
            t = k * self.dt
        if self._qp is not None:
            res = self._exact_step(snap, t)
        else:
            nxt = self._next_row
            row = nxt() if nxt is not None else 0
            if self._sampled:
                self._noise_block[0] = self.noise.sample(t, k)
            kern, ws, block = self._kernel, self._ws, self._noise_block
            s = snap
            status, res = kern(0, t, s.H, s.rho, s.A, s.b, s.C, s.d, s.dH, s.drho, s.dA, s.db, s.dC, s.dd,
                               ws, block, row)
            stage = 1
            while status == _k.STAGE:
                if stage_snap is None:
                    raise ValueError(f"integrator {self.integrator.name!r} has {self.integrator.stages} stages: "
                                     "Stepper.step needs stage_snap(t_s, y_s) -> Snapshot")
                s = stage_snap(float(_k.stage_time(t, self._c[stage], self.dt)), self.y)
                status, _ = kern(stage, t, s.H, s.rho, s.A, s.b, s.C, s.d, s.dH, s.drho, s.dA, s.db, s.dC,
                                 s.dd, ws, block, row)
                stage += 1
            if status != 0:
                self._fail(status, t, s)
        self.k = k + 1
        return res

    def derivative(self, snap: Snapshot, t: float) -> np.ndarray:
        """ẏ (and ż) of the current state at t on ``snap``, no step (a view; rk45 and the tests)."""
        if self._qp is not None:
            raise ValueError("qp has no ẏ (its state is the QP solution of each snapshot)")
        s = snap
        status, _ = self._derivative(t, s.H, s.rho, s.A, s.b, s.C, s.d, s.dH, s.drho, s.dA, s.db, s.dC, s.dd,
                                     self._ws, self._noise_block, 0)
        if status != 0:
            self._fail(status, t, snap)
        o = self._o
        return self._ws[o["ks"]:o["ks"] + self._state.size]

    def residual(self, snap: Snapshot, t: float | None = None) -> float:
        """‖ε(y, t)‖₂ of the current state on ``snap`` (no step; ``t`` only names the instant in errors).

        For the exact model ``qp`` the state at t is by definition the QP solution of ``snap``; when
        that QP has no solution this raises :class:`SingularMatrixError` (never a stale residual).
        """
        y = self.y if self._qp is None else self._solve_exact(snap, self.t if t is None else t)
        b = self.buf  # ε alone (kkt.fb_residual: the same ε as the step's, without forming M)
        return float(fb_residual(snap.H, snap.rho, snap.A, snap.b, snap.C, snap.d, y, self.params.tau, b.eps,
                                 b.w1, b.w2))

    def _solve_exact(self, snap: Snapshot, t: float) -> np.ndarray:
        assert self._qp is not None
        try:
            return self._qp.solve(snap)
        except QPError as exc:
            raise self.qp_failure(exc, t) from exc

    def _exact_step(self, snap: Snapshot, t: float) -> float:
        assert self._qp is not None
        try:
            x, lam = self._qp.solve_parts(snap)
        except QPError as exc:
            raise self.qp_failure(exc, t) from exc
        s = snap
        return _k.qp_finish(s.H, s.rho, s.A, s.b, s.C, s.d, x, lam, self._ws)

    def qp_failure(self, exc: Exception, t: float) -> SingularMatrixError:
        """The error of a ``qp`` step whose QP has no solution (``exc``: the QPError) at t."""
        return SingularMatrixError(f"qp failed at t = {t:.6g} s (step {self.k}): {exc}", "qp", t, self.k)

    def _fail(self, status: int, t: float, snap: Snapshot):
        if status == _k.SHAPE:
            raise ValueError(f"mismatched shapes: snapshot dims {snap.dims}, stepper dims {self.dims} "
                             "(every snapshot array must match (n, m, p))")
        if status == _k.LIMIT:
            raise DivergenceError(
                f"{self.model} diverged at t = {t:.6g} s (step {self.k}): |y| exceeded "
                f"state_limit = {self.state_limit:g}", self.model, t, self.k)
        if status == _k.SINGULAR:
            raise SingularMatrixError(
                f"{self.model}: M(t) is singular or ill-conditioned at t = {t:.6g} s (step {self.k}); "
                "check that A(t) and the active rows of C(t) have full row rank", self.model, t, self.k)
        raise DivergenceError(
            f"{self.model} diverged at t = {t:.6g} s (step {self.k}): ẏ or the state became non-finite",
            self.model, t, self.k)


@dataclass
class Run:
    """A simulated run: samples t_k, states y_k and residuals ‖ε(y_k, t_k)‖₂."""

    model: str
    t: np.ndarray  # (K,)
    y: np.ndarray  # (K, n+m+p)
    residual: np.ndarray  # (K,)
    dims: tuple[int, int, int]
    params: ModelParams
    noise: str
    bound: float
    info: dict = field(default_factory=dict)

    @property
    def x(self) -> np.ndarray:
        """(K, n): the primal part of y."""
        return self.y[:, : self.dims[0]]


def simulate(problem: TVQP, model: str = "sptc-an-foznn", dt: float = 1e-3, t_end: float = 10.0,
             noise=None, seed: int = 0, y0: np.ndarray | None = None, progress: bool = False,
             integrator: str = "euler", rtol: float = 1e-9, atol: float = 1e-12, **params) -> Run:
    """Run ``model`` on ``problem`` over [0, t_end], sampled every ``dt``, with ``integrator``.

    ``integrator``: "euler" (the paper's §4 forward Euler, the default), "rk4", "taylor-zhang" (fixed
    step dt) or "rk45" (scipy's ``solve_ivp``, adaptive, with ``rtol``/``atol``; noise kinds that are
    functions of t only). See ``solvers.integrators``.
    ``noise``: None, a :class:`~solvers.noise.Noise`, a kind name, or a callable of t returning a
    float that is added to every component (its bound Δ is taken as max |δ(t_k)| on the grid).
    ``params``: any :class:`~solvers.params.ModelParams` field (γ, t_c, α, ζ, …); fields the model
    does not use are ignored, except ``euler_clamp=True``, which only the zeroing-type models accept
    (ValueError otherwise); unknown names raise. ``zeta`` defaults to the rule ζ = 5Δ.
    """
    if not isinstance(problem, TVQP):
        raise ValueError(f"problem must be a solvers.TVQP, got {type(problem).__name__}")
    if not (t_end > 0 and math.isfinite(t_end)):
        raise ValueError(f"t_end must be > 0, got {t_end}")
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"dt must be > 0, got {dt}")
    unknown = set(params) - set(ModelParams.names())
    if unknown:
        raise UnknownParameterError(
            f"unknown parameter(s) {sorted(unknown)}; valid: {', '.join(ModelParams.names())}")
    ode = get_integrator(integrator) is None
    K = int(round(t_end / dt)) + 1
    times = np.arange(K) * dt
    nz = as_noise(noise, times)
    if ode and integrator != "rk45":  # ours: a stiff scipy method (solvers.stiff)
        from .stiff import simulate_stiff

        return simulate_stiff(problem, model, dt, times, nz, seed, y0, ModelParams(**params), rtol, atol, integrator)
    if ode:
        return _simulate_ivp(problem, model, dt, times, nz, seed, y0, ModelParams(**params), rtol, atol)
    stepper = Stepper(model, problem.dims, dt, ModelParams(**params), nz, seed, integrator=integrator)
    stepper.reset(y0)
    ys = np.empty((K, stepper.size))
    res = np.empty(K)
    it = range(K)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc=model, unit="step", leave=False)
    stage_snap = (lambda ts, y: problem.snapshot(ts)) if stepper.integrator.stages > 1 else None
    for k in it:
        res[k] = stepper.step(problem.snapshot(times[k]), times[k], stage_snap)
        ys[k] = stepper.applied
    return Run(model, times, ys, res, problem.dims, stepper.params, nz.describe(), nz.bound,
               {"integrator": stepper.integrator.name})


def _ode_stepper(integrator: str, problem: TVQP, model: str, dt: float, nz: Noise, seed: int, y0,
                 params) -> Stepper:
    """A reset ``Stepper`` for an ODE integrator that calls the network's ``derivative`` (rk45 here,
    backward-euler in stiff.py); ValueError for white noise or a model with no ODE (qp)."""
    form = nz.kernel_form()
    if form is not None and form[2] != 0.0:
        raise ValueError(f"integrator {integrator!r} cannot run with white noise ({nz.describe()}): an adaptive step "
                         "has no meaning against a per-step random sample; use noise none, constant or cos, or a "
                         "fixed-step integrator (euler, rk4, taylor-zhang)")
    st = Stepper(model, problem.dims, dt, params, nz, seed)
    if not st.spec.is_network:
        raise ValueError(f"integrator {integrator!r} integrates a network's ODE; qp has none (use integrator euler)")
    st.reset(y0)
    return st


def _simulate_ivp(problem: TVQP, model: str, dt: float, times: np.ndarray, nz: Noise, seed: int, y0, params,
                  rtol: float, atol: float) -> Run:
    """``simulate`` with scipy's adaptive RK45 (Dormand–Prince); the network's ẏ is its compiled ``derivative``.

    The gains' divisor floors use ``dt`` (the output grid), as for the fixed-step integrators. FO-GNN's
    y_{i−1} is the state itself (there is no previous step), i.e. its |·|^{1−α} factor is |ε_fo|^{1−α}.
    """
    from scipy.integrate import solve_ivp

    for name, v in (("rtol", rtol), ("atol", atol)):
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    st = _ode_stepper("rk45", problem, model, dt, nz, seed, y0, params)
    state = st._state
    y_prev = st.y_prev

    def f(t, Y):
        state[:] = Y
        y_prev[:] = st.y
        if st._sampled:
            st._noise_block[0] = nz.sample(t, 0)
        return st.derivative(problem.snapshot(t), t).copy()

    sol = solve_ivp(f, (0.0, float(times[-1])), state.copy(), method="RK45", t_eval=times, rtol=rtol, atol=atol)
    if sol.status != 0 or sol.y.shape[1] != times.size:
        raise DivergenceError(f"{model}: rk45 failed at t = {sol.t[-1] if sol.t.size else 0.0:.6g} s: {sol.message}",
                              model, float(sol.t[-1]) if sol.t.size else 0.0, int(sol.t.size))
    ys = np.ascontiguousarray(sol.y[:st.size].T)
    res = np.array([evaluate(problem.snapshot(t), ys[k].copy(), params.tau, st.buf)[3] for k, t in enumerate(times)])
    return Run(model, times, ys, res, problem.dims, st.params, nz.describe(), nz.bound,
               {"integrator": "rk45", "rtol": rtol, "atol": atol, "nfev": int(sol.nfev)})
