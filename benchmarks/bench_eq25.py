"""The eq. (25) page's speed: real-time factor of N networks at Δt (issue 22: RTF ≥ 1 for 8 at 1e-3).

    python benchmarks/bench_eq25.py [--networks 8] [--dt 1e-3] [--seconds 20] [--speed 1×|max] [--duration 60]

Runs the page as ``python -m app --problem eq25`` does (its LabLoop: the push thread, and the
stepping thread in this process) on a viser server with no browser, and prints the session's
smoothed real-time factor and solver steps/s every second, then the median over the last two
thirds (the first third holds the kernels' loading). ``--speed max``: as fast as it can (the
headroom above real time). Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import statistics
import time

import viser

import solvers
from app.lab.eq25_runs import paper_s4
from app.lab.eq25_view import Eq25Lab
from app.lab.server import LabLoop
from robots.control import ExperimentConfig
from tests.conftest import free_port


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--networks", type=int, default=8)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--speed", default="1×")
    ap.add_argument("--duration", type=float, default=60.0, help="T [s] of the run (long: no loop hold inside)")
    a = ap.parse_args()
    nets = [m for m in solvers.MODELS if m != "qp"][: a.networks]
    cfg = paper_s4(ExperimentConfig(model=nets[0]))
    cfg = ExperimentConfig(**{**cfg.__dict__, "dt": a.dt, "duration": a.duration})
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    lab = Eq25Lab(server, cfg, nets, speed=a.speed)
    loop = LabLoop(lab)
    loop.start()
    samples = []
    tic = time.monotonic()
    try:
        while time.monotonic() - tic < a.seconds:
            time.sleep(1.0)
            s = lab.session
            samples.append((s.rtf, s.steps_rate))
            print(f"t={time.monotonic() - tic:5.1f} s  sim={s.sim_time:7.3f} s  RTF={s.rtf:.3f}  "
                  f"steps/s={s.steps_rate:,.0f}", flush=True)
    finally:
        loop.stop()
        loop.join(5.0)
        server.stop()
    tail = samples[len(samples) // 3:]
    print(f"{len(nets)} networks ({', '.join(nets)}), dt = {a.dt:g}, speed {a.speed}: median RTF "
          f"{statistics.median(r for r, _ in tail):.3f}, median steps/s {statistics.median(s for _, s in tail):,.0f}")


if __name__ == "__main__":
    main()
