"""The Lab's frames: the scene, labels, plots and readouts pushed in one ``server.atomic()`` batch.

A frame with nothing new is not sent. Plots are pushed at ``plot_hz`` and labels at ``label_hz``
(the scene at every frame).
"""

from __future__ import annotations

import numpy as np

from robots.loading import arm_key
from robots.pose import joint_limits, start_pose

from . import controls as C
from . import layout as L
from . import readouts
from .netparams import header_lines
from .plots import PLOT_POINTS, WINDOWS
from .scene import TRAIL_SEGMENTS, display_name, model_color


def push_notices(lab) -> None:
    """The warning line (compiling, session warning, the latest error), the Log, the refused-values note and
    the Play/Pause label, each written only when it changed: the arm lab's and the eq. (25) lab's alike."""
    s = lab.session
    warning = "  \n".join(w for w in (s.compiling, s.warning) if w)
    if lab.log.count:
        warning = (warning + "  \n" if warning else "") + f"⚠️ error (see Log): {lab.log.summaries(1)[0]}"
        if lab.log.count != lab._errors_seen:
            lab.md_log.content = "\n\n".join(lab.log.summaries(5))
    lab._errors_seen = lab.log.count
    if warning != lab.md_warning.content:
        lab.md_warning.content = warning
    ref = lab.controls.guard
    if ref.count:
        text = f"↩️ refused {ref.count} invalid value(s), reverted; latest: {ref.latest[-1]}"
        if text != lab.md_refused.content:
            lab.md_refused.content, lab.md_refused.visible = text, True
    label = "Pause" if s.playing else "Play"
    if lab.btn_play.label != label:
        lab.btn_play.label = label


