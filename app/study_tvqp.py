"""§4 numerical study: the TVQP of eq. (25) solved by the Table 1 models (Figs. 1–2 and a table).

    python -m app.study_tvqp [--out DIR] [--t-end 10] [--dt 1e-3] [--extras] [--models M1,M2] [--plugin FILE]
                             [--integrator euler|rk4|taylor-zhang|rk45|backward-euler [--rtol R --atol A]]

Runs, at the paper's parameters (§4: γ = 2, t_c = 1 s, p = κ = 0.5, ζ = 5Δ, γ₂ = 0, γ₃ = ζ,
ξ = ζ/γ, τ = 1e-8, forward Euler with Δt = 1e-3 s, y₀ = 0), under the three noises of §4
(δ = 0, δ = 0.2 cos t, δ = 0.5 n̄(t)):

* the six models of Table 1 (``solvers.TABLE1``; fractional orders α = 0.5 = ModelParams' default);
* SPTC-AN-FOZNN (``solvers.PROPOSED``) at the three α of Fig. 1 (``solvers.FIG1_ALPHAS``; the paper
  does not name them);
* the other networks of the registry (GNN and ZNN) for reference.

Model lists, display names (table rows, legends) and colours come from the registry ``solvers.MODELS``.

Writes to DIR (default ``out/tvqp``): ``fig1_states.png`` (x₁, x₂ vs t, one column per noise,
exact x* from quadprog dashed), ``fig2_residuals.png`` (‖ε‖ on a log scale per noise), and
``table.md`` / ``table.csv`` with per-run metrics (see :func:`metrics`).

``--extras`` adds the variants used by REPRODUCTION.md to test where the §4 claims do or do not
hold: Δt = 1e-4 s for SPTC-AN-FOZNN (α = 0.5) and SPTC-NT-ZNN (``solvers.CLAIM_BASELINE``, the model
the §4 claim compares against), Δt = 1e-5 s for SPTC-AN-FOZNN over T = 2 s, and, for both models,
the noise-free case with an explicit ζ ∈ {1e-3, 1e-2, 0.1, 1} instead of the rule's ζ = 5Δ = 0.
These are parameter changes of the literal models, not modified models; they are written to
``extras.md`` / ``extras.csv``.

``--integrator`` (ours; ``solvers.integrators``): the same study integrated by RK4, the Taylor–Zhang
formula or scipy's adaptive RK45 (``--rtol``/``--atol``; sampled on the --dt grid) instead of the
paper's forward Euler. RK45 cannot take white noise (an adaptive step has no meaning against a
per-step random sample): its runs skip the δ = 0.5 n̄(t) column, and say so. ``backward-euler`` (ours,
``solvers.stiff``): the stiff-capable implicit reference that finishes where rk45 crawls; same restriction.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from solvers import (
    ALL_INTEGRATORS,
    CLAIM_BASELINE,
    FIG1_ALPHAS,
    NETWORKS,
    PROPOSED,
    TABLE1,
    ModelParams,
    Run,
    get_spec,
    make_noise,
    paper_eq25,
    simulate,
    solve_snapshot,
)
from solvers.integrators import ODE_INTEGRATORS
from solvers.params import resolve_zeta

from .study_tvqp_plots import case_styles, plot_figures  # noqa: F401  (re-exported: the plots' former home)

THRESHOLDS = (1e-3, 1e-5)
# The three noise cases of §4: (key, label, factory).
NOISE_CASES = (
    ("none", "δ = 0", lambda: None),
    ("cos", "δ = 0.2 cos t", lambda: make_noise("cos", 0.2)),
    ("white", "δ = 0.5 n̄(t)", lambda: make_noise("white", 0.5)),
)
ODE_NOISES = ("none", "cos")  # the noise cases rk45 and backward-euler can run: functions of t


def noise_cases(integrator: str = "euler") -> tuple:
    """The §4 noise cases that ``integrator`` can run (rk45, backward-euler: not the white noise)."""
    if integrator in ODE_INTEGRATORS:
        return tuple(c for c in NOISE_CASES if c[0] in ODE_NOISES)
    return NOISE_CASES


@dataclass(frozen=True)
class Integration:
    """How the study integrates: ``integrator`` (solvers.integrators) and rk45's tolerances."""

    integrator: str = "euler"
    rtol: float = 1e-9
    atol: float = 1e-12

    def kwargs(self) -> dict:
        out: dict = {"integrator": self.integrator}
        if self.integrator == "rk45":
            out.update(rtol=self.rtol, atol=self.atol)
        return out


