"""The kinematic control loop of paper §5: a solvers.Stepper drives q̇, q integrates by forward Euler.

At every step k (t_k = k·dt):

    snapshot  = eq. (26)–(27) at (q_k, x_k, t_k)          (robots.kinematic_qp; x_k = the network's q̇)
    y_{k+1}   = Stepper.step(snapshot, t_k)              (any model of solvers.MODELS, incl. ``qp``)
    u_k       = x_k  (the paper), or guarded (ours)       (robots.guard; x_k = stepper.applied[:n])
    q_{k+1}   = q_k + dt · u_k                           (forward Euler)

An arm with continuous joints (nq ≠ nv, robots.arms): q above is the nv joint coordinates, and
Pinocchio's configuration ``q_config`` (nq) advances by ``pin.integrate(model, q_config, dt · u_k)``,
or its compiled copy on the fused path (robots.joint_config), bit for bit.

:class:`ExperimentConfig` (``robots.config``) is the ONE home of every experiment parameter, and
:class:`ExperimentResult` (``robots.results``) the recorded run and its summary; both are
re-exported here. The soft task (``task="soft"``) is the same loop on a larger TVQP
(x = [q̇; s]); only x's first n entries drive the arm.

Failure statuses (``Experiment.status``; the run stops, q stays finite):
  ``diverged``    the network's state blew up (solvers.DivergenceError), or the tracking error
                  exceeded ``abort_error`` (the path is too fast or out of reach)
  ``singular``    hard task: σ_min(J) < ``singular_threshold`` (the arm reached a singular pose);
                  or M(t) singular. The soft task's KKT matrix keeps full rank at any pose (its
                  A = [J, −I]), so it is not stopped at a singular pose.
  ``infeasible``  model ``qp`` only: the per-step QP had no solution (J q̇ = ẇ unreachable within the bounds)
  ``unreachable`` before the start (``check_reach``): part of the path lies farther from the shoulder
                  than the arm reaches
  ``limit``       a joint left [q⁻, q⁺] by more than ``limit_tolerance`` (with ``stop_on_limit``: at
                  once; otherwise the run continues and ``limit`` is the final status)
A velocity beyond q̇_max is flagged in the summary (``qdot_bound_exceeded``), not a status.
"""

from __future__ import annotations

import logging
import time

import numpy as np
import pinocchio as pin

import solvers
from solvers import Stepper, make_noise
from solvers.exact import daqp_error

from . import fused as F
from .config import JOINT_LIMIT_PRESETS, PAPER_Q_LOWER_DEG, PAPER_Q_UPPER_DEG, ExperimentConfig
from .fused_loop import SELF_CHECK_TOL, STOP_PLANT, FusedLoop, self_check, supported
from .joint_config import config_map
from .loading import arm_key, load_arm
from .paths import Path
from .plant import make_plant
from .pose import joint_limits, reach_margin, start_pose, velocity_bounds
from .reference import reference_step
from .results import ExperimentResult
from .tasks.scene import make_kqp, scene_obstacles
from .waypoints import experiment_path

__all__ = ["Experiment", "ExperimentConfig", "ExperimentResult", "FAILED", "JOINT_LIMIT_PRESETS",
           "PAPER_Q_LOWER_DEG", "PAPER_Q_UPPER_DEG"]

log = logging.getLogger(__name__)

FAILED = ("diverged", "singular", "infeasible", "unreachable", "limit")
# a hard-task start pose with σ_min(J(q₀)) below this [m/rad] is refused (ValueError); the default
# singular_threshold, which stops a run that reaches such a pose (a larger one stops it at once)
SINGULAR_START = 1e-3


def _slot(i: int, kind: type = float, doc: str = "") -> property:
    """An Experiment attribute stored in slot i of its loop state (robots.fused)."""
    return property(lambda self: kind(self._ls[i]), lambda self, v: self._ls.__setitem__(i, v), doc=doc)


