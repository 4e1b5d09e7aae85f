"""The lab's session: the runs, applying settings, pacing to real time, lock-step, single step, reset, rates.

It imports no viser, so it runs (and is tested) without a browser, a server or a thread; the clock
is injectable (``clock``, seconds, monotonic), and so is the robot loader.

* Settings: ``source()`` returns the (ExperimentConfig, models) the controls describe. GUI
  callbacks only call :meth:`mark_dirty` (or :meth:`post` a command); the loop thread calls
  :meth:`advance`, which applies a change once the controls have been still for ``debounce`` s, so
  slider spam collapses into one restart. A bad setting (ValueError from ExperimentConfig or
  Experiment) keeps the previous run and sets ``warning``. Anything else is a bug: logged with its
  traceback, the previous run kept.
* Robots load in a background thread (``background_load``); the lock is never held across a load,
  so the loop and the callbacks go on, and the new settings apply once the robot is there.
* Pacing (choice): simulated seconds per wall second = ``speed``; the steps owed carry over from
  frame to frame (no drift), the solver gets at most ``step_budget`` of each 1/frame_hz frame, and a
  machine that cannot keep up shows a real-time factor < 1 (the debt is capped at 0.1 s).
* Lock-step: every active run takes the same steps, so all share one simulated time.
* Threads (choice): one thread calls :meth:`advance` (and so changes the runs); others only read
  them (a push) or queue commands. By default it is the caller's thread (the lab's loop, or a test with a fake clock)
  calls :meth:`advance` once per frame; ``app.lab.worker.Worker`` moves that to a thread of its own
  (``app.lab.worker``: every ``period`` s, pacing as above) whose runs step in a child process
  (``app.lab.remote``: the solver gets a core and a GIL of its own; the session's Experiments
  mirror the child's state after every chunk of steps), so the push thread only pushes. The lock
  guards the runs, the history and the counters; it is not held while the runs step, only around
  what a push reads as a whole (swapping runs, a history row).
* Compiling (a first start): before the child builds runs of models it has not run yet, the session
  has it warm them (``RemoteStepper.warm``, outside the lock: the page goes on), the chosen models
  first; while numba compiles, :meth:`on_compile` keeps ``compiling`` (the status line's text) up
  to date, and the log ``app.lab.startup`` says so on stderr, as it says when the runs first advance.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable

from robots.control import Experiment, ExperimentConfig
from robots.loading import load_robot

from .errors import ErrorLog
from .history import History
from .netparams import live_vector
from .netupload import SessionUploads
from .robot_loads import RobotLoads
from .runs import Run, consistency_warnings, stability_notes
from .stepping import EARLY_STEPS, SAMPLES_PER_SECOND, SPEEDS, Stepping, startup_log

Source = Callable[[], tuple[ExperimentConfig, list[str]]]
STEPPER_GROWTH_LIMIT = 64_000_000  # [B] see Session.stepper_growth_limit
__all__ = ["EARLY_STEPS", "SAMPLES_PER_SECOND", "SPEEDS", "Session", "Source", "compile_status", "startup_log"]


def compile_status(done: int, total: int, label: str, first_start: bool = True) -> str:
    """The status line while numba compiles: model ``done + 1`` of ``total`` (label: what compiles)."""
    when = "first start only" if first_start else "first use only"
    count = f": {min(done + 1, total)} of {total}" if total else ""
    return f"⏳ compiling the solver kernels, {when}{count}" + (f" ({label})" if label else "") + "…"


def model_config(cfg: ExperimentConfig, model: str, args: dict[str, tuple]) -> ExperimentConfig:
    """The config of ``model``'s run: ``cfg.for_model(model)`` with the model's own parameters from
    the lab (``args``, app.lab.netparams) when it has any."""
    c = cfg.for_model(model)
    return dataclasses.replace(c, model_args=args[model]) if model in args and model != cfg.model else c


class Session(RobotLoads, Stepping, SessionUploads):
    """The runs of the lab and their pacing (see the module docstring; robot loads in
    ``app.lab.robot_loads``, stepping and pacing in ``app.lab.stepping``)."""

    def __init__(self, source: Source, *, clock: Callable[[], float] = time.monotonic,
                 loader: Callable[[str], object] | None = None, offline: bool | None = True,
                 speed: str = "1×", loop: bool = True, playing: bool = True, debounce: float = 0.25,
                 frame_hz: float = 30.0, step_budget: float = 0.7, history_capacity: int = 20000,
                 background_load: bool = True, log: ErrorLog | None = None):
        if speed not in SPEEDS:
            raise ValueError(f"speed must be one of {', '.join(SPEEDS)}; got {speed!r}")
        self.source = source
        self.clock = clock
        self.loader = loader or (lambda name: load_robot(name, offline=offline))
        self.offline = offline  # how a stepping process loads its robots (app.lab.remote)
        self.speed, self.loop, self.playing = speed, loop, playing
        self.debounce, self.frame_hz, self.step_budget = float(debounce), float(frame_hz), float(step_budget)
        self.history_capacity = int(history_capacity)
        self.background_load = background_load
        self.log = log or ErrorLog()
        self.lock = threading.RLock()  # held while stepping or swapping runs, never across a load
        self.loop_hold = 2.0  # [s] of wall time the final state stays on screen before looping
        self.runs: list[Run] = []
        self.config: ExperimentConfig | None = None
        self.robot = None
        self.history = History([], capacity=2)
        self.run_id = 0  # +1 at every (re)start, reset or loop
        self.settings_id = 0  # +1 whenever new settings were applied
        self.version = 0  # +1 at every change worth showing
        self.frames = 0
        self.total_steps = 0  # solver steps, summed over the runs
        self.steps_rate = 0.0  # smoothed solver steps per wall second (all runs)
        self.rtf = 0.0  # smoothed real-time factor
        self.warning = ""  # why the last settings were not applied, or what looks suspicious
        self.obstacle_note = ""  # why the runs did not take a dragged obstacle (app.lab.obstacles)
        self.compiling = ""  # while numba compiles for the runs: what and how far (compile_status)
        self.started_at = clock()
        self.first_step_at: float | None = None  # clock() when the runs first advanced
        self.last_change: dict = {}
        self._init_pacing()
        self._sample_every = 1
        self._robots: dict[str | tuple, object] = {}
        self._loading: dict[str | tuple, threading.Thread] = {}
        self._load_failed: dict[str | tuple, str] = {}
        # the networks' own parameters set in the lab ({model: model_args}; app.lab.netparams): a
        # callable the lab sets (None: only config.model_args, for the first model, as before)
        self.args_source: Callable[[], dict[str, tuple]] | None = None
        self._args: dict[str, tuple] = {}  # the args the runs were built with (or set live since)
        self.live_changes: dict[str, str] = {}  # model → "beta=2 set live at t = 3.200 s" (the header)
        self._init_uploads()
        # [B] a stepping process that grew more than this is replaced at the next restart of the runs
        # (choice: 64 MB, a few dozen networks' kernels; 0: never; _recycle_remote)
        self.stepper_growth_limit = STEPPER_GROWTH_LIMIT
        self.recycled = 0  # stepping processes replaced so far
        self.worker = None  # app.lab.worker.Worker while the stepping thread runs
        self.remote = None  # app.lab.remote.RemoteStepper while the runs step in a child process

    # ------------------------------------------------------------ called from any thread
    def mark_dirty(self) -> None:
        """A control changed: apply the settings once the controls have been still for `debounce` s."""
        self._dirty_at = self.clock()

    def post(self, command: str, *args) -> None:
        """Queue a command (toggle_play, play, pause, reset, single_step, set_speed, set_loop)."""
        if command not in ("toggle_play", "play", "pause", "reset", "single_step", "set_speed", "set_loop",
                           "set_model_args", "set_obstacles"):
            raise ValueError(f"unknown lab command {command!r}")
        self._commands.append((command, args))

    @property
    def pending(self) -> bool:
        return self._dirty_at is not None

    # ------------------------------------------------------------ the stepping thread / process
    @property
    def worker_running(self) -> bool:
        """True while app.lab.worker.Worker steps this session in a thread of its own."""
        return self.worker is not None and self.worker.is_alive()

    def use_remote(self, remote) -> None:
        """Step the runs in ``remote`` (an app.lab.remote.RemoteStepper) from now on (None: here).

        Its copies are built from the current runs' configs, so the runs restart at t = 0. Their
        models are warmed first (compiled if need be), outside the lock.
        """
        if remote is not None:
            wanted = (self.config, self.models) if self.runs else self._wanted()
            if wanted is not None:
                remote.warm(*wanted)
        with self.lock:
            self.remote = remote
            if remote is not None and self.runs:
                remote.setup([r.exp for r in self.runs])
                self.reset()

    def _wanted(self) -> tuple[ExperimentConfig, list[str]] | None:
        """The settings the controls describe (None if they are bad: applying them will say why)."""
        try:
            cfg, models = self.source()
            return cfg.validate(), list(dict.fromkeys(models))
        except ValueError:
            return None

    def on_compile(self, done: int, total: int, label: str, compiling: bool) -> None:
        """The stepping process's compile progress (app.lab.remote): the status line's text."""
        text = compile_status(done, total, label, self.first_step_at is None) if compiling else ""
        if text != self.compiling:
            if text:
                startup_log.info(text.removeprefix("⏳ "))
            elif self.compiling:
                startup_log.info("compiled the solver kernels (numba caches them for the next start)")
            self.compiling = text
            self.version += 1

    def _recycle_remote(self) -> None:
        """Before the runs restart: a stepping process that grew more than ``stepper_growth_limit``
        since its first set-up (the kernels of networks it ran before; numba never unloads them) is
        replaced by a fresh one, which loads only the kernels of the new runs from numba's cache.
        Not while an upload is being checked there (one only queued is checked in the new process)."""
        limit = self.stepper_growth_limit
        if not limit or self._upload_running is not None or getattr(self.remote, "growth", 0) <= limit:
            return
        grown = self.remote.growth
        try:
            self.remote = self.remote.fresh()
        except OSError as exc:  # no new process: keep the one we have
            self.log.error("step", exc)
            return
        self.recycled += 1
        startup_log.info("replaced the stepping process (it had grown %.0f MB since its first runs)", grown / 1e6)

    def _remote_failed(self, exc: Exception) -> None:
        self.log.error("step", exc)
        self.remote = None  # step in process from now on

    # ------------------------------------------------------------ commands (loop thread)
    # (toggle_play, play, pause, set_speed, set_loop: stepping.PlayCommands, shared with Eq25Session)
    def set_obstacles(self, obstacles) -> None:
        """The running experiments take the spheres of ``obstacles`` (an app.lab.obstacles.ObstacleSet, ours)."""
        from .obstacles import apply_to_runs

        self.obstacle_note = apply_to_runs(self, obstacles)

    def reset(self) -> None:
        """Every run back to t = 0 (same settings)."""
        with self.lock:
            self._reset_runs()
            self._restarted()

    def _reset_runs(self) -> None:
        for r in self.runs:
            r.reset()
        if self.remote is not None:
            try:
                self.remote.reset([r.exp for r in self.runs], list(range(len(self.runs))))
            except RuntimeError as exc:
                self._remote_failed(exc)

    def single_step(self, n: int = 1) -> None:
        """Pause and take n Euler steps (of every run) at the next frame."""
        self.playing = False
        self._single += int(n)

    # ------------------------------------------------------------ settings
    def apply_settings(self, force: bool = False) -> bool:
        """(Re)start the runs from ``source()``. A bad setting warns and keeps the previous runs."""
        self._dirty_at = None
        force, self._force_next = force or self._force_next, False
        try:
            cfg, models = self.source()
            models = list(dict.fromkeys(models))
            args = self.args_source() if self.args_source is not None else {}
            if cfg.model in args:
                cfg = dataclasses.replace(cfg, model_args=args[cfg.model])
            cfg = cfg.validate()
            if not models:
                raise ValueError("select at least one model")
            if (self.runs and not force and cfg == self.config and models == self.models
                    and args == self._args):
                return True  # an echo of a programmatic control update: nothing changed
            robot = self._get_robot(cfg)
            if robot is None:
                self.warning = f"⏳ loading robot {cfg.robot}… (the previous run goes on)"
                self.version += 1
                return False
            exps = [Experiment(model_config(cfg, m, args), robot=robot) for m in models]
            if self.remote is not None:  # a new model's kernels: compiled in the child (not under the lock), once
                # the new runs are built (a refused setting then leaves the child and its runs as they were)
                try:
                    self._recycle_remote()
                    self.remote.warm(cfg, models)
                except RuntimeError as exc:  # (RemoteError) the child failed: step here from now on
                    self._remote_failed(exc)
        except (ValueError, RuntimeError) as exc:  # a bad setting, or a robot that cannot be loaded
            self.warning = (f"⚠️ **Not applied** — {exc}. "
                            + ("Keeping the previous run." if self.runs else "Paused."))
            if not self.runs:
                self.playing = False
            self.version += 1
            return False
        with self.lock:
            if self.config is not None:
                self.last_change = {k: v for k, v in dataclasses.asdict(cfg).items()
                                    if v != getattr(self.config, k)}
                if models != self.models:
                    self.last_change["models"] = models
            self.warning = "  \n".join([f"⚠️ {n}" for n in consistency_warnings(cfg)]
                                        + stability_notes(cfg, models))
            self.runs = [Run(e) for e in exps]
            self._args, self.live_changes = dict(args), {}
            self.robot, self.config = robot, cfg
            if self.remote is not None:
                try:
                    self.remote.setup(exps)
                except RuntimeError as exc:
                    self._remote_failed(exc)
            self.history = History(models, nq=len(robot.q_home), capacity=self.history_capacity)
            self._sample_every = max(1, int(round(1.0 / (SAMPLES_PER_SECOND * cfg.dt))))
            self.settings_id += 1
            self._restarted()
        return True

    def set_model_args(self, model: str, args: tuple) -> None:
        """A network's own parameters changed live (app.lab.netparams): written into the parameter
        vector ``prm`` of its runs, here and in the stepping process; the runs go on (no recompile).
        A value the network refuses warns and changes nothing; a vector of another size starts a new run."""
        args = tuple(sorted(args))
        with self.lock:
            todo = []
            for i, run in enumerate(self.runs):
                if run.model != model:
                    continue
                got = live_vector(self, run.exp.config, run.exp.stepper, args)
                if got is None:
                    return
                todo.append((i, run, *got))
            if not todo:
                return
            for i, run, c, vec in todo:
                run.exp.stepper.prm[:] = vec
                run.exp.stepper.params = c.model_params()
                run.exp.config = c
                if self.remote is not None:
                    try:
                        self.remote.set_params(i, vec, c)
                    except RuntimeError as exc:
                        self._remote_failed(exc)
            if self.config is not None and self.config.model == model:
                self.config = dataclasses.replace(self.config, model_args=args)
            self._args[model] = args
            self.live_changes[model] = (", ".join(f"{k}={v:.6g}" for k, v in args)
                                        + f" set live at t = {self.sim_time:.3f} s")
            self.version += 1

    @property
    def models(self) -> list[str]:
        return [r.model for r in self.runs]

    def _restarted(self) -> None:
        self.run_id += 1
        self.version += 1
        self._stopped_at = None
        self._owed = 0.0
        self._last = None
        self.history.clear()
        self._record()
