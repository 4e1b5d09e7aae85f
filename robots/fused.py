"""The fused robot step: one Pinocchio call, then ONE compiled call for everything else (issue 10).

Per step k and stage s of the integrator (one stage for forward Euler, four for RK4; see
``solvers.integrators``) the Python loop of ``robots.fused_loop.FusedLoop.run`` does only

    pin.computeJointJacobiansTimeVariation(model, data, q_s, x_s)      # FK, J, J̇ of every joint
    code = robot_stage(table, row, rec, s)                            # the rest, compiled (nogil)

``robot_stage`` is generated per network (``robots.fused_codegen``): :func:`pre_stage`, the
network's own generated stage (``solvers.codegen``), :func:`post_stage`. (q, y) is one state: the
stage states q_s = q_k + dt Σ_j A[s][j] x_j go with the network's stage states, so J, J̇, p are
evaluated at the stage states (four Pinocchio calls per RK4 step). The command applied over the
step is u = Σ_s b_s x_s (+ the multistep term Σ_h β_h Δq_{k−1−h}/dt once its history exists),
guarded against eq. (27)'s bounds at q_k, and q_{k+1} = q_k + dt·u; with forward Euler u = x_k,
bit for bit the former step. The σ_min check, the tracking error, the bounds of the guard and the
recording are those of stage 0 (the arm's actual pose q_k at t_k).

and the compiled step reads Pinocchio's results in place (views of ``data.J``, ``data.dJ`` and the
parent joint's placement ``data.oMi[j]``, held once), then does what ``robots.control.Experiment``
does in Python on its reference path, in the same order and with the same functions:

    p, J, J̇ of the end-effector frame (LOCAL_WORLD_ALIGNED, from the joint's world-frame data:
        p = R_j t_f + o_j,  J_v = J_j,v − p × J_j,ω,  J̇_v = J̇_j,v − p × J̇_j,ω − ṗ × J_j,ω,  ṗ = v_j + ω_j × p)
    w, ẇ, ẅ (robots.paths.path_eval), the eq. (26)–(27) snapshot (robots.kinematic_qp._assemble)
    the σ_min(J) check, the model's Euler step (solvers.kernel.euler_step)
    the guard and the Euler update of q (robots.guard.apply_command), the recording, the
    abort / limit / end checks.

The ``qp`` model's step is one compiled call too (``qp_step``): the same snapshot, packed for
daqp, daqp's C solver called from numba (``solvers.daqp_direct``), ``solvers.kernel.qp_finish``,
and the rest. The loop state (q, the previous q, the applied q̇, the limits, the readouts; slots
``L_*``, :func:`loop_size`) is the ``extra`` segment of the KinematicQP workspace, so one array
carries both; ``Experiment`` reads its attributes from it, so both paths share it. The statuses
a step ends with are the ``STOP_*`` codes; ``Experiment`` turns them into the statuses and
messages of the reference path.
"""

from __future__ import annotations

import math

from numba import carray, njit

from solvers import kernel as _k
from solvers.daqp_direct import parts as daqp_parts
from solvers.daqp_direct import solve as daqp_solve
from solvers.exact import pack_daqp
from solvers.integrators import MAX_HISTORY, MAX_STAGES

from .guard import apply_command
from .joint_config import integrate_config, integrate_joint
from .kinematic_qp import _assemble
from .paths import path_eval
from .pointers import f64
from .tasks.compiled import task_rows
from .workspace import K_IOTA, K_KP, K_M, K_N, K_NCAP, K_NOBS, K_NX, K_P, K_PATH, K_SIGMA, SEG, seg

