"""§4 sections of REPRODUCTION.md: eq. (25) solved by the Table 1 models (app.study_tvqp), per integrator."""

from __future__ import annotations

import time

import numpy as np

from app import study_tvqp as st
from solvers import CLAIM_BASELINE, PROPOSED, get_spec

from .fmt import clean, g2, g3, pct, table
from .registry import section

NOISE_LABEL = {k: lab for k, lab, _ in st.NOISE_CASES}
NOISE_KEY = {lab: k for k, lab, _ in st.NOISE_CASES}
METRICS = ("eps_tc", "eps_min_pre", "eps_med_post", "eps_max_post", "eps_end", "err_med_post", "err_max_post",
           "t_first_0.001", "t_first_1e-05")
AN, NT = get_spec(PROPOSED).display, get_spec(CLAIM_BASELINE).display
AN05 = f"{AN} α=0.5"


def run_rows(cases: list[st.Case], tag: str = "", integration: st.Integration | None = None, dt: float = 1e-3,
             t_end: float = 10.0) -> list[dict]:
    """Simulate ``cases`` (app.study_tvqp.run_cases) → JSON rows with an ``id`` (noise | label | tag)."""
    tic = time.process_time()
    results, _ = st.run_cases(cases, t_end, dt, 0, True, integration)
    rows = []
    for (c, r, _), row in zip(results, st.table_rows(results), strict=True):
        rid = " | ".join(x for x in (c.noise, c.label, tag) if x)
        rows.append({"id": rid, "noise": c.noise, "model": c.model, "label": c.label, "integrator": row["integrator"],
                     "dt": row["dt"], "T": row["T"], **{k: clean(row[k]) for k in METRICS},
                     "nfev": r.info.get("nfev"), "unconverged": r.info.get("unconverged")})
    if rows:
        rows[-1]["cpu_s_batch"] = round(time.process_time() - tic, 1)  # not compared by --check (a timing)
    return rows


def by_id(data: dict) -> dict[str, dict]:
    return {r["id"]: r for r in data["rows"]}


# ---- the paper's runs (Figs. 1–2) -----------------------------------------------------------------------------


def render_paper(data: dict) -> dict[str, str]:
    rows = [[NOISE_LABEL[r["noise"]], r["label"], g3(r["eps_tc"]), g3(r["eps_med_post"]), g3(r["eps_max_post"]),
             g3(r["eps_end"]), g3(r["err_max_post"])] for r in data["rows"]]
    out = {"s4-paper-table": table(["noise", "model", "‖ε(t_c)‖", "median ‖ε‖ post", "max ‖ε‖ post", "‖ε(T)‖",
                                    "max err post"], rows)}
    ids = by_id(data)
    red = []
    others = [m for m in ("sptc-nt-znn", "ptc-foznn", "nifznn", "fo-gnn", "pragnn", "znn")]
    for key, lab, _ in st.NOISE_CASES:
        an = ids.get(f"{key} | {AN05}")
        if an is None:
            continue
        for metric, name in (("eps_tc", "‖ε(t_c)‖"), ("eps_med_post", "median post"), ("eps_max_post", "max post")):
            cells = []
            for m in others:
                o = ids.get(f"{key} | {get_spec(m).display}")
                cells.append(pct(1 - an[metric] / o[metric]) if o and o[metric] else "–")
            red.append([lab, name, *cells])
    out["s4-reduction-table"] = table(["noise", "metric", *[f"vs {get_spec(m).display}" for m in others]], red)
    for key in ("none", "cos", "white"):
        an = ids.get(f"{key} | {AN05}")
        nt = ids.get(f"{key} | {NT}")
        if an:
            out[f"s4.{key}.an.eps_tc"] = g2(an["eps_tc"])
            out[f"s4.{key}.an.med_post"] = g3(an["eps_med_post"])
            out[f"s4.{key}.an.end"] = g3(an["eps_end"])
            out[f"s4.{key}.an.t_first_1e-3"] = f"{an['t_first_0.001']:.3f}" if an["t_first_0.001"] else "–"
        if an and nt:
            out[f"s4.{key}.red_med_vs_nt"] = pct(1 - an["eps_med_post"] / nt["eps_med_post"])
    return out


@section("s4-paper", "§4, eq. (25): the paper's runs (Table 1, Fig. 1's α, GNN, ZNN), Euler, Δt = 1e-3",
         render_paper, "≈ 15 s CPU; check: 2 runs")
def compute_paper(check: bool) -> dict:
    cases = st.paper_cases()
    if check:  # the cell the issue names (SPTC-AN-FOZNN's ‖ε(T)‖ under 0.2 cos t) and its baseline
        cases = [c for c in cases if c.noise == "cos" and c.label in (AN05, NT)]
    return {"command": "python -m app.study_tvqp", "rows": run_rows(cases)}


# ---- parameter variants (claims a, b) -------------------------------------------------------------------------


def extra_cases() -> list[st.Case]:
    base = [st.Case(PROPOSED, AN05, k) for k, _, _ in st.NOISE_CASES]
    return base + st.extra_cases()