class LabPush:
    """Mixin of :class:`app.lab.view.Lab`: ``push()`` and what it sends."""

    def _rebuild(self) -> None:
        s = self.session
        self._settings_seen = s.settings_id
        exp0 = s.runs[0].exp
        self.scene.rebuild(s.robot, s.models)
        self.scene.set_path(exp0.path.points(400), s.robot)
        if tuple(self.dd_joint_model.options) != tuple(s.models):
            self.dd_joint_model.options = tuple(s.models)
        self.controls.show_auto(s.config)
        self.netparams.show(s.runs)
        self.startpose.show(arm_key(s.config), exp0)
        self.stability.update(s.config, s.models[0])
        key = (s.robot.key or s.robot.name, tuple(s.models))
        if key != self._scene_key:  # a new set of arms: place them and frame the camera
            self._scene_key = key
            self._layout_dirty = True

    def push(self, force: bool = False, now: float | None = None) -> None:
        """Send one frame if anything changed since the last one."""
        s = self.session
        now = s.clock() if now is None else now
        if not s.runs:
            if self._preview is not None:
                self._push_preview()
            return
        with s.lock:
            fresh = s.settings_id != self._settings_seen
            if not (force or fresh or self._layout_dirty or self._view_dirty or s.version != self._pushed_version
                    or self.log.count != self._errors_seen):
                return
            self._pushed_version = s.version
            with self.server.atomic():
                if fresh:
                    self._rebuild()
                placed = self._layout_dirty
                if placed:
                    self._layout_dirty = False
                    self.scene.place(self.dd_layout.value)
                self._push_scene(now, force or fresh or placed or self._view_dirty)
                if placed:  # after the labels: the camera frames them too
                    self.scene.frame_camera()
                if force or fresh or self._view_dirty or now - self._last_plot >= 1.0 / self.plot_hz:
                    self._last_plot = now
                    self._push_plots()
                self._push_readouts()
            self._view_dirty = False
        self.pushes += 1

    def _push_preview(self) -> None:
        """Before the first runs exist (defer_runs): the arms at their start pose, the GUI and the
        status (the compile progress of a first start). Pure Pinocchio and numpy: nothing compiles."""
        (robot, (cfg, models)), s = self._preview, self.session
        key = ("preview", robot.name, tuple(models))
        if key == self._scene_key and s.version == self._pushed_version:
            return
        self._pushed_version = s.version
        with self.server.atomic():
            if key != self._scene_key:
                self._scene_key, self._layout_dirty = key, True  # the runs' rebuild frames the camera again
                try:
                    q0 = start_pose(cfg, robot, *joint_limits(cfg, robot, robot.model.nv))
                except ValueError:  # a setting the run will refuse (it says why)
                    q0 = robot.q_home
                self.scene.rebuild(robot, models)
                self.scene.place(self.dd_layout.value)
                none, nan3 = np.zeros((0, 3)), np.full(3, np.nan)
                for arm in self.scene.arms:
                    arm.show(q0, nan3, none, none, None, np.zeros(robot.nq, dtype=bool))
                self.scene.show_meshes()
                self.scene.frame_camera()
            status = f"**Starting** · {robot.name} ({robot.source}) · {cfg.path} · models: {', '.join(models)}"
            if status != self.md_status.content:
                self.md_status.content = status
            warning = "  \n".join(w for w in (s.compiling, s.warning) if w)
            if warning != self.md_warning.content:
                self.md_warning.content = warning
        self.pushes += 1

    def _trail_window(self) -> dict:
        s = self.session
        period = s.runs[0].exp.period
        return s.history.view(TRAIL_SEGMENTS, t_from=s.sim_time - period)

    def lens_gain(self, view: dict | None = None, j: int | None = None) -> float | None:
        """k of arm j's lens (j None: one k for every arm, from the largest error of all)."""
        view = self._trail_window() if view is None else view
        err = view["error"] if j is None else view["error"][:, j]
        big = float(np.nanmax(err)) if np.isfinite(err).any() else float("nan")
        size = self.scene.arms[0].lens.path_size if self.scene.arms and self.scene.arms[0].lens else 0.1
        return L.lens_gain(self.dd_lens.value, big, size)

    def _push_scene(self, now: float, labels_now: bool) -> None:
        s = self.session
        view = self._trail_window()
        overlay = self.dd_layout.value == "overlay"
        shared = self.lens_gain(view)
        labels = labels_now or now - self._last_label >= 1.0 / self.label_hz
        if labels:
            self._last_label = now
        for j, (arm, run) in enumerate(zip(self.scene.arms, s.runs, strict=True)):
            k = shared if overlay else self.lens_gain(view, j)
            arm.set_grey(not run.active)
            arm.show(run.exp.q, run.exp.w, view["p"][:, j], view["w"], k, readouts.in_band(run.exp))
            arm.show_plant(getattr(run.exp, "plant", None), run.exp.t)  # mujoco: the command a ghost, the spheres
            if labels and (j == 0 or not overlay):
                arm.set_label(readouts.label_lines(s.runs if overlay else [run], k))
        if labels:
            board = readouts.scoreboard_html(s.runs)
            if board != self.html_scores.content:
                self.html_scores.content = board
        self.scene.show_meshes()
        self.triads.update(self.scene.arms, s.runs)  # ours (issue 23)
        self.obstacles.push(now)

    def _push_plots(self) -> None:
        s = self.session
        t_from = s.sim_time - 2.0 if self.dd_window.value == WINDOWS[1] else None
        view = s.history.view(PLOT_POINTS, t_from=t_from)
        models = s.models
        jm = self.dd_joint_model.value if self.dd_joint_model.value in models else models[0]
        ji = models.index(jm)
        joints = {"index": ji, "model": display_name(jm), "mode": self.dd_joints.value,
                  **readouts.joint_bounds(s.runs[ji].exp)}
        self.plots.update(view, [display_name(m) for m in models],
                          ["#{:02x}{:02x}{:02x}".format(*model_color(m)) for m in models], s.config.t_c, joints)

    def _push_readouts(self) -> None:
        s = self.session
        c = s.config
        status = (f"**Run #{s.run_id}** · {s.robot.name} ({s.robot.source}) · {c.path} · "
                  f"models: {', '.join(s.models)}  \n" + C.status_line(c, self.specs))
        nets = header_lines(s.runs, self.netparams.shared, s.live_changes)
        if nets:
            status += "  \n" + "  \n".join(nets)
        if status != self.md_status.content:
            self.md_status.content = status
        push_notices(self)
        self.tx_time.value = f"{s.sim_time:.3f} / {c.duration:g}"
        self.tx_rate.value = f"{s.steps_rate:,.0f}"
        self.tx_rtf.value = f"{s.rtf:.3f}" + ("" if s.playing else " (paused)")
        table = readouts.runs_table(s.runs)
        if table != self.md_runs.content:
            self.md_runs.content = table

