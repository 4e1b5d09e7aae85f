"""The kinematic control loop of paper §5: a solvers.Stepper drives q̇, q integrates by forward Euler.

At every step k (t_k = k·dt):

    snapshot  = eq. (26)–(27) at (q_k, x_k, t_k)          (robots.kinematic_qp; x_k = the network's q̇)
    y_{k+1}   = Stepper.step(snapshot, t_k)              (any model of solvers.MODELS, incl. ``qp``)
    q_{k+1}   = q_k + dt · x_k                           (forward Euler; x_k = stepper.applied[:n])

:class:`ExperimentConfig` is the ONE home of every experiment parameter (the headless CLI and the
browser lab generate their controls from its fields). Where the paper is silent, the field's
comment says what we chose.

Failure statuses (``Experiment.status``; the run stops, q stays finite):
  ``diverged``    the network's state blew up (solvers.DivergenceError), or the tracking error
                  exceeded ``abort_error`` (the path is too fast or out of reach)
  ``singular``    σ_min(J) < ``singular_threshold`` (the arm reached a singular pose), or M(t) singular
  ``infeasible``  model ``qp`` only: the per-step QP had no solution (J q̇ = ẇ unreachable within the bounds)
  ``unreachable`` before the start: part of the path lies farther from the shoulder than the arm reaches
  ``limit``       a joint left [q⁻, q⁺] by more than ``limit_tolerance`` (with ``stop_on_limit``: at
                  once; otherwise the run continues and ``limit`` is the final status)
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, fields

import numpy as np
from numba import njit

import solvers
from solvers import MODELS, NOISE_KINDS, ModelParams, Stepper, make_noise

from .kinematic_qp import LIMIT_CENTERS, KinematicQP
from .loading import ROBOTS, load_robot
from .paths import PATHS, make_path

JOINT_LIMIT_PRESETS = ("robot", "paper")
# Paper §5.1's joint-angle range (degrees), "consistent with ... the real robot arm" (the Rizon's).
PAPER_Q_LOWER_DEG = (-161.0, -131.5, -172.5, -107.0, -172.5, -82.5, -172.5)
PAPER_Q_UPPER_DEG = (161.0, 131.5, 172.5, 155.0, 172.5, 262.5, 172.5)

FAILED = ("diverged", "singular", "infeasible", "unreachable", "limit")


def _f(default, help: str, choices=None, *, label: str | None = None, lo: float | None = None,
       hi: float | None = None, step: float | None = None, lab: bool = False, ours: bool = False,
       group: str = "Parameters", **kw):
    """A field with its metadata, the one home of everything a control or a flag needs.

    help: the flag's help and the control's hint; choices: the valid values (a dropdown);
    label: the control's label (lab=True: the field has a lab control); lo/hi/step: its range;
    ours: NOT in the paper (the lab labels it "(ours)"); group: the lab folder it sits in.
    """
    md: dict = {"help": help, "lab": lab, "ours": ours, "group": group}
    if choices is not None:
        md["choices"] = tuple(choices)
    for key, val in (("label", label), ("lo", lo), ("hi", hi), ("step", step)):
        if val is not None:
            md[key] = val
    return field(default=default, metadata=md, **kw)


@dataclass
class ExperimentConfig:
    """Every parameter of one §5 experiment (robot × path × model)."""

    robot: str = _f("panda", "robot model", ROBOTS, label="Robot", lab=True, group="Experiment")
    path: str = _f("heart", "end-effector path (eq. 28–30)", PATHS, label="Path", lab=True,
                   group="Experiment")
    model: str = _f("sptc-an-foznn", "neural model (or qp: exact QP by quadprog each step)", tuple(MODELS),
                    label="Model", lab=True, group="Experiment")
    duration: float = _f(10.0, "total time [s] = T, the path period (paper silent; we use 10 s)",
                         label="Duration [s]", lo=1e-6, step=0.5, lab=True)
    period: float | None = _f(None, "path period T [s]; none → duration (the paper: one period per run)")
    dt: float = _f(1e-4, "forward-Euler step [s] (paper silent for §5; we use 1e-4: the literal "
                   "SPTC-AN-FOZNN diverges after t_c = 0.01 s for dt ≥ 5e-4 (REPRODUCTION.md); §4 uses 1e-3)",
                   label="dt [s]", lo=1e-9, step=1e-5, lab=True)
    alpha: float = _f(0.5, "fractional order α (§5: 0.5)", label="α", lo=0.05, hi=1.0, step=0.05, lab=True)
    t_c: float = _f(0.01, "predefined convergence time t_c [s] (§5: 0.01)", label="t_c [s]", lo=1e-9,
                      step=1e-4, lab=True)
    gamma: float = _f(2.0, "gain γ (§4: 2; §5 silent)", label="γ", lo=1e-12, step=0.1, lab=True)
    zeta: float | None = _f(None, "ζ of the anti-noise models; none → the rule ζ = 5Δ (§4)", label="ζ",
                              lo=0.0, step=0.1, lab=True)
    euler_clamp: bool = _f(False, "NOT the paper: overshoot-free Euler step of the ZNN activations "
                           "(solvers.params, euler_clamp); false = the literal model. Applies to the "
                           "zeroing-type models only; ignored for the gradient-type models and qp",
                           label="Euler clamp", lab=True, ours=True)
    noise: str = _f("cos+white", "noise δ(t) kind (§5: cos t + n̄(t))", NOISE_KINDS, label="Noise", lab=True)
    noise_amplitude: float = _f(1.0, "noise amplitude (§5: 1 → δ = cos t + n̄(t), Δ = 2)",
                                  label="Noise amplitude", lo=0.0, step=0.1, lab=True)
    seed: int = _f(0, "seed of the white noise", label="Seed", lo=0, step=1, lab=True)
    iota: float = _f(1.0, "ι of ρ = ι(q − q₀) (§5: 1)")
    qdot_max: float = _f(0.65, "joint-velocity bound q̇± = ±qdot_max [rad/s] (§5: 0.65)")
    kappa1: float = _f(0.8, "κ₁ ∈ (0,1) of eq. (27), lower-limit smoothing (paper silent; we use 0.8)")
    kappa2: float = _f(0.8, "κ₂ ∈ (0,1) of eq. (27), upper-limit smoothing (paper silent; we use 0.8)")
    limit_center: str = _f("paper", "centre of eq. (27)'s κ: paper = 0 where q⁻<0<q⁺ else midpoint; "
                           "midpoint = always the range's midpoint", LIMIT_CENTERS)
    joint_limits: str = _f("robot", "joint limits: the robot's own, or paper = §5.1's list", JOINT_LIMIT_PRESETS)
    heart_scale: float = _f(0.025, "heart scale a of eq. (28) [m] (paper silent; we use 0.025)")
    kp: float = _f(0.0, "position feedback b = ẇ + kp(w − f(q)) [1/s] (extension; 0 = paper)")
    singular_threshold: float = _f(1e-3, "stop as singular when σ_min(J) falls below this [m/rad]")
    abort_error: float = _f(0.05, "stop as diverged when the tracking error exceeds this [m]")
    limit_tolerance: float = _f(1e-9, "a joint beyond its limit by more than this [rad] counts as a violation")
    stop_on_limit: bool = _f(False, "stop at the first joint-limit violation (else report it at the end)")
    offline: bool | None = _f(None, "robot loading: offline only (none → env TVQP_OFFLINE)")

    def validate(self) -> ExperimentConfig:
        """Raise ValueError naming the first bad field and its valid choices / range."""
        for f in fields(self):
            ch = f.metadata.get("choices")
            if ch is not None and getattr(self, f.name) not in ch:
                raise ValueError(f"unknown {f.name} {getattr(self, f.name)!r}; valid: {', '.join(ch)}")
        positive = ("duration", "dt", "t_c", "gamma", "qdot_max", "heart_scale", "singular_threshold",
                    "abort_error")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        for name in ("iota", "kp", "noise_amplitude", "limit_tolerance"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number ≥ 0, got {v!r}")
        for name in ("kappa1", "kappa2"):
            v = getattr(self, name)
            if not (0.0 < v < 1.0):
                raise ValueError(f"{name} must be in (0, 1), got {v!r}")
        if not (0.0 < self.alpha <= 1.0):
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha!r}")
        if self.dt >= self.duration:
            raise ValueError(f"dt must be < duration = {self.duration} s, got dt = {self.dt}")
        if self.period is not None and not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"period must be > 0 s (or None for duration), got {self.period!r}")
        if self.zeta is not None and not (math.isfinite(self.zeta) and self.zeta >= 0):
            raise ValueError(f"zeta must be ≥ 0 (or None for the rule 5Δ), got {self.zeta!r}")
        return self

    def model_params(self) -> ModelParams:
        """The solver parameters (γ, t_c, α, ζ) in solvers' one home; the rest keep §4's values."""
        clamp = self.euler_clamp and solvers.get_spec(self.model).euler_clamp_applies
        return ModelParams(gamma=self.gamma, t_c=self.t_c, alpha=self.alpha, zeta=self.zeta,
                           euler_clamp=clamp)

    @property
    def steps(self) -> int:
        """Number of Euler steps K = round(T/dt)."""
        return int(round(self.duration / self.dt))

    def to_dict(self) -> dict:
        return asdict(self)


@njit(cache=True)
def _integrate(q, q_prev, x, dt, lo, hi):
    """q ← q + dt·x (only if every entry stays finite). Returns (ok, limit violation ≥ 0)."""
    n = q.shape[0]
    for i in range(n):
        if not math.isfinite(q[i] + dt * x[i]):
            return False, 0.0
    viol = 0.0
    for i in range(n):
        q_prev[i] = q[i]
        v = q[i] + dt * x[i]
        q[i] = v
        e = max(v - hi[i], lo[i] - v)
        if e > viol:
            viol = e
    return True, viol


class Experiment:
    """One §5 experiment, stepped one dt at a time (the browser lab) or run to the end (CLI, study).

    Readouts after each step (they describe the instant t_k of the step just taken, i.e. q before
    the Euler update): ``w`` target (3,), ``p`` = f(q_k) (3,), ``tracking_error`` = w − p (3,),
    ``residual`` ‖ε(y_k, t_k)‖, ``sigma_min`` σ_min(J(q_k)), ``limit_violation`` (max so far).
    ``t``, ``k``, ``q``, ``qdot`` are the current state: t = k·dt, q = q_k, qdot = the last applied q̇.
    """

    def __init__(self, config: ExperimentConfig | None = None, robot=None):
        self.config = cfg = (config if config is not None else ExperimentConfig()).validate()
        if robot is None:
            robot = load_robot(cfg.robot, offline=cfg.offline)
        elif robot.name != cfg.robot:
            raise ValueError(f"preloaded robot is {robot.name!r} but config.robot is {cfg.robot!r}")
        self.robot = robot
        n = robot.model.nv
        self.n = n
        if cfg.joint_limits == "paper":
            if n != len(PAPER_Q_LOWER_DEG):
                raise ValueError(f"joint_limits='paper' lists 7 joints; robot {robot.name} has {n}")
            self.q_lower = np.radians(PAPER_Q_LOWER_DEG)
            self.q_upper = np.radians(PAPER_Q_UPPER_DEG)
        else:
            self.q_lower = np.array(robot.q_lower, dtype=np.float64)
            self.q_upper = np.array(robot.q_upper, dtype=np.float64)
        self.q0 = np.array(robot.q_home, dtype=np.float64)
        bad = np.nonzero((self.q0 < self.q_lower) | (self.q0 > self.q_upper))[0]
        if bad.size:
            j = int(bad[0])
            raise ValueError(
                f"the start pose violates joint_limits={cfg.joint_limits!r}: joint {j + 1} "
                f"({robot.joint_names[j]}) q0 = {math.degrees(self.q0[j]):.1f}° outside "
                f"[{math.degrees(self.q_lower[j]):.1f}°, {math.degrees(self.q_upper[j]):.1f}°]; "
                f"use joint_limits='robot'")
        self.p0 = robot.fk(self.q0)
        self.period = cfg.duration if cfg.period is None else cfg.period
        self.path = make_path(cfg.path, self.p0, self.period, cfg.heart_scale)
        self.kqp = KinematicQP(robot.model, robot.ee_frame_id, self.path, self.q0, self.q_lower, self.q_upper,
                               cfg.qdot_max, cfg.iota, cfg.kappa1, cfg.kappa2, cfg.kp, cfg.limit_center)
        self.noise = make_noise(cfg.noise, cfg.noise_amplitude)
        self.stepper = Stepper(cfg.model, (n, 3, 2 * n), cfg.dt, cfg.model_params(), self.noise, cfg.seed)
        self.reach_margin = self._reach_margin()
        self.q = np.zeros(n)
        self.qdot = np.zeros(n)
        self._q_prev = np.zeros(n)
        self._rec = None  # the recording buffers of run(), else None (step() then keeps no history)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to t = 0, q = q₀, network state 0, noise re-seeded."""
        self.stepper.reset()
        self.q[:] = self.q0
        self._q_prev[:] = self.q0
        self.qdot[:] = 0.0
        self.k = 0
        self.residual = float("nan")
        self.sigma_min = float("nan")
        self.limit_violation = 0.0
        self.status = "running"
        self.message = ""
        self.kqp.update(self.q, self.stepper.y[: self.n], 0.0)
        self.sigma_min = self.kqp.sigma_min
        if self.reach_margin < 0:
            self.status = "unreachable"
            self.message = (f"the {self.config.path} path lies up to {-self.reach_margin:.3f} m beyond the "
                            f"arm's reach (from the shoulder); reduce its size (e.g. heart_scale)")

    @property
    def t(self) -> float:
        return self.k * self.config.dt

    @property
    def done(self) -> bool:
        """True once the run reached the duration T (successfully or with a ``limit`` violation)."""
        return self.k >= self.config.steps and self.status in ("done", "limit")

    @property
    def finished(self) -> bool:
        """True when step() will do nothing more (done or failed)."""
        return self.status != "running"

    @property
    def failed(self) -> bool:
        return self.status in FAILED

    @property
    def w(self) -> np.ndarray:
        return self.kqp.w

    @property
    def p(self) -> np.ndarray:
        return self.kqp.p

    @property
    def tracking_error(self) -> np.ndarray:
        return self.kqp.w - self.kqp.p

    def _reach_margin(self) -> float:
        """Arm reach (sum of joint-to-joint distances from joint 2 to the EE) − max path distance."""
        data = self.robot.model.createData()
        import pinocchio as pin

        pin.framesForwardKinematics(self.robot.model, data, self.q0)
        origins = [data.oMi[j].translation for j in range(2, self.robot.model.njoints)]
        origins.append(data.oMf[self.robot.ee_frame_id].translation)
        reach = sum(float(np.linalg.norm(b - a)) for a, b in zip(origins[:-1], origins[1:], strict=True))
        far = float(np.max(np.linalg.norm(self.path.points(400) - origins[0], axis=1)))
        return reach - far

    # ------------------------------------------------------------------ stepping
    def _fail(self, status: str, message: str) -> None:
        self.status, self.message = status, message

    def step(self) -> None:
        """One dt: snapshot from (q, x, t) → stepper.step → q += dt·x. Does nothing once finished."""
        if self.status != "running":
            return
        cfg = self.config
        n = self.n
        t = self.k * cfg.dt
        st = self.stepper
        snap = self.kqp.update(self.q, st.y[:n], t)
        self.sigma_min = sig = self.kqp.sigma_min
        if sig < cfg.singular_threshold:
            self._fail("singular", f"singular pose at t = {t:.4g} s: σ_min(J) = {sig:.3g} < singular_threshold "
                                   f"= {cfg.singular_threshold:g}; the path may be out of reach")
            return
        try:
            self.residual = st.step(snap, t)
        except solvers.SolverError as exc:
            if cfg.model == "qp":
                self._fail("infeasible", f"{exc}; the path needs more than the joint-velocity bounds allow "
                                         f"(too fast or out of reach)")
            elif isinstance(exc, solvers.SingularMatrixError):
                self._fail("singular", str(exc))
            else:
                self._fail("diverged", str(exc))
            return
        x = st.y_prev[:n]  # == st.applied[:n]
        ok, viol = _integrate(self.q, self._q_prev, x, cfg.dt, self.q_lower, self.q_upper)
        if not ok:
            self._fail("diverged", f"{cfg.model}: q̇ non-finite at t = {t:.4g} s")
            return
        self.qdot[:] = x
        if self._rec is not None:
            self._record(self.k, self._q_prev, x)
        self.k += 1
        if viol > self.limit_violation:
            self.limit_violation = viol
        err = self.kqp.w - self.kqp.p
        e = math.sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2])
        if not e <= cfg.abort_error:
            self._fail("diverged", f"tracking error {e:.3g} m > abort_error = {cfg.abort_error:g} m at t = "
                                   f"{t:.4g} s: the path is too fast for the joint-velocity bounds or out of reach")
            return
        if viol > cfg.limit_tolerance and cfg.stop_on_limit:
            self._fail("limit", self._limit_message())
            return
        if self.k >= cfg.steps:
            self._finish()

    def _limit_message(self) -> str:
        return (f"a joint left its limits (joint_limits={self.config.joint_limits!r}) by up to "
                f"{self.limit_violation:.3g} rad")

    def _finish(self) -> None:
        # final readout at t = T for q_K (no step)
        snap = self.kqp.update(self.q, self.stepper.y[: self.n], self.t)
        self.residual = self.stepper.residual(snap)
        self.sigma_min = self.kqp.sigma_min
        if self._rec is not None:
            self._record(self.k, self.q, self.stepper.y[: self.n])
        if self.limit_violation > self.config.limit_tolerance:
            self._fail("limit", self._limit_message())
        else:
            self.status = "done"
            self.message = f"reached T = {self.config.duration:g} s"

    def _record(self, k: int, q: np.ndarray, x: np.ndarray) -> None:
        t, qs, qd, w, p, res, sig = self._rec
        t[k] = k * self.config.dt
        qs[k] = q
        qd[k] = x
        w[k] = self.kqp.w
        p[k] = self.kqp.p
        res[k] = self.residual
        sig[k] = self.sigma_min

    def step_many(self, n: int) -> int:
        """Up to n steps; stops when finished. Returns the number of steps taken."""
        k0 = self.k
        for _ in range(int(n)):
            if self.status != "running":
                break
            self.step()
        return self.k - k0

    def run(self, progress: bool = False) -> ExperimentResult:
        """Reset and run to T (or failure), recording every sample."""
        self.reset()
        K = self.config.steps
        n = self.n
        t = np.full(K + 1, np.nan)
        q = np.full((K + 1, n), np.nan)
        qd = np.full((K + 1, n), np.nan)
        w = np.full((K + 1, 3), np.nan)
        p = np.full((K + 1, 3), np.nan)
        res = np.full(K + 1, np.nan)
        sig = np.full(K + 1, np.nan)
        self._rec = (t, q, qd, w, p, res, sig)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=K, desc=f"{self.config.robot}/{self.config.path}/{self.config.model}",
                       unit="step", leave=False)
        tic = time.perf_counter()
        try:
            while self.status == "running":
                taken = self.step_many(500)
                if bar is not None:
                    bar.update(taken)
        finally:
            self._rec = None
        wall = time.perf_counter() - tic
        if bar is not None:
            bar.close()
        return ExperimentResult.from_arrays(self, t, q, qd, w, p, res, sig, wall)


