"""Tasks and limits of the kinematic-control TVQP (issue 23): each a declaration of its rows.

The robot's TVQP (eq. 2, x = q̇ or [q̇; s]) is the SUM of the chosen tasks and limits; each adds

    cost rows (H, ρ), equality rows (A, b), inequality rows (C, d), and the time derivative of every
    row (Ḣ, ρ̇, Ȧ, ḃ, Ċ, ḋ; the zeroing networks' ∂ε/∂t = N y + σ, eq. 7)

one file per task or limit (as solvers/networks/ is one file per network):

=================  ==========  =============================================  ==================
name               rows        what                                           module
=================  ==========  =============================================  ==================
posture            cost        ρ = ι (q − q₀), eq. (26)                       posture
position           3 eq.       J_v q̇ = ẇ, eq. (26) (track="position")         position
pose               +3 eq.      J_ω q̇ = ω_d + k_p log3(R_d Rᵀ) (track="pose")   pose (ours)
joint_limits       2n ineq.    eq. (27)'s d⁻(q) ≤ q̇ ≤ d⁺(q)                   joint_limits
acceleration       2n ineq.    |q̇ − u_{k−1}| ≤ a_max dt (accel_max)            acceleration (ours)
obstacles          k·m ineq.   velocity damper per capsule–sphere pair          obstacles (ours)
=================  ==========  =============================================  ==================

Row order in the snapshot: equality [position; pose]; inequality [eq. 27 (2n); acceleration (2n);
obstacles (k·m, capsule-major)]. ``position`` + ``posture`` + eq. (27) is today's eq. (26)–(27), bit
for bit (the same compiled kernel, robots.kinematic_qp._assemble); the other kernels fill only
their own rows. Every shipped task runs inside the fused step (robots.fused) and on the reference
path (robots.kinematic_qp.KinematicQP.update) through the same compiled functions. A task of your
own: :class:`UserTask` (docs/TASKS.md), on the reference path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import acceleration, joint_limits, obstacles, pose, position, posture

__all__ = ["Layout", "UserTask", "acceleration", "joint_limits", "obstacles", "pose", "position", "posture"]


@dataclass(frozen=True)
class Layout:
    """Where each task's rows sit in the snapshot: m equality rows, p inequality rows."""

    n: int  # joints
    pose: bool = False
    accel: bool = False
    pairs: int = 0  # capsule–sphere pairs
    user_eq: int = 0  # equality rows of user tasks
    user_ineq: int = 0  # inequality rows of user tasks

    @property
    def m_track(self) -> int:
        return position.ROWS + (pose.ROWS if self.pose else 0)

    @property
    def m(self) -> int:
        return self.m_track + self.user_eq

    @property
    def accel_row0(self) -> int:
        return joint_limits.rows(self.n)

    @property
    def obstacle_row0(self) -> int:
        return self.accel_row0 + (acceleration.rows(self.n) if self.accel else 0)

    @property
    def user_row0(self) -> int:
        return self.obstacle_row0 + self.pairs

    @property
    def p(self) -> int:
        return self.user_row0 + self.user_ineq


class UserTask:
    """A task or limit of your own (docs/TASKS.md): subclass, set ``eq_rows`` / ``ineq_rows``, and fill
    your rows in :meth:`fill`. It runs on the reference path (Python per step; an experiment with a
    user task is not fused).

    ``fill(ctx, A, b, dA, db, C, d, dC, dd)`` receives views of YOUR rows only (A: eq_rows × nx, …) and
    writes them in place; ``ctx`` is the :class:`robots.kinematic_qp.KinematicQP` after its own rows
    were filled at (q, q̇ = x, t): ``ctx.model``, ``ctx.data`` (Pinocchio, with joint Jacobians and their
    time variation computed), ``ctx.q``, ``ctx.x``, ``ctx.t``, ``ctx.frame_id``, ``ctx.p``, ``ctx.w``.
    Give the time derivatives dA, db, dC, dd too (zeros if your rows are constant).
    """

    eq_rows: int = 0
    ineq_rows: int = 0
    name: str = "user"

    def fill(self, ctx, A: np.ndarray, b: np.ndarray, dA: np.ndarray, db: np.ndarray, C: np.ndarray,
             d: np.ndarray, dC: np.ndarray, dd: np.ndarray) -> None:  # pragma: no cover - interface
        raise NotImplementedError