def render_extras(data: dict) -> dict[str, str]:
    ids = by_id(data)
    rows = []
    for key, lab, _ in st.NOISE_CASES:
        cells = [lab]
        for suffix in ("α=0.5", "dt=1e-4", "dt=1e-5 T=2"):
            r = ids.get(f"{key} | {AN} {suffix}")
            cells += [g2(r["eps_tc"]), g2(r["eps_med_post"])] if r else ["–", "–"]
        rows.append(cells)
    out = {"s4-claim-b-table": table(["noise", "‖ε(t_c)‖ Δt=1e-3", "median post Δt=1e-3", "‖ε(t_c)‖ Δt=1e-4",
                                      "median post Δt=1e-4", "‖ε(t_c)‖ Δt=1e-5", "median post Δt=1e-5 (T=2)"], rows)}
    zrows = []
    out_z: dict[str, str] = {}
    for z in ("0.001", "0.01", "0.1", "1"):
        a, n = ids.get(f"none | {AN} ζ={z}"), ids.get(f"none | {NT} ζ={z}")
        zrows.append([f"ζ = {z}", g2(a["eps_med_post"]) if a else "–", g2(n["eps_med_post"]) if n else "–"])
        if a and n:
            out_z[f"s4x.zeta{z}.an"], out_z[f"s4x.zeta{z}.nt"] = g2(a["eps_med_post"]), g2(n["eps_med_post"])
    out["s4-zeta-table"] = table(["noise-free, explicit ζ", f"{AN} median post", f"{NT} median post"], zrows, "lrr")
    out.update(out_z)
    for key in ("none", "cos", "white"):
        for suffix, tag in (("dt=1e-4", "dt4"), ("dt=1e-5 T=2", "dt5")):
            r = ids.get(f"{key} | {AN} {suffix}")
            if r:
                out[f"s4x.{key}.{tag}.eps_tc"] = g2(r["eps_tc"])
                out[f"s4x.{key}.{tag}.med_post"] = g2(r["eps_med_post"])
                out[f"s4x.{key}.{tag}.end"] = g2(r["eps_end"])
    return out


@section("s4-extras", "§4 variants: Δt = 1e-4 and 1e-5, explicit ζ (claims a, b)", render_extras,
         "≈ 2 min CPU; check: 1 run")
def compute_extras(check: bool) -> dict:
    cases = extra_cases()
    if check:
        cases = [c for c in cases if c.label == f"{AN} ζ=0.1"]
    return {"command": "python -m app.study_tvqp --extras", "rows": run_rows(cases)}


# ---- integrators (ours) ---------------------------------------------------------------------------------------

# The rows this section generates: euler, taylor-zhang and rk4 at 5e-4 (unchanged by the stage-time fix),
# rk4 at dt = 1e-3 (measured before that fix at first) and the stiff reference (ours).
INTEG_RUNS = (("euler", 1e-3), ("taylor-zhang", 1e-3), ("rk4", 5e-4), ("rk4", 1e-3), ("backward-euler", 1e-3))


def integ_rows(check: bool) -> list[dict]:
    rows = []
    for integ, dt in INTEG_RUNS:
        if check and not (integ == "rk4" and dt == 1e-3):
            continue
        pairs = ((PROPOSED, AN), (CLAIM_BASELINE, NT))
        cases = [st.Case(m, lab, k) for k, _, _ in st.noise_cases(integ) for m, lab in pairs]
        if check:
            cases = [c for c in cases if c.noise == "cos"]
        rows += run_rows(cases, f"{integ} {dt:g}", st.Integration(integ), dt)
    return rows


def agreement(t_end: float = 0.99) -> list[dict]:
    """max_k |y_k − y_k(rk45, rtol 1e-9)| over [0, t_end], noise-free, for backward-euler and rk4 (dt = 1e-3)."""
    from solvers import paper_eq25, simulate

    out = []
    for model in (PROPOSED, CLAIM_BASELINE):
        ref = simulate(paper_eq25(), model=model, dt=1e-3, t_end=t_end, integrator="rk45")
        for integ in ("backward-euler", "rk4", "euler"):
            run = simulate(paper_eq25(), model=model, dt=1e-3, t_end=t_end, integrator=integ)
            out.append({"id": f"agree | {model} | {integ}", "model": model, "integrator": integ, "T": t_end,
                        "max_abs_dy": float(np.abs(run.y - ref.y).max()),
                        "max_abs_y": float(np.abs(ref.y).max())})
    return out


