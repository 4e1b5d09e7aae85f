"""Readouts of a recorded run for the summary (robots.results): orientation error and obstacle clearance.

Measured after the run from the recorded joint angles, with Pinocchio and numpy only (independent of
the compiled rows the controller used), so the figure is the same for every model:

* orientation error per sample: ‖log3(R_d R(q_k)ᵀ)‖ [rad] (``pin.log3``), R_d = R(q₀) (the pose
  task's held target; for ``track="position"`` it is the hand's drift from its start orientation);
* clearance per sample: min over capsules and spheres of ‖c(t_k) − s‖ − R_o − r_k [m] (the
  point–segment distance of robots.tasks.obstacles on the arm's capsules). With robots.collision
  present, ``results`` uses its measurement on the URDF's collision meshes instead.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def orientation_errors(robot, frame_id: int, Rd: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(K,) ‖log3(R_d R(q_k)ᵀ)‖ for the recorded joint coordinates q (K, nv); NaN rows stay NaN."""
    model, data = robot.model, robot.model.createData()
    out = np.full(q.shape[0], np.nan)
    for k in range(q.shape[0]):
        if not np.all(np.isfinite(q[k])):
            continue
        pin.framesForwardKinematics(model, data, robot.configuration(q[k]))
        out[k] = np.linalg.norm(pin.log3(Rd @ data.oMf[frame_id].rotation.T))
    return out


def segment_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Distance from point c to the segment [a, b]."""
    u = b - a
    uu = float(u @ u)
    tau = 0.0 if uu == 0.0 else min(1.0, max(0.0, float((c - a) @ u) / uu))
    return float(np.linalg.norm(c - (a + tau * u)))


def clearances(robot, capsules, spheres, t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(K,) min over capsule–sphere pairs of the distance at sample k [m]; NaN rows stay NaN."""
    model, data = robot.model, robot.model.createData()
    out = np.full(q.shape[0], np.nan)
    for k in range(q.shape[0]):
        if not (np.all(np.isfinite(q[k])) and np.isfinite(t[k])):
            continue
        pin.forwardKinematics(model, data, robot.configuration(q[k]))
        best = np.inf
        for j, a, b, r in capsules:
            M = data.oMi[int(j)]
            A, B = M.act(np.asarray(a, float)), M.act(np.asarray(b, float))
            for s in spheres:
                best = min(best, segment_distance(A, B, s.center_at(float(t[k]))) - s.radius - r)
        out[k] = best
    return out
