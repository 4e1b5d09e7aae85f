"""The lab's bounded run history: a ring buffer shared by the plots, the trails, the lens and the exports.

Every model running side by side is stepped in lock-step, so all runs share one time axis: a row
holds t, the target w(t) and, per run, ‖ε‖, ‖p − w‖, q and p (NaN once that run has stopped). The
buffer has a fixed capacity; a long session overwrites its oldest rows, so memory stays flat.

Decimation keeps the rows whose absolute row number is a multiple of the stride (and the newest
row), so a plotted curve or a trail does not shimmer as new rows arrive.
"""

from __future__ import annotations

import threading

import numpy as np


class History:
    """Fixed-capacity ring buffer of samples for R runs with nq joints."""

    def __init__(self, models: list[str], nq: int = 7, capacity: int = 20000):
        if capacity < 2:
            raise ValueError(f"capacity must be >= 2, got {capacity}")
        self.models = list(models)
        self.capacity = int(capacity)
        r = len(self.models)
        self.nq = int(nq)
        self.t = np.zeros(self.capacity)
        self.seq = np.zeros(self.capacity, dtype=np.int64)  # absolute row number
        self.residual = np.zeros((self.capacity, r))
        self.error = np.zeros((self.capacity, r))
        self.q = np.zeros((self.capacity, r, self.nq))
        self.p = np.zeros((self.capacity, r, 3))
        self.w = np.zeros((self.capacity, 3))
        self._next = 0  # next row to write
        self.count = 0  # rows held (≤ capacity)
        self.total = 0  # rows ever written since the last clear
        self.lock = threading.Lock()  # a row is written whole before a reader sees it

    def clear(self) -> None:
        with self.lock:
            self._next = 0
            self.count = 0
            self.total = 0

    def append(self, t: float, w, residual, error, q, p) -> None:
        """Append one row; ``residual``/``error`` (R,), ``q`` (R, nq), ``p`` (R, 3)."""
        with self.lock:
            self._append(t, w, residual, error, q, p)

    def _append(self, t: float, w, residual, error, q, p) -> None:
        i = self._next
        self.t[i] = t
        self.seq[i] = self.total
        self.w[i] = w
        self.residual[i] = residual
        self.error[i] = error
        self.q[i] = q
        self.p[i] = p
        self._next = (i + 1) % self.capacity
        self.count = min(self.count + 1, self.capacity)
        self.total += 1

    @property
    def last_t(self) -> float:
        return float(self.t[(self._next - 1) % self.capacity]) if self.count else 0.0

    def indices(self, max_points: int | None = None, t_from: float | None = None) -> np.ndarray:
        """Row indices in time order (rows with t ≥ t_from), at most ``max_points`` of them."""
        start = (self._next - self.count) % self.capacity
        idx = (start + np.arange(self.count)) % self.capacity
        if t_from is not None and self.count:
            idx = idx[self.t[idx] >= t_from]
        if max_points is not None and len(idx) > max_points:
            stride = -(-len(idx) // (max_points - 1))
            keep = self.seq[idx] % stride == 0
            keep[-1] = True
            idx = idx[keep]
        return idx

    def view(self, max_points: int | None = None, t_from: float | None = None) -> dict[str, np.ndarray]:
        """The rows in time order: t (K,), w (K, 3), residual/error (K, R), q (K, R, nq), p (K, R, 3)."""
        with self.lock:
            idx = self.indices(max_points, t_from)
            return {"t": self.t[idx], "residual": self.residual[idx], "error": self.error[idx],
                    "q": self.q[idx], "p": self.p[idx], "w": self.w[idx]}

    def copy(self) -> History:
        """A time-ordered copy (for an export taken while the loop goes on)."""
        v = self.view()
        n = len(v["t"])
        out = History(self.models, nq=self.nq, capacity=max(2, n))
        out.t[:n], out.w[:n], out.residual[:n], out.error[:n] = v["t"], v["w"], v["residual"], v["error"]
        out.q[:n], out.p[:n] = v["q"], v["p"]
        out.seq[:n] = np.arange(n)
        out._next, out.count, out.total = n % out.capacity, n, n
        return out

def positive(x: np.ndarray, floor: float = 1e-16) -> np.ndarray:
    """Values for a log axis: non-finite → NaN (a gap), ≤ floor → floor."""
    x = np.where(np.isfinite(x), x, np.nan)
    return np.where(x > floor, x, np.where(np.isnan(x), np.nan, floor))
