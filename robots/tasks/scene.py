"""An experiment's TVQP from its config: the obstacles of the scene, and the KinematicQP of the chosen tasks.

Kept out of robots.control (the loop) so that the loop stays about stepping; robots.control calls
:func:`scene_obstacles` then :func:`make_kqp` once, at construction.
"""

from __future__ import annotations

from ..fused import loop_blocks
from ..kinematic_qp import KinematicQP
from ..obstacles import parse_obstacles
from .obstacles import arm_capsules_for, check_path_clear


def scene_obstacles(cfg, robot, path, warnings: list[str]) -> tuple[tuple, list]:
    """(spheres, capsules) of ``cfg.obstacles`` (no capsules without spheres); refuses an obstacle within
    d_s of the end-effector path (hard task) or appends the soft task's warning to ``warnings``."""
    spheres = parse_obstacles(cfg.obstacles)
    if not spheres:
        return (), []
    warnings.extend(check_path_clear(path, spheres, cfg))
    return spheres, arm_capsules_for(robot)


def make_kqp(cfg, robot, path, q0, q0_config, limits, qdot_max, data, extra: int, capsules, spheres,
             user_tasks=()) -> KinematicQP:
    """The KinematicQP of ``cfg``: position + posture + eq. (27), and the tasks ``cfg`` chooses (track,
    obstacles, accel_max) and ``user_tasks`` (robots.tasks.UserTask); the pose target held at R(q₀).
    ``extra``: the loop state's size (robots.fused)."""
    kqp = KinematicQP(robot.model, robot.ee_frame_id, path, q0, limits[0], limits[1], qdot_max, cfg.iota, cfg.kappa1,
                      cfg.kappa2, cfg.kp, cfg.limit_center, cfg.task, cfg.task_weight, data, extra=extra,
                      track=cfg.track, capsules=capsules, spheres=spheres, obstacle_gain=cfg.obstacle_gain,
                      safety_distance=cfg.safety_distance, accel_max=cfg.accel_max, dt=cfg.dt,
                      user_tasks=tuple(user_tasks))
    if cfg.track == "pose":
        kqp.hold_orientation(q0_config)
    o, length = loop_blocks(kqp.n)["u"]
    kqp.u_prev = kqp.extra[o:o + length]  # the acceleration limit's u_{k−1}: the loop's last applied q̇
    return kqp