class Experiment:
    """One §5 experiment, stepped one dt at a time (the browser lab) or run to the end (CLI, study).

    Readouts after each step (they describe the instant t_k of the step just taken, i.e. q before
    the Euler update): ``w`` target (3,), ``p`` = f(q_k) (3,), ``tracking_error`` = w − p (3,),
    ``residual`` ‖ε(y_k, t_k)‖, ``sigma_min`` σ_min(J(q_k)), ``d_lower`` / ``d_upper`` eq. (27)'s
    bounds d⁻(q_k), d⁺(q_k) (n,), ``command`` the controller's q̇ x_k (n,), ``guard_active`` (the
    guard changed it), ``limit_violation`` (max so far). ``t``, ``k``, ``q``, ``qdot`` are the
    current state: t = k·dt, q = q_k, qdot = the last applied q̇ u_{k−1}; ``in_band`` (n,) bool and
    ``limit_margin`` (n,) describe the current q.

    One pinocchio ``Data`` per experiment (``self.data``), shared with its KinematicQP; the Robot
    (possibly shared by several experiments) holds none.

    ``fused=True`` (default): each step is one Pinocchio call and one compiled call
    (``robots.fused``); ``fused=False``: the reference path, the same step in Python around
    ``KinematicQP.update`` and ``Stepper.step`` (tests check both give the same trajectory).
    """

    def __init__(self, config: ExperimentConfig | None = None, robot=None, *, fused: bool = True, tasks=()):
        self.config = cfg = (config if config is not None else ExperimentConfig()).validate()
        if robot is None:
            robot = load_arm(cfg)
        elif robot.key and robot.key != arm_key(cfg):
            if len(robot.key) == len(arm_key(cfg)) == 1:
                raise ValueError(f"preloaded robot is {robot.name!r} but config.robot is {cfg.robot!r}")
            raise ValueError(f"preloaded robot is {robot.key} but the config's arm (config.robot, urdf, "
                             f"ee_frame, arm_joints, locked) is {arm_key(cfg)}")
        self.robot = robot
        n = robot.model.nv
        self.n = n
        self.q_lower, self.q_upper = joint_limits(cfg, robot, n)
        self.q0 = start_pose(cfg, robot, self.q_lower, self.q_upper)
        self.q0_config = robot.configuration(self.q0).copy()  # Pinocchio's configuration (nq) of q0
        self.data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, self.data, self.q0_config)
        self.p0 = self.data.oMf[robot.ee_frame_id].translation.copy()
        self.period = cfg.period
        self.warnings: list[str] = []  # said before the run (the headless CLI prints them)
        self.path: Path = experiment_path(cfg, self.p0, self.data.oMf[robot.ee_frame_id].rotation.copy(),
                                          self.warnings)
        qdot_max = velocity_bounds(cfg, robot)
        self.spheres, self.capsules = scene_obstacles(cfg, robot, self.path, self.warnings)
        self.kqp = make_kqp(cfg, robot, self.path, self.q0, self.q0_config, (self.q_lower, self.q_upper), qdot_max,
                            self.data, F.loop_size(n), self.capsules, self.spheres, tasks)
        sig0 = float(np.linalg.svd(self.kqp.jacobian(self.q0_config), compute_uv=False)[-1])
        if cfg.task == "hard" and sig0 < SINGULAR_START:
            raise ValueError(f"q0: the start pose is singular: σ_min(J(q0)) = {sig0:.3g} m/rad < "
                             f"{SINGULAR_START:g} m/rad ({robot.name}, q0 = "
                             f"{np.array2string(self.q0, precision=3)}); choose another --q0")
        self.noise = make_noise(cfg.noise, cfg.noise_amplitude)
        self.stepper = Stepper(cfg.solver_model, self.kqp.dims, cfg.dt, cfg.model_params(), self.noise, cfg.seed,
                               integrator=cfg.integrator)
        self.reach_margin = reach_margin(robot.model, self.data, robot.ee_frame_id, self.q0_config, self.path)
        if self.reach_margin < 0 and not cfg.check_reach:
            self.warnings.append(f"the path lies up to {-self.reach_margin:.3f} m beyond the arm's reach "
                                 f"(reach margin {self.reach_margin:.3f} m)")
        # the loop state (robots.fused, in the KinematicQP workspace): q, q_prev, the applied q̇, the
        # limits, the readouts
        ls = self._ls = self.kqp.extra
        blk = {name: ls[o:o + length] for name, (o, length) in F.loop_blocks(n).items()}
        self.q, self._q_prev, self.qdot = blk["q"], blk["q_prev"], blk["u"]
        # Pinocchio's configuration: q (nq = nv), else qc (nq; pin.integrate or robots.joint_config)
        split = robot.nq != n
        self.q_config = blk["qc"][:robot.nq] if split else self.q
        blk["qc"][:robot.nq], blk["qmap"][:], ls[F.L_SPLIT] = self.q0_config, config_map(robot.joints), split
        blk["lo"][:], blk["hi"][:] = self.q_lower, self.q_upper
        self.q_lower, self.q_upper = blk["lo"], blk["hi"]  # views: one copy
        self._loop_blocks = blk
        integ = self.stepper.integrator
        ls[F.L_TAB:F.L_TAB + integ.packed().size] = integ.packed()
        for slot, value in ((F.L_DT, cfg.dt), (F.L_GUARD, cfg.guard), (F.L_ABORT, cfg.abort_error),
                            (F.L_LIMIT_TOL, cfg.limit_tolerance), (F.L_STOP_ON_LIMIT, cfg.stop_on_limit),
                            (F.L_SINGULAR, cfg.singular_threshold), (F.L_HARD, cfg.task == "hard"),
                            (F.L_STAGES, integ.stages), (F.L_NHIST, len(integ.beta)), (F.L_STEPS, cfg.steps)):
            ls[slot] = float(value)
        # the recording of run(): rows (t, q, u, w, p, ‖ε‖, σ_min), else None (no history kept)
        self._rec: np.ndarray | None = None
        fusable = fused and supported(self.stepper) and not tasks  # user tasks: Python rows
        self._fused = FusedLoop(self.kqp, self.stepper) if fusable else None
        self.fused_check: float | None = None  # the fused snapshot vs Pinocchio's API at the start
        if self._fused is not None:
            self._check_fused()
        self.plant = make_plant(self)  # robots.plant: None = kinematic (the paper); else a simulated arm
        self.reset()

    def _check_fused(self) -> None:
        """One fused snapshot against Pinocchio's own API at (q₀, a non-zero q̇); if they differ by more
        than 1e-12 (relative), fall back to the reference path with a logged warning (issue 16)."""
        assert self._fused is not None
        x = np.linspace(0.1, 0.3, self.n)
        qc = None if self.q_config is self.q else self.q0_config.copy()
        self.fused_check = err = self_check(self.kqp, self._fused._views, self.q0.copy(), x, qc)
        if not err <= SELF_CHECK_TOL:
            log.warning("the fused robot step disagrees with Pinocchio %s by %.3g (relative) at the start pose: "
                        "running the reference path instead (slower); please report this Pinocchio version",
                        pin.__version__, err)
            self._fused = None

    # the readouts live in the loop state (shared with the compiled step)
    k = _slot(F.L_K, int, "steps taken")
    residual = _slot(F.L_RESIDUAL, doc="‖ε(y_k, t_k)‖ of the last step")
    sigma_min = _slot(F.L_SIGMA, doc="σ_min(J(q_k)) of the last snapshot")
    limit_violation = _slot(F.L_VIOLATION, doc="max joint-limit violation so far [rad]")
    guard_active = _slot(F.L_ACTIVE, bool, "the guard changed the last command")
    guard_steps = _slot(F.L_GUARD_STEPS, int, "steps in which the guard changed the command")
    max_unguarded_qdot = _slot(F.L_XMAX, doc="max |x| of the controller's own command so far")

    # ------------------------------------------------------------------ state
    def set_obstacles(self, spheres) -> None:
        """The run's obstacles ← ``spheres`` (Sphere objects or rows [c₀, r, v]; as many as the run has), read
        from the next step on (the lab's dragged spheres). ValueError naming ``obstacles`` (KinematicQP)."""
        self.kqp.set_obstacles(spheres)
        self.spheres = tuple(spheres)

    def reset(self) -> None:
        """Back to t = 0, q = q₀, network state 0, noise re-seeded."""
        self.stepper.reset()
        self.q[:] = self.q0
        self._q_prev[:] = self.q0
        if self.q_config is not self.q:
            self.q_config[:] = self.q0_config
        self.qdot[:] = 0.0
        self._loop_blocks["hq"][:] = 0.0  # the multistep integrator's history of Δq
        self.k = 0
        self.residual = float("nan")
        self.sigma_min = float("nan")
        self.limit_violation = 0.0
        self.guard_active = False
        self.guard_steps = 0
        self.max_unguarded_qdot = 0.0
        self.status = "running"
        self.message = ""
        if self.plant is not None:
            self.plant.reset(self.q0)
        self.kqp.update(self.q_config, self.stepper.y[: self.n], 0.0, self.q)
        self.sigma_min = self.kqp.sigma_min
        if self.config.check_reach and self.reach_margin < 0:
            self.status = "unreachable"
            self.message = (f"the {self.config.path} path lies up to {-self.reach_margin:.3f} m beyond the "
                            f"arm's reach (from the shoulder); reduce its size (e.g. heart_scale, "
                            f"path_scale) or run into it with --no-check-reach")

    t = property(lambda self: self.k * self.config.dt, doc="t_k = k·dt [s]")

    @property
    def done(self) -> bool:
        """True once the run reached the duration T (successfully or with a ``limit`` violation)."""
        return self.k >= self.config.steps and self.status in ("done", "limit")

    @property
    def finished(self) -> bool:
        """True when step() will do nothing more (done or failed)."""
        return self.status != "running"

    failed = property(lambda self: self.status in FAILED, doc="the run ended with a failure status")

    w = property(lambda self: self.kqp.w, doc="the target w(t_k) (3,)")
    p = property(lambda self: self.kqp.p, doc="the end effector f(q_k) (3,)")

    @property
    def tracking_error(self) -> np.ndarray:
        return self.kqp.w - self.kqp.p

    @property
    def d_lower(self) -> np.ndarray:
        """d⁻(q_k) of eq. (27), (n,): the last snapshot's lower velocity bounds."""
        return -self.kqp.snap.d[self.n:]

    @property
    def d_upper(self) -> np.ndarray:
        """d⁺(q_k) of eq. (27), (n,)."""
        return self.kqp.snap.d[: self.n].copy()

    @property
    def command(self) -> np.ndarray:
        """The controller's own q̇ x_k of the last step (before the guard), (n,)."""
        return self.stepper.applied[: self.n].copy()

    @property
    def in_band(self) -> np.ndarray:
        """(n,) bool: joint i is inside its eq. (27) smoothing band now (q < ξ₁ or q > ξ₂)."""
        return self.kqp.in_band(self.q)

    @property
    def limit_margin(self) -> np.ndarray:
        """(n,) min(q − q⁻, q⁺ − q) now [rad] (negative: beyond a limit)."""
        return np.minimum(self.q - self.q_lower, self.q_upper - self.q)

    # ------------------------------------------------------------------ stepping
    def _fail(self, status: str, message: str) -> None:
        self.status, self.message = status, message

    def step(self) -> None:
        """One dt: snapshot from (q, x, t) → stepper.step → q += dt·u. Does nothing once finished."""
        if self._fused is not None:
            self.step_many(1)
        else:
            reference_step(self)

    def _model_failed(self, exc: solvers.SolverError) -> None:
        """The status of a failed model step (the stepper raised ``exc``)."""
        if self.config.model == "qp":
            self._fail("infeasible", f"{exc}; the path needs more than the joint-velocity bounds allow "
                                     f"(too fast, out of reach, or blocked by an obstacle)")
        elif isinstance(exc, solvers.SingularMatrixError):
            self._fail("singular", str(exc))
        else:
            self._fail("diverged", str(exc))

    def _singular_pose(self, t: float, sig: float) -> None:
        self._fail("singular", f"singular pose at t = {t:.4g} s: σ_min(J) = {sig:.3g} < singular_threshold "
                               f"= {self.config.singular_threshold:g}; the path may be out of reach")

    def _lost_track(self, e: float, t: float) -> None:
        self._fail("diverged", f"tracking error {e:.3g} m > abort_error = {self.config.abort_error:g} m at t = "
                               f"{t:.4g} s: the path is too fast for the joint-velocity bounds or out of reach")

    def _limit_message(self) -> str:
        return (f"a joint left its limits (joint_limits={self.config.joint_limits!r}) by up to "
                f"{self.limit_violation:.3g} rad")

    def _finish(self) -> None:
        # final readout at t = T for q_K (no step, so no q̇ is applied at t_K: recorded as NaN)
        snap = self.kqp.update(self.q_config, self.stepper.y[: self.n], self.t, self.q)
        try:
            self.residual = self.stepper.residual(snap, self.t)
        except solvers.SolverError as exc:  # qp: the QP at t = T has no solution
            self._fail("infeasible", f"{exc} (final readout at t = T)")
            return
        self.sigma_min = self.kqp.sigma_min
        if self._rec is not None:
            self._record(self.k, self.q, None)
        if self.limit_violation > self.config.limit_tolerance:
            self._fail("limit", self._limit_message())
        else:
            self.status = "done"
            self.message = f"reached T = {self.config.duration:g} s"

    def _record(self, k: int, q: np.ndarray, u: np.ndarray | None) -> None:
        """Row k of the recording (the layout of robots.fused.record_columns)."""
        assert self._rec is not None
        n, row = self.n, self._rec[k]
        row[0] = k * self.config.dt
        row[1:1 + n] = q
        row[1 + n:1 + 2 * n] = np.nan if u is None else u
        row[1 + 2 * n:4 + 2 * n] = self.kqp.w
        row[4 + 2 * n:7 + 2 * n] = self.kqp.p
        row[7 + 2 * n], row[8 + 2 * n] = self.residual, self.sigma_min

    def step_many(self, n: int) -> int:
        """Up to n steps; stops when finished. Returns the number of steps taken."""
        k0 = self.k
        fl = self._fused
        if fl is None:
            for _ in range(int(n)):
                if self.status != "running":
                    break
                reference_step(self)
            return self.k - k0
        todo = int(n)
        while todo > 0 and self.status == "running":
            taken, code, model_steps = fl.run(todo) if self.plant is None else fl.run_plant(todo, self.plant)
            self.stepper.k += model_steps
            todo -= taken
            if code != F.GO:
                self._stopped(code)
        return self.k - k0

    def _stopped(self, code: int) -> None:
        """A fused step ended with ``code``: the status and message the reference path gives."""
        t, st = self.k * self.config.dt, self.stepper
        if code == F.STOP_SINGULAR_POSE:
            self._singular_pose(t, self.sigma_min)
        elif code == F.STOP_MODEL:
            status = int(self._ls[F.L_MODEL_STATUS])
            try:
                if st._qp is not None:  # daqp's exit flag (0: the snapshot did not fit)
                    raise st.qp_failure(daqp_error(status) if status else ValueError("mismatched shapes"), t)
                st._fail(status, t, self.kqp.snap)
            except solvers.SolverError as exc:
                self._model_failed(exc)
        elif code == F.STOP_NONFINITE_Q:
            self._fail("diverged", f"{self.config.model}: q̇ non-finite at t = {t:.4g} s")
        elif code == F.STOP_ABORT:
            self._lost_track(float(self._ls[F.L_ERROR]), t - self.config.dt)
        elif code == F.STOP_LIMIT:
            self._fail("limit", self._limit_message())
        elif code == F.STOP_END:
            self._finish()
        elif code == STOP_PLANT and self.plant is not None:
            self._fail("diverged", self.plant.message)

    def run(self, progress: bool = False) -> ExperimentResult:
        """Reset and run to T (or failure), recording every sample."""
        self.reset()
        K = self.config.steps
        n = self.n
        rec = self._rec = np.full((K + 1, F.record_columns(n)), np.nan)
        if self._fused is not None:
            self._fused.rec = rec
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
            if self._fused is not None:
                self._fused.rec = None
        wall = time.perf_counter() - tic
        if bar is not None:
            bar.close()
        cols = np.split(rec, np.cumsum((1, n, n, 3, 3, 1)), axis=1)
        t, q, qd, w, p, res, sig = (np.ascontiguousarray(c) for c in cols)
        return ExperimentResult.from_arrays(self, t[:, 0], q, qd, w, p, res[:, 0], sig[:, 0], wall)