# loop-state slots: the configuration, then the readouts, then w, p at stage 0, then the blocks of
# :func:`loop_blocks` (q, q_prev, u, q⁻, q⁺, the stage q, the stage commands, Δq history, d at stage 0,
# qc, qmap); L_SPLIT: 1.0 for an arm with nq ≠ nv (qc: Pinocchio's configuration, robots.joint_config)
(L_DT, L_GUARD, L_ABORT, L_LIMIT_TOL, L_STOP_ON_LIMIT, L_SINGULAR, L_HARD, L_STAGES, L_NHIST, L_KKT,
 L_STEPS, L_K, L_RESIDUAL, L_SIGMA, L_VIOLATION, L_ACTIVE, L_GUARD_STEPS, L_XMAX, L_ERROR,
 L_MODEL_STATUS, L_W0, L_P0, L_SPLIT, L_HEADER) = (*range(20), 20, 23, 26, 27)
L_TAB = L_HEADER  # the integrator's tableau (solvers.integrators.Integrator.packed), then the blocks
# what ended a run of steps (0: nothing, go on); NEXT_STAGE: call the next stage of this step
GO, STOP_SINGULAR_POSE, STOP_MODEL, STOP_NONFINITE_Q, STOP_ABORT, STOP_LIMIT, STOP_END, NEXT_STAGE = range(8)

S_Q0, S_VMIN, S_VMAX = SEG["q0"], SEG["vmin"], SEG["vmax"]
S_XI1, S_XI2, S_XI3, S_XI4 = SEG["xi1"], SEG["xi2"], SEG["xi3"], SEG["xi4"]
S_SUPPORT, S_FRAME, S_PATH = SEG["support"], SEG["frame"], SEG["path"]
S_W, S_WD, S_WDD, S_P, S_J, S_DJ = SEG["w"], SEG["wd"], SEG["wdd"], SEG["p"], SEG["J"], SEG["dJ"]
S_H, S_RHO, S_A, S_B, S_C, S_D = SEG["H"], SEG["rho"], SEG["A"], SEG["b"], SEG["C"], SEG["d"]
S_DH, S_DRHO, S_DA, S_DB, S_DC, S_DD = SEG["dH"], SEG["drho"], SEG["dA"], SEG["db"], SEG["dC"], SEG["dd"]
S_LOOP = SEG["extra"]
S_JD = SEG["jd"]


_BLOCKS = (("q", 1), ("q_prev", 1), ("u", 1), ("lo", 1), ("hi", 1), ("qs", 1), ("xs", MAX_STAGES),
           ("hq", MAX_HISTORY), ("d0", 2), ("qc", 2), ("qmap", 1),
           ("qsc", 2))
# qc: Pinocchio's configuration (nq ≤ 2 nv) of an arm with continuous joints (nq ≠ nv, robots.arms), the
# vector the Pinocchio call reads; qmap: per joint coordinate i, where it sits in qc (robots.joint_config);
# qsc: the configuration of the stage q (a multi-stage integrator)


def loop_blocks(n: int) -> dict[str, tuple[int, int]]:
    """(offset, length) in the loop state of each block (n floats per unit of ``_BLOCKS``)."""
    from solvers.integrators import TABLEAU_SIZE

    out, at = {}, L_TAB + TABLEAU_SIZE
    for name, mult in _BLOCKS:
        out[name] = (at, mult * n)
        at += mult * n
    out["total"] = (at, 0)
    return out


def loop_size(n: int) -> int:
    """Floats of the loop state of an n-joint arm (slots L_*, the tableau, :func:`loop_blocks`): it is
    the KinematicQP workspace's ``extra`` segment."""
    return loop_blocks(n)["total"][0]


@njit(cache=True, nogil=True)
def _blk(ls, n, i):
    """Block i of :data:`_BLOCKS` (q = 0, q_prev, u, lo, hi, qs, xs, hq, d0, qc, qmap, qsc) of the loop state."""
    at = L_TAB + 2 * MAX_STAGES + MAX_STAGES * MAX_STAGES + MAX_HISTORY
    mults = (1, 1, 1, 1, 1, 1, MAX_STAGES, MAX_HISTORY, 2, 2, 1, 2)
    for j in range(i):
        at += mults[j] * n
    return ls[at:at + mults[i] * n]


