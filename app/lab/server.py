"""The lab's entry point (``python -m app``): flags, the background loop, the viser server.

:class:`LabLoop` calls ``Lab.update()`` at ``push_hz``; it is the lab's outermost boundary: an
exception there is logged with its traceback (stderr and the page's Log), shown in the page, and
the loop goes on, so the server never dies from a GUI action.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import signal
import sys
import threading
import time

import viser

import solvers
from app.cli import (
    add_config_flags,
    add_plugin_flag,
    add_set_flag,
    apply_assignments,
    config_from_args,
    preload_plugins,
    prog_name,
)
from robots.control import ExperimentConfig
from solvers.plugins import PluginError

from .layout import LAYOUTS, LENS_CHOICES
from .memory import limit_malloc_arenas
from .session import SPEEDS, startup_log
from .view import Lab
from .worker import Worker

# Where the lab's start-up run differs from ExperimentConfig's defaults (the paper's §5 preset at
# dt = 1e-4): nothing; the exact QP runs beside the chosen model as a reference.
LAB_DEFAULTS: dict = {}
LAB_DEFAULT_ALSO = "qp"
class LabLoop(threading.Thread):
    """Calls Lab.update() at lab.push_hz until stop() (daemon thread).

    ``threaded`` (default): the session steps in a thread of its own and its runs in a child
    process (``app.lab.worker.Worker``), started and stopped with this loop, so this thread only
    pushes and the solver has a core of its own.
    """

    def __init__(self, lab: Lab, threaded: bool = True, remote=None):
        super().__init__(name="tvqp-lab-loop", daemon=True)
        self.lab = lab
        self.threaded = threaded
        self.remote = remote  # a stepping process started earlier (main()), for the Worker
        self._stop_event = threading.Event()

    @property
    def loop_errors(self) -> list[str]:
        return [e.summary for e in self.lab.log.entries if e.where == "loop"]

    def run(self) -> None:
        worker = Worker(self.lab.session, remote=self.remote) if self.threaded else None
        if worker is None and self.remote is not None:
            self.remote.close()
        if worker is not None:
            worker.start()
        try:
            self._push_loop()
        finally:
            if worker is not None:
                worker.stop()

    def _push_loop(self) -> None:
        period = 1.0 / self.lab.push_hz
        next_t = time.monotonic()
        while not self._stop_event.is_set():
            try:
                self.lab.update()
            except Exception as exc:  # noqa: BLE001 - the lab's outermost loop: logged with traceback, shown, goes on
                self.lab._show_error("loop", exc)
            next_t += period
            delay = next_t - time.monotonic()
            if delay < 0:
                next_t = time.monotonic()
                delay = 0.0
            self._stop_event.wait(delay)

    def stop(self) -> None:
        self._stop_event.set()


def build_parser() -> argparse.ArgumentParser:
    """Server flags plus one flag per ExperimentConfig field (generated from the dataclass)."""
    ap = argparse.ArgumentParser(prog=prog_name("python -m app"), description="The TVQP browser lab (viser).",
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--host", default="127.0.0.1",
                    help="the address the lab listens on; 0.0.0.0 makes it reachable from other machines")
    ap.add_argument("--allow-upload-code", action="store_true",
                    help="show the 'Upload network (.py)' button: an uploaded file is Python code that runs "
                         "in this lab's processes (docs/WORKBENCH.md); off by default")
    ap.add_argument("--port", type=int, default=8080)
    ap.add_argument("--also", default=LAB_DEFAULT_ALSO,
                    help="comma-separated models to run side by side ('' for none)")
    ap.add_argument("--layout", default="row", choices=LAYOUTS, help="row: one arm per model; overlay: one base")
    ap.add_argument("--lens", default="auto", choices=LENS_CHOICES, help="error lens gain k")
    ap.add_argument("--speed", default="1×", choices=tuple(SPEEDS) + ("1x",), help="simulated seconds per wall second")
    ap.add_argument("--no-loop", action="store_true", help="stop at the end instead of looping")
    ap.add_argument("--paused", action="store_true", help="start paused")
    ap.add_argument("--online", action="store_true",
                    help="try robot_descriptions online first (default: offline sources, unless env "
                         "TVQP_OFFLINE says otherwise)")
    ap.add_argument("--offline", action="store_true", help="offline robot sources only")
    add_plugin_flag(ap)
    add_set_flag(ap)
    add_config_flags(ap.add_argument_group("experiment (robots.control.ExperimentConfig)"),
                     dataclasses.replace(ExperimentConfig(), **LAB_DEFAULTS), skip=("offline",))
    return ap


def robot_sources(offline: bool = False, online: bool = False) -> bool | None:
    """The lab's robot loading (Lab's ``offline``): --offline, --online, else TVQP_OFFLINE when set, else
    offline-first (works with no network)."""
    if offline:
        return True
    if online:
        return False
    return None if os.environ.get("TVQP_OFFLINE") is not None else True


def lab_offline(args: argparse.Namespace) -> bool | None:
    return robot_sources(args.offline, args.online)


def lab_models(args: argparse.Namespace, config: ExperimentConfig) -> list[str]:
    """The model and the --also models (ValueError for an unknown one)."""
    also = [m.strip() for m in args.also.split(",") if m.strip()]
    bad = [m for m in [config.model, *also] if m not in solvers.MODELS]
    if bad:
        raise ValueError(f"model must be one of {', '.join(solvers.MODELS)}; got {bad}")
    return [config.model, *also]


def make_lab(server: viser.ViserServer, args: argparse.Namespace, config: ExperimentConfig) -> Lab:
    speed = "1×" if args.speed == "1x" else args.speed
    return Lab(server, config, lab_models(args, config), speed=speed, loop=not args.no_loop,
               playing=not args.paused, offline=lab_offline(args), layout=args.layout, lens=args.lens,
               defer_runs=True, allow_upload_code=args.allow_upload_code)


def start_stepping(args: argparse.Namespace, config: ExperimentConfig):
    """The stepping process, started before the page is built: its imports and its warm-up of the
    chosen models (a compile on a first start) overlap with the page's set-up. None if it cannot start
    (the Worker then starts one, or steps in process)."""
    from .remote import RemoteStepper

    try:
        return RemoteStepper(lab_offline(args), prewarm=(config, lab_models(args, config)), wait=False)
    except (OSError, ValueError):  # (an unknown model: make_lab reports it)
        return None


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    _, plugin_errors = preload_plugins(argv, strict=False)  # a broken plugin: the lab starts without it
    for msg in plugin_errors:
        print(f"plugin not loaded: {msg}", file=sys.stderr)
    args = build_parser().parse_args(argv)
    logging.basicConfig(stream=sys.stderr, level=logging.WARNING, format="%(asctime)s %(name)s: %(message)s")
    startup_log.setLevel(logging.INFO)  # "compiling the solver kernels …", "first step: …" on stderr
    limit_malloc_arenas()
    try:
        config = apply_assignments(config_from_args(args, skip=("offline",)), args.assign).validate()
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.allow_upload_code and args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"warning: --allow-upload-code with --host {args.host}: anyone who reaches this port can run "
              "Python code on this machine", file=sys.stderr)
    remote = start_stepping(args, config)
    server = viser.ViserServer(host=args.host, port=args.port, verbose=False)
    try:
        lab = make_lab(server, args, config)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        server.stop()
        if remote is not None:
            remote.close()
        return 2
    for msg in plugin_errors:  # shown in the page's Log and status line
        lab.log.error("plugin", PluginError(msg))
    loop = LabLoop(lab, remote=remote)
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
