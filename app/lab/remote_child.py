"""The stepping process's side of :class:`app.lab.remote.RemoteStepper`: its command loop
(:func:`serve`: warm, setup, step, reset, params, obstacles, upload, stop) and the warm-up it runs.
The module docstring of ``app.lab.remote`` describes the protocol and the shared state."""

from __future__ import annotations

import dataclasses
import traceback
from multiprocessing import shared_memory

import numpy as np

from robots.control import Experiment, ExperimentConfig

from .remote import NUMERICAL, _state_vectors, _views
from .remote_channel import _Channel


def _warm(ch: _Channel, robots: dict, config: ExperimentConfig, models: list[str], offline, plugins=()):
    """The child's side of RemoteStepper.warm: the lab's path only (it never records). ``plugins``: the
    parent's plugin files (solvers.plugins.shipped), loaded first so that their networks can be warmed."""
    from robots import warmup
    from robots.loading import arm_key, load_arm
    from solvers.plugins import load_shipped

    load_shipped(plugins)

    arm = arm_key(config)
    if arm not in robots:
        robots[arm] = load_arm(dataclasses.replace(config, offline=offline))
    ch.warming = ch.watch.compiles
    try:
        return warmup.warm(models, config, robots[arm], record=False,
                           progress=lambda d, n, label: ch.report(d, n, label, ch.compiled()))
    except ValueError:  # a setting the runs refuse: the parent's own Experiment says why
        return None
    finally:
        with ch.lock:
            ch.progress, ch.warming = (0, 0, ""), None


def serve(conn, prewarm: tuple | None = None) -> None:
    """The child's loop: answer the parent's commands until "stop" (or the pipe closes).
    ``prewarm`` (config, models, offline): warm those first (progress to the parent meanwhile)."""
    with _Channel(conn) as ch:
        robots: dict = {}
        if prewarm is not None:
            try:
                _warm(ch, robots, *prewarm)
            except Exception:  # noqa: BLE001 - a bad setting: the parent's own warm (or setup) reports it
                pass
        _serve(conn, ch, robots)


def _serve(conn, ch: _Channel, robots: dict) -> None:
    from .memory import trim
    from .netupload import Checks

    exps: list[Experiment] = []
    views: list[tuple[np.ndarray, ...]] = []
    shm = None
    checks = Checks()  # an uploaded network's compile and ẏ check, beside the stepping

    def write(i: int, error: str = ""):
        for mine, theirs in zip(_state_vectors(exps[i]), views[i], strict=True):
            np.copyto(theirs, mine)
        e = exps[i]
        return i, e.status, e.message, e.stepper.k, error

    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            break
        op = msg[0]
        try:
            if op == "stop":
                ch.send(("ok", None))
                break
            if op == "ping":
                reply = None
            elif op == "warm":
                _, config, models, offline, plugins = msg
                reply = _warm(ch, robots, config, models, offline, plugins)
            elif op == "setup":
                _, configs, offline, name, sizes, plugins = msg
                from robots.loading import arm_key, load_arm
                from solvers.plugins import load_shipped

                load_shipped(plugins)  # the parent's plugin files (by text): the same networks here
                cfgs: list[ExperimentConfig] = configs
                for c in cfgs:
                    if arm_key(c) not in robots:
                        robots[arm_key(c)] = load_arm(dataclasses.replace(c, offline=offline))
                exps = [Experiment(c, robots[arm_key(c)]) for c in cfgs]
                if shm is not None:
                    views = []
                    shm.close()
                shm = shared_memory.SharedMemory(name=name)  # the parent owns it (and unlinks it)
                views = _views(shm.buf, sizes)
                reply = [write(i) for i in range(len(exps))]
            elif op == "step":
                _, which, n = msg
                reply = []
                for i in which:
                    error = ""
                    try:
                        exps[i].step_many(n)
                    except NUMERICAL as exc:  # this run stops (the parent logs it); the others go on
                        error = f"{type(exc).__name__}: {exc}"
                    reply.append(write(i, error))
            elif op == "params":  # a live change of a network's own parameters (its kernel reads prm)
                _, i, prm, config = msg
                exps[i].stepper.prm[:] = prm
                exps[i].stepper.params = config.model_params()
                exps[i].config = config
                reply = None
            elif op == "upload":
                checks.start(msg[1], msg[2])
                reply = None
            elif op == "upload_status":
                reply = checks.poll()
            elif op == "obstacles":  # a dragged obstacle (app.lab.obstacles): the next step sees it
                for i in msg[1]:
                    exps[i].set_obstacles(msg[2])  # checked (robots.control.Experiment.set_obstacles)
                reply = None
            elif op == "reset":
                for i in msg[1]:
                    exps[i].reset()
                reply = [write(i) for i in msg[1]]
            else:
                raise ValueError(f"unknown command {op!r}")
            ch.send(("ok", reply))
            if op in ("warm", "setup") or (op == "upload_status" and reply is not None):
                trim()  # numba's compile (LLVM) freed tens of MB: back to the system (app.lab.memory)
        except Exception:  # noqa: BLE001 - the child's boundary: the parent raises RemoteError with it
            ch.send(("error", traceback.format_exc()))
    views = []
    if shm is not None:
        shm.close()
