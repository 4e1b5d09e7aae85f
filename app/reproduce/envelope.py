""""Outside the paper's envelope" sections of REPRODUCTION.md (app.study_envelope), generated.

* ``envelope``: every scenario × robot × model × variant (``app.study_envelope.run_grid``, 648 runs):
  the outcome-per-model table, the full table and the claim's counts.
* ``soft-weight``: the soft task against the hard one as a function of μ (``app.study_envelope.soft_weight``).

The rows keep every measured number of the study; the run's free-text ``message`` is not stored (its
digits would make --check compare text), only whether the run was ``lost`` (stopped by abort_error).
"""

from __future__ import annotations

import time
from pathlib import Path

from app import study_envelope as se
from robots.scenarios import SCENARIOS
from robots.specs import PAPER_ROBOTS
from solvers import TABLE1

from .fmt import clean, g2
from .registry import section

OUT = Path(__file__).resolve().parents[2] / "out" / "reproduce"
QDOT_MAX = 0.65  # the scenarios' q̇_max (app.study_envelope.check_rows's default)
STATUS_ORDER = ("done", "limit", "lost", "diverged", "infeasible")
# The models of the published table: Table 1, ZNN and qp (648 runs). The study's default list
# (se.ENVELOPE_MODELS) has since gained the published networks beyond Table 1 (nt-znn, vp-znn, ft-znn:
# 918 runs); they are left out here so the table stays the one the prose discusses (a parameter).
MODELS = TABLE1 + ("znn", "qp")


def _store(row: dict) -> dict:
    """A study row → a stored row (an ``id``, JSON-safe numbers, ``lost`` instead of the message)."""
    out = {"id": " | ".join(str(row[k]) for k in ("scenario", "robot", "model", "variant"))}
    out.update({k: clean(v) for k, v in row.items() if k != "message"})
    out["lost"] = se.shown_status(row) == "lost"
    return out


def _study_row(r: dict) -> dict:
    """A stored row → the form app.study_envelope's functions read (``message`` marks a lost run)."""
    return {**r, "message": "tracking error (abort_error)" if r.get("lost") else ""}


def _count_cell(rows: list[dict]) -> str:
    """'6 done, 12 lost; **4 over q̇_max**': statuses, then the runs past a limit / over q̇_max."""
    if not rows:
        return "—"
    st = [se.shown_status(r) for r in rows]
    order = [s for s in STATUS_ORDER if s in st] + sorted({s for s in st if s not in STATUS_ORDER})
    text = ", ".join(f"{st.count(s)} {s}" for s in order)
    past = sum(1 for r in rows if (r["max_joint_limit_violation_rad"] or 0.0) > 0.0)
    over = sum(1 for r in rows if r["max_abs_qdot_rad_s"] is None or r["max_abs_qdot_rad_s"] > QDOT_MAX + 1e-9)
    flags = ([f"**{past} past a limit**"] if past else []) + ([f"**{over} over q̇_max**"] if over else [])
    return text + ("; " + ", ".join(flags) if flags else "")


def render_envelope(data: dict) -> dict[str, str]:
    rows = [_study_row(r) for r in data["rows"]]
    variants = [v for v in se.VARIANTS if any(r["variant"] == v for r in rows)]
    models = [m for m in se.ENVELOPE_MODELS if any(r["model"] == m for r in rows)]
    cases = {(r["scenario"], r["robot"]) for r in rows}
    lines = [f"| model ({len(cases)} scenario × robot cases) | " + " | ".join(variants) + " |",
             "|" + "---|" * (1 + len(variants))]
    for m in models:
        lines.append(f"| {m} | " + " | ".join(_count_cell([r for r in rows if r["model"] == m and r["variant"] == v])
                                            for v in variants) + " |")
    out = {"envelope-outcome-table": "\n".join(lines),
           "envelope-full-table": se.markdown(rows, variants).rstrip("\n")}
    checked = [r for r in rows if r["variant"] == "soft+guard" and r["model"] in se.CHECKED_MODELS]
    bad = se.check_rows(rows, QDOT_MAX)
    out.update(_quoted(rows))
    out["envelope.runs"] = str(len(rows))
    out["envelope.cases"] = str(len(cases))
    out["envelope.checked"] = str(len(checked))
    out["envelope.checked_ok"] = str(len(checked) - len(bad))
    return out


def _q(v) -> str:
    """A number as the prose quotes it: 2 significant digits, 100…9999 whole, 1.2e6 from 1e4."""
    if v is None:
        return "–"
    if v == 0 or abs(v) < 1e-2:
        return g2(v)
    if abs(v) >= 1e4:
        m, e = f"{v:.1e}".split("e")
        return f"{m}e{int(e)}"
    return f"{v:.0f}" if abs(v) >= 100 else f"{v:.2g}"


