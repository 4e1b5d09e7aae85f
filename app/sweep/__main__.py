"""``python -m app.sweep``: parameter sweeps of §5 experiments on Dask.

    python -m app.sweep --grid FIELD=v1,v2 [--grid ...] [--set FIELD=VALUE ...] [--scenario NAME]
                        [--out DIR] [--workers N | --scheduler tcp://HOST:PORT] [--dashboard]
                        [--dry-run] [--force] [--no-progress]
    python -m app.sweep report OUT [--axes X,Y]      tables (markdown, CSV) and PNG figures
    python -m app.sweep map OUT [--to app/sweep/stability_map]   the lab's stability map from a sweep

Exit codes: 0 the sweep is complete (whatever the runs' statuses); 1 the engine failed
(unreachable scheduler, workers without the project); 2 bad input (nothing started);
130 interrupted (finished rows kept: re-run the same command to resume).
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys

from app.cli import prog_name


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog=prog_name("python -m app.sweep"), description="Parameter sweeps of §5 experiments on dask.distributed "
        "(one run per configuration; rows in OUT/results.parquet and OUT/results.csv).",
        epilog="Values: v1,v2,…; integer ranges A..B (seed=0..19); log:LO:HI:N and lin:LO:HI:N for floats "
        "(dt=log:1e-5:1e-3:5); none for optional numbers; true/false for booleans. "
        "Subcommands: `report OUT`, `map OUT` (see their --help).")
    ap.add_argument("--grid", action="append", default=[], metavar="FIELD=VALUES",
                    help="a swept ExperimentConfig field (repeatable; the grid is their product)")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a fixed ExperimentConfig field (repeatable); others keep their defaults")
    ap.add_argument("--scenario", default=None, help="start from a robots.scenarios scenario")
    ap.add_argument("--out", default="out/sweep", help="results folder")
    ap.add_argument("--workers", type=int, default=None,
                    help="local cluster size (default: the number of cores)")
    ap.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                    help="use an existing Dask scheduler (default: env DASK_SCHEDULER_ADDRESS, else a local cluster)")
    ap.add_argument("--dashboard", action="store_true", help="start the local cluster's dashboard (:8787)")
    ap.add_argument("--dry-run", action="store_true", help="print the number of runs and a CPU estimate; run nothing")
    ap.add_argument("--force", action="store_true", help="run in an OUT that holds a different sweep (rows kept)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    from app.cli import add_plugin_flag

    add_plugin_flag(ap)
    return ap


def _run(argv: list[str]) -> int:
    ns = build_parser().parse_args(argv)
    from .engine import EngineError, check_workers, open_client, run_sweep, scheduler_address, ship_plugins
    from .grid import build_sweep
    from .store import ResultStore, read_spec

    try:
        from app.cli import preload_plugins

        preload_plugins(argv)
        sweep = build_sweep(ns.grid, ns.set, ns.scenario)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    address = scheduler_address(ns.scheduler)
    axes = " × ".join(f"{k} ({len(v)})" for k, v in sweep.axes.items())
    if ns.dry_run:
        from .estimate import estimate

        spec = read_spec(ns.out)
        done: set[str] = set()
        if spec is not None:
            from .store import read_rows

            done = {r["config_hash"] for r in read_rows(ns.out)}
        print(f"grid: {axes}")
        workers = ns.workers or (os.cpu_count() or 1)
        print(estimate(sweep.configs, done, sweep.hashes()).text(workers))
        return 0
    command = "python -m app.sweep " + shlex.join(argv)
    try:
        store = ResultStore(ns.out, sweep.spec(), force=ns.force, command=command)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    n_todo = len(sweep.configs) - len(store.done & set(sweep.hashes()))
    where = f"scheduler {address}" if address else f"local cluster, {ns.workers or os.cpu_count()} worker(s)"
    print(f"sweep: {axes} = {len(sweep.configs)} runs, {len(sweep.configs) - n_todo} already in {ns.out}, "
          f"{n_todo} to run on the {where}", flush=True)
    from solvers.plugins import shipped

    from .store import save_plugins

    save_plugins(ns.out, shipped())  # report OUT loads them (the folder keeps their text)
    counts = None
    try:
        with store:
            if n_todo:
                with open_client(ns.workers, address, ns.dashboard) as client:
                    ship_plugins(client)
                    check_workers(client)
                    counts = run_sweep(sweep, store, client, progress=not ns.no_progress)
    except EngineError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"\ninterrupted: {len(store.done & set(sweep.hashes()))} of {len(sweep.configs)} runs stored in "
              f"{ns.out}; re-run the same command to resume", file=sys.stderr)
        return 130
    summary = ", ".join(f"{v} {k}" for k, v in sorted((counts or {}).items())) or "nothing new"
    print(f"done: {summary}; {len(store.rows)} rows in {store.out / 'results.parquet'} and results.csv")
    print(f"report: python -m app.sweep report {shlex.quote(str(ns.out))}")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] == "report":
            from .report import main as report_main

            return report_main(argv[1:])
        if argv and argv[0] == "map":
            from .stability import main as map_main

            return map_main(argv[1:])
        return _run(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2), already printed
        return int(exc.code or 0)


if __name__ == "__main__":
    sys.exit(main())
