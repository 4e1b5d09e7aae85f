"""The eq. (25) page: the paper's §4 numerical example live in the browser (no robot).

``python -m app --problem eq25``, or the "Problem" dropdown of the robot page (``app.lab.eq25_switch``).
The networks of the page step on eq. (25) in lock-step (``app.lab.eq25_runs``, paced by
``app.lab.eq25_session``); the charts are the paper's Figs. 1–2 live (``app.lab.eq25_plots``). The
controls are the robot page's where they apply, generated from the same ExperimentConfig fields
(:data:`app.lab.eq25_runs.EQ25_FIELDS`: the network, Δt, T, integrator, γ, t_c, α, ζ, the Euler
clamp, noise and amplitude, seed) and guarded the same way; every network of the registry (plugins
included) has its checkbox. The Monte-Carlo folder (``app.lab.montecarlo_panel``) sweeps the page's
settings over N seeds.

The same loop contract as :class:`app.lab.view.Lab`: callbacks only mark the settings dirty or post
a command; :meth:`Eq25Lab.update` (the loop thread) advances the session unless its stepping thread
does, then pushes one frame if anything changed.
"""

from __future__ import annotations

import time

import numpy as np
import viser

import solvers
from robots.control import ExperimentConfig

from . import controls as C
from .eq25_plots import Eq25Plots
from .eq25_runs import EQ25_FIELDS, PAPER_S4
from .eq25_session import Eq25Session
from .errors import ErrorLog
from .montecarlo_panel import MonteCarloPanel
from .netparams import NetParams, header_lines, shared_names
from .panel_parts import build_groups_and_readouts, net_param_changed, zeta_rule
from .push import push_notices
from .readouts import display_name, model_color
from .session import SPEEDS

PROBLEM_OPTIONS = {"robot": "robot (§5)", "eq25": "eq. (25) (§4)"}  # the Problem dropdown: value → text
PLOT_POINTS = 400  # per series and chart (decimated history rows)
HEADER = "**TVQP lab** · the paper's eq. (25): the §4 numerical example, live (no robot)"


def problem_dropdown(gui, problem: str, guard: C.Guard, on_pick) -> object:
    """The "Problem" dropdown of both pages; ``on_pick(value)`` with "robot" or "eq25"."""
    dd = gui.add_dropdown("Problem", tuple(PROBLEM_OPTIONS.values()), initial_value=PROBLEM_OPTIONS[problem],
                          hint="robot: a §5 arm follows a path; eq. (25): the §4 numerical example (no robot)")
    texts = {v: k for k, v in PROBLEM_OPTIONS.items()}
    C.guard_dropdown(dd, lambda: on_pick(texts[dd.value]), guard)
    return dd


