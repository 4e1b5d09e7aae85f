"""Steps per second of the §5 robot loop (robots.control.Experiment.step), per model, Panda.

    python benchmarks/bench_robot.py [--steps 3000] [--repeats 7] [--out out/bench_robot.json]

Per model: one warm-up block (numba compile / caches), then ``repeats`` rounds in which every model
runs one block of ``steps`` steps (interleaved); the figure is the median of the blocks' steps/s
(p10–p90 shown too). A block that stops early
(diverged / lost track) is reset and continued, so every block times the same number of steps.
Noise amplitude 0.01 (δ = 0.01(cos t + n̄)) keeps every model running; the per-step work does not
depend on the amplitude. Also timed: the snapshot build alone (Pinocchio + eq. 26–27 assembly).
Single-threaded (numba, Pinocchio and numpy run on one core here).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robots.control import Experiment, ExperimentConfig  # noqa: E402
from robots.loading import load_robot  # noqa: E402
from solvers import EXACT_MODELS, MODELS, get_spec  # noqa: E402


def time_block(ex: Experiment, steps: int) -> float:
    done = 0
    tic = time.perf_counter()
    while done < steps:
        if ex.finished:
            ex.reset()
        done += ex.step_many(steps - done)
    return steps / (time.perf_counter() - tic)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--path", default="heart")
    ap.add_argument("--out", default="out/bench_robot.json")
    ns = ap.parse_args(argv)
    robot = load_robot(ns.robot)
    exps = {m: Experiment(ExperimentConfig(robot=ns.robot, path=ns.path, model=m, noise_amplitude=0.01), robot)
            for m in MODELS}
    for ex in exps.values():
        time_block(ex, 500)  # warm-up
    # interleaved: each repeat times one block of every model, so a burst of load on this shared
    # machine hits all models alike instead of one
    blocks = {m: [] for m in MODELS}
    for _ in range(ns.repeats):
        for m, ex in exps.items():
            blocks[m].append(time_block(ex, ns.steps))
    rows = []
    for model in MODELS:
        rates = np.array(blocks[model])
        rows.append({"model": model, "median_steps_per_s": float(np.median(rates)),
                     "p10": float(np.percentile(rates, 10)), "p90": float(np.percentile(rates, 90)),
                     "us_per_step": 1e6 / float(np.median(rates))})
    # the snapshot build alone
    baseline = EXACT_MODELS[0]  # the exact QP: the reference every network is compared with
    ex = Experiment(ExperimentConfig(robot=ns.robot, path=ns.path, model=baseline), robot)
    q, x = ex.q.copy(), np.full(ex.n, 0.1)
    for _ in range(500):
        ex.kqp.update(q, x, 0.5)
    n = 20000
    tic = time.perf_counter()
    for k in range(n):
        ex.kqp.update(q, x, k * 1e-3)
    snap_us = (time.perf_counter() - tic) / n * 1e6
    qp_rate = next(r["median_steps_per_s"] for r in rows if r["model"] == baseline)
    print(f"Robot loop, {ns.robot} / {ns.path}, {ns.steps} steps × {ns.repeats} blocks, median\n")
    print(f"| model | steps/s (median) | p10 | p90 | µs/step | vs {get_spec(baseline).display} |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {get_spec(r['model']).display} | {r['median_steps_per_s']:,.0f} | {r['p10']:,.0f} | "
              f"{r['p90']:,.0f} | {r['us_per_step']:.1f} | {r['median_steps_per_s'] / qp_rate:.2f}× |")
    print(f"\nsnapshot build alone (Pinocchio J, J̇, FK + eq. 26–27 assembly): {snap_us:.1f} µs")
    out = Path(ns.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "robot": ns.robot, "path": ns.path, "steps": ns.steps, "repeats": ns.repeats, "rows": rows,
        "snapshot_us": snap_us, "python": sys.version.split()[0], "machine": platform.machine(),
        "cpu_count": os.cpu_count(), "robot_source": robot.source,
    }, indent=1))
    print(f"saved {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
