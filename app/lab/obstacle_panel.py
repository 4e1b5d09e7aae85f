"""The lab's obstacle panel and scene (ours, issue 23): spheres with gizmos, add / remove, clearance.

* Scene: each obstacle is a translucent red sphere. On the first arm it hangs under a viser
  transform gizmo (``/obstacles/a0/o{k}``, translation only): dragging it moves the sphere live
  (``app.lab.obstacles``: the runs get the new spheres and the drag's velocity). The other arms of
  the row layout show copies (they share the obstacle set, each in its own base frame).
* Panel "Obstacles (ours)": a radius for the next sphere, "Add obstacle", a dropdown and "Remove
  obstacle" (both restart the runs: the TVQP's rows change), the clearance readout per model (coal
  on the URDF's collision meshes, now and the smallest since the run's start, with the nearest
  link), and why a run cannot keep its clearance (``why_infeasible``).
* Tab "clearance" of the plots: each model's clearance over simulated time, with d_s.

Threads: gizmo callbacks (viser's thread) only write the :class:`~app.lab.obstacles.ObstacleSet`;
:meth:`ObstaclePanel.push` (the push thread, inside the frame's batch) draws, settles, and queues
the runs' update on the session (``Session.post("set_obstacles", set)``), which the stepping
thread applies before its next steps.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from robots.obstacles import parse_obstacles

from .obstacles import ObstacleSet, clearances, place_new, why_infeasible
from .plots import Chart, _line
from .readouts import display_name, model_color

OBSTACLE_COLOR = (220, 60, 60)
OBSTACLE_OPACITY = 0.4
READOUT_HZ = 5.0  # clearance readout and plot samples per wall second
PLOT_CAPACITY = 3000


class ObstaclePanel:
    def __init__(self, lab):
        self.lab = lab
        server = self.server = lab.server
        gui = server.gui
        self.set = ObstacleSet.from_text(lab.base_config.obstacles)
        self._built: tuple = ()
        self._roots: list = []
        self._balls: list[list] = []  # per arm: per obstacle (holder, ball)
        self._run_id = -1
        self._last_t = 0.0
        self._last_readout = -math.inf
        self._readout_version = -1
        self.note = ""  # why the runs did not take a drag (Session.set_obstacles)
        self.history_t: list[float] = []
        self.history_d: list[list[float]] = []
        self.minimum: list[float] = []
        self.last: list[tuple[float, str, int]] = []
        with gui.add_folder("Obstacles (ours)"):
            gui.add_markdown("Spheres the arm keeps `safety_distance` from. Drag a gizmo: the runs see the "
                             "sphere move (and its velocity). Add / remove restart the runs.")
            self.num_radius = gui.add_number("New radius [m]", 0.05, min=0.01, max=0.3, step=0.01)
            self.btn_add = gui.add_button("Add obstacle")
            self.dd_pick = gui.add_dropdown("Obstacle", ("none",), initial_value="none")
            self.btn_remove = gui.add_button("Remove obstacle")
            self.md_clearance = gui.add_markdown("no obstacles")
        with lab.plots.panel.add_tab("clearance"):
            self.chart = Chart(gui, "clearance to the obstacles [m] (coal, URDF collision meshes)")
        self.btn_add.on_click(lambda _e: self._add_clicked())
        self.btn_remove.on_click(lambda _e: self.remove())
        self._sync_dropdown()

    # ------------------------------------------------------------ GUI thread
    def _add_clicked(self) -> None:
        """The button: a refused add (the set is full, no room beside the path) is a refused value, not an error."""
        try:
            self.add()
        except ValueError as exc:
            guard = self.lab.controls.guard
            with guard.lock:
                guard._refuse(f"Add obstacle: {exc}")
            self.lab.mark_dirty()

    def add(self, center=None) -> int:
        """Add a sphere (beside the target path unless ``center`` is given); the runs restart."""
        s = self.lab.session
        r = float(self.num_radius.value) if math.isfinite(float(self.num_radius.value)) else 0.05
        r = min(max(r, 0.01), 0.3)
        if center is None:
            pts = s.runs[0].exp.path.points(200) if s.runs else np.zeros((0, 3))
            center = place_new(pts, *self.set.snapshot(s.sim_time), r)
        k = self.set.add(center, r)
        self._sync_dropdown(k)
        self.lab._view_dirty = True  # drawn at the next frame, even while paused
        self.lab.mark_dirty()
        return k

    def remove(self, index: int | None = None) -> None:
        if index is None:
            pick = self.dd_pick.value
            if not pick.isdigit():
                return
            index = int(pick) - 1
        if not 0 <= index < len(self.set):
            return
        self.set.remove(index)
        self._sync_dropdown()
        self.lab._view_dirty = True
        self.lab.mark_dirty()

    def _sync_dropdown(self, pick: int | None = None) -> None:
        opts = tuple(str(i + 1) for i in range(len(self.set))) or ("none",)
        if tuple(self.dd_pick.options) != opts:
            self.dd_pick.options = opts
        self.dd_pick.value = opts[-1] if pick is None else str(pick + 1)

    def _on_drag(self, k: int, handle) -> None:
        self.set.move(k, np.asarray(handle.position, dtype=float), self.lab.session.sim_time)
        self.lab._view_dirty = True  # the readout follows the drag, even while paused

    # ------------------------------------------------------------ settings (the session's source)
    def config(self, cfg):
        """``cfg`` with the set's spheres in its ``obstacles`` field (module docstring of app.lab.obstacles)."""
        text = self.set.text(self._last_t)
        return cfg if text == cfg.obstacles else dataclasses.replace(cfg, obstacles=text)

    # ------------------------------------------------------------ the push thread
    def _rebuild(self, n_arms: int) -> None:
        sc = self.server.scene
        for root in self._roots:
            root.remove()
        self._roots, self._balls = [], []
        pos0, radii = self.set.snapshot(self._last_t)
        m = len(radii)
        for j in range(n_arms):
            root = sc.add_frame(f"/obstacles/a{j}", show_axes=False)
            balls = []
            for k in range(m):
                name = f"/obstacles/a{j}/o{k + 1}"
                if j == 0:
                    holder = sc.add_transform_controls(name, scale=max(0.12, 2.2 * radii[k]), disable_rotations=True,
                                                       position=tuple(pos0[k]))
                    holder.on_update(lambda _e, k=k, h=holder: self._on_drag(k, h))
                else:
                    holder = sc.add_frame(name, show_axes=False, position=tuple(pos0[k]))
                ball = sc.add_icosphere(f"{name}/ball", radius=float(radii[k]), color=OBSTACLE_COLOR,
                                        opacity=OBSTACLE_OPACITY, subdivisions=3, cast_shadow=False)
                balls.append((holder, ball))
            self._roots.append(root)
            self._balls.append(balls)
        self._built = (self.set.count_version, n_arms)

    def push(self, now: float) -> None:
        """Draw the obstacles, settle drags, queue the runs' update, refresh the readout (module docstring)."""
        lab, s = self.lab, self.lab.session
        arms = lab.scene.arms
        t = s.sim_time
        if s.run_id != self._run_id:  # a restart (new settings, reset, loop): the spheres where they were
            self.set.restarted(self._last_t)  # (the runs' c₀ from now on; queued to them below)
            self._run_id = s.run_id
            self.history_t, self.history_d, self.minimum = [], [], []
        self._last_t = t
        if self._built != (self.set.count_version, len(arms)):
            self._rebuild(len(arms))
        overlay = lab.dd_layout.value == "overlay"
        pos, radii = self.set.snapshot(t)
        dragging = [ob.dragged and np.any(ob.v != 0.0) for ob in self.set.items]
        for j, (root, balls) in enumerate(zip(self._roots, self._balls, strict=True)):
            base = tuple(float(x) for x in arms[j].root.position) if j < len(arms) else (0.0, 0.0, 0.0)
            if tuple(root.position) != base:
                root.position = base
            if j > 0 and root.visible == overlay:
                root.visible = not overlay
            for k, (holder, _ball) in enumerate(balls):
                if k >= len(pos) or (j == 0 and k < len(dragging) and dragging[k]):
                    continue  # the user holds this gizmo
                p = tuple(float(x) for x in pos[k])
                if tuple(holder.position) != p:
                    holder.position = p
        self.set.settle(t)
        if self.set.move_version != self.set.applied_move and not self.set.pending and s.runs:
            self.set.pending = True
            s.post("set_obstacles", self.set)
        if now - self._last_readout >= 1.0 / READOUT_HZ or self.set.move_version != self._readout_version:
            self._last_readout = now  # (a drag: at once, as no other frame may come while paused or stopped)
            self._readout(t, pos, radii)

    def _readout(self, t: float, pos: np.ndarray, radii: np.ndarray) -> None:
        s = self.lab.session
        self._readout_version = self.set.move_version
        if not len(radii) or not s.runs:
            text = "no obstacles — **Add obstacle** puts one beside the path"
            if self.md_clearance.content != text:
                self.md_clearance.content = text
            return
        self.last = clearances(s.robot, [r.exp.q for r in s.runs], pos, radii)
        vals = [c[0] for c in self.last]
        if len(self.minimum) != len(vals):
            self.minimum = [math.inf] * len(vals)
        self.minimum = [min(m, v) if math.isfinite(v) else m for m, v in zip(self.minimum, vals, strict=True)]
        ds = float(s.config.safety_distance)
        lines = [f"**Clearance** (coal, collision meshes; d_s = {ds * 1e3:g} mm)"]
        for run, (d, link, ob), lo in zip(s.runs, self.last, self.minimum, strict=True):
            mark = " (overlap)" if d < 0 else (" (< d_s)" if d < ds else "")
            lines.append(f"- {display_name(run.model)}: **{d * 1e3:.1f} mm**{mark} now ({link} ↔ obstacle {ob}), "
                         f"min {lo * 1e3:.1f} mm")
        why = why_infeasible(s.runs[0].exp.path.points(400), pos, radii, ds, s.config.task)
        if len(parse_obstacles(s.runs[0].exp.config.obstacles)) != len(radii):
            lines.append("⚠️ the runs do not have these obstacles (see the warning above): shown, not avoided")
        for extra in (why, self.note or getattr(s, "obstacle_note", "")):
            if extra:
                lines.append(extra)
        text = "  \n".join(lines)
        if self.md_clearance.content != text:
            self.md_clearance.content = text
        self._plot(t, vals, ds)

    def _plot(self, t: float, vals: list[float], ds: float) -> None:
        s = self.lab.session
        if self.history_t and t <= self.history_t[-1]:
            return
        self.history_t.append(t)
        self.history_d.append(vals)
        if len(self.history_t) > PLOT_CAPACITY:
            self.history_t, self.history_d = self.history_t[-PLOT_CAPACITY:], self.history_d[-PLOT_CAPACITY:]
        if len(self.history_t) < 2:
            return
        T = np.array(self.history_t)
        D = np.array(self.history_d, dtype=float).reshape(len(T), -1)
        names = [display_name(m) for m in s.models][:D.shape[1]]
        colors = ["#{:02x}{:02x}{:02x}".format(*model_color(m)) for m in s.models][:D.shape[1]]
        ys = [D[:, j] for j in range(D.shape[1])] + [np.full(len(T), ds)]
        series = [_line(n, c) for n, c in zip(names, colors, strict=True)] + [_line("d_s", "#888888", (4.0, 4.0), 1.5)]
        finite = D[np.isfinite(D)]
        lo = min(0.0, float(finite.min())) if finite.size else 0.0
        hi = max(ds, float(finite.max())) if finite.size else 0.1
        step = _nice((hi - lo) / 5)
        a, b = math.floor(lo / step) * step, math.ceil(hi / step) * step
        splits = tuple(float(x) for x in np.arange(a, b + step / 2, step).round(6))
        self.chart.set(T, ys, series, (splits, tuple(f"{x * 1e3:g} mm" for x in splits), (a, b)))


def _nice(x: float) -> float:
    if not (x > 0 and math.isfinite(x)):
        return 0.01
    e = 10.0 ** math.floor(math.log10(x))
    return next(m * e for m in (1, 2, 5, 10) if m * e >= x)
