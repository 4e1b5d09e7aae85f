"""The browser lab: `python -m app` serves a viser page at http://127.0.0.1:8080.

A robot arm follows a target path (paper §5) while a recurrent network solves the kinematic-control
TVQP of eq. (26)–(27) on line; several networks can run side by side on the same robot, path and
noise. Everything an experiment needs is a field of ``robots.control.ExperimentConfig``; the GUI
controls and the CLI flags are generated from / checked against those fields (``GUI_FIELDS``).

Structure (so that the update logic runs without a browser or a thread):

* :class:`Lab` holds the state: the experiments, their bounded history, the scene and the GUI.
  ``Lab.update()`` steps the experiments (``Experiment.step_many``, the same stepping code as the
  headless command) and pushes one frame to the scene and the plots inside ``server.atomic()``.
* :class:`LabLoop` is the background thread that calls ``Lab.update()`` at ``push_hz`` (30 Hz).
  A frame with nothing new (paused, or every run stopped) is not sent, so an idle lab costs
  neither CPU nor browser redraws.

Pacing (choice): the solver is real-time paced with a speed factor (the "speed" dropdown: simulated
seconds per wall second; "max" = as fast as the CPU allows). Within each 1/push_hz frame the
solver gets at most ``step_budget`` of the frame's wall time (default 70 %); if it cannot keep up,
the real-time factor readout shows how far behind it is, while the push rate stays at push_hz.
All side-by-side runs advance in lockstep (the same simulated time).

GUI callbacks never touch the experiments: they only mark the settings dirty; the loop applies a
change at its next frame once the controls have been still for ``debounce`` seconds (slider spam
collapses into one restart). Invalid settings (a ValueError from ExperimentConfig/Experiment, e.g.
ζ ≤ Δ) show a warning and keep the previous run going; settings that run but are suspicious
(dt ≥ t_c for a model without t_c) run with a warning. Every tab sees the same run: the scene and
the GUI are server-global. Robots load offline-first (``TVQP_OFFLINE`` respected when set;
``--online`` tries robot_descriptions first), so the lab starts with no network.

Plots: ‖ε(t)‖ and ‖p − w‖ are drawn as log₁₀ values on a linear axis (uPlot's own log axis labels
ticks below 1e-3 as "0"); every series is decimated to PLOT_POINTS from a fixed-size History.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import math
import os
import signal
import sys
import threading
import time
import traceback
from pathlib import Path

import numpy as np
import viser

import solvers
from app.cli import add_config_flags, config_from_args
from robots.control import Experiment, ExperimentConfig
from robots.loading import ROBOTS, load_robot
from robots.paths import PATHS

from .lab_record import History, _positive
from .lab_scene import LabScene, model_color

STATIC_DIR = Path(__file__).resolve().parents[1] / "static"
REPLAY_DIR = STATIC_DIR / "replays"

# The models offered: the registry's order (the six networks of Table 1, then GNN, ZNN, qp).
LAB_MODELS: tuple[str, ...] = tuple(solvers.MODELS)
# ExperimentConfig fields that have a GUI control (checked against the dataclass at import).
GUI_FIELDS = ("robot", "path", "model", "alpha", "t_c", "gamma", "zeta", "euler_clamp", "noise",
              "noise_amplitude", "dt", "duration", "seed")
# Where the lab's start-up run differs from ExperimentConfig's defaults (the paper's §5 preset at
# dt = 1e-4): nothing; the exact QP runs beside the chosen model as a reference.
LAB_DEFAULTS: dict = {}
LAB_DEFAULT_ALSO = "qp"
SPEEDS: dict[str, float] = {"0.01×": 0.01, "0.1×": 0.1, "0.25×": 0.25, "1×": 1.0, "4×": 4.0,
                            "max": math.inf}
PLOT_POINTS = 600  # points per plotted series (decimated from the history)
EARLY_STEPS = 50  # sample every step for the first steps (the t_c = 0.01 s transient)

_missing = set(GUI_FIELDS) - {f.name for f in dataclasses.fields(ExperimentConfig)}
if _missing:  # pragma: no cover - a contract check against robots.control
    raise ImportError(f"app.lab GUI fields not in ExperimentConfig: {sorted(_missing)}")


def noise_bound(config: ExperimentConfig) -> float:
    """Δ of the configured noise (solvers.make_noise(...).bound)."""
    return float(solvers.make_noise(config.noise, config.noise_amplitude).bound)


def consistency_warnings(config: ExperimentConfig) -> list[str]:
    """Settings that run but are probably not what the user meant (shown in the GUI)."""
    out = []
    if config.dt >= config.t_c:
        out.append(f"dt = {config.dt:g} s ≥ t_c = {config.t_c:g} s: the predefined-time phase "
                   "has no Euler step before t_c.")
    elif config.t_c / config.dt < 5:
        out.append(f"only {config.t_c / config.dt:.0f} Euler steps before t_c.")
    delta = noise_bound(config)
    if config.zeta is not None and delta > 0 and config.zeta <= delta:
        out.append(f"ζ = {config.zeta:g} ≤ Δ = {delta:g}: the anti-noise models need ζ > Δ.")
    return out


class Run:
    """One model's experiment in the lab."""

    def __init__(self, experiment: Experiment):
        self.exp = experiment
        self.model = experiment.config.model
        self.error: str = ""  # an exception raised by step_many (shown; the run stops)

    @property
    def active(self) -> bool:
        return self.exp.status == "running" and not self.error

    @property
    def status(self) -> str:
        return "error" if self.error else self.exp.status


