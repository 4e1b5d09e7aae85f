"""The lab's 3D scene: one arm per model with its own path copy, trail, target, error lens and label.

Server-global (every tab sees the same). Each arm lives under its own root frame ``/arms/a{j}``
placed by :mod:`app.lab.layout`, so switching between the row and the overlay layout only moves
frames and toggles visibility (no mesh is re-sent). Colours come from the model registry
(``solvers.MODELS``). A run that stopped turns grey. Joints inside their eq. (27) band (where the
bound towards the nearer limit is smoothed down) wear an amber ball.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import viser

from . import layout as L
from .meshes import link_meshes
from .readouts import display_name, label_image, model_color, single_label_aspect  # noqa: F401 (re-exported)

PATH_COLOR = (40, 70, 200)
TARGET_COLOR = (250, 190, 0)
BAND_COLOR = (255, 170, 0)  # amber: a joint inside its eq. (27) band
COMMAND_COLOR = (30, 110, 255)  # blue: the commanded pose, a ghost over the simulated arm (plant mujoco)
OBSTACLE_COLOR = (220, 60, 40)
GREY = (150, 150, 150)
FRAME_COLOR = (170, 170, 180)
TRAIL_SEGMENTS = 300
LENS_PATH_COLOR = (150, 170, 225)
FACE_CAMERA = (0.5, 0.5, 0.5, 0.5)  # image plane: local x → world y, local y → world z (faces +x)


def _tint(color, amount: float = 0.45) -> tuple[int, int, int]:
    return tuple(int(round(c + (255 - c) * amount)) for c in color)


def polyline(points: np.ndarray, n: int = TRAIL_SEGMENTS, closed: bool = False) -> np.ndarray:
    """(n, 2, 3) float32 segments through the finite points (padded with zero-length segments)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if closed and len(pts):
        pts = np.vstack([pts, pts[:1]])
    if len(pts) > n + 1:
        pts = pts[np.linspace(0, len(pts) - 1, n + 1).round().astype(int)]
    if len(pts) == 0:
        pts = np.zeros((1, 3))
    if len(pts) < n + 1:
        pts = np.vstack([np.repeat(pts[:1], n + 1 - len(pts), axis=0), pts])
    return np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)