@dataclass
class ExperimentResult:
    """Recorded samples k = 0..K of a run (NaN after a failure) and its outcome."""

    config: ExperimentConfig
    robot_source: str
    status: str
    message: str
    t: np.ndarray  # (K+1,)
    q: np.ndarray  # (K+1, n) joint angles q_k
    qdot: np.ndarray  # (K+1, n) applied joint velocities x_k
    w: np.ndarray  # (K+1, 3) target w(t_k)
    p: np.ndarray  # (K+1, 3) end-effector position f(q_k)
    residual: np.ndarray  # (K+1,) ‖ε(y_k, t_k)‖
    sigma_min: np.ndarray  # (K+1,) σ_min(J(q_k))
    q0: np.ndarray
    q_lower: np.ndarray
    q_upper: np.ndarray
    steps: int  # Euler steps taken
    wall_time: float  # [s]

    @classmethod
    def from_arrays(cls, ex: Experiment, t, q, qd, w, p, res, sig, wall) -> ExperimentResult:
        return cls(ex.config, ex.robot.source, ex.status, ex.message, t, q, qd, w, p, res, sig, ex.q0.copy(),
                   ex.q_lower.copy(), ex.q_upper.copy(), ex.k, wall)

    @property
    def valid(self) -> np.ndarray:
        """Mask of the samples that were recorded."""
        return np.isfinite(self.t) & np.all(np.isfinite(self.p), axis=1)

    @property
    def tracking_error(self) -> np.ndarray:
        """(K+1, 3) w − p per axis."""
        return self.w - self.p

    def summary(self) -> dict:
        v = self.valid
        err = np.linalg.norm(self.tracking_error[v], axis=1) if v.any() else np.array([np.nan])
        qv = self.q[v] if v.any() else self.q0[None, :]
        viol = float(np.max(np.maximum(qv - self.q_upper, self.q_lower - qv).max(axis=1).clip(min=0.0)))
        cfg = self.config
        after = v & (self.t >= cfg.t_c) & np.isfinite(self.residual)
        reached = self.status in ("done", "limit")
        last = int(np.nonzero(v)[0][-1]) if v.any() else 0

        def fl(x):
            x = float(x)
            return x if math.isfinite(x) else None

        return {
            "robot": cfg.robot, "path": cfg.path, "model": cfg.model,
            "status": self.status, "message": self.message,
            "diverged": self.status in ("diverged", "singular", "infeasible"),
            "reached_end": reached,
            "max_tracking_error_m": fl(err.max()),
            "rms_tracking_error_m": fl(np.sqrt(np.mean(err ** 2))),
            "final_tracking_error_m": fl(err[-1]) if reached else None,
            "max_abs_tracking_error_per_axis_m": [fl(x) for x in np.abs(self.tracking_error[v]).max(axis=0)]
            if v.any() else None,
            "median_residual_after_tc": fl(np.median(self.residual[after])) if after.any() else None,
            "final_residual": fl(self.residual[last]) if v.any() else None,
            "max_joint_limit_violation_rad": viol,
            "return_to_start_error_rad": fl(np.linalg.norm(self.q[last] - self.q0)) if reached else None,
            "max_abs_qdot_rad_s": fl(np.abs(self.qdot[v]).max()) if v.any() else None,
            "min_sigma_min_J": fl(np.nanmin(self.sigma_min)) if np.isfinite(self.sigma_min).any() else None,
            "steps": self.steps,
            "simulated_time_s": self.steps * cfg.dt,
            "wall_time_s": self.wall_time,
            "steps_per_second": self.steps / self.wall_time if self.wall_time > 0 else None,
            "robot_source": self.robot_source,
            "config": cfg.to_dict(),
        }
