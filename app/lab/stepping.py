"""The Session's stepping: lock-step runs paced to real time, the history rows, single steps, the loop.

Pacing (choice): simulated seconds per wall second = ``speed``; the steps owed carry over from
frame to frame (no drift), the solver gets at most ``step_budget`` of each 1/frame_hz frame, and a
machine that cannot keep up shows a real-time factor < 1 (the debt is capped at 0.1 s).
"""

from __future__ import annotations

import logging
import math
from collections import deque

import numpy as np

from .runs import NUMERICAL_ERRORS

SPEEDS: dict[str, float] = {"0.01×": 0.01, "0.1×": 0.1, "0.25×": 0.25, "1×": 1.0, "4×": 4.0, "max": math.inf}
EARLY_STEPS = 50  # record every step for the first steps (the t_c = 0.01 s transient)
SAMPLES_PER_SECOND = 100  # history rows per simulated second after EARLY_STEPS
startup_log = logging.getLogger("app.lab.startup")  # compile progress and the first step (server: INFO)


class PlayCommands:
    """Mixin of the arm lab's Session and the eq. (25) lab's Eq25Session: the play/pause/speed/loop
    commands and the start of a frame, one home for both (each session has ``playing``, ``version``,
    ``speed``, ``loop``, ``_last``, ``_owed``, ``frames``, ``_commands`` and ``clock``)."""

    def _init_pacing(self) -> None:
        """The commands queue and the pacing state (both sessions' __init__)."""
        self._commands: deque[tuple[str, tuple]] = deque()
        self._dirty_at: float | None = None
        self._last: float | None = None
        self._owed = 0.0
        self._single = 0
        self._stopped_at: float | None = None

    def toggle_play(self) -> None:
        self.pause() if self.playing else self.play()

    def play(self) -> None:
        self.playing, self._last = True, None
        self.version += 1

    def pause(self) -> None:
        self.playing = False
        self.version += 1

    def set_speed(self, speed: str) -> None:
        if speed not in SPEEDS:
            raise ValueError(f"speed must be one of {', '.join(SPEEDS)}; got {speed!r}")
        self.speed, self._owed = speed, 0.0

    def set_loop(self, loop: bool) -> None:
        self.loop = bool(loop)

    def _begin_frame(self, now: float | None) -> float:
        """Count the frame and run the queued commands; returns ``now`` (the clock's time if None)."""
        now = self.clock() if now is None else now
        self.frames += 1
        while self._commands:
            name, args = self._commands.popleft()
            getattr(self, name)(*args)
        return now


class Stepping(PlayCommands):
    """Mixin of :class:`app.lab.session.Session`: ``advance()`` and the steps it takes."""

    @property
    def sim_time(self) -> float:
        """Simulated time: the furthest run (all active runs are in lock-step)."""
        return max((r.exp.t for r in self.runs), default=0.0)

    def _record(self) -> None:
        """One history row: all runs at the same simulated time (NaN for a run that failed)."""
        self.version += 1
        if not self.runs or all(r.exp.k == 0 for r in self.runs):
            return  # nothing to plot before the first step (ε is first evaluated by a step)
        live = [r for r in self.runs if r.active]
        ref = (live[0] if live else self.runs[0]).exp
        nan3 = np.full(3, np.nan)
        res, err, qs, ps = [], [], [], []
        for run in self.runs:
            e = run.exp
            ok = not run.error and e.status in ("running", "done", "limit")
            res.append(float(e.residual) if ok else np.nan)
            err.append(float(np.linalg.norm(e.tracking_error)) if ok else np.nan)
            qs.append(e.q)
            ps.append(e.p if ok else nan3)
        self.history.append(self.sim_time, ref.w, res, err, qs, ps)

    def _step_all(self, n: int) -> int:
        """Advance every active run by n steps (lock-step). Returns the most steps any run took."""
        if self.remote is not None:
            try:
                taken, total = self.remote.step_runs(list(self.runs), n, self.log)
                self.total_steps += total
                return taken
            except RuntimeError as exc:  # the child failed: step here from now on
                self._remote_failed(exc)
        taken = 0
        for run in list(self.runs):
            if not run.active:
                continue
            try:
                k = run.exp.step_many(n)
            except NUMERICAL_ERRORS as exc:  # this model failed; the others go on
                run.error = self.log.error("step", exc)
                k = 0
            except Exception as exc:  # a bug: stop this run, then let the loop boundary log it
                run.error = f"{type(exc).__name__}: {exc}"
                raise
            finally:
                if not run.active and run.stopped_at is None:
                    run.stopped_at = run.exp.t
            taken = max(taken, int(k))
            self.total_steps += int(k)
        return taken

    def _step(self, wall_dt: float) -> None:
        dt = self.config.dt
        speed = SPEEDS[self.speed]
        single = bool(self._single)
        if single:
            target, self._single = float(self._single), 0
        elif math.isinf(speed):
            target = math.inf
        else:
            self._owed = min(self._owed + speed * wall_dt / dt, speed * 0.1 / dt)
            target = math.floor(self._owed + 1e-9)
        t0 = self.clock()
        budget = self.step_budget / self.frame_hz
        done = 0
        while done < target and any(r.active for r in self.runs):
            k = max(r.exp.k for r in self.runs if r.active)
            n = 1 if k < EARLY_STEPS else self._sample_every - (k % self._sample_every)
            n = int(min(n, target - done))
            taken = self._step_all(n)  # the lock is not held here: the runs step while a push reads
            self._record()  # (the history has a lock of its own)
            if taken == 0:
                break
            done += taken
            if self.clock() - t0 > budget:
                break
        if single:  # steps the frame budget did not cover are taken at the next frame
            self._single += int(target - done) if any(r.active for r in self.runs) else 0
        elif not math.isinf(speed):
            self._owed = max(0.0, self._owed - done)

    def advance(self, now: float | None = None) -> None:
        """One frame: run the queued commands, apply pending settings, step the runs (paced)."""
        now = self._begin_frame(now)
        self._poll_upload(now)
        if self._dirty_at is not None and now - self._dirty_at >= self.debounce:
            self.apply_settings()
        # Only this thread changes the runs, so stepping needs no lock; the lock keeps a push from
        # reading while the runs are swapped or restarted.
        wall_dt = 0.0 if self._last is None else min(now - self._last, 0.1)
        self._last = now
        if not self.runs or not (self.playing or self._single):
            return
        sim0, total0 = self.sim_time, self.total_steps
        self._step(wall_dt if self.playing else 0.0)
        if self.first_step_at is None and self.total_steps > 0:
            self.first_step_at = self.clock()
            startup_log.info("first step: the runs advance, %.1f s after the session started",
                             self.first_step_at - self.started_at)
        if wall_dt > 0:
            a = min(1.0, wall_dt)  # ~1 s exponential smoothing
            self.steps_rate += a * ((self.total_steps - total0) / wall_dt - self.steps_rate)
            self.rtf += a * ((self.sim_time - sim0) / wall_dt - self.rtf)
        if not any(r.active for r in self.runs):  # all stopped: hold, then loop (if enabled)
            self._stopped_at = now if self._stopped_at is None else self._stopped_at
            if self.loop and now - self._stopped_at >= self.loop_hold:
                self.reset()
