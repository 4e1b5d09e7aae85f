"""REPRODUCTION "§5 on a physics plant": C4 and C5 on the MuJoCo Panda (ours; docs/PHYSICS.md).

    python -m app.study_physics [--out out/physics] [--duration 10] [--models ...] [--no-diagnosis]
                                [--set NAME=VALUE ...]

C4 (tracking ~1e-4 m) and C5 (joints within limits, back at the start) for the six Table 1
networks and ``qp`` on the Panda heart at the §5 preset (ExperimentConfig's defaults: dt = 1e-4,
T = 10 s, δ = cos t + n̄(t)), each on the kinematic plant (the paper's loop) and on the MuJoCo
plant (robots.plant). Then, for SPTC-AN-FOZNN, what limits the physics figure (the diagnosis):

* the servo: the same run with the servo's natural frequency ×¼ and ×4 (``servo_frequency``);
* the step: MuJoCo's timestep ÷4 (``physics_substeps`` = 4), and the control step ×2 (dt = 2e-4);
* the network: the kinematic plant's figure (the network alone) beside the physics one.

Writes ``results.md`` / ``results.csv`` / ``results.json`` in --out and prints the Markdown.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from dataclasses import replace
from pathlib import Path

from app.cli import parse_assignments
from robots.config import LiveModels
from robots.control import Experiment, ExperimentConfig
from robots.loading import load_arm
from solvers import EXACT_MODELS, MODELS, PROPOSED, TABLE1, get_spec

STUDY_MODELS = TABLE1 + EXACT_MODELS
COLUMNS = ("model", "plant", "variant", "status", "max_tracking_error_m", "rms_tracking_error_m",
           "servo_error_rad", "max_torque_ratio", "contacts", "velocity_clamp_steps",
           "max_joint_limit_violation_rad", "return_to_start_error_rad", "steps_per_second", "message")
C4_TOLERANCE = 1.5e-4  # m: "~1e-4 m" holds when the max tracking error is below this (the kinematic figure 1.1e-4)


def _variants(base: ExperimentConfig) -> list[tuple[str, ExperimentConfig]]:
    f = base.servo_frequency
    return [(f"servo {f / 4:g} Hz", replace(base, servo_frequency=f / 4)),
            (f"servo {4 * f:g} Hz", replace(base, servo_frequency=4 * f)),
            ("MuJoCo step ÷4 (4 substeps)", replace(base, physics_substeps=4 * base.physics_substeps)),
            (f"control step dt = {2 * base.dt:g}", replace(base, dt=2 * base.dt))]


def _row(cfg: ExperimentConfig, robot, variant: str) -> dict:
    s = Experiment(cfg, robot).run().summary()
    s["plant"], s["variant"] = cfg.plant, variant
    return s


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.3g}"
    return "—" if v is None else str(v)


def write_tables(rows: list[dict], out: Path) -> str:
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "results.csv", "w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        wr.writeheader()
        for r in rows:
            wr.writerow({k: r.get(k) for k in COLUMNS})
    short = COLUMNS[:-1]
    lines = ["| " + " | ".join(short) + " | C4 (< 1.5e-4 m) | C5 (0 violation) |", "|" + "---|" * (len(short) + 2)]
    for r in rows:
        shown = {**r, "model": get_spec(r["model"]).display} if r.get("model") in MODELS else r
        e = r.get("max_tracking_error_m")
        c4 = "yes" if r.get("reached_end") and e is not None and e < C4_TOLERANCE else "no"
        c5 = "yes" if r.get("reached_end") and r.get("max_joint_limit_violation_rad") == 0.0 else "no"
        lines.append("| " + " | ".join(_fmt(shown.get(k)) for k in short) + f" | {c4} | {c5} |")
    md = "\n".join(lines) + "\n"
    (out / "results.md").write_text(md)
    (out / "results.json").write_text(json.dumps(rows, indent=1, default=str))
    return md


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m app.study_physics", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/physics")
    ap.add_argument("--duration", type=float, default=None, help="run length [s] (default: the preset's 10 s)")
    ap.add_argument("--models", nargs="+", default=list(STUDY_MODELS), choices=LiveModels())
    ap.add_argument("--no-diagnosis", action="store_true", help="skip the servo / step variants")
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE", help="any other ExperimentConfig field")
    ns = ap.parse_args(argv)
    try:
        values = parse_assignments(ns.set)
        if ns.duration is not None:
            values["duration"] = ns.duration
        base = ExperimentConfig(**{"robot": "panda", "path": "heart", **values}).validate()
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    robot = load_arm(base)
    rows = []
    for m in ns.models:
        for plant in ("kinematic", "mujoco"):
            rows.append(_row(replace(base, plant=plant).for_model(m), robot, "preset"))
            r = rows[-1]
            print(f"{m:16s} {plant:9s} {r['status']:9s} max error {_fmt(r['max_tracking_error_m'])} m",
                  file=sys.stderr, flush=True)
    if not ns.no_diagnosis and PROPOSED in ns.models:
        phys = replace(base, plant="mujoco").for_model(PROPOSED)
        for name, cfg in _variants(phys):
            rows.append(_row(cfg, robot, name))
            print(f"{PROPOSED} {name}: {rows[-1]['status']} {_fmt(rows[-1]['max_tracking_error_m'])}",
                  file=sys.stderr, flush=True)
    print(write_tables(rows, Path(ns.out)))
    print(f"wrote {Path(ns.out) / 'results.md'}, results.csv, results.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
