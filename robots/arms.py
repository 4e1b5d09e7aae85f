"""Any fixed-base serial arm from a URDF: its chain, its joints, its start pose (issue 15, ours).

An arm is the chain of joints from the URDF's root to an end-effector frame. ``robots.loading``
builds one from a :class:`robots.specs.RobotSpec` (the shipped arms) or from ``--urdf FILE
--ee-frame NAME`` (:func:`robots.loading.load_arm`) with the functions here:

* :func:`read_urdf` parses the file (a parse error names the file and the XML line) and refuses a
  floating or planar joint (a mobile base is not a fixed-base arm).
* :func:`chain_joints`: the arm joints default to every non-fixed joint on the chain root → the
  end-effector frame; every other joint is locked (``pinocchio.buildReducedModel``) at its
  ``locked`` value (default 0), as the Panda's fingers are.
* Joint kinds: ``revolute`` and ``prismatic`` (nq = nv = 1, position limits from the URDF) and
  ``continuous`` (Pinocchio's unbounded revolute joint: nq = 2 (cos θ, sin θ), nv = 1, no
  position limit). Other joints (spherical, planar, floating) on the chain are refused.

Coordinates. The TVQP lives in velocity space (x = q̇ ∈ ℝ^nv). The lab's "joint angles" ``q`` are
nv-vectors too: for a revolute or prismatic joint its position, for a continuous joint its angle θ
(unwrapped: the integral of its applied velocity from θ₀). :func:`configuration` maps them to
Pinocchio's configuration (nq; (cos θ, sin θ) for a continuous joint); for an arm with nq = nv the
two are the same vector. The limits of a continuous joint are (−∞, +∞) in this nv-space, which
turns eq. (27)'s smoothing off for it (see ``robots.kinematic_qp.smoothing_zones``): it gets the
velocity bound ±q̇_max only.

Default start pose (:func:`default_pose`): the URDF's zero, moved inside the limits: each limited
joint's 0 is clipped to [q⁻ + m, q⁺ − m], m = ``DEFAULT_POSE_MARGIN`` · (q⁺ − q⁻); a continuous
joint starts at θ = 0.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

JOINT_KINDS = ("revolute", "prismatic", "continuous")
MIN_DOF = 3  # the position task J q̇ = ẇ has 3 rows
DEFAULT_POSE_MARGIN = 0.1  # share of a joint's range between the default start and its nearer limit
_NO_LIMIT = 1e10  # |limit| at or above this (Pinocchio's "no limit" is ±max float) counts as none


@dataclass(frozen=True)
class ArmJoint:
    """One arm joint: its kind, its place in q (configuration) and in q̇ (velocity), its limits."""

    name: str
    kind: str  # one of JOINT_KINDS
    idx_q: int
    nq: int
    idx_v: int
    lower: float  # position limit [rad or m]; −inf for a continuous joint
    upper: float  # +inf for a continuous joint
    velocity: float  # the URDF's <limit velocity> [rad/s or m/s]; inf if none

    @property
    def limited(self) -> bool:
        return math.isfinite(self.lower) and math.isfinite(self.upper)


def joint_kind(jmodel) -> str | None:
    """revolute / prismatic / continuous for a supported Pinocchio joint model, else None."""
    name = jmodel.shortname()
    if jmodel.nv != 1:
        return None
    if jmodel.nq == 2 and ("RUB" in name or "RevoluteUnbounded" in name):
        return "continuous"
    if jmodel.nq == 1 and ("JointModelR" in name or "Revolute" in name):
        return "revolute"
    if jmodel.nq == 1 and ("JointModelP" in name or "Prismatic" in name):
        return "prismatic"
    return None


def read_urdf(path: str) -> pin.Model:
    """The full Pinocchio model of URDF ``path`` (fixed base). ValueError naming the file and the problem."""
    if not os.path.isfile(path):
        raise ValueError(f"urdf: no such file {path!r}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ValueError(f"urdf {path}: not valid XML ({exc})") from None
    if root.tag != "robot":
        raise ValueError(f"urdf {path}: the root element is <{root.tag}>, expected <robot>")
    for el in root.iter("joint"):
        if el.get("type") in ("floating", "planar"):
            raise ValueError(f"urdf {path}: joint {el.get('name')!r} is {el.get('type')}: a floating or planar "
                             f"base is not a fixed-base arm (only revolute, prismatic, continuous and fixed joints)")
    try:
        model = pin.buildModelFromUrdf(path)
    except (ValueError, RuntimeError) as exc:
        raise ValueError(f"urdf {path}: Pinocchio cannot build a model from it ({exc})") from None
    for j in range(1, model.njoints):
        short = model.joints[j].shortname()
        if "FreeFlyer" in short or "Planar" in short:
            raise ValueError(f"urdf {path}: joint {model.names[j]!r} is a {short}: a floating or planar base "
                             f"is not a fixed-base arm")
    return model


def frame_names(model: pin.Model) -> list[str]:
    """The names of the frames an end effector can be (bodies, fixed joints, operational frames)."""
    kinds = (pin.FrameType.BODY, pin.FrameType.FIXED_JOINT, pin.FrameType.OP_FRAME, pin.FrameType.JOINT)
    return [f.name for f in model.frames if f.type in kinds and f.name != "universe"]


def check_frame(model: pin.Model, frame: str, path: str) -> int:
    """The id of frame ``frame``; ValueError listing the frames that exist."""
    if not model.existFrame(frame):
        names = frame_names(model)
        raise ValueError(f"ee_frame {frame!r} is not a frame of {path}; its frames: {', '.join(names)}")
    return frame_id(model, frame)


def frame_id(model: pin.Model, frame: str) -> int:
    """The id of frame ``frame`` (a body frame first where a fixed joint shares its name, as in the Z1's)."""
    ids = [i for i, f in enumerate(model.frames) if f.name == frame]
    bodies = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
    return (bodies or ids)[0]


def default_ee_frame(path: str) -> str:
    """A URDF's likely end effector: the last link frame of its longest chain (the lab's upload default)."""
    model = read_urdf(path)
    bodies = [i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY]
    if not bodies:
        raise ValueError(f"urdf {path}: no links")
    depth = {i: len(model.supports[model.frames[i].parentJoint]) for i in bodies}
    return model.frames[max(bodies, key=lambda i: (depth[i], i))].name


def chain_joints(model: pin.Model, frame_id: int) -> list[str]:
    """Every non-fixed joint on the chain root → frame ``frame_id``, root first."""
    parent = model.frames[frame_id].parentJoint
    return [model.names[j] for j in model.supports[parent] if j > 0]


def arm_joints_of(model: pin.Model, frame_id: int, requested: tuple[str, ...] | None, path: str) -> list[str]:
    """The arm joints: ``requested`` (checked: each exists, moves the frame, root-to-tip order) or the chain."""
    chain = chain_joints(model, frame_id)
    if requested is None:
        joints = chain
    else:
        joints = list(requested)
        for name in joints:
            if not model.existJointName(name):
                movable = [model.names[j] for j in range(1, model.njoints)]
                raise ValueError(f"arm_joints: {path} has no joint {name!r}; its joints: {', '.join(movable)}")
            if name not in chain:
                raise ValueError(f"arm_joints: joint {name!r} does not move the end-effector frame "
                                 f"{model.frames[frame_id].name!r} (its chain: {', '.join(chain)})")
        order = [n for n in chain if n in joints]
        if len(set(joints)) != len(joints) or order != joints:
            raise ValueError(f"arm_joints: list each joint once, root to tip: {', '.join(order)}")
    for name in joints:
        jm = model.joints[model.getJointId(name)]
        if joint_kind(jm) is None:
            raise ValueError(f"urdf {path}: arm joint {name!r} is a {jm.shortname()} (nq = {jm.nq}, nv = {jm.nv}); "
                             f"supported: {', '.join(JOINT_KINDS)}")
    if len(joints) < MIN_DOF:
        raise ValueError(f"urdf {path}: the chain to {model.frames[frame_id].name!r} has {len(joints)} DOF "
                         f"({', '.join(joints) or 'none'}); the position task needs at least {MIN_DOF}")
    return joints


def reduce(full: pin.Model, arm: list[str], locked: dict[str, float], default: float, path: str) -> pin.Model:
    """The model of the arm joints only: every other joint locked at ``locked[name]`` (else ``default``)."""
    unknown = sorted(set(locked) - {full.names[j] for j in range(1, full.njoints)})
    if unknown:
        raise ValueError(f"locked: {path} has no joint(s) {unknown}")
    clash = sorted(set(locked) & set(arm))
    if clash:
        raise ValueError(f"locked: joint(s) {clash} are arm joints; lock only the others")
    ids = [j for j in range(1, full.njoints) if full.names[j] not in arm]
    if not ids:
        return full
    q_ref = pin.neutral(full)
    for j in ids:
        jm = full.joints[j]
        value = float(locked.get(full.names[j], default))
        if joint_kind(jm) == "continuous":
            q_ref[jm.idx_q:jm.idx_q + 2] = (math.cos(value), math.sin(value))
        elif jm.nq == 1:
            q_ref[jm.idx_q] = value
        # other joints (e.g. a spherical joint off the chain) stay at their neutral configuration
    try:
        return pin.buildReducedModel(full, ids, q_ref)
    except ValueError as exc:
        if "Several frames" not in str(exc):
            raise
    # a locked joint named like a link (the SO-100's "gripper"): Pinocchio cannot tell the two frames
    # apart while it reduces, so reduce a copy whose locked joints are renamed "<name>__locked"
    renamed = _renamed_model(path, {full.names[j] for j in ids})
    return pin.buildReducedModel(renamed, [renamed.getJointId(full.names[j] + "__locked") for j in ids], q_ref)


def _renamed_model(path: str, joints: set[str]) -> pin.Model:
    """The model of URDF ``path`` with the named joints renamed ``<name>__locked`` (same joint order)."""
    tree = ET.parse(path)
    for j in tree.getroot().iter("joint"):
        if j.get("name") in joints:
            j.set("name", j.get("name", "") + "__locked")
    for tag in ("mimic",):
        for m in tree.getroot().iter(tag):
            if m.get("joint") in joints:
                m.set("joint", m.get("joint", "") + "__locked")
    return pin.buildModelFromXML(ET.tostring(tree.getroot(), encoding="unicode"))


def arm_joint_table(model: pin.Model) -> list[ArmJoint]:
    """The ArmJoint of every joint of a (reduced) arm model, in the model's order."""
    out = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        kind = joint_kind(jm)
        assert kind is not None  # arm_joints_of checked it
        if kind == "continuous":
            lo, hi = -math.inf, math.inf
        else:
            lo, hi = float(model.lowerPositionLimit[jm.idx_q]), float(model.upperPositionLimit[jm.idx_q])
            if not (abs(lo) < _NO_LIMIT and abs(hi) < _NO_LIMIT and lo < hi):
                lo, hi = -math.inf, math.inf
        v = float(model.velocityLimit[jm.idx_v])
        out.append(ArmJoint(model.names[j], kind, jm.idx_q, jm.nq, jm.idx_v, lo, hi,
                            v if 0 < v < _NO_LIMIT else math.inf))
    return out


def default_pose(joints: list[ArmJoint]) -> np.ndarray:
    """The URDF zero moved inside the limits (see the module docstring), (nv,)."""
    q = np.zeros(len(joints))
    for i, jt in enumerate(joints):
        if jt.limited:
            m = DEFAULT_POSE_MARGIN * (jt.upper - jt.lower)
            q[i] = min(max(0.0, jt.lower + m), jt.upper - m)
    return q


def configuration(model: pin.Model, joints: list[ArmJoint], angles: np.ndarray, out: np.ndarray | None = None):
    """Pinocchio's configuration (nq) of the nv joint coordinates ``angles`` (see the module docstring)."""
    q = np.empty(model.nq) if out is None else out
    for i, jt in enumerate(joints):
        if jt.kind == "continuous":
            q[jt.idx_q], q[jt.idx_q + 1] = math.cos(angles[i]), math.sin(angles[i])
        else:
            q[jt.idx_q] = angles[i]
    return q


def position_sigma_min(model: pin.Model, frame_id: int, q: np.ndarray) -> float:
    """σ_min of the 3×nv position Jacobian of the frame (LOCAL_WORLD_ALIGNED) at configuration q."""
    data = model.createData()
    J = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    return float(np.linalg.svd(J, compute_uv=False)[-1])


# (alike waypoints.read_waypoints' cell loop by shape: each names its own place in its message: item i / row, column)
def parse_floats(text: str, what: str) -> list[float]:
    """``"v1,v2,…"`` → floats; ValueError naming ``what`` and the bad item."""
    out = []
    for i, item in enumerate(text.split(",")):
        try:
            v = float(item)
        except ValueError:
            raise ValueError(f"{what}: item {i + 1} ({item.strip()!r}) is not a number; expected v1,v2,…") from None
        if not math.isfinite(v):
            raise ValueError(f"{what}: item {i + 1} ({item.strip()!r}) is not finite")
        out.append(v)
    return out


def parse_locked(text: str | None) -> dict[str, float]:
    """``"name=value,name=value"`` → {name: value}; ValueError naming the bad item."""
    out: dict[str, float] = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"locked: expected name=value, got {item.strip()!r}")
        out[name.strip()] = parse_floats(value, f"locked {name.strip()}")[0]
    return out


def split_names(text: str | None) -> tuple[str, ...] | None:
    """``"a,b,c"`` → ("a", "b", "c"); None or "" → None."""
    if text is None or not text.strip():
        return None
    return tuple(s.strip() for s in text.split(",") if s.strip())
