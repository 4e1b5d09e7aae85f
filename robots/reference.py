"""The reference robot step (``Experiment(..., fused=False)``): the step in Python, part by part.

The same step as the compiled one of ``robots.fused``, written with the Python-level parts:
``KinematicQP.update`` (Pinocchio's frame placement, frame Jacobian and its time variation, then
the eq. (26)–(27) assembly), ``Stepper.step``, ``robots.guard.apply_command``. Kept as the
reference the fused step is tested against (tests/test_fused.py, tests/test_fused_nqnv.py), and as
the path that any model without a fused step takes. An arm with nq ≠ nv (continuous joints,
robots.arms): the joint coordinates q (nv) advance by q + dt·u as always (apply_command), and
Pinocchio's configuration (nq) by ``pin.integrate(model, q, dt·u)`` (a stage's: by dt·Σ_j a_j x_j).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

import solvers

from .guard import apply_command

if TYPE_CHECKING:
    from .control import Experiment


def reference_step(ex: Experiment) -> None:
    """One dt of ``ex``: snapshot from (q, x, t) → stepper.step → q += dt·u. Nothing once finished."""
    if ex.status != "running":
        return
    cfg = ex.config
    n = ex.n
    t = ex.k * cfg.dt
    st = ex.stepper
    snap = ex.kqp.update(ex.q_config, st.y[:n], t, ex.q)
    ex.sigma_min = sig = ex.kqp.sigma_min
    if sig < cfg.singular_threshold and cfg.task == "hard":
        ex._singular_pose(t, sig)
        return
    integ = st.integrator
    try:
        if integ.stages == 1:
            ex.residual = st.step(snap, t)
        else:
            xs = [st.y[:n].copy()]  # x_s of each stage so far: q's stage derivatives ((q, y) is one state)

            def stage_snap(ts, y):
                a = integ.a[len(xs)]
                dq = cfg.dt * sum((a[j] * xs[j] for j in range(len(xs))), np.zeros(n))
                qs = ex.q + dq
                xs.append(y[:n].copy())
                if ex.q_config is ex.q:
                    return ex.kqp.update(qs, y[:n], ts)
                return ex.kqp.update(pin.integrate(ex.robot.model, ex.q_config, dq), y[:n], ts, qs)  # nq ≠ nv

            ex.residual = st.step(snap, t, stage_snap)
    except solvers.SolverError as exc:
        ex._model_failed(exc)
        return
    x = st.y_prev[:n]  # == st.applied[:n], the controller's q̇ (forward Euler, the paper)
    if integ.stages > 1 or integ.beta:
        if integ.stages > 1:  # back to the snapshot at (q_k, x_k, t_k): the readouts and d are stage 0's
            snap = ex.kqp.update(ex.q_config, x, t, ex.q)
            x = sum((integ.b[s] * xs[s] for s in range(integ.stages)), np.zeros(n))
        hq = ex._loop_blocks["hq"]  # the multistep term on the applied increments Δq = dt·u, newest first
        nh = len(integ.beta)
        if nh and ex.k >= nh:
            x = x + sum(integ.beta[h] * hq[h * n:(h + 1) * n] for h in range(nh)) / cfg.dt
    ok, viol, active, xmax = apply_command(ex.q, ex._q_prev, x, ex.qdot, snap.d, cfg.dt,
                                           ex.q_lower, ex.q_upper, cfg.guard)
    if not ok:
        ex._fail("diverged", f"{cfg.model}: q̇ non-finite at t = {t:.4g} s")
        return
    if ex.q_config is not ex.q:  # nq ≠ nv (continuous joints): Pinocchio's configuration by pin.integrate
        ex.q_config[:] = pin.integrate(ex.robot.model, ex.q_config, ex.qdot * cfg.dt)
    if integ.beta:
        hq = ex._loop_blocks["hq"]
        hq[n:] = hq[:-n]
        hq[:n] = cfg.dt * ex.qdot
    ex.guard_active = active
    if active:
        ex.guard_steps += 1
    if xmax > ex.max_unguarded_qdot:
        ex.max_unguarded_qdot = xmax
    if ex._rec is not None:
        ex._record(ex.k, ex._q_prev, ex.qdot)
    ex.k += 1
    if ex.plant is not None:  # a simulated arm (robots.plant): q becomes what it measured
        if not ex.plant.advance(ex.qdot, ex.q):
            ex._fail("diverged", ex.plant.message)
            return
        if ex.q_config is not ex.q:
            ex.q_config[:] = ex.robot.configuration(ex.q)
    if viol > ex.limit_violation:
        ex.limit_violation = viol
    err = ex.kqp.w - ex.kqp.p
    e = math.sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2])
    if not e <= cfg.abort_error:
        ex._lost_track(e, t)
        return
    if viol > cfg.limit_tolerance and cfg.stop_on_limit:
        ex._fail("limit", ex._limit_message())
        return
    if ex.k >= cfg.steps:
        ex._finish()

