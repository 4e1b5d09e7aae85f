"""Push rate and CPU share of the browser lab while a run plays (no browser needed).

Starts a viser server on a free port with the lab's background loop (LabLoop, 30 Hz target) and
measures, over --seconds of wall time: frames pushed per second (scene + plots + readouts in one
server.atomic() batch), solver steps per second, the real-time factor, and this process's CPU share
(psutil if available, else os.times()). Prints one line per configuration and a JSON summary.

    python -m benchmarks.bench_lab [--seconds 8] [--models sptc-an-foznn,qp] [--dt 1e-5] [--speeds 1×]

The default configurations come from the registry (solvers): the exact QP alone, the paper's
model beside it, and every zeroing-type Table 1 model beside it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time


def free_port() -> int:
    from tests.conftest import free_port as port

    return port()


def default_configurations() -> str:
    from solvers import EXACT_MODELS, PROPOSED, TABLE1, ZEROING_MODELS

    exact = EXACT_MODELS[0]
    zeroing = [m for m in TABLE1 if m in ZEROING_MODELS]
    return ";".join([exact, f"{PROPOSED},{exact}", ",".join([*zeroing, exact])])


def cpu_seconds() -> float:
    try:
        import psutil

        t = psutil.Process().cpu_times()
        return t.user + t.system
    except ImportError:
        t = os.times()
        return t.user + t.system


def measure(models: list[str], seconds: float, speed: str, layout: str = "row", dt: float | None = None,
            plant: str = "kinematic") -> dict:
    import viser

    from app.lab import LAB_DEFAULTS, Lab, LabLoop
    from robots.control import ExperimentConfig

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        # a long duration: no run ends (or loops) inside the measured window
        # the lab's start-up settings (ExperimentConfig's defaults plus LAB_DEFAULTS)
        config = ExperimentConfig(model=models[0], duration=1000.0, **LAB_DEFAULTS)
        if dt is not None:
            config = dataclasses.replace(config, dt=dt)
        config = dataclasses.replace(config, plant=plant)
        lab = Lab(server, config, models, speed=speed, layout=layout, lens="auto")
        loop = LabLoop(lab)
        loop.start()
        for _ in range(600):  # the stepping process starts (imports, numba's cache): up to 60 s
            worker = getattr(lab.session, "worker", None)
            if not hasattr(lab.session, "worker") or (worker is not None and worker.ready.is_set()):
                break
            time.sleep(0.1)
        time.sleep(1.0)  # warm-up (numba caches, first frames)
        p0, f0, s0, c0, w0 = lab.pushes, lab.session.frames, lab.session.total_steps, cpu_seconds(), time.perf_counter()
        sim0, restarts0 = lab.sim_time, lab.run_id
        time.sleep(seconds)
        p1, f1, s1, c1, w1 = lab.pushes, lab.session.frames, lab.session.total_steps, cpu_seconds(), time.perf_counter()
        sim1, restarts1 = lab.sim_time, lab.run_id
        loop.stop()
        loop.join(2.0)
    finally:
        server.stop()
    wall = w1 - w0
    return {
        "models": models, "speed": speed, "layout": layout, "dt": config.dt, "seconds": round(wall, 2),
        "push_hz": round((p1 - p0) / wall, 1), "frames_hz": round((f1 - f0) / wall, 1),
        "solver_steps_per_s": round((s1 - s0) / wall),
        "real_time_factor": round((sim1 - sim0) / wall, 3) if restarts1 == restarts0 else None,
        "cpu_share_of_one_core": round((c1 - c0) / wall, 3),
        "stepping": "process" if getattr(lab.session, "remote", None) is not None else "loop thread",
        "cores": os.cpu_count(),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--models", default=default_configurations(),
                    help="';'-separated configurations, each a ','-separated model list")
    ap.add_argument("--speeds", default="1×,max")
    ap.add_argument("--layout", default="row", choices=("row", "overlay"))
    ap.add_argument("--dt", type=float, default=None, help="Euler step [s] (default: the lab's, 1e-4)")
    ap.add_argument("--plant", default="kinematic", choices=("kinematic", "mujoco"), help="robots.plant")
    args = ap.parse_args()
    results = []
    for conf in args.models.split(";"):
        for speed in args.speeds.split(","):
            r = measure([m for m in conf.split(",") if m], args.seconds, speed, args.layout, args.dt, args.plant)
            results.append(r)
            rtf = "n/a (restarted)" if r["real_time_factor"] is None else f"{r['real_time_factor']:.3f}"
            print(f"models={','.join(r['models']):28s} dt={r['dt']:g} speed={speed:4s}  push {r['push_hz']:5.1f} Hz  "
                  f"(frames {r['frames_hz']:5.1f} Hz)  solver {r['solver_steps_per_s']:7d} steps/s  RTF {rtf}  "
                  f"CPU {100 * r['cpu_share_of_one_core']:5.1f} % of one core", flush=True)
    print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
