"""The lab's two problems, robot (§5) and eq. (25) (§4): the start-up page and the switch between them.

``python -m app --problem eq25`` starts on the eq. (25) page (``app.lab.eq25_view``); the "Problem"
dropdown of either page asks the loop (``app.lab.server.LabLoop``) for the other: at the next frame
the loop stops the page's stepping thread, clears the GUI and the scene, builds the other page with
the settings carried over and starts its stepping thread (:func:`switch`). A running Monte-Carlo
goes on and is shown on the new page.

Choices (the issue is silent):

* Carried over: the networks, the integrator, the seed, the Euler clamp. Reset to the new problem's
  paper values: t_c, Δt, T, the noise and its amplitude, γ, α, ζ (``eq25_runs.PAPER_S4``, and §5's
  = ExperimentConfig's defaults), since §5's t_c = 0.01 s at Δt = 1e-4 is not §4's setting.
* ``--problem eq25`` from the command line: §4's values for those fields, except the ones given as
  flags; without ``--also``, the lineup is the model and SPTC-NT-ZNN (``solvers.CLAIM_BASELINE``,
  the network §4's claim compares against) instead of the robot page's exact QP.
"""

from __future__ import annotations

import dataclasses
import logging

import solvers
from app.sweep.eq25 import PAPER_S4, PAPER_S5, flag_given, start_config  # noqa: F401 - start_config re-exported
from robots.control import ExperimentConfig

log = logging.getLogger(__name__)


def start_models(config: ExperimentConfig, also: list[str], argv: list[str]) -> list[str]:
    """The eq. (25) page's networks: the model and --also, or (no --also) the model and CLAIM_BASELINE."""
    if flag_given(argv, "also"):
        return list(dict.fromkeys([config.model, *also]))
    return list(dict.fromkeys([config.model, solvers.CLAIM_BASELINE]))


def carried(config: ExperimentConfig, problem: str) -> ExperimentConfig:
    """``config`` for the page of ``problem`` (see the module docstring)."""
    preset = PAPER_S4 if problem == "eq25" else PAPER_S5
    return dataclasses.replace(config, problem=problem, **preset)


def switch(loop) -> None:
    """Replace ``loop.lab`` by the page its ``switch_to`` asks for (the loop thread; see the docstring)."""
    old = loop.lab
    target, old.switch_to = old.switch_to, None
    if loop.factory is None or target == getattr(old, "problem", "robot"):
        return
    try:
        cfg, models = old._settings()
        cfg = carried(cfg, target).validate()
    except ValueError:  # the page's settings are refused now: the new page starts from its preset
        cfg, models = carried(ExperimentConfig(), target), [ExperimentConfig().model]
    panel = getattr(old, "montecarlo", None)
    if loop.worker is not None:
        loop.worker.stop()
        loop.worker = None
    server = old.server
    server.gui.reset()
    server.scene.reset()
    log.info("switching the lab to problem %s", target)
    new = loop.factory(target, cfg, models)
    if panel is not None and getattr(new, "montecarlo", None) is not None:
        new.montecarlo.mc = panel.mc  # a running Monte-Carlo goes on, shown here
        new.montecarlo._seen = ()
    loop.lab = new
    loop.worker = loop.start_worker()
