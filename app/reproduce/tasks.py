"""REPRODUCTION "Beyond the paper: pose tracking and obstacles" (issue 23; ours): app.study_tasks's grid.

Every Table 1 network + qp at the §5 preset (Panda heart, ExperimentConfig's defaults) in the five scenes
of :data:`app.study_tasks.SCENES` (position / pose / position + 2 spheres / pose + 2 spheres, hard and
soft task). The rows are :func:`app.study_tasks.run_study`'s. The --check subset (choice, ours): qp and
SPTC-AN-FOZNN on ``pose`` and ``pose+2obs`` over the first 1 s of the path; the full run stores those
rows too (ids ending "| T = 1 s"), so --check compares like with like.
"""

from __future__ import annotations

import time

from app import study_tasks as stt
from robots.control import ExperimentConfig
from solvers import PROPOSED, get_spec

from .fmt import clean, g2, g3, table
from .registry import section

NAME = "tasks"
CHECK_MODELS = ("qp", PROPOSED)
CHECK_SCENES = ("pose", "pose+2obs")
CHECK_T = 1.0
SCENE_LABEL = {"position": "position", "pose": "pose", "position+2obs": "position + 2 spheres",
               "pose+2obs": "pose + 2 spheres, hard", "pose+2obs soft": "pose + 2 spheres, soft"}
DROP = ("steps_per_second",)  # a timing: not stored (--check compares every stored number)


def _rows(duration: float | None, models, scenes, tag: str = "") -> list[dict]:
    base = ExperimentConfig() if duration is None else ExperimentConfig(duration=duration)
    tic = time.process_time()
    rows = []
    for r in stt.run_study(base.validate(), tuple(models), tuple(scenes)):
        row = {"id": " | ".join(x for x in (r["model"], r["scene"], tag) if x),
               **{k: clean(v) for k, v in r.items() if k not in DROP}}
        rows.append(row)
    if rows:
        rows[-1]["cpu_s_batch"] = round(time.process_time() - tic, 1)
    return rows


def _name(m: str) -> str:
    return "qp (exact QP)" if m == "qp" else get_spec(m).display


def render(data: dict) -> dict[str, str]:
    full = [r for r in data["rows"] if not r["id"].endswith("T = 1 s")]
    rows = [[_name(r["model"]), SCENE_LABEL.get(r["scene"], r["scene"]), r["status"], g3(r["max_tracking_error_m"]),
             g3(r["max_orientation_error_rad"]), g3(r["min_obstacle_clearance_m"]), g3(r["task_lag_s"]),
             "yes" if r["keeps_accuracy"] else "no"] for r in full]
    head = ["model", "scene", "status", "max ‖w − f(q)‖ [m]", "max orientation error [rad]",
            "min obstacle clearance, mesh [m]", "task lag [s]", "keeps §5 accuracy (≤ 2× position)"]
    out = {"tasks-table": table(head, rows, "lllrrrrl")}
    models = list(dict.fromkeys(r["model"] for r in full))
    for scene, key in (("pose", "pose"), ("pose+2obs", "hard"), ("pose+2obs soft", "soft")):
        keep = [_name(m) for m in models if any(r["model"] == m and r["scene"] == scene and r["keeps_accuracy"]
                                                for r in full)]
        out[f"tasks.keep.{key}"] = (", ".join(keep) if keep else "none") + f" ({len(keep)} of {len(models)})"
        done = [_name(m) for m in models if any(r["model"] == m and r["scene"] == scene and r["status"] == "done"
                                                for r in full)]
        out[f"tasks.done.{key}"] = (", ".join(done) if done else "none") + f" ({len(done)} of {len(models)})"
    pos = {r["model"]: r for r in full if r["scene"] == "position"}
    an = pos.get(PROPOSED)
    if an:
        out["tasks.an.position.ori"] = f"{g2(an['max_orientation_error_rad'])} rad"
        clear = {r["scene"]: r for r in full if r["model"] == PROPOSED}
        for scene, key in (("position+2obs", "pos2"), ("pose+2obs", "hard"), ("pose+2obs soft", "soft")):
            if scene in clear:
                out[f"tasks.an.{key}.clearance"] = f"{g3(clear[scene]['min_obstacle_clearance_m'])} m"
    return out


@section(NAME, "Beyond the paper: pose tracking and obstacles (issue 23): Table 1 + qp × 5 scenes, Panda heart",
         render, "35 runs of 10 s at dt = 1e-4 + 4 of 1 s; check: 4 runs of 1 s")
def compute(check: bool) -> dict:
    tag = f"T = {CHECK_T:g} s"
    small = _rows(CHECK_T, CHECK_MODELS, CHECK_SCENES, tag)
    if check:
        return {"rows": small}
    rows = _rows(None, stt.STUDY_MODELS, stt.SCENES)
    return {"command": "python -m app.study_tasks", "rows": rows + small}