def _quoted(rows: list[dict]) -> dict[str, str]:
    """The numbers the hand-written prose quotes: per variant, the runs over q̇_max / past a limit and the
    largest |q̇| and violation; the two literal SPTC-NT-ZNN runs it names."""
    out: dict[str, str] = {}
    for v in ("literal", "soft", "guard"):
        vr = [r for r in rows if r["variant"] == v]
        qd = [r["max_abs_qdot_rad_s"] for r in vr if r["max_abs_qdot_rad_s"] is not None]
        vi = [r["max_joint_limit_violation_rad"] or 0.0 for r in vr]
        out[f"envelope.{v}.runs"] = str(len(vr))
        out[f"envelope.{v}.over_qdot"] = str(sum(q > QDOT_MAX + 1e-9 for q in qd))
        out[f"envelope.{v}.past_limit"] = str(sum(x > 0.0 for x in vi))
        out[f"envelope.{v}.max_qdot"] = _q(max(qd, default=None))
        out[f"envelope.{v}.max_violation"] = _q(max(vi, default=None))
    out["envelope.guarded.runs"] = str(sum(r["variant"] in ("guard", "soft+guard") for r in rows))
    ids = {r["id"]: r for r in rows}
    for sc in ("fast", "out-of-reach"):
        r = ids.get(f"{sc} | panda | sptc-nt-znn | literal")
        if r is not None:
            out[f"envelope.{sc}.nt.max_qdot"] = _q(r["max_abs_qdot_rad_s"])
            out[f"envelope.{sc}.nt.violation"] = _q(r["max_joint_limit_violation_rad"])
    return out


@section("envelope", "Outside the paper's envelope: scenario × robot × model × {literal, soft, guard, soft+guard, "
         "+clamp}", render_envelope, "648 runs, ≈ 15–21 min wall under load (one process); check: 6 runs")
def compute_envelope(check: bool) -> dict:
    tic = time.perf_counter()
    if check:  # the paper heart (1 s) and the infeasible `fast`, Panda, the proposed model and qp
        grid = [(["panda-heart"], ["sptc-an-foznn", "qp"]), (["fast"], ["qp"])]
        rows = []
        for scenarios, models in grid:
            rows += se.run_grid(["panda"], scenarios, models, ["literal", "soft+guard"], 1.0, None, progress=False)
    else:
        OUT.mkdir(parents=True, exist_ok=True)
        log = OUT / "envelope_rows.jsonl"
        log.write_text("")
        rows = se.run_grid(list(PAPER_ROBOTS), list(SCENARIOS), list(MODELS), list(se.VARIANTS), 1.0,
                           None, progress=True, log=log)
    stored = [_store(r) for r in rows]
    if stored:
        stored[-1]["cpu_s_batch"] = round(time.perf_counter() - tic, 1)  # wall time; not compared by --check
    return {"command": "python -m app.study_robots envelope --out out/envelope", "rows": stored}


# ---- the soft-task weight μ ----------------------------------------------------------------------------------

SW_MODELS = ("qp", "sptc-an-foznn", "sptc-nt-znn")
SW_WEIGHTS = (1e2, 1e3, 1e4, 1e5, 1e6)


def _mu(mu) -> str:
    return "hard" if mu is None else f"{mu:g}"


def _sw_cell(r: dict | None, key: str) -> str:
    if r is None:
        return "–"
    if r["status"] in ("diverged", "infeasible"):
        return r["status"]
    return se._g(r[key])


def render_soft_weight(data: dict, robot: str = "panda") -> dict[str, str]:
    ids = {r["id"]: r for r in data["rows"]}
    head = ["μ", "heart 2 s, max error: qp", "SPTC-AN-FOZNN", "SPTC-NT-ZNN", "fast + guard, final error: qp",
            "SPTC-AN-FOZNN", "SPTC-NT-ZNN", "fast: max commanded \\|q̇\\| SPTC-AN / SPTC-NT"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    mus = [None] + sorted({r["mu"] for r in data["rows"] if r["mu"] is not None})
    for mu in mus:
        def get(sc, m, mu=mu):
            return ids.get(f"{sc} | {robot} | {m} | {_mu(mu)}")

        heart = [_sw_cell(get(f"{robot}-heart", m), "max_tracking_error_m") for m in SW_MODELS]
        fast = [_sw_cell(get("fast", m), "final_tracking_error_m") for m in SW_MODELS]
        q = [get("fast", m) for m in ("sptc-an-foznn", "sptc-nt-znn")]
        qd = " / ".join(se._g(r["max_unguarded_qdot_rad_s"]) if r else "–" for r in q)
        lines.append(f"| {'hard (eq. 26)' if mu is None else _mu(mu)} | " + " | ".join(heart + fast + [qd]) + " |")
    out = {"soft-weight-table": "\n".join(lines), "soft-weight.runs": str(len(data["rows"]))}
    hard, nt = ids.get(f"{robot}-heart | {robot} | qp | hard"), ids.get(f"fast | {robot} | sptc-nt-znn | 1e+06")
    if hard:  # quoted in the prose: the hard task's error, the largest command at the largest μ
        out["soft-weight.qp.hard"] = g2(hard["max_tracking_error_m"])
    if nt:
        out["soft-weight.nt.qdot_1e6"] = _q(nt["max_unguarded_qdot_rad_s"])
    return out


@section("soft-weight", "The price of the soft task, and μ (feasible heart, infeasible fast)", render_soft_weight,
         "72 runs, ≈ 1.6–4 min; check: 4 runs")
def compute_soft_weight(check: bool) -> dict:
    tic = time.perf_counter()
    kw = {"weights": (1e4,), "models": ("qp",), "robots": ("panda",)} if check else {}
    rows = se.soft_weight(OUT / ("soft_weight_check" if check else "soft_weight"), progress=not check, **kw)
    stored = [{"id": f"{r['scenario']} | {r['robot']} | {r['model']} | {_mu(r['mu'])}",
               **{k: clean(v) for k, v in r.items()}} for r in rows]
    if stored:
        stored[-1]["cpu_s_batch"] = round(time.perf_counter() - tic, 1)  # wall time; not compared by --check
    return {"command": "python -m app.study_robots soft-weight --out out/soft_weight", "rows": stored}
