"""Steps per second of every solver model (a figure, never an assertion).

    python benchmarks/bench_solvers.py [--repeats 7] [--steps 20000] [--out out/bench_solvers.json]

Two problems:

* eq. (25) of §4 (n=2, m=1, p=4): ``Stepper.step`` on one fixed snapshot, and separately
  ``simulate()`` (which also builds a snapshot from the TVQP callables every step);
* a robot-sized KKT system (n=7, m=3, p=14): H = I, A 3×7 random, C = [I; −I], d = 0.65·1,
  random ρ and b (seeded), ``Stepper.step`` on one fixed snapshot.

The fixed snapshots are static (all time derivatives zero): a fixed snapshot with non-zero
derivatives describes a problem that claims to move but does not, and SPTC-AN-FOZNN with ζ = 0
diverges on it a few steps after t_c (the x/(t_p − t) term amplifies the resulting drift). The
cost of a step does not depend on the values. The stepper's clock runs t = k·dt over [0, 2) s
and is reset every 2000 steps, so both branches (t < t_c and t ≥ t_c) are timed.

Each figure is the median over ``--repeats`` timed repeats, after a warm-up (numba compile).
Prints a markdown table and saves JSON.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import solvers  # noqa: E402
from solvers import MODELS, Snapshot, Stepper, get_spec, make_noise, paper_eq25, simulate  # noqa: E402

TARGET_ROBOT = 50_000.0  # steps/s per model on one core, robot-sized case


def robot_snapshot(seed: int = 0) -> Snapshot:
    """n=7, m=3, p=14: H = I, A random 3×7, C = [I; −I], d = 0.65, everything else random."""
    rng = np.random.default_rng(seed)
    n, m = 7, 3
    C = np.vstack([np.eye(n), -np.eye(n)])
    return Snapshot(
        H=np.eye(n), rho=rng.normal(size=n) * 0.1, A=rng.normal(size=(m, n)), b=rng.normal(size=m) * 0.1,
        C=C, d=np.full(2 * n, 0.65), dH=np.zeros((n, n)), drho=np.zeros(n), dA=np.zeros((m, n)),
        db=np.zeros(m), dC=np.zeros((2 * n, n)), dd=np.zeros(2 * n),
    ).check()


def static(snap: Snapshot) -> Snapshot:
    """The same snapshot with every time derivative set to zero."""
    z = {k: np.zeros_like(getattr(snap, k)) for k in ("dH", "drho", "dA", "db", "dC", "dd")}
    return Snapshot(snap.H, snap.rho, snap.A, snap.b, snap.C, snap.d, **z)


def time_stepper(model: str, snap: Snapshot, steps: int, repeats: int, noise=None) -> float:
    """Median steps/s of Stepper.step on a fixed snapshot (time advanced by the stepper)."""
    st = Stepper(model, snap.dims, dt=1e-3, noise=noise, seed=0, state_limit=np.inf)
    rates = []
    cycle = 2000  # steps per clock cycle t ∈ [0, 2) s
    cycles = max(1, steps // cycle)
    for r in range(repeats + 1):  # the first repeat is the warm-up
        t0 = time.perf_counter()
        for _ in range(cycles):
            st.reset()
            for _ in range(cycle):
                st.step(snap)
        el = time.perf_counter() - t0
        if r > 0:
            rates.append(cycles * cycle / el)
    return statistics.median(rates)


def time_simulate(model: str, t_end: float, repeats: int) -> float:
    """Median steps/s of simulate() on eq. (25) (snapshot building included)."""
    problem = paper_eq25()
    dt = 1e-3
    simulate(problem, model=model, dt=dt, t_end=0.01)  # warm-up
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run = simulate(problem, model=model, dt=dt, t_end=t_end)
        rates.append(run.t.size / (time.perf_counter() - t0))
    return statistics.median(rates)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats per figure (median reported)")
    ap.add_argument("--steps", type=int, default=20_000, help="Stepper.step calls per repeat")
    ap.add_argument("--sim-t-end", type=float, default=2.0, help="simulate() horizon [s] per repeat (dt = 1e-3)")
    ap.add_argument("--models", nargs="*", default=list(MODELS), choices=tuple(MODELS), help="models to time")
    ap.add_argument("--out", default="out/bench_solvers.json", help="JSON output path")
    a = ap.parse_args(argv)

    eq25 = static(paper_eq25().snapshot(0.3))
    robot = robot_snapshot()
    rows = []
    for model in a.models:
        network = get_spec(model).is_network  # the exact QP is slower and takes no noise: fewer steps
        steps = a.steps if network else max(2000, a.steps // 10)
        row = {
            "model": model,
            "display": get_spec(model).display,
            "eq25_step": time_stepper(model, eq25, steps, a.repeats),
            "eq25_step_white_noise": time_stepper(model, eq25, steps, a.repeats, make_noise("white", 0.5))
            if network else None,
            "eq25_simulate": time_simulate(model, a.sim_t_end, max(3, a.repeats // 2)),
            "robot_step": time_stepper(model, robot, steps, a.repeats),
        }
        row["robot_meets_target"] = row["robot_step"] >= TARGET_ROBOT
        rows.append(row)

    def f(v):
        return "–" if v is None else f"{v:,.0f}"

    print(f"\nsteps/s (median of {a.repeats} repeats after warm-up; one process, numpy {np.__version__}, "
          f"numba {__import__('numba').__version__}, {platform.processor() or platform.machine()})\n")
    print("| model | eq. 25 Stepper.step | eq. 25 step + white noise | eq. 25 simulate() | "
          f"robot n=7,m=3,p=14 Stepper.step | ≥ {TARGET_ROBOT:,.0f}? |")
    print("|---|---:|---:|---:|---:|:---:|")
    for r in rows:
        print(f"| {r['display']} | {f(r['eq25_step'])} | {f(r['eq25_step_white_noise'])} | {f(r['eq25_simulate'])} "
              f"| {f(r['robot_step'])} | {'yes' if r['robot_meets_target'] else 'no'} |")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "unit": "steps/s", "repeats": a.repeats, "steps": a.steps, "target_robot": TARGET_ROBOT,
        "python": platform.python_version(), "numpy": np.__version__, "solvers": solvers.__name__,
        "rows": rows,
    }, indent=2))
    print(f"\nsaved {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