class Lab:
    """Lab state + GUI + scene; ``update()`` advances the runs and pushes one frame."""

    def __init__(self, server: viser.ViserServer, config: ExperimentConfig | None = None,
                 models: list[str] | None = None, *, speed: str = "1×", loop: bool = True,
                 playing: bool = True, push_hz: float = 30.0, step_budget: float = 0.7,
                 debounce: float = 0.25, history_capacity: int = 20000, offline: bool | None = True,
                 plots_expanded: bool = True):
        self.server = server
        self.loop_errors: list[str] = []  # exceptions caught by LabLoop (the last 20)
        self.base_config = config or ExperimentConfig()
        self.offline = offline
        self.push_hz = float(push_hz)
        self.step_budget = float(step_budget)
        self.debounce = float(debounce)
        self.history_capacity = int(history_capacity)
        self.lock = threading.RLock()
        self.playing = playing
        self.runs: list[Run] = []
        self.run_id = 0  # increments at every (re)start
        self.pushes = 0  # frames actually sent (a frame with nothing new is not sent)
        self.frames = 0  # update() calls
        self._version = 0  # bumped by every change worth showing
        self._pushed_version = -1
        self.clients_seen = 0
        self.total_steps = 0  # solver steps, summed over the side-by-side runs
        self.warning = ""
        self.history = History([], capacity=2)
        self._robots: dict[str, object] = {}
        self._robot = None
        self._scene_key: tuple | None = None
        self._dirty_at: float | None = None
        self._single_steps = 0
        self._last_update: float | None = None
        self._steps_rate = 0.0
        self._rtf = 0.0
        self._last_table = ""
        self._replay = None
        self._sample_every = 1
        self._stopped_at: float | None = None
        self.loop_hold = 2.0  # [s] of wall time the final state stays on screen before looping
        self._path_name: str | None = None
        self.last_replay: Path | None = None
        self.last_change: dict = {}

        self.scene = LabScene(server)
        self._plots_expanded = plots_expanded
        self._build_gui(self.base_config, models or [self.base_config.model], speed, loop)
        self.apply_settings(force=True)
        server.on_client_connect(self._on_connect)

    # ------------------------------------------------------------------ GUI

    def _build_gui(self, cfg: ExperimentConfig, models: list[str], speed: str, loop: bool) -> None:
        gui = self.server.gui
        gui.configure_theme(control_width="large")
        self.md_title = gui.add_markdown("**TVQP lab** · RNN kinematic control (paper §5)")
        self.md_status = gui.add_markdown("starting…")
        self.md_warning = gui.add_markdown("")

        with gui.add_folder("Run"):
            self.btn_play = gui.add_button("Pause" if self.playing else "Play", icon=None)
            self.btn_reset = gui.add_button("Reset")
            self.btn_step = gui.add_button("Single step")
            self.btn_paper = gui.add_button("Paper preset (§5)")
            self.cb_loop = gui.add_checkbox("Loop", loop)
            self.dd_speed = gui.add_dropdown("Speed", tuple(SPEEDS), initial_value=speed)
        with gui.add_folder("Experiment"):
            self.dd_robot = gui.add_dropdown("Robot", ROBOTS, initial_value=cfg.robot)
            self.dd_path = gui.add_dropdown("Path", PATHS, initial_value=cfg.path)
            self.dd_model = gui.add_dropdown("Model", LAB_MODELS, initial_value=cfg.model)
        with gui.add_folder("Plots", expand_by_default=self._plots_expanded):
            self.plot_res = self._add_log_plot("log₁₀ ‖ε(t)‖")
            self.plot_err = self._add_log_plot("log₁₀ tracking error ‖p − w‖ [m]")
            self.plot_q = gui.add_uplot(
                (np.zeros(2), *[np.zeros(2)] * 7),
                (viser.uplot.Series(label="t"),
                 *[viser.uplot.Series(label=f"q{i + 1}", stroke=_JOINT_COLORS[i], width=1.5)
                   for i in range(7)]),
                title="joint angles q [rad] (first model)", aspect=1.6,
                scales={"x": viser.uplot.Scale(time=False, auto=True)})
        with gui.add_folder("Readouts"):
            self.tx_time = gui.add_text("Sim time [s]", "0", disabled=True)
            self.tx_rate = gui.add_text("Solver steps/s", "0", disabled=True)
            self.tx_rtf = gui.add_text("Real-time factor", "0", disabled=True)
            self.tx_err = gui.add_text("‖p − w‖ [m]", "", disabled=True)
            self.tx_res = gui.add_text("‖ε‖", "", disabled=True)
            self.md_runs = gui.add_markdown("")
        with gui.add_folder("Side by side", expand_by_default=False):
            self.cb_ghosts = gui.add_checkbox("Show ghost arms", True,
                                              hint="translucent arms of the other models")
            gui.add_markdown("Also run (same robot, path, noise):")
            self.cb_models = {m: gui.add_checkbox(m, m in models[1:]) for m in LAB_MODELS}
        with gui.add_folder("Parameters", expand_by_default=True):
            self.sl_alpha = gui.add_slider("α", min(0.05, cfg.alpha), 1.0, 0.05, cfg.alpha)
            self.nb_tc = gui.add_number("t_c [s]", cfg.t_c, min=1e-9, step=1e-4)
            self.nb_gamma = gui.add_number("γ", cfg.gamma, min=1e-12, step=0.1)
            self.cb_zeta_rule = gui.add_checkbox("ζ = 5Δ (paper rule)", cfg.zeta is None)
            self.cb_clamp = gui.add_checkbox(
                "Euler clamp (ours)", cfg.euler_clamp,
                hint="NOT in the paper: overshoot-free Euler step of the ZNN activations "
                     "(solvers.params euler_clamp). Off = the literal model.")
            self.nb_zeta = gui.add_number("ζ", 10.0 if cfg.zeta is None else cfg.zeta, min=0.0,
                                          step=0.1, disabled=cfg.zeta is None)
            self.dd_noise = gui.add_dropdown("Noise", solvers.NOISE_KINDS, initial_value=cfg.noise)
            self.nb_amp = gui.add_number("Noise amplitude", cfg.noise_amplitude, min=0.0, step=0.1)
            self.nb_dt = gui.add_number("dt [s]", cfg.dt, min=1e-9, step=1e-5)
            self.nb_duration = gui.add_number("Duration [s]", cfg.duration, min=1e-6, step=0.5)
            self.nb_seed = gui.add_number("Seed", cfg.seed, min=0, step=1)
        with gui.add_folder("Export", expand_by_default=False):
            self.btn_csv = gui.add_button("Download data (CSV)")
            self.btn_npz = gui.add_button("Download data (NPZ)")
            self.btn_png = gui.add_button("Download figures (PNG)")
            self.btn_replay = gui.add_button("Record HTML replay (5 s)")

        for handle in (self.dd_robot, self.dd_path, self.dd_model, self.sl_alpha, self.nb_tc,
                       self.nb_gamma, self.nb_zeta, self.dd_noise, self.nb_amp, self.nb_dt,
                       self.nb_duration, self.nb_seed, self.cb_clamp, *self.cb_models.values()):
            handle.on_update(lambda _e: self.mark_dirty())
        self.cb_zeta_rule.on_update(self._on_zeta_rule)
        self.cb_ghosts.on_update(lambda _e: self._show_ghosts())
        self.btn_play.on_click(lambda _e: self.toggle_play())
        self.btn_reset.on_click(lambda _e: self.reset())
        self.btn_step.on_click(lambda _e: self.single_step())
        self.btn_paper.on_click(lambda _e: self.paper_preset())
        self.btn_csv.on_click(lambda e: self._download(e.client, "csv"))
        self.btn_npz.on_click(lambda e: self._download(e.client, "npz"))
        self.btn_png.on_click(lambda e: self._download(e.client, "png"))
        self.btn_replay.on_click(lambda e: self.start_replay(e.client))

    def _add_log_plot(self, title: str):
        # A log scale drawn as log10(value) on a linear axis: uPlot's own log axis (distr=3) labels
        # ticks below 1e-3 as "0" and its tick formatter cannot be replaced from Python.
        return self.server.gui.add_uplot(
            (np.zeros(2), np.zeros(2)), (viser.uplot.Series(label="t"), viser.uplot.Series(label="-")),
            title=title, aspect=1.6,
            scales={"x": viser.uplot.Scale(time=False, auto=True),
                    "y": viser.uplot.Scale(auto=True)})

    def _series(self) -> tuple:
        return (viser.uplot.Series(label="t"),
                *[viser.uplot.Series(label=r.model, stroke=_css(model_color(r.model)), width=2)
                  for r in self.runs])

    def _show_ghosts(self) -> None:
        with self.lock:
            for arm in self.scene.arms[1:]:
                arm.urdf.show_visual = bool(self.cb_ghosts.value)

    def _on_zeta_rule(self, _event=None) -> None:
        self.nb_zeta.disabled = self.cb_zeta_rule.value
        self.mark_dirty()

    def _on_connect(self, client: viser.ClientHandle) -> None:
        """A new tab: it sees the server-global scene and GUI; the initial camera frames the workspace."""
        self.clients_seen += 1

    # ------------------------------------------------------------ actions

    def mark_dirty(self) -> None:
        """A control changed: restart once the controls have been still for `debounce` s."""
        self._dirty_at = time.monotonic()

    def toggle_play(self) -> None:
        with self.lock:
            self.playing = not self.playing
            self._version += 1
            self.btn_play.label = "Pause" if self.playing else "Play"
            self._last_update = None

    def reset(self) -> None:
        with self.lock:
            for r in self.runs:
                r.exp.reset()
                r.error = ""
            self._clear_traces()
            self.run_id += 1

    def single_step(self) -> None:
        with self.lock:
            if self.playing:
                self.toggle_play()
            self._single_steps += 1

    def paper_preset(self) -> None:
        """§5's settings (the ExperimentConfig defaults) for the current robot, path and model."""
        p = ExperimentConfig(robot=self.dd_robot.value, path=self.dd_path.value,
                             model=self.dd_model.value)
        with self.server.atomic():
            self.sl_alpha.value = p.alpha
            self.nb_tc.value = p.t_c
            self.nb_gamma.value = p.gamma
            self.cb_zeta_rule.value = p.zeta is None
            self.nb_zeta.disabled = p.zeta is None
            self.cb_clamp.value = p.euler_clamp
            self.dd_noise.value = p.noise
            self.nb_amp.value = p.noise_amplitude
            self.nb_dt.value = p.dt
            self.nb_duration.value = p.duration
            self.nb_seed.value = p.seed
        self.mark_dirty()

    def gui_config(self) -> ExperimentConfig:
        """The ExperimentConfig the controls describe (other fields from the CLI's base config)."""
        rule = bool(self.cb_zeta_rule.value)
        values = dict(robot=self.dd_robot.value, path=self.dd_path.value, model=self.dd_model.value,
                      alpha=float(self.sl_alpha.value), t_c=float(self.nb_tc.value),
                      gamma=float(self.nb_gamma.value),
                      zeta=None if rule else float(self.nb_zeta.value),
                      euler_clamp=bool(self.cb_clamp.value), noise=self.dd_noise.value,
                      noise_amplitude=float(self.nb_amp.value), dt=float(self.nb_dt.value),
                      duration=float(self.nb_duration.value), seed=int(self.nb_seed.value))
        assert set(values) == set(GUI_FIELDS)
        return dataclasses.replace(self.base_config, **values)

    def selected_models(self) -> list[str]:
        first = self.dd_model.value
        return [first] + [m for m, cb in self.cb_models.items() if cb.value and m != first]

    def _get_robot(self, name: str):
        if name not in self._robots:
            self._robots[name] = load_robot(name, offline=self.offline)
        return self._robots[name]

    def apply_settings(self, force: bool = False) -> bool:
        """(Re)start the runs from the controls. On a bad setting: warn, keep the old runs."""
        with self.lock:
            self._dirty_at = None
            try:
                cfg = self.gui_config()
                models = self.selected_models()
                if self.runs and not force and cfg == self.config and models == [r.model for r in self.runs]:
                    return True  # an echo of a programmatic control update: nothing changed
                if self.runs:  # what changed (kept for the status line and for debugging)
                    self.last_change = {k: v for k, v in dataclasses.asdict(cfg).items()
                                        if v != getattr(self.config, k)}
                    if models != [r.model for r in self.runs]:
                        self.last_change["models"] = models
                notes = consistency_warnings(cfg)
                if cfg.zeta is None:  # show the rule's value ζ = 5Δ
                    rule = round(solvers.ModelParams().zeta_factor * noise_bound(cfg), 6)
                    if self.nb_zeta.value != rule:
                        self.nb_zeta.value = rule
                robot = self._get_robot(cfg.robot)
                exps = [Experiment(dataclasses.replace(cfg, model=m), robot=robot) for m in models]
            except (ValueError, TypeError) as exc:
                self._set_warning(f"⚠️ **Not applied** — {exc}. "
                                  + ("Keeping the previous run." if self.runs else "Paused."))
                if not self.runs:
                    self.playing = False
                    self.btn_play.label = "Play"
                return False
            except Exception as exc:  # e.g. a robot that cannot be loaded
                self._set_warning(f"⚠️ **Not applied** — {type(exc).__name__}: {exc}")
                return False
            self._set_warning(" ".join(f"⚠️ {n}" for n in notes))
            self.runs = [Run(e) for e in exps]
            self._robot = robot
            self.config = cfg
            self._sample_every = max(1, int(round(0.01 / cfg.dt)))  # ~100 samples per sim second
            key = (cfg.robot, tuple(models))
            new_path = self._scene_key is None or key != self._scene_key or cfg.path != self._path_name
            with self.server.atomic():
                if key != self._scene_key:
                    self.scene.rebuild(robot, models)
                    self._show_ghosts()
                    self.history = History(models, nq=len(robot.q_home),
                                           capacity=self.history_capacity)
                    series = self._series()
                    empty = (np.zeros(2), *[np.zeros(2)] * len(models))
                    for plot in (self.plot_res, self.plot_err):  # series and data change together
                        plot.data = empty
                        plot.series = series
                if new_path:
                    pts = self._path_points(exps[0])
                    self.scene.set_path(pts)
                    if self._scene_key is not None and key[0] != self._scene_key[0]:
                        self.scene.frame_clients(pts)
            self._scene_key = key
            self._path_name = cfg.path
            self._clear_traces()
            self.run_id += 1
            self._last_update = None
            return True

    def _path_points(self, exp: Experiment) -> np.ndarray:
        path = getattr(exp, "path", None)
        if path is not None and hasattr(path, "points"):
            return path.points(400)
        from robots.paths import make_path  # the same path the experiment follows
        c = exp.config
        return make_path(c.path, exp.robot.fk(exp.robot.q_home), c.duration, c.heart_scale).points(400)

    def _clear_traces(self) -> None:
        self._version += 1
        self._stopped_at = None
        self.history.clear()
        for arm in self.scene.arms:
            arm.trail.clear()
        self._record()

    def _set_warning(self, text: str) -> None:
        self.warning = text
        self.md_warning.content = text

    # ------------------------------------------------------------ stepping

    @property
    def sim_time(self) -> float:
        """Simulated time of the lab: the furthest run (all active runs are in lockstep)."""
        return max((r.exp.t for r in self.runs), default=0.0)

    def _record(self) -> None:
        """Append one history row (all runs at the same simulated time) and extend the trails."""
        self._version += 1
        if not self.runs or all(r.exp.k == 0 for r in self.runs):
            return  # nothing to plot before the first step (ε is first evaluated by a step)
        live = [r for r in self.runs if r.active]
        r0 = (live[0] if live else self.runs[0]).exp
        nan3 = np.full(3, np.nan)
        res, err, qs, ps = [], [], [], []
        for run in self.runs:
            e = run.exp
            alive = run.active or e.status in ("done", "limit")
            res.append(float(e.residual) if alive else np.nan)
            err.append(float(np.linalg.norm(e.tracking_error)) if alive else np.nan)
            qs.append(np.asarray(e.q, dtype=float))
            ps.append(np.asarray(e.p, dtype=float) if alive else nan3)
        self.history.append(self.sim_time, np.asarray(r0.w, dtype=float), res, err, qs, ps)
        for arm, run in zip(self.scene.arms, self.runs):
            if run.active:
                arm.trail.append(np.asarray(run.exp.p, dtype=float))

    def _step_all(self, n: int) -> int:
        """Advance every active run by n steps (lockstep). Returns steps taken by the first active."""
        taken = 0
        for run in self.runs:
            if not run.active:
                continue
            try:
                k = run.exp.step_many(n)
            except Exception as exc:  # never let one model take the lab down
                run.error = f"{type(exc).__name__}: {exc}"
                k = 0
            taken = max(taken, int(k))
            self.total_steps += int(k)
        return taken

    def advance(self, wall_dt: float, budget_s: float) -> int:
        """Step the runs for (speed × wall_dt) simulated seconds, within budget_s of wall time."""
        if not self.runs:
            return 0
        dt = self.config.dt
        speed = SPEEDS.get(self.dd_speed.value, 1.0)
        target = math.inf if math.isinf(speed) else speed * wall_dt / dt
        if self._single_steps:
            target, self._single_steps = self._single_steps, 0
        t0 = time.perf_counter()
        done_steps = 0
        while done_steps < target and any(r.active for r in self.runs):
            k = max(r.exp.k for r in self.runs if r.active)
            n = 1 if k < EARLY_STEPS else self._sample_every - (k % self._sample_every)
            n = int(max(1, min(n, target - done_steps) if not math.isinf(target) else n))
            taken = self._step_all(n)
            if taken == 0:
                self._record()
                break
            done_steps += taken
            self._record()
            if time.perf_counter() - t0 > budget_s:
                break
        return done_steps

    def update(self, now: float | None = None) -> None:
        """One frame: apply pending settings, step the runs, push scene + plots + readouts."""
        now = time.monotonic() if now is None else now
        self.frames += 1
        if self._dirty_at is not None and now - self._dirty_at >= self.debounce:
            self.apply_settings()
        with self.lock:
            wall_dt = 0.0 if self._last_update is None else min(now - self._last_update, 0.1)
            self._last_update = now
            if self.runs and (self.playing or self._single_steps):
                sim0, total0 = self.sim_time, self.total_steps
                self.advance(wall_dt if self.playing else 0.0, self.step_budget / self.push_hz)
                if wall_dt > 0:
                    a = min(1.0, wall_dt / 1.0)  # ~1 s exponential smoothing
                    self._steps_rate += a * ((self.total_steps - total0) / wall_dt - self._steps_rate)
                    self._rtf += a * ((self.sim_time - sim0) / wall_dt - self._rtf)
                if self.runs and not any(r.active for r in self.runs):
                    # all stopped: hold the final state for `loop_hold` s, then loop (if enabled)
                    self._stopped_at = now if self._stopped_at is None else self._stopped_at
                if (self._stopped_at is not None and self.cb_loop.value
                        and now - self._stopped_at >= self.loop_hold):
                    self._stopped_at = None
                    for r in self.runs:
                        r.exp.reset()
                        r.error = ""
                    self._clear_traces()
                    self.run_id += 1
            self.push()
            if self._replay is not None:
                self._replay_frame()

    # ------------------------------------------------------------ push

    def push(self, force: bool = False) -> None:
        """Send one frame (batched with server.atomic()) if anything changed since the last one."""
        if not self.runs or (self._version == self._pushed_version and not force):
            return
        self._pushed_version = self._version
        view = self.history.view(PLOT_POINTS)
        with self.server.atomic():
            r0 = self.runs[0].exp
            if np.all(np.isfinite(r0.w)):
                self.scene.target.position = tuple(float(x) for x in r0.w)
            for arm, run in zip(self.scene.arms, self.runs):
                arm.show(np.asarray(run.exp.q, dtype=float), np.asarray(run.exp.p, dtype=float))
            t = view["t"]
            if len(t) >= 2:
                self.plot_res.data = (t, *[np.log10(_positive(view["residual"][:, j]))
                                           for j in range(len(self.runs))])
                self.plot_err.data = (t, *[np.log10(_positive(view["error"][:, j]))
                                           for j in range(len(self.runs))])
                q = view["q"][:, 0, :]
                self.plot_q.data = (t, *[q[:, i] for i in range(q.shape[1])])
            self.tx_time.value = f"{self.sim_time:.3f} / {self.config.duration:g}"
            self.tx_rate.value = f"{self._steps_rate:,.0f}"
            self.tx_rtf.value = f"{self._rtf:.3f}" + ("" if self.playing else " (paused)")
            self.tx_err.value = f"{np.linalg.norm(r0.tracking_error):.3e}"
            self.tx_res.value = f"{float(r0.residual):.3e}"
            self._push_tables()
        self.pushes += 1

    def _push_tables(self) -> None:
        c = self.config
        zeta = "5Δ" if c.zeta is None else f"{c.zeta:g}"
        status = (f"**Run #{self.run_id}** · {self._robot.name} ({self._robot.source}) · {c.path} · "
                  f"models: {', '.join(r.model for r in self.runs)}  \n"
                  f"α={c.alpha:g} · t_c={c.t_c:g} · γ={c.gamma:g} · ζ={zeta} · "
                  f"noise={c.noise}×{c.noise_amplitude:g} · dt={c.dt:g} · seed={c.seed}"
                  + (" · **Euler clamp on (ours, not the paper)**" if c.euler_clamp else " · literal (paper)"))
        rows = ["| model | status | t [s] | ‖p−w‖ | ‖ε‖ |", "|---|---|---|---|---|"]
        for r in self.runs:
            e = r.exp
            msg = r.error or getattr(e, "message", "") or ""
            st = r.status + (f" — {msg}" if msg and r.status != "running" else "")
            rows.append(f"| {r.model} | {st} | {e.t:.3f} | "
                        f"{np.linalg.norm(e.tracking_error):.2e} | {float(e.residual):.2e} |")
        table = "\n".join(rows)
        if status != self.md_status.content:
            self.md_status.content = status
        if table != self._last_table:
            self._last_table = table
            self.md_runs.content = table

    # ------------------------------------------------------------ export

    def _describe(self) -> str:
        c = self.config
        return (f"TVQP lab run #{self.run_id}: robot={c.robot} ({self._robot.source}) path={c.path} "
                f"models={','.join(r.model for r in self.runs)} alpha={c.alpha} t_c={c.t_c} "
                f"gamma={c.gamma} zeta={c.zeta} euler_clamp={c.euler_clamp} noise={c.noise} amplitude={c.noise_amplitude} "
                f"dt={c.dt} duration={c.duration} seed={c.seed}")

    def export(self, kind: str) -> tuple[str, bytes]:
        """(filename, content) of the current run's data ("csv", "npz") or figures ("png")."""
        with self.lock:
            hist = copy.deepcopy(self.history)
            desc = self._describe()
            colors = {r.model: model_color(r.model) for r in self.runs}
            stem = f"tvqp-{self.config.robot}-{self.config.path}-run{self.run_id}"
        if kind == "csv":
            return stem + ".csv", hist.to_csv(desc)
        if kind == "npz":
            return stem + ".npz", hist.to_npz(description=desc)
        if kind == "png":
            return stem + ".png", hist.figure_png(colors, title=desc)
        raise ValueError(f"export kind must be one of csv, npz, png; got {kind!r}")

    def _download(self, client: viser.ClientHandle | None, kind: str) -> None:
        try:
            name, content = self.export(kind)
            if client is not None:
                client.send_file_download(name, content)
        except Exception as exc:  # a client gone mid-download must not break the lab
            self._set_warning(f"⚠️ export failed: {type(exc).__name__}: {exc}")

    def start_replay(self, client: viser.ClientHandle | None = None, seconds: float = 5.0) -> None:
        """Record the next `seconds` of pushed frames into a self-contained HTML replay."""
        with self.lock:
            if self._replay is not None:
                return
            self._replay = {"serializer": self.server.get_scene_serializer(), "client": client,
                            "frames": max(1, int(seconds * self.push_hz)), "last": time.monotonic()}
            self.btn_replay.disabled = True

    def _replay_frame(self) -> None:
        rec = self._replay
        now = time.monotonic()
        rec["serializer"].insert_sleep(max(0.0, now - rec["last"]))
        rec["last"] = now
        rec["frames"] -= 1
        if rec["frames"] > 0:
            return
        self._replay = None
        self.btn_replay.disabled = False
        try:
            html = rec["serializer"].as_html()
            REPLAY_DIR.mkdir(parents=True, exist_ok=True)
            name = f"replay-{time.strftime('%Y%m%d-%H%M%S')}-run{self.run_id}.html"
            (REPLAY_DIR / name).write_text(html, encoding="utf-8")
            self.last_replay = REPLAY_DIR / name
            client = rec["client"]
            if client is not None and client.client_id in self.server.get_clients():
                client.send_file_download(name, html.encode())
        except Exception as exc:
            self._set_warning(f"⚠️ replay failed: {type(exc).__name__}: {exc}")


