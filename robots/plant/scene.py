"""The MuJoCo model of an arm (ours, NOT in the paper): the same URDF as the Pinocchio model, plus servos.

``build_scene(robot, ...)`` reads the URDF with ``mujoco.MjSpec.from_file`` and adds in code what
a URDF does not carry:

* meshes: each ``<mesh filename>`` (``package://`` or relative) is resolved like robots.loading does
  (the package dirs, the URDF's folder and its parents) and given to MuJoCo by absolute path;
  ``compiler.fusestatic = False`` (the TCP and the hand stay bodies); MuJoCo's URDF reader drops
  the visuals (the DAE files), the collision meshes (STL) load. A mesh MuJoCo cannot read (a
  missing file, an unsupported format, a file its compiler rejects) is replaced by a sphere primitive
  (radius ``FALLBACK_RADIUS``) with a warning naming the file (``Scene.warnings``).
* locked joints (robots.loading: every joint that is not an arm joint) are removed from the model
  and their child body is moved to the locked value: they stay locked, exactly.
* inertias: a URDF link without ``<inertial>`` on the arm's chain is refused (ValueError naming
  the link); MuJoCo's own inference from the geometry is not used (it would invent the dynamics).
* servos (per arm joint i): ``force = kp_i (q_cmd,i − q_i) + kv_i (u_i − q̇_i) + g_i(q)``: a position
  actuator on the integrated command, a velocity actuator on the command (the feed-forward) and
  MuJoCo's gravity compensation routed through the actuators (``body.gravcomp = 1``,
  ``joint.actgravcomp``). The joint's total actuator force is clamped to the URDF's effort limit
  (``joint.actfrcrange``, which MuJoCo's URDF reader fills from ``<limit effort>``). Gains from the
  inertias (one rule for every arm): kp_i = M_ii ω², kv_i = 2 ζ M_ii ω with M_ii the joint-space
  inertia diagonal (plus armature) at the start pose, ω = 2π·servo_frequency, ζ = SERVO_DAMPING.
* integrator ``implicitfast`` (the URDF's zero armature and the velocity servo are stiff for the
  explicit Euler; implicitfast integrates the damping and the velocity gains implicitly).
* obstacles (robots.obstacles): one body per sphere (a mocap body, moved each control step along
  c(t) = c₀ + v t); its geom collides with the arm's geoms.
* self-collision: the pairs disabled by the arm's SRDF where one ships next to the URDF
  (``../srdf/NAME.srdf``, or the one SRDF in ``../srdf``), else the adjacent links (the same rigid
  group, or one moving joint apart); and in both cases the pairs already in contact at the start
  pose (MoveIt's "Default" reason: meshes that overlap at rest are not a collision).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..robot import package_file

FALLBACK_RADIUS = 0.03  # m: the sphere that stands for a mesh MuJoCo cannot read
SERVO_DAMPING = 1.0  # ζ of the servo gains (critically damped)
MESH_FORMATS = (".stl", ".obj", ".msh")  # what MuJoCo reads


@dataclass
class Scene:
    """A compiled MuJoCo model of an arm and where its arm joints and obstacles live in it."""

    model: mujoco.MjModel
    qpos_adr: np.ndarray  # (n,) qpos address of each arm joint (robot.joint_names order)
    dof_adr: np.ndarray  # (n,) dof address
    act_pos: np.ndarray  # (n,) actuator index of the position servo
    act_vel: np.ndarray  # (n,) actuator index of the velocity feed-forward
    effort: np.ndarray  # (n,) URDF effort limit [N·m or N] (inf: none)
    kp: np.ndarray
    kv: np.ndarray
    obstacle_mocap: np.ndarray  # mocap index of each obstacle
    obstacle_geoms: frozenset[int]
    srdf: str | None  # the SRDF whose disabled pairs filter the self-collisions (None: adjacency)
    excluded_pairs: int
    warnings: list[str] = field(default_factory=list)


def _resolve(fname: str, dirs: tuple[str, ...], urdf_dir: str) -> str | None:
    """A mesh URI as a file path (package://pkg/rest → <dir>/pkg/rest or <dir>/rest), or None."""
    if fname.startswith("package://"):
        found = package_file(fname, dirs)
        return os.path.abspath(found) if found is not None else None
    if fname.startswith("file://"):
        fname = fname[len("file://"):]
    cand = fname if os.path.isabs(fname) else os.path.join(urdf_dir, fname)
    return os.path.abspath(cand) if os.path.isfile(cand) else None


def find_srdf(urdf_path: str) -> str | None:
    """The SRDF shipped with a URDF: ``../srdf/STEM.srdf`` (example-robot-data's layout) or ``STEM.srdf``
    beside it."""
    here = os.path.dirname(os.path.abspath(urdf_path))
    stem = os.path.splitext(os.path.basename(urdf_path))[0]
    for cand in (os.path.join(here, "..", "srdf", stem + ".srdf"), os.path.join(here, stem + ".srdf")):
        if os.path.isfile(cand):
            return os.path.abspath(cand)
    srdf_dir = os.path.join(here, "..", "srdf")  # e.g. talos_left_arm.urdf beside the whole robot's talos.srdf
    found = sorted(f for f in os.listdir(srdf_dir) if f.endswith(".srdf")) if os.path.isdir(srdf_dir) else []
    return os.path.abspath(os.path.join(srdf_dir, found[0])) if len(found) == 1 else None


def srdf_disabled_pairs(path: str) -> list[tuple[str, str]]:
    """The ``<disable_collisions link1 link2>`` pairs of an SRDF."""
    root = ET.parse(path).getroot()
    return [(e.get("link1", ""), e.get("link2", "")) for e in root.iter("disable_collisions")]


def _links_without_inertia(urdf_path: str) -> set[str]:
    root = ET.parse(urdf_path).getroot()
    return {link.get("name", "") for link in root.iter("link") if link.find("inertial") is None}


def _move_body(body, jtype, axis, pos, value: float) -> None:
    """Fold a locked joint at ``value`` into its child body's frame (the joint is then deleted)."""
    quat = np.array(body.quat, dtype=float)
    bpos = np.array(body.pos, dtype=float)
    flat = np.zeros(9)
    mujoco.mju_quat2Mat(flat, quat)
    rot = flat.reshape(3, 3)
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    c = np.asarray(pos, dtype=float)
    if jtype == mujoco.mjtJoint.mjJNT_SLIDE:
        body.pos = bpos + rot @ (a * value)
        return
    dq = np.zeros(4)
    mujoco.mju_axisAngle2Quat(dq, a, value)
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, dq)
    # T_body · Trans(c) · Rot(a, v) · Trans(−c): the rotation about the joint's anchor c
    body.pos = bpos + rot @ (c - r.reshape(3, 3) @ c)
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, quat, dq)
    body.quat = out


