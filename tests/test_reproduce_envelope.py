"""The envelope and soft-weight sections of app.reproduce: their rendering (no run)."""

from __future__ import annotations

from app.reproduce.envelope import _count_cell, _store, _study_row, render_envelope, render_soft_weight


def _run(model, variant, status="done", viol=0.0, qdot=0.1, message="", scenario="fast", robot="panda"):
    return {"scenario": scenario, "robot": robot, "model": model, "variant": variant, "status": status,
            "max_tracking_error_m": 1e-3, "final_tracking_error_m": 1e-4, "max_joint_limit_violation_rad": viol,
            "max_abs_qdot_rad_s": qdot, "min_limit_margin_rad": 0.5, "message": message}


def test_count_cell_counts_statuses_and_flags_the_limit_and_speed_breaches():
    rows = [_study_row(_store(r)) for r in (
        _run("znn", "literal"), _run("znn", "literal", "diverged", message="tracking error 0.0512 > 0.05"),
        _run("znn", "literal", "diverged", viol=0.1, qdot=3.0, message="state not finite"))]
    assert _count_cell(rows) == "1 done, 1 lost, 1 diverged; **1 past a limit**, **1 over q̇_max**"
    assert _count_cell([]) == "—"


def test_envelope_render_drops_the_message_digits_and_counts_the_claim():
    rows = [_store(_run("qp", "literal", "infeasible")), _store(_run("qp", "soft+guard")),
            _store(_run("sptc-an-foznn", "soft+guard", "diverged", message="state not finite"))]
    assert all("message" not in r for r in rows) and rows[0]["id"] == "fast | panda | qp | literal"
    out = render_envelope({"rows": rows})
    assert out["envelope.checked"] == "2" and out["envelope.checked_ok"] == "1" and out["envelope.runs"] == "3"
    assert "| qp | 1 infeasible | 1 done |" in out["envelope-outcome-table"]
    assert "| sptc-an-foznn | — | 1 diverged |" in out["envelope-outcome-table"]


def test_soft_weight_render_shows_a_failed_status_instead_of_its_error():
    def row(sc, m, mu, status="done", err=2e-3):
        return {"id": f"{sc} | panda | {m} | {'hard' if mu is None else f'{mu:g}'}", "scenario": sc, "robot": "panda",
                "model": m, "mu": mu, "status": status, "max_tracking_error_m": err, "final_tracking_error_m": err,
                "task_lag_s": 0.0, "max_unguarded_qdot_rad_s": 0.7}
    rows = [row("panda-heart", "qp", None, err=1.9e-6), row("fast", "qp", None, "infeasible"), row("fast", "qp", 1e4)]
    table = render_soft_weight({"rows": rows})["soft-weight-table"].splitlines()
    assert table[2] == "| hard (eq. 26) | 1.9e-06 | – | – | infeasible | – | – | – / – |"
    assert table[3].startswith("| 10000 | – | – | – | 0.002 |")
