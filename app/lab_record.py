"""The lab's bounded run history (a ring buffer shared by the plots and the exports).

Every model running side by side is stepped in lockstep, so all runs share one time axis: a sample
row holds t and, per run, ‖ε‖, ‖p − w‖, q, p (NaN once that run has stopped). The buffer has a
fixed capacity; a long session overwrites its oldest rows, so memory stays flat.

Exports: ``to_csv`` / ``to_npz`` (the data) and ``figure_png`` (matplotlib, Agg backend).
"""

from __future__ import annotations

import io

import numpy as np


class History:
    """Fixed-capacity ring buffer of samples for R runs with nq joints."""

    def __init__(self, models: list[str], nq: int = 7, capacity: int = 20000):
        if capacity < 2:
            raise ValueError(f"capacity must be >= 2, got {capacity}")
        self.models = list(models)
        self.capacity = int(capacity)
        r = len(self.models)
        self.t = np.zeros(self.capacity)
        self.residual = np.zeros((self.capacity, r))
        self.error = np.zeros((self.capacity, r))
        self.q = np.zeros((self.capacity, r, nq))
        self.p = np.zeros((self.capacity, r, 3))
        self.w = np.zeros((self.capacity, 3))
        self._next = 0  # next row to write
        self.count = 0  # rows held (≤ capacity)

    def clear(self) -> None:
        self._next = 0
        self.count = 0

    def append(self, t: float, w: np.ndarray, residual, error, q, p) -> None:
        """Append one row; ``residual``/``error`` (R,), ``q`` (R, nq), ``p`` (R, 3)."""
        i = self._next
        self.t[i] = t
        self.w[i] = w
        self.residual[i] = residual
        self.error[i] = error
        self.q[i] = q
        self.p[i] = p
        self._next = (i + 1) % self.capacity
        self.count = min(self.count + 1, self.capacity)

    def _order(self, max_points: int | None = None) -> np.ndarray:
        """Row indices in time order, decimated by striding to at most ``max_points`` (last row kept)."""
        start = (self._next - self.count) % self.capacity
        idx = (start + np.arange(self.count)) % self.capacity
        if max_points is not None and self.count > max_points:
            stride = -(-self.count // max_points)
            idx = idx[::-1][::stride][::-1]
        return idx

    def view(self, max_points: int | None = None) -> dict[str, np.ndarray]:
        idx = self._order(max_points)
        return {"t": self.t[idx], "residual": self.residual[idx], "error": self.error[idx],
                "q": self.q[idx], "p": self.p[idx], "w": self.w[idx]}

    # ---------------------------------------------------------------- exports

    def columns(self) -> tuple[list[str], np.ndarray]:
        v = self.view()
        names = ["t", "w_x", "w_y", "w_z"]
        cols = [v["t"][:, None], v["w"]]
        for j, m in enumerate(self.models):
            nq = v["q"].shape[2]
            names += [f"{m}:residual", f"{m}:tracking_error"] + [f"{m}:q{i + 1}" for i in range(nq)]
            names += [f"{m}:p_x", f"{m}:p_y", f"{m}:p_z"]
            cols += [v["residual"][:, j:j + 1], v["error"][:, j:j + 1], v["q"][:, j], v["p"][:, j]]
        return names, np.hstack(cols) if self.count else np.zeros((0, len(names)))

    def to_csv(self, header_comment: str = "") -> bytes:
        names, data = self.columns()
        buf = io.StringIO()
        if header_comment:
            for line in header_comment.splitlines():
                buf.write(f"# {line}\n")
        buf.write(",".join(names) + "\n")
        np.savetxt(buf, data, delimiter=",", fmt="%.9g")
        return buf.getvalue().encode()

    def to_npz(self, **meta) -> bytes:
        v = self.view()
        buf = io.BytesIO()
        np.savez_compressed(buf, models=np.array(self.models), **v,
                            **{k: np.asarray(val) for k, val in meta.items()})
        return buf.getvalue()

    def figure_png(self, colors: dict[str, tuple[int, int, int]], title: str = "") -> bytes:
        """‖ε(t)‖ and ‖p − w‖ on log scales and the first run's joint angles, as a PNG."""
        from matplotlib.figure import Figure  # Agg canvas, no pyplot state

        v = self.view()
        fig = Figure(figsize=(7.5, 8.0), dpi=110, layout="constrained")
        ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
        for j, m in enumerate(self.models):
            c = tuple(ch / 255 for ch in colors.get(m, (80, 80, 80)))
            ax1.semilogy(v["t"], _positive(v["residual"][:, j]), color=c, label=m)
            ax2.semilogy(v["t"], _positive(v["error"][:, j]), color=c, label=m)
        if self.models:
            for i in range(v["q"].shape[2]):
                ax3.plot(v["t"], v["q"][:, 0, i], label=f"q{i + 1}")
        ax1.set_ylabel("‖ε(t)‖")
        ax2.set_ylabel("‖p − w‖ [m]")
        ax3.set_ylabel(f"q [rad] ({self.models[0] if self.models else ''})")
        ax3.set_xlabel("t [s]")
        ax1.legend(fontsize=8)
        ax3.legend(fontsize=7, ncol=7)
        for ax in (ax1, ax2, ax3):
            ax.grid(True, alpha=0.3)
        if title:
            fig.suptitle(title, fontsize=9)
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        return buf.getvalue()


def _positive(x: np.ndarray, floor: float = 1e-16) -> np.ndarray:
    """Values for a log axis: non-finite → NaN (a gap), ≤ floor → floor."""
    x = np.where(np.isfinite(x), x, np.nan)
    return np.where(x > floor, x, np.where(np.isnan(x), np.nan, floor))
