"""The Lab's uploads (ours): a URDF as the arm, a waypoint CSV as the path."""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path


class LabUploads:
    """Mixin of :class:`app.lab.view.Lab`: files uploaded from the browser."""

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
        self.base_config = dataclasses.replace(self.base_config, urdf=None, ee_frame=self.cli_config.ee_frame)
        self.md_arm.content = ""
        self.mark_dirty()

