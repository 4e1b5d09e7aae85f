"""The fused robot step: one Pinocchio call, then ONE compiled call for everything else (issue 10).

Per step k the Python loop of ``robots.fused_loop.FusedLoop.run`` does only

    pin.computeJointJacobiansTimeVariation(model, data, q_k, x_k)      # FK, J, J̇ of every joint
    code = network_step_t(table, row)                                 # the rest, compiled (nogil)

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

from numba import njit

from solvers import kernel as _k
from solvers.daqp_direct import parts as daqp_parts
from solvers.daqp_direct import solve as daqp_solve
from solvers.exact import pack_daqp

from .guard import apply_command
from .kinematic_qp import K_IOTA, K_KP, K_N, K_NX, K_PATH, K_SIGMA, SEG, _assemble, seg
from .paths import path_eval

# loop-state slots: the configuration, then the readouts, then q, q_prev, u, q⁻, q⁺ (n each)
(L_DT, L_GUARD, L_ABORT, L_LIMIT_TOL, L_STOP_ON_LIMIT, L_SINGULAR, L_HARD, L_KIND, L_FAMILY, L_KKT,
 L_STEPS, L_K, L_RESIDUAL, L_SIGMA, L_VIOLATION, L_ACTIVE, L_GUARD_STEPS, L_XMAX, L_ERROR,
 L_MODEL_STATUS, L_HEADER) = range(21)
# what ended a run of steps (0: nothing, go on)
GO, STOP_SINGULAR_POSE, STOP_MODEL, STOP_NONFINITE_Q, STOP_ABORT, STOP_LIMIT, STOP_END = range(7)

S_Q0, S_VMIN, S_VMAX = SEG["q0"], SEG["vmin"], SEG["vmax"]
S_XI1, S_XI2, S_XI3, S_XI4 = SEG["xi1"], SEG["xi2"], SEG["xi3"], SEG["xi4"]
S_SUPPORT, S_FRAME, S_PATH = SEG["support"], SEG["frame"], SEG["path"]
S_W, S_WD, S_WDD, S_P, S_J, S_DJ = SEG["w"], SEG["wd"], SEG["wdd"], SEG["p"], SEG["J"], SEG["dJ"]
S_H, S_RHO, S_A, S_B, S_C, S_D = SEG["H"], SEG["rho"], SEG["A"], SEG["b"], SEG["C"], SEG["d"]
S_DH, S_DRHO, S_DA, S_DB, S_DC, S_DD = SEG["dH"], SEG["drho"], SEG["dA"], SEG["db"], SEG["dC"], SEG["dd"]
S_LOOP = SEG["extra"]


def loop_size(n: int) -> int:
    """Floats of the loop state of an n-joint arm (slots L_*, then q, q_prev, u, q⁻, q⁺): it is the
    KinematicQP workspace's ``extra`` segment."""
    return L_HEADER + 5 * n


def record_columns(n: int) -> int:
    """Columns of a recording row: t, q (n), u (n), w (3), p (3), ‖ε‖, σ_min."""
    return 2 * n + 9


@njit(cache=True, nogil=True)
def snapshot(kws, q, x, t, Jw, dJw, R, tp, ov):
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
    nx = int(kws[K_NX])
    lam = _assemble(q, x, seg(kws, S_Q0), kws[K_IOTA], J, dJ, p, w, wd, wdd, kws[K_KP], seg(kws, S_VMIN),
                    seg(kws, S_VMAX), seg(kws, S_XI1), seg(kws, S_XI2), seg(kws, S_XI3), seg(kws, S_XI4),
                    seg(kws, S_RHO), seg(kws, S_DRHO), seg(kws, S_A).reshape((3, nx)),
                    seg(kws, S_DA).reshape((3, nx)), seg(kws, S_B), seg(kws, S_DB), seg(kws, S_D),
                    seg(kws, S_DD))
    sig = math.sqrt(lam) if lam > 0.0 else 0.0
    kws[K_SIGMA] = sig
    return sig


@njit(cache=True, nogil=True)
def _apply(kws, ls, x):
    """After the model step: guard + Euler update of q, abort / limit / end checks (x: the command)."""
    n = int(kws[K_N])
    o = L_HEADER
    q, q_prev, u = ls[o:o + n], ls[o + n:o + 2 * n], ls[o + 2 * n:o + 3 * n]
    lo, hi = ls[o + 3 * n:o + 4 * n], ls[o + 4 * n:o + 5 * n]
    ok, viol, active, xmax = apply_command(q, q_prev, x, u, seg(kws, S_D), ls[L_DT], lo, hi, ls[L_GUARD] != 0.0)
    if not ok:
        return STOP_NONFINITE_Q
    ls[L_ACTIVE] = 1.0 if active else 0.0
    if active:
        ls[L_GUARD_STEPS] += 1.0
    if xmax > ls[L_XMAX]:
        ls[L_XMAX] = xmax
    k = int(ls[L_K]) + 1
    ls[L_K] = k
    if viol > ls[L_VIOLATION]:
        ls[L_VIOLATION] = viol
    w, p = seg(kws, S_W), seg(kws, S_P)
    e0, e1, e2 = w[0] - p[0], w[1] - p[1], w[2] - p[2]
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
    """Row k of the recording (t, q_k, u_k, w, p, ‖ε‖, σ_min) after a step that applied u_k."""
    if code == STOP_SINGULAR_POSE or code == STOP_MODEL or code == STOP_NONFINITE_Q:
        return  # the step stopped before the Euler update: nothing applied, nothing recorded
    ls = seg(kws, S_LOOP)
    n = int(kws[K_N])
    k = int(ls[L_K]) - 1
    r = rec[k]
    r[0] = k * ls[L_DT]
    for i in range(n):
        r[1 + i] = ls[L_HEADER + n + i]  # q_k (q_prev after the update)
        r[1 + n + i] = ls[L_HEADER + 2 * n + i]  # u_k
    w, p = seg(kws, S_W), seg(kws, S_P)
    for i in range(3):
        r[1 + 2 * n + i] = w[i]
        r[4 + 2 * n + i] = p[i]
    r[7 + 2 * n] = ls[L_RESIDUAL]
    r[8 + 2 * n] = ls[L_SIGMA]


