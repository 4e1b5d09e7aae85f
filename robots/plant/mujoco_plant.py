"""The MuJoCo plant (ours, NOT in the paper): the command u_k drives a simulated arm; the loop reads back q.

Per control step k (dt = the loop's step; h = dt / physics_substeps = MuJoCo's timestep):

    ū_k       = clip(u_k, −q̇_urdf, q̇_urdf)              the URDF's velocity limits (``clamp_steps`` counts it)
    q_cmd     ← q_cmd + dt · ū_k                        the integrated command (the servo's set point)
    servo     τ = kp (q_cmd − q) + kv (ū_k − q̇) + g(q)    clamped to the URDF effort (robots.plant.scene)
    MuJoCo    ``mj_step`` × physics_substeps             (obstacles moved to c(t_k) first)
    q_{k+1}   = the simulated arm's q (and q̇)           what the controller sees at step k + 1

The controller (the TVQP snapshot, the network, eq. (27)'s bounds) sees only q_{k+1}; J̇ is
evaluated at (q, x) with x the network's own q̇ state, as with the kinematic plant (the network's
model of the arm's velocity; the measured q̇ is ``qdot_measured``). Statistics for the summary:
``servo_error_rad`` max_k,i |q_i − q_cmd,i|, ``max_torque_ratio`` max_k,i |τ_i| / effort_i, the
contacts (control steps with an arm–obstacle contact, with a self contact). A simulation that blows
up (MuJoCo resets its state on a bad acceleration, or q is not finite) ends the run with
``status = diverged`` and "the physics simulation diverged at t = …".
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numba import njit

from ..obstacles import parse_obstacles
from . import PLANT_DIVERGED
from .scene import build_scene

SERVO_ERROR_DIVERGED = 1.0  # rad: a servo error beyond this counts as a diverged simulation


# slots of the plant's running statistics (MujocoPlant._stats)
P_SERVO, P_TORQUE, P_CLAMP, P_ERR = range(4)


@njit(cache=True, nogil=True)
def _command(u, vmax, q_cmd, dt, ctrl, act_pos, act_vel, stats):
    """ū = clip(u, ±q̇_urdf); q_cmd += dt·ū; the servos' set points (position, velocity feed-forward)."""
    clamped = False
    for i in range(u.shape[0]):
        v = u[i]
        if v > vmax[i]:
            v, clamped = vmax[i], True
        elif v < -vmax[i]:
            v, clamped = -vmax[i], True
        q_cmd[i] += dt * v
        ctrl[act_pos[i]] = q_cmd[i]
        ctrl[act_vel[i]] = v
    if clamped:
        stats[P_CLAMP] += 1.0


@njit(cache=True, nogil=True)
def _measure(qpos, qvel, qfrc, qpos_adr, dof_adr, q_cmd, effort, q_out, qdot, torque, stats):
    """The measured q, q̇, τ; the running max servo error and torque ratio. False: not finite or beyond
    SERVO_ERROR_DIVERGED (q_out untouched)."""
    err = 0.0
    for i in range(q_cmd.shape[0]):
        e = abs(qpos[qpos_adr[i]] - q_cmd[i])
        if not e < SERVO_ERROR_DIVERGED:  # NaN too
            stats[P_ERR] = e
            return False
        err = max(err, e)
    stats[P_ERR] = err
    ratio = 0.0
    for i in range(q_cmd.shape[0]):
        q_out[i] = qpos[qpos_adr[i]]
        qdot[i] = qvel[dof_adr[i]]
        torque[i] = qfrc[dof_adr[i]]
        ratio = max(ratio, abs(torque[i]) / effort[i])
    stats[P_SERVO] = max(stats[P_SERVO], err)
    stats[P_TORQUE] = max(stats[P_TORQUE], ratio)
    return True


