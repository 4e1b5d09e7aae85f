"""The lab's 3D scene: grid, target path, per-run arm (ViserUrdf), end-effector trail and markers.

One arm per model running side by side. The first run's arm shows the robot's own meshes; every
further run is a translucent "ghost" arm in its model's colour (ViserUrdf mesh_color_override with
an alpha). Each run also has a trail of its end effector (fixed number of segments, so the message
size stays constant) and a small sphere at its end effector; one sphere marks the current target w.
"""

from __future__ import annotations

import warnings

import numpy as np
import viser
from viser.extras import ViserUrdf

import solvers

PATH_COLOR = (40, 70, 200)
TARGET_COLOR = (250, 200, 0)
GHOST_OPACITY = float(__import__("os").environ.get("GHOST_OPACITY", "0.35"))
TRAIL_SEGMENTS = 300


def model_color(model: str) -> tuple[int, int, int]:
    """The model's colour from the registry (solvers.MODELS); grey for an unknown name."""
    spec = solvers.MODELS.get(model)
    return spec.color if spec is not None else (80, 80, 80)


class Trail:
    """The last TRAIL_SEGMENTS+1 end-effector positions (ring buffer) as a fixed-size segment set."""

    def __init__(self, n: int = TRAIL_SEGMENTS + 1):
        self.pts = np.zeros((n, 3))
        self.count = 0
        self._next = 0

    def clear(self) -> None:
        self.count = 0
        self._next = 0

    def append(self, p: np.ndarray) -> None:
        if not np.all(np.isfinite(p)):
            return
        self.pts[self._next] = p
        self._next = (self._next + 1) % len(self.pts)
        self.count = min(self.count + 1, len(self.pts))

    def segments(self) -> np.ndarray:
        n = len(self.pts)
        if self.count == 0:
            ordered = np.zeros((n, 3))
        else:
            idx = (self._next - self.count + np.arange(self.count)) % n
            ordered = self.pts[idx]
            if self.count < n:  # pad with the oldest point: degenerate, invisible segments
                ordered = np.vstack([np.repeat(ordered[:1], n - self.count, axis=0), ordered])
        return np.stack([ordered[:-1], ordered[1:]], axis=1).astype(np.float32)


class ArmView:
    """Scene nodes of one run: arm, trail, end-effector marker."""

    def __init__(self, server: viser.ViserServer, robot, model: str, index: int, ghost: bool):
        self.model = model
        self.ghost = ghost
        color = model_color(model)
        root = f"/arms/a{index}"
        override = None if not ghost else (*(c / 255 for c in color), GHOST_OPACITY)
        self.urdf = ViserUrdf(server, robot.urdf, root_node_name=root, mesh_color_override=override)
        self.robot = robot
        self.trail = Trail()
        self.trail_handle = server.scene.add_line_segments(
            f"/trails/t{index}", self.trail.segments(), colors=color, thickness=3.0,
            thickness_units="screen")
        self.ee = server.scene.add_icosphere(f"/ee/e{index}", radius=0.006, color=color,
                                             subdivisions=2, cast_shadow=False)

    def reusable_for(self, robot, model: str, index: int) -> bool:
        """Same robot and meshes (the first arm has the robot's own colours for any model)."""
        return self.robot is robot and (not self.ghost or self.model == model) and self.ghost == (index > 0)

    def recolor(self, model: str) -> None:
        self.model = model
        color = model_color(model)
        self.trail_handle.colors = np.broadcast_to(np.array(color, dtype=np.uint8),
                                                   self.trail_handle.points.shape).copy()
        self.ee.color = color

    def show(self, q: np.ndarray, p: np.ndarray) -> None:
        if np.all(np.isfinite(q)):
            self.urdf.update_cfg(self.robot.urdf_cfg(q))
        self.trail_handle.points = self.trail.segments()
        if np.all(np.isfinite(p)):
            self.ee.position = tuple(float(x) for x in p)

    def remove(self) -> None:
        with warnings.catch_warnings():  # ViserUrdf.remove() removes meshes under removed frames
            warnings.simplefilter("ignore", UserWarning)
            self.urdf.remove()
        self.trail_handle.remove()
        self.ee.remove()


class LabScene:
    """Server-global scene (every connected tab sees the same)."""

    def __init__(self, server: viser.ViserServer):
        self.server = server
        self.arms: list[ArmView] = []
        self.path_handle = None
        server.scene.set_up_direction("+z")
        self.grid = server.scene.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1,
                                          section_size=0.5, plane="xy")
        self.target = server.scene.add_icosphere("/target", radius=0.01, color=TARGET_COLOR,
                                                 subdivisions=2, cast_shadow=False)

    def rebuild(self, robot, models: list[str]) -> None:
        """One arm per model; arms whose meshes fit are kept (re-sending meshes is slow)."""
        arms = []
        for j, m in enumerate(models):
            old = self.arms[j] if j < len(self.arms) else None
            if old is not None and old.reusable_for(robot, m, j):
                old.recolor(m)
                old.trail.clear()
                arms.append(old)
            else:
                if old is not None:
                    old.remove()
                arms.append(ArmView(self.server, robot, m, j, ghost=j > 0))
        for old in self.arms[len(models):]:
            old.remove()
        self.arms = arms

    def set_path(self, points: np.ndarray) -> None:
        """The whole target curve as a closed polyline; frames the camera on the workspace."""
        pts = np.asarray(points, dtype=np.float64)
        closed = np.vstack([pts, pts[:1]])
        seg = np.stack([closed[:-1], closed[1:]], axis=1).astype(np.float32)
        if self.path_handle is not None:
            self.path_handle.remove()
        self.path_handle = self.server.scene.add_line_segments(
            "/path", seg, colors=PATH_COLOR, thickness=2.5, thickness_units="screen")
        look_at, position = camera_for(pts)
        self.server.initial_camera.look_at = look_at
        self.server.initial_camera.position = position

    def frame_clients(self, pts: np.ndarray) -> None:
        look_at, position = camera_for(pts)
        for client in list(self.server.get_clients().values()):
            try:
                client.camera.position = position  # (moves look_at along) ...
                client.camera.look_at = look_at  # ... then aim
            except Exception:  # a tab closing while we write its camera
                pass


def camera_for(path_points: np.ndarray) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Frame the workspace: look between the robot base (origin) and the path, from front-right."""
    c = np.asarray(path_points).mean(axis=0)
    look = 0.65 * c + 0.35 * np.array([0.0, 0.0, 0.3])
    reach = max(0.5, float(np.linalg.norm(c[:2])))
    position = look + reach * np.array([1.5, -1.7, 0.8])
    return tuple(float(x) for x in look), tuple(float(x) for x in position)
