"""Orientation triads (ours, issue 23): the end effector's frame and the target's, on every arm.

Each arm gets two viser frames (x red, y green, z blue) under a root of its own, ``/triads/a{j}``,
placed where the arm's root is (``app.lab.scene``): one at the end effector's pose R(q), p(q)
(read from the arm's Pinocchio Data, which ``ArmView.show`` has just posed), one at the target
w(t) with the target orientation R_d(t) (:func:`target_rotation`). With ``track = position`` the
task does not hold the orientation, so the target triad shows the start orientation R(q₀), the
one ``pose`` would hold (the issue's default): the angle between the two triads is the drift.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

AXES_LENGTH = 0.07  # [m]
AXES_RADIUS = 0.0035  # [m]
TARGET_SCALE = 1.25  # the target's triad is drawn a little larger (it sits around the hand's)


def wxyz(R: np.ndarray) -> tuple[float, float, float, float]:
    x, y, z, w = pin.Quaternion(np.asarray(R, dtype=float)).normalized().coeffs()
    return float(w), float(x), float(y), float(z)


def target_rotation(exp) -> np.ndarray:
    """R_d(t) of the run's pose task (robots.tasks); without one, the start orientation R(q₀)."""
    kqp = exp.kqp
    fn = getattr(kqp, "target_rotation", None)
    if callable(fn):
        return np.asarray(fn(), dtype=float)
    v = getattr(kqp, "_v", None)
    layout = getattr(kqp, "layout", None)
    if isinstance(v, dict) and "Rd" in v and getattr(layout, "pose", False):
        return np.asarray(v["Rd"], dtype=float)
    R0 = getattr(exp, "_triad_R0", None)
    if R0 is None:
        R0 = exp.robot.ee_pose(exp.q0).rotation.copy()
        exp._triad_R0 = R0
    return R0


def orientation_angle(R: np.ndarray, Rd: np.ndarray) -> float:
    """‖log3(R_d Rᵀ)‖ [rad]: the angle between the two triads."""
    return float(np.linalg.norm(pin.log3(np.asarray(Rd) @ np.asarray(R).T)))


class Triads:
    """The triads of every arm (see the module docstring); ``update`` after the arms were posed."""

    def __init__(self, server):
        self.server = server
        self.nodes: list[tuple] = []  # per arm: (root, ee frame, target frame)

    def _ensure(self, count: int) -> None:
        sc = self.server.scene
        while len(self.nodes) > count:
            self.nodes.pop()[0].remove()
        while len(self.nodes) < count:
            j = len(self.nodes)
            root = sc.add_frame(f"/triads/a{j}", show_axes=False)
            ee = sc.add_frame(f"/triads/a{j}/ee", axes_length=AXES_LENGTH, axes_radius=AXES_RADIUS,
                              origin_radius=AXES_RADIUS * 1.5)
            tg = sc.add_frame(f"/triads/a{j}/target", axes_length=AXES_LENGTH * TARGET_SCALE,
                              axes_radius=AXES_RADIUS * 0.6, origin_radius=AXES_RADIUS)
            self.nodes.append((root, ee, tg))

    def update(self, arms, runs) -> list[float]:
        """Pose the triads from the arms (app.lab.scene.ArmView, already shown) and the runs; returns
        each run's angle between its two triads [rad] (NaN where unknown)."""
        self._ensure(len(arms))
        angles = []
        for (root, ee, tg), arm, run in zip(self.nodes, arms, runs, strict=False):
            pos = tuple(float(x) for x in arm.root.position)
            if tuple(root.position) != pos:
                root.position = pos
            vis = not getattr(arm, "ghost", False)
            M = arm.data.oMf[arm.robot.ee_frame_id]
            Rd = target_rotation(run.exp)
            ok = np.all(np.isfinite(run.exp.q)) and np.all(np.isfinite(run.exp.w))
            if ok:
                ee.position, ee.wxyz = tuple(float(x) for x in M.translation), wxyz(M.rotation)
                tg.position, tg.wxyz = tuple(float(x) for x in run.exp.w), wxyz(Rd)
            for h in (ee, tg):
                if h.visible != (vis and ok):
                    h.visible = bool(vis and ok)
            angles.append(orientation_angle(M.rotation, Rd) if ok else float("nan"))
        return angles
