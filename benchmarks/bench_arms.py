"""Steps/s of every shipped arm on the heart, on the path it takes (fused; since issue 23 also when
nq ≠ nv), and of the reference path on the same arm for comparison (issue 15: the cost of nq ≠ nv).

    python benchmarks/bench_arms.py [--robots kinova,ur5,panda] [--models qp,sptc-an-foznn] [--steps 10000]

Prints one row per arm × model: the path Experiment takes, steps/s of it, steps/s of the reference
path (fused=False), best of 3 runs after a warm-up (numba's cache, first-call costs).
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from robots.control import Experiment, ExperimentConfig  # noqa: E402
from robots.loading import ROBOTS, load_robot  # noqa: E402


def rate(cfg: ExperimentConfig, robot, fused: bool, repeats: int = 3) -> float:
    ex = Experiment(cfg, robot, fused=fused)
    ex.run()  # warm-up
    best = 0.0
    for _ in range(repeats):
        res = ex.run()
        if res.status != "done":
            raise RuntimeError(f"{cfg.robot}/{cfg.model}: {res.status} {res.message}")
        best = max(best, res.steps / res.wall_time)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", default=",".join(ROBOTS))
    ap.add_argument("--models", default="qp,sptc-an-foznn")
    ap.add_argument("--steps", type=int, default=10000)
    ns = ap.parse_args()
    print(f"{'robot':11s} {'nq/nv':6s} {'model':14s} {'path taken':10s} {'steps/s':>9s} {'reference':>10s}")
    for name in ns.robots.split(","):
        robot = load_robot(name, offline=True)
        for model in ns.models.split(","):
            cfg = ExperimentConfig(robot=name, model=model, duration=ns.steps * 1e-4, period=10.0, dt=1e-4,
                                   offline=True)
            fused = Experiment(cfg, robot)._fused is not None
            ref = rate(cfg, robot, fused=False)
            taken = rate(cfg, robot, fused=True) if fused else ref
            print(f"{name:11s} {robot.nq}/{robot.nv:<4d} {model:14s} {'fused' if fused else 'reference':10s} "
                  f"{taken:9.0f} {ref:10.0f}")


if __name__ == "__main__":
    main()
