"""Robot-side sections run on the project's sweep engine (app.sweep, dask.distributed).

A section's full compute runs ``python -m app.sweep ARGV --out out/reproduce/sweeps/NAME`` (resumable: a
re-run skips the rows already there) and keeps the columns below of each row; ``--check`` re-runs a
few of its configurations in-process (``app.sweep.engine.run_task``, the same function the workers run).
"""

from __future__ import annotations

from pathlib import Path

from .fmt import clean

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "out" / "reproduce" / "sweeps"
KEEP = ("status", "max_tracking_error_m", "rms_tracking_error_m", "median_residual_after_tc",
        "max_joint_limit_violation_rad", "return_to_start_error_rad", "simulated_time_s", "message")
KEYS = ("robot", "path", "model", "integrator", "dt", "seed", "noise", "gamma", "t_c", "noise_amplitude", "kp", "zeta",
        "euler_clamp")


def row_id(cfg) -> str:
    vals = [(k, getattr(cfg, k)) for k in KEYS]
    return " | ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in vals)


def slim(row: dict, cfg) -> dict:
    """The kept columns of a sweep row; the keys from its ExperimentConfig ``cfg``."""
    out = {"id": row_id(cfg), **{k: clean(getattr(cfg, k)) for k in KEYS}, **{k: clean(row.get(k)) for k in KEEP}}
    if isinstance(out.get("message"), str):
        out["message"] = out["message"][:160]
    return out


def run_sweep(name: str, argv: list[str], progress: bool = True) -> list[dict]:
    """Run (or resume) the sweep ``argv`` into OUT/name; returns its slimmed rows."""
    from app.sweep.__main__ import main as sweep_main
    from app.sweep.grid import build_sweep
    from app.sweep.store import read_rows

    out = OUT / name
    code = sweep_main([*argv, "--out", str(out), *([] if progress else ["--no-progress"])])
    if code != 0:
        raise RuntimeError(f"sweep {name} failed (exit {code}): python -m app.sweep {' '.join(argv)} --out {out}")
    sweep = build_sweep(*_split(argv))
    by_hash = dict(zip(sweep.hashes(), sweep.configs, strict=True))
    return [slim(r, by_hash[r["config_hash"]]) for r in read_rows(out) if r["config_hash"] in by_hash]


def _split(argv: list[str]) -> tuple[list[str], list[str], str | None]:
    grid, sets, scenario = [], [], None
    it = iter(argv)
    for a in it:
        if a == "--grid":
            grid.append(next(it))
        elif a == "--set":
            sets.append(next(it))
        elif a == "--scenario":
            scenario = next(it)
    return grid, sets, scenario


def check_rows(argv: list[str], pick) -> list[dict]:
    """Re-run in-process the configurations of sweep ``argv`` for which ``pick(config)`` is true."""
    from app.sweep.engine import run_task
    from app.sweep.grid import build_sweep

    sweep = build_sweep(*_split(argv))
    return [slim(run_task(c.to_dict()), c) for c in sweep.configs if pick(c)]


def stored(data: dict, **match) -> list[dict]:
    """The rows of ``data`` whose fields equal ``match``."""
    return [r for r in data["rows"] if all(r.get(k) == v for k, v in match.items())]