@dataclass(frozen=True)
class Case:
    """One run: a model, its label, a noise key and parameter overrides."""

    model: str
    label: str
    noise: str
    params: dict = field(default_factory=dict)
    dt: float | None = None  # None → the study's --dt
    t_end: float | None = None  # None → the study's --t-end


def paper_cases(integrator: str = "euler") -> list[Case]:
    """The runs of Figs. 1–2: Table 1, PROPOSED at FIG1_ALPHAS, and the other networks for reference."""
    cases = []
    default_alpha = ModelParams().alpha
    references = tuple(m for m in NETWORKS if m not in TABLE1)
    for key, _, _ in noise_cases(integrator):
        for model in TABLE1:
            label = get_spec(model).display
            cases.append(Case(model, f"{label} α={default_alpha:g}" if model == PROPOSED else label, key))
        for a in FIG1_ALPHAS:
            cases.append(Case(PROPOSED, f"{get_spec(PROPOSED).display} α={a:g}", key, {"alpha": a}))
        cases += [Case(m, get_spec(m).display, key) for m in references]
    return cases


def model_cases(models: list[str], integrator: str = "euler") -> list[Case]:
    """``--models``: the §4 runs of the given networks (plugins, the published ones beyond Table 1), with
    CLAIM_BASELINE for the reduction column, under the three noises (rk45: the noises it can run)."""
    names = list(dict.fromkeys([*models, CLAIM_BASELINE]))
    for m in names:
        get_spec(m)  # ValueError listing the models
    return [Case(m, get_spec(m).display, key) for key, _, _ in noise_cases(integrator) for m in names]


def extra_cases(integrator: str = "euler") -> list[Case]:
    """Parameter variants that test the claims (see the module docstring)."""
    cases = []
    name = {m: get_spec(m).display for m in (PROPOSED, CLAIM_BASELINE)}
    for key, _, _ in noise_cases(integrator):
        for model in (PROPOSED, CLAIM_BASELINE):
            cases.append(Case(model, f"{name[model]} dt=1e-4", key, dt=1e-4))
        cases.append(Case(PROPOSED, f"{name[PROPOSED]} dt=1e-5 T=2", key, dt=1e-5, t_end=2.0))
    for z in (1e-3, 1e-2, 1e-1, 1.0):
        for model in (PROPOSED, CLAIM_BASELINE):
            cases.append(Case(model, f"{name[model]} ζ={z:g}", "none", {"zeta": z}))
    return cases


def first_below(t: np.ndarray, r: np.ndarray, thr: float) -> float:
    """First sample time with r < thr (nan if never)."""
    idx = np.flatnonzero(r < thr)
    return float(t[idx[0]]) if idx.size else math.nan


def stays_below(t: np.ndarray, r: np.ndarray, thr: float) -> float:
    """First sample time from which r < thr up to the end of the run (nan if r ends above thr)."""
    above = np.flatnonzero(r >= thr)
    if above.size == 0:
        return float(t[0])
    return float(t[above[-1] + 1]) if above[-1] + 1 < t.size else math.nan


def exact_states(problem, t: np.ndarray) -> np.ndarray:
    """x*(t_k) from quadprog at every sample: (K, n)."""
    n = problem.dims[0]
    return np.array([solve_snapshot(problem.snapshot(tk))[:n] for tk in t])


