"""The sweep's engine: one ``dask.distributed`` future per configuration.

* Default: an embedded ``LocalCluster`` on this machine (``--workers N``, default the number of
  cores), one process per worker with one thread, BLAS / OpenMP / numba single-threaded in the
  workers (``NUMBA_NUM_THREADS=OMP_NUM_THREADS=OPENBLAS_NUM_THREADS=MKL_NUM_THREADS=1``, set before
  the worker processes start), no dashboard unless asked for.
* Cluster: ``--scheduler tcp://HOST:PORT`` (or env ``DASK_SCHEDULER_ADDRESS``): the same futures
  go to an existing scheduler. Its workers must import this project at the same version
  (``pip install -e .`` on every worker machine); this is checked before any task is sent.

Each task runs the same :class:`robots.control.Experiment` as ``python -m app --headless`` (with
``problem=eq25``: the §4 example's run, ``app.sweep.eq25``) and returns its row (the headless
summary, flattened). A task that raises becomes a row with status ``error`` and the exception as
message. A worker that dies (killed, out of memory) has its tasks
rescheduled on the others by the scheduler; after ``distributed.scheduler.allowed-failures``
deaths a task is recorded as ``error`` (``KilledWorker``). Rows are stored as they arrive, keyed
by the config hash, so nothing is lost or stored twice.

Compiling: before the tasks, every worker warms the sweep's models (``warm_workers``: a fresh
worker compiles the numba kernels once, and the sweep says so); a task also warms its model before
its timed run (a worker that joins later), so no task's ``wall_time_s`` / ``steps_per_second``
counts a compile; ``task_compile_s`` records the compile seconds inside a task.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import logging
import os
import signal
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path

from .grid import Sweep, config_hash
from .store import ResultStore, flatten_summary, make_row

WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
              "MKL_NUM_THREADS": "1"}
CONNECT_TIMEOUT_S = 5.0  # an unreachable scheduler is reported after this long


class EngineError(RuntimeError):
    """The cluster cannot be used (unreachable scheduler, workers without the project)."""


# ---------------------------------------------------------------------------------------- worker side
_ROBOTS: dict = {}
_WARM: set = set()  # (model, robot, task, noise) this worker process has warmed


def _robot(cfg):
    from robots.loading import arm_key, load_arm

    key = (*arm_key(cfg), cfg.offline)
    if key not in _ROBOTS:  # one load per worker process and arm
        _ROBOTS[key] = load_arm(cfg)
    return _ROBOTS[key]


def _warm(cfg, robot) -> None:
    """Compile (or load) the kernels of cfg's run before it is timed: a fresh worker's first tasks
    then measure the run (``wall_time_s``, ``steps_per_second``), not numba's compile."""
    from robots.loading import arm_key
    from robots.warmup import warm

    key = (cfg.model, cfg.integrator, arm_key(cfg), cfg.task, cfg.noise)
    if key not in _WARM:
        warm([cfg.model], cfg, robot, step=False)  # the recording path of Experiment.run
        _WARM.add(key)


def warm_worker(configs: list[dict]) -> dict:
    """Warm this worker for the sweep's models (``client.run``, before the tasks). Returns
    {"compiled": numba compiles, "compile_s": seconds compiling, "wall_s"}."""
    from robots.control import ExperimentConfig
    from robots.warmup import CompileWatch

    tic = time.perf_counter()
    with CompileWatch() as watch:
        for config in configs:
            cfg = ExperimentConfig(**config)
            try:
                if cfg.problem == "eq25":  # the §4 example: no robot (app.sweep.eq25)
                    from .eq25 import warm as warm_eq25

                    warm_eq25(cfg)
                    continue
                _warm(cfg, _robot(cfg))
            except ValueError:  # a configuration its run refuses (it becomes an error row): nothing to warm
                pass
    return {"compiled": watch.compiles, "compile_s": watch.seconds, "wall_s": time.perf_counter() - tic}


