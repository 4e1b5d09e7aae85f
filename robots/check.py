"""``python -m robots.check my_model.py [MORE.py …]``: the whole check of a new network (docs/MODELS.md).

The checks of :mod:`solvers.check` (load + compile, the compiled ẏ against numpy, eq. (25) at the
paper's §4 settings), then the robot run: 0.05 s of the §5 Panda heart, period 10 s
(:class:`robots.control.Experiment`; skipped with a message when no Panda model is available).
The robot step lives here, not in solvers/, so that solvers/ imports nothing from robots/ or app/.
"""

from __future__ import annotations

import sys

from solvers.check import main as solvers_check

ROBOT_STEP = "robot (Panda heart 0.05 s)"


def robot_run(name: str, duration: float = 0.05) -> tuple[bool | None, str]:
    """0.05 s of the §5 Panda heart at T = 10 s (None: skipped, no Panda on this machine)."""
    from .control import Experiment, ExperimentConfig
    from .loading import load_robot

    try:
        robot = load_robot("panda", offline=True)
    except Exception as exc:  # noqa: BLE001 - no robot model on this machine: skipped, not failed
        return None, f"skipped: Panda not available ({exc})"
    cfg = ExperimentConfig(model=name, duration=duration, period=10.0, offline=True)
    res = Experiment(cfg, robot).run()
    s = res.summary()
    return res.status == "done", (f"{res.status}: max tracking error {s['max_tracking_error_m']:.2e} m, "
                                  f"{s['steps']} steps")


def main(argv: list[str] | None = None) -> int:
    return solvers_check(argv, steps=[(ROBOT_STEP, robot_run)], prog="python -m robots.check")


if __name__ == "__main__":
    sys.exit(main())
