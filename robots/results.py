"""The recorded samples of one run and its summary (the headless JSON, the study tables).

Summary keys beyond the tracking and residual figures (definitions, one home):

* ``max_abs_qdot_rad_s``: max_k,i |u_k,i| of the APPLIED joint velocities (with the guard: after it).
* ``qdot_bound_exceeded`` / ``max_qdot_excess_rad_s``: some |u_k,i| > q̇_max (by more than
  ``QDOT_TOLERANCE``), and by how much. Only positions had a status before; this is the flag
  for velocities (the run's status is not changed by it).
* ``min_limit_margin_rad`` / ``min_limit_margin_joint`` (1-based) / ``…_joint_name``: the closest
  approach min_k,i min(q_k,i − q⁻_i, q⁺_i − q_k,i) to any joint limit (negative: a violation).
* ``band_entered``: the joints (1-based) whose q_k,i entered their eq. (27) smoothing band
  (q < ξ₁ or q > ξ₂) at some sample.
* ``task_lag_s``: the time during which ‖w − f(q)‖ > ``TASK_LAG_TOLERANCE`` (1 mm), i.e. the
  task was not met within 1 mm (any task; for the soft task it is the lag the slack allows).
* ``max_orientation_error_rad``: max_k ‖log3(R_d R(q_k)ᵀ)‖, the end effector's orientation error from
  its start orientation R_d = R(q₀) (the pose task's held target; with ``track="position"``, the hand's
  drift). When the waypoint CSV carries orientations (qw,qx,qy,qz columns, robots.waypoints), R_d is
  the pose task's moving target R_d(t_k) instead (with either track: for ``position`` it then says how
  far the hand is from the file's orientations, which that task does not track).
* ``min_obstacle_clearance_m``: min_k of the smallest distance between the URDF's collision meshes
  and any obstacle (coal, robots.collision.min_obstacle_clearance; None without obstacles), measured
  after the run, the same for every model; ≤ 0: an overlap. ``min_capsule_clearance_m``: the same on
  the capsules the obstacle rows use (they enclose the meshes, so it is ≤ the mesh figure).
* plant mujoco (robots.plant.mujoco_plant): ``servo_error_rad`` max |q_sim − q_cmd|, ``max_torque_ratio``
  max |τ| / effort, ``contacts`` (control steps with a contact; ``contacts_obstacle``, ``contacts_self``),
  ``velocity_clamp_steps``; the tracking figures are then those of the simulated arm, f(q_sim).
* ``guard_active_fraction``: the share of steps in which the guard changed the command;
  ``max_unguarded_qdot_rad_s``: max |x_k,i| of the controller's own command (before the guard).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .config import ExperimentConfig

if TYPE_CHECKING:
    from .control import Experiment

TASK_LAG_TOLERANCE = 1e-3  # m: the task counts as met while ‖w − f(q)‖ ≤ 1 mm (task_lag_s)
QDOT_TOLERANCE = 1e-9  # rad/s: |u| ≤ q̇_max + this counts as within the velocity bound


def _nanmax(a: np.ndarray | None, mask: np.ndarray) -> float | None:
    if a is None or not np.isfinite(a[mask]).any():
        return None
    return float(np.nanmax(a[mask]))


def _nanmin(a: np.ndarray | None, mask: np.ndarray) -> float | None:
    if a is None or not np.isfinite(a[mask]).any():
        return None
    return float(np.nanmin(a[mask]))


@dataclass
class ExperimentResult:
    """Recorded samples k = 0..K of a run (NaN after a failure) and its outcome."""

    config: ExperimentConfig
    robot_source: str
    status: str
    message: str
    t: np.ndarray  # (K+1,)
    q: np.ndarray  # (K+1, n) joint angles q_k
    qdot: np.ndarray  # (K+1, n) the q̇ u_k applied over [t_k, t_k+1); NaN at k = K (nothing applied)
    w: np.ndarray  # (K+1, 3) target w(t_k)
    p: np.ndarray  # (K+1, 3) end-effector position f(q_k)
    residual: np.ndarray  # (K+1,) ‖ε(y_k, t_k)‖
    sigma_min: np.ndarray  # (K+1,) σ_min(J(q_k))
    q0: np.ndarray
    q_lower: np.ndarray
    q_upper: np.ndarray
    steps: int  # Euler steps taken
    wall_time: float  # [s]
    band_lower: np.ndarray | None = None  # ξ₁ per joint (eq. 27): below it, the lower band
    band_upper: np.ndarray | None = None  # ξ₂ per joint: above it, the upper band
    joint_names: tuple[str, ...] = ()
    guard_steps: int = 0  # steps in which the guard changed the command
    max_unguarded_qdot: float = float("nan")  # max |x| of the controller's own command
    # the loop's running max of the joint-limit violation, incl. the q_{k+1} that stopped a
    # stop_on_limit run (that state is never recorded as a sample: the run ends before t_{k+1})
    limit_violation: float = 0.0
    qdot_bound: np.ndarray | None = None  # q̇_max per joint (None: config.qdot_max for every joint)
    robot_name: str = ""  # the arm's name (a URDF's file stem when config.urdf is set)
    orientation_error: np.ndarray | None = None  # (K+1,) ‖log3(R_d R(q_k)ᵀ)‖ [rad] (robots.tasks.measure)
    clearance: np.ndarray | None = None  # (K+1,) min capsule–sphere distance [m] per sample (None: no obstacles)
    mesh_clearance: float | None = None  # min distance obstacles ↔ the URDF's collision meshes (coal) [m]
    plant_summary: dict | None = None  # the simulated arm's keys (robots.plant; None: the kinematic plant)

    @classmethod
    def from_arrays(cls, ex: Experiment, t, q, qd, w, p, res, sig, wall) -> ExperimentResult:
        from .tasks import measure
        from .waypoints import WaypointPath

        rob = ex.robot
        path = ex.path
        if isinstance(path, WaypointPath) and path.has_orientation:  # a waypoint CSV's orientations: R_d(t_k)
            Rd = np.array([path.rotation_at(tk)[0] if np.isfinite(tk) else np.eye(3) for tk in t])
        else:
            Rd = rob.ee_pose(ex.q0).rotation  # the pose task's held target R(q₀)
        ori = measure.orientation_errors(rob, rob.ee_frame_id, Rd, q)
        clear = measure.clearances(rob, ex.capsules, ex.spheres, t, q) if ex.spheres else None
        mesh = measure.mesh_clearance(rob, ex.spheres, t, q) if ex.spheres else None
        return cls(ex.config, rob.source, ex.status, ex.message, t, q, qd, w, p, res, sig, ex.q0.copy(),
                   ex.q_lower.copy(), ex.q_upper.copy(), ex.k, wall, ex.kqp.xi1.copy(), ex.kqp.xi2.copy(),
                   tuple(rob.joint_names), ex.guard_steps, ex.max_unguarded_qdot,
                   float(ex.limit_violation), ex.kqp.vmax.copy(), rob.name, ori, clear, mesh,
                   ex.plant.summary() if ex.plant is not None else None)

    @property
    def valid(self) -> np.ndarray:
        """Mask of the samples that were recorded."""
        return np.isfinite(self.t) & np.all(np.isfinite(self.p), axis=1)

    @property
    def tracking_error(self) -> np.ndarray:
        """(K+1, 3) w − p per axis."""
        return self.w - self.p

    def limit_margin(self) -> np.ndarray:
        """(K+1, n) min(q − q⁻, q⁺ − q) per sample and joint (negative: beyond a limit)."""
        return np.minimum(self.q - self.q_lower, self.q_upper - self.q)

    def summary(self) -> dict:
        v = self.valid
        err = np.linalg.norm(self.tracking_error[v], axis=1) if v.any() else np.array([np.nan])
        qv = self.q[v] if v.any() else self.q0[None, :]
        viol = float(np.max(np.maximum(qv - self.q_upper, self.q_lower - qv).max(axis=1).clip(min=0.0)))
        viol = max(viol, self.limit_violation)
        cfg = self.config
        after = v & (self.t >= cfg.t_c) & np.isfinite(self.residual)
        reached = self.status in ("done", "limit")
        last = int(np.nonzero(v)[0][-1]) if v.any() else 0
        applied = self.qdot[v & np.all(np.isfinite(self.qdot), axis=1)]
        qmax = float(np.abs(applied).max()) if applied.size else 0.0
        bound = np.full(self.q.shape[1], cfg.qdot_max) if self.qdot_bound is None else self.qdot_bound
        excess = float((np.abs(applied) - bound).max()) if applied.size else 0.0
        margin = np.minimum(qv - self.q_lower, self.q_upper - qv)
        k_min, j_min = np.unravel_index(int(np.argmin(margin)), margin.shape)
        band = []
        if self.band_lower is not None and self.band_upper is not None:
            inside = np.any((qv < self.band_lower) | (qv > self.band_upper), axis=0)
            band = [int(j) + 1 for j in np.nonzero(inside)[0]]
        lag = float(np.count_nonzero(err > TASK_LAG_TOLERANCE)) * cfg.dt if v.any() else None

        def fl(x):
            x = float(x)
            return x if math.isfinite(x) else None

        out = {
            "robot": self.robot_name or cfg.robot, "path": cfg.path, "model": cfg.solver_model,
            "task": cfg.task, "guard": cfg.guard,
            "status": self.status, "message": self.message,
            "diverged": self.status in ("diverged", "singular", "infeasible"),
            "reached_end": reached,
            "max_tracking_error_m": fl(err.max()),
            "rms_tracking_error_m": fl(np.sqrt(np.mean(err ** 2))),
            "final_tracking_error_m": fl(err[-1]) if reached else None,
            "max_abs_tracking_error_per_axis_m": [fl(x) for x in np.abs(self.tracking_error[v]).max(axis=0)]
            if v.any() else None,
            "task_lag_s": lag,
            "median_residual_after_tc": fl(np.median(self.residual[after])) if after.any() else None,
            "final_residual": fl(self.residual[last]) if v.any() else None,
            "max_joint_limit_violation_rad": viol,
            "min_limit_margin_rad": fl(margin[k_min, j_min]),
            "min_limit_margin_joint": int(j_min) + 1,
            "min_limit_margin_joint_name": self.joint_names[j_min] if self.joint_names else None,
            "band_entered": band,
            "return_to_start_error_rad": fl(np.linalg.norm(self.q[last] - self.q0)) if reached else None,
            "max_abs_qdot_rad_s": qmax,
            "qdot_bound_exceeded": excess > QDOT_TOLERANCE,
            "max_qdot_excess_rad_s": max(excess, 0.0),
            "max_unguarded_qdot_rad_s": fl(self.max_unguarded_qdot),
            "guard_active_fraction": self.guard_steps / self.steps if self.steps else 0.0,
            "max_orientation_error_rad": _nanmax(self.orientation_error, v),
            "min_obstacle_clearance_m": self.mesh_clearance,
            "min_capsule_clearance_m": _nanmin(self.clearance, v),
            "min_sigma_min_J": fl(np.nanmin(self.sigma_min)) if np.isfinite(self.sigma_min).any() else None,
            "steps": self.steps,
            "simulated_time_s": self.steps * cfg.dt,
            "wall_time_s": self.wall_time,
            "steps_per_second": self.steps / self.wall_time if self.wall_time > 0 else None,
            "robot_source": self.robot_source,
            "config": cfg.to_dict(),
        }
        if self.plant_summary is not None:  # plant mujoco: the tracking figures above are the simulated arm's
            out.update(self.plant_summary)
        return out
