"""§5 sections of REPRODUCTION.md: the robot runs, on the sweep engine (app.reproduce.sweeps)."""

from __future__ import annotations

from solvers import get_spec

from .fmt import g2, g3, table
from .registry import section
from .sweeps import check_rows, run_sweep, stored

RP = ["--grid", "robot=panda,rizon4", "--grid", "path=heart,lissajous,five-petal"]
T1 = "fo-gnn,pragnn,sptc-nt-znn,nifznn,ptc-foznn,sptc-an-foznn,qp"
SWEEPS = {
    "s5_models": [*RP, "--grid", f"model={T1}", "--grid", "dt=1e-4,1e-3"],
    "s5_clamp": [*RP, "--grid", f"model={T1}", "--set", "dt=1e-3", "--set", "euler_clamp=true"],
    "s5_more": ["--grid", "model=sptc-an-foznn,nt-znn,vp-znn,ft-znn,znn", "--grid", "noise=cos+white,none"],
    "s5_gamma": [*RP, "--set", "dt=1e-3", "--set", "gamma=0.5"],
    "s5_tc": [*RP, "--set", "dt=1e-3", "--set", "t_c=0.1"],
    "s5_amp": [*RP, "--set", "dt=1e-3", "--set", "noise_amplitude=0.01"],
    "s5_amp_kp": [*RP, "--set", "dt=1e-3", "--set", "noise_amplitude=0.01", "--set", "kp=10"],
    "s5_zeta": ["--grid", "zeta=20,3", "--set", "dt=1e-3"],
    "s5_rk4_2e-4": ["--grid", "model=sptc-an-foznn,sptc-nt-znn", "--grid", "seed=0..19", "--set", "integrator=rk4",
                    "--set", "dt=2e-4", "--set", "robot=panda", "--set", "path=heart"],
    "mc_preset": [*RP, "--grid", "seed=0..19"],
    "stab_rk4_cell": ["--grid", "path=heart,lissajous,five-petal", "--grid", "seed=0..2", "--set", "robot=panda",
                      "--set", "model=sptc-an-foznn", "--set", "integrator=rk4", "--set", "dt=1e-4", "--set", "t_c=0.1",
                      "--set", "period=10", "--set", "duration=1"],
}


def cmd(name: str) -> str:
    return f"python -m app.sweep {' '.join(SWEEPS[name])} --out out/reproduce/sweeps/{name}"


def rng(vals, f=g3, unit="") -> str:
    vals = [v for v in vals if v is not None]
    if not vals:
        return "—"
    lo, hi = min(vals), max(vals)
    return f"{f(lo)}{unit}" if f(lo) == f(hi) else f"{f(lo)} – {f(hi)}{unit}"


def status_counts(rows) -> str:
    c: dict[str, int] = {}
    for r in rows:
        c[r["status"]] = c.get(r["status"], 0) + 1
    return ", ".join(f"{n} {k}" for k, n in sorted(c.items(), key=lambda kv: -kv[1]))


def summary_cells(rows) -> list[str]:
    done = [r for r in rows if r["status"] == "done"]
    return [f"{len(done)}/{len(rows)} done" + (f" ({status_counts([r for r in rows if r['status'] != 'done'])})"
                                               if len(done) < len(rows) else ""),
            rng([r["max_tracking_error_m"] for r in done], unit=" m"),
            rng([r["median_residual_after_tc"] for r in done], g2),
            rng([r["max_joint_limit_violation_rad"] for r in rows], g2, " rad"),
            rng([r["return_to_start_error_rad"] for r in done], g2, " rad")]


HEAD = ["status", "max tracking error (done)", "median ‖ε‖ after t_c", "joint-limit violation", "‖q(T) − q₀‖"]


def sweep_section(name: str, title: str, render, cost: str, pick):
    """Register a section that runs sweep ``name`` (check: the configurations ``pick`` selects)."""

    def compute(check: bool) -> dict:
        rows = check_rows(SWEEPS[name], pick) if check else run_sweep(name, SWEEPS[name])
        return {"command": cmd(name), "rows": rows}

    section(name.replace("_", "-"), title, render, cost)(compute)


def render_models(data: dict) -> dict[str, str]:
    rows = []
    for dt in (1e-4, 1e-3):
        for m in T1.split(","):
            sel = stored(data, model=m, dt=dt)
            if sel:
                rows.append([f"{dt:g}", get_spec(m).display if m != "qp" else "qp (exact QP)", *summary_cells(sel)])
    out = {"s5-models-table": table(["dt", "model (2 robots × 3 paths)", *HEAD], rows, "lllllll")}
    an4 = [r for r in stored(data, model="sptc-an-foznn", dt=1e-4) if r["status"] == "done"]
    out["s5.an.dt4.max_err"] = rng([r["max_tracking_error_m"] for r in an4], unit=" m")
    return out


sweep_section("s5_models", "§5: 2 robots × 3 paths × Table 1 + qp at dt = 1e-4 and 1e-3", render_models,
              "84 runs, ≈ 6 min wall on 2 workers", lambda c: c.model == "sptc-nt-znn" and c.dt == 1e-3
              and c.path == "heart" and c.robot == "panda")


