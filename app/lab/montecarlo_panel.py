"""The Monte-Carlo folder of the lab's pages: N, "Run N seeds", Cancel, progress, box plot, table, zip.

Callbacks only start or cancel (``app.lab.montecarlo.MonteCarlo`` runs the sweep in a thread of its
own); :meth:`MonteCarloPanel.refresh` (the page's push) shows what changed since the last frame.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .controls import Guard, number_refusal
from .montecarlo import DEFAULT_SEEDS, MAX_SEEDS, MonteCarlo

RANDOM_NOISES = ("white", "cos+white")  # the noise kinds with a random part (the seed matters)


class MonteCarloPanel:
    def __init__(self, gui, settings: Callable[[], tuple], guard: Guard, mc: MonteCarlo | None = None,
                 on_error: Callable[[str, BaseException], None] | None = None, expand: bool = False):
        """``settings()``: the page's (ExperimentConfig, models) now (the sweep's settings)."""
        self.mc = mc or MonteCarlo()
        self.settings, self.on_error = settings, on_error
        self._seen: tuple = ()
        with gui.add_folder("Monte-Carlo", expand_by_default=expand):
            self.n = gui.add_number("Seeds N", float(DEFAULT_SEEDS), min=1, max=MAX_SEEDS, step=1,
                                    hint="the sweep runs the page's networks × seed 0 … N−1 at its settings "
                                         "(app.sweep, in the background, niced; the live runs go on)")
            guard.watch(self.n, lambda v: number_refusal(v, 1, MAX_SEEDS, integer=True), lambda: None, "Seeds N")
            self.btn_run = gui.add_button("Run N seeds", hint="a dask sweep of the current settings over N seeds")
            self.btn_cancel = gui.add_button("Cancel Monte-Carlo", disabled=True)
            self.md_status = gui.add_markdown("")
            self.image = gui.add_image(np.full((4, 4, 3), 255, dtype=np.uint8), label="Monte-Carlo box plot",
                                       visible=False)
            self.md_table = gui.add_markdown("")
            self.btn_zip = gui.add_button("Download the sweep folder (zip)", disabled=True)
        self.btn_run.on_click(lambda _e: self.start())
        self.btn_cancel.on_click(lambda _e: self.mc.cancel())
        self.btn_zip.on_click(lambda e: self.download(e.client))

    def start(self) -> bool:
        cfg, models = self.settings()
        return self.mc.start(cfg, models, int(round(float(self.n.value))))

    def download(self, client) -> None:
        try:
            name, content = self.mc.zip_bytes()
            if client is not None:
                client.send_file_download(name, content)
        except ValueError as exc:  # no folder yet (the button is disabled then: a script's click), refused
            self.md_status.content = f"⚠️ {exc}"
        except Exception as exc:  # noqa: BLE001 - a GUI callback's boundary: logged and shown
            if self.on_error is not None:
                self.on_error("montecarlo", exc)

    def note(self) -> str:
        """Why N seeds may all give the same run (a noise without a random part)."""
        try:
            cfg, _ = self.settings()
        except ValueError:
            return ""
        if cfg.noise not in RANDOM_NOISES:
            return f"ℹ️ noise {cfg.noise} has no random part: every seed gives the same run."
        return ""

    def refresh(self) -> None:
        """Show the Monte-Carlo's state if it changed (the page's push thread)."""
        mc, note = self.mc, self.note()
        if (mc.version, note) == self._seen:
            return
        self._seen = (mc.version, note)
        running = mc.running and mc.status != "cancelling"
        self.btn_run.disabled = running
        self.btn_cancel.disabled = not running
        bar = ""
        if mc.total:
            k = int(round(20 * mc.done / mc.total))
            bar = f"`{'█' * k}{'░' * (20 - k)}` {mc.done}/{mc.total} · "
        skipped = f"  \nleft out (they do not take the first network's own settings): {', '.join(mc.skipped)}" \
            if mc.skipped else ""
        self.md_status.content = (f"**{mc.status}** · {bar}{mc.message}{skipped}" + (f"  \n{note}" if note else ""))
        res = mc.result
        if res is not None and res.figure is not None and res.figure.exists():
            from PIL import Image

            with Image.open(res.figure) as im:
                self.image.image = np.asarray(im.convert("RGB"))
            self.image.visible = True
            self.md_table.content = res.table
        elif res is None:
            self.image.visible = False
            self.md_table.content = ""
        self.btn_zip.disabled = mc.folder is None or mc.running
