"""The robot registry: one :class:`RobotSpec` per arm; ``ROBOTS`` is derived from it.

A new robot is one entry of :data:`SPECS` (its URDF source, end-effector frame, and optionally its
arm joints and home pose); ``robots.loading`` builds the Pinocchio model (robots.arms), and n = nv
comes from it. ``arm_joints=None``: every non-fixed joint on the chain to the end effector (the
others locked); ``q_home=None``: the URDF zero moved inside the limits (robots.arms.default_pose).

Beyond the paper's two arms and the UR5, every fixed-base serial arm of the example-robot-data
wheel with ≥ 3 DOF is an entry (issue 15): ur3, ur10 (the UR5's home pose), kinova (Kinova Jaco 2
j2s6s200: joints 1, 4, 6 continuous, nq = 9, nv = 6), xarm7, z1 (the gripper joint locked), so100,
so101 (the jaw locked), talos-arm (TALOS's left arm; its zero is near-singular, σ_min(J) = 0.005
m/rad, so its home is (0.3, 0.3, −1.2, 0, 0, 0), σ_min 0.046) and finger-edu (a 3-DOF finger of
the TriFinger; its zero is a straight, singular finger, so its home is (0, 0.6, −1.2), σ_min 0.078).
``python -m app --headless --robot list`` prints them with their URDF paths.

End effector and home pose (choices documented here):
  * Panda: the hand TCP ``panda_hand_tcp`` (0.1034 m along the hand's z axis, between the
    fingertips; added as a Pinocchio frame if a URDF lacks it). The finger joints are locked
    closed (0) with ``pinocchio.buildReducedModel``. Home: Franka's ready pose.
  * Rizon 4: the ``flange``. Home: the manufacturer's ROS 2 home pose.
  * UR5: ``tool0``, the flange frame that coincides with the UR controller's all-zeros TCP.
    Home q = (0, −π/2, π/2, −π/2, −π/2, 0): upper arm vertical, forearm horizontal (elbow at
    90°, far from the elbow singularity q₃ = 0), the tool pointing straight down, the wrist
    centre 0.49 m from the base axis (far from the shoulder singularity) and q₅ = −π/2 (far from
    the wrist singularity q₅ = 0). The TCP is at (0.487, 0.109, 0.432) m, σ_min(J) = 0.30 m/rad
    (the Panda's home: 0.28, the Rizon's: 0.26).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_PANDA_TCP_OFFSET = 0.1034  # m along panda_hand z: Franka's documented flange-to-TCP distance (107 mm is link8)


@dataclass(frozen=True)
class RobotSpec:
    """What load_robot needs to know about one robot (one entry of SPECS per name)."""

    name: str
    arm_joints: tuple[str, ...] | None  # the arm joints, root to tip (n = nv); None → the chain to ee_frame
    ee_frame: str
    q_home: tuple[float, ...] | None  # the start pose (nv joint coordinates); None → robots.arms.default_pose
    offline_base: str  # "example-robot-data" (the wheel's share dir), "robots/urdf" (ours) or "file" (a path)
    offline_urdf: str  # the URDF's path below offline_base (offline_base="file": the path itself)
    description: str | None = None  # robot_descriptions module name; None → offline only
    cache_dir_name: str | None = None  # its repository's directory in the robot_descriptions cache
    needs_xacro: bool = False  # the online description is a xacro file (needs the xacrodoc package)
    locked_value: float = 0.0  # value of every non-arm joint (Panda fingers: 0 = closed)
    tcp_parent: str | None = None  # if ee_frame is missing from a URDF: add it on this frame …
    tcp_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # … at this offset [m] (parent's axes)
    paper: bool = False  # one of the two arms of the paper's §5
    locked: tuple[tuple[str, float], ...] = ()  # (joint, value) of locked joints other than locked_value
    package_dirs: tuple[str, ...] = ()  # offline_base="file": where package:// URIs resolve (besides defaults)
    note: str = ""  # why the home pose is what it is (``--robot list``)

    @property
    def n(self) -> int | None:
        """Number of arm joints if the spec lists them (None: the chain's, known once loaded)."""
        return None if self.arm_joints is None else len(self.arm_joints)


SPECS: dict[str, RobotSpec] = {
    "panda": RobotSpec(
        name="panda",
        arm_joints=tuple(f"panda_joint{i}" for i in range(1, 8)),
        ee_frame="panda_hand_tcp",
        q_home=(0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4),
        offline_base="example-robot-data",
        offline_urdf="robots/panda_description/urdf/panda.urdf",
        description="panda_description",
        cache_dir_name="example-robot-data",
        tcp_parent="panda_hand",
        tcp_offset=(0.0, 0.0, _PANDA_TCP_OFFSET),
        paper=True,
    ),
    "rizon4": RobotSpec(
        name="rizon4",
        arm_joints=tuple(f"joint{i}" for i in range(1, 8)),
        ee_frame="flange",
        q_home=(0.0, -0.698, 0.0, 1.571, 0.0, 0.698, 0.0),  # the manufacturer's ROS 2 home pose
        offline_base="robots/urdf",
        offline_urdf="rizon4.urdf",
        description="rizon4_description",
        cache_dir_name="flexiv_description",
        needs_xacro=True,
        paper=True,
    ),
    "ur5": RobotSpec(
        name="ur5",
        arm_joints=("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                    "wrist_2_joint", "wrist_3_joint"),
        ee_frame="tool0",
        q_home=(0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0),  # see the module docstring
        offline_base="example-robot-data",
        offline_urdf="robots/ur_description/urdf/ur5_robot.urdf",
    ),
}
_UR_HOME = (0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0)  # the UR5's home (module docstring)


def _erd(name: str, urdf: str, ee: str, q_home: tuple[float, ...] | None = None, note: str = "") -> RobotSpec:
    """A fixed-base arm of the example-robot-data wheel: arm joints = the chain to ``ee``, others locked at 0."""
    return RobotSpec(name=name, arm_joints=None, ee_frame=ee, q_home=q_home, offline_base="example-robot-data",
                     offline_urdf="robots/" + urdf, note=note or ("URDF zero, inside limits" if q_home
                                                                  is None else ""))


# the other fixed-base serial arms of example-robot-data with ≥ 3 DOF (issue 15; docs/ROBOTS.md)
SPECS.update({s.name: s for s in (
    _erd("ur3", "ur_description/urdf/ur3_robot.urdf", "tool0", _UR_HOME, "the UR5's home"),
    _erd("ur10", "ur_description/urdf/ur10_robot.urdf", "tool0", _UR_HOME, "the UR5's home"),
    _erd("kinova", "kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
    _erd("xarm7", "xarm_description/urdf/xarm7.urdf", "link_eef"),
    _erd("z1", "z1_description/urdf/z1.urdf", "gripperStator"),
    _erd("so100", "so_arm_description/urdf/so100.urdf", "gripper"),
    _erd("so101", "so_arm_description/urdf/so101.urdf", "gripper_frame_link"),
    _erd("talos-arm", "talos_data/robots/talos_left_arm.urdf", "gripper_left_base_link",
         (0.3, 0.3, -1.2, 0.0, 0.0, 0.0), "chosen: its zero is near-singular"),
    _erd("finger-edu", "finger_edu_description/robots/finger_edu.urdf", "finger_tip_link", (0.0, 0.6, -1.2),
         "chosen: its zero is singular"),
)})
ROBOTS: tuple[str, ...] = tuple(SPECS)
PAPER_ROBOTS: tuple[str, ...] = tuple(n for n, s in SPECS.items() if s.paper)

__all__ = ["PAPER_ROBOTS", "ROBOTS", "SPECS", "RobotSpec"]
