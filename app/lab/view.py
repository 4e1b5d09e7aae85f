"""The lab's page: the GUI, the scene, the plots and the readouts around a :class:`Session`.

GUI callbacks only record what changed (``Session.mark_dirty`` / ``Session.post``, or a view flag);
``Lab.update()`` (the loop thread, ``app.lab.server.LabLoop``) lets the session apply and step,
then pushes one frame — scene, labels, plots, readouts — in one ``server.atomic()`` batch. A frame
with nothing new is not sent. Plots are pushed at ``plot_hz`` and labels at ``label_hz`` (the scene
at every frame).
"""

from __future__ import annotations

import dataclasses
import threading
import time
from pathlib import Path

import numpy as np
import viser

import solvers
from robots.control import ExperimentConfig
from robots.loading import arm_key

from . import controls as C
from . import memory, readouts, replay
from .downloads import LabDownloads
from .errors import ErrorLog
from .gui import LabGui
from .obstacle_panel import ObstaclePanel
from .plots import Plots
from .push import LabPush
from .scene import LabScene
from .session import Session
from .triads import Triads
from .uploads import LabUploads

REPLAY_DIR = Path("out") / "replays"  # under the working directory (as the studies' and sweeps' out/)
LAB_MODELS: tuple[str, ...] = tuple(solvers.MODELS)  # the registry's order at import (the lab reads it live)
REPLAYS_KEPT = 10  # replay files kept in REPLAY_DIR (the oldest are removed)


