"""The lab's log of errors: every loop, apply, load or export error, with its traceback.

Each entry goes to the ``app.lab`` logger (stderr when the lab runs: ``server.main`` configures
it) with the full traceback, and is kept (bounded) for the page, which shows the short message.
"""

from __future__ import annotations

import logging
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass

LOGGER = logging.getLogger("app.lab")


@dataclass(frozen=True)
class Entry:
    time: float  # wall clock (time.time())
    where: str  # "loop", "apply", "load", "export", "replay", "step"
    summary: str  # "TypeError: ..." (one line, shown in the page)
    traceback: str


class ErrorLog:
    """Bounded, thread-safe list of the lab's errors (the newest last)."""

    def __init__(self, maxlen: int = 50, logger: logging.Logger = LOGGER):
        self.entries: deque[Entry] = deque(maxlen=maxlen)
        self.logger = logger
        self._lock = threading.Lock()
        self.count = 0  # errors ever recorded

    def error(self, where: str, exc: BaseException) -> str:
        """Record ``exc`` (with its traceback) and return its one-line summary."""
        summary = f"{type(exc).__name__}: {exc}".splitlines()[0][:300]
        tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        self.logger.error("lab %s error: %s\n%s", where, summary, tb.rstrip())
        with self._lock:
            self.entries.append(Entry(time.time(), where, summary, tb))
            self.count += 1
        return summary

    def summaries(self, n: int = 5) -> list[str]:
        with self._lock:
            return [f"{time.strftime('%H:%M:%S', time.localtime(e.time))} {e.where}: {e.summary}"
                    for e in list(self.entries)[-n:]]
