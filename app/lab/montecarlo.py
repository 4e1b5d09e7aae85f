"""Monte-Carlo from a button: the lab's current settings over N seeds, as a dask sweep in the background.

No viser here (``app.lab.montecarlo_panel`` is the panel). :meth:`MonteCarlo.start` builds a sweep
of the project's engine (``app.sweep``: grid, store, engine) whose axes are the page's networks ×
seed 0 … N−1 and whose fixed values are the page's settings that differ from ExperimentConfig's
defaults (so ``python -m app.sweep report FOLDER`` reads it like any sweep; the folder keeps the
plugins' text), and runs it in a process of its own (:func:`_sweep_process`, relayed by a thread
here) on a LocalCluster of ``workers`` processes (default: one fewer than the cores, at least one)
whose threads run at niceness ``nice`` (10): the live runs keep going beside it at their own
priority. The sweep's process holds its dask scheduler, client and imports, and gives their memory
back when it ends (in the lab's process they grew it at every start: benchmarks/bench_lab_abuse).
Progress is the rows stored so far; :meth:`cancel` cancels the remaining tasks (the rows stored
stay). When it ends, :attr:`result` holds, per network, the max tracking error (a robot:
``max_tracking_error_m``; eq. (25): max |x − x*| after t_c) and the median ‖ε‖ after t_c of every
seed, the table, and the box plot (``figures/montecarlo_lab.png``); :meth:`zip_bytes` is the folder
as a zip for the download. A network that cannot take the first network's own settings (an
activation, ``model_args``: the fixed values apply to every network of the sweep) is left out, and
the panel says so.
"""

from __future__ import annotations

import atexit
import io
import math
import os
import signal
import threading
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robots.control import ExperimentConfig

MC_DIR = Path("out") / "montecarlo"  # under the working directory, as the sweeps' out/
DEFAULT_SEEDS = 20
MAX_SEEDS = 1000
REACHED = ("done", "limit")


def metric_names(problem: str) -> tuple[tuple[str, str], tuple[str, str]]:
    """((column, label) of the max error, (column, label) of the median ‖ε‖ after t_c)."""
    err = (("max_error_after_tc", "max ‖x − x*‖∞ after t_c") if problem == "eq25"
           else ("max_tracking_error_m", "max tracking error ‖p − w‖ [m]"))
    return err, ("median_residual_after_tc", "median ‖ε‖ after t_c")


def sweep_spec(config: ExperimentConfig, models: list[str], seeds: int) -> tuple[dict, list[str]]:
    """(the sweep's spec, the networks left out) for ``models`` × seed 0 … seeds−1 at ``config``."""
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= MAX_SEEDS:
        raise ValueError(f"seeds (N) must be an integer in [1, {MAX_SEEDS}], got {seeds!r}")
    defaults = ExperimentConfig().to_dict()
    fixed = {k: v for k, v in config.to_dict().items() if k not in ("model", "seed") and v != defaults.get(k)}
    ok, skipped = [], []
    for m in dict.fromkeys(models):
        try:
            ExperimentConfig(**{**fixed, "model": m}).validate()
            ok.append(m)
        except ValueError:
            skipped.append(m)
    if not ok:
        raise ValueError(f"no network of {', '.join(models)} takes these settings")
    return {"axes": {"model": ok, "seed": list(range(seeds))}, "fixed": fixed, "scenario": None}, skipped