class MujocoPlant:
    """The simulated arm of one Experiment (its Robot, its config's timing, servos and obstacles)."""

    def __init__(self, ex):
        cfg = ex.config
        robot = ex.robot
        self.n = n = ex.n
        self.dt = float(cfg.dt)
        self.substeps = int(cfg.physics_substeps)
        self.h = self.dt / self.substeps
        self.spheres = parse_obstacles(cfg.obstacles) + parse_obstacles(cfg.scene_obstacles)
        self.scene = sc = build_scene(robot, self.spheres, cfg.servo_frequency, self.h, ex.q0)
        ex.warnings.extend(sc.warnings)
        self.model = sc.model
        self.data = mujoco.MjData(sc.model)
        vmax = np.asarray(robot.v_max, dtype=float).copy()
        vmax[~(vmax > 0)] = np.inf  # a URDF without a velocity limit: no clamp
        self.vmax = vmax
        self.q_cmd = np.zeros(n)
        self.qdot_measured = np.zeros(n)
        self.torque = np.zeros(n)
        self._moving = [(i, s) for i, s in enumerate(self.spheres) if s.moving]
        self._obstacle_geoms = sc.obstacle_geoms
        self.message = ""
        self._stats = np.zeros(4)
        d = self.data  # MjData's arrays, held once (views of its buffer, never reallocated)
        self._views = (d.ctrl, d.qpos, d.qvel, d.qfrc_actuator)
        self.reset(ex.q0)

    def reset(self, q0: np.ndarray) -> None:
        m, d, sc = self.model, self.data, self.scene
        mujoco.mj_resetData(m, d)
        d.qpos[sc.qpos_adr] = q0
        d.ctrl[sc.act_pos] = q0
        for i, s in enumerate(self.spheres):
            d.mocap_pos[sc.obstacle_mocap[i]] = s.center_at(0.0)
        mujoco.mj_forward(m, d)
        self.q_cmd[:] = q0
        self.qdot_measured[:] = 0.0
        self.torque[:] = 0.0
        self.steps = 0
        self._stats[:] = 0.0
        self.contact_obstacle = 0
        self.contact_self = 0
        self._time = float(d.time)

    def advance(self, u: np.ndarray, q_out: np.ndarray) -> bool:
        """One control step with the applied command ``u`` (n,); writes the measured q into ``q_out``.
        False (with ``message``): the simulation diverged; q_out is then left unchanged."""
        m, d, sc = self.model, self.data, self.scene
        ctrl, qpos, qvel, qfrc = self._views
        _command(u, self.vmax, self.q_cmd, self.dt, ctrl, sc.act_pos, sc.act_vel, self._stats)
        t = self.steps * self.dt
        for i, s in self._moving:
            d.mocap_pos[sc.obstacle_mocap[i]] = s.center_at(t)
        mujoco.mj_step(m, d, self.substeps)
        self.steps += 1
        self._time += self.dt
        # MuJoCo resets the state (time 0) on a bad acceleration; a NaN q fails _measure
        if not (abs(d.time - self._time) < 0.5 * self.h and _measure(
                qpos, qvel, qfrc, sc.qpos_adr, sc.dof_adr, self.q_cmd, sc.effort, q_out, self.qdot_measured,
                self.torque, self._stats)):
            self.message = (f"{PLANT_DIVERGED} at t = {t + self.dt:.4g} s (servo error "
                            f"{self._stats[P_ERR]:.3g} rad; MuJoCo timestep {self.h:g} s, physics_substeps "
                            f"{self.substeps}): a smaller dt or more substeps, or a lower servo_frequency")
            return False
        if d.ncon:
            self._count_contacts()
        return True

    # (alike kinematic_qp's read-outs by shape: each property reads its own slot of its own stats array)
    @property
    def servo_error(self) -> float:
        return float(self._stats[P_SERVO])

    @property
    def torque_ratio(self) -> float:
        return float(self._stats[P_TORQUE])

    @property
    def clamp_steps(self) -> int:
        return int(self._stats[P_CLAMP])

    def _count_contacts(self) -> None:
        d, obs = self.data, self._obstacle_geoms
        hit_obs = hit_self = False
        for c in d.contact[: d.ncon]:
            if c.dist > 0.0:  # within the margin, not touching
                continue
            if c.geom1 in obs or c.geom2 in obs:
                hit_obs = True
            else:
                hit_self = True
        self.contact_obstacle += hit_obs
        self.contact_self += hit_self

    def summary(self) -> dict:
        """The plant's keys of the run's summary (robots.results)."""
        sc = self.scene
        return {
            "plant": "mujoco",
            "servo_error_rad": self.servo_error,
            "max_torque_ratio": self.torque_ratio if math.isfinite(self.torque_ratio) else None,
            "contacts": self.contact_obstacle + self.contact_self,
            "contacts_obstacle": self.contact_obstacle,
            "contacts_self": self.contact_self,
            "velocity_clamp_steps": self.clamp_steps,
            "physics_timestep_s": self.h,
            "physics_substeps": self.substeps,
            "self_collision_filter": sc.srdf or "adjacency",
        }