def series_metrics(t: np.ndarray, r: np.ndarray, x: np.ndarray, x_star: np.ndarray, t_c: float) -> dict:
    """Residual and state-error figures of one sampled series (a pure function of its arrays).

    t: (K,) uniform grid from 0; r: (K,) ‖ε(t_k)‖; x, x_star: (K, n) states and exact solution.
    eps_tc: ‖ε‖ at the sample nearest t = t_c (index round(t_c/Δt)); eps_min_pre: min ‖ε‖ over the
    samples up to and including it; eps_med_post / eps_max_post: median / max ‖ε‖ over the samples
    after it; eps_end: the last ‖ε‖; t_first_X / t_stay_X: first time ‖ε‖ < X / time from which it
    stays below X (nan if never); err_med_post / err_max_post: median / max over the samples after
    t_c of max_i |x_i − x*_i|.
    """
    k_c = int(round(t_c / (t[1] - t[0])))
    post = np.arange(t.size) > k_c
    err = np.abs(x - x_star).max(axis=1)
    out = {
        "eps_tc": float(r[k_c]),
        "eps_min_pre": float(r[: k_c + 1].min()),
        "eps_med_post": float(np.median(r[post])),
        "eps_max_post": float(r[post].max()),
        "eps_end": float(r[-1]),
        "err_med_post": float(np.median(err[post])),
        "err_max_post": float(err[post].max()),
    }
    for thr in THRESHOLDS:
        out[f"t_first_{thr:g}"] = first_below(t, r, thr)
        out[f"t_stay_{thr:g}"] = stays_below(t, r, thr)
    return out


def metrics(run: Run, x_star: np.ndarray, t_c: float) -> dict:
    """:func:`series_metrics` of a run (x_star sampled on run.t)."""
    return series_metrics(run.t, run.residual, run.x, x_star, t_c)


def run_cases(cases: list[Case], t_end: float, dt: float, seed: int, progress: bool = True,
              integration: Integration | None = None):
    """Simulate every case (with ``integration``: None → forward Euler); returns [(case, run, metrics)]."""
    how = (integration or Integration()).kwargs()
    from tqdm import tqdm

    problem = paper_eq25()
    factories = {k: f for k, _, f in NOISE_CASES}
    x_star: dict[tuple[float, float], np.ndarray] = {}
    results = []
    for case in tqdm(cases, desc="runs", unit="run", disable=not progress):
        step = case.dt if case.dt is not None else dt
        horizon = case.t_end if case.t_end is not None else t_end
        run = simulate(problem, model=case.model, dt=step, t_end=horizon, noise=factories[case.noise](), seed=seed,
                       **how, **case.params)
        if (step, horizon) not in x_star:
            x_star[step, horizon] = exact_states(problem, run.t)
        results.append((case, run, metrics(run, x_star[step, horizon], run.params.t_c)))
    return results, x_star


REDUCTION = "reduction_vs_" + CLAIM_BASELINE.replace("-", "_")
COLUMNS = ("noise", "run", "integrator", "dt", "T", "zeta",
           "eps_tc", "eps_min_pre", "eps_med_post", "eps_max_post", "eps_end",
           "t_first_0.001", "t_stay_0.001", "t_first_1e-05", "t_stay_1e-05", "err_med_post", "err_max_post",
           REDUCTION)


def table_rows(results) -> list[dict]:
    """One row per run; the reduction column = 1 − median post-t_c ‖ε‖ / CLAIM_BASELINE's (same noise, same dt)."""
    ref = {(c.noise, r.t[1] - r.t[0]): m["eps_med_post"] for c, r, m in results
           if c.model == CLAIM_BASELINE and not c.params and c.t_end is None}
    rows = []
    for c, r, m in results:
        dt = float(r.t[1] - r.t[0])
        base = ref.get((c.noise, dt))
        zeta = resolve_zeta(r.params, r.bound)[0] if "zeta" in get_spec(c.model).uses else math.nan
        rows.append({
            "noise": {k: lab for k, lab, _ in NOISE_CASES}[c.noise], "run": c.label,
            "integrator": r.info.get("integrator", "euler"), "dt": dt,
            "T": float(r.t[-1]),
            "zeta": zeta, **m,
            REDUCTION: (1.0 - m["eps_med_post"] / base) if base else math.nan,
        })
    return rows


def _fmt(v) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        return f"{v:.3g}" if abs(v) >= 1e-2 or v == 0 else f"{v:.2e}"
    return str(v)


