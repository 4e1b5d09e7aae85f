"""The plant: what the controller's joint-velocity command drives (ours beyond ``kinematic``).

``kinematic`` (the default, the paper's loop): q_{k+1} = q_k + dt·u_k; no object, the control loop
is today's, bit for bit. ``mujoco``: :class:`robots.plant.mujoco_plant.MujocoPlant`, a simulated arm
(robots.plant.scene: the URDF's masses and inertias, joint servos, gravity, contacts) that the
loop advances after every control step and whose measured q it reads back (docs/PHYSICS.md).
"""

from __future__ import annotations

PLANT_DIVERGED = "the physics simulation diverged"
# the summary keys of a simulated plant (robots.plant.mujoco_plant.MujocoPlant.summary; a sweep's columns)
SUMMARY_KEYS = ("plant", "servo_error_rad", "max_torque_ratio", "contacts", "contacts_obstacle", "contacts_self",
                "velocity_clamp_steps", "physics_timestep_s", "physics_substeps", "self_collision_filter")


def make_plant(ex):
    """The plant of Experiment ``ex`` (None: kinematic)."""
    if ex.config.plant == "kinematic":
        if ex.config.scene_obstacles:
            ex.warnings.append("scene_obstacles are spheres of the physics scene: they have no effect on the "
                               "kinematic plant (use --plant mujoco)")
        return None
    from .mujoco_plant import MujocoPlant

    return MujocoPlant(ex)
