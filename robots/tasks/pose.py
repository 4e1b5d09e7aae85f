"""``pose`` (ours, NOT in the paper): the end effector's position AND orientation, 6 equality rows.

The paper's eq. (26) task J_v q̇ = ẇ (robots.tasks.position) gets three more rows, the angular
velocity of the end-effector frame:

    [J_v; J_ω] q̇ = [ẇ + k_p (w − f(q)); ω_d + k_p e_R],     e_R = log3(R_d R(q)ᵀ)

* orientation error e_R: **log3 of the relative rotation** R_d R(q)ᵀ (a rotation vector in the base
  frame: R_d = exp([e_R]×) R(q)); ‖e_R‖ = the angle between the frames, the summary's
  ``max_orientation_error_rad``. R(q) is the frame's rotation (Pinocchio's oMf), J_ω the rows 3–5 of
  its LOCAL_WORLD_ALIGNED Jacobian (= the world-frame angular Jacobian, ``data.J[3:6]`` on the
  frame's support), ω = J_ω q̇.
* the target orientation R_d is held at the start orientation R(q₀) (ω_d = ω̇_d = 0) by default; a
  waypoint CSV with qw,qx,qy,qz columns makes it R_d(t), ω_d(t), ω̇_d(t) of the file's
  rotation-vector spline (robots.waypoints.orientation_eval, analytic; ours), evaluated in the
  compiled rows (K_POSE = 2, robots.tasks.compiled) on the fused step and the reference path alike.
* k_p is ``kp`` (the position feedback's gain, one gain for both; 0 = the paper's pure velocity task,
  in which case e_R does not enter the rows and the orientation is held by the velocity rows alone).

Time derivatives (eq. 7's N and σ), analytic, along q̇ = x:

    d/dt J_ω = J̇_ω  (Pinocchio's joint Jacobian time variation, ``data.dJ[3:6]``)
    d/dt b_ω = ω̇_d + k_p ė_R,   ė_R = Jlog3(E) (Eᵀ ω_d − ω),   E = R_d Rᵀ

(Ė = [ω_d]× E − E [ω]× = E [Eᵀω_d − ω]×, and Jlog3 is log3's Jacobian for such a right
perturbation, robots.tasks.rotations; tests/test_tasks.py checks ė_R against central differences).
"""

from __future__ import annotations

from numba import njit

from .rotations import jlog3_into, log3_into

ROWS = 3  # equality rows this task adds to position's 3
NAME = "pose"


@njit(cache=True, nogil=True)
def pose_rows(R, frot, Rd, sup, Jw, dJw, x, kp, A, dA, b, db, E, e, Jl, moving, omd, domd):
    """Rows 3–5 of A, Ȧ, b, ḃ (the orientation part); e ← e_R. Returns θ = ‖e_R‖.

    R: the parent joint's rotation (world); frot: the frame's rotation in it; Rd: the target; sup:
    the support mask of the frame (1.0 on the columns of the joints that move it); E, e, Jl: scratch
    (3×3, 3, 3×3); moving: the target moves (a waypoint CSV's orientations), with ω_d = omd and
    ω̇_d = domd (3,); else R_d is held (ω_d = ω̇_d = 0, today's rows bit for bit)."""
    n = x.shape[0]
    w0 = w1 = w2 = 0.0
    for c in range(n):
        if sup[c] == 0.0:
            for i in range(3):
                A[3 + i, c] = 0.0
                dA[3 + i, c] = 0.0
            continue
        for i in range(3):
            A[3 + i, c] = Jw[3 + i, c]
            dA[3 + i, c] = dJw[3 + i, c]
        w0 += Jw[3, c] * x[c]
        w1 += Jw[4, c] * x[c]
        w2 += Jw[5, c] * x[c]
    # E = Rd (R frot)ᵀ = Rd frotᵀ Rᵀ
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                rf_jk = R[j, 0] * frot[0, k] + R[j, 1] * frot[1, k] + R[j, 2] * frot[2, k]  # (R frot)[j, k]
                acc += Rd[i, k] * rf_jk
            E[i, j] = acc
    th = log3_into(E, e)
    jlog3_into(th, e, Jl)
    if not moving:
        for i in range(3):
            b[3 + i] = kp * e[i]
            db[3 + i] = -kp * (Jl[i, 0] * w0 + Jl[i, 1] * w1 + Jl[i, 2] * w2)
        return th
    # u = Eᵀ ω_d − ω: ė_R = Jlog3(E) u
    u0 = E[0, 0] * omd[0] + E[1, 0] * omd[1] + E[2, 0] * omd[2] - w0
    u1 = E[0, 1] * omd[0] + E[1, 1] * omd[1] + E[2, 1] * omd[2] - w1
    u2 = E[0, 2] * omd[0] + E[1, 2] * omd[1] + E[2, 2] * omd[2] - w2
    for i in range(3):
        b[3 + i] = omd[i] + kp * e[i]
        db[3 + i] = domd[i] + kp * (Jl[i, 0] * u0 + Jl[i, 1] * u1 + Jl[i, 2] * u2)
    return th
