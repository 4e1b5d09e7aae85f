"""REPRODUCTION "§5 on a physics plant" (issue 20; ours): app.study_physics's runs (docs/PHYSICS.md).

C4 (max tracking error < 1.5e-4 m, :data:`app.study_physics.C4_TOLERANCE`) and C5 (0 joint-limit
violation) for the six Table 1 networks and qp on the Panda heart at the §5 preset, on the kinematic
plant (the paper's loop) beside the MuJoCo plant (robots.plant); then the diagnosis rows for SPTC-AN-FOZNN
on MuJoCo (:func:`app.study_physics._variants`: servo frequency ×¼ / ×4, MuJoCo substeps ×4, dt ×2).
The --check subset (choice, ours): SPTC-AN-FOZNN on both plants and qp on MuJoCo over the first 1 s; the
full run stores those rows too (ids ending "| T = 1 s").
"""

from __future__ import annotations

import time
from dataclasses import replace

from app import study_physics as sp
from robots.control import ExperimentConfig
from robots.loading import load_arm
from solvers import PROPOSED, get_spec

from .fmt import clean, g2, g3, table
from .registry import section

NAME = "physics"
CHECK_T = 1.0
DIAG_KEYS = ("servo_slow", "servo_fast", "substeps", "dt2")  # the four variants of app.study_physics
KEYS = (*[k for k in sp.COLUMNS if k not in ("steps_per_second", "message")], "reached_end", "message")


def _base(duration: float | None) -> ExperimentConfig:
    cfg = ExperimentConfig(robot="panda", path="heart")
    return (cfg if duration is None else replace(cfg, duration=duration)).validate()


def _one(cfg: ExperimentConfig, robot, variant: str, tag: str = "") -> dict:
    s = sp._row(cfg, robot, variant)
    row = {k: clean(s.get(k)) for k in KEYS}
    row["id"] = " | ".join(x for x in (cfg.model, cfg.plant, variant, tag) if x)
    return row


def _check_rows(robot) -> list[dict]:
    base, tag = _base(CHECK_T), f"T = {CHECK_T:g} s"
    runs = [(PROPOSED, "kinematic"), (PROPOSED, "mujoco"), ("qp", "mujoco")]
    return [_one(replace(base, plant=p).for_model(m), robot, "preset", tag) for m, p in runs]


def _name(m: str) -> str:
    return "qp (exact QP)" if m == "qp" else get_spec(m).display


def _c4(r) -> bool:
    e = r.get("max_tracking_error_m")
    return bool(r.get("reached_end") and e is not None and e < sp.C4_TOLERANCE)


def _c5(r) -> bool:
    return bool(r.get("reached_end") and r.get("max_joint_limit_violation_rad") == 0.0)


def render(data: dict) -> dict[str, str]:
    full = [r for r in data["rows"] if not r["id"].endswith("T = 1 s")]
    pre = {(r["model"], r["plant"]): r for r in full if r["variant"] == "preset"}
    models = list(dict.fromkeys(r["model"] for r in full if r["variant"] == "preset"))
    rows = []
    for m in models:
        k, j = pre.get((m, "kinematic"), {}), pre.get((m, "mujoco"), {})
        st = k.get("status", "–") + " / " + j.get("status", "–")
        rows.append([_name(m), st, g3(k.get("max_tracking_error_m")), g3(j.get("max_tracking_error_m")),
                     g3(j.get("rms_tracking_error_m")), g2(j.get("servo_error_rad")), g3(j.get("max_torque_ratio")),
                     str(j.get("contacts", "–")),
                     ("yes" if _c4(k) else "no") + " / " + ("yes" if _c4(j) else "no"),
                     ("yes" if _c5(k) else "no") + " / " + ("yes" if _c5(j) else "no")])
    head = ["model", "status (kin. / MuJoCo)", "max error, kinematic [m]", "max error, MuJoCo [m]",
            "rms error, MuJoCo [m]", "servo_error_rad", "max_torque_ratio", "contacts",
            "C4 < 1.5e-4 m (kin. / MuJoCo)", "C5 (kin. / MuJoCo)"]
    out = {"physics-table": table(head, rows, "llrrrrrrll")}
    kin = pre.get((PROPOSED, "kinematic"), {})
    diag = [["kinematic plant (the network alone)", g3(kin.get("max_tracking_error_m")), "–", kin.get("status", "–")]]
    diag += [[r["variant"] if r["variant"] != "preset" else "MuJoCo, the preset", g3(r["max_tracking_error_m"]),
              g2(r["servo_error_rad"]), r["status"]]
             for r in full if r["model"] == PROPOSED and r["plant"] == "mujoco"]
    out["physics-diagnosis-table"] = table(["SPTC-AN-FOZNN on MuJoCo: variant", "max error [m]", "servo_error_rad",
                                            "status"], diag, "lrrl")
    variants = [r for r in full if r["model"] == PROPOSED and r["plant"] == "mujoco" and r["variant"] != "preset"]
    for key, r in zip(DIAG_KEYS, variants, strict=False):  # in app.study_physics._variants's order
        out[f"physics.diag.{key}"] = f"{g3(r['max_tracking_error_m'])} m"
    c4 = [_name(m) for m in models if _c4(pre.get((m, "mujoco"), {}))]
    out["physics.c4.mujoco"] = (", ".join(c4) if c4 else "none") + f" ({len(c4)} of {len(models)})"
    an = pre.get((PROPOSED, "mujoco"))
    if an:
        out["physics.an.mujoco.err"] = f"{g3(an['max_tracking_error_m'])} m"
        out["physics.an.kin.err"] = f"{g3(pre.get((PROPOSED, 'kinematic'), {}).get('max_tracking_error_m'))} m"
    return out


@section(NAME, "§5 on a physics plant (issue 20): Table 1 + qp on the kinematic and MuJoCo Panda, heart", render,
         "14 runs + 4 diagnosis runs of 10 s at dt = 1e-4, + 3 of 1 s; check: 3 runs of 1 s")
def compute(check: bool) -> dict:
    robot = load_arm(_base(None))
    small = _check_rows(robot)
    if check:
        return {"rows": small}
    tic = time.process_time()
    base, rows = _base(None), []
    for m in sp.STUDY_MODELS:
        for plant in ("kinematic", "mujoco"):
            rows.append(_one(replace(base, plant=plant).for_model(m), robot, "preset"))
    for name, cfg in sp._variants(replace(base, plant="mujoco").for_model(PROPOSED)):
        rows.append(_one(cfg, robot, name))
    rows[-1]["cpu_s_batch"] = round(time.process_time() - tic, 1)
    return {"command": "python -m app.study_physics", "rows": rows + small}
