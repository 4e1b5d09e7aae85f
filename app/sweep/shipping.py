"""The sweep's worker plugin that ships the client's plugin files to every dask worker."""

from __future__ import annotations

from distributed.diagnostics.plugin import WorkerPlugin


class PluginShipper(WorkerPlugin):
    """Every worker (also one that joins or restarts later) loads the client's plugin files from their
    text (``solvers.plugins.load_shipped``: written under the worker's kernel cache dir first), so a
    plugin model runs on workers that do not have the file."""

    name = "tvqp-plugins"

    def __init__(self, items: list[tuple[str, str]]):
        self.items = list(items)

    def setup(self, worker=None) -> None:
        from solvers.plugins import load_shipped

        load_shipped(self.items)


class NiceWorker(WorkerPlugin):
    """Every thread of the worker process at niceness ``nice`` (the lab's Monte-Carlo: the live runs
    keep their priority). Linux's nice value is per thread (and inherited by the threads a thread
    starts), so each thread already running is reniced through /proc/self/task."""

    name = "tvqp-nice"

    def __init__(self, nice: int = 10):
        if not 0 <= int(nice) <= 19:
            raise ValueError(f"nice must be an integer in [0, 19], got {nice!r}")
        self.nice = int(nice)

    def setup(self, worker=None) -> None:
        renice(self.nice)


def renice(nice: int) -> int:
    """Set every thread of this process to niceness ≥ ``nice`` (never lower it). Returns the threads set."""
    import os
    from pathlib import Path

    tasks = Path("/proc/self/task")
    tids = [int(p.name) for p in tasks.iterdir()] if tasks.is_dir() else [0]
    done = 0
    for tid in tids:
        try:
            if os.getpriority(os.PRIO_PROCESS, tid) < nice:
                os.setpriority(os.PRIO_PROCESS, tid, nice)
            done += 1
        except OSError:  # a thread that ended meanwhile
            pass
    return done