class Lab(LabGui, LabUploads, LabPush, LabDownloads):
    """The page around a session; ``update()`` advances the session and pushes one frame.

    Its parts live by concept: the panel (``app.lab.gui``), uploads (``app.lab.uploads``), the
    frames pushed (``app.lab.push``), downloads and replays (``app.lab.downloads``).
    """

    def __init__(self, server: viser.ViserServer, config: ExperimentConfig | None = None,
                 models: list[str] | None = None, *, speed: str = "1×", loop: bool = True, playing: bool = True,
                 push_hz: float = 30.0, plot_hz: float = 10.0, label_hz: float = 5.0, step_budget: float = 0.7,
                 debounce: float = 0.25, history_capacity: int = 20000, offline: bool | None = True,
                 layout: str | None = None, lens: str = "auto", clock=time.monotonic,
                 background_load: bool = True, loader=None, defer_runs: bool = False,
                 allow_upload_code: bool = False):
        """``defer_runs``: build the runs at the session's first frame instead of here (``python -m
        app``: the stepping child compiles their kernels first, while the page shows the arms at
        their start pose and the compile progress; see :meth:`_push_preview`). ``allow_upload_code``:
        the "Upload network" button (code that runs on this server; ``--allow-upload-code``)."""
        self.allow_upload_code = bool(allow_upload_code)
        self._upload_seen = 0
        self.server = server
        self.base_config = self.cli_config = config or ExperimentConfig()
        models = list(models or [self.base_config.model])
        self.push_hz, self.plot_hz, self.label_hz = float(push_hz), float(plot_hz), float(label_hz)
        self.log = ErrorLog()
        self.specs = C.control_specs()
        self.clients_seen = 0
        self.pushes = 0
        self.last_replay: Path | None = None
        self._pushed_version = -1
        self._settings_seen = -1
        self._view_dirty = True
        self._replay: replay.Replay | None = None
        self._replay_request: list = []  # at most one: a click while one is queued or recording is dropped
        self._replay_run = 0
        self._downloads: set[tuple] = set()  # (client id, kind) being prepared: a click meanwhile is dropped
        self._downloads_lock = threading.Lock()
        self.dropped_clicks = 0
        self._last_plot = self._last_label = -np.inf
        self._errors_seen = 0
        self._scene_key: tuple | None = None
        self.scene = LabScene(server)
        self._build_gui(self.base_config, models, speed, loop, layout or "row", lens)
        self.plots = Plots(server)
        self.plots.dock(server.gui)
        self.obstacles = ObstaclePanel(self)  # ours (issue 23): spheres, gizmos, clearance
        self.triads = Triads(server)
        self.session = Session(self._settings, clock=clock, offline=offline, speed=speed, loop=loop,
                               playing=playing, debounce=debounce, frame_hz=push_hz, step_budget=step_budget,
                               history_capacity=history_capacity, background_load=background_load,
                               log=self.log, loader=loader)
        self.session.args_source = self.netparams.all_args  # the networks' own parameters (netparams)
        self.session.background_load = False  # the first robot: nothing to keep going meanwhile
        self._preview: tuple | None = None
        if defer_runs:  # building an Experiment may compile kernels: the page comes first
            self._preview = (self.session._get_robot(self.base_config), self._settings())
            self.session.mark_dirty()
            self.session._dirty_at = -np.inf  # apply at the first frame (no debounce)
        else:
            self.session.apply_settings(force=True)
        self.session.background_load = background_load
        server.on_client_connect(self._on_connect)
        self.push(force=True)

    # ------------------------------------------------------------------ settings
    def _settings(self) -> tuple[ExperimentConfig, list[str]]:
        """What the controls describe (called by the session when it applies)."""
        cfg = self.obstacles.config(self.controls.config(self.base_config))
        if cfg.q0 is not None and self._q0_arm is not None and arm_key(cfg) != self._q0_arm:
            cfg = dataclasses.replace(cfg, q0=None)  # a pose is kept for its own arm only (app.lab.startpose)
        first = cfg.model
        return cfg, [first] + [m for m, cb in self.cb_models.items() if cb.value and m != first]

    # convenience for tests and the CLI (alike by shape: each property forwards one Session attribute)
    @property
    def runs(self):
        return self.session.runs

    @property
    def config(self) -> ExperimentConfig:
        return self.session.config

    @property
    def playing(self) -> bool:
        return self.session.playing

    @property
    def sim_time(self) -> float:
        return self.session.sim_time

    @property
    def run_id(self) -> int:
        return self.session.run_id

    @property
    def warning(self) -> str:
        return self.session.warning

    def toggle_play(self) -> None:
        self.session.post("toggle_play")

    # ------------------------------------------------------------------ frames
    def update(self, now: float | None = None) -> None:
        """One frame: the session applies and steps (unless its stepping thread does), then the frame is pushed."""
        now = self.session.clock() if now is None else now
        if not self.session.worker_running:  # else the session's own thread steps (Session.start_worker)
            self.session.advance(now)
        if self._replay is not None:
            self._replay.advance()  # the replay time up to this frame, before its messages
        if self.session.upload_id != self._upload_seen:
            self._finish_upload()
        self.push(now=now)
        self.montecarlo.refresh()  # the Monte-Carlo folder (app.lab.montecarlo_panel)
        if self._replay_request and self._replay is None:
            self._replay = replay.Replay(self.server, int(5 * self.push_hz), self._replay_request.pop(0),
                                         clock=self.session.clock, plots=self._replay_plots())
            self._replay_run = self.session.run_id
            self.btn_replay.disabled = True
        if self._replay is not None:
            s = self.session
            with s.lock:  # the rows since the last frame, the runs' states (a restart ends the recording)
                restarted = s.run_id != self._replay_run
                rows = s.history.view(t_from=self._replay.plots.last_t) if self._replay.plots else None
                statuses = [readouts.run_state(r) for r in s.runs]
            if restarted or self._replay.frame(s.sim_time, rows, statuses):
                rec, self._replay = self._replay, None
                self.btn_replay.disabled = False
                try:
                    self.last_replay = rec.save(REPLAY_DIR, self._replay_run)
                    kept = sorted(REPLAY_DIR.glob("replay-*.html"), key=lambda f: f.stat().st_mtime)
                    for old in kept[:-REPLAYS_KEPT]:
                        old.unlink(missing_ok=True)
                except OSError as exc:
                    self._show_error("replay", exc)
                del rec
                memory.trim()  # the recording and its HTML were tens of MB