def render_clamp(data: dict) -> dict[str, str]:
    rows = []
    for robot in ("panda", "rizon4"):
        for path in ("heart", "lissajous", "five-petal"):
            one = {r["model"]: r for r in stored(data, robot=robot, path=path)}
            if not one:
                continue
            an = one.get("sptc-an-foznn", {})

            def err(m, one=one):
                r = one.get(m)
                return f"{g3(r['max_tracking_error_m'])} m" + ("" if r["status"] == "done" else f" ({r['status']})") \
                    if r else "–"
            an_err = f"{g3(an.get('max_tracking_error_m'))} / {g3(an.get('rms_tracking_error_m'))} m"
            rows.append([robot, path, an_err, err("sptc-nt-znn"), err("ptc-foznn"), err("qp"),
                         f"{g2(an.get('return_to_start_error_rad'))} rad"])
    head = ["robot", "path", "SPTC-AN-FOZNN max / rms error", "SPTC-NT-ZNN max error", "PTC-FOZNN max error",
            "qp max error", "SPTC-AN-FOZNN ‖q(T) − q₀‖"]
    out = {"s5-clamp-table": table(head, rows, "lllllll")}
    znn = [r for r in data["rows"] if r["model"] in ("sptc-an-foznn", "sptc-nt-znn", "ptc-foznn")]
    out["s5c.znn_done"] = f"{sum(r['status'] == 'done' for r in znn)} of {len(znn)}"
    return out


def render_more(data: dict) -> dict[str, str]:
    rows = []
    for noise, lab in (("cos+white", "cos t + n̄"), ("none", "none")):
        for r in stored(data, noise=noise):
            st = r["status"] if r["status"] == "done" else f"{r['status']} at t = {r['simulated_time_s']:.3g} s"
            err = g3(r["max_tracking_error_m"]) + " m"
            rows.append([get_spec(r["model"]).display, lab, st, err if r["status"] == "done" else f"({err} before)",
                         g3(r["median_residual_after_tc"]) if r["status"] == "done" else "–",
                         g3(r["return_to_start_error_rad"]) + " rad" if r["status"] == "done" else "–"])
    return {"s5-more-table": table(["model", "δ", "status", "max tracking error", "median ‖ε‖ after t_c",
                                    "‖q(T) − q₀‖"], rows, "lllrrr")}


sweep_section("s5_clamp", "§5 with euler_clamp (ours) at dt = 1e-3", render_clamp,
              "42 runs, ≈ 1 min", lambda c: c.model == "sptc-an-foznn" and c.path == "heart" and c.robot == "panda")
sweep_section("s5_more", "§5 preset, the published networks beyond Table 1 (Panda, heart)", render_more,
              "10 runs, ≈ 5 min", lambda c: c.model == "ft-znn" and c.noise == "none")

CHANGES = (("s5_gamma", "γ = 0.5"), ("s5_tc", "t_c = 0.1 s"), ("s5_amp", "noise amplitude 0.01 (Δ = 0.02)"),
           ("s5_amp_kp", "noise 0.01 + k_p = 10"), ("s5_zeta", "ζ = 20 or ζ = 3 (Panda heart)"))


def render_changes(data: dict) -> dict[str, str]:
    rows = [[label, *summary_cells(data[name])] for name, label in CHANGES if data.get(name)]
    return {"s5-changes-table": table(["change from the preset (dt = 1e-3, SPTC-AN-FOZNN)", *HEAD], rows, "llllll")}


@section("s5-changes", "§5 at dt = 1e-3: other parameter changes", render_changes, "26 runs, ≈ 4 min")
def compute_changes(check: bool) -> dict:
    if check:  # one of its 26 runs: γ = 0.5, Panda, heart
        return {"rows": check_rows(SWEEPS["s5_gamma"], lambda c: c.robot == "panda" and c.path == "heart")}
    data: dict = {"commands": [cmd(n) for n, _ in CHANGES], "rows": []}
    for n, _ in CHANGES:
        data[n] = run_sweep(n, SWEEPS[n])
        data["rows"] += data[n]
    return data


def render_rk4(data: dict) -> dict[str, str]:
    rows = []
    for m in ("sptc-an-foznn", "sptc-nt-znn"):
        sel = stored(data, model=m)
        done = [r for r in sel if r["status"] == "done"]
        fails = [r["simulated_time_s"] for r in sel if r["status"] != "done"]
        rows.append([get_spec(m).display, f"{len(done)} / {len(sel)}", rng([r["max_tracking_error_m"] for r in done],
                                                                          unit=" m"),
                     rng(fails, lambda v: f"{v:.4g}", " s") if fails else "—"])
    out = {"s5-rk4-table": table(["model (rk4, dt = 2e-4, Panda heart, 20 seeds)", "finished",
                                  "max tracking error (finished)", "failures at t"], rows, "llll")}
    an = stored(data, model="sptc-an-foznn")
    out["s5rk4.an.finished"] = f"{sum(r['status'] == 'done' for r in an)}"
    return out


