"""The lab's runs stepped in a child process: the solver on a core (and a GIL) of its own.

The compiled robot step is one Pinocchio call (which holds the GIL) and one nogil compiled call;
a stepping *thread* would wait for the GIL after every step while the push thread serialises a
frame, so the two would share one core. A child process has its own interpreter: the session's
stepping thread sends "step every active run n steps", waits (without the GIL) for the reply, and
copies the runs' state back into its own Experiments, which the view reads as before.

The child builds the same Experiments from the same ExperimentConfigs (robots loaded by name), so
it computes the same trajectories; after each command it copies each run's two state vectors
(the KinematicQP workspace ``kqp.ws``, which holds the loop state too, and the Stepper's
workspace) into one shared-memory block, and the parent copies them into its Experiments
(``sync``), with the status, message and step counter from the reply. Everything the view reads
(q, p, w, ‖ε‖, the bounds, the command, the counters) lives in those vectors.

Choice: the child is started with ``spawn`` (the parent has threads: the viser server's); it
takes a few seconds (imports, numba's cache). A failure of the child (it dies, or is silent for
``TIMEOUT`` s) raises :class:`RemoteError`; the session then steps in process again.

Compiling (a first start: numba compiles the kernels once, then loads them from its cache):
:meth:`RemoteStepper.warm` has the child run ``robots.warmup.warm`` for the chosen models before
their runs are built. While it compiles, the child sends ``("progress", done, total, label,
compiling)`` messages: from the warm-up's progress, and every ``HEARTBEAT`` s while the warm-up
runs or numba compiles (any command: ``robots.warmup.CompileWatch`` sees the compile; "compiling"
is true only then, not while kernels load from the cache). The parent passes them to
``on_progress`` (the session's status line) and its timeout counts only silence, so a compile of
any length never times out, while a child that hangs elsewhere (a step) still does.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable
from multiprocessing import shared_memory

import numpy as np

import solvers
from robots.control import Experiment, ExperimentConfig

from .remote_channel import HEARTBEAT, _Channel  # noqa: F401 - HEARTBEAT: re-exported

TIMEOUT = 30.0  # [s] of silence before a command fails (a setup loads robots; a step takes milliseconds)
START_TIMEOUT = 120.0  # [s] for the child's first answer (spawn: imports numpy, numba, Pinocchio; a busy machine)
OnProgress = Callable[[int, int, str, bool], None]  # (models done, models in all, label, compiling)
NUMERICAL = (ArithmeticError, ValueError, np.linalg.LinAlgError, solvers.SolverError)


class RemoteError(RuntimeError):
    """The stepping process failed or did not answer."""


def _state_vectors(ex: Experiment) -> tuple[np.ndarray, ...]:
    """The KinematicQP workspace (with the loop state in it) and the Stepper's workspace; with a simulated
    plant (robots.plant) also its commanded pose q_cmd and its running statistics."""
    if ex.plant is not None:
        return ex.kqp.ws, ex.stepper._ws, ex.plant.q_cmd, ex.plant._stats
    return ex.kqp.ws, ex.stepper._ws


def _views(buf, exps_sizes) -> list[tuple[np.ndarray, ...]]:
    out, o = [], 0
    for sizes in exps_sizes:
        views = []
        for size in sizes:
            views.append(np.ndarray((size,), dtype=np.float64, buffer=buf, offset=8 * o))
            o += size
        out.append(tuple(views))
    return out


class RemoteStepper:
    """A child process stepping copies of the session's Experiments (see the module docstring)."""

    def __init__(self, offline: bool | None = True, on_progress: OnProgress | None = None,
                 target: Callable | None = None, prewarm: tuple[ExperimentConfig, list[str]] | None = None,
                 wait: bool = True):
        """``on_progress(done, total, label, compiling)``: the child's compile progress (called on
        the thread that sent the command; compiling False once the command is done). ``target``:
        the child's loop (default :func:`app.lab.remote_child.serve`; tests pass a wrapper). ``prewarm`` (config,
        models): the child warms them as soon as it has started, before its first answer (the lab
        starts it before building the page, so the two overlap). ``wait``: wait for the child's
        first answer here (else at the first command)."""
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        from solvers.plugins import shipped

        args = (child,) if prewarm is None else (child, (*prewarm, offline, shipped()))
        self._target = target
        self.base_rss = 0  # the child's resident size after its first set-up [B] (0: none yet)
        from .remote_child import serve

        self._proc = ctx.Process(target=target or serve, args=args, name="lab-stepping", daemon=True)
        self._proc.start()
        child.close()
        self.offline = offline
        self.on_progress = on_progress
        self.compiled = False  # the child compiled something (a first start)
        self._shm: shared_memory.SharedMemory | None = None
        self._views: list[tuple[np.ndarray, ...]] = []
        self._started = False
        if wait:
            self.wait_started()

    def wait_started(self) -> None:
        """Wait for the child's first answer (after its imports, and its prewarm: progress meanwhile)."""
        if not self._started:
            self._started = True
            self._call(("ping",), max(TIMEOUT, START_TIMEOUT))

    @property
    def alive(self) -> bool:
        return self._proc.is_alive()

    def rss(self) -> int:
        """The child's resident size [B] (0 where /proc cannot tell)."""
        try:
            with open(f"/proc/{self._proc.pid}/statm") as f:
                return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError, IndexError):
            return 0

    @property
    def growth(self) -> int:
        """[B] the child grew since its first set-up: mostly the compiled kernels of every network it
        ran (numba never unloads compiled code)."""
        return self.rss() - self.base_rss if self.base_rss else 0

    def fresh(self) -> RemoteStepper:
        """A new child like this one (it loads the kernels it needs from numba's cache); this one is closed."""
        new = RemoteStepper(self.offline, on_progress=self.on_progress, target=self._target)
        self.close()
        return new

    def _call(self, msg, timeout: float | None = None):
        """Send a command; wait for its reply, passing progress messages on (the wait for the next
        message starts again at each: ``timeout``, default TIMEOUT, counts silence only)."""
        timeout = TIMEOUT if timeout is None else timeout
        if not self._started:
            self.wait_started()
        progressed = False
        try:
            self._conn.send(msg)
            while True:
                if not self._conn.poll(timeout):
                    raise RemoteError(f"the stepping process did not answer {msg[0]!r} within {timeout:g} s "
                                      f"(and was not compiling)")
                reply = self._conn.recv()
                if reply[0] != "progress":
                    break
                progressed = True
                self.compiled = self.compiled or bool(reply[4])
                if self.on_progress is not None:
                    self.on_progress(*reply[1:])
        except (EOFError, OSError, BrokenPipeError) as exc:
            raise RemoteError(f"the stepping process is gone ({exc})") from exc
        finally:
            if progressed and self.on_progress is not None:
                self.on_progress(0, 0, "", False)  # the command is over: no compile goes on
        if reply[0] == "error":
            raise RemoteError(f"the stepping process failed on {msg[0]!r}:\n{reply[1]}")
        return reply[1]

    def warm(self, config: ExperimentConfig, models: list[str]):
        """Compile (or load from numba's cache) what the runs of ``models`` with ``config`` need, in
        the child, in this order; progress goes to ``on_progress``. Returns the robots.warmup.WarmReport
        (None for settings the runs refuse: building them here says why)."""
        from solvers.plugins import shipped

        return self._call(("warm", config, list(models), self.offline, shipped()))

    def setup(self, exps: list[Experiment]) -> None:
        """Build the child's copies of ``exps`` (from their configs) and share their state."""
        sizes = [tuple(v.size for v in _state_vectors(e)) for e in exps]
        self._release()
        self._shm = shared_memory.SharedMemory(create=True, size=8 * max(1, sum(sum(s) for s in sizes)))
        self._views = _views(self._shm.buf, sizes)
        from solvers.plugins import shipped

        self._call(("setup", [e.config for e in exps], self.offline, self._shm.name, sizes, shipped()))
        for e, views in zip(exps, self._views, strict=True):  # the same start (both built from config)
            for mine, theirs in zip(_state_vectors(e), views, strict=True):
                if not np.array_equal(mine, theirs, equal_nan=True):
                    raise RemoteError("the stepping process built a different experiment")
        if not self.base_rss:
            self.base_rss = self.rss()

    def step(self, exps: list[Experiment], which: list[int], n: int) -> dict[int, str]:
        """Step runs ``which`` by up to n steps; sync them. Returns {run: error text} for the runs
        whose step raised (a numerical error: that run stops)."""
        replies = self._call(("step", which, int(n)))
        return self._sync(exps, replies)

    def step_runs(self, runs: list, n: int, log) -> tuple[int, int]:
        """Step the active ones of the session's ``runs`` (app.lab.runs.Run) by n (lock-step).

        A run whose step raised gets its error (logged in ``log``). Returns (the most steps any run
        took, the steps of all runs).
        """
        which = [i for i, r in enumerate(runs) if r.active]
        k0 = [r.exp.k for r in runs]
        errors = self.step([r.exp for r in runs], which, n)
        taken = total = 0
        for i in which:
            run, k = runs[i], runs[i].exp.k - k0[i]
            if i in errors:
                run.error = log.error("step", RuntimeError(errors[i]))
            if not run.active and run.stopped_at is None:
                run.stopped_at = run.exp.t
            taken, total = max(taken, k), total + k
        return taken, total

    def set_params(self, i: int, prm: np.ndarray, config: ExperimentConfig) -> None:
        """Run i's network parameter vector (and config) changed live (Session.set_model_args)."""
        self._call(("params", int(i), np.asarray(prm, dtype=np.float64).copy(), config))

    def upload(self, where: str, text: str) -> None:
        """Start the check of an uploaded network file in the child (app.lab.netupload; a thread there)."""
        self._call(("upload", where, text))

    def upload_status(self):
        """The upload check's result (passed, message, names) once it is done; None meanwhile."""
        return self._call(("upload_status",))
    def set_obstacles(self, which: list[int], spheres) -> None:
        """Runs ``which`` take the obstacle spheres ``spheres`` (Experiment.set_obstacles; a drag in the lab)."""
        self._call(("obstacles", list(which), tuple(spheres)))

    def reset(self, exps: list[Experiment], which: list[int]) -> None:
        self._sync(exps, self._call(("reset", which)))

    def _sync(self, exps, replies) -> dict[int, str]:
        errors = {}
        for i, status, message, stepper_k, error in replies:
            e = exps[i]
            for mine, theirs in zip(_state_vectors(e), self._views[i], strict=True):
                np.copyto(mine, theirs)
            e.status, e.message, e.stepper.k = status, message, stepper_k
            if error:
                errors[i] = error
        return errors

    def _release(self) -> None:
        self._views = []
        if self._shm is not None:
            self._shm.close()
            self._shm.unlink()
            self._shm = None

    def close(self) -> None:
        try:
            if self._proc.is_alive():
                self._conn.send(("stop",))
                self._proc.join(2.0)
        except (OSError, BrokenPipeError):
            pass
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(2.0)  # a loaded machine: give SIGTERM a moment before anyone asks alive
        self._release()