_JOINT_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2")


def _css(rgb: tuple[int, int, int]) -> str:
    return "#%02x%02x%02x" % rgb


class LabLoop(threading.Thread):
    """Calls Lab.update() at lab.push_hz until stop() (daemon thread)."""

    def __init__(self, lab: Lab):
        super().__init__(name="tvqp-lab-loop", daemon=True)
        self.lab = lab
        self._stop_event = threading.Event()

    def run(self) -> None:
        period = 1.0 / self.lab.push_hz
        next_t = time.monotonic()
        while not self._stop_event.is_set():
            try:
                self.lab.update()
            except Exception as exc:  # keep serving; show what happened
                traceback.print_exc()
                self.lab.loop_errors.append(f"{type(exc).__name__}: {exc}")
                del self.lab.loop_errors[:-20]  # bounded
                try:
                    self.lab._set_warning(f"⚠️ internal error: {type(exc).__name__}: {exc}")
                except Exception:
                    pass
            next_t += period
            delay = next_t - time.monotonic()
            if delay < 0:
                next_t = time.monotonic()
                delay = 0.0
            self._stop_event.wait(delay)

    def stop(self) -> None:
        self._stop_event.set()


# ---------------------------------------------------------------- CLI


def build_parser() -> argparse.ArgumentParser:
    """Server flags plus one flag per ExperimentConfig field (generated from the dataclass)."""
    ap = argparse.ArgumentParser(prog="python -m app", description=__doc__.split("\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8080)
    ap.add_argument("--also", default=LAB_DEFAULT_ALSO,
                    help="comma-separated models to run side by side ('' for none)")
    ap.add_argument("--speed", default="1×", choices=tuple(SPEEDS) + ("1x",),
                    help="simulated seconds per wall second")
    ap.add_argument("--no-loop", action="store_true", help="stop at the end instead of looping")
    ap.add_argument("--paused", action="store_true", help="start paused")
    ap.add_argument("--online", action="store_true",
                    help="try robot_descriptions online first (default: offline sources, unless "
                         "env TVQP_OFFLINE says otherwise)")
    ap.add_argument("--offline", action="store_true", help="offline robot sources only")
    add_config_flags(ap.add_argument_group("experiment (robots.control.ExperimentConfig)"),
                     dataclasses.replace(ExperimentConfig(), **LAB_DEFAULTS), skip=("offline",))
    return ap


def make_lab(server: viser.ViserServer, args: argparse.Namespace, config: ExperimentConfig) -> Lab:
    if args.offline:
        offline: bool | None = True
    elif args.online:
        offline = False
    else:  # respect TVQP_OFFLINE when set; otherwise offline-first (works with no network)
        offline = None if os.environ.get("TVQP_OFFLINE") is not None else True
    also = [m.strip() for m in args.also.split(",") if m.strip()]
    bad = [m for m in [config.model, *also] if m not in LAB_MODELS]
    if bad:
        raise ValueError(f"model must be one of {', '.join(LAB_MODELS)}; got {bad}")
    speed = "1×" if args.speed == "1x" else args.speed
    return Lab(server, config, [config.model, *also], speed=speed, loop=not args.no_loop,
               playing=not args.paused, offline=offline)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        config = config_from_args(args, skip=("offline",)).validate()
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    server = viser.ViserServer(host=args.host, port=args.port, verbose=False)
    try:
        lab = make_lab(server, args, config)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        server.stop()
        return 2
    loop = LabLoop(lab)
    loop.start()
    if threading.current_thread() is threading.main_thread():  # SIGTERM: the same clean stop
        signal.signal(signal.SIGTERM, lambda *_: loop.stop())
    print(f"TVQP lab serving at http://{args.host}:{server.get_port()}  (Ctrl+C to stop)", flush=True)
    try:
        while loop.is_alive():
            loop.join(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        loop.stop()
        loop.join(2.0)
        server.stop()
    return 0
