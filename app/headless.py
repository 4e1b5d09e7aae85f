"""`python -m app --headless [flags]`: one §5 experiment (robot × path × model) without a browser.

Every field of :class:`robots.control.ExperimentConfig` is a flag (generated from the dataclass:
``--t-c 0.01``, ``--joint-limits paper``, ``--zeta none``, ``--stop-on-limit`` ...); ``--help`` lists
them with defaults and choices. Extra flags:

  --plugin FILE  load a network plugin (a .py file or a module; repeatable; docs/MODELS.md)
  --set NAME=VALUE  a field, or a parameter the chosen network declares (``--model znn --activation
                 sign-bi-power --set r=0.5``; repeatable)
  --robot list   print every shipped arm (DOF, joint kinds, end effector, start pose, URDF path)
  --scenario NAME  start from a named scenario (robots.scenarios); ``--scenario list`` lists them.
                   Its values are the defaults, any other flag overrides them; a robot the
                   scenario cannot run on is refused with the reason (exit 2)
  --json         print one JSON object (the run's summary) instead of the readable summary
  --plot DIR     write Figs. 3–8-style PNGs (joint angles, joint velocities, tracking error, residual)
  --compare      also run the six Table 1 models and the exact QP (app.study_robots.STUDY_MODELS),
                 for the residual-of-each-model figure
  --replay FILE  write the run (with --compare: every model, one arm each) as a self-contained HTML
                 replay: the 3D scene with the residual and tracking-error plots (app.lab.replay)

On a first run (numba's cache empty: a fresh checkout or venv) the solver kernels compile; one line
on stderr says so (robots.warmup.CompileWatch), never on stdout, so ``--json`` stays one object.

Exit codes: 0 the run reached T within the joint limits; 1 it diverged, hit a singular pose, left
the joint limits, became infeasible or the path was out of reach; 2 a usage error (unknown name,
out-of-range value, dt ≥ t_c, ...).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict

from app.cli import (
    add_config_flags,
    add_plugin_flag,
    add_scenario_flag,
    add_set_flag,
    apply_assignments,
    config_from_args,
    preload_plugins,
    prog_name,
    robot_list_requested,
    scenario_defaults,
)
from robots.control import Experiment, ExperimentConfig
from robots.warmup import CompileWatch
from solvers import get_spec

COMPILE_NOTICE = "compiling the solver kernels (first run only: numba caches them) …"


def build_parser(defaults: ExperimentConfig | None = None) -> argparse.ArgumentParser:
    """The argparse parser, generated from ExperimentConfig's fields (plus --scenario, --json, --plot,
    --compare); ``defaults`` (e.g. a scenario's values) replace the dataclass defaults."""
    ap = argparse.ArgumentParser(
        prog=prog_name("python -m app --headless"),
        description="Run one §5 kinematic-control experiment (paper eq. 26–30) without a browser.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    add_scenario_flag(ap)
    add_plugin_flag(ap)
    add_set_flag(ap)
    add_config_flags(ap.add_argument_group("experiment (robots.control.ExperimentConfig)"), defaults)
    o = ap.add_argument_group("output")
    o.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    o.add_argument("--plot", metavar="DIR", default=None, help="write Figs. 3–8-style PNGs into DIR")
    o.add_argument("--compare", action="store_true",
                   help="also run the Table 1 models and qp (residual of each model; with --plot a figure)")
    o.add_argument("--replay", metavar="FILE", default=None,
                   help="write an HTML replay of the run(s): the 3D scene with the ‖ε‖ and ‖p − w‖ plots")
    return ap


def _clean(obj):
    """JSON-safe: NaN/inf → None."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def format_summary(s: dict) -> str:
    def g(key, unit="", fmt=".3g"):
        v = s.get(key)
        return "n/a" if v is None else f"{v:{fmt}}{unit}"

    lines = [
        f"{s['robot']} / {s['path']} / {get_spec(s['model']).display}  ({s['robot_source']})",
        f"  scenario                 {s.get('scenario') or 'none'}; task {s['task']}, guard "
        f"{'on (ours)' if s['guard'] else 'off'}",
        f"  status                   {s['status']}: {s['message']}",
        f"  tracking error  max      {g('max_tracking_error_m', ' m')}",
        f"                  rms      {g('rms_tracking_error_m', ' m')}",
        f"                  final    {g('final_tracking_error_m', ' m')}",
        f"  residual median (t≥t_c)  {g('median_residual_after_tc')}",
        f"  joint-limit violation    {g('max_joint_limit_violation_rad', ' rad')}",
        f"  ‖q(T) − q₀‖              {g('return_to_start_error_rad', ' rad')}",
        f"  task lag (> 1 mm)        {g('task_lag_s', ' s')}",
        f"  min limit margin         {g('min_limit_margin_rad', ' rad')} (joint {s['min_limit_margin_joint']})",
        f"  band entered (joints)    {', '.join(map(str, s['band_entered'])) or 'none'}",
        f"  max |q̇| applied          {g('max_abs_qdot_rad_s', ' rad/s')}"
        + ("  EXCEEDS the bound" if s["qdot_bound_exceeded"] else ""),
        f"  max |q̇| commanded        {g('max_unguarded_qdot_rad_s', ' rad/s')} "
        f"(guard active {100 * s['guard_active_fraction']:.1f} % of steps)",
        f"  min σ_min(J)             {g('min_sigma_min_J', ' m/rad')}",
        f"  steps                    {s['steps']} ({g('steps_per_second', ' steps/s', '.0f')})",
    ]
    if s.get("plant") == "mujoco":  # robots.plant: the tracking figures above are the simulated arm's
        lines += [f"  plant mujoco             servo error {g('servo_error_rad', ' rad')}, max |τ|/effort "
                  f"{g('max_torque_ratio')}, contacts {s['contacts']} steps (obstacle {s['contacts_obstacle']}, "
                  f"self {s['contacts_self']}), velocity clamp {s['velocity_clamp_steps']} steps"]
    return "\n".join(lines)


def _compile_notice(_name: str) -> None:
    print(COMPILE_NOTICE, file=sys.stderr, flush=True)


def _eq25(cfg: ExperimentConfig, as_json: bool) -> int:
    """``--problem eq25``: one network on eq. (25) (§4), its figures against x* (app.sweep.eq25)."""
    from app.sweep.eq25 import run as run_eq25

    status, message, metrics = run_eq25(cfg)
    summary = {"problem": "eq25", "model": cfg.model, "status": status, "message": message, **metrics,
               "config": cfg.to_dict()}
    if as_json:
        print(json.dumps(_clean(summary)))
    else:
        for k, v in summary.items():
            if k != "config":
                print(f"{k:26s} {v}")
    return 0 if status == "done" else 1


def main(argv: list[str] | None = None) -> int:
    with CompileWatch(on_first=_compile_notice):  # one stderr line if (and when) numba compiles
        return _main(argv)


def _main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        preload_plugins(argv)
        scenario, defaults = scenario_defaults(argv)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if scenario == "list":
        from robots.scenarios import describe

        print(describe())
        return 0
    if robot_list_requested(argv):
        from robots.loading import describe_arms

        print(describe_arms())
        return 0
    parser = build_parser(defaults)
    try:
        ns = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2): argparse already printed
        return int(exc.code or 0)
    cfg = config_from_args(ns)
    try:
        cfg = apply_assignments(cfg, ns.assign)
        if scenario is not None:
            from robots.scenarios import scenario_config

            cfg = scenario_config(scenario, **asdict(cfg))  # refuses a robot it cannot run on
        if cfg.problem == "eq25":  # the §4 numerical example (no robot): app.sweep.eq25's run, §4's preset
            from app.sweep.eq25 import start_config

            return _eq25(start_config(cfg, argv).validate(), ns.json)
        ex = Experiment(cfg)
    except (ValueError, RuntimeError) as exc:
        if ns.json:
            print(json.dumps(_clean({"status": "error", "message": str(exc), "diverged": False,
                                     "config": cfg.to_dict()})))
        else:
            print(f"error: {exc}", file=sys.stderr)
        return 2
    for w in ex.warnings:
        print(f"warning: {w}", file=sys.stderr)
    from numba.core.errors import NumbaError

    try:
        result = ex.run(progress=not ns.json)
    except NumbaError as exc:  # a plugin's function numba cannot compile: shortened, naming it
        from solvers.plugins import numba_failure

        msg = numba_failure(get_spec(cfg.solver_model), exc)  # type: ignore[arg-type]
        print(json.dumps({"status": "error", "message": msg}) if ns.json else f"error: {msg}",
              file=sys.stdout if ns.json else sys.stderr)
        return 2
    summary = {"scenario": scenario, **result.summary(), "warnings": ex.warnings}
    compare = {}
    if ns.compare:
        from app.study_robots import compare_models

        compare = compare_models(cfg, ex.robot, progress=not ns.json)
        compare[cfg.model] = result
        summary["compare"] = {m: {k: r.summary()[k] for k in ("status", "max_tracking_error_m",
                                                              "median_residual_after_tc",
                                                              "max_joint_limit_violation_rad")}
                              for m, r in compare.items()}
    if ns.plot:
        from app.study_robots import plot_experiment

        summary["figures"] = [str(p) for p in plot_experiment(result, ns.plot, compare or None)]
    if ns.replay:
        from pathlib import Path

        from app.lab.replay import replay_run

        runs = [result] + [r for m, r in compare.items() if m != cfg.model]
        out = Path(ns.replay)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(replay_run(runs, ex.robot), encoding="utf-8")
        summary["replay"] = str(out)
    if ns.json:
        print(json.dumps(_clean(summary)))
    else:
        print(format_summary(summary))
        for m, c in summary.get("compare", {}).items():
            print(f"  compare {get_spec(m).display:14s} {c['status']:9s} max err {c['max_tracking_error_m']} "
                  f"median residual {c['median_residual_after_tc']}")
        for p in summary.get("figures", []) + ([summary["replay"]] if "replay" in summary else []):
            print(f"  wrote {p}")
    return 0 if result.status == "done" else 1
