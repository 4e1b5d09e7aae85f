"""GUI parts both lab pages build alike (the arm lab, app.lab.gui, and the eq. (25) lab, app.lab.eq25_view):
one home for each, so the two pages cannot drift apart."""

from __future__ import annotations

import solvers
from robots.control import ExperimentConfig

from . import controls as C
from .runs import noise_bound


def zeta_rule(cfg: ExperimentConfig) -> float:
    """ζ of the ζ rule (ζ = zeta_factor · the noise bound, ModelParams), the lab's default ζ readout."""
    return solvers.ModelParams().zeta_factor * noise_bound(cfg)


def build_groups_and_readouts(lab, gui) -> None:
    """A folder per config group but the Experiment one (built earlier, beside the model choice), then the
    Readouts folder (``lab.tx_time``, ``tx_rate``, ``tx_rtf``, ``md_runs``): the arm lab's and the eq. (25)
    lab's panels alike."""
    for group in C.groups(lab.specs):
        if group != C.EXPERIMENT_GROUP:
            with gui.add_folder(group):
                lab.controls.build(group)
    with gui.add_folder("Readouts"):
        lab.tx_time = gui.add_text("Sim time [s]", "0", disabled=True)
        lab.tx_rate = gui.add_text("Solver steps/s", "0", disabled=True)
        lab.tx_rtf = gui.add_text("Real-time factor", "0", disabled=True)
        lab.md_runs = gui.add_markdown("")


def net_param_changed(lab, model: str) -> None:
    """A network's own parameter changed (app.lab.netparams): live into its runs, or a new run (both labs'
    ``_on_net_param``)."""
    session = getattr(lab, "session", None)
    if session is None:
        return
    if lab.netparams.live and model in session.models:
        session.post("set_model_args", model, lab.netparams.all_args().get(model, ()))
    else:
        session.mark_dirty()
