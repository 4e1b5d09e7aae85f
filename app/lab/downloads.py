"""The Lab's exports (CSV / NPZ / PNG downloads) and the HTML replay's request and plot data."""

from __future__ import annotations

import dataclasses

from . import export, memory, readouts, replay
from .scene import display_name, model_color


class LabDownloads:
    """Mixin of :class:`app.lab.view.Lab`: downloads, replay requests, the error display."""

    def _replay_plots(self) -> replay.PlotData:
        """The replay page's plots and legend so far: the run's history, names, colours and statuses."""
        s = self.session
        with s.lock:
            hist, models = s.history.copy(), list(s.models)
            statuses = [readouts.run_state(r) for r in s.runs]
        return replay.PlotData.from_history(
            hist, [display_name(m) for m in models], ["#{:02x}{:02x}{:02x}".format(*model_color(m)) for m in models],
            statuses, s.config.t_c, f"run #{s.run_id} · {s.robot.name} · {s.config.path}")

    # ------------------------------------------------------------------ exports
    def _meta(self) -> dict:
        s = self.session
        return {"run": s.run_id, "robot_source": s.robot.source, "models": s.models,
                "config": dataclasses.asdict(s.config)}

    def export(self, kind: str) -> tuple[str, bytes]:
        """(filename, content) of the run's data ("csv", "npz") or figures ("png")."""
        if kind not in ("csv", "npz", "png"):
            raise ValueError(f"export kind must be one of csv, npz, png; got {kind!r}")
        s = self.session
        with s.lock:  # a short hold: copy, then format outside the lock
            hist, meta, models = s.history.copy(), self._meta(), s.models
        stem = f"tvqp-{meta['config']['robot']}-{meta['config']['path']}-run{meta['run']}"
        if kind == "csv":
            return stem + ".csv", export.to_csv(hist, meta)
        if kind == "npz":
            return stem + ".npz", export.to_npz(hist, meta)
        return stem + ".png", export.figure_png(hist, {m: model_color(m) for m in models},
                                                {m: display_name(m) for m in models}, str(meta))

    def _download(self, client, kind: str) -> None:
        """Prepare and send one export; a click while the same one is prepared for the same client is
        dropped (clicks cannot queue exports without bound)."""
        key = (getattr(client, "client_id", None), kind)
        with self._downloads_lock:
            if key in self._downloads:
                self.dropped_clicks += 1
                return
            self._downloads.add(key)
        try:
            name, content = self.export(kind)
            if client is not None and client.client_id in self.server.get_clients():
                client.send_file_download(name, content)
        except Exception as exc:  # noqa: BLE001 - a GUI callback's outermost boundary: logged with traceback, shown
            self._show_error("export", exc)
        finally:
            with self._downloads_lock:
                self._downloads.discard(key)
            memory.trim()

    def start_replay(self, client=None) -> None:
        """Record the next 5 s into an HTML replay; ignored while one is queued or recording."""
        with self._downloads_lock:
            if self._replay is not None or self._replay_request:
                self.dropped_clicks += 1
                return
            self._replay_request.append(client)

    def _show_error(self, where: str, exc: BaseException) -> None:
        self.log.error(where, exc)
        self._view_dirty = True
