"""Throughput of ``app.sweep`` on the embedded LocalCluster, and its overhead per task.

    python benchmarks/bench_sweep.py [--workers 1 2] [--runs 40] [--tiny 200] [--out out/bench_sweep.json]

Per worker count: start the cluster (timed), warm every worker up (numba cache, robot load), then
  * ``--tiny`` runs of 2 steps each (dt = 1e-3, T = 2e-3): their wall time per run is the sweep's
    overhead per task (submit, schedule, run_task's set-up, result transfer, CSV row);
  * ``--runs`` runs at the §5 preset for 1 s of the 10 s heart path at dt = 1e-4 (10,000 steps,
    SPTC-AN-FOZNN, seeds 0..runs−1): runs per second and robot steps per second, all workers.
Each through ``run_sweep`` into a temporary result store, exactly as ``python -m app.sweep``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.sweep.engine import open_client, run_sweep  # noqa: E402
from app.sweep.grid import build_sweep  # noqa: E402
from app.sweep.store import ResultStore  # noqa: E402


def timed_sweep(client, grid: list[str], sets: list[str]) -> tuple[float, int, int]:
    sw = build_sweep(grid, sets)
    with tempfile.TemporaryDirectory() as d, ResultStore(d, sw.spec()) as st:
        tic = time.perf_counter()
        run_sweep(sw, st, client, progress=False)
        wall = time.perf_counter() - tic
        steps = sum(r.get("steps") or 0 for r in st.rows)
    return wall, len(sw.configs), steps


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--tiny", type=int, default=200)
    ap.add_argument("--out", default="out/bench_sweep.json")
    ns = ap.parse_args(argv)
    os.environ.setdefault("TVQP_OFFLINE", "1")
    results = []
    for n in ns.workers:
        tic = time.perf_counter()
        with open_client(n) as client:
            client.wait_for_workers(n)
            start = time.perf_counter() - tic
            timed_sweep(client, [f"seed=0..{2 * n - 1}"], ["dt=1e-3", "duration=0.1"])  # warm-up
            w_tiny, k_tiny, _ = timed_sweep(client, [f"seed=0..{ns.tiny - 1}"], ["dt=1e-3", "duration=2e-3"])
            w_run, k_run, steps = timed_sweep(client, [f"seed=0..{ns.runs - 1}"],
                                              ["dt=1e-4", "duration=1", "period=10"])
        r = {"workers": n, "cluster_start_s": start, "overhead_ms_per_task": 1e3 * w_tiny / k_tiny * n,
             "tiny_runs_per_s": k_tiny / w_tiny, "runs_per_s": k_run / w_run, "steps_per_s": steps / w_run,
             "s_per_run_per_worker": w_run * n / k_run}
        results.append(r)
        print(f"{n} worker(s): cluster start {start:.1f} s; overhead {r['overhead_ms_per_task']:.1f} ms/task "
              f"per worker ({r['tiny_runs_per_s']:.0f} tiny runs/s); 1-s §5 runs: {r['runs_per_s']:.2f} runs/s, "
              f"{r['steps_per_s']:,.0f} steps/s, {r['s_per_run_per_worker']:.3f} s per run per worker", flush=True)
    Path(ns.out).parent.mkdir(parents=True, exist_ok=True)
    Path(ns.out).write_text(json.dumps({"cpus": os.cpu_count(), "results": results}, indent=1))
    print(f"wrote {ns.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
