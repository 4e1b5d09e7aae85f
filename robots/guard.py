"""Applying the command to the arm: the forward-Euler update of q, and the command guard (ours).

Each step the controller (the network, or ``qp``) hands over its joint velocity x_k (its state's
first n entries). The arm applies u_k and integrates q by forward Euler (paper §5):

    literal (the paper):   u_k = x_k
    guard (ours, ``guard=True``, off by default):
                           u_k,i = min(max(x_k,i, d⁻_i(q_k), (q⁻_i − q_k,i)/dt), d⁺_i(q_k), (q⁺_i − q_k,i)/dt)
    then                   q_{k+1} = q_k + dt · u_k

d⁻, d⁺ are eq. (27)'s bounds at q_k (the snapshot's d = [d⁺; −d⁻]), so the applied velocity stays
within ±q̇_max and falls to 0 at a joint limit. The two (q± − q)/dt terms make the Euler step
itself land inside [q⁻, q⁺]; with eq. (27)'s quartic approach to a limit they bind only for a dt
far above the ones used here (dt·q̇_max comparable to the band width), but they make the
guarantee exact for any dt. The guard sits between the controller and the robot, as a drive's
saturation does on a real arm: the network's state is NOT altered, and its next snapshot is built
from its own x (it does not know it was saturated).
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def apply_command(q, q_prev, x, u, d, dt, lo, hi, guard):
    """u ← (guarded) x, q_prev ← q, q ← q + dt·u, in place.

    Returns (ok, violation, active, x_max): ok False (nothing written) if x or q + dt·x is not
    finite; violation = max_i max(q_i − q⁺_i, q⁻_i − q_i, 0) after the update; active = the guard
    changed some entry; x_max = max_i |x_i| (the unguarded command).
    """
    n = q.shape[0]
    x_max = 0.0
    for i in range(n):
        if not (math.isfinite(x[i]) and math.isfinite(q[i] + dt * x[i])):
            return False, 0.0, False, 0.0
        a = abs(x[i])
        if a > x_max:
            x_max = a
    active = False
    viol = 0.0
    for i in range(n):
        v = x[i]
        if guard:
            upper = min(d[i], (hi[i] - q[i]) / dt)
            lower = max(-d[n + i], (lo[i] - q[i]) / dt)
            if v > upper:
                v = upper
                active = True
            elif v < lower:
                v = lower
                active = True
        u[i] = v
        q_prev[i] = q[i]
        qi = q[i] + dt * v
        q[i] = qi
        e = max(qi - hi[i], lo[i] - qi)
        if e > viol:
            viol = e
    return True, viol, active, x_max