def record_columns(n: int) -> int:
    """Columns of a recording row: t, q (n), u (n), w (3), p (3), ‖ε‖, σ_min."""
    return 2 * n + 9


@njit(cache=True, nogil=True)
def gather(kws, jp):
    """The capsules' joint data (segment ``jd``: R row-major, o, v, ω) from Pinocchio's Data, read in
    place through ``jp`` (3 addresses per capsule: oMi[j].rotation (column-major), .translation, ov[j])."""
    ncap = int(kws[K_NCAP])
    jd = seg(kws, S_JD)
    for k in range(ncap):
        Rm = carray(f64(jp[3 * k]), (9,))
        o = carray(f64(jp[3 * k + 1]), (3,))
        v = carray(f64(jp[3 * k + 2]), (6,))
        b = 18 * k
        for i in range(3):
            for j in range(3):
                jd[b + 3 * i + j] = Rm[i + 3 * j]
            jd[b + 9 + i] = o[i]
        for i in range(6):
            jd[b + 12 + i] = v[i]


@njit(cache=True, nogil=True)
def snapshot(kws, q, x, t, Jw, dJw, R, tp, ov, jp=None):
    """The eq. (26)–(27) snapshot at (q, x, t) into the workspace ``kws``; returns σ_min(J).

    Jw, dJw: Pinocchio's ``data.J``, ``data.dJ`` (6 × nv, world frame); R, tp, ov: the rotation,
    the translation and the spatial velocity (world frame, [v; ω]) of the frame's parent joint
    (``data.oMi[j]``, ``data.ov[j]``), all after ``computeJointJacobiansTimeVariation(model, data,
    q, x)``. The arithmetic is Pinocchio's own (``getFrameJacobian`` and
    ``getFrameJacobianTimeVariation``, LOCAL_WORLD_ALIGNED), so p, J and J̇ agree bit for bit.
    """
    n = int(kws[K_N])
    p, fr, sup = seg(kws, S_P), seg(kws, S_FRAME), seg(kws, S_SUPPORT)
    for i in range(3):
        p[i] = R[i, 0] * fr[0] + R[i, 1] * fr[1] + R[i, 2] * fr[2] + tp[i]
    # ṗ = v_j + ω_j × p, the frame point's velocity
    pd0 = ov[0] + (ov[4] * p[2] - ov[5] * p[1])
    pd1 = ov[1] + (ov[5] * p[0] - ov[3] * p[2])
    pd2 = ov[2] + (ov[3] * p[1] - ov[4] * p[0])
    J = seg(kws, S_J).reshape((3, n))
    dJ = seg(kws, S_DJ).reshape((3, n))
    for c in range(n):
        if sup[c] == 0.0:
            J[0, c] = J[1, c] = J[2, c] = 0.0
            dJ[0, c] = dJ[1, c] = dJ[2, c] = 0.0
            continue
        a0, a1, a2 = Jw[3, c], Jw[4, c], Jw[5, c]
        e0, e1, e2 = dJw[3, c], dJw[4, c], dJw[5, c]
        J[0, c] = Jw[0, c] - (p[1] * a2 - p[2] * a1)  # J_v − p × ω
        J[1, c] = Jw[1, c] - (p[2] * a0 - p[0] * a2)
        J[2, c] = Jw[2, c] - (p[0] * a1 - p[1] * a0)
        dJ[0, c] = dJw[0, c] - (p[1] * e2 - p[2] * e1) - (pd1 * a2 - pd2 * a1)  # J̇_v − p × ω̇ − ṗ × ω
        dJ[1, c] = dJw[1, c] - (p[2] * e0 - p[0] * e2) - (pd2 * a0 - pd0 * a2)
        dJ[2, c] = dJw[2, c] - (p[0] * e1 - p[1] * e0) - (pd0 * a1 - pd1 * a0)
    w, wd, wdd = seg(kws, S_W), seg(kws, S_WD), seg(kws, S_WDD)
    path_eval(int(kws[K_PATH]), seg(kws, S_PATH), t, w, wd, wdd)
    nx, m = int(kws[K_NX]), int(kws[K_M])
    lam = _assemble(q, x, seg(kws, S_Q0), kws[K_IOTA], J, dJ, p, w, wd, wdd, kws[K_KP], seg(kws, S_VMIN),
                    seg(kws, S_VMAX), seg(kws, S_XI1), seg(kws, S_XI2), seg(kws, S_XI3), seg(kws, S_XI4),
                    seg(kws, S_RHO), seg(kws, S_DRHO), seg(kws, S_A).reshape((m, nx)),
                    seg(kws, S_DA).reshape((m, nx)), seg(kws, S_B), seg(kws, S_DB), seg(kws, S_D),
                    seg(kws, S_DD))
    sig = math.sqrt(lam) if lam > 0.0 else 0.0
    kws[K_SIGMA] = sig
    if m != 3 or int(kws[K_P]) != 2 * n:  # the tasks beyond eq. (26)–(27) (robots.tasks.compiled)
        if jp is not None:  # the capsules' joint data, when there are obstacles (else jd is empty)
            if kws[K_NCAP] * kws[K_NOBS] > 0.0:
                gather(kws, jp)
        task_rows(kws, x, t, Jw, dJw, R, _blk(seg(kws, S_LOOP), n, 2))
    return sig


