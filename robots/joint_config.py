"""Pinocchio's configuration of an arm with continuous joints (nq ≠ nv, robots.arms), compiled (issue 23).

The fused step (robots.fused) keeps the joint coordinates q (nv: a continuous joint's unwrapped angle θ)
and, beside them, Pinocchio's configuration qc (nq: (cos θ, sin θ) for a continuous joint), which its
Pinocchio call reads. Each step q ← q + dt·u (robots.guard.apply_command) and qc ← integrate(qc, dt·u),
written here with Pinocchio's own arithmetic so that it is ``pin.integrate`` bit for bit, as on the
reference path (robots.reference; tests/test_fused_nqnv.py). ``qmap`` (:func:`config_map`) says where
each joint coordinate sits in qc.
"""

from __future__ import annotations

import math

from numba import njit


def config_map(joints) -> list[float]:
    """The ``qmap`` of an arm's joints (robots.arms.ArmJoint): idx_q for a revolute or prismatic joint,
    −(idx_q + 1) for a continuous one (its (cos θ, sin θ) at qc[idx_q], qc[idx_q + 1])."""
    return [float(-(j.idx_q + 1)) if j.kind == "continuous" else float(j.idx_q) for j in joints]


@njit(cache=True, nogil=True, inline="always")
def integrate_joint(qc, out, qmap, i, qi, w):
    """Joint coordinate i of out ← integrate(qc, v) with v_i = w, given q_i + w = qi (see below)."""
    j = int(qmap[i])
    if j >= 0:
        out[j] = qi
        return
    c = -j - 1
    ca, sa = qc[c], qc[c + 1]
    co, si = math.cos(w), math.sin(w)
    o0 = co * ca - si * sa
    o1 = si * ca + co * sa
    f = (3.0 - (o0 * o0 + o1 * o1)) / 2.0
    out[c] = o0 * f
    out[c + 1] = o1 * f


@njit(cache=True, nogil=True)
def integrate_config(q, u, qc, qmap, dt):
    """qc ← integrate(qc, dt·u), joint by joint, after the update q ← q + dt·u.

    A revolute or prismatic joint: qc = q (Pinocchio's q + dt·u is the same sum). A continuous joint
    (Pinocchio's SO(2) ``integrate_impl``, its operations in its order): ω = dt·u,
    (c, s) ← (cos ω c − sin ω s, sin ω c + cos ω s), then its first-order renormalisation
    (c, s) ← (c, s)·(3 − (c² + s²))/2."""
    for i in range(q.shape[0]):
        integrate_joint(qc, qc, qmap, i, q[i], u[i] * dt)


@njit(cache=True, nogil=True)
def config_of(q, qc, qmap):
    """qc ← the configuration of q (robots.arms.configuration: (cos θ, sin θ) for a continuous joint),
    after a plant (robots.plant) set q."""
    for i in range(q.shape[0]):
        j = int(qmap[i])
        if j >= 0:
            qc[j] = q[i]
        else:
            qc[-j - 1] = math.cos(q[i])
            qc[-j] = math.sin(q[i])
