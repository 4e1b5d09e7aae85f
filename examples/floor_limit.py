"""A limit of your own (docs/TASKS.md): keep the end effector above a floor z ≥ z_min.

A velocity damper on the hand's height h(q) = f_z(q) − z_min (the obstacle rows' form):

    ḣ ≥ −ξ h   ⇔   −J_z q̇ ≤ ξ (f_z − z_min)        one inequality row
    d/dt(−J_z) = −J̇_z,   d/dt(ξ (f_z − z_min)) = ξ J_z q̇

    from robots.control import Experiment, ExperimentConfig
    from examples.floor_limit import FloorLimit
    r = Experiment(ExperimentConfig(model="qp"), tasks=[FloorLimit(z_min=0.47)]).run()
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from robots.tasks import UserTask


class FloorLimit(UserTask):
    """−J_z q̇ ≤ ξ (f_z(q) − z_min): the hand never goes below z_min [m] (base frame)."""

    ineq_rows = 1
    name = "floor"

    def __init__(self, z_min: float, gain: float = 5.0):
        if not np.isfinite(z_min):
            raise ValueError(f"z_min must be finite [m], got {z_min!r}")
        if not (np.isfinite(gain) and gain > 0):
            raise ValueError(f"gain must be > 0 [1/s], got {gain!r}")
        self.z_min, self.gain = float(z_min), float(gain)

    def fill(self, ctx, A, b, dA, db, C, d, dC, dd):
        lwa = pin.LOCAL_WORLD_ALIGNED
        n = ctx.n
        # ctx.data holds the joint Jacobians and their time variation at (q, q̇) (KinematicQP.update)
        Jz = pin.getFrameJacobian(ctx.model, ctx.data, ctx.frame_id, lwa)[2]
        dJz = pin.getFrameJacobianTimeVariation(ctx.model, ctx.data, ctx.frame_id, lwa)[2]
        C[0, :n] = -Jz
        dC[0, :n] = -dJz
        d[0] = self.gain * (ctx.p[2] - self.z_min)
        dd[0] = self.gain * float(Jz @ ctx.x[:n])
