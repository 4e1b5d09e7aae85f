"""The session's stepping thread, and the child process its runs step in (the lab's two cores).

:class:`Worker` calls ``Session.advance()`` every ``period`` s (the session's pacing, commands and
debounced settings, exactly as a frame of the single-threaded lab does), so the lab's loop thread
only pushes frames. With ``process`` (default) it first starts an ``app.lab.remote.RemoteStepper``
and hands it to the session (``use_remote``: the child compiles or loads the runs' kernels, with
progress in the status line, then the runs restart at t = 0 in the child); while it
waits for a reply it holds no GIL, so the pushes and the solver run side by side. If the child
cannot be started, the thread steps the runs itself (logged).
"""

from __future__ import annotations

import threading
import time


class Worker(threading.Thread):
    def __init__(self, session, period: float = 0.01, step_budget: float = 0.95, process: bool = True,
                 remote=None):
        """``remote``: an app.lab.remote.RemoteStepper started earlier (``python -m app`` starts it
        before building the page, so its start-up and compile overlap with the page's); else one
        is started here (with ``process``)."""
        super().__init__(name="lab-stepper", daemon=True)
        self.remote = remote
        if not (period > 0 and 0 < step_budget <= 1):
            raise ValueError(f"worker period must be > 0 s and step_budget in (0, 1], got {period}, {step_budget}")
        self.session, self.period, self.process = session, float(period), process
        self._stop_event = threading.Event()
        self.errors = 0  # exceptions caught (and logged) at this thread's boundary
        self.ready = threading.Event()  # set once the stepping runs (in the child, or here)
        session.worker = self
        session.frame_hz, session.step_budget = 1.0 / self.period, float(step_budget)

    def run(self) -> None:
        s = self.session
        remote = None
        if self.process:
            try:
                from .remote import RemoteStepper

                remote = self.remote
                if remote is None:
                    remote = RemoteStepper(getattr(s, "offline", True), on_progress=s.on_compile, wait=False)
                remote.on_progress = s.on_compile
                remote.wait_started()
                s.use_remote(remote)  # compiles the runs' kernels first (a first start), the page goes on
            except Exception as exc:  # noqa: BLE001 - no child: step in this thread instead (logged)
                s.log.error("step", exc)
                if remote is not None:
                    remote.close()
                remote = None
                s.remote = None
        self.ready.set()
        next_t = time.monotonic()
        try:
            while not self._stop_event.is_set():
                try:
                    s.advance()
                except Exception as exc:  # noqa: BLE001 - the thread's outermost boundary: logged, goes on
                    self.errors += 1
                    s.log.error("loop", exc)
                next_t += self.period
                delay = next_t - time.monotonic()
                if delay < 0:
                    next_t, delay = time.monotonic(), 0.0
                self._stop_event.wait(delay)
        finally:
            with s.lock:
                current, s.remote = s.remote, None
            for r in {id(r): r for r in (remote, current) if r is not None}.values():
                r.close()  # (the session may have replaced the child: Session._recycle_remote)

    def stop(self, timeout: float = 5.0) -> None:
        self._stop_event.set()
        if self.is_alive() and self is not threading.current_thread():
            self.join(timeout)
        if self.session.worker is self:
            self.session.worker = None
