"""Readouts of a recorded run for the summary (robots.results): orientation error and obstacle clearance.

Measured after the run from the recorded joint angles, with Pinocchio and numpy only (independent of
the compiled rows the controller used), so the figure is the same for every model:

* orientation error per sample: ‖log3(R_d R(q_k)ᵀ)‖ [rad] (``pin.log3``), R_d = R(q₀) (the pose
  task's held target; for ``track="position"`` it is the hand's drift from its start orientation);
* clearance per sample: min over capsules and spheres of ‖c(t_k) − s‖ − R_o − r_k [m] (the
  point–segment distance of robots.tasks.obstacles on the arm's capsules), and the minimum on the
  URDF's collision meshes themselves (robots.collision, coal): the summary's ``min_obstacle_clearance_m``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def orientation_errors(robot, frame_id: int, Rd: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(K,) ‖log3(R_d R(q_k)ᵀ)‖ for the recorded joint coordinates q (K, nv); NaN rows stay NaN.

    Rd: one target (3, 3), or one per sample (K, 3, 3) (a waypoint CSV's R_d(t_k))."""
    Rd = np.asarray(Rd, dtype=np.float64)
    model, data = robot.model, robot.model.createData()
    out = np.full(q.shape[0], np.nan)
    for k in range(q.shape[0]):
        if not np.all(np.isfinite(q[k])):
            continue
        pin.framesForwardKinematics(model, data, robot.configuration(q[k]))
        out[k] = np.linalg.norm(pin.log3((Rd if Rd.ndim == 2 else Rd[k]) @ data.oMf[frame_id].rotation.T))
    return out


def clearances(robot, capsules, spheres, t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(K,) min over capsule–sphere pairs of the distance at sample k [m]; NaN rows stay NaN."""
    model, data = robot.model, robot.model.createData()
    K, nc = q.shape[0], len(capsules)
    ok = np.all(np.isfinite(q), axis=1) & np.isfinite(t)
    A, B = np.full((K, nc, 3), np.nan), np.full((K, nc, 3), np.nan)
    loc = [(int(j), np.asarray(a, float), np.asarray(b, float)) for j, a, b, _ in capsules]
    for k in np.nonzero(ok)[0]:
        pin.forwardKinematics(model, data, robot.configuration(q[k]))
        for i, (j, a, b) in enumerate(loc):
            M = data.oMi[j]
            A[k, i], B[k, i] = M.act(a), M.act(b)
    radii = np.array([c[3] for c in capsules], dtype=np.float64)
    out = np.full(K, np.inf)
    tt = np.where(ok, t, 0.0)
    for s in spheres:
        c = np.asarray(s.center)[None, None, :] + tt[:, None, None] * np.asarray(s.velocity)[None, None, :]
        u = B - A
        uu = np.einsum("kij,kij->ki", u, u)
        tau = np.clip(np.einsum("kij,kij->ki", c - A, u) / np.where(uu > 0, uu, 1.0), 0.0, 1.0)
        tau = np.where(uu > 0, tau, 0.0)
        dist = np.linalg.norm(c - (A + tau[..., None] * u), axis=2) - s.radius - radii[None, :]
        out = np.minimum(out, dist.min(axis=1))
    out[~ok] = np.nan
    return out


def mesh_clearance(robot, spheres, t: np.ndarray, q: np.ndarray) -> float | None:
    """min over the recorded samples of the obstacles' distance to the URDF's collision meshes [m] (coal)."""
    from ..collision import min_obstacle_clearance

    ok = np.all(np.isfinite(q), axis=1) & np.isfinite(t)
    if not ok.any():
        return None
    return float(min_obstacle_clearance(robot, q[ok], spheres, t[ok]))
