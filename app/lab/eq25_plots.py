"""The eq. (25) page's charts (uPlot, one tab each): the paper's Figs. 1–2, live.

x₁(t) and x₂(t) of every network against the exact x*(t) (daqp; dashed black), on the study's fixed
range [−1.6, 1.6] (``app.study_tvqp.plot_figures``); ‖ε(t)‖ per network and max_i |x_i − x*_i| on
log axes (decade ticks, ``app.lab.plots``). Every chart has the t_c marker (dashed grey).
"""

from __future__ import annotations

import numpy as np
import viser

from .history import positive
from .plots import Chart, _line, _marker, decade_ticks, dock_under_controls, with_marker

STATE_TICKS = ((-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5), ("−1.5", "−1", "−0.5", "0", "0.5", "1", "1.5"), (-1.6, 1.6))


class Eq25Plots:
    """Four tabs: x₁, x₂ (with x*), ‖ε‖ and |x − x*| (log)."""

    # (its tabs are alike Plots' by shape: each tab is a declaration, its own chart and title)
    def __init__(self, server: viser.ViserServer, height: int = 300):
        gui = server.gui
        self.panel = gui.add_panel()
        with self.panel.add_tab("x₁(t)"):
            self.x1 = Chart(gui, "x₁(t) and the exact x₁*(t) (daqp, dashed) — cf. Fig. 1", height)
        with self.panel.add_tab("x₂(t)"):
            self.x2 = Chart(gui, "x₂(t) and the exact x₂*(t) (daqp, dashed) — cf. Fig. 1", height)
        with self.panel.add_tab("‖ε‖"):
            self.residual = Chart(gui, "residual ‖ε(t)‖₂ (log) — cf. Fig. 2", height)
        with self.panel.add_tab("|x − x*|"):
            self.error = Chart(gui, "max_i |x_i − x*_i| (log)", height)

    def dock(self, gui, width: int = 620) -> None:
        dock_under_controls(gui, self.panel, width)

    def update(self, view: dict, names: list[str], colors: list[str], t_c: float) -> None:
        """Redraw from a history view (``Eq25Runs.history``: q = x per run, w[:, :2] = x*)."""
        t = view["t"]
        if len(t) < 2:
            return
        for i, chart in enumerate((self.x1, self.x2)):
            ys = [view["q"][:, j, i] for j in range(len(names))] + [view["w"][:, i]]
            series = [_line(n, c) for n, c in zip(names, colors, strict=True)]
            series += [_line(f"x{'₁₂'[i]}* (daqp)", "#000000", (6.0, 4.0), 1.6), _marker()]
            tt, yy = with_marker(t, ys, t_c, -1.6, 1.6)
            chart.set(tt, yy, series, STATE_TICKS)
        for chart, key in ((self.residual, "residual"), (self.error, "error")):
            ys = [np.log10(positive(view[key][:, j])) for j in range(len(names))]
            finite = np.concatenate([y[np.isfinite(y)] for y in ys] + [np.array([np.nan])])
            ticks = (decade_ticks(np.nanmin(finite), np.nanmax(finite)) if np.isfinite(finite).any()
                     else decade_ticks(-6, 0))
            tt, yy = with_marker(t, ys, t_c, *ticks[2])
            chart.set(tt, yy, [_line(n, c) for n, c in zip(names, colors, strict=True)] + [_marker()], ticks)
