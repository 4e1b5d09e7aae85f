"""The arm's collision geometry: capsules that enclose the URDF's collision meshes, and the clearance
to spherical obstacles measured on the meshes themselves (ours, NOT in the paper; issue 23).

Two views of the same geometry, one per use:

* **Capsules** (:func:`arm_capsules`, for the compiled obstacle rows of the TVQP). One capsule per
  link that has collision geometry in the URDF (all ``<collision>`` elements of a link merged): a
  segment a–b in the frame of the link's parent *joint* (Pinocchio joint id in the arm's reduced
  model; 0 = the fixed base) and a radius r. The capsule is the set of points within r of the
  segment. It is fit to the link's collision geometry, expressed as points (and balls) in the joint
  frame:

    - a mesh: its vertices (loaded with trimesh from the file Pinocchio's ``buildGeomFromUrdf``
      resolved, times the URDF's mesh scale). A capsule is convex, so enclosing the vertices
      encloses the mesh (it encloses their convex hull);
    - a box: its 8 corners; a sphere or a capsule: its ball(s), exactly; a cylinder: its two end
      circles as regular 32-gons circumscribing them (so the prism between them contains it).

  Fit (choice, ours): for a line (candidates: the points' three principal axes and the joint
  frame's x, y, z, each through the centroid or the centre of the points' extent across it; the
  capsule of least volume wins) the radius is the largest distance of a point (plus its ball
  radius) from that line; the segment is
  the shortest one on the axis whose capsule of that radius holds every point (point i at axial
  coordinate tᵢ, distance ρᵢ from the axis, ball radius βᵢ needs a ≤ tᵢ + √((r − βᵢ)² − ρᵢ²) and
  b ≥ tᵢ − √((r − βᵢ)² − ρᵢ²)). A link whose points fit in a ball gets a = b (a sphere). The
  enclosure is exact by construction and checked in tests/test_collision.py for every link of the
  Panda, the Rizon 4 and the UR5.

  :attr:`Capsules.packed` is the (m, 8) float64 array a numba function reads: per row
  ``[joint, ax, ay, az, bx, by, bz, r]``. :func:`sphere_capsule_distance` is the pure-numpy
  reference of the signed distance d = ‖c − p‖ − r − R from each capsule to a sphere (centre c,
  radius R), p the segment point nearest c, with the unit normal n̂ = (c − p)/‖c − p‖ (from the arm
  to the sphere: ḋ = n̂ᵀ(ċ − ṗ_w)) and the witness point p_w = p + r n̂ on the capsule's surface.

* **Clearance** (:func:`min_obstacle_clearance`, the summary key ``min_obstacle_clearance_m``, the
  same for every model). The distance from each sphere to the URDF's collision geometry itself
  (meshes as triangle BVHs, primitives as they are) through coal (``coal.distance``, GJK on the
  exact shapes), posed with ``pinocchio.updateGeometryPlacements``. Every sample of the trajectory
  counts: the capsules give a lower bound (they enclose the meshes), so the samples and pairs are
  visited in the order of that bound and coal runs only until the bound exceeds the smallest
  distance found: the exact minimum over all samples for a fraction of the coal calls. A sphere that
  overlaps a mesh gives coal's penetration value (≤ 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from .robot import per_robot

__all__ = ["Capsule", "Capsules", "Clearance", "arm_capsules", "clearance", "collision_model", "min_obstacle_clearance",
           "segment_points", "sphere_capsule_distance"]

CYLINDER_SIDES = 32  # the polygon that circumscribes a cylinder's end circles
_TOL = 1e-12


class Capsule(NamedTuple):
    """One capsule (an item of :class:`Capsules`): segment a–b [m] in joint ``joint``'s frame, radius [m]."""

    link: str
    joint: int
    a: np.ndarray
    b: np.ndarray
    radius: float


@dataclass(frozen=True)
class Capsules:
    """One capsule per link with collision geometry: segment a–b [m] in its parent joint's frame, radius r."""

    links: tuple[str, ...]
    joint: np.ndarray  # (m,) int64, Pinocchio joint id (0 = the fixed base)
    a: np.ndarray  # (m, 3) float64
    b: np.ndarray  # (m, 3) float64
    radius: np.ndarray  # (m,) float64

    def __len__(self) -> int:
        return len(self.links)

    def __iter__(self):
        """The capsules one by one (:class:`Capsule`)."""
        for k, link in enumerate(self.links):
            yield Capsule(link, int(self.joint[k]), self.a[k].copy(), self.b[k].copy(), float(self.radius[k]))

    @property
    def packed(self) -> np.ndarray:
        """(m, 8) float64 rows [joint, ax, ay, az, bx, by, bz, r] (for compiled code)."""
        return np.column_stack([self.joint.astype(np.float64), self.a, self.b, self.radius]).reshape(-1, 8)

    def world(self, data: pin.Data) -> tuple[np.ndarray, np.ndarray]:
        """The segments' end points in the base frame, (m, 3) each, from a Data after forwardKinematics."""
        a = np.empty_like(self.a)
        b = np.empty_like(self.b)
        for k, j in enumerate(self.joint):
            M = data.oMi[int(j)]
            a[k] = M.rotation @ self.a[k] + M.translation
            b[k] = M.rotation @ self.b[k] + M.translation
        return a, b