@njit(cache=True, nogil=True)
def _apply(kws, ls, x):
    """After the model step: guard + update of q, abort / limit / end checks (x: the command)."""
    n = int(kws[K_N])
    q, q_prev, u = _blk(ls, n, 0), _blk(ls, n, 1), _blk(ls, n, 2)
    lo, hi = _blk(ls, n, 3), _blk(ls, n, 4)
    d = seg(kws, S_D) if ls[L_STAGES] == 1.0 else _blk(ls, n, 8)  # eq. (27)'s bounds at q_k
    ok, viol, active, xmax = apply_command(q, q_prev, x, u, d, ls[L_DT], lo, hi, ls[L_GUARD] != 0.0)
    if not ok:
        return STOP_NONFINITE_Q
    if ls[L_SPLIT] != 0.0:  # nq ≠ nv: Pinocchio's configuration by its integrate
        integrate_config(q, u, _blk(ls, n, 9), _blk(ls, n, 10), ls[L_DT])
    nh = int(ls[L_NHIST])
    if nh > 0:  # the multistep term's history: the applied increments Δq = dt·u, newest first
        hq = _blk(ls, n, 7)
        for i in range(n):
            for h in range(nh - 1, 0, -1):
                hq[h * n + i] = hq[(h - 1) * n + i]
            hq[i] = ls[L_DT] * u[i]
    ls[L_ACTIVE] = 1.0 if active else 0.0
    if active:
        ls[L_GUARD_STEPS] += 1.0
    if xmax > ls[L_XMAX]:
        ls[L_XMAX] = xmax
    k = int(ls[L_K]) + 1
    ls[L_K] = k
    if viol > ls[L_VIOLATION]:
        ls[L_VIOLATION] = viol
    e0, e1, e2 = ls[L_W0] - ls[L_P0], ls[L_W0 + 1] - ls[L_P0 + 1], ls[L_W0 + 2] - ls[L_P0 + 2]
    e = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    ls[L_ERROR] = e
    if not e <= ls[L_ABORT]:
        return STOP_ABORT
    if viol > ls[L_LIMIT_TOL] and ls[L_STOP_ON_LIMIT] != 0.0:
        return STOP_LIMIT
    if k >= ls[L_STEPS]:
        return STOP_END
    return GO


