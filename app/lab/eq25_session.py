"""The eq. (25) page's session: settings, pacing to real time, commands (no viser; see app.lab.session).

The same contract as the robot's :class:`app.lab.session.Session`, for :class:`app.lab.eq25_runs.Eq25Runs`:
callbacks only :meth:`mark_dirty` or :meth:`post`; one thread calls :meth:`advance` (the stepping
thread ``app.lab.worker.Worker(process=False)``, or the page's loop), which applies a change once
the controls were still for ``debounce`` s (a bad setting warns and keeps the previous runs), runs
the queued commands and steps the runs paced to ``speed`` simulated seconds per wall second, with at
most ``step_budget`` of each frame (the steps owed carry over; the debt is capped at 0.1 s). The
§4 kernel is cheap, so the runs step in this process (no stepping child).
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable

from robots.control import ExperimentConfig

from .eq25_runs import Eq25Runs
from .errors import ErrorLog
from .netparams import live_vector
from .session import SPEEDS
from .stepping import PlayCommands

Source = Callable[[], tuple[ExperimentConfig, list[str]]]
COMMANDS = ("toggle_play", "play", "pause", "reset", "single_step", "set_speed", "set_loop", "set_model_args")


class Eq25Session(PlayCommands):
    """The runs of the eq. (25) page and their pacing (see the module docstring)."""

    def __init__(self, source: Source, *, clock: Callable[[], float] = time.monotonic, speed: str = "1×",
                 loop: bool = True, playing: bool = True, debounce: float = 0.25, frame_hz: float = 30.0,
                 step_budget: float = 0.7, history_capacity: int = 20000, log: ErrorLog | None = None):
        if speed not in SPEEDS:
            raise ValueError(f"speed must be one of {', '.join(SPEEDS)}; got {speed!r}")
        self.source, self.clock = source, clock
        self.speed, self.loop, self.playing = speed, loop, playing
        self.debounce, self.frame_hz, self.step_budget = float(debounce), float(frame_hz), float(step_budget)
        self.history_capacity = int(history_capacity)
        self.log = log or ErrorLog()
        self.lock = threading.RLock()  # held while stepping or swapping the runs (a push reads under it)
        self.loop_hold = 2.0  # [s] the final state stays on screen before looping
        self.runs: Eq25Runs | None = None
        self.config: ExperimentConfig | None = None
        self.run_id = self.settings_id = self.version = self.frames = 0
        self.total_steps, self.steps_rate, self.rtf = 0, 0.0, 0.0
        self.warning = ""
        self.compiling = ""  # while the first step loads the kernels (the status line's text)
        self.last_change: dict = {}
        self.args_source: Callable[[], dict[str, tuple]] | None = None  # the networks' own parameters (netparams)
        self.live_changes: dict[str, str] = {}  # model → "beta=2 set live at t = 3.2 s" (the header)
        self._args: dict[str, tuple] = {}
        self.offline = True  # (Worker's interface; nothing is loaded)
        self.worker = None  # app.lab.worker.Worker while the stepping thread runs
        self.remote = None
        self._init_pacing()

    # ------------------------------------------------------------ any thread
    def mark_dirty(self) -> None:
        self._dirty_at = self.clock()

    def post(self, command: str, *args) -> None:
        if command not in COMMANDS:
            raise ValueError(f"unknown lab command {command!r}")
        self._commands.append((command, args))

    @property
    def worker_running(self) -> bool:
        return self.worker is not None and self.worker.is_alive()

    def use_remote(self, remote) -> None:  # (Worker's interface: the §4 runs never step in a child)
        if remote is not None:
            remote.close()

    def on_compile(self, *_args) -> None:
        pass

    @property
    def models(self) -> list[str]:
        return list(self.runs.models) if self.runs is not None else []

    @property
    def sim_time(self) -> float:
        return self.runs.t if self.runs is not None else 0.0

    # ------------------------------------------------------------ commands (stepping thread)
    # (toggle_play, play, pause, set_speed, set_loop: app.lab.stepping.PlayCommands, shared with Session)
    def single_step(self, n: int = 1) -> None:
        self.playing = False
        self._single += int(n)

    def set_model_args(self, model: str, args: tuple) -> None:
        """A network's own parameters changed live (app.lab.netparams): written into its Stepper's
        parameter vector ``prm`` (no recompile), the run goes on; a refused value warns and changes
        nothing; a vector of another size starts a new run (as the robot page's Session)."""
        args = tuple(sorted(args))
        if self.runs is None:
            return
        with self.lock:
            todo = []
            for run in self.runs.runs:
                if run.model != model:
                    continue
                got = live_vector(self, run.config, run.stepper, args)
                if got is None:
                    return
                todo.append((run, *got))
            for run, c, vec in todo:
                run.stepper.prm[:] = vec
                run.stepper.params = c.model_params()
                run.config = c
            if todo:
                self._args[model] = args
                self.live_changes[model] = (", ".join(f"{k}={v:.6g}" for k, v in args)
                                            + f" set live at t = {self.sim_time:.3f} s")
                self.version += 1

    def reset(self) -> None:
        with self.lock:
            if self.runs is not None:
                self.runs.reset()
            self._restarted()

    def _restarted(self) -> None:
        self.run_id += 1
        self.version += 1
        self._stopped_at, self._owed, self._last = None, 0.0, None

    # ------------------------------------------------------------ settings
    def apply_settings(self, force: bool = False) -> bool:
        """(Re)start the runs from ``source()``; a bad setting warns and keeps the previous runs."""
        self._dirty_at = None
        try:
            cfg, models = self.source()
            args = self.args_source() if self.args_source is not None else {}
            if cfg.model in args:
                cfg = dataclasses.replace(cfg, model_args=args[cfg.model])
            cfg = cfg.validate()
            models = list(dict.fromkeys(models))
            if (self.runs is not None and not force and cfg == self.config and models == self.models
                    and args == self._args):
                return True
            runs = Eq25Runs(cfg, models, self.history_capacity, args)
        except (ValueError, ArithmeticError) as exc:
            self.warning = f"⚠️ **Not applied** — {exc}. " + ("Keeping the previous run." if self.runs else "Paused.")
            if self.runs is None:
                self.playing = False
            self.version += 1
            return False
        with self.lock:
            if self.config is not None:
                self.last_change = {k: v for k, v in dataclasses.asdict(cfg).items() if v != getattr(self.config, k)}
            self.warning = ""
            if cfg.dt >= cfg.t_c:
                self.warning = f"⚠️ dt = {cfg.dt:g} s ≥ t_c = {cfg.t_c:g} s: no Euler step before t_c."
            self.runs, self.config = runs, cfg
            self._args, self.live_changes = dict(args), {}
            self.settings_id += 1
            self._restarted()
        return True

    # ------------------------------------------------------------ stepping
    def _step(self, wall_dt: float) -> None:
        runs, dt, speed = self.runs, self.config.dt, SPEEDS[self.speed]
        single = bool(self._single)
        if single:
            target, self._single = self._single, 0
        elif math.isinf(speed):
            target = 10 ** 9
        else:
            self._owed = min(self._owed + speed * wall_dt / dt, speed * 0.1 / dt)
            target = math.floor(self._owed + 1e-9)
        t0, budget, done = self.clock(), self.step_budget / self.frame_hz, 0
        chunk, before = max(1, runs.sample_every), runs.total_steps
        if runs.k == 0 and not runs.warm:  # the first step loads (or compiles) the networks' kernels
            self.compiling = f"⏳ loading the solver kernels of {len(runs.models)} network(s) (numba; first use only)…"
            self.version += 1
        while done < target and runs.active:
            with self.lock:
                taken = runs.step(min(chunk, target - done))
            if taken == 0:
                break
            done += taken
            if self.clock() - t0 > budget:
                break
        self.total_steps += runs.total_steps - before
        if self.compiling and runs.k > 0:
            runs.warm, self.compiling = True, ""
        if single:
            self._single += (target - done) if runs.active else 0
        elif not math.isinf(speed):
            self._owed = max(0.0, self._owed - done)
        if done:
            self.version += 1

    def advance(self, now: float | None = None) -> None:
        """One frame: the queued commands, pending settings, then the paced steps."""
        now = self._begin_frame(now)
        if self._dirty_at is not None and now - self._dirty_at >= self.debounce:
            self.apply_settings()
        wall_dt = 0.0 if self._last is None else min(now - self._last, 0.1)
        self._last = now
        if self.runs is None or not (self.playing or self._single):
            return
        sim0, steps0 = self.sim_time, self.total_steps
        self._step(wall_dt if self.playing else 0.0)
        if wall_dt > 0:
            a = min(1.0, wall_dt)
            self.steps_rate += a * ((self.total_steps - steps0) / wall_dt - self.steps_rate)
            self.rtf += a * ((self.sim_time - sim0) / wall_dt - self.rtf)
        if not self.runs.active:
            self._stopped_at = now if self._stopped_at is None else self._stopped_at
            if self.loop and now - self._stopped_at >= self.loop_hold:
                self.reset()