class ArmView:
    """Scene nodes of one run (under the root frame ``/arms/a{index}``; the link meshes are
    instanced across arms by :class:`LabScene`)."""

    def __init__(self, server: viser.ViserServer, robot, model: str, index: int):
        sc = server.scene
        self.server, self.robot, self.index = server, robot, index
        self.data = robot.model.createData()
        r = f"/arms/a{index}"
        self.root = sc.add_frame(r, show_axes=False)
        self.frame_ids = [lm.frame_id for lm in link_meshes(robot)]
        self.link_pos = np.zeros((len(self.frame_ids), 3))  # link poses in the arm's base frame
        self.link_wxyz = np.tile([1.0, 0.0, 0.0, 0.0], (len(self.frame_ids), 1))
        self.mesh_color = (200, 200, 200)
        self.base = sc.add_cylinder(f"{r}/base", radius=0.16, height=0.01, color=GREY, position=(0, 0, 0.005),
                                    cast_shadow=False)
        self.path = sc.add_line_segments(f"{r}/path", polyline(np.zeros((1, 3))), colors=PATH_COLOR,
                                         thickness=2.5, thickness_units="screen")
        self.trail = sc.add_line_segments(f"{r}/trail", polyline(np.zeros((1, 3))), colors=GREY,
                                          thickness=3.0, thickness_units="screen")
        self.target = sc.add_icosphere(f"{r}/target", radius=0.012, color=TARGET_COLOR, subdivisions=2,
                                       cast_shadow=False)
        self.ee = sc.add_icosphere(f"{r}/ee", radius=0.008, color=GREY, subdivisions=2, cast_shadow=False)
        self.bands = [sc.add_icosphere(f"{r}/band/j{i + 1}", radius=0.06, color=BAND_COLOR, subdivisions=2,
                                       opacity=0.75, visible=False, cast_shadow=False) for i in range(robot.nv)]
        self.skeleton = sc.add_line_segments(f"{r}/skeleton", polyline(np.zeros((1, 3)), robot.nv + 1),
                                             colors=GREY, thickness=5.0, thickness_units="screen", visible=False)
        # plant mujoco (robots.plant): the commanded pose q_cmd as a ghost skeleton beside the simulated arm
        self.command = sc.add_line_segments(f"{r}/command", polyline(np.zeros((1, 3)), robot.nv + 1),
                                            colors=COMMAND_COLOR, thickness=6.0, thickness_units="screen",
                                            visible=False)
        self._command_data = robot.model.createData()
        self.obstacles: list = []  # the physics scene's spheres (plant mujoco), made on first use
        self.lens_frame = sc.add_line_segments(f"{r}/lens/frame", polyline(np.zeros((1, 3)), 4),
                                               colors=FRAME_COLOR, thickness=1.5, thickness_units="screen")
        self.lens_ref = sc.add_line_segments(f"{r}/lens/path", polyline(np.zeros((1, 3))),
                                             colors=LENS_PATH_COLOR, thickness=2.0, thickness_units="screen")
        self.lens_trace = sc.add_line_segments(f"{r}/lens/trace", polyline(np.zeros((1, 3))), colors=GREY,
                                               thickness=3.5, thickness_units="screen")
        self.lens_dot = sc.add_icosphere(f"{r}/lens/dot", radius=0.012, color=GREY, subdivisions=2,
                                         cast_shadow=False)
        self.label = sc.add_image(f"{r}/label", np.full((4, 4, 4), 255, np.uint8), render_width=0.5,
                                  render_height=0.1, format="png", wxyz=FACE_CAMERA, cast_shadow=False,
                                  receive_shadow=False)
        self.label_text = ""  # what the label image shows, as plain text
        self.model = ""
        self.grey: bool | None = None
        self.lens: L.Lens | None = None
        self.inset: L.Inset | None = None
        self.label_width = 0.5
        self.ghost = False
        self._band_state = np.zeros(robot.nv, dtype=bool)
        self.set_model(model)

    def set_model(self, model: str) -> None:
        self.model = model
        self.grey = None
        self.set_grey(False)

    def set_grey(self, grey: bool) -> None:
        """Model colours while running, grey once the run stopped."""
        if grey == self.grey:
            return
        self.grey = grey
        color = GREY if grey else model_color(self.model)
        self.mesh_color = _tint(color, 0.15 if grey else 0.45)
        self.base.color = color
        self.ee.color = color
        self.lens_dot.color = color
        for h in (self.trail, self.lens_trace, self.skeleton):
            h.colors = np.broadcast_to(np.array(color, dtype=np.uint8), h.points.shape).copy()

    def set_path(self, points: np.ndarray) -> None:
        self.path_points = np.asarray(points, dtype=float)
        self.path.points = polyline(points, closed=True)

    def set_inset(self, inset: L.Inset) -> None:
        """Put the lens and the label where the layout says (:func:`app.lab.layout.insets`)."""
        self.inset = inset
        lens = self.lens = inset.lens
        self.lens_ref.points = polyline(lens.map(self.path_points) - [0.01, 0, 0], closed=True)  # behind the trace
        self.lens_frame.points = polyline(lens.frame_corners(), 4, closed=True)
        self.label_width = inset.label_size[0]
        self.label_text = ""  # redraw and re-place the label at the next set_label

    def place(self, base: np.ndarray, ghost: bool) -> None:
        """Put the arm on its base; a ghost (overlay, not the first arm) is drawn as a skeleton."""
        self.root.position = tuple(float(x) for x in base)
        self.ghost = ghost
        self.skeleton.visible = ghost or not self.frame_ids  # an arm without meshes: its skeleton
        for h in (self.base, self.path, self.target, self.lens_ref, self.lens_frame, self.label):
            h.visible = not ghost

    def show(self, q, w, trail_p, trail_w, k: float | None, in_band) -> None:
        """Pose the arm at q; trail and lens from the recent samples (K, 3); k: lens gain (None: off)."""
        model, data = self.robot.model, self.data
        if np.all(np.isfinite(q)):
            pin.framesForwardKinematics(model, data, self.robot.configuration(np.asarray(q, dtype=float)))
            for i, fid in enumerate(self.frame_ids):
                m = data.oMf[fid]
                x, y, z, qw = pin.Quaternion(m.rotation).coeffs()
                self.link_pos[i] = m.translation
                self.link_wxyz[i] = (qw, x, y, z)
            joints = np.array([data.oMi[j].translation for j in range(1, model.njoints)])
            if self.skeleton.visible:
                self.skeleton.points = polyline(np.vstack([joints, data.oMf[self.robot.ee_frame_id].translation]),
                                                self.robot.nv + 1)
            self._show_bands(joints, in_band)
        if np.all(np.isfinite(w)):
            self.target.position = tuple(float(v) for v in w)
        self.trail.points = polyline(trail_p)
        if len(trail_p) and np.all(np.isfinite(trail_p[-1])):
            self.ee.position = tuple(float(v) for v in trail_p[-1])
        on = k is not None and self.lens is not None
        for h in (self.lens_trace, self.lens_dot):
            h.visible = on
        self.lens_ref.visible = self.lens_frame.visible = (k is not None) and not self.ghost
        if on:
            pts = self.lens.clip(self.lens.magnified(trail_w, trail_p, k))
            self.lens_trace.points = polyline(pts)
            ok = np.all(np.isfinite(pts), axis=1)
            if ok.any():
                self.lens_dot.position = tuple(float(v) for v in pts[ok][-1])

    def show_plant(self, plant, t: float) -> None:
        """Plant mujoco (robots.plant): the commanded pose q_cmd (the servos' set point) as a ghost skeleton
        and the physics scene's spheres at time t; None (the kinematic plant) hides them."""
        spheres = () if plant is None else plant.spheres
        while len(self.obstacles) < len(spheres):
            i, sph = len(self.obstacles), spheres[len(self.obstacles)]
            self.obstacles.append(self.server.scene.add_icosphere(
                f"/arms/a{self.index}/obstacle{i}", radius=float(sph.radius), color=OBSTACLE_COLOR, opacity=0.6,
                subdivisions=3, cast_shadow=False))
        for i, h in enumerate(self.obstacles):
            h.visible = i < len(spheres) and not self.ghost
            if h.visible:
                h.position = tuple(float(v) for v in spheres[i].center_at(t))
        self.show_command(None if plant is None else plant.q_cmd)

    def show_command(self, q_cmd) -> None:
        """The commanded pose as a ghost skeleton; None hides it."""
        if q_cmd is None or self.ghost or not np.all(np.isfinite(q_cmd)):
            self.command.visible = False
            return
        model, data = self.robot.model, self._command_data
        pin.framesForwardKinematics(model, data, self.robot.configuration(np.asarray(q_cmd, dtype=float)))
        joints = [data.oMi[j].translation for j in range(1, model.njoints)]
        self.command.points = polyline(np.vstack([*joints, data.oMf[self.robot.ee_frame_id].translation]),
                                       self.robot.nv + 1)
        self.command.visible = True

    def _show_bands(self, joints: np.ndarray, in_band) -> None:
        state = np.zeros(len(self.bands), dtype=bool) if in_band is None else np.asarray(in_band, dtype=bool)
        for i, ball in enumerate(self.bands):
            if state[i]:
                ball.position = tuple(float(v) for v in joints[i])
            if state[i] != self._band_state[i]:
                ball.visible = bool(state[i])
        self._band_state = state.copy()

    def set_label(self, lines: list) -> None:
        """The floating label: an image (labels in viser 1.x cannot be coloured), redrawn on change."""
        text = "\n".join(t for t, _, _ in lines)
        if text == self.label_text:
            return
        self.label_text = text
        img = label_image(lines)
        h = self.label_width * img.shape[0] / img.shape[1]
        self.label.image = img[::-1]  # the image plane's rows run upwards
        self.label.render_width, self.label.render_height = self.label_width, h
        c = self.inset.label_center  # its bottom edge stays put; a taller (overlay) label grows upwards
        self.label.position = (float(c[0]), float(c[1]), float(c[2] - self.inset.label_size[1] / 2 + h / 2))

    def label_inset(self) -> L.Inset:
        """The inset with the label's drawn height (the overlay's label lists every run)."""
        ins = self.inset
        h = float(self.label.render_height)
        c = ins.label_center + [0.0, 0.0, (h - ins.label_size[1]) / 2]
        return dataclasses.replace(ins, label_center=c, label_size=(ins.label_size[0], h))

    def remove(self) -> None:
        self.root.remove()


