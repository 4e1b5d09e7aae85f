"""The compiled rows of the tasks beyond eq. (26)–(27) (pose, acceleration, obstacles), on the workspace.

:func:`task_rows` is called after ``robots.kinematic_qp._assemble`` (position + posture + eq. 27) by
both the fused step (robots.fused.snapshot) and the reference path (KinematicQP.update); with none
of these tasks chosen it does nothing, so the default snapshot is today's bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..waypoints import orientation_eval
from ..workspace import (  # (the same slot names as robots.kinematic_qp imports: a list, not logic)
    K_ACC0,
    K_AMAXDT,
    K_DMIN,
    K_DS,
    K_GAIN,
    K_KP,
    K_M,
    K_N,
    K_NCAP,
    K_NOBS,
    K_NX,
    K_OBS0,
    K_P,
    K_POSE,
    K_THETA,
    SEG,
    seg,
)
from .acceleration import accel_rows
from .obstacles import CAP_COLS, JD_COLS, obstacle_rows
from .pose import pose_rows

S_SUPPORT, S_FROT, S_RD, S_E, S_ER, S_JL = SEG["support"], SEG["frot"], SEG["Rd"], SEG["E"], SEG["eR"], SEG["Jl"]
S_CAPS, S_JD, S_OBS, S_DIST = SEG["caps"], SEG["jd"], SEG["obs"], SEG["dist"]
S_PATH = SEG["path"]
POSE_FOLLOW = 2.0  # K_POSE: 1 = R_d held (at R(q₀)), 2 = R_d(t) of the path's orientations (a waypoint CSV)
S_A, S_B, S_C, S_D = SEG["A"], SEG["b"], SEG["C"], SEG["d"]
S_DA, S_DB, S_DC, S_DD = SEG["dA"], SEG["db"], SEG["dC"], SEG["dd"]


@njit(cache=True, nogil=True)
def task_rows(kws, x, t, Jw, dJw, R, u_prev):
    """The pose rows (K_POSE: 1 held target, 2 the path's R_d(t)), the acceleration rows (K_AMAXDT > 0), the
    obstacle rows (K_NCAP·K_NOBS > 0).

    x: q̇ (n); Jw, dJw: Pinocchio's world-frame joint Jacobians and their time variation (6 × nv);
    R: the end-effector frame's parent-joint rotation; u_prev: the last applied q̇ (the acceleration
    limit); the capsules' joint data must be in the ``jd`` segment (gathered after Pinocchio's call)."""
    n, nx, m, p = int(kws[K_N]), int(kws[K_NX]), int(kws[K_M]), int(kws[K_P])
    if kws[K_POSE] != 0.0:
        Rd = seg(kws, S_RD).reshape((3, 3))
        moving = kws[K_POSE] == POSE_FOLLOW
        om = np.zeros(6)  # ω_d, ω̇_d
        if moving:  # R_d(t) of the waypoint CSV's orientations (robots.waypoints)
            orientation_eval(seg(kws, S_PATH), t, Rd, om[:3], om[3:])
        kws[K_THETA] = pose_rows(R, seg(kws, S_FROT).reshape((3, 3)), Rd,
                                 seg(kws, S_SUPPORT), Jw, dJw, x[:n], kws[K_KP], seg(kws, S_A).reshape((m, nx)),
                                 seg(kws, S_DA).reshape((m, nx)), seg(kws, S_B), seg(kws, S_DB),
                                 seg(kws, S_E).reshape((3, 3)), seg(kws, S_ER), seg(kws, S_JL).reshape((3, 3)),
                                 moving, om[:3], om[3:])
    if kws[K_AMAXDT] > 0.0:
        accel_rows(u_prev, kws[K_AMAXDT], seg(kws, S_D), seg(kws, S_DD), int(kws[K_ACC0]))
    ncap, nobs = int(kws[K_NCAP]), int(kws[K_NOBS])
    if ncap * nobs > 0:
        kws[K_DMIN] = obstacle_rows(seg(kws, S_CAPS).reshape((ncap, CAP_COLS)),
                                    seg(kws, S_JD).reshape((ncap, JD_COLS)), seg(kws, S_OBS).reshape((nobs, 7)),
                                    t, kws[K_GAIN], kws[K_DS], Jw, dJw, x[:n], seg(kws, S_C).reshape((p, nx)),
                                    seg(kws, S_DC).reshape((p, nx)), seg(kws, S_D), seg(kws, S_DD),
                                    int(kws[K_OBS0]), seg(kws, S_DIST))


@njit(cache=True, nogil=True)
def any_task(kws):
    """True when :func:`task_rows` has something to do."""
    return kws[K_POSE] != 0.0 or kws[K_AMAXDT] > 0.0 or kws[K_NCAP] * kws[K_NOBS] > 0.0