def run_task(config: dict) -> dict:
    """Run one configuration (on a worker). Returns its row; an exception becomes status ``error``.

    ``task_compile_s``: seconds numba spent compiling inside this task (0 on a warm worker; a fresh
    worker that joined after ``warm_workers`` compiles in its first task, before the timed run)."""
    from robots.warmup import CompileWatch

    tic = time.perf_counter()
    h = config_hash(config)
    with CompileWatch() as watch:
        try:
            from robots.control import Experiment, ExperimentConfig

            cfg = ExperimentConfig(**config)
            if cfg.problem == "eq25":  # the §4 numerical example (app.sweep.eq25): no robot
                from .eq25 import run as run_eq25

                status, message, metrics = run_eq25(cfg.validate())
                row = make_row(config, h, status, message, metrics)
                row["task_wall_time_s"], row["task_compile_s"] = time.perf_counter() - tic, watch.seconds
                return row
            robot = _robot(cfg)
            ex = Experiment(cfg, robot)  # (a refused configuration raises here, before any warm-up)
            _warm(cfg, robot)
            summary = ex.run().summary()
            row = make_row(config, h, summary["status"], summary["message"], flatten_summary(summary))
        except Exception as exc:  # noqa: BLE001 — any failure of one run is that run's row, the sweep goes on
            row = make_row(config, h, "error", f"{type(exc).__name__}: {exc}")
    row["task_wall_time_s"] = time.perf_counter() - tic
    row["task_compile_s"] = watch.seconds
    return row


def project_fingerprint() -> str:
    """SHA-256 (12 hex) of the project's physics sources (solvers/, robots/) and of every plugin file
    loaded in this process (solvers.plugins): same code, same plugins on every worker."""
    import robots
    import solvers
    from solvers.plugins import sources_fingerprint

    digest = hashlib.sha256()
    for pkg in (solvers, robots):
        root = Path(pkg.__file__).resolve().parent
        for p in sorted(root.rglob("*")):
            if p.suffix in (".py", ".urdf") and "__pycache__" not in p.parts:
                digest.update(p.relative_to(root.parent).as_posix().encode())
                digest.update(p.read_bytes())
    digest.update(sources_fingerprint().encode())
    return digest.hexdigest()[:12]


def ship_plugins(client) -> int:
    """Register the PluginShipper (``app.sweep.shipping``) with the client's workers; returns the number
    of plugin files shipped."""
    from solvers.plugins import shipped

    from .shipping import PluginShipper

    items = shipped()
    if items:
        client.register_plugin(PluginShipper(items), name=PluginShipper.name)
    return len(items)


def worker_info() -> dict:
    """What a worker reports about itself (checked before a sweep; used by the tests)."""
    import numba

    return {"pid": os.getpid(), "fingerprint": project_fingerprint(),
            "numba_threads": int(numba.config.NUMBA_NUM_THREADS),
            "env": {k: os.environ.get(k) for k in WORKER_ENV}}


# ---------------------------------------------------------------------------------------- client side
def scheduler_address(cli_value: str | None) -> str | None:
    return cli_value or os.environ.get("DASK_SCHEDULER_ADDRESS") or None


