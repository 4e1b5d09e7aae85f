"""Control steps per second of the §5 loop on each plant: kinematic (the paper's) and mujoco (ours).

    python benchmarks/bench_plant.py [--models sptc-an-foznn,qp] [--steps 5000] [--repeats 7]
                                     [--substeps 1,4] [--out out/bench_plant.json]

Panda, heart, dt = 1e-4 (the preset). Per row: a warm-up block (numba compile, MuJoCo's model),
then ``repeats`` rounds in which every row runs one block of ``steps`` control steps (interleaved,
so a burst of load on this shared machine hits all rows alike); the figure is the median of the
blocks' steps/s (p10–p90 beside it). A mujoco row steps ``physics_substeps`` MuJoCo steps per
control step in one ``mj_step(m, d, nstep)`` call. "RTF" = simulated s per wall s = steps/s · dt.
Also printed: one bare ``mj_step`` of the Panda model (µs), the floor of a mujoco row.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robots.control import Experiment, ExperimentConfig  # noqa: E402
from robots.loading import load_robot  # noqa: E402


def time_block(ex: Experiment, steps: int) -> float:
    done = 0
    tic = time.perf_counter()
    while done < steps:
        if ex.finished:
            ex.reset()
        done += ex.step_many(steps - done)
    return steps / (time.perf_counter() - tic)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", default="sptc-an-foznn,qp")
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--substeps", default="1", help="comma-separated physics_substeps of the mujoco rows")
    ap.add_argument("--out", default=None)
    ns = ap.parse_args(argv)
    robot = load_robot("panda")
    rows = []
    for model in ns.models.split(","):
        rows.append(("kinematic", model, ExperimentConfig(model=model)))
        for sub in ns.substeps.split(","):
            rows.append((f"mujoco ×{sub}", model, ExperimentConfig(model=model, plant="mujoco",
                                                                   physics_substeps=int(sub))))
    exps = []
    for _plant, _model, cfg in rows:
        ex = Experiment(cfg, robot)
        time_block(ex, min(ns.steps, 1000))  # warm-up
        exps.append(ex)
    rates: list[list[float]] = [[] for _ in rows]
    for _ in range(ns.repeats):
        for i, ex in enumerate(exps):
            rates[i].append(time_block(ex, ns.steps))
    import mujoco

    pl = next(ex.plant for ex in exps if ex.plant is not None)
    tic = time.perf_counter()
    for _ in range(2000):
        mujoco.mj_step(pl.model, pl.data)
    mj_us = (time.perf_counter() - tic) / 2000 * 1e6
    out = []
    print(f"{'plant':12s} {'model':14s} {'steps/s':>9s} {'p10–p90':>15s} {'RTF':>5s}")
    for (plant, model, cfg), r in zip(rows, rates, strict=True):
        med, p10, p90 = (float(np.percentile(r, q)) for q in (50, 10, 90))
        print(f"{plant:12s} {model:14s} {med:9.0f} {p10:7.0f}–{p90:<7.0f} {med * cfg.dt:5.2f}")
        out.append({"plant": plant, "model": model, "steps_per_s": med, "p10": p10, "p90": p90, "dt": cfg.dt})
    print(f"one bare mj_step of the Panda model: {mj_us:.1f} µs")
    if ns.out:
        Path(ns.out).parent.mkdir(parents=True, exist_ok=True)
        Path(ns.out).write_text(json.dumps({"rows": out, "mj_step_us": mj_us}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
