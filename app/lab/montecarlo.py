"""Monte-Carlo from a button: the lab's current settings over N seeds, as a dask sweep in the background.

No viser here (``app.lab.montecarlo_panel`` is the panel). :meth:`MonteCarlo.start` builds a sweep of
the project's engine (``app.sweep``: grid, store, engine) whose axes are the page's networks × seed
0 … N−1 and whose fixed values are the page's settings that differ from ExperimentConfig's defaults
(so ``python -m app.sweep report FOLDER`` reads it like any sweep; the folder keeps the plugins'
text), and runs it in a thread of its own on a LocalCluster of ``workers`` processes (default: one
fewer than the cores, at least one) whose threads run at niceness ``nice`` (10): the live runs keep
going beside it at their own priority. Progress is the rows stored so far; :meth:`cancel` cancels
the remaining tasks (the rows stored stay). When it ends, :attr:`result` holds, per network, the
max tracking error (a robot: ``max_tracking_error_m``; eq. (25): max |x − x*| after t_c) and the
median ‖ε‖ after t_c of every seed, the table, and the box plot (``figures/montecarlo_lab.png``);
:meth:`zip_bytes` is the folder as a zip for the download.

A network that cannot take the first network's own settings (an activation, ``model_args``: the
fixed values apply to every network of the sweep) is left out, and the panel says so.
"""

from __future__ import annotations

import io
import math
import os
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
        self._lock = threading.Lock()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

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
            self._set(status="starting", done=0, total=len(sweep.configs), folder=folder, result=None,
                      skipped=skipped, message=f"starting {self.workers} worker(s) (nice {self.nice}) …")
            self._thread = threading.Thread(target=self._run, args=(sweep, spec, folder, config.problem), daemon=True,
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

    def _run(self, sweep, spec: dict, folder: Path, problem: str) -> None:
        from app.sweep.engine import check_workers, open_client, run_sweep, ship_plugins
        from app.sweep.report import report
        from app.sweep.shipping import NiceWorker
        from app.sweep.store import ResultStore, save_plugins
        from solvers.plugins import shipped

        models = spec["axes"]["model"]
        try:
            store = ResultStore(folder, spec, command=f"the lab's Monte-Carlo ({len(spec['axes']['seed'])} seeds)")
            save_plugins(folder, shipped())
            with store, open_client(self.workers) as client:
                client.register_plugin(NiceWorker(self.nice), name=NiceWorker.name)
                ship_plugins(client)
                check_workers(client)
                if self._cancel.is_set():
                    raise _Cancelled
                self._set(status="running" if not self._cancel.is_set() else self.status,
                          message="loading the kernels on the worker(s) …")

                def on_row(row, _client) -> None:
                    self._set(done=self.done + 1, message=f"{self.done + 1} of {self.total} runs")

                run_sweep(sweep, store, client, progress=False, on_row=on_row, cancel=self._cancel)
            rows = [r for r in store.rows if r["config_hash"] in set(sweep.hashes())]
            result = Result.from_rows(rows, models, problem)
            n = len(spec["axes"]["seed"])
            what = "eq. (25)" if problem == "eq25" else f"{spec['fixed'].get('robot', 'panda')}"
            result.plot(models, folder / "figures" / "montecarlo_lab.png",
                        f"Monte-Carlo over {n} seeds · {what} · {len(rows)} of {self.total} runs")
            if rows:
                report(folder)  # report.md / report.csv / the sweep report's figures, for the download
            cancelled = self._cancel.is_set() and len(rows) < self.total
            self._set(status="cancelled" if cancelled else "done", result=result,
                      message=(f"cancelled: {len(rows)} of {self.total} runs kept" if cancelled
                               else f"done: {len(rows)} runs") + f" · {folder}")
        except _Cancelled:
            self._set(status="cancelled", message="cancelled before the first run")
        except Exception as exc:  # noqa: BLE001 - the thread's boundary: shown in the panel
            self._set(status="error", message=f"{type(exc).__name__}: {exc}")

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