def render_integ(data: dict) -> dict[str, str]:
    ids = by_id(data)
    rows = []
    out_vals: dict[str, str] = {}
    for key, lab, _ in st.NOISE_CASES:
        for integ, dt in INTEG_RUNS:
            a, n = ids.get(f"{key} | {AN} | {integ} {dt:g}"), ids.get(f"{key} | {NT} | {integ} {dt:g}")
            if a is None and n is None:
                continue
            name = f"{integ} ({dt:.0e})".replace("e-0", "e-") + (" (ours)" if integ == "backward-euler" else "")
            red = pct(1 - a["eps_med_post"] / n["eps_med_post"]) if key != "none" and a and n else "—"
            out_vals[f"s4i.{integ}.{dt:g}.{key}.red"] = red
            rows.append([lab, name, *(g3(a[k]) if a else "–" for k in ("eps_tc", "eps_med_post", "eps_end")),
                         *(g3(n[k]) if n else "–" for k in ("eps_tc", "eps_med_post")), red])
    out = {"s4-integ-table": table(["noise", "integrator (dt)", "AN ‖ε(t_c)‖", "AN median post", "AN ‖ε(T)‖",
                                    "NT ‖ε(t_c)‖", "NT median post", "red."], rows), **out_vals}
    arows = [[get_spec(r["model"]).display, r["integrator"], g2(r["max_abs_dy"]), g2(r["max_abs_y"])]
             for r in data.get("agreement", [])]
    out["s4-agree-table"] = table(["model (δ = 0)", "integrator, dt = 1e-3", "‖y − y_rk45‖∞ on [0, 0.99 s]",
                                   "‖y_rk45‖∞"], arows, "llrr")
    for r in data["rows"]:  # every cell as a value: s4i.rk4.none.an.eps_end, …
        who = "an" if r["model"] == PROPOSED else "nt"
        for k in ("eps_tc", "eps_med_post", "eps_end"):
            out[f"s4i.{r['integrator']}.{r['dt']:g}.{r['noise']}.{who}.{k}"] = g2(r[k])
    be = [r for r in data["rows"] if r["integrator"] == "backward-euler"]
    if be and be[-1].get("cpu_s_batch"):
        out["s4i.be_cpu_s"] = f"{be[-1]['cpu_s_batch'] / len(be):.0f} s"
    if be and all(r.get("unconverged") is not None for r in be):
        out["s4i.be_unconverged"] = " / ".join(f"{r['unconverged']}" for r in be)
    if be:
        out["s4i.be_max_post"] = f"{g2(min(r['eps_max_post'] for r in be))} … {g2(max(r['eps_max_post'] for r in be))}"
    return out


@section("s4-integrators", "§4 under each integrator (ours), incl. the stiff-capable backward-euler", render_integ,
         "≈ 10 min CPU (backward-euler ≈ 1 min CPU per 10 s run); check: 2 runs")
def compute_integ(check: bool) -> dict:
    data = {"command": "python -m app.study_tvqp --integrator NAME [--dt 5e-4]", "rows": integ_rows(check)}
    if not check:
        data["agreement"] = agreement()
    return data


# ---- euler_clamp (ours) and the networks beyond Table 1 -------------------------------------------------------

CLAMP_MODELS = (PROPOSED, CLAIM_BASELINE, "ptc-foznn")


def render_clamp(data: dict) -> dict[str, str]:
    ids = by_id(data)
    rows = []
    for m in CLAMP_MODELS:
        name = get_spec(m).display
        cells = []
        for key, _, _ in st.NOISE_CASES:
            lit, cl = ids.get(f"{key} | {name}"), ids.get(f"{key} | {name} | clamp")
            cells.append(f"{g2(lit['eps_med_post'])} → {g2(cl['eps_med_post'])}" if lit and cl else "–")
        rows.append([name, *cells])
    return {"s4-clamp-table": table(["model (median ‖ε‖ post)", "δ = 0 literal → clamped",
                                     "0.2 cos t literal → clamped", "0.5 n̄(t) literal → clamped"], rows, "llll")}


@section("s4-clamp", "§4 with euler_clamp (ours), three models × three noises", render_clamp, "18 runs, ≈ 20 s CPU")
def compute_clamp(check: bool) -> dict:
    cases = [st.Case(m, get_spec(m).display, k) for k, _, _ in st.NOISE_CASES for m in CLAMP_MODELS]
    if check:
        cases = [c for c in cases if c.noise == "white" and c.model == PROPOSED]
    clamped = [st.Case(c.model, c.label, c.noise, {"euler_clamp": True}) for c in cases]
    return {"command": "simulate(paper_eq25(), model=..., euler_clamp=True)",
            "rows": run_rows(cases) + run_rows(clamped, "clamp")}


MORE = ("nt-znn", "vp-znn", "ft-znn", PROPOSED)


def render_more(data: dict) -> dict[str, str]:
    rows = [[NOISE_LABEL[r["noise"]], r["label"], g3(r["eps_tc"]), g3(r["eps_med_post"]), g3(r["eps_max_post"]),
             g3(r["eps_end"]), g3(r["err_max_post"])] for r in data["rows"]]
    return {"s4-more-table": table(["noise", "model", "‖ε(t_c)‖", "median ‖ε‖ post", "max ‖ε‖ post", "‖ε(T)‖",
                                    "max err post"], rows)}


@section("s4-more", "§4 with the published networks beyond Table 1", render_more, "15 runs, ≈ 15 s CPU")
def compute_more(check: bool) -> dict:
    cases = st.model_cases(list(MORE))
    if check:
        cases = [c for c in cases if c.model == "vp-znn" and c.noise == "cos"]
    return {"command": "python -m app.study_tvqp --models nt-znn,vp-znn,ft-znn,sptc-an-foznn", "rows": run_rows(cases)}