def build_scene(robot, obstacles=(), servo_frequency: float = 20.0, timestep: float = 1e-4,
                q0: np.ndarray | None = None) -> Scene:
    """The MuJoCo model of ``robot`` (a robots.loading.Robot) with servos and ``obstacles`` (Spheres)."""
    urdf = robot.urdf_path
    spec = mujoco.MjSpec.from_file(urdf)
    spec.compiler.fusestatic = False
    spec.compiler.discardvisual = True
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.timestep = float(timestep)
    warnings: list[str] = []
    n = len(robot.joint_names)
    for jn in robot.joint_names:
        if spec.joint(jn) is None:
            raise ValueError(f"plant mujoco: MuJoCo's reading of {urdf} has no joint {jn!r}")
    moving = set()
    for jn in robot.joint_names:
        moving |= {b.name for b in _subtree(spec.joint(jn).parent)}
    bare_moving = sorted(b for b in _links_without_inertia(urdf) if b in moving
                         and spec.body(b) is not None and any(True for _ in spec.body(b).geoms))
    if bare_moving:
        raise ValueError(f"plant mujoco: the URDF {urdf} has links without <inertial> on the moving arm "
                         f"({', '.join(bare_moving)}): a physics plant needs each link's mass and inertia; "
                         f"add them or use plant kinematic")
    # meshes: absolute paths; a file MuJoCo cannot read → a sphere
    dirs = tuple(robot.package_dirs) + tuple(str(p) for p in _parents(os.path.dirname(urdf)))
    spec.meshdir = ""
    bad_meshes: dict[str, str] = {}
    for mesh in list(spec.meshes):
        path = _resolve(mesh.file, dirs, os.path.dirname(urdf))
        if path is None:
            bad_meshes[mesh.name] = f"{mesh.file} (not found)"
        elif not path.lower().endswith(MESH_FORMATS):
            bad_meshes[mesh.name] = f"{path} (MuJoCo reads {', '.join(MESH_FORMATS)})"
        else:
            mesh.file = path
    _replace_meshes(spec, bad_meshes, warnings)
    # locked joints: folded into their bodies at the locked value
    arm = set(robot.joint_names)
    locked_names = {j.name for j in spec.joints if j.name not in arm}
    for eq in list(spec.equalities):  # a URDF <mimic> of a locked joint: the joint goes, so does the mimic
        if eq.name1 in locked_names or eq.name2 in locked_names:
            spec.delete(eq)
    for j in list(spec.joints):
        if j.name not in arm:
            value = float(robot.locked.get(j.name, robot.locked_value))
            body = j.parent
            _move_body(body, j.type, j.axis, j.pos, value)
            spec.delete(j)
    # gravity compensation through the actuators (clamped with them to the effort limit)
    for b in spec.bodies:
        if b.name in moving:
            b.gravcomp = 1.0
    effort = np.empty(n)
    for i, jn in enumerate(robot.joint_names):
        j = spec.joint(jn)
        j.actgravcomp = True
        e = float(abs(j.actfrcrange[1])) if j.actfrcrange[1] > j.actfrcrange[0] else math.inf
        effort[i] = e if e > 0 else math.inf
        if math.isfinite(effort[i]):
            j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
            j.actfrcrange = [-effort[i], effort[i]]
        else:
            j.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
    # obstacles: mocap bodies with a sphere
    obstacle_names = []
    for k, s in enumerate(obstacles):
        b = spec.worldbody.add_body(name=f"obstacle{k}", mocap=True, pos=list(s.center))
        b.add_geom(name=f"obstacle{k}_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[s.radius, 0, 0],
                   rgba=[0.9, 0.3, 0.2, 0.6])
        obstacle_names.append(b.name)
    srdf = find_srdf(urdf)
    pairs = _excluded(spec, srdf)
    for a, b in pairs:
        spec.add_exclude(bodyname1=a, bodyname2=b)
    # servos, with provisional gains (set from the inertia once compiled)
    for jn in robot.joint_names:
        spec.add_actuator(name=f"{jn}_pos", target=jn, trntype=mujoco.mjtTrn.mjTRN_JOINT).set_to_position(kp=1.0)
    for jn in robot.joint_names:
        spec.add_actuator(name=f"{jn}_vel", target=jn, trntype=mujoco.mjtTrn.mjTRN_JOINT).set_to_velocity(kv=1.0)
    model = _compile(spec, warnings)
    qpos_adr = np.array([model.jnt_qposadr[model.joint(jn).id] for jn in robot.joint_names], dtype=np.int64)
    dof_adr = np.array([model.jnt_dofadr[model.joint(jn).id] for jn in robot.joint_names], dtype=np.int64)
    act_pos = np.array([model.actuator(f"{jn}_pos").id for jn in robot.joint_names], dtype=np.int64)
    act_vel = np.array([model.actuator(f"{jn}_vel").id for jn in robot.joint_names], dtype=np.int64)
    # the gains from the inertia at the start pose: kp = M_ii ω², kv = 2ζ M_ii ω
    data = mujoco.MjData(model)
    if q0 is not None:
        data.qpos[qpos_adr] = q0
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    mii = np.diag(M)[dof_adr]  # includes the armature
    omega = 2.0 * math.pi * float(servo_frequency)
    kp, kv = mii * omega ** 2, 2.0 * SERVO_DAMPING * mii * omega
    _set_gains(model, act_pos, act_vel, kp, kv)
    # pairs touching at the start pose: excluded too (then recompiled once)
    touching = sorted({tuple(sorted((model.body(model.geom_bodyid[c.geom1]).name,
                                     model.body(model.geom_bodyid[c.geom2]).name)))
                       for c in data.contact[:data.ncon] if c.dist <= 0.0})
    touching = [(a, b) for a, b in touching if not (a.startswith("obstacle") or b.startswith("obstacle"))]
    if touching:
        for a, b in touching:
            spec.add_exclude(bodyname1=a, bodyname2=b)
        model = _compile(spec, warnings)
        pairs = pairs + touching
        _set_gains(model, act_pos, act_vel, kp, kv)
    mocap = np.array([model.body_mocapid[model.body(b).id] for b in obstacle_names], dtype=np.int64)
    geoms = frozenset(int(model.geom(f"obstacle{k}_geom").id) for k in range(len(obstacle_names)))
    return Scene(model, qpos_adr, dof_adr, act_pos, act_vel, effort, kp, kv, mocap, geoms, srdf, len(pairs),
                 warnings)


