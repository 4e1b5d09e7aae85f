"""Beyond the paper: pose tracking and obstacles (issue 23) — every Table 1 network + qp, headless.

    python -m app.study_tasks [--out out/tasks] [--duration 10] [--models ...] [--set NAME=VALUE ...]

At the §5 preset (Panda, heart, the defaults of :class:`robots.control.ExperimentConfig`) each model
runs five scenes:

* ``position``   the paper's eq. (26)–(27) (the §5 accuracy every other scene is compared with);
* ``pose``       track="pose": position and orientation (robots.tasks.pose);
* ``position+2obs``  position with the two spheres below (3 task rows: 4 redundant joints);
* ``pose+2obs``  pose with two spheres (robots.tasks.obstacles): one static beside the wrist, in the
                 way of its motion, and one coming at the elbow at 1.5 cm/s; hard task;
* ``pose+2obs soft``  the same with the soft task (task="soft"), run for every model, so the table
                 shows which networks need it.

"keeps §5 accuracy": the scene's max tracking error ≤ 2 × the model's own ``position`` error (and the
run reached T). Writes ``tasks.md`` (the table) and ``tasks.json`` (the rows).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from app.cli import parse_assignments
from robots.control import Experiment, ExperimentConfig
from robots.loading import load_arm
from solvers import EXACT_MODELS, TABLE1, get_spec

STUDY_MODELS = TABLE1 + EXACT_MODELS
OBSTACLES = "0.445,0.072,0.682,0.05;0.03,0.25,0.66,0.05@0,-0.015,0"
SCENES = {"position": {}, "pose": {"track": "pose"},
          "position+2obs": {"obstacles": OBSTACLES},
          "pose+2obs": {"track": "pose", "obstacles": OBSTACLES},
          "pose+2obs soft": {"track": "pose", "obstacles": OBSTACLES, "task": "soft"}}
KEYS = ("status", "max_tracking_error_m", "max_orientation_error_rad", "min_obstacle_clearance_m",
        "min_capsule_clearance_m", "task_lag_s", "steps_per_second", "message")
ACCURACY_FACTOR = 2.0  # a scene "keeps §5 accuracy" within this factor of the model's own position error


def run_study(base: ExperimentConfig | None = None, models=STUDY_MODELS, scenes=tuple(SCENES),
              progress: bool = False) -> list[dict]:
    """One row (a dict) per model × scene: the summary's keys of KEYS, and ``keeps_accuracy``."""
    base = base or ExperimentConfig()
    robot = load_arm(base)
    rows = []
    for m in models:
        ref = None
        for scene in scenes:
            cfg = replace(base.for_model(m), **SCENES[scene])
            try:
                s = Experiment(cfg, robot).run(progress=progress).summary()
            except ValueError as exc:  # refused before the start
                s = {"status": "refused", "message": str(exc)}
            row = {"model": m, "display": get_spec(m).display, "scene": scene, **{k: s.get(k) for k in KEYS}}
            err = row["max_tracking_error_m"]
            if scene == "position":
                ref = err
            row["keeps_accuracy"] = bool(row["status"] == "done" and err is not None and ref is not None
                                         and err <= ACCURACY_FACTOR * ref)
            rows.append(row)
            if progress:
                print(f"{m:>20} {scene:>15}: {row['status']} e = {err}", file=sys.stderr)
    return rows


def _f(v, fmt):
    return "–" if v is None else format(v, fmt)


def markdown(rows: list[dict]) -> str:
    """The study's table (Markdown)."""
    out = ["| model | scene | status | max ‖w − f(q)‖ [m] | max orientation error [rad] | min clearance [m] | "
           "task lag [s] | keeps §5 accuracy |", "|---|---|---|---:|---:|---:|---:|---|"]
    for r in rows:
        out.append(f"| {r['display']} | {r['scene']} | {r['status']} | {_f(r['max_tracking_error_m'], '.3g')} | "
                   f"{_f(r['max_orientation_error_rad'], '.3g')} | {_f(r['min_obstacle_clearance_m'], '.4f')} | "
                   f"{_f(r['task_lag_s'], '.3g')} | {'yes' if r['keeps_accuracy'] else 'no'} |")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/tasks")
    ap.add_argument("--duration", type=float, default=None, help="T [s] (default: the §5 preset's)")
    ap.add_argument("--models", nargs="+", default=list(STUDY_MODELS))
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    ap.add_argument("--set", action="append", default=[], dest="assign", metavar="NAME=VALUE")
    ns = ap.parse_args(argv)
    values = parse_assignments(ns.assign)
    if ns.duration is not None:
        values["duration"] = ns.duration
    base = ExperimentConfig(**values).validate()
    rows = run_study(base, ns.models, tuple(ns.scenes), progress=True)
    out = Path(ns.out)
    out.mkdir(parents=True, exist_ok=True)
    table = markdown(rows)
    (out / "tasks.md").write_text(table)
    (out / "tasks.json").write_text(json.dumps(rows, indent=1))
    print(table)
    print(f"saved {out / 'tasks.md'}, {out / 'tasks.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