@contextlib.contextmanager
def open_client(workers: int | None = None, scheduler: str | None = None, dashboard: bool = False,
                timeout: float = CONNECT_TIMEOUT_S) -> Iterator:
    """A connected ``distributed.Client``: to ``scheduler`` if given, else to a new LocalCluster."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        if "://" not in scheduler and ":" not in scheduler:
            raise EngineError(f"--scheduler expects tcp://HOST:PORT, got {scheduler!r}")
        try:
            client = Client(scheduler, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise EngineError(
                f"cannot reach the Dask scheduler at {scheduler} within {timeout:g} s ({type(exc).__name__}: "
                f"{exc}). Start one with `dask scheduler` and workers with `dask worker {scheduler}`, "
                f"or leave out --scheduler / DASK_SCHEDULER_ADDRESS to run on this machine") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = workers if workers is not None else (os.cpu_count() or 1)
    if n < 1:
        raise EngineError(f"--workers must be ≥ 1, got {n}")
    if dashboard and importlib.util.find_spec("bokeh") is None:
        raise EngineError("--dashboard needs bokeh (pip install bokeh)")
    env = {f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in WORKER_ENV.items()}
    # the worker processes inherit "ignore SIGINT": Ctrl-C in a terminal reaches the whole process
    # group, and only this process should act on it (it stops the sweep and closes the cluster)
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        with dask.config.set(env):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=":8787" if dashboard else None,
                                   silence_logs=logging.ERROR)
    finally:
        if main:
            signal.signal(signal.SIGINT, old)
    client = Client(cluster, set_as_default=False)
    try:
        if dashboard:
            print(f"dashboard: {client.dashboard_link}", flush=True)
        yield client
    finally:
        client.close()
        cluster.close()


def check_workers(client, timeout: float = 60.0) -> dict:
    """Wait for ≥ 1 worker and check each runs this project's code. Returns {address: info}."""
    try:
        client.wait_for_workers(1, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise EngineError(f"no Dask worker joined the scheduler within {timeout:g} s; start workers with "
                          f"`dask worker {client.scheduler.address}`") from exc
    try:
        infos = client.run(worker_info)
    except ModuleNotFoundError as exc:
        raise EngineError(f"a worker cannot import this project ({exc}); run `pip install -e .` (same "
                          f"version) on every worker machine") from None
    mine = project_fingerprint()
    bad = [a for a, i in infos.items() if i["fingerprint"] != mine]
    if bad:
        raise EngineError(f"worker(s) {', '.join(bad)} run different solvers/robots sources (fingerprint "
                          f"{infos[bad[0]]['fingerprint']} ≠ {mine} here); install the same version everywhere")
    return infos


def warm_workers(client, configs: list, progress: bool = True) -> dict:
    """Warm every worker for the models of ``configs`` (one configuration per model) before the
    sweep's tasks, saying so: a fresh worker compiles the kernels once (numba caches them on its
    machine). Returns {address: warm_worker's report}."""
    first: dict = {}
    for c in configs:
        first.setdefault(c.model, c.to_dict())
    if progress:
        print(f"workers: loading the solver kernels for {len(first)} model(s) (a fresh worker compiles "
              f"them first: once per machine) …", flush=True)
    tic = time.perf_counter()
    # one task pinned to each worker (in its task thread: a compile does not block its event loop)
    addresses = list(client.scheduler_info()["workers"])
    futures = [client.submit(warm_worker, list(first.values()), workers=[a], allow_other_workers=False, pure=False,
                             key=f"tvqp-warm-{os.getpid()}-{time.time_ns()}-{i}") for i, a in enumerate(addresses)]
    reports = {}
    for a, fut in zip(addresses, futures, strict=True):
        try:
            reports[a] = fut.result()
        except Exception:  # noqa: BLE001 — a worker lost meanwhile: the tasks it would run warm themselves
            pass
        fut.release()
    if progress:
        compiled = [r for r in reports.values() if r["compiled"]]
        if compiled:
            print(f"workers: compiled the solver kernels on {len(compiled)} of {len(reports)} worker(s) in "
                  f"{time.perf_counter() - tic:.1f} s (first run there; the tasks' timings exclude it)", flush=True)
        else:
            print(f"workers: kernels loaded from numba's cache ({time.perf_counter() - tic:.1f} s)", flush=True)
    return reports


def _short(status_counts: Counter) -> str:
    return " ".join(f"{k}={v}" for k, v in sorted(status_counts.items()))


def run_sweep(sweep: Sweep, store: ResultStore, client, progress: bool = True,
              on_row: Callable[[dict, object], None] | None = None, cancel: threading.Event | None = None) -> Counter:
    """Submit every configuration not yet in ``store``; store each row as it finishes.

    Returns the status counts of the rows stored in this call. KeyboardInterrupt cancels the
    remaining futures (the rows already stored stay) and propagates. ``cancel`` (the lab's
    Monte-Carlo): once set, the remaining futures are cancelled and this returns (rows kept).
    """
    from distributed import as_completed
    from tqdm import tqdm

    todo = [(h, c) for h, c in zip(sweep.hashes(), sweep.configs, strict=True) if h not in store.done]
    pending = dict(todo)
    counts: Counter = Counter()
    if not todo:
        return counts
    warm_workers(client, [c for _, c in todo], progress)
    # one batch (client.map); results are fetched in the background as tasks finish (with_results)
    futures = client.map(run_task, [c.to_dict() for _, c in todo], key=[f"tvqp-run-{h}" for h, _ in todo],
                         retries=0)
    bar = tqdm(total=len(todo), unit="run", desc="sweep", disable=not progress, smoothing=0.05,
               dynamic_ncols=True)
    over = threading.Event()
    if cancel is not None:
        def watch() -> None:  # the loop below waits on the next result: cancel from here
            while not over.wait(0.2):
                if cancel.is_set():
                    client.cancel(futures)
                    return

        threading.Thread(target=watch, name="tvqp-sweep-cancel", daemon=True).start()
    try:
        for fut, result in as_completed(futures, loop=client.loop, with_results=True, raise_errors=False):
            if fut.cancelled():  # cancelled from outside: not a result, redone on the next run
                continue
            if fut.status == "finished":
                row = result
            else:  # the task failed outside run_task (KilledWorker after repeated deaths, unpicklable)
                h = fut.key.removeprefix("tvqp-run-")
                exc = fut.exception()
                row = make_row(pending[h].to_dict(), h, "error", f"{type(exc).__name__}: {exc}")
            fut.release()
            store.add(row)
            counts[row["status"]] += 1
            bar.set_postfix_str(_short(counts), refresh=False)
            bar.update(1)
            if on_row is not None:
                on_row(row, client)
    except KeyboardInterrupt:
        client.cancel(futures)
        raise
    finally:
        over.set()
        bar.close()
    return counts