def _set_gains(model, act_pos, act_vel, kp, kv) -> None:
    """Position servo: force = kp (ctrl − q); velocity servo: force = kv (ctrl − q̇) (MuJoCo's affine gains)."""
    for i in range(len(kp)):
        model.actuator_gainprm[act_pos[i], 0] = kp[i]
        model.actuator_biasprm[act_pos[i], 1] = -kp[i]
        model.actuator_gainprm[act_vel[i], 0] = kv[i]
        model.actuator_biasprm[act_vel[i], 2] = -kv[i]


def _parents(d: str) -> list[str]:
    out, p = [], os.path.abspath(d)
    for _ in range(4):
        out.append(p)
        p = os.path.dirname(p)
    return out


def _subtree(body) -> list:
    out, todo = [], [body]
    while todo:
        b = todo.pop()
        out.append(b)
        todo.extend(b.bodies)
    return out


def _replace_meshes(spec, bad: dict[str, str], warnings: list[str]) -> None:
    """Each geom of a mesh in ``bad`` becomes a sphere; the mesh is removed from the spec."""
    if not bad:
        return
    for g in list(spec.geoms):
        if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.meshname in bad:
            g.type = mujoco.mjtGeom.mjGEOM_SPHERE
            g.size = [FALLBACK_RADIUS, 0, 0]
            g.meshname = ""
    for mesh in list(spec.meshes):
        if mesh.name in bad:
            spec.delete(mesh)
    what = "; ".join(bad.values())
    warnings.append(f"plant mujoco: MuJoCo cannot read {len(bad)} mesh file(s): {what}; a sphere of radius "
                    f"{FALLBACK_RADIUS} m stands for each")


