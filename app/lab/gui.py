"""The Lab's GUI: the panel's folders and controls, built once, each widget next to its handler.

Callbacks only record what changed (``Lab.mark_dirty`` / ``Session.post``, or a view flag); the
loop thread applies (``app.lab.view.Lab.update``).
"""

from __future__ import annotations

import dataclasses

import viser

import solvers
from robots.control import ExperimentConfig
from robots.loading import arm_key

from . import controls as C
from . import layout as L
from .eq25_view import problem_dropdown
from .montecarlo_panel import MonteCarloPanel
from .netparams import NetParams, shared_names
from .panel_parts import build_groups_and_readouts, net_param_changed, zeta_rule
from .plots import JOINT_MODES, WINDOWS
from .scenario import ScenarioMenu
from .scene import display_name
from .session import SPEEDS
from .stability import StabilityPanel
from .startpose import StartPose
from .uploads import UPLOAD_OFF


class LabGui:
    """Mixin of :class:`app.lab.view.Lab`: builds the panel (``_build_gui``) and its handlers."""

    def _build_gui(self, cfg: ExperimentConfig, models: list[str], speed: str, loop: bool, layout: str,
                   lens: str) -> None:
        gui = self.server.gui
        gui.configure_theme(control_width="large", show_share_button=False)
        gui.add_markdown("**TVQP lab** · RNN kinematic control (paper §5)")
        self.md_status = gui.add_markdown("starting…")
        with gui.add_folder("Scoreboard"):
            self.html_scores = gui.add_html("")  # the runs by ‖p − w‖, in their colours (readouts.scoreboard_html)
        self.md_warning = gui.add_markdown("")
        self.md_refused = gui.add_markdown("", visible=False)  # values refused from a browser (reverted)
        self.controls = C.Controls(gui, self.specs, cfg, self.mark_dirty, auto_values={"zeta": zeta_rule})
        self.switch_to: str | None = None  # the Problem dropdown: "eq25" asks the loop for that page (eq25_switch)
        self.dd_problem = problem_dropdown(gui, "robot", self.controls.guard, self._pick_problem)
        with gui.add_folder("Run"):
            self.btn_play = gui.add_button("Pause")
            self.btn_reset = gui.add_button("Reset")
            self.btn_step = gui.add_button("Single step")
            self.btn_paper = gui.add_button("Paper preset (§5)", hint="every parameter back to its default")
            self.cb_loop = gui.add_checkbox("Loop", loop)
            self.dd_speed = gui.add_dropdown("Speed", tuple(SPEEDS), initial_value=speed)
            self.scenarios = ScenarioMenu(gui, self._on_scenario, lambda: self.controls.handles["robot"].value,
                                          self.controls.guard)
        with gui.add_folder("Experiment") as self.fd_experiment:
            self.controls.build(C.EXPERIMENT_GROUP)
            gui.add_markdown("Also run (same robot, path, noise):")
            self.cb_models = {m: gui.add_checkbox(display_name(m), m in models[1:], hint=solvers.MODELS[m].source)
                              for m in solvers.MODELS}  # live: plugins loaded before the lab
        self.netparams = NetParams(gui, self.controls.guard, shared_names(s.name for s in self.specs),
                                   self._on_net_param,
                                   {cfg.model: dict(cfg.model_args)} if cfg.model_args else None)
        self.startpose = StartPose(gui, self.controls.guard, self._on_start_pose)
        self._q0_arm = arm_key(cfg) if cfg.q0 is not None else None  # the arm a q0 was set for
        with gui.add_folder("View"):
            self.dd_layout = gui.add_dropdown("Layout", L.LAYOUTS, initial_value=layout,
                                              hint="row: each model its own arm; overlay: one base")
            self.dd_lens = gui.add_dropdown("Error lens k", L.LENS_CHOICES, initial_value=lens,
                                            hint="draws w + k(p − w) above each arm; auto: the largest "
                                                 "error as ~20 % of the path's size")
            self.dd_window = gui.add_dropdown("Plot window", WINDOWS, initial_value=WINDOWS[0])
            self.dd_joints = gui.add_dropdown("Joint plot", JOINT_MODES, initial_value=JOINT_MODES[0])
            self.dd_joint_model = gui.add_dropdown("Joints of", tuple(models), initial_value=models[0])
        build_groups_and_readouts(self, gui)
        self.stability = StabilityPanel(gui)
        with gui.add_folder("Export", expand_by_default=False):
            for kind, text in (("csv", "Download data (CSV)"), ("npz", "Download data (NPZ)"),
                               ("png", "Download figures (PNG)")):
                gui.add_button(text).on_click(lambda e, kind=kind: self._download(e.client, kind))
            self.btn_replay = gui.add_button("Record HTML replay (5 s)")
        self.montecarlo = MonteCarloPanel(gui, self._settings, self.controls.guard, on_error=self._show_error)
        with gui.add_folder("Log", expand_by_default=False):
            self.md_log = gui.add_markdown("no errors")
        with gui.add_folder("Your arm (ours)", expand_by_default=False):
            self.tx_ee = gui.add_text("EE frame", "", hint="the uploaded URDF's end-effector frame; empty: the "
                                                          "last link of its longest chain")
            self.up_urdf = gui.add_upload_button("Upload URDF (ours)", mime_type=".urdf,.xml",
                                                 hint="any fixed-base serial arm (robots.arms); a bad file "
                                                      "keeps the arm you had")
            self.btn_shipped = gui.add_button("Back to the shipped arm")
            self.md_arm = gui.add_markdown("")
            self.tx_arm_joints = gui.add_text("Arm joints", "", disabled=True,
                                              hint="the uploaded URDF's arm joints a,b,c, root to tip "
                                                   "(ExperimentConfig.arm_joints); empty: every non-fixed joint "
                                                   "root → EE frame")
            self.tx_locked = gui.add_text("Locked joints", "", disabled=True,
                                          hint="values of the joints that are not arm joints, name=value,… [rad or m] "
                                               "(ExperimentConfig.locked); empty: 0")
            self.up_path = gui.add_upload_button("Upload waypoints CSV (ours)", mime_type=".csv,text/csv",
                                                 hint="columns x,y,z or t,x,y,z [m, s]: a periodic cubic spline "
                                                      "(robots.waypoints), relative to the start pose")
            self.md_path = gui.add_markdown("")
        with gui.add_folder("Your network (ours)", expand_by_default=self.allow_upload_code):
            if self.allow_upload_code:
                self.up_net = gui.add_upload_button("Upload network (.py)", mime_type=".py,text/x-python",
                                                    hint="a network file as for --plugin (docs/MODELS.md): load "
                                                         "checks, then compiled and ẏ checked against numpy in "
                                                         "the stepping process; the same file again replaces it")
                self.up_net.on_upload(lambda e: self.upload_network(e.target.value.name, e.target.value.content))
            self.md_net = gui.add_markdown("" if self.allow_upload_code else UPLOAD_OFF)
        for cb in self.cb_models.values():
            cb.on_update(lambda _e: self.mark_dirty())
        guard = self.controls.guard  # every dropdown refuses an option it does not offer
        C.guard_dropdown(self.dd_layout, self._touch_layout, guard)
        for dd in (self.dd_lens, self.dd_window, self.dd_joints, self.dd_joint_model):
            C.guard_dropdown(dd, self._touch_view, guard)
        self.btn_play.on_click(lambda _e: self.session.post("toggle_play"))
        self.btn_reset.on_click(lambda _e: self.session.post("reset"))
        self.btn_step.on_click(lambda _e: self.session.post("single_step"))
        self.btn_paper.on_click(lambda _e: self._paper_preset())
        self.cb_loop.on_update(lambda _e: self.session.post("set_loop", bool(self.cb_loop.value)))
        C.guard_dropdown(self.dd_speed, lambda: self.session.post("set_speed", self.dd_speed.value), guard)
        self.btn_replay.on_click(lambda e: self.start_replay(e.client))
        self.up_urdf.on_upload(lambda e: self.upload_urdf(e.target.value.name, e.target.value.content,
                                                          self.tx_ee.value))
        self.btn_shipped.on_click(lambda _e: self.use_shipped_arm())
        self.tx_arm_joints.on_update(lambda _e: self._on_arm_text())
        self.tx_locked.on_update(lambda _e: self._on_arm_text())
        self.up_path.on_upload(lambda e: self.upload_waypoints(e.target.value.name, e.target.value.content))
        self._layout_dirty = True

    def _pick_problem(self, problem: str) -> None:
        if problem != "robot":
            self.switch_to = problem  # the loop (app.lab.eq25_switch) builds that page

    _on_net_param = net_param_changed

    def _paper_preset(self) -> None:
        """Every parameter back to its default: the controls', and the networks' own (app.lab.netparams)."""
        self.netparams.reset()
        self.controls.set_values(C.paper_preset(self.specs))

    def _on_start_pose(self, q0: str | None) -> None:
        """The start-pose sliders (app.lab.startpose) moved, or "Home pose" (None): a new run from there."""
        self.base_config = dataclasses.replace(self.base_config, q0=q0)
        self._q0_arm = self.startpose.arm if q0 is not None else None
        self.mark_dirty()

    def _on_arm_text(self) -> None:
        """An uploaded URDF's arm joints or locked joints typed: a new run with that arm (its home pose)."""
        if getattr(self, "_arm_text_echo", False) or self.base_config.urdf is None:
            return
        joints, locked = self.tx_arm_joints.value.strip(), self.tx_locked.value.strip()
        self.base_config = dataclasses.replace(self.base_config, arm_joints=joints or None, locked=locked or None,
                                               q0=None)
        self.mark_dirty()

    def _touch_view(self) -> None:
        self._view_dirty = True

    def _touch_layout(self) -> None:
        self._view_dirty = self._layout_dirty = True

    def _on_connect(self, client: viser.ClientHandle) -> None:
        self.clients_seen += 1

    def _on_scenario(self, values: dict | None) -> None:
        """A scenario picked (values of ExperimentConfig fields), or "none" (None): back to the CLI's."""
        base = self.cli_config if values is None else dataclasses.replace(self.cli_config, **values)
        self.base_config = base
        self.controls.set_values({s.name: getattr(base, s.name) for s in self.specs})

    def mark_dirty(self) -> None:
        session = getattr(self, "session", None)  # None while the GUI is being built
        if session is not None:
            session.mark_dirty()

