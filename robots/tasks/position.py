"""``position`` (the default; paper §5, eq. 26): the end effector's 3-D position, 3 equality rows.

    A = J_v(q),   b = ẇ(t) + k_p (w(t) − f(q)),   Ȧ = J̇_v(q, q̇),   ḃ = ẅ + k_p (ẇ − J_v q̇)

J_v: the 3×n position Jacobian of the end-effector frame (LOCAL_WORLD_ALIGNED); J̇_v its time
variation (Pinocchio's ``getFrameJacobianTimeVariation`` — the classical derivative of the
LOCAL_WORLD_ALIGNED Jacobian, which is what Ȧ needs; Pinocchio issue 2141 is about dJ·v not being
the classical *acceleration*, which we never form; tests/test_tasks.py checks Ȧ against central
differences). k_p = 0 is the paper. Compiled in ``robots.kinematic_qp._assemble`` (with posture and
eq. 27, the kernel that gives today's results bit for bit).
"""

NAME = "position"
ROWS = 3