class LabScene:
    """The arms, the grid and the camera framing."""

    def __init__(self, server: viser.ViserServer):
        self.server = server
        self.arms: list[ArmView] = []
        self.layout = "row"
        self.bases = np.zeros((0, 3))
        server.scene.set_up_direction("+z")
        self.meshes: list = []
        self._mesh_colors = None
        self.grid = server.scene.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1, section_size=0.5,
                                          plane="xy")
        self.spacing = 1.0
        self.path_points: np.ndarray | None = None
        self.arm_top = 0.0

    def rebuild(self, robot, models: list[str]) -> None:
        """One arm per model; arms of the same robot are kept and recoloured (meshes are slow to send)."""
        keep = [a for a in self.arms if a.robot is robot]
        for a in self.arms:
            if a.robot is not robot:
                a.remove()
        arms = []
        for j, m in enumerate(models):
            if j < len(keep):
                if keep[j].model != m:
                    keep[j].set_model(m)
                arms.append(keep[j])
            else:
                arms.append(ArmView(self.server, robot, m, j))
        for a in keep[len(models):]:
            a.remove()
        self.arms = arms
        self.spacing = L.arm_reach(robot)
        self._build_meshes(robot)

    def _build_meshes(self, robot) -> None:
        """One batched (instanced) mesh per link, one instance per arm: two messages per link per frame."""
        for h in self.meshes:
            h.remove()
        n = len(self.arms)
        self.meshes = [self.server.scene.add_batched_meshes_simple(
            f"/links/{lm.link}", lm.vertices, lm.faces, batched_wxyzs=np.tile([1.0, 0, 0, 0], (n, 1)),
            batched_positions=np.zeros((n, 3)), batched_colors=np.full((n, 3), 200, np.uint8), lod="off")
            for lm in link_meshes(robot)]
        self._mesh_colors = None

    def show_meshes(self) -> None:
        """Pose every arm's links (after ArmView.show) and colour them; overlay ghosts get scale 0."""
        if not self.arms:
            return
        bases = self.bases if len(self.bases) == len(self.arms) else np.zeros((len(self.arms), 3))
        for i, h in enumerate(self.meshes):
            h.batched_positions = np.array([a.link_pos[i] for a in self.arms]) + bases
            h.batched_wxyzs = np.array([a.link_wxyz[i] for a in self.arms])
        colors = np.array([a.mesh_color for a in self.arms], dtype=np.uint8)
        scales = np.array([0.0 if a.ghost else 1.0 for a in self.arms])
        key = (colors.tobytes(), scales.tobytes())
        if key != self._mesh_colors:
            self._mesh_colors = key
            for h in self.meshes:
                h.batched_colors = colors
                h.batched_scales = scales

    def set_path(self, points: np.ndarray, robot) -> None:
        """Every arm's path copy; the lens insets and labels above the arms (:meth:`place_insets`)."""
        self.arm_top = float(L.arm_points(robot)[:, 2].max())
        self.path_points = np.asarray(points, dtype=float)
        for a in self.arms:
            a.set_path(points)
        self.place_insets()

    def place_insets(self) -> None:
        """Each arm's lens and label, from its grid row (once the bases match the arms)."""
        if self.path_points is None or len(self.bases) != len(self.arms) or not self.arms:
            return
        ins = L.insets(len(self.arms), self.spacing, self.arm_top, self.path_points, single_label_aspect(),
                       self.layout)
        for a, i in zip(self.arms, ins, strict=True):
            a.set_inset(i)

    def place(self, layout: str) -> None:
        self.layout = layout
        self.bases = L.base_positions(len(self.arms), self.spacing, layout)
        for j, a in enumerate(self.arms):
            a.place(self.bases[j], ghost=layout == "overlay" and j > 0)
        self.place_insets()
        ext = np.ptp(self.bases[:, :2], axis=0) + 2.0 if len(self.bases) else np.array([2.0, 2.0])
        mid = self.bases.mean(axis=0) if len(self.bases) else np.zeros(3)
        self.grid.width, self.grid.height = float(ext[0]), float(ext[1])
        self.grid.position = (float(mid[0]) + 0.3, float(mid[1]), 0.0)

    def frame_points(self) -> np.ndarray:
        """Points the camera must see: every arm, its lens inset and its label."""
        arms = self.arms[:1] if self.layout == "overlay" else self.arms
        if not arms:
            return np.zeros((1, 3))
        if any(a.inset is None for a in arms):  # no path yet: the arms alone
            return np.vstack([L.arm_points(a.robot) + b for a, b in zip(arms, self.bases, strict=False)])
        return L.frame_points(self.bases[:len(arms)], L.arm_points(arms[0].robot), [a.label_inset() for a in arms])

    def frame_camera(self, clients: bool = True, aspect: float = L.CANVAS_ASPECT) -> None:
        """Frame all the arms: for tabs that connect later, and (clients=True) for the open ones."""
        look_at, position = L.fit_camera(self.frame_points(), aspect=aspect)
        self.server.initial_camera.fov = L.FOV_Y
        self.server.initial_camera.look_at = look_at
        self.server.initial_camera.position = position
        if not clients:
            return
        for client in list(self.server.get_clients().values()):
            client.camera.fov = L.FOV_Y
            client.camera.position = position
            client.camera.look_at = look_at