# ----------------------------------------------------------------------------------------------
# the collision model and its points


def _geometry_of(robot_or_model, urdf_path: str | None = None, package_dirs=()) -> tuple[pin.Model, pin.GeometryModel]:
    if isinstance(robot_or_model, pin.Model):
        if urdf_path is None:
            raise ValueError("urdf_path: give the URDF of the model (or pass a robots.loading.Robot)")
        model = robot_or_model
        return model, pin.buildGeomFromUrdf(model, urdf_path, pin.COLLISION, package_dirs=list(package_dirs))
    return robot_or_model.model, collision_model(robot_or_model)


@per_robot
def collision_model(robot) -> pin.GeometryModel:
    """The URDF's collision geometry on the robot's (reduced) model (cached per Robot object)."""
    return pin.buildGeomFromUrdf(robot.model, robot.urdf_path, pin.COLLISION, package_dirs=list(robot.package_dirs))


def _local_points(obj) -> tuple[np.ndarray, np.ndarray]:
    """Points (k, 3) and ball radii (k,) in the object's own frame whose balls' hull contains the geometry."""
    import coal

    geo = obj.geometry
    if isinstance(geo, coal.Box):
        h = np.asarray(geo.halfSide, dtype=float)
        pts = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float) * h
        return pts, np.zeros(8)
    if isinstance(geo, coal.Sphere):
        return np.zeros((1, 3)), np.array([float(geo.radius)])
    if isinstance(geo, coal.Capsule):
        hl = float(geo.halfLength)
        return np.array([[0.0, 0.0, -hl], [0.0, 0.0, hl]]), np.full(2, float(geo.radius))
    if isinstance(geo, coal.Cylinder):
        n = CYLINDER_SIDES
        rr = float(geo.radius) / math.cos(math.pi / n)  # the n-gon circumscribes the circle
        ang = 2 * math.pi * np.arange(n) / n
        ring = np.column_stack([rr * np.cos(ang), rr * np.sin(ang)])
        hz = float(geo.halfLength)
        pts = np.vstack([np.column_stack([ring, np.full(n, -hz)]), np.column_stack([ring, np.full(n, hz)])])
        return pts, np.zeros(2 * n)
    if obj.meshPath and obj.meshPath not in ("BOX", "SPHERE", "CYLINDER", "CAPSULE"):
        import trimesh

        mesh: Any = trimesh.load(obj.meshPath, force="mesh")
        v = np.asarray(mesh.vertices, dtype=np.float64) * np.asarray(obj.meshScale, dtype=np.float64)
        return v, np.zeros(len(v))
    raise ValueError(f"collision geometry {obj.name!r}: unsupported shape {type(geo).__name__} "
                     "(meshes, boxes, spheres, cylinders and capsules are supported)")


def _fit_axis(points, balls, c, axis):
    """The tight capsule (a, b, r) on the line c + t·axis (module docstring)."""
    X = points - c
    t = X @ axis
    rho = np.linalg.norm(X - np.outer(t, axis), axis=1)
    r = float(np.max(rho + balls))
    s = np.sqrt(np.maximum((r - balls) ** 2 - rho**2, 0.0))
    ta, tb = float(np.min(t + s)), float(np.max(t - s))
    if ta > tb:  # the points fit in a ball: one centre on the axis, radius recomputed
        centre = c + 0.5 * (ta + tb) * axis
        r = float(np.max(np.linalg.norm(points - centre, axis=1) + balls))
        return centre, centre.copy(), r
    return c + ta * axis, c + tb * axis, r


def _volume(a, b, r) -> float:
    return math.pi * r * r * (float(np.linalg.norm(b - a)) + 4.0 * r / 3.0)


