"""robots.collision: capsules enclose the URDF's collision geometry; the clearance is the mesh distance."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from robots.collision import (
    arm_capsules,
    clearance,
    collision_model,
    link_points,
    min_obstacle_clearance,
    segment_points,
    sphere_capsule_distance,
)
from robots.loading import load_robot
from robots.obstacles import Sphere


@pytest.fixture(scope="module", params=["panda", "rizon4", "ur5"])
def robot(request):
    return load_robot(request.param, offline=True)


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", offline=True)


def test_every_link_with_collision_geometry_has_a_capsule(robot):
    caps = arm_capsules(robot)
    geom = collision_model(robot)
    links = {robot.model.frames[o.parentFrame].name for o in geom.geometryObjects}
    assert set(caps.links) == links and len(caps) == len(links) > 0
    assert caps.packed.shape == (len(caps), 8) and caps.packed.dtype == np.float64
    assert np.array_equal(caps.packed[:, 0].astype(int), caps.joint)
    assert np.all(caps.radius > 0) and np.all(caps.joint >= 0) and np.all(caps.joint < robot.model.njoints)
    items = list(caps)  # one by one: (link, joint, a, b, radius)
    assert [c.link for c in items] == list(caps.links) and items[-1].radius == caps.radius[-1]
    assert np.array_equal(items[0].a, caps.a[0]) and isinstance(items[0].joint, int)


def test_capsules_enclose_every_vertex_and_ball(robot):
    caps = arm_capsules(robot)
    for link, (joint, pts, balls) in link_points(robot).items():
        k = caps.links.index(link)
        assert caps.joint[k] == joint
        d = np.linalg.norm(pts - segment_points(caps.a[k], caps.b[k], pts), axis=1) + balls
        assert d.max() <= caps.radius[k] + 1e-12, link
        assert d.max() >= caps.radius[k] - 1e-9, link  # tight: some point touches the surface


def test_panda_meshes_are_loaded_from_files(panda):
    geom = collision_model(panda)
    meshes = [o for o in geom.geometryObjects if o.meshPath.endswith(".stl")]
    assert len(meshes) == 9  # link0..link7 and the hand
    pts = link_points(panda)
    assert all(len(pts[o.name[:-2]][1]) >= 100 for o in meshes)


def test_capsules_enclose_the_meshes_at_random_poses(panda):
    """Posed in the world, every collision vertex lies in its link's capsule (frames right)."""
    caps = arm_capsules(panda)
    model, data = panda.model, panda.model.createData()
    geom = collision_model(panda)
    import trimesh

    rng = np.random.default_rng(3)
    for _ in range(3):
        q = rng.uniform(panda.q_lower, panda.q_upper)
        pin.forwardKinematics(model, data, q)
        gdata = geom.createData()
        pin.updateGeometryPlacements(model, data, geom, gdata, q)
        A, B = caps.world(data)
        for g, obj in enumerate(geom.geometryObjects):
            if not obj.meshPath.endswith(".stl"):
                continue
            v = np.asarray(trimesh.load(obj.meshPath, force="mesh").vertices)
            M = gdata.oMg[g]
            w = v @ M.rotation.T + M.translation
            k = caps.links.index(model.frames[obj.parentFrame].name)
            d = np.linalg.norm(w - segment_points(A[k], B[k], w), axis=1)
            assert d.max() <= caps.radius[k] + 1e-9


def test_sphere_capsule_distance_hand_case(panda):
    caps = arm_capsules(panda)
    model, data = panda.model, panda.model.createData()
    q = panda.q_home
    pin.forwardKinematics(model, data, q)
    A, B = caps.world(data)
    k = caps.links.index("panda_link4")
    mid = 0.5 * (A[k] + B[k])
    axis = (B[k] - A[k]) / np.linalg.norm(B[k] - A[k])
    side = np.cross(axis, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    centre = mid + side * (caps.radius[k] + 0.05 + 0.1)
    d, n, w = sphere_capsule_distance(model, caps, q, centre, 0.05)
    assert d[k] == pytest.approx(0.1, abs=1e-12)
    assert np.allclose(n[k], side) and np.allclose(w[k], mid + side * caps.radius[k])
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    # the witness is on each capsule's surface, the sphere's nearest point d away from it along n
    assert np.allclose(np.linalg.norm(w - segment_points(A, B, w), axis=1), caps.radius)
    assert np.allclose(np.linalg.norm(centre - w, axis=1) - 0.05, d)
    # beyond an end point: the distance is to the end cap
    centre2 = B[k] + axis * (caps.radius[k] + 0.2)
    assert sphere_capsule_distance(model, caps, q, centre2, 0.1)[0][k] == pytest.approx(0.1, abs=1e-12)


@pytest.mark.parametrize("bad", [(np.nan, 0, 0), (0, 0)])
def test_sphere_capsule_distance_bad_input(panda, bad):
    with pytest.raises(ValueError, match="sphere_center"):
        sphere_capsule_distance(panda.model, arm_capsules(panda), panda.q_home, bad, 0.1)
    with pytest.raises(ValueError, match="radius"):
        sphere_capsule_distance(panda.model, arm_capsules(panda), panda.q_home, (1, 0, 0), -0.1)


def _mesh_distance_trimesh(panda, q, link, centre):
    """Independent check: trimesh's closest point on the link's collision mesh (link frame)."""
    import trimesh

    model, data = panda.model, panda.model.createData()
    geom = collision_model(panda)
    gdata = geom.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, geom, gdata, q)
    g = next(i for i, o in enumerate(geom.geometryObjects) if model.frames[o.parentFrame].name == link)
    M = gdata.oMg[g]
    mesh = trimesh.load(geom.geometryObjects[g].meshPath, force="mesh")
    local = M.rotation.T @ (np.asarray(centre) - M.translation)
    _, dist, _ = trimesh.proximity.closest_point(mesh, local[None, :])
    return float(dist[0])