@njit(cache=True, nogil=True)
def _record(kws, code, rec):
    """Row k of the recording (t, q_k, u_k, w, p, ‖ε‖, σ_min) after a step that applied u_k.

    ``rec`` with fewer than 2 rows: not recording."""
    if rec.shape[0] < 2 or code == STOP_SINGULAR_POSE or code == STOP_MODEL or code == STOP_NONFINITE_Q:
        return  # the step stopped before the update of q: nothing applied, nothing recorded
    ls = seg(kws, S_LOOP)
    n = int(kws[K_N])
    k = int(ls[L_K]) - 1
    r = rec[k]
    r[0] = k * ls[L_DT]
    q_prev, u = _blk(ls, n, 1), _blk(ls, n, 2)
    for i in range(n):
        r[1 + i] = q_prev[i]  # q_k (q_prev after the update)
        r[1 + n + i] = u[i]  # u_k
    for i in range(3):
        r[1 + 2 * n + i] = ls[L_W0 + i]
        r[4 + 2 * n + i] = ls[L_P0 + i]
    r[7 + 2 * n] = ls[L_RESIDUAL]
    r[8 + 2 * n] = ls[L_SIGMA]


@njit(cache=True, nogil=True)
def pre_stage(kws, Jw, dJw, R, tp, ov, jp, sws, s):
    """The snapshot of stage s of step k at (q_s, x_s, t_s), and (s = 0) the σ_min check. Returns (code, t_k).

    x_s is the network's stage state (its first nx entries); q_s = q_k at s = 0, else the stage q.
    """
    n = int(kws[K_N])
    ls = seg(kws, S_LOOP)
    t = int(ls[L_K]) * ls[L_DT]
    o_y = int(sws[_k.W_O_Y])
    q = _blk(ls, n, 0) if s == 0 else _blk(ls, n, 5)
    ts = _k.stage_time(t, ls[L_TAB + s], ls[L_DT])
    sig = snapshot(kws, q, sws[o_y:o_y + n], ts, Jw, dJw, R, tp, ov, jp)
    if s == 0:
        ls[L_SIGMA] = sig
        w, p = seg(kws, S_W), seg(kws, S_P)
        for i in range(3):
            ls[L_W0 + i] = w[i]
            ls[L_P0 + i] = p[i]
        if ls[L_STAGES] != 1.0:
            d, d0 = seg(kws, S_D), _blk(ls, n, 8)
            for i in range(2 * n):
                d0[i] = d[i]
        if sig < ls[L_SINGULAR] and ls[L_HARD] != 0.0:
            return STOP_SINGULAR_POSE, t
    return GO, t


@njit(cache=True, nogil=True)
def post_stage(kws, sws, s, status, res, rec):
    """After the network's stage s (``status`` from its generated stage): the next stage's q (NEXT_STAGE),
    or the step's command, its guard and the update of q (``_apply``), and the recording."""
    ls = seg(kws, S_LOOP)
    n = int(kws[K_N])
    S = int(ls[L_STAGES])
    if status != _k.OK and status != _k.STAGE:
        ls[L_MODEL_STATUS] = status
        return STOP_MODEL
    if s == 0:
        ls[L_RESIDUAL] = res
    o_yp = int(sws[_k.W_O_YP])
    if S == 1 and ls[L_NHIST] == 0.0:  # forward Euler: u = x_k, the state the step started from
        code = _apply(kws, ls, sws[o_yp:o_yp + n])
        _record(kws, code, rec)
        return code
    xs = _blk(ls, n, 6)
    o_x = int(sws[_k.W_O_Y]) if status == _k.STAGE else o_yp
    dt = ls[L_DT]
    if status == _k.STAGE:  # x_s was the stage state evaluated; the next stage's q from the x_j so far
        if s == 0:  # x_0: the state the step started from (x_s of later stages was kept below)
            o_y0 = int(sws[_k.W_O_Y0])
            for i in range(n):
                xs[i] = sws[o_y0 + i]
        q, qs = _blk(ls, n, 0), _blk(ls, n, 5)
        ra = L_TAB + MAX_STAGES + (s + 1) * MAX_STAGES
        split = ls[L_SPLIT] != 0.0
        for i in range(n):
            acc = 0.0
            for j in range(s + 1):
                acc += ls[ra + j] * xs[j * n + i]
            qs[i] = q[i] + dt * acc
            if split:  # nq ≠ nv: the stage configuration integrate(qc, dt·Σ a x) (robots.joint_config)
                integrate_joint(_blk(ls, n, 9), _blk(ls, n, 11), _blk(ls, n, 10), i, qs[i], dt * acc)
        # the stage state the network evaluates next is x_{s+1} (now in sws's y): keep it for the sums
        for i in range(n):
            xs[(s + 1) * n + i] = sws[o_x + i]
        return NEXT_STAGE
    # the last stage: u = Σ_s b_s x_s (+ Σ_h β_h Δq_{k−1−h}/dt once the history exists)
    if S == 1:
        o_y0 = int(sws[_k.W_O_Y0])
        for i in range(n):
            xs[i] = sws[o_y0 + i]
    ux = _blk(ls, n, 5)  # the stage q is free now: the command goes there
    rb = L_TAB + MAX_STAGES + MAX_STAGES * MAX_STAGES
    nh = int(ls[L_NHIST])
    multistep = nh > 0 and int(ls[L_K]) >= nh
    hq = _blk(ls, n, 7)
    for i in range(n):
        acc = 0.0
        for j in range(S):
            acc += ls[rb + j] * xs[j * n + i]
        if multistep:
            extra = 0.0
            for h in range(nh):
                extra += ls[rb + MAX_STAGES + h] * hq[h * n + i]
            acc += extra / dt
        ux[i] = acc
    code = _apply(kws, ls, ux)
    _record(kws, code, rec)
    return code


