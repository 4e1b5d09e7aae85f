"""The lab's charts (uPlot), one per tab of a panel: residual, tracking error, per-axis error, joints.

Log axes: uPlot's own log scale labels ticks below 1e-3 as "0", so the values are drawn as
log₁₀(value) on a linear scale whose ticks sit at whole decades, labelled 10⁻⁴ etc. (computed
here, refreshed when the decades in view change). The per-axis error e = w − p is signed and
spans decades: a symmetric log, sign(e)·log₁₀(1 + |e|/1 µm), ticked at ±1 µm … ±10 cm. The
t_c marker is a dashed vertical line (two samples at t = t_c). Joint angles are scaled piecewise
linearly to their limits (q⁻ ↦ −1, ξ₁ ↦ −κ₁, ξ₂ ↦ κ₂, q⁺ ↦ 1), so every joint's limits and
eq. (27) bands (shaded amber) read on one axis; "angles [rad]" shows them raw.
"""

from __future__ import annotations

import math

import numpy as np
import viser
import viser.uplot as up

from .history import positive

PLOT_POINTS = 600
SYMLOG_FLOOR = 1e-6  # [m] the symmetric log's linear threshold
WINDOWS = ("whole run", "last 2 s")
JOINT_MODES = ("scaled to limits", "angles [rad]")
_SUP = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
_DASH = {0: (), 1: (7.0, 4.0), 2: (2.0, 3.0)}
JOINT_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                "#bcbd22")


def decade_ticks(lo: float, hi: float) -> tuple[tuple[float, ...], tuple[str, ...], tuple[float, float]]:
    """Whole decades covering [lo, hi] (log₁₀ values): (splits, labels, range)."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        lo, hi = -6.0, 0.0
    a, b = math.floor(lo), math.ceil(hi)
    if b - a < 2:
        b = a + 2
    step = 1 if b - a <= 8 else 2
    splits = tuple(float(d) for d in range(a, b + 1, step))
    return splits, tuple(f"10{str(int(d)).translate(_SUP)}" for d in splits), (float(a), float(b))


def symlog(e: np.ndarray) -> np.ndarray:
    return np.sign(e) * np.log10(1.0 + np.abs(e) / SYMLOG_FLOOR)


def _length(x: float) -> str:
    return f"{x * 1e6:g} µm" if x < 1e-3 else (f"{x * 1e3:g} mm" if x < 1e-2 else f"{x * 1e2:g} cm")


def symlog_ticks(max_abs: float) -> tuple[tuple[float, ...], tuple[str, ...], tuple[float, float]]:
    top = max(-5, min(0, math.ceil(math.log10(max(max_abs, 1e-6)))))  # 10 µm … 1 m
    mags = [10.0 ** d for d in range(-5, top + 1)]  # from 10 µm: ±1 µm would crowd 0
    splits = [0.0] + [float(symlog(np.array(m))) for m in mags]
    labels = ["0"] + [_length(m) for m in mags]
    splits = [-s for s in splits[:0:-1]] + splits
    labels = ["−" + t for t in labels[:0:-1]] + labels
    return tuple(splits), tuple(labels), (splits[0], splits[-1])


def with_marker(t: np.ndarray, ys: list[np.ndarray], t_mark: float, lo: float, hi: float):
    """Insert a vertical line at t_mark: two samples (t_mark, lo) and (t_mark, hi) of an extra series."""
    if not (len(t) >= 2 and t[0] <= t_mark <= t[-1]):
        return t, [*ys, np.full(len(t), np.nan)]
    i = int(np.searchsorted(t, t_mark))
    t2 = np.insert(t, i, [t_mark, t_mark])
    out = [np.insert(y, i, [np.nan, np.nan]) for y in ys]
    mark = np.full(len(t2), np.nan)
    mark[i:i + 2] = (lo, hi)
    return t2, [*out, mark]


class Chart:
    """One uPlot chart whose y ticks are computed here (see the module docstring)."""

    def __init__(self, gui, title: str, height: int = 280):
        self.gui = gui
        self.handle = gui.add_uplot((np.zeros(2), np.zeros(2)), (up.Series(label="t"), up.Series(label="-")),
                                    title=title, height=height, legend=up.Legend(show=True, live=False),
                                    scales={"x": up.Scale(time=False, auto=True), "y": up.Scale(auto=True)})
        self._key: tuple | None = None

    def set(self, t: np.ndarray, ys: list[np.ndarray], series: list[up.Series], ticks, bands=None) -> None:
        splits, labels, rng = ticks
        key = (tuple((s.get("label"), s.get("stroke")) for s in series), splits, rng)
        data = (np.asarray(t, dtype=np.float64), *[np.asarray(y, dtype=np.float64) for y in ys])
        if key != self._key:  # series, ticks or range changed: the chart is rebuilt (rare)
            self._key = key
            self.handle.data = (np.zeros(2), *[np.zeros(2)] * len(series))
            self.handle.series = (up.Series(label="t"), *series)
            self.handle.scales = {"x": up.Scale(time=False, auto=True), "y": up.Scale(auto=False, range=rng)}
            self.handle.axes = (up.Axis(label="t [s]"), up.Axis(splits=splits, values=labels, size=64))
            self.handle.bands = bands
        self.handle.data = data


def _line(label: str, color: str, dash: tuple = (), width: float = 2.0) -> up.Series:
    s = up.Series(label=label, stroke=color, width=width, spanGaps=True, points=up.Series_Points(show=False))
    if dash:
        s["dash"] = dash
    return s


def _marker() -> up.Series:
    return up.Series(label="t_c", stroke="#888888", width=1.5, dash=(4.0, 4.0), points=up.Series_Points(show=False))


def dock_under_controls(gui, panel, width: int) -> None:
    """The control panel docked right at ``width`` px, ``panel`` (the chart tabs) below it: both labs' layout."""
    main = gui.main_panel
    main.dock_right()
    main.set_width(width)
    panel.dock_below(main)