sweep_section("s5_rk4_2e-4", "§5 rk4 at dt = 2e-4, 20 seeds (the † cell, after the stage-time fix)", render_rk4,
              "40 runs, ≈ 20 min wall on a loaded machine", lambda c: c.model == "sptc-an-foznn" and c.seed == 0)


def render_mc(data: dict) -> dict[str, str]:
    rows = []
    for robot in ("panda", "rizon4"):
        for path in ("heart", "lissajous", "five-petal"):
            sel = stored(data, robot=robot, path=path)
            if not sel:
                continue
            err = sorted(r["max_tracking_error_m"] for r in sel if r["status"] == "done")
            s0 = [r for r in sel if r["seed"] == 0]
            rows.append([robot, path, f"{len(err)} / {len(sel)}",
                         " / ".join(g3(v) for v in (err[0], err[len(err) // 2], err[-1])) if err else "—",
                         g3(s0[0]["max_tracking_error_m"]) if s0 else "–",
                         rng([r["median_residual_after_tc"] for r in sel]),
                         rng([r["max_joint_limit_violation_rad"] for r in sel], g2)])
    return {"mc-preset-table": table(["robot", "path", "finished", "max tracking error min / median / max [m]",
                                      "seed 0", "median ‖ε‖ after t_c", "violation [rad]"], rows, "lllllll")}


sweep_section("mc_preset", "§5 Monte-Carlo: SPTC-AN-FOZNN at the preset, 20 seeds per robot × path", render_mc,
              "120 runs, ≈ 10 min on 2 idle workers",
              lambda c: c.seed == 0 and c.robot == "panda" and c.path == "heart")


def render_stab(data: dict) -> dict[str, str]:
    rows = data["rows"]
    done = sum(r["status"] == "done" for r in rows)
    return {"stab.rk4.cell": f"{'finishes' if done == len(rows) else 'finishes in'} {done} of {len(rows)} runs"
                             f" (3 paths × seeds 0–2)"}


sweep_section("stab_rk4_cell", "the stability map's rk4 cell SPTC-AN-FOZNN t_c = 0.1, dt = 1e-4 (the † cell), re-run",
              render_stab, "9 runs of 1 s", lambda c: c.seed == 0 and c.path == "heart")

SWEEPS["s5_integ"] = ["--grid", "model=sptc-an-foznn,sptc-nt-znn", "--grid", "integrator=euler,rk4,taylor-zhang",
                      "--grid", "dt=1e-4,2e-4,5e-4,1e-3", "--grid", "seed=0..19", "--set", "robot=panda",
                      "--set", "path=heart"]
DTS = (1e-4, 2e-4, 5e-4, 1e-3)


def med_range(vals) -> str:
    vals = sorted(v for v in vals if v is not None)
    return f"{g3(vals[len(vals) // 2])} [{g3(vals[0])} – {g3(vals[-1])}]" if vals else "—"


def render_integ5(data: dict) -> dict[str, str]:
    rows, brows = [], []
    for m in ("sptc-an-foznn", "sptc-nt-znn"):
        for integ in ("euler", "rk4", "taylor-zhang"):
            sel = {dt: stored(data, model=m, integrator=integ, dt=dt) for dt in DTS}
            fin = {dt: sum(r["status"] == "done" for r in sel[dt]) for dt in DTS}
            full = [dt for dt in DTS if sel[dt] and fin[dt] == len(sel[dt])]
            largest = "< 1e-4" if not full or full[0] != DTS[0] else \
                f"{max(d for i, d in enumerate(DTS) if all(x in full for x in DTS[:i + 1])):g}"
            fails = [r["simulated_time_s"] for dt in DTS for r in sel[dt] if r["status"] != "done"]
            rows.append([get_spec(m).display, integ, " / ".join(str(fin[dt]) for dt in DTS), largest,
                         med_range([r["max_tracking_error_m"] for r in sel[1e-4] if r["status"] == "done"]) + " m",
                         rng(fails, lambda v: f"{v:.3g}", " s") if fails else "—"])
            if integ == "euler":
                for dt in DTS[:3]:
                    done = [r for r in sel[dt] if r["status"] == "done"]
                    brows.append([get_spec(m).display, f"{dt:g}", f"{len(done)} / {len(sel[dt])}",
                                  med_range([r["max_tracking_error_m"] for r in done]),
                                  med_range([r["median_residual_after_tc"] for r in done])])
    return {"s5-integ-table": table(["model", "integrator", "finished at dt = 1e-4 / 2e-4 / 5e-4 / 1e-3",
                                     "largest dt with all seeds", "max tracking error at 1e-4: median [min – max]",
                                     "failures at"], rows, "llllll"),
            "s5-boundary-table": table(["model (euler)", "dt", "finished", "max tracking error: median [min – max] [m]",
                                        "median ‖ε‖ after t_c: median [min – max]"], brows, "lllll")}


sweep_section("s5_integ", "§5 Panda heart: 2 models × 3 integrators × 4 dt × 20 seeds", render_integ5,
              "480 runs, ≈ 18 CPU-min", lambda c: c.seed == 0 and c.dt == 1e-3 and c.model == "sptc-nt-znn"
              and c.integrator == "euler")
