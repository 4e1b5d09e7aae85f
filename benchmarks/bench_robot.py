"""Steps per second of the §5 robot loop, every model × arm × task, with pink beside it in the same run.

    python benchmarks/bench_robot.py [--robots panda,rizon4,ur5] [--tasks hard,soft] [--steps 3000]
                                     [--repeats 7] [--no-pink] [--parts] [--out out/bench_robot.json]
                                     [--integrators euler,rk4,taylor-zhang] [--plugin FILE [--like MODEL]]

Per row: one warm-up block (numba compile / caches), then ``repeats`` rounds in which every row
(each model on each arm and task, and pink on each arm) runs one block (interleaved), so a burst
of load on this shared machine hits all rows alike. The figure is the median of the blocks'
steps/s (p10–p90 shown too). A block that stops early (diverged / lost track) is reset and
continued, so every block times the same number of steps. Noise amplitude 0.01 (δ = 0.01(cos t +
n̄)) keeps every model running; the per-step work does not depend on the amplitude. The soft task
runs the gradient models with μ = 10 (at μ = 1e4 their forward Euler is unstable at dt = 1e-4;
the per-step work is the same).

pink (``pip install -e '.[bench]'``, benchmarks/bench_pink.py): the same arm, path, start pose
and control period (dt = 1e-4), daqp, a position FrameTask, ConfigurationLimit and VelocityLimit;
"× pink" is a row's median over pink's on the same arm.

``--integrators``: a row per integrator (solvers.integrators; default euler, the paper's): an RK4
step is four Pinocchio calls and four compiled stages. "s per sim. s" is the cost of one simulated
second at dt = 1e-4: 1e4 steps / (steps/s).

``--plugin FILE``: the plugin's networks get rows too (issue 17: compiled into the same fused step,
no Python call per step), and a line compares each with the built-in model it most resembles
(``--like``; default znn for a zeroing plugin, gnn for a gradient one), measured in the same run.

``--scenes position,pose,obstacles3`` (issue 23; default position): a row per scene — ``pose``
(track="pose", 6 equality rows) and ``obstacles3`` (three spheres, robots.tasks.obstacles: one
velocity-damper row per capsule–sphere pair) — in the same run as ``position``, with a line giving
each scene's steps/s as a share of ``position``'s on the same arm, task, model and integrator.

``--parts``: where the time of one step goes (Panda, hard task, SPTC-AN-FOZNN and qp), for the
reference path (``Experiment(fused=False)``: Pinocchio call + frame functions + assembly in
``KinematicQP.update``, then ``Stepper.step``) and the fused one (the Pinocchio call, then the one
compiled call); glue = the whole step − the parts. CPU time (``time.thread_time``), median of blocks.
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
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robots import fused_loop as FL  # noqa: E402
from robots.control import Experiment, ExperimentConfig  # noqa: E402
from robots.loading import load_robot  # noqa: E402
from solvers import GRADIENT_MODELS, MODELS, get_spec  # noqa: E402


def time_block(ex: Experiment, steps: int) -> float:
    done = 0
    tic = time.perf_counter()
    while done < steps:
        if ex.finished:
            ex.reset()
        done += ex.step_many(steps - done)
    return steps / (time.perf_counter() - tic)


def time_pink(loop, steps: int) -> float:
    loop.reset()
    tic = time.perf_counter()
    for _ in range(steps):
        loop.step()
    return steps / (time.perf_counter() - tic)


DT = 1e-4  # ExperimentConfig's default step: the loop's control period


def config(robot: str, model: str, task: str, **kw) -> ExperimentConfig:
    mu = 10.0 if task == "soft" and model in GRADIENT_MODELS else 1e4
    return ExperimentConfig(robot=robot, model=model, task=task, task_weight=mu, noise_amplitude=0.01, **kw)


SCENES = {"position": {}, "pose": {"track": "pose"},
          "obstacles3": {"obstacles": "0.445,0.072,0.682,0.05;0.6,0.4,0.9,0.04;0.5,-0.3,0.8,0.03@0,0.05,0"}}


def stats(rates) -> dict:
    r = np.asarray(rates)
    med = float(np.median(r))
    return {"median_steps_per_s": med, "p10": float(np.percentile(r, 10)), "p90": float(np.percentile(r, 90)),
            "us_per_step": 1e6 / med}


def parts(robot, blocks: int = 9, steps: int = 2000) -> list[dict]:
    """Per-part CPU time of one step [µs] (see the module docstring), reference and fused."""
    out = []
    for model in ("sptc-an-foznn", "qp"):
        ref = Experiment(config(robot.name, model, "hard"), robot, fused=False)
        fus = Experiment(config(robot.name, model, "hard"), robot)
        m, d = robot.model, ref.data
        acc: dict[str, list[float]] = {k: [] for k in ("ref", "snapshot", "pinocchio", "model", "fused", "kernel")}
        lf = fus._fused
        st = fus.stepper
        for b in range(blocks + 1):
            q, x = ref.q.copy(), np.full(ref.n, 0.05)
            timings = {}
            for key, ex in (("ref", ref), ("fused", fus)):
                ex.reset()
                c0 = time.thread_time()
                ex.step_many(steps)
                timings[key] = time.thread_time() - c0
            c0 = time.thread_time()
            for _ in range(steps):
                pin.computeJointJacobiansTimeVariation(m, d, q, x)
            timings["pinocchio"] = time.thread_time() - c0
            c0 = time.thread_time()
            for k in range(steps):
                ref.kqp.update(q, x, k * 1e-4)
            timings["snapshot"] = time.thread_time() - c0
            snap, rst = ref.kqp.snap, ref.stepper
            rst.reset()
            c0 = time.thread_time()
            for k in range(steps):
                rst.step(snap, k * 1e-4)
            timings["model"] = time.thread_time() - c0
            # the compiled call alone, on a frozen Pinocchio state (its q keeps moving; reset each block)
            fus.reset()
            pin.computeJointJacobiansTimeVariation(m, fus.data, fus.q, st.y[:fus.n])
            table = lf.table
            c0 = time.thread_time()
            norec = lf._no_rec
            if st._qp is None:
                stage = lf._robot_stage
                for _ in range(steps):
                    stage(table, 0, norec, 0)
            else:
                st._qp.direct.bind(fus.kqp.snap.H, fus.kqp.snap.rho)
                for _ in range(steps):
                    FL.qp_step_t(table, norec)
            timings["kernel"] = time.thread_time() - c0
            if b:
                for key, v in timings.items():
                    acc[key].append(v / steps * 1e6)
        med = {k: float(np.median(v)) for k, v in acc.items()}
        out.append({"model": model, "path": "reference", "whole": med["ref"], "pinocchio": med["pinocchio"],
                    "snapshot": med["snapshot"], "model_step": med["model"],
                    "glue": med["ref"] - med["snapshot"] - med["model"]})
        out.append({"model": model, "path": "fused", "whole": med["fused"], "pinocchio": med["pinocchio"],
                    "compiled_call": med["kernel"], "glue": med["fused"] - med["pinocchio"] - med["kernel"]})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", default="panda,rizon4,ur5")
    ap.add_argument("--tasks", default="hard,soft")
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--pink-steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--path", default="heart")
    ap.add_argument("--no-pink", action="store_true")
    ap.add_argument("--parts", action="store_true", help="also the per-part table (Panda)")
    ap.add_argument("--out", default="out/bench_robot.json")
    ap.add_argument("--integrators", default="euler", help="comma-separated (solvers.INTEGRATORS); default euler")
    ap.add_argument("--plugin", action="append", default=[], metavar="FILE", help="a network plugin (repeatable)")
    ap.add_argument("--like", default=None, help="the built-in model a plugin is compared with")
    ap.add_argument("--scenes", default="position", help=f"comma-separated of {', '.join(SCENES)} (issue 23)")
    ns = ap.parse_args(argv)
    plugin_models: list[str] = []
    if ns.plugin:
        from solvers.plugins import load

        for f in ns.plugin:
            plugin_models += [net.name for net in load(f)]
    integrators = [i for i in ns.integrators.split(",") if i]
    robots = {name: load_robot(name, offline=True) for name in ns.robots.split(",")}
    models = [m for m in ns.models.split(",") if m]
    likes = {m: ns.like or ("znn" if get_spec(m).family == "zeroing" else "gnn") for m in plugin_models}
    models += [m for m in plugin_models + list(likes.values()) if m not in models]
    rows: dict[tuple, object] = {}
    for rname, rob in robots.items():
        for task in ns.tasks.split(","):
            for m in models:
                for integ in integrators if m != "qp" else ["euler"]:
                    for scene in ns.scenes.split(","):
                        key = (rname, task, m, integ) + ((scene,) if scene != "position" else ())
                        rows[key] = Experiment(config(rname, m, task, path=ns.path, integrator=integ,
                                                      **SCENES[scene]), rob)
        if not ns.no_pink:
            from benchmarks.bench_pink import make_pink_loop

            rows[(rname, "pink", "pink", "–")] = make_pink_loop(rname)
    for key, obj in rows.items():  # warm-up
        time_pink(obj, 50) if key[2] == "pink" else time_block(obj, 500)
    blocks: dict[tuple, list[float]] = {key: [] for key in rows}
    for _ in range(ns.repeats):
        for key, obj in rows.items():
            blocks[key].append(time_pink(obj, ns.pink_steps) if key[2] == "pink" else time_block(obj, ns.steps))
    table = [{"robot": k[0], "task": k[1], "model": k[2], "integrator": k[3],
              "scene": k[4] if len(k) > 4 else "position", **stats(v),
              "s_per_sim_s": 1.0 / (DT * stats(v)["median_steps_per_s"])} for k, v in blocks.items()]
    pink = {r["robot"]: r["median_steps_per_s"] for r in table if r["model"] == "pink"}
    for r in table:
        r["x_pink"] = r["median_steps_per_s"] / pink[r["robot"]] if r["robot"] in pink else None
    load = os.getloadavg()
    print(f"Robot loop, path {ns.path}, dt = 1e-4, {ns.steps} steps × {ns.repeats} interleaved blocks "
          f"(pink: {ns.pink_steps}); load average {load[0]:.1f} / {load[1]:.1f}\n")
    print("| robot | task | scene | model | family | integrator | steps/s (median) | p10 | p90 | µs/step "
          "| s per sim. s | × pink |")
    print("|---|---|---|---|---|---|---:|---:|---:|---:|---:|---:|")
    for r in table:
        fam = "pink 4 + daqp" if r["model"] == "pink" else get_spec(r["model"]).family
        name = "pink" if r["model"] == "pink" else get_spec(r["model"]).display
        xp = f"{r['x_pink']:.1f}×" if r["x_pink"] is not None else "–"
        print(f"| {r['robot']} | {r['task'] if r['model'] != 'pink' else '–'} | {r['scene']} | {name} | {fam} | "
              f"{r['integrator']} | "
              f"{r['median_steps_per_s']:,.0f} | {r['p10']:,.0f} | {r['p90']:,.0f} | {r['us_per_step']:.2f} | "
              f"{r['s_per_sim_s']:.2f} | {xp} |")
    for r in table:
        if r["scene"] == "position" or r["model"] == "pink":
            continue
        base = next(b for b in table if b["scene"] == "position" and all(b[k] == r[k] for k in
                                                                           ("robot", "task", "model", "integrator")))
        share = 100 * r["median_steps_per_s"] / base["median_steps_per_s"]
        print(f"scene {r['scene']} on {r['robot']}/{r['task']}/{r['model']}/{r['integrator']}: "
              f"{r['median_steps_per_s']:,.0f} steps/s = {share:.0f} % of position "
              f"({base['median_steps_per_s']:,.0f}) in the same run")
    for m, like in likes.items():
        for r in table:
            if r["model"] != m:
                continue
            base = next(b for b in table if b["model"] == like and b["robot"] == r["robot"] and b["task"] == r["task"]
                        and b["integrator"] == r["integrator"])
            ratio = r["median_steps_per_s"] / base["median_steps_per_s"]
            print(f"plugin {m} on {r['robot']}/{r['task']}/{r['integrator']}: {r['median_steps_per_s']:,.0f} steps/s "
                  f"= {100 * ratio:.0f} % of {like} ({base['median_steps_per_s']:,.0f}) in the same run")
    part_rows = parts(robots.get("panda") or load_robot("panda", offline=True)) if ns.parts else []
    if part_rows:
        print("\nPer part (Panda, hard task, CPU µs per step, median of blocks):\n")
        print("| model | path | whole step | Pinocchio call | snapshot (incl. Pinocchio) | model step | "
              "compiled call | glue |")
        print("|---|---|---:|---:|---:|---:|---:|---:|")
        for p in part_rows:
            cells = [f"{p[k]:.2f}" if k in p else "–"
                     for k in ("whole", "pinocchio", "snapshot", "model_step", "compiled_call", "glue")]
            print(f"| {get_spec(p['model']).display} | {p['path']} | " + " | ".join(cells) + " |")
    out = Path(ns.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "path": ns.path, "steps": ns.steps, "repeats": ns.repeats, "rows": table, "parts": part_rows,
        "load_average": load, "python": sys.version.split()[0], "machine": platform.machine(),
        "cpu_count": os.cpu_count(), "date": time.strftime("%Y-%m-%d %H:%M"),
    }, indent=1))
    print(f"\nsaved {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