class Plots:
    """The charts in a panel of tabs, docked under the control panel."""

    def __init__(self, server: viser.ViserServer, height: int = 280):
        gui = server.gui
        self.panel = gui.add_panel()
        with self.panel.add_tab("‖ε‖"):
            self.residual = Chart(gui, "residual ‖ε(t)‖ (log)", height)
        with self.panel.add_tab("‖p − w‖"):
            self.error = Chart(gui, "tracking error ‖p − w‖ [m] (log)", height)
        with self.panel.add_tab("lens: w − p"):
            self.axes = Chart(gui, "tracking error per axis, w − p (x solid, y dashed, z dotted)", height)
        with self.panel.add_tab("joints"):
            self.joints = Chart(gui, "joint angles", height)

    def dock(self, gui, width: int = 440) -> None:
        dock_under_controls(gui, self.panel, width)

    def update(self, view: dict, names: list[str], colors: list[str], t_c: float, joints: dict) -> None:
        """Redraw from a history view (decimated rows) for the runs named ``names``."""
        t = view["t"]
        if len(t) < 2:
            return
        for chart, key in ((self.residual, "residual"), (self.error, "error")):
            ys = [np.log10(positive(view[key][:, j])) for j in range(len(names))]
            finite = np.concatenate([y[np.isfinite(y)] for y in ys] + [np.array([np.nan])])
            ticks = decade_ticks(np.nanmin(finite), np.nanmax(finite)) if np.isfinite(finite).any() \
                else decade_ticks(-6, 0)
            tt, yy = with_marker(t, ys, t_c, *ticks[2])
            chart.set(tt, yy, [_line(n, c) for n, c in zip(names, colors, strict=True)] + [_marker()], ticks)
        e = view["w"][:, None, :] - view["p"]  # (K, R, 3)
        ys, series = [], []
        for j, (n, c) in enumerate(zip(names, colors, strict=True)):
            for a, axis in enumerate("xyz"):
                ys.append(symlog(e[:, j, a]))
                series.append(_line(f"{n} {axis}", c, _DASH[a], 1.6))
        big = np.nanmax(np.abs(e)) if np.isfinite(e).any() else 1e-6
        self.axes.set(t, ys, series, symlog_ticks(float(big)))
        self._joints(t, view["q"], joints)

    def _joints(self, t: np.ndarray, q_all: np.ndarray, j: dict) -> None:
        q = q_all[:, j["index"], :]
        nq = q.shape[1]
        names = [f"q{i + 1}" for i in range(nq)]
        series = [_line(n, JOINT_COLORS[i % len(JOINT_COLORS)], width=1.6) for i, n in enumerate(names)]
        title_model = j["model"]
        if j["mode"] == JOINT_MODES[1] or j.get("lower") is None:
            ys = [q[:, i] for i in range(nq)]
            lo, hi = float(np.nanmin(q)) - 0.1, float(np.nanmax(q)) + 0.1
            ticks_lo, ticks_hi = math.floor(lo * 2) / 2, math.ceil(hi * 2) / 2
            splits = tuple(np.arange(ticks_lo, ticks_hi + 1e-9, 0.5).round(2).tolist())
            self.joints.set(t, ys, series, (splits, tuple(f"{s:g}" for s in splits), (ticks_lo, ticks_hi)))
            self._title(f"joint angles q [rad] ({title_model})")
            return
        k1, k2 = j["kappa"]
        knots_y = np.array([-1.0, -k1, k2, 1.0])
        ys = []
        for i in range(nq):
            knots_x = np.array([j["lower"][i], j["xi1"][i], j["xi2"][i], j["upper"][i]])
            ys.append(np.interp(q[:, i], knots_x, knots_y, left=np.nan, right=np.nan))
        const = [np.full(len(t), v) for v in (1.0, k2, -k1, -1.0)]
        n0 = nq + 1  # index of the first constant series (0 is t)
        series += [_line("q⁺ limit", "#555555", width=1.2), _line("ξ₂ band", "#ffaa00", (5.0, 3.0), 1.2),
                   _line("ξ₁ band", "#ffaa00", (5.0, 3.0), 1.2), _line("q⁻ limit", "#555555", width=1.2)]
        bands = (up.Band(series=(n0, n0 + 1), fill="rgba(255,170,0,0.15)"),
                 up.Band(series=(n0 + 2, n0 + 3), fill="rgba(255,170,0,0.15)"))
        ticks = ((-1.0, -k1, 0.0, k2, 1.0), ("q⁻", "ξ₁", "0", "ξ₂", "q⁺"), (-1.08, 1.08))
        self.joints.set(t, ys + const, series, ticks, bands)
        self._title(f"joint angles scaled to their limits; amber: eq. (27) bands ({title_model})")

    def _title(self, title: str) -> None:
        if self.joints.handle.title != title:
            self.joints.handle.title = title
