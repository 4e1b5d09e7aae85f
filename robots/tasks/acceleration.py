"""The joint-acceleration limit (ours, NOT in the paper; off by default): |q̇_k − q̇_{k−1}| ≤ a_max·dt.

    C = [I; −I] (on the q̇ columns),   d = [u_{k−1} + a_max dt; −u_{k−1} + a_max dt]

2n inequality rows after eq. (27)'s; u_{k−1} is the last APPLIED joint velocity (the loop's state;
0 at k = 0, so the first command is bounded by a_max·dt too). pink's AccelerationLimit has the same
form. It is a discrete-time bound: d is constant over a step (ḋ = 0 within it; it jumps between
steps as u does), and Ċ = 0. a_max = ``accel_max`` [rad/s²] (None: the rows are absent).
"""

from __future__ import annotations

from numba import njit

NAME = "acceleration"


def rows(n: int) -> int:
    """Inequality rows of the limit on an n-joint arm."""
    return 2 * n


@njit(cache=True, nogil=True)
def accel_rows(u_prev, amax_dt, d, dd, row0):
    """d[row0 : row0 + 2n], ḋ of the limit (C's rows are constant, set once)."""
    n = u_prev.shape[0]
    for i in range(n):
        d[row0 + i] = u_prev[i] + amax_dt
        d[row0 + n + i] = -u_prev[i] + amax_dt
        dd[row0 + i] = 0.0
        dd[row0 + n + i] = 0.0