class Eq25Lab:
    """The eq. (25) page around an :class:`Eq25Session` (see the module docstring)."""

    problem = "eq25"
    stepping_process = False  # the §4 runs step in the lab process (app.lab.worker.Worker(process=False))

    def __init__(self, server: viser.ViserServer, config: ExperimentConfig | None = None,
                 models: list[str] | None = None, *, speed: str = "1×", loop: bool = True, playing: bool = True,
                 push_hz: float = 30.0, plot_hz: float = 4.0, label_hz: float = 8.0, debounce: float = 0.25,
                 history_capacity: int = 20000,
                 clock=time.monotonic, montecarlo=None):
        self.server = server
        self.base_config = config if config is not None else ExperimentConfig(problem="eq25", **PAPER_S4)
        models = list(models or [self.base_config.model])
        # the loop runs at push_hz (commands, the switch); the readouts go out at label_hz and the charts
        # at plot_hz (choice: a browser with software WebGL keeps up; the robot page: 10 Hz charts)
        self.push_hz, self.plot_hz, self.label_hz = float(push_hz), float(plot_hz), float(label_hz)
        self.log = ErrorLog()
        self.specs = [s for s in C.control_specs() if s.name in EQ25_FIELDS]
        self.switch_to: str | None = None  # "robot" once the Problem dropdown asks for the robot page
        self.pushes = 0
        self._pushed_version = -1
        self._settings_seen = -1
        self._last_plot = self._last_label = -np.inf
        self._errors_seen = 0
        self._build_gui(self.base_config, models, speed, loop, montecarlo)
        self.plots = Eq25Plots(server)
        self.plots.dock(server.gui)
        self.session = Eq25Session(self._settings, clock=clock, speed=speed, loop=loop, playing=playing,
                                   debounce=debounce, frame_hz=push_hz, history_capacity=history_capacity,
                                   log=self.log)
        self.session.args_source = self.netparams.all_args
        self.session.apply_settings(force=True)
        self.push(force=True)

    # ------------------------------------------------------------------ GUI
    def _build_gui(self, cfg: ExperimentConfig, models: list[str], speed: str, loop: bool, montecarlo) -> None:
        gui = self.server.gui
        gui.configure_theme(control_width="large", show_share_button=False)
        self.md_header = gui.add_markdown(HEADER)
        self.md_status = gui.add_markdown("starting…")
        self.md_warning = gui.add_markdown("")
        self.md_refused = gui.add_markdown("", visible=False)
        self.controls = C.Controls(gui, self.specs, cfg, self.mark_dirty, auto_values={"zeta": zeta_rule})
        guard = self.controls.guard
        self.dd_problem = problem_dropdown(gui, "eq25", guard, self._pick_problem)
        with gui.add_folder("Run"):
            self.btn_play = gui.add_button("Pause")
            self.btn_reset = gui.add_button("Reset")
            self.btn_step = gui.add_button("Single step")
            self.btn_paper = gui.add_button("Paper preset (§4)", hint="γ = 2, t_c = 1 s, α = 0.5, ζ = 5Δ, Δt = 1e-3 s, "
                                            "T = 10 s, δ = 0.2 cos t (the others: noise none / white 0.5)")
            self.cb_loop = gui.add_checkbox("Loop", loop)
            self.dd_speed = gui.add_dropdown("Speed", tuple(SPEEDS), initial_value=speed)
        with gui.add_folder("Networks"):
            self.controls.build(C.EXPERIMENT_GROUP)
            gui.add_markdown("Also run (same eq. (25), noise and seed):")
            self.cb_models = {m: gui.add_checkbox(display_name(m), m in models[1:], hint=solvers.MODELS[m].source)
                              for m in solvers.MODELS}
        self.netparams = NetParams(gui, guard, shared_names(s.name for s in self.specs), self._on_net_param,
                                   {cfg.model: dict(cfg.model_args)} if cfg.model_args else None)
        build_groups_and_readouts(self, gui)
        self.montecarlo = MonteCarloPanel(gui, self._settings, guard, montecarlo, self._show_error, expand=True)
        with gui.add_folder("Log", expand_by_default=False):
            self.md_log = gui.add_markdown("no errors")
        for cb in self.cb_models.values():
            cb.on_update(lambda _e: self.mark_dirty())
        self.btn_play.on_click(lambda _e: self.session.post("toggle_play"))
        self.btn_reset.on_click(lambda _e: self.session.post("reset"))
        self.btn_step.on_click(lambda _e: self.session.post("single_step"))
        self.btn_paper.on_click(lambda _e: self.controls.set_values(PAPER_S4))
        self.cb_loop.on_update(lambda _e: self.session.post("set_loop", bool(self.cb_loop.value)))
        C.guard_dropdown(self.dd_speed, lambda: self.session.post("set_speed", self.dd_speed.value), guard)

    _on_net_param = net_param_changed

    def _pick_problem(self, problem: str) -> None:
        if problem != "eq25":
            self.switch_to = problem  # the loop (app.lab.eq25_switch) builds the robot page

    def mark_dirty(self) -> None:
        session = getattr(self, "session", None)
        if session is not None:
            session.mark_dirty()

    def _settings(self) -> tuple[ExperimentConfig, list[str]]:
        cfg = self.controls.config(self.base_config)
        first = cfg.model
        return cfg, [first] + [m for m, cb in self.cb_models.items() if cb.value and m != first]

    def settings(self) -> tuple[ExperimentConfig, list[str]]:
        """The page's settings now (what a switch to the robot page carries over)."""
        return self._settings()

    @property
    def config(self) -> ExperimentConfig | None:
        return self.session.config

    @property
    def sim_time(self) -> float:
        return self.session.sim_time

    def close(self) -> None:
        """The page is left (a switch): a running Monte-Carlo is cancelled."""
        self.montecarlo.mc.cancel()

    def _show_error(self, where: str, exc: BaseException) -> None:
        self.log.error(where, exc)

    # ------------------------------------------------------------------ frames
    def update(self, now: float | None = None) -> None:
        now = self.session.clock() if now is None else now
        if not self.session.worker_running:
            self.session.advance(now)
        self.push(now=now)

    def push(self, force: bool = False, now: float | None = None) -> None:
        s = self.session
        now = s.clock() if now is None else now
        self.montecarlo.refresh()
        if s.runs is None:
            self._push_status()
            return
        fresh = s.settings_id != self._settings_seen
        if not (force or fresh or s.version != self._pushed_version or self.log.count != self._errors_seen):
            return
        if not (force or fresh or now - self._last_label >= 1.0 / self.label_hz):
            return
        self._last_label = now
        self._pushed_version, self._settings_seen = s.version, s.settings_id
        with self.server.atomic():
            if force or fresh or now - self._last_plot >= 1.0 / self.plot_hz:
                self._last_plot = now
                with s.lock:
                    view = s.runs.history.view(PLOT_POINTS)
                    models, t_c = list(s.runs.models), s.config.t_c
                self.plots.update(view, [display_name(m) for m in models],
                                  ["#{:02x}{:02x}{:02x}".format(*model_color(m)) for m in models], t_c)
                table = runs_table(s.runs.rows())
                if table != self.md_runs.content:
                    self.md_runs.content = table
            if fresh:
                self.netparams.show(s.runs.runs)
            self._push_status()
        self.pushes += 1

    def _push_status(self) -> None:
        s = self.session
        c = s.config
        if c is not None:
            nets = header_lines(s.runs.runs, self.netparams.shared, s.live_changes) if s.runs else []
            status = (f"**Run #{s.run_id}** · eq. (25) · models: {', '.join(s.models)}  \n"
                      + C.status_line(c, self.specs) + "".join(f"  \n{line}" for line in nets))
            if status != self.md_status.content:
                self.md_status.content = status
        push_notices(self)
        if c is None:
            return
        self.tx_time.value = f"{s.sim_time:.3f} / {c.duration:g}"
        self.tx_rate.value = f"{s.steps_rate:,.0f}"
        self.tx_rtf.value = f"{s.rtf:.3f}" + ("" if s.playing else " (paused)")


def runs_table(rows: list[dict]) -> str:
    """The networks now: status, ‖ε‖, max |x − x*|, and the median ‖ε‖ after t_c so far."""
    out = ["| network | status | ‖ε‖ | max ‖x − x*‖∞ | median ‖ε‖ after t_c |", "|---|---|---|---|---|"]
    for r in rows:
        st = r["status"] + (f": {r['message'][:60]}" if r["status"] not in ("running", "done") else "")
        out.append(f"| {display_name(r['model'])} | {st.replace('|', '/')} | {r['residual']:.2e} | {r['error']:.2e} | "
                   f"{r['median_residual_after_tc']:.2e} |")
    return "\n".join(out)
