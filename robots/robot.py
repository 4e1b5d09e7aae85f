"""An arm as the rest of the house sees it: :class:`Robot` (its Pinocchio model, limits, end effector,
home pose, and its URDF for the meshes) and :class:`Source` (where its URDF came from).

``robots.loading`` builds Robots (from robot_descriptions, the offline sources, or any URDF) and
re-exports both names.
"""

from __future__ import annotations

import functools
import os
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
import pinocchio as pin

from . import arms


@dataclass(frozen=True)
class Source:
    """Where a robot's URDF came from and how to resolve its package:// URIs."""

    label: str
    urdf_path: str
    package_dirs: tuple[str, ...]


# ----------------------------------------------------------------------------------------------
# the robot


@dataclass(eq=False)
class Robot:
    """An arm: Pinocchio model (arm joints only), limits, end effector, URDF for meshes.

    n = nv joints. ``q`` here (and in every experiment) means the nv joint coordinates (an angle or
    a position per joint, see robots.arms); :meth:`configuration` gives Pinocchio's nq-vector
    (the same vector when nq = nv). ``q_lower``/``q_upper`` are ±inf for a continuous joint.

    A Robot holds no Pinocchio ``Data``: it is shared (the lab runs several experiments on one),
    so each :class:`robots.control.Experiment` owns its own ``Data`` and :meth:`fk` uses a scratch one.
    """

    name: str
    source: str
    model: pin.Model
    ee_frame: str
    ee_frame_id: int
    joint_names: list[str]
    q_lower: np.ndarray
    q_upper: np.ndarray
    v_max: np.ndarray
    q_home: np.ndarray
    urdf_path: str
    package_dirs: tuple[str, ...]
    locked_value: float = 0.0
    joints: tuple[arms.ArmJoint, ...] = ()
    key: tuple = ()  # what identifies this arm (robots.loading.arm_key of its config)
    locked: dict[str, float] = field(default_factory=dict)  # locked joints other than locked_value

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        return int(self.model.nv)

    @property
    def joint_kinds(self) -> tuple[str, ...]:
        return tuple(j.kind for j in self.joints)

    def new_data(self) -> pin.Data:
        return self.model.createData()

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nv,):
            raise ValueError(f"q must have shape ({self.nv},), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError("q must be finite")
        return q

    def configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration (nq) of the joint coordinates q (nv); q itself when nq = nv."""
        q = self._check_q(q)
        return q if self.nq == self.nv else arms.configuration(self.model, list(self.joints), q)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """End-effector position p(q) in the base frame, shape (3,) (a scratch Data: thread-safe)."""
        return self.ee_pose(q).translation.copy()

    def ee_pose(self, q: np.ndarray) -> pin.SE3:
        """End-effector pose (position and orientation) in the base frame (a scratch Data)."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, self.configuration(q))
        return pin.SE3(data.oMf[self.ee_frame_id])

    @functools.cached_property
    def urdf(self):  # -> yourdfpy.URDF (imported lazily: loading meshes takes a moment)
        """The URDF as a yourdfpy.URDF with visual meshes loaded, for viser's ViserUrdf."""
        import yourdfpy

        return yourdfpy.URDF.load(
            self.urdf_path,
            build_scene_graph=True,
            load_meshes=True,
            build_collision_scene_graph=False,
            load_collision_meshes=False,
            filename_handler=_package_handler(self.package_dirs, self.urdf_path),
        )

    def missing_meshes(self) -> list[str]:
        """The URDF's visual mesh files that do not resolve (package:// or relative), without loading them."""
        import xml.etree.ElementTree as ET

        handler = _package_handler(self.package_dirs, self.urdf_path)
        names = [m.get("filename", "") for v in ET.parse(self.urdf_path).getroot().iter("visual")
                 for m in v.iter("mesh")]
        return [n for n in names if not os.path.isfile(handler(n))]

    def urdf_cfg(self, q: np.ndarray) -> np.ndarray:
        """Map the n arm angles to yourdfpy's actuated-joint order (other joints at locked_value)."""
        q = self._check_q(q)
        index = {n: i for i, n in enumerate(self.joint_names)}
        return np.array([q[index[n]] if n in index else self.locked.get(n, self.locked_value)
                         for n in self.urdf.actuated_joint_names])


def package_file(uri: str, package_dirs: tuple[str, ...]) -> str | None:
    """package://pkg/rest → <dir>/pkg/rest or <dir>/rest, the first that exists over ``package_dirs``
    (as joined, not made absolute); None if none exists. One home for the mesh viewer's handler below and
    the MuJoCo scene's resolver (robots.plant.scene)."""
    rest = uri[len("package://") :]
    tail = rest.split("/", 1)[1] if "/" in rest else rest
    for d in package_dirs:
        for cand in (os.path.join(d, rest), os.path.join(d, tail)):
            if os.path.isfile(cand):
                return cand
    return None


def _package_handler(package_dirs: tuple[str, ...], urdf_path: str) -> Callable[[str], str]:
    """yourdfpy filename handler: package://pkg/rest → <dir>/pkg/rest or <dir>/rest, first that exists."""
    import yourdfpy

    def handler(fname: str) -> str:
        if fname.startswith("package://"):
            cand = package_file(fname, package_dirs)
            if cand is not None:
                return cand
        return yourdfpy.filename_handler_magic(fname, dir=os.path.dirname(urdf_path))

    return handler


_T = TypeVar("_T")


def per_robot(fn: Callable[[Robot], _T]) -> Callable[[Robot], _T]:
    """Cache ``fn(robot)`` for as long as that Robot lives (a WeakKeyDictionary, thread-safe). An
    ``lru_cache`` keyed by Robot kept every arm it had seen alive, with its meshes and collision
    geometry: a lab that showed its 12 arms in turn kept ~200 MB (benchmarks/bench_lab_abuse)."""
    cache: weakref.WeakKeyDictionary[Robot, _T] = weakref.WeakKeyDictionary()
    lock = threading.Lock()

    @functools.wraps(fn)
    def cached(robot: Robot) -> _T:
        with lock:
            if robot in cache:
                return cache[robot]
        value = fn(robot)
        with lock:
            return cache.setdefault(robot, value)

    cached.cache_clear = cache.clear  # type: ignore[attr-defined]  # (as lru_cache's, for tests)
    return cached