@njit(cache=True, nogil=True)
def snapshot_arrays(kws):
    """The eq. (26)–(27) snapshot's twelve arrays, views of the KinematicQP workspace."""
    nx, m, p2 = int(kws[K_NX]), int(kws[K_M]), int(kws[K_P])
    return (seg(kws, S_H).reshape((nx, nx)), seg(kws, S_RHO), seg(kws, S_A).reshape((m, nx)), seg(kws, S_B),
            seg(kws, S_C).reshape((p2, nx)), seg(kws, S_D), seg(kws, S_DH).reshape((nx, nx)), seg(kws, S_DRHO),
            seg(kws, S_DA).reshape((m, nx)), seg(kws, S_DB), seg(kws, S_DC).reshape((p2, nx)), seg(kws, S_DD))


@njit(cache=True, nogil=True)
def qp_step(kws, Jw, dJw, R, tp, ov, jp, sws, qbuf, handle, rec):
    """One whole robot step of ``qp``: the snapshot, daqp's C solve (solvers.daqp_direct), y = y*, the rest.

    ``qbuf``, ``handle``: the stepper's QPSolver.direct (its buffer, bound to this H and ρ); ``rec``: the
    recording (fewer than 2 rows: none).
    """
    ls = seg(kws, S_LOOP)
    code, t = pre_stage(kws, Jw, dJw, R, tp, ov, jp, sws, 0)
    if code != GO:
        return code
    n, nx, m, p2 = int(kws[K_N]), int(kws[K_NX]), int(kws[K_M]), int(kws[K_P])
    H, rho, A = seg(kws, S_H).reshape((nx, nx)), seg(kws, S_RHO), seg(kws, S_A).reshape((m, nx))
    b, C, d = seg(kws, S_B), seg(kws, S_C).reshape((p2, nx)), seg(kws, S_D)
    Ad, bu, bl, x, lam = daqp_parts(qbuf, nx, m + p2)
    if not pack_daqp(H, rho, A, b, C, d, Ad, bu, bl):
        ls[L_MODEL_STATUS] = 0.0
        return STOP_MODEL
    flag = daqp_solve(handle)
    if flag != 1:
        ls[L_MODEL_STATUS] = flag
        return STOP_MODEL
    ls[L_RESIDUAL] = _k.qp_finish(H, rho, A, b, C, d, x, lam, sws)
    o_yp = int(sws[_k.W_O_YP])
    code = _apply(kws, ls, sws[o_yp:o_yp + n])
    _record(kws, code, rec)
    return code