def _fit(points: np.ndarray, balls: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The capsule (a, b, r) that holds every ball (points[i], balls[i]): of the candidate lines (the three
    principal axes and the frame's x, y, z, each through the centroid and through the centre of the
    points' bounding box across it), the one whose tight capsule has the least volume (choice, ours)."""
    c = points.mean(axis=0)
    axes = list(np.eye(3))
    if len(points) > 2 and np.ptp(points, axis=0).max() > 0:
        axes = list(np.linalg.svd(points - c, full_matrices=False)[2]) + axes
    best = None
    for axis in axes:
        # the centre of the bounding box across the axis (in the plane ⟂ axis through the centroid)
        e1 = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        X = points - c
        u, v = X @ e1, X @ e2
        mid = (c + 0.5 * (np.min(u - balls) + np.max(u + balls)) * e1
               + 0.5 * (np.min(v - balls) + np.max(v + balls)) * e2)
        for origin in (c, mid):
            cap = _fit_axis(points, balls, origin, axis)
            if best is None or _volume(*cap) < _volume(*best):
                best = cap
    assert best is not None
    return best


def link_points(robot_or_model, urdf_path: str | None = None, package_dirs=()) -> dict[str, tuple[int, np.ndarray,
                                                                                                  np.ndarray]]:
    """Per link with collision geometry: (parent joint id, points (k, 3) in that joint's frame, ball radii)."""
    model, geom = _geometry_of(robot_or_model, urdf_path, package_dirs)
    out: dict[str, tuple[int, list, list]] = {}
    for obj in geom.geometryObjects:
        pts, balls = _local_points(obj)
        M = obj.placement
        pj = pts @ M.rotation.T + M.translation
        link = model.frames[obj.parentFrame].name if obj.parentFrame < model.nframes else obj.name
        joint, plist, blist = out.setdefault(link, (int(obj.parentJoint), [], []))
        if joint != int(obj.parentJoint):
            raise ValueError(f"collision geometry of link {link!r} hangs on two joints")
        plist.append(pj)
        blist.append(balls)
    return {k: (j, np.vstack(p), np.concatenate(b)) for k, (j, p, b) in out.items()}


def arm_capsules(robot_or_model, urdf_path: str | None = None, package_dirs=()) -> Capsules:
    """The enclosing capsules of the arm's links (module docstring). Pass a robots.loading.Robot, or a
    pinocchio.Model with its URDF path and package dirs."""
    pts = link_points(robot_or_model, urdf_path, package_dirs)
    links, joints, A, B, R = [], [], [], [], []
    for link, (j, p, balls) in pts.items():
        a, b, r = _fit(p, balls)
        links.append(link)
        joints.append(j)
        A.append(a)
        B.append(b)
        R.append(r)
    return Capsules(tuple(links), np.array(joints, dtype=np.int64), np.array(A, dtype=np.float64).reshape(-1, 3),
                    np.array(B, dtype=np.float64).reshape(-1, 3), np.array(R, dtype=np.float64))


@per_robot
def _robot_capsules(robot) -> Capsules:
    return arm_capsules(robot)


# ----------------------------------------------------------------------------------------------
# sphere–capsule distance (the numpy reference)


def segment_points(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The point of each segment a–b nearest c (broadcast over leading axes; a = b is allowed)."""
    ab = b - a
    den = np.sum(ab * ab, axis=-1)
    safe = np.where(den > 0.0, den, 1.0)
    u = np.where(den > 0.0, np.clip(np.sum((c - a) * ab, axis=-1) / safe, 0.0, 1.0), 0.0)
    return a + u[..., None] * ab


def _signed(a, b, rcap, c, radius):
    p = segment_points(a, b, c)
    diff = c - p
    dist = np.linalg.norm(diff, axis=-1)
    n = np.where(dist[..., None] > _TOL, diff / np.maximum(dist, _TOL)[..., None], np.array([0.0, 0.0, 1.0]))
    rcap = np.asarray(rcap, dtype=np.float64)
    return dist - rcap - radius, n, p + rcap[..., None] * n


def sphere_capsule_distance(model: pin.Model, capsules: Capsules, q: np.ndarray, sphere_center, radius: float,
                            data: pin.Data | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance (m,), unit normal (m, 3) from the arm to the sphere, witness point on each capsule (m, 3).

    q: Pinocchio's configuration (nq; ``Robot.configuration`` of the joint coordinates); base frame.
    """
    c = np.asarray(sphere_center, dtype=np.float64)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"sphere_center must be 3 finite numbers, got {sphere_center!r}")
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be > 0 m, got {radius!r}")
    data = model.createData() if data is None else data
    pin.forwardKinematics(model, data, np.asarray(q, dtype=np.float64))
    a, b = capsules.world(data)
    return _signed(a, b, capsules.radius, c, float(radius))


# ----------------------------------------------------------------------------------------------
# clearance on the URDF's collision geometry (coal)


@dataclass(frozen=True)
class Clearance:
    """The smallest distance [m] between any obstacle and the arm's collision geometry over a trajectory."""

    value: float  # m; inf with no obstacles; ≤ 0: overlap (coal's penetration value)
    time: float  # s, the sample's time
    sample: int  # its index
    link: str  # the arm link
    obstacle: int  # 1-based, as in the field's text
    coal_calls: int  # how many link–sphere distances coal computed (the pruning's work)


def clearance(robot, q_trajectory, spheres, times) -> Clearance:
    """Where and when the arm comes closest to an obstacle (see the module docstring for the method).

    q_trajectory: (N, nv) joint coordinates (robots.arms); times: (N,) seconds (the spheres' c(t)).
    """
    import coal

    Q = np.asarray(q_trajectory, dtype=np.float64)
    T = np.asarray(times, dtype=np.float64).reshape(-1)
    if Q.ndim != 2 or Q.shape[1] != robot.nv:
        raise ValueError(f"q_trajectory must have shape (N, {robot.nv}), got {Q.shape}")
    if T.shape[0] != Q.shape[0]:
        raise ValueError(f"times must have one entry per sample ({Q.shape[0]}), got {T.shape[0]}")
    if not (np.all(np.isfinite(Q)) and np.all(np.isfinite(T))):
        raise ValueError("q_trajectory and times must be finite")
    spheres = tuple(spheres)
    if not spheres or len(Q) == 0:
        return Clearance(math.inf, math.nan, -1, "", 0, 0)
    model, geom = robot.model, collision_model(robot)
    caps = _robot_capsules(robot)
    link_of = {name: k for k, name in enumerate(caps.links)}
    objs: list[list[int]] = [[] for _ in caps.links]  # geometry object ids of each capsule's link
    for g, obj in enumerate(geom.geometryObjects):
        name = model.frames[obj.parentFrame].name if obj.parentFrame < model.nframes else obj.name
        objs[link_of[name]].append(g)
    data = model.createData()
    N, K = len(Q), len(caps)
    c0 = np.array([s.center for s in spheres], dtype=np.float64)
    vel = np.array([s.velocity for s in spheres], dtype=np.float64)
    centres = c0[None, :, :] + T[:, None, None] * vel[None, :, :]  # (N, S, 3): c(t) = c₀ + v t
    rad = np.array([s.radius for s in spheres])
    confs = [robot.configuration(q) for q in Q]
    Rj = np.empty((N, K, 3, 3))
    pj = np.empty((N, K, 3))
    for i, qc in enumerate(confs):
        pin.forwardKinematics(model, data, qc)
        for k, j in enumerate(caps.joint):
            M = data.oMi[int(j)]
            Rj[i, k], pj[i, k] = M.rotation, M.translation
    A = np.einsum("nkij,kj->nki", Rj, caps.a) + pj
    B = np.einsum("nkij,kj->nki", Rj, caps.b) + pj
    lb, _, _ = _signed(A[:, :, None, :], B[:, :, None, :], caps.radius[None, :, None], centres[:, None, :, :],
                       rad[None, None, :])  # (N, K, S)
    order = np.argsort(lb, axis=None, kind="stable")
    gdata = geom.createData()
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    shapes = [coal.Sphere(float(r)) for r in rad]
    best = Clearance(math.inf, math.nan, -1, "", 0, 0)
    calls, posed = 0, -1
    for flat in order:
        i, k, s = (int(x) for x in np.unravel_index(int(flat), lb.shape))
        if lb[i, k, s] >= best.value:
            break
        if posed != i:
            pin.updateGeometryPlacements(model, data, geom, gdata, confs[i])
            posed = i
        tf_s = coal.Transform3s(np.eye(3), centres[i, s])
        for g in objs[k]:
            M = gdata.oMg[g]
            res.clear()
            d = coal.distance(geom.geometryObjects[g].geometry, coal.Transform3s(M.rotation, M.translation),
                              shapes[s], tf_s, req, res)
            calls += 1
            if d < best.value:
                best = Clearance(float(d), float(T[i]), i, caps.links[k], s + 1, 0)
    return Clearance(best.value, best.time, best.sample, best.link, best.obstacle, calls)


def min_obstacle_clearance(robot, q_trajectory, spheres, times) -> float:
    """The summary key ``min_obstacle_clearance_m``: :func:`clearance`'s value [m] (inf without obstacles)."""
    return clearance(robot, q_trajectory, spheres, times).value