def write_tables(rows: list[dict], stem: Path) -> None:
    stem.parent.mkdir(parents=True, exist_ok=True)
    with open(stem.with_suffix(".csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for row in rows:
            w.writerow({k: row[k] for k in COLUMNS})
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for row in rows:
        lines.append("| " + " | ".join(_fmt(row[k]) for k in COLUMNS) + " |")
    stem.with_suffix(".md").write_text(
        "‖ε‖ = KKT residual (eq. 5) at the sample; post = over (t_c, T]; err = max_i |x_i − x*_i| with x* from "
        "quadprog; t_first/t_stay = first time below / time from which it stays below the threshold (– never); "
        f"reduction = 1 − median post-t_c ‖ε‖ / {get_spec(CLAIM_BASELINE).display}'s.\n\n" + "\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m app.study_tvqp", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="out/tvqp", help="output directory (default: out/tvqp)")
    ap.add_argument("--t-end", type=float, default=10.0, help="simulated time T [s] (default 10)")
    ap.add_argument("--dt", type=float, default=1e-3, help="time step Δt [s] (default 1e-3, §4; rk45: the "
                    "output grid and the gains' divisor floor)")
    ap.add_argument("--integrator", default="euler", choices=ALL_INTEGRATORS,
                    help="euler = the paper's forward Euler (default); rk4, taylor-zhang, rk45, backward-euler: "
                    "ours (solvers.integrators, solvers.stiff; rk45 and backward-euler skip the white-noise case)")
    ap.add_argument("--rtol", type=float, default=1e-9, help="rk45's relative tolerance (default 1e-9)")
    ap.add_argument("--atol", type=float, default=1e-12, help="rk45's absolute tolerance (default 1e-12)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the white noise (default 0)")
    ap.add_argument("--extras", action="store_true", help="also run the dt = 1e-4 and ζ > 0 variants")
    ap.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    ap.add_argument("--models", default=None, metavar="M1,M2",
                    help="instead of the paper's runs: these networks (e.g. nt-znn,vp-znn,ft-znn,sptc-an-foznn), "
                         f"with {CLAIM_BASELINE} for the reduction column")
    from app.cli import add_plugin_flag, preload_plugins

    add_plugin_flag(ap)
    a = ap.parse_args(argv)
    try:
        preload_plugins(list(argv) if argv is not None else sys.argv[1:])
        cases = (model_cases([m.strip() for m in a.models.split(",") if m.strip()], a.integrator) if a.models
                 else paper_cases(a.integrator))
    except ValueError as exc:
        ap.error(str(exc))
    if not (a.dt > 0 and a.t_end > a.dt):
        ap.error(f"need 0 < dt < t_end, got dt = {a.dt}, t_end = {a.t_end}")
    for name in ("rtol", "atol"):
        v = getattr(a, name)
        if not (math.isfinite(v) and v > 0):
            ap.error(f"--{name} must be a finite number > 0, got {v}")
    how = Integration(a.integrator, a.rtol, a.atol)
    if a.integrator in ODE_INTEGRATORS:
        print(f"{a.integrator}: the white-noise case δ = 0.5 n̄(t) is skipped (an adaptive step has no meaning "
              "against a per-step random sample)")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    results, x_star = run_cases(cases, a.t_end, a.dt, a.seed, not a.no_progress, how)
    rows = table_rows(results)
    write_tables(rows, out / "table")
    written = plot_figures(results, x_star[a.dt, a.t_end], a.dt, out) + [out / "table.md", out / "table.csv"]
    if a.extras:
        ex, _ = run_cases(extra_cases(a.integrator), a.t_end, a.dt, a.seed, not a.no_progress, how)
        write_tables(table_rows(ex), out / "extras")
        written += [out / "extras.md", out / "extras.csv"]
    for row in rows:
        print(f"{row['noise']:14s} {row['run']:22s} ‖ε(t_c)‖={row['eps_tc']:.2e}  median post={row['eps_med_post']:.2e}"
              f"  max|x−x*| post={row['err_max_post']:.2e}")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
