"""The Lab's uploads (ours): a URDF as the arm, a waypoint CSV as the path, a network file
(``--allow-upload-code`` only; app.lab.netupload)."""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

UPLOAD_OFF = ("Uploading a network runs its Python code on this server, so it is off: start the lab "
              "with `--allow-upload-code` (on your own machine, host 127.0.0.1; docs/WORKBENCH.md).")


class LabUploads:
    """Mixin of :class:`app.lab.view.Lab`: files uploaded from the browser."""

    def upload_network(self, name: str, content: bytes) -> bool:
        """Check an uploaded network file (step 1 of app.lab.netupload here, step 2 in the stepping
        process); its result arrives later (:meth:`_finish_upload`). False: refused now (shown)."""
        from solvers.plugins import check_file

        from .netupload import read_upload

        if not self.allow_upload_code:
            self.md_net.content = "⚠️ " + UPLOAD_OFF
            return False
        if self.session.upload_busy:
            self.md_net.content = f"⚠️ **{name} not used** — another upload is being checked; upload it again after."
            return False
        try:
            path, text = read_upload(name, content)
            nets = check_file(path, text=text)
        except ValueError as exc:  # (PluginError: the file's line where it has one)
            self.md_net.content = f"⚠️ **{name} not used** — {exc}. The lab keeps the networks it had."
            return False
        self.md_net.content = (f"⏳ **{name}**: load checks passed ({', '.join(n.name for n in nets)}); compiling "
                               "its kernel in the stepping process, then ẏ vs numpy… (the other runs go on)")
        self.session.check_upload(str(path), text)
        return True

    def _finish_upload(self) -> None:
        """The stepping process's verdict on an upload: the network joins the model list (a re-upload
        replaces it under the same name and restarts its runs), or the panel says why not."""
        from solvers import plugins

        self._upload_seen = self.session.upload_id
        where, text, ok, message, names = self.session.upload_result
        name = Path(where).name
        if not ok:
            self.md_net.content = f"⚠️ **{name} not used** — {message}. The lab keeps the networks it had."
            return
        try:
            plugins.load_file(where, text=text, check=False)  # here too (its module ran in step 1)
        except ValueError as exc:
            self.md_net.content = f"⚠️ **{name} not used** — {exc}. The lab keeps the networks it had."
            return
        for key, (w, t) in list(plugins.LOADED.items()):  # a re-upload: the older text is not shipped again
            if w == where and t != text:
                del plugins.LOADED[key]
        added = [m for m in names if m not in self.cb_models]
        for m in added:
            self.add_model_choice(m)
        if any(m in self.session.models for m in names):
            self.session.restart_soon()  # its runs restart with the new code
        self.md_net.content = (f"✅ **{name}**: {', '.join(names)} " + ("added to the model list (tick it under "
                               "Experiment)" if added else "replaced (same name; its runs restart)")
                               + f". Checked: load, compile, {message}.")

    def add_model_choice(self, model: str) -> None:
        """A network registered after the page was built joins the Model dropdown and the "Also run" boxes."""
        import solvers

        from .scene import display_name

        dd = self.controls.handles["model"]
        if model not in tuple(dd.options):
            dd.options = (*dd.options, model)
        if model not in self.cb_models:
            with self.fd_experiment:
                cb = self.server.gui.add_checkbox(display_name(model), False, hint=solvers.MODELS[model].source)
            cb.on_update(lambda _e: self.mark_dirty())
            self.cb_models[model] = cb

    def upload_urdf(self, name: str, content: bytes, ee_frame: str = "") -> bool:
        """Use an uploaded URDF as the arm (ours). A bad file keeps the arm the lab had and says why."""
        from robots.arms import default_ee_frame
        from robots.loading import load_urdf

        folder = Path(tempfile.mkdtemp(prefix="tvqp-urdf-"))
        path = folder / (Path(name).name or "arm.urdf")
        try:
            path.write_bytes(content)
            ee = ee_frame.strip() or default_ee_frame(str(path))
            robot = load_urdf(str(path), ee)
        except (ValueError, RuntimeError, OSError) as exc:
            self.md_arm.content = f"⚠️ **{name} not used** — {exc}. Keeping the arm you had."
            return False
        missing = robot.missing_meshes()
        self.base_config = dataclasses.replace(self.base_config, urdf=str(path), ee_frame=ee, package_dir=None,
                                               arm_joints=None, locked=None, q0=None)
        self._arm_text_echo = True  # the fields show the arm as loaded (no second load)
        try:
            self.tx_arm_joints.value, self.tx_locked.value = ",".join(robot.joint_names), ""
            self.tx_arm_joints.disabled = self.tx_locked.disabled = False
        finally:
            self._arm_text_echo = False
        self.md_arm.content = (f"**{name}**: {robot.nv} DOF ({', '.join(robot.joint_names)}), end effector `{ee}`"
                               + (f"; {len(missing)} mesh file(s) not found: drawn as its skeleton"
                                  if missing else ""))
        self.mark_dirty()
        return True

    def upload_waypoints(self, name: str, content: bytes) -> bool:
        """Use an uploaded waypoint CSV as the path (ours; it joins the Path dropdown). A bad file keeps the path."""
        from robots.waypoints import read_waypoints

        path = Path(tempfile.mkdtemp(prefix="tvqp-path-")) / (Path(name).stem + ".csv")
        try:
            path.write_bytes(content)
            times, points = read_waypoints(str(path))
        except (ValueError, OSError) as exc:
            self.md_path.content = f"⚠️ **{name} not used** — {exc}. Keeping the path you had."
            return False
        dd = self.controls.handles["path"]
        dd.options = (*dd.options, str(path))
        dd.value = str(path)
        self.md_path.content = (f"**{name}**: {len(points)} waypoints" + (" with times" if times is not None else "")
                                + ", a periodic cubic spline over the period")
        self.mark_dirty()
        return True

    def use_shipped_arm(self) -> None:
        """Back to the arm of the Robot dropdown (drops an uploaded URDF)."""
        c = self.cli_config
        self.base_config = dataclasses.replace(self.base_config, urdf=None, ee_frame=c.ee_frame,
                                               arm_joints=c.arm_joints, locked=c.locked, q0=None)
        self._arm_text_echo = True
        try:
            self.tx_arm_joints.value = self.tx_locked.value = ""
            self.tx_arm_joints.disabled = self.tx_locked.disabled = True
        finally:
            self._arm_text_echo = False
        self.md_arm.content = ""
        self.mark_dirty()

