"""The "Start pose (ours)" folder: a slider per arm joint, within its limits (issue 22, part 5).

The sliders describe ``ExperimentConfig.q0`` (the start pose in the arm-joint order, robots.pose);
a change starts a new run from that pose, and the path, which starts at the start pose's end
effector (eq. 28–30: w(0) = f(q₀)), moves with it. The sliders are rebuilt when the arm changes
(another robot, an uploaded URDF, other arm joints) and then show the run's own start pose. Limits
are the run's (``joint_limits``: the robot's or §5.1's list); a continuous joint (no limits) gets
[−π, π]. "Home pose" drops q0 (the arm's home pose, or ``start_joint``'s).

Choice: a pose is kept only for the arm it was set on: another arm starts from its home pose.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .controls import Guard, number_refusal


class StartPose:
    """The folder's sliders; ``on_change(q0 text or None)`` after a valid change."""

    def __init__(self, gui, guard: Guard, on_change: Callable[[str | None], None]):
        self.gui, self.guard, self.on_change = gui, guard, on_change
        self.sliders: list = []
        self.bounds: list[tuple[float, float]] = []
        self.arm: tuple | None = None  # the arm the sliders are for (robots.loading.arm_key of its config)
        self._showing = False
        self.folder = gui.add_folder("Start pose (ours)", expand_by_default=False)
        with self.folder:
            self.md = gui.add_markdown("")
            self.btn_home = gui.add_button("Home pose", hint="q0 = none: the arm's home pose")
        self.btn_home.on_click(lambda _e: self.on_change(None))

    def show(self, arm: tuple, exp) -> None:
        """The run's arm and start pose (``exp``: its Experiment): rebuild for another arm, else set the values."""
        robot = exp.robot
        if arm != self.arm:
            for h in self.sliders:
                h.remove()
            self.sliders, self.bounds, self.arm = [], [], arm
            with self.folder:
                for j, name in enumerate(robot.joint_names[: exp.n]):
                    lo, hi = float(exp.q_lower[j]), float(exp.q_upper[j])
                    if not (math.isfinite(lo) and math.isfinite(hi)):
                        lo, hi = -math.pi, math.pi
                    h = self.gui.add_slider(f"{name} [rad]", lo, hi, (hi - lo) / 200, float(np.clip(exp.q0[j], lo, hi)),
                                            hint=f"joint {j + 1} at t = 0, within [{lo:.3f}, {hi:.3f}] rad")
                    self.guard.watch(h, lambda v, lo=lo, hi=hi: number_refusal(v, lo, hi), self._changed,
                                     f"start pose {name}")
                    self.sliders.append(h)
                    self.bounds.append((lo, hi))
            self.md.content = f"{robot.name}: {exp.n} arm joints; the path starts at this pose's end effector"
            return
        self._showing = True
        try:
            for h, (lo, hi), v in zip(self.sliders, self.bounds, exp.q0, strict=False):
                v = float(np.clip(v, lo, hi))
                if abs(h.value - v) > 1e-9:
                    h.value = v
        finally:
            self._showing = False

    def q0_text(self) -> str:
        return ",".join(f"{float(h.value):.6g}" for h in self.sliders)

    def _changed(self) -> None:
        if not self._showing:
            self.on_change(self.q0_text())