def test_clearance_hand_case_against_trimesh(panda):
    """A sphere 6 cm beside link 6: coal's mesh distance = trimesh's closest-point distance − r."""
    caps = arm_capsules(panda)
    q = panda.q_home
    data = panda.model.createData()
    pin.forwardKinematics(panda.model, data, q)
    A, B = caps.world(data)
    k = caps.links.index("panda_link6")
    centre = 0.5 * (A[k] + B[k]) + np.array([0.0, 0.0, 1.0]) * (caps.radius[k] + 0.06)
    r = 0.04
    res = clearance(panda, q[None, :], [Sphere(tuple(centre), r)], [0.0])
    expected = _mesh_distance_trimesh(panda, q, res.link, centre) - r
    assert res.link in ("panda_link6", "panda_link5", "panda_link7")
    assert res.value == pytest.approx(expected, abs=1e-6)
    lb = sphere_capsule_distance(panda.model, caps, q, centre, r)[0].min()
    assert lb <= res.value and res.value - lb < 0.12  # capsules enclose: a lower bound, not a loose one


def test_clearance_static_and_moving_sphere_and_pruning_exact(panda):
    rng = np.random.default_rng(0)
    n = 40
    T = np.linspace(0.0, 2.0, n)
    Q = panda.q_home + 0.2 * np.sin(np.outer(T, rng.uniform(0.5, 2.0, panda.nv)))
    static = Sphere((0.45, 0.25, 0.45), 0.05)
    moving = Sphere((0.3, -0.5, 0.3), 0.05, (0.0, 0.2, 0.05))
    res = clearance(panda, Q, [static, moving], T)
    # brute force: coal at every sample and pair
    import coal

    model, geom = panda.model, collision_model(panda)
    data, gdata = model.createData(), geom.createData()
    best = math.inf
    for i in range(n):
        pin.updateGeometryPlacements(model, data, geom, gdata, Q[i])
        for s in (static, moving):
            for g, obj in enumerate(geom.geometryObjects):
                M = gdata.oMg[g]
                d = coal.distance(obj.geometry, coal.Transform3s(M.rotation, M.translation), coal.Sphere(s.radius),
                                  coal.Transform3s(np.eye(3), s.center_at(T[i])), coal.DistanceRequest(),
                                  coal.DistanceResult())
                best = min(best, d)
        # the capsule bound holds at every sample
        caps = arm_capsules(panda)
        for s in (static, moving):
            lb = sphere_capsule_distance(model, caps, Q[i], s.center_at(T[i]), s.radius)[0].min()
            assert lb <= min_obstacle_clearance(panda, Q[i:i + 1], [s], T[i:i + 1]) + 1e-12
    assert res.value == pytest.approx(best, abs=1e-12)
    assert res.coal_calls < n * 2 * len(geom.geometryObjects)
    # the moving sphere counts where it is at each time, not at t = 0
    at_end = Sphere(tuple(moving.center_at(T[-1])), moving.radius)
    assert min_obstacle_clearance(panda, Q[-1:], [moving], T[-1:]) == pytest.approx(
        min_obstacle_clearance(panda, Q[-1:], [at_end], [0.0]), abs=1e-12)
    assert min_obstacle_clearance(panda, Q[-1:], [moving], T[-1:]) != pytest.approx(
        min_obstacle_clearance(panda, Q[-1:], [moving], [0.0]), abs=1e-6)


def test_clearance_no_obstacles_and_bad_input(panda):
    q = panda.q_home[None, :]
    assert min_obstacle_clearance(panda, q, [], [0.0]) == math.inf
    with pytest.raises(ValueError, match="q_trajectory"):
        clearance(panda, np.zeros((2, 3)), [Sphere((1, 0, 0), 0.1)], [0, 1])
    with pytest.raises(ValueError, match="times"):
        clearance(panda, q, [Sphere((1, 0, 0), 0.1)], [0, 1])
    with pytest.raises(ValueError, match="finite"):
        clearance(panda, q * np.nan, [Sphere((1, 0, 0), 0.1)], [0.0])
