"""Outside the paper's envelope: every scenario × model × {literal, soft, guard, soft + guard}.

    python -m app.study_robots envelope [--out out/envelope] [--robots panda rizon4]
                                        [--scenarios ...] [--models ...] [--paper-duration 1]
    python -m app.study_robots soft-weight [--out out/soft_weight]

``envelope`` runs each scenario of :mod:`robots.scenarios` on each of its robots (of ``--robots``)
with the six Table 1 networks, the other zeroing-type models (ZNN) and ``qp``, in four variants:
literal (the paper), soft (``task=soft``, ours), guard (``guard=True``, ours), soft + guard, and
for the zeroing-type models soft + guard + ``euler_clamp`` (ours, solvers.params). The
paper's six cases run for their first ``--paper-duration`` seconds (default 1 s of the 10 s period;
the full runs are the §5 study), the other scenarios for their own (short) durations. It writes
``results.{md,csv,json}`` and ``check.md``: the claim that with soft + guard every zeroing-type
model and ``qp`` keeps 0 rad joint-limit violation, |q̇| ≤ q̇_max at every step and no diverged or
infeasible run, checked row by row.

``soft-weight`` measures how closely the soft task tracks against the hard task as a function of
μ (paper heart, feasible) and how it lags and catches up when the path is not feasible (``fast``).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

from robots.control import Experiment
from robots.loading import load_robot
from robots.scenarios import PAPER_SCENARIOS, SCENARIOS, scenario_config
from robots.specs import PAPER_ROBOTS
from solvers import TABLE1, ZEROING_MODELS

ENVELOPE_MODELS = TABLE1 + tuple(m for m in ZEROING_MODELS if m not in TABLE1) + ("qp",)
VARIANTS: dict[str, dict] = {
    "literal": {},
    "soft": {"task": "soft"},
    "guard": {"guard": True},
    "soft+guard": {"task": "soft", "guard": True},
    # with our earlier addition euler_clamp (solvers.params), zeroing-type models only
    "soft+guard+clamp": {"task": "soft", "guard": True, "euler_clamp": True},
}
CLAMP_VARIANTS = ("soft+guard+clamp",)
CHECKED_MODELS = ZEROING_MODELS + ("qp",)  # the models the soft + guard claim is made for
COLUMNS = ("scenario", "robot", "model", "variant", "status", "max_tracking_error_m", "final_tracking_error_m",
           "max_joint_limit_violation_rad", "max_abs_qdot_rad_s", "qdot_bound_exceeded", "min_limit_margin_rad",
           "min_limit_margin_joint", "band_entered", "task_lag_s", "guard_active_fraction",
           "max_unguarded_qdot_rad_s", "min_sigma_min_J", "simulated_time_s", "message")


def _row(scenario: str, variant: str, s: dict) -> dict:
    row = {k: s.get(k) for k in COLUMNS if k in s}
    row.update(scenario=scenario, variant=variant)
    return row


def run_grid(robots, scenarios, models, variants, paper_duration: float, dt: float | None, progress=True,
             log: Path | None = None):
    """Run the grid; returns the list of rows (one per run, in grid order). ``log``: a JSON-lines file
    that receives each row as soon as it is measured (a long run keeps what it measured)."""
    cases = [(sc, r) for sc in scenarios for r in SCENARIOS[sc].robots if r in robots]
    loaded = {r: load_robot(r) for r in sorted({r for _, r in cases})}
    n_clamp = sum(v in CLAMP_VARIANTS for v in variants)
    total = len(cases) * (len(models) * len(variants) - n_clamp * sum(m not in ZEROING_MODELS for m in models))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, desc="envelope", unit="run")
    rows = []
    for sc, r in cases:
        extra = {"duration": min(paper_duration, 10.0), "period": 10.0} if sc in PAPER_SCENARIOS else {}
        if dt is not None:
            extra["dt"] = dt
        for m in models:
            for v in variants:
                if v in CLAMP_VARIANTS and m not in ZEROING_MODELS:
                    continue  # euler_clamp applies to the zeroing-type models only
                cfg = scenario_config(sc, robot=r, model=m, **extra, **VARIANTS[v])
                s = Experiment(cfg, loaded[r]).run().summary()
                rows.append(_row(sc, v, s))
                if log is not None:
                    with open(log, "a") as fh:
                        fh.write(json.dumps(rows[-1], default=str) + "\n")
                if bar is not None:
                    bar.set_postfix_str(f"{sc}/{r}/{m}/{v}: {s['status']}")
                    bar.update(1)
    if bar is not None:
        bar.close()
    return rows


def check_rows(rows: list[dict], qdot_max: float = 0.65) -> list[str]:
    """The soft + guard claim, row by row: a list of failures (empty: the claim holds)."""
    bad = []
    for r in rows:
        if r["variant"] != "soft+guard" or r["model"] not in CHECKED_MODELS:
            continue
        why = []
        if r["max_joint_limit_violation_rad"] != 0.0:
            why.append(f"limit violation {r['max_joint_limit_violation_rad']:.3g} rad")
        if r["max_abs_qdot_rad_s"] > qdot_max + 1e-9:
            why.append(f"max |q̇| {r['max_abs_qdot_rad_s']:.6g} > {qdot_max}")
        if r["status"] in ("diverged", "infeasible"):
            why.append(f"status {r['status']} ({shown_status(r)}): {r['message']}")
        if why:
            bad.append(f"{r['scenario']}/{r['robot']}/{r['model']}: " + "; ".join(why))
    return bad


def _g(v, unit=""):
    if v is None:
        return "—"
    if isinstance(v, float):
        return "0" if v == 0.0 else f"{v:.2g}{unit}"
    return str(v)


def shown_status(r: dict) -> str:
    """The status, with "lost" for a run stopped by abort_error (status diverged, the state finite)."""
    if r["status"] == "diverged" and str(r.get("message", "")).startswith("tracking error"):
        return "lost"
    return r["status"]


def _cell(r: dict) -> str:
    """status · max error · violation · max |q̇| · min margin."""
    return (f"{shown_status(r)} · {_g(r['max_tracking_error_m'])} · {_g(r['max_joint_limit_violation_rad'])} · "
            f"{_g(r['max_abs_qdot_rad_s'])} · {_g(r['min_limit_margin_rad'])}")


def markdown(rows: list[dict], variants) -> str:
    """One row per scenario × robot × model; one cell per variant."""
    head = "| scenario | robot | model | " + " | ".join(variants) + " |"
    lines = [head, "|" + "---|" * (3 + len(variants))]
    by = {}
    for r in rows:
        by.setdefault((r["scenario"], r["robot"], r["model"]), {})[r["variant"]] = r
    for (sc, rb, m), cells in by.items():
        lines.append(f"| {sc} | {rb} | {m} | " + " | ".join(_cell(cells[v]) if v in cells else "" for v in variants)
                     + " |")
    return "\n".join(lines) + "\n"


def write(rows: list[dict], out: Path, variants) -> list[str]:
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "results.csv", "w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        wr.writeheader()
        wr.writerows(rows)
    (out / "results.json").write_text(json.dumps(rows, indent=1, default=str))
    legend = ("Each cell: status · max tracking error [m] · joint-limit violation [rad] · max |q̇| [rad/s] · "
              "min limit margin [rad]. lost = stopped by abort_error (status diverged, the state finite); "
              "diverged = the network's state blew up\n\n")
    (out / "results.md").write_text(legend + markdown(rows, variants))
    bad = check_rows(rows)
    checked = [r for r in rows if r["variant"] == "soft+guard" and r["model"] in CHECKED_MODELS]
    text = (f"soft + guard, models {', '.join(CHECKED_MODELS)}: {len(checked)} runs, "
            f"{len(checked) - len(bad)} satisfy 0 rad violation, max |q̇| ≤ q̇_max, no diverged/infeasible\n")
    text += "".join(f"- FAILS {b}\n" for b in bad)
    (out / "check.md").write_text(text)
    return bad


def soft_weight(out: Path, weights=(1e2, 1e3, 1e4, 1e5, 1e6), models=("qp", "sptc-an-foznn", "sptc-nt-znn"),
                robots=PAPER_ROBOTS, progress=True) -> list[dict]:
    """Soft vs hard task as a function of μ: feasible (paper heart, first 2 s) and fast (scenario)."""
    loaded = {r: load_robot(r) for r in robots}
    cases = [(f"{r}-heart", r, {"duration": 2.0, "period": 10.0}) for r in robots]
    cases += [("fast", r, {"guard": True}) for r in robots]
    grid = [(c, m, mu) for c in cases for m in models for mu in (None,) + tuple(weights)]
    rows = []
    it = grid
    if progress:
        from tqdm import tqdm

        it = tqdm(grid, desc="soft-weight", unit="run")
    for (sc, r, extra), m, mu in it:
        task = {"task": "hard"} if mu is None else {"task": "soft", "task_weight": mu}
        s = Experiment(scenario_config(sc, robot=r, model=m, **extra, **task), loaded[r]).run().summary()
        rows.append({"scenario": sc, "robot": r, "model": m, "mu": mu, "status": s["status"],
                     "max_tracking_error_m": s["max_tracking_error_m"],
                     "final_tracking_error_m": s["final_tracking_error_m"], "task_lag_s": s["task_lag_s"],
                     "max_unguarded_qdot_rad_s": s["max_unguarded_qdot_rad_s"]})
    out.mkdir(parents=True, exist_ok=True)
    (out / "soft_weight.json").write_text(json.dumps(rows, indent=1))
    lines = ["| scenario | robot | model | μ | status | max error [m] | final error [m] | task lag [s] | "
             "max unguarded |q̇| |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        mu = "hard" if r["mu"] is None else f"{r['mu']:g}"
        lines.append(f"| {r['scenario']} | {r['robot']} | {r['model']} | {mu} | "
                     f"{r['status']} | {_g(r['max_tracking_error_m'])} | {_g(r['final_tracking_error_m'])} | "
                     f"{_g(r['task_lag_s'])} | {_g(r['max_unguarded_qdot_rad_s'])} |")
    (out / "soft_weight.md").write_text("\n".join(lines) + "\n")
    return rows


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "soft-weight":
        ap = argparse.ArgumentParser(prog="python -m app.study_robots soft-weight")
        ap.add_argument("--out", default="out/soft_weight")
        ns = ap.parse_args(argv[1:])
        soft_weight(Path(ns.out))
        print((Path(ns.out) / "soft_weight.md").read_text())
        return 0
    ap = argparse.ArgumentParser(prog="python -m app.study_robots envelope", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/envelope")
    ap.add_argument("--robots", nargs="+", default=list(PAPER_ROBOTS))
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=tuple(SCENARIOS))
    ap.add_argument("--models", nargs="+", default=list(ENVELOPE_MODELS))
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=tuple(VARIANTS))
    ap.add_argument("--paper-duration", type=float, default=1.0,
                    help="seconds of the paper's six cases to run (of their 10 s period)")
    ap.add_argument("--dt", type=float, default=None, help="override every scenario's dt (default: 1e-4)")
    ap.add_argument("--report-only", action="store_true", help="rewrite the tables from OUT/results.json")
    ns = ap.parse_args(argv[1:] if argv and argv[0] == "envelope" else argv)
    out = Path(ns.out)
    if ns.report_only:
        rows = json.loads((out / "results.json").read_text())
        variants = [v for v in VARIANTS if any(r["variant"] == v for r in rows)]
        bad = write(rows, out, variants)
        print((out / "check.md").read_text())
        return 0 if not bad else 1
    out.mkdir(parents=True, exist_ok=True)
    (out / "rows.jsonl").write_text("")
    tic = time.perf_counter()
    try:
        rows = run_grid(ns.robots, ns.scenarios, ns.models, ns.variants, ns.paper_duration, ns.dt,
                        log=out / "rows.jsonl")
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    bad = write(rows, out, ns.variants)
    dt = ns.dt or 1e-4
    steps = sum(round(r["simulated_time_s"] / dt) for r in rows if r.get("simulated_time_s"))
    wall = time.perf_counter() - tic
    with open(out / "check.md", "a") as fh:
        fh.write(f"\n{len(rows)} runs, ≈ {steps:,} steps (at dt = {dt:g}), wall time {wall:.0f} s\n")
    print((out / "check.md").read_text())
    print(f"wrote {out / 'results.md'}, {out / 'results.csv'}, {out / 'results.json'}, {out / 'check.md'}")
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main())
