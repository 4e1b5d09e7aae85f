"""The arm's display meshes: one mesh per link, in the link's frame, decimated for the browser.

The URDF's visual meshes (yourdfpy scene of ``Robot.urdf``) are merged per link and, when the
``fast_simplification`` package is there, decimated to ``MAX_FACES`` per arm (the Panda's visual
meshes have 135k faces: several arms side by side would cost a software-WebGL browser seconds per
frame). Each link is posed from Pinocchio's frame placement of the same name, so the lab draws
any arm that Pinocchio loads, without ViserUrdf, and can recolour an arm (a stopped run turns grey).

Loading and decimating the meshes (trimesh, yourdfpy) takes seconds, on the page's critical path:
the result is kept on disk (``$TVQP_CACHE_DIR`` or ``~/.cache/tvqp-lab``, ``meshes/``), keyed by the
URDF's text, MAX_FACES and whether the decimator is there, so later starts load one small file.
An unreadable or unwritable cache is skipped.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robots.arms import frame_id
from robots.robot import per_robot

MAX_FACES = 24000  # per arm, after decimation
CACHE_VERSION = 1


@dataclass(frozen=True)
class LinkMesh:
    link: str
    frame_id: int  # Pinocchio frame of the link
    vertices: np.ndarray  # (V, 3) float32, link frame
    faces: np.ndarray  # (F, 3) uint32


def _decimate(vertices: np.ndarray, faces: np.ndarray, keep: float) -> tuple[np.ndarray, np.ndarray]:
    if keep >= 1.0 or len(faces) < 200:
        return vertices, faces
    try:
        import fast_simplification
    except ImportError:  # optional: full meshes then
        return vertices, faces
    v, f = fast_simplification.simplify(vertices.astype(np.float32), faces.astype(np.int64),
                                        target_reduction=1.0 - keep)
    return v, f


def cache_dir() -> Path:
    return Path(os.path.expanduser(os.environ.get("TVQP_CACHE_DIR", "~/.cache/tvqp-lab"))) / "meshes"


def _cache_file(robot) -> Path | None:
    try:
        text = Path(robot.urdf_path).read_bytes()
    except (OSError, TypeError):
        return None
    key = hashlib.sha256(text + repr((CACHE_VERSION, MAX_FACES, importlib.util.find_spec("fast_simplification")
                                      is not None)).encode()).hexdigest()[:16]
    return cache_dir() / f"{robot.name}-{key}.npz"


def _load_cached(robot, path: Path) -> tuple[LinkMesh, ...] | None:
    try:
        with np.load(path) as z:
            links = [str(x) for x in z["links"]]
            if not all(robot.model.existFrame(link) for link in links):
                return None
            return tuple(LinkMesh(link, int(robot.model.getFrameId(link)), z[f"v{i}"], z[f"f{i}"])
                         for i, link in enumerate(links))
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile):  # torn, foreign or old: rebuilt
        return None


def _save_cached(meshes: tuple[LinkMesh, ...], path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
        arrays = {"links": np.array([m.link for m in meshes])}
        for i, m in enumerate(meshes):
            arrays[f"v{i}"], arrays[f"f{i}"] = m.vertices, m.faces
        np.savez(tmp, **arrays)
        os.replace(tmp, path)
    except OSError:
        pass


@per_robot
def link_meshes(robot) -> tuple[LinkMesh, ...]:
    """The robot's visual meshes grouped by link (cached per Robot object, and on disk)."""
    path = _cache_file(robot)
    cached = _load_cached(robot, path) if path is not None and path.exists() else None
    if cached is not None:
        return cached
    meshes = _link_meshes(robot)
    if path is not None:
        _save_cached(meshes, path)
    return meshes


def _link_meshes(robot) -> tuple[LinkMesh, ...]:
    import trimesh

    urdf = robot.urdf
    scene = urdf.scene
    parents = scene.graph.transforms.parents
    by_link: dict[str, list] = {}
    for name, mesh in scene.geometry.items():
        if not isinstance(mesh, trimesh.Trimesh):
            continue
        link = parents[name]
        m = trimesh.Trimesh(vertices=np.array(mesh.vertices), faces=np.array(mesh.faces), process=False)
        m.apply_transform(urdf.get_transform(name, link))
        by_link.setdefault(link, []).append(m)
    total = sum(len(m.faces) for ms in by_link.values() for m in ms)
    keep = min(1.0, MAX_FACES / max(total, 1))
    out = []
    for link, ms in by_link.items():
        if not robot.model.existFrame(link):
            continue
        merged = trimesh.util.concatenate(ms) if len(ms) > 1 else ms[0]
        merged.merge_vertices()
        v, f = _decimate(np.asarray(merged.vertices), np.asarray(merged.faces), keep)
        out.append(LinkMesh(link, frame_id(robot.model, link), np.asarray(v, dtype=np.float32),
                            np.asarray(f, dtype=np.uint32)))
    return tuple(out)