@dataclass
class Result:
    """Per network: the seeds' figures (REACHED runs only), the statuses, the table and the figure."""

    problem: str
    values: dict[str, dict[str, list[float]]] = field(default_factory=dict)  # model → column → values
    statuses: dict[str, dict[str, int]] = field(default_factory=dict)
    table: str = ""
    figure: Path | None = None

    @classmethod
    def from_rows(cls, rows: list[dict], models: list[str], problem: str) -> Result:
        res = cls(problem)
        cols = [c for c, _ in metric_names(problem)]
        for m in models:
            mine = [r for r in rows if r["model"] == m]
            res.statuses[m] = {}
            for r in mine:
                res.statuses[m][r["status"]] = res.statuses[m].get(r["status"], 0) + 1
            res.values[m] = {c: [float(r[c]) for r in mine if r["status"] in REACHED and r.get(c) is not None
                                 and math.isfinite(float(r[c]))] for c in cols}
        res.table = res.markdown(models)
        return res

    def markdown(self, models: list[str]) -> str:
        from .readouts import display_name

        (ce, le), (cr, lr) = metric_names(self.problem)
        lines = [f"| network | runs | {le}: median | p95 | max | {lr}: median | p95 |", "|---|---|---|---|---|---|---|"]
        for m in models:
            e, r = self.values[m][ce], self.values[m][cr]
            runs = ", ".join(f"{k} {v}" for k, v in sorted(self.statuses[m].items()))

            def q(v, p):
                return f"{np.percentile(v, p):.2e}" if v else "—"

            lines.append(f"| {display_name(m)} | {runs} | {q(e, 50)} | {q(e, 95)} | {q(e, 100)} | {q(r, 50)} | "
                         f"{q(r, 95)} |")
        return "\n".join(lines)

    def plot(self, models: list[str], path: Path, title: str) -> Path:
        """Box plots over the seeds, one box per network: the max error and the median ‖ε‖ after t_c."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .readouts import display_name, model_color

        fig, axes = plt.subplots(1, 2, figsize=(2.4 + 1.1 * len(models) * 2, 3.8), layout="constrained")
        for ax, (col, label) in zip(axes, metric_names(self.problem), strict=True):
            for i, m in enumerate(models):
                v = self.values[m][col]
                if v:
                    b = ax.boxplot([v], positions=[i], widths=0.6, patch_artist=True)
                    b["boxes"][0].set(facecolor=np.array(model_color(m)) / 255.0, alpha=0.75)
                    b["medians"][0].set(color="k")
                failed = sum(n for s, n in self.statuses[m].items() if s not in REACHED)
                if failed:
                    ax.annotate(f"✗{failed}", (i, 1.0), xycoords=("data", "axes fraction"), ha="center",
                                va="bottom", fontsize=8, color="C3")
            ax.set_yscale("log")
            ax.set_xticks(range(len(models)), [display_name(m) for m in models], fontsize=8, rotation=20)
            ax.set_xlim(-0.7, len(models) - 0.3)
            ax.set_title(label, fontsize=10)
        fig.suptitle(title, fontsize=10)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=100)
        plt.close(fig)
        self.figure = path
        return path


class MonteCarlo:
    """One Monte-Carlo at a time, in a background thread (see the module docstring)."""

    def __init__(self, root: Path | str = MC_DIR, workers: int | None = None, nice: int = 10):
        self.root = Path(root)
        self.workers = workers if workers is not None else max(1, (os.cpu_count() or 1) - 1)
        if self.workers < 1:
            raise ValueError(f"workers must be ≥ 1, got {self.workers}")
        self.nice = int(nice)
        self.status = "idle"  # idle | starting | running | cancelling | cancelled | done | error
        self.message = ""
        self.done = self.total = 0
        self.folder: Path | None = None
        self.result: Result | None = None
        self.skipped: list[str] = []
        self.version = 0  # +1 at every change the panel shows
        self._cancel = threading.Event()
        self._thread: threading.Thread | None = None
        self._finished = True  # the last sweep's result (or error) is in
        self._lock = threading.Lock()

    @property
    def running(self) -> bool:
        """True from start until the result (the sweep's process may still be closing its cluster)."""
        return self._thread is not None and self._thread.is_alive() and not self._finished

    def _set(self, **kw) -> None:
        for k, v in kw.items():
            setattr(self, k, v)
        self.version += 1

    def start(self, config: ExperimentConfig, models: list[str], seeds: int = DEFAULT_SEEDS) -> bool:
        """Start the sweep (False, with the reason in ``message``, if one runs or the settings are refused)."""
        with self._lock:
            if self.running:
                self._set(message=f"a Monte-Carlo runs ({self.done} of {self.total}): cancel it first")
                return False
            try:
                spec, skipped = sweep_spec(config.validate(), models, seeds)
                from app.sweep.grid import sweep_from_spec

                sweep = sweep_from_spec(spec)
            except ValueError as exc:
                self._set(status="error", message=f"not started: {exc}")
                return False
            stamp = time.strftime("%Y%m%d-%H%M%S")
            folder = self.root / f"mc-{stamp}-{len(list(self.root.glob(f'mc-{stamp}*'))) if self.root.exists() else 0}"
            self._cancel.clear()
            self._finished = False
            self._set(status="starting", done=0, total=len(sweep.configs), folder=folder, result=None,
                      skipped=skipped, message=f"starting {self.workers} worker(s) (nice {self.nice}) …")
            self._thread = threading.Thread(target=self._run, args=(spec, folder, config.problem), daemon=True,
                                            name="lab-montecarlo")
            self._thread.start()
            return True

    def cancel(self) -> None:
        if self.running:
            self._cancel.set()
            self._set(status="cancelling", message="cancelling the remaining runs …")

    def wait(self, timeout: float | None = None) -> bool:
        th = self._thread
        if th is not None:
            th.join(timeout)
        return not self.running

    def _run(self, spec: dict, folder: Path, problem: str) -> None:
        """The sweep runs in a process of its own (:func:`_sweep_process`): its dask scheduler, client
        and imports leave with it, so the lab's process does not keep them. This thread relays its
        progress and result."""
        import multiprocessing as mp

        from solvers.plugins import shipped

        ctx = mp.get_context("spawn")
        conn, child_conn = ctx.Pipe(duplex=False)
        cancel = ctx.Event()
        proc = ctx.Process(target=_sweep_process, name="lab-montecarlo",
                           args=(spec, str(folder), self.workers, self.nice, problem, shipped(), child_conn, cancel))
        try:
            proc.start()
        except OSError as exc:
            self._finished = True
            self._set(status="error", message=f"the Monte-Carlo process could not start: {exc}")
            return
        child_conn.close()
        _LIVE.add(proc)
        ended = False
        try:
            while not ended:
                if self._cancel.is_set():
                    cancel.set()
                try:
                    if not conn.poll(0.2):
                        if not proc.is_alive() and not conn.poll(0):
                            break
                        continue
                    kind, *fields = conn.recv()
                except (EOFError, OSError):
                    break
                if kind == "progress":
                    self._set(done=fields[0], message=fields[1])
                elif kind == "status":
                    self._set(status=fields[0] if self.status != "cancelling" else self.status, message=fields[1])
                else:  # "end": (status, message, result or None)
                    status, message, result = fields
                    self._finished = ended = True
                    self._set(status=status, message=message, result=result)
            proc.join(JOIN_TIMEOUT)
            if not ended:
                self._finished = True
                self._set(status="error", message=f"the Monte-Carlo process ended without a result (exit code "
                                                  f"{proc.exitcode}) · {folder}")
        finally:
            if proc.is_alive():
                _stop(proc, cancel)
            _LIVE.discard(proc)
            conn.close()

    def zip_bytes(self) -> tuple[str, bytes]:
        """(file name, the sweep folder as a zip)."""
        if self.folder is None or not self.folder.is_dir():
            raise ValueError("no Monte-Carlo folder yet: run one first")
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
            for p in sorted(self.folder.rglob("*")):
                if p.is_file() and not p.name.endswith(".tmp"):
                    zf.write(p, Path(self.folder.name) / p.relative_to(self.folder))
        return self.folder.name + ".zip", buf.getvalue()


class _Cancelled(Exception):
    pass


JOIN_TIMEOUT = 30.0  # [s] for the Monte-Carlo process to close its cluster after its result
_LIVE: set = set()  # Monte-Carlo processes running (ended at the lab's exit: _stop_all)


def _stop(proc, cancel, grace: float = 10.0) -> None:
    """Cancel a Monte-Carlo process (its rows stored stay), then terminate it if it does not end."""
    cancel.set()
    proc.join(grace)
    _terminate(proc)


def _terminate(proc) -> None:
    """SIGTERM (the process closes its cluster on the way out: _sweep_process), then SIGKILL."""
    if proc.is_alive():
        proc.terminate()
        proc.join(10.0)
    if proc.is_alive():
        proc.kill()
        proc.join(5.0)


@atexit.register
def _stop_all() -> None:
    # before multiprocessing's own exit handler, which would wait for these (non-daemon) processes
    for proc in list(_LIVE):
        _terminate(proc)


def _sweep_process(spec: dict, folder: str, workers: int, nice: int, problem: str, plugins, conn, cancel) -> None:
    """The Monte-Carlo's process: the sweep of ``spec`` into ``folder`` on a LocalCluster of ``workers``
    niced processes, then its Result, plot and report. Sends ("progress", done, message),
    ("status", status, message) and at last ("end", status, message, Result | None) on ``conn``;
    ``cancel`` (a multiprocessing Event) cancels the remaining runs."""
    from app.sweep.engine import check_workers, open_client, run_sweep, ship_plugins
    from app.sweep.grid import sweep_from_spec
    from app.sweep.report import report
    from app.sweep.shipping import NiceWorker
    from app.sweep.store import ResultStore, save_plugins
    from solvers.plugins import load_shipped, shipped

    try:
        os.nice(nice)  # its scheduler and client too (the workers: NiceWorker)
    except OSError:
        pass

    def on_term(_signum, _frame):  # the lab exits: unwind, so that the cluster and its workers are closed
        raise SystemExit(143)

    signal.signal(signal.SIGTERM, on_term)
    stop = threading.Event()
    ended = threading.Event()

    def watch() -> None:
        while not ended.is_set():
            if cancel.wait(0.2):
                stop.set()
                return

    threading.Thread(target=watch, daemon=True, name="montecarlo-cancel").start()
    out = Path(folder)
    done = 0
    try:
        load_shipped(plugins)
        sweep = sweep_from_spec(spec)
        models = spec["axes"]["model"]
        total = len(sweep.configs)
        store = ResultStore(out, spec, command=f"the lab's Monte-Carlo ({len(spec['axes']['seed'])} seeds)")
        save_plugins(out, shipped())
        with store, open_client(workers) as client:
            client.register_plugin(NiceWorker(nice), name=NiceWorker.name)
            ship_plugins(client)
            check_workers(client)
            if stop.is_set():
                raise _Cancelled
            conn.send(("status", "running", "loading the kernels on the worker(s) …"))

            def on_row(row, _client) -> None:
                nonlocal done
                done += 1
                conn.send(("progress", done, f"{done} of {total} runs"))

            run_sweep(sweep, store, client, progress=False, on_row=on_row, cancel=stop)
        rows = [r for r in store.rows if r["config_hash"] in set(sweep.hashes())]
        result = Result.from_rows(rows, models, problem)
        n = len(spec["axes"]["seed"])
        what = "eq. (25)" if problem == "eq25" else f"{spec['fixed'].get('robot', 'panda')}"
        result.plot(models, out / "figures" / "montecarlo_lab.png",
                    f"Monte-Carlo over {n} seeds · {what} · {len(rows)} of {total} runs")
        if rows:
            report(out)  # report.md / report.csv / the sweep report's figures, for the download
        cancelled = stop.is_set() and len(rows) < total
        conn.send(("end", "cancelled" if cancelled else "done",
                   (f"cancelled: {len(rows)} of {total} runs kept" if cancelled else f"done: {len(rows)} runs")
                   + f" · {out}", result))
    except _Cancelled:
        conn.send(("end", "cancelled", "cancelled before the first run", None))
    except Exception as exc:  # noqa: BLE001 - the process's boundary: shown in the panel
        conn.send(("end", "error", f"{type(exc).__name__}: {exc}", None))
    finally:
        ended.set()
        conn.close()