def _compile(spec, warnings: list[str]) -> mujoco.MjModel:
    """Compile; a mesh file the compiler rejects is named, replaced by a sphere, and the compile retried."""
    for _ in range(len(spec.meshes) + 1):
        try:
            return spec.compile()
        except ValueError as exc:
            msg = str(exc)
            culprit = next((m for m in spec.meshes if m.file and (m.file in msg or os.path.basename(m.file) in msg
                                                                  or f"'{m.name}'" in msg)), None)
            if culprit is None:
                raise ValueError(f"plant mujoco: MuJoCo cannot compile the arm: {msg}") from None
            _replace_meshes(spec, {culprit.name: f"{culprit.file} ({msg.strip().splitlines()[0]})"}, warnings)
    raise ValueError("plant mujoco: MuJoCo cannot compile the arm's meshes")


def _excluded(spec, srdf: str | None) -> list[tuple[str, str]]:
    """Body pairs whose contacts are not checked: the SRDF's disabled pairs, else the adjacent links."""
    names = {b.name for b in spec.bodies}
    if srdf is not None:
        return [(a, b) for a, b in srdf_disabled_pairs(srdf) if a in names and b in names and a != b]
    # adjacency: bodies rigidly attached (no joint between them) form a group; exclude within a group
    # and between a group and the groups one joint away
    group: dict[str, str] = {}
    for b in spec.bodies:
        if b.name == "world":
            continue
        p = b
        while p.parent is not None and p.parent.name != "world" and not any(True for _ in p.joints):
            p = p.parent
        group[b.name] = p.name
    parent_group = {}
    for g in set(group.values()):
        par = spec.body(g).parent
        parent_group[g] = group.get(par.name) if par is not None and par.name != "world" else None
    bodies = sorted(group)
    out = []
    for i, a in enumerate(bodies):
        for b in bodies[i + 1:]:
            ga, gb = group[a], group[b]
            if ga == gb or parent_group[ga] == gb or parent_group[gb] == ga:
                out.append((a, b))
    return out