@njit(cache=True, nogil=True)
def _snapshot_step(kws, ls, Jw, dJw, R, tp, ov, sws):
    """The snapshot of step k and the σ_min check. Returns (code, t)."""
    n = int(kws[K_N])
    t = int(ls[L_K]) * ls[L_DT]
    o_y = _k.layout(int(sws[_k.W_N]), int(sws[_k.W_M]), int(sws[_k.W_P]))[1]
    sig = snapshot(kws, ls[L_HEADER:L_HEADER + n], sws[o_y:o_y + n], t, Jw, dJw, R, tp, ov)
    ls[L_SIGMA] = sig
    if sig < ls[L_SINGULAR] and ls[L_HARD] != 0.0:
        return STOP_SINGULAR_POSE, t
    return GO, t


@njit(cache=True, nogil=True)
def network_step(kws, Jw, dJw, R, tp, ov, sws, noise, row):
    """One whole robot step of a network model (see the module docstring). Returns a STOP_* code or GO.

    ``kws``: the KinematicQP workspace with the loop state as its ``extra`` segment; ``sws``: the
    Stepper's workspace; ``noise[row]``: this step's white-noise row.
    """
    ls = seg(kws, S_LOOP)
    code, t = _snapshot_step(kws, ls, Jw, dJw, R, tp, ov, sws)
    if code != GO:
        return code
    n, nx = int(kws[K_N]), int(kws[K_NX])
    p2 = 2 * n
    status, res = _k.euler_step(
        int(ls[L_KIND]), int(ls[L_FAMILY]), int(ls[L_KKT]), t,
        seg(kws, S_H).reshape((nx, nx)), seg(kws, S_RHO), seg(kws, S_A).reshape((3, nx)), seg(kws, S_B),
        seg(kws, S_C).reshape((p2, nx)), seg(kws, S_D), seg(kws, S_DH).reshape((nx, nx)), seg(kws, S_DRHO),
        seg(kws, S_DA).reshape((3, nx)), seg(kws, S_DB), seg(kws, S_DC).reshape((p2, nx)), seg(kws, S_DD),
        sws, noise, row)
    if status != 0:
        ls[L_MODEL_STATUS] = status
        return STOP_MODEL
    ls[L_RESIDUAL] = res
    o_yp = _k.layout(int(sws[_k.W_N]), int(sws[_k.W_M]), int(sws[_k.W_P]))[2]
    return _apply(kws, ls, sws[o_yp:o_yp + n])


@njit(cache=True, nogil=True)
def network_step_rec(kws, Jw, dJw, R, tp, ov, sws, noise, row, rec):
    """:func:`network_step`, then the step's row of the recording ``rec`` (Experiment.run)."""
    code = network_step(kws, Jw, dJw, R, tp, ov, sws, noise, row)
    _record(kws, code, rec)
    return code


@njit(cache=True, nogil=True)
def qp_step(kws, Jw, dJw, R, tp, ov, sws, qbuf, handle):
    """One whole robot step of ``qp``: the snapshot, daqp's C solve (solvers.daqp_direct), y = y*, the rest.

    ``qbuf``, ``handle``: the stepper's QPSolver.direct (its buffer, bound to this H and ρ).
    """
    ls = seg(kws, S_LOOP)
    code, t = _snapshot_step(kws, ls, Jw, dJw, R, tp, ov, sws)
    if code != GO:
        return code
    n, nx = int(kws[K_N]), int(kws[K_NX])
    H, rho, A = seg(kws, S_H).reshape((nx, nx)), seg(kws, S_RHO), seg(kws, S_A).reshape((3, nx))
    b, C, d = seg(kws, S_B), seg(kws, S_C).reshape((2 * n, nx)), seg(kws, S_D)
    Ad, bu, bl, x, lam = daqp_parts(qbuf, nx, 3 + 2 * n)
    if not pack_daqp(H, rho, A, b, C, d, Ad, bu, bl):
        ls[L_MODEL_STATUS] = 0.0
        return STOP_MODEL
    flag = daqp_solve(handle)
    if flag != 1:
        ls[L_MODEL_STATUS] = flag
        return STOP_MODEL
    ls[L_RESIDUAL] = _k.qp_finish(H, rho, A, b, C, d, x, lam, sws)
    o_yp = _k.layout(int(sws[_k.W_N]), int(sws[_k.W_M]), int(sws[_k.W_P]))[2]
    return _apply(kws, ls, sws[o_yp:o_yp + n])


@njit(cache=True, nogil=True)
def qp_step_rec(kws, Jw, dJw, R, tp, ov, sws, qbuf, handle, rec):
    """:func:`qp_step`, then the step's row of the recording ``rec``."""
    code = qp_step(kws, Jw, dJw, R, tp, ov, sws, qbuf, handle)
    _record(kws, code, rec)
    return code
