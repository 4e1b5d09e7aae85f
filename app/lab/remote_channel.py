"""The stepping process's end of the pipe (app.lab.remote): replies, and progress while numba compiles."""

from __future__ import annotations

import threading

from robots.warmup import CompileWatch

HEARTBEAT = 0.5  # [s] between the child's progress messages while numba compiles


class _Channel:
    """The child's end of the pipe: replies from the command loop, progress from the heartbeat
    thread (one lock: a message is never interleaved with another; a heartbeat checks "compiling"
    under the lock, so none follows the reply of the command whose compile it reports)."""

    def __init__(self, conn):
        self.conn = conn
        self.lock = threading.Lock()
        self.progress: tuple[int, int, str] = (0, 0, "")  # the warm-up's last progress
        self.watch = CompileWatch()
        self.warming: int | None = None  # during a warm-up: the compile count at its start
        self._stop = threading.Event()

    def send(self, msg) -> None:
        with self.lock:
            self.conn.send(msg)

    def report(self, done: int, total: int, label: str, compiling: bool) -> None:
        self.progress = (done, total, label)
        self.send(("progress", done, total, label, compiling))

    def compiled(self) -> bool:
        """numba compiles now, or compiled during the warm-up in progress."""
        return self.watch.compiling or (self.warming is not None and self.watch.compiles > self.warming)

    def heartbeat(self) -> None:
        """Every HEARTBEAT s while numba compiles, or a warm-up runs (which compiles or loads kernels
        from numba's cache: seconds on a busy machine): the parent knows the child is alive."""
        while not self._stop.wait(HEARTBEAT):
            with self.lock:
                if self.watch.compiling or self.warming is not None:
                    done, total, label = self.progress
                    try:
                        self.conn.send(("progress", done, total, label or self.watch.current, self.compiled()))
                    except (OSError, BrokenPipeError):
                        return

    def __enter__(self) -> _Channel:
        self.watch.__enter__()
        threading.Thread(target=self.heartbeat, name="lab-stepping-heartbeat", daemon=True).start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self.watch.__exit__()
