"""Load a robot arm by name into Pinocchio (kinematics) and yourdfpy (meshes for viser).

``load_robot("panda" | "rizon4", offline=None)`` returns a :class:`Robot`: a Pinocchio model of the
seven arm joints, its own joint and velocity limits from the URDF, the end-effector frame, a home
pose, and a lazily loaded ``yourdfpy.URDF`` whose meshes resolve (for ``viser.extras.ViserUrdf``).

Sources, in order (``robot.source`` says which one was used):

- online: robot_descriptions' ``panda_description`` / ``rizon4_description``. These modules
  git-clone from GitHub when imported, so the attempt runs in a child Python process, bounded by
  a timeout (``TVQP_ONLINE_TIMEOUT`` seconds, default :data:`DEFAULT_ONLINE_TIMEOUT`), with
  ``GIT_TERMINAL_PROMPT=0`` and git's low-speed abort, and its whole process group is killed on
  timeout. If the attempt fails, a clone directory the attempt created under the robot_descriptions
  cache (``ROBOT_DESCRIPTIONS_CACHE`` or ``~/.cache/robot_descriptions``) is removed, so no partial
  clone is left behind; a directory that existed before is left to robot_descriptions' own repair
  logic. A failure is remembered for the rest of the process (no second attempt). The Rizon 4
  description is a xacro file: without the ``xacrodoc`` package the online attempt is skipped
  before any clone.
- offline (``offline=True``, or ``offline=None`` with env ``TVQP_OFFLINE=1``; or after an online
  failure), the network is never touched:
    * panda: the Panda of the example-robot-data wheel (``cmeel.prefix/share/example-robot-data``),
      the same description robot_descriptions clones (a newer release of it).
    * rizon4: ``robots/urdf/rizon4.urdf``, written from the manufacturer's published figures (Flexiv's
      robot description, Apache-2.0, and its RDK), with primitive geometry (spheres and cylinders).

End effector (choice documented here): the Panda's hand TCP ``panda_hand_tcp`` (0.1034 m along
the hand's z axis, between the fingertips; added as a Pinocchio frame if a URDF lacks it), the
Rizon 4's ``flange``. The Panda's finger joints are locked closed (0) with
``pinocchio.buildReducedModel``, so ``nq == 7`` for both robots.
"""

from __future__ import annotations

import functools
import importlib.metadata
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

ROBOTS: tuple[str, ...] = ("panda", "rizon4")
DEFAULT_ONLINE_TIMEOUT = 60.0  # seconds for the whole online attempt (clone + xacro), child process
_URDF_DIR = Path(__file__).resolve().parent / "urdf"
_PANDA_TCP_OFFSET = 0.1034  # m along panda_hand z: Franka's documented flange-to-TCP distance (107 mm is link8)


@dataclass(frozen=True)
class RobotSpec:
    """What load_robot needs to know about one robot (one per name in ROBOTS)."""

    name: str
    description: str  # robot_descriptions module name
    cache_dir_name: str  # its repository's directory in the robot_descriptions cache
    needs_xacro: bool  # the online description is a xacro file (needs the xacrodoc package)
    arm_joints: tuple[str, ...]  # the 7 arm joints, in the order of q
    ee_frame: str
    q_home: tuple[float, ...]
    locked_value: float = 0.0  # value of every non-arm joint (Panda fingers: 0 = closed)


SPECS: dict[str, RobotSpec] = {
    "panda": RobotSpec(
        name="panda",
        description="panda_description",
        cache_dir_name="example-robot-data",
        needs_xacro=False,
        arm_joints=tuple(f"panda_joint{i}" for i in range(1, 8)),
        ee_frame="panda_hand_tcp",
        q_home=(0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4),
    ),
    "rizon4": RobotSpec(
        name="rizon4",
        description="rizon4_description",
        cache_dir_name="flexiv_description",
        needs_xacro=True,
        arm_joints=tuple(f"joint{i}" for i in range(1, 8)),
        ee_frame="flange",
        q_home=(0.0, -0.698, 0.0, 1.571, 0.0, 0.698, 0.0),  # the manufacturer's ROS 2 home pose
    ),
}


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
    """A 7-joint arm: Pinocchio model (arm joints only), limits, end effector and URDF for meshes."""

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
    _data: pin.Data = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._data = self.model.createData()

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    def new_data(self) -> pin.Data:
        return self.model.createData()

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise ValueError(f"q must have shape ({self.nq},), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError("q must be finite")
        return q

    def fk(self, q: np.ndarray) -> np.ndarray:
        """End-effector position p(q) in the base frame, shape (3,)."""
        q = self._check_q(q)
        pin.framesForwardKinematics(self.model, self._data, q)
        return self._data.oMf[self.ee_frame_id].translation.copy()

    def ee_pose(self, q: np.ndarray) -> pin.SE3:
        """End-effector pose (position and orientation) in the base frame."""
        q = self._check_q(q)
        pin.framesForwardKinematics(self.model, self._data, q)
        return pin.SE3(self._data.oMf[self.ee_frame_id])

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

    def urdf_cfg(self, q: np.ndarray) -> np.ndarray:
        """Map the 7 arm angles to yourdfpy's actuated-joint order (other joints at locked_value)."""
        q = self._check_q(q)
        index = {n: i for i, n in enumerate(self.joint_names)}
        return np.array(
            [q[index[n]] if n in index else self.locked_value for n in self.urdf.actuated_joint_names]
        )


def _package_handler(package_dirs: tuple[str, ...], urdf_path: str) -> Callable[[str], str]:
    """yourdfpy filename handler: package://pkg/rest → <dir>/pkg/rest or <dir>/rest, first that exists."""
    import yourdfpy

    def handler(fname: str) -> str:
        if fname.startswith("package://"):
            rest = fname[len("package://") :]
            tail = rest.split("/", 1)[1] if "/" in rest else rest
            for d in package_dirs:
                for cand in (os.path.join(d, rest), os.path.join(d, tail)):
                    if os.path.isfile(cand):
                        return cand
        return yourdfpy.filename_handler_magic(fname, dir=os.path.dirname(urdf_path))

    return handler


# ----------------------------------------------------------------------------------------------
# loading


def load_robot(name: str, offline: bool | None = None, timeout: float | None = None) -> Robot:
    """Load robot ``name`` (one of ROBOTS).

    offline: True → only the offline sources (no network); False → try robot_descriptions first;
        None → read env TVQP_OFFLINE ("1" → offline).
    timeout: bound in seconds on the online attempt; None → env TVQP_ONLINE_TIMEOUT or
        DEFAULT_ONLINE_TIMEOUT.
    """
    if name not in SPECS:
        raise ValueError(f"robot name must be one of {ROBOTS}, got {name!r}")
    spec = SPECS[name]
    if offline is None:
        offline = os.environ.get("TVQP_OFFLINE", "") == "1"
    if timeout is None:
        timeout = float(os.environ.get("TVQP_ONLINE_TIMEOUT", DEFAULT_ONLINE_TIMEOUT))
    if not timeout > 0:
        raise ValueError(f"timeout must be > 0 seconds, got {timeout}")

    source = None if offline else _online_source(spec, timeout)
    if source is not None:
        try:
            return _build(spec, source)
        except (RuntimeError, ValueError, OSError) as exc:  # an upstream URDF we cannot use as is
            _ONLINE_OK.pop(spec.description, None)
            _ONLINE_FAILED[spec.description] = f"unusable URDF {source.urdf_path}: {exc}"
    return _build(spec, _offline_source(spec, fallback=not offline))


def _build(spec: RobotSpec, source: Source) -> Robot:
    full = pin.buildModelFromUrdf(source.urdf_path)
    missing = [j for j in spec.arm_joints if not full.existJointName(j)]
    if missing:
        raise RuntimeError(f"{source.urdf_path} lacks arm joints {missing}")
    locked = [
        full.getJointId(full.names[j])
        for j in range(1, full.njoints)
        if full.names[j] not in spec.arm_joints
    ]
    q_ref = pin.neutral(full)
    for jid in locked:  # e.g. Panda fingers: closed
        q_ref[full.joints[jid].idx_q : full.joints[jid].idx_q + full.joints[jid].nq] = spec.locked_value
    model = pin.buildReducedModel(full, locked, q_ref) if locked else full
    joint_names = [model.names[j] for j in range(1, model.njoints)]
    if model.nq != 7 or joint_names != list(spec.arm_joints):
        raise RuntimeError(f"{spec.name}: expected the 7 arm joints {spec.arm_joints}, got {joint_names}")
    if not model.existFrame(spec.ee_frame):
        if spec.name != "panda":
            raise RuntimeError(f"{source.urdf_path} has no end-effector frame {spec.ee_frame!r}")
        hand = model.frames[model.getFrameId("panda_hand")]
        model.addFrame(
            pin.Frame(
                spec.ee_frame,
                hand.parentJoint,
                model.getFrameId("panda_hand"),
                hand.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, _PANDA_TCP_OFFSET])),
                pin.FrameType.OP_FRAME,
            )
        )
    q_home = np.array(spec.q_home, dtype=float)
    lo, up = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    if not np.all((lo < q_home) & (q_home < up)):
        raise RuntimeError(f"{spec.name}: home pose {q_home} outside the URDF limits [{lo}, {up}]")
    return Robot(
        name=spec.name,
        source=source.label,
        model=model,
        ee_frame=spec.ee_frame,
        ee_frame_id=int(model.getFrameId(spec.ee_frame)),
        joint_names=joint_names,
        q_lower=lo,
        q_upper=up,
        v_max=model.velocityLimit.copy(),
        q_home=q_home,
        urdf_path=source.urdf_path,
        package_dirs=source.package_dirs,
        locked_value=spec.locked_value,
    )


def _offline_source(spec: RobotSpec, fallback: bool) -> Source:
    suffix = " (offline fallback)" if fallback else " (offline)"
    if spec.name == "panda":
        share = Path(str(importlib.metadata.distribution("example-robot-data").locate_file(
            "cmeel.prefix/share"
        )))
        urdf = share / "example-robot-data" / "robots" / "panda_description" / "urdf" / "panda.urdf"
        if not urdf.is_file():
            raise FileNotFoundError(f"example-robot-data's panda.urdf not found at {urdf}")
        # package://example-robot-data/robots/... resolves against the share directory
        return Source("example-robot-data" + suffix, str(urdf), (str(share),))
    urdf = _URDF_DIR / f"{spec.name}.urdf"
    return Source(f"robots/urdf/{urdf.name}" + suffix, str(urdf), (str(_URDF_DIR),))


# --- the bounded online attempt ---------------------------------------------------------------

_ONLINE_FAILED: dict[str, str] = {}  # description → reason; failed attempts are not repeated
_ONLINE_OK: dict[str, Source] = {}

_CHILD = r"""
import importlib, json, sys
name, needs_xacro = sys.argv[1], sys.argv[2] == "1"
if needs_xacro:
    import xacrodoc  # fail before any clone when xacro processing is impossible
m = importlib.import_module("robot_descriptions." + name)  # clones on import
from robot_descriptions._xacro import get_urdf_path
from robot_descriptions._package_dirs import get_package_dirs
print(json.dumps({"urdf_path": get_urdf_path(m), "package_dirs": get_package_dirs(m)}))
"""


def robot_descriptions_cache() -> Path:
    """The robot_descriptions clone cache (same rule as robot_descriptions._cache)."""
    return Path(os.path.expanduser(os.environ.get("ROBOT_DESCRIPTIONS_CACHE", "~/.cache/robot_descriptions")))


def _online_source(spec: RobotSpec, timeout: float) -> Source | None:
    """robot_descriptions' description in a bounded child process; None (and a clean cache) on failure."""
    key = spec.description
    if key in _ONLINE_OK:
        return _ONLINE_OK[key]
    if key in _ONLINE_FAILED:
        return None
    cache = robot_descriptions_cache()
    clone_dir = cache / spec.cache_dir_name
    cache_existed, existed = cache.exists(), clone_dir.exists()
    env = dict(os.environ, GIT_TERMINAL_PROMPT="0", GIT_HTTP_LOW_SPEED_LIMIT="1000", GIT_HTTP_LOW_SPEED_TIME="10")
    start = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-c", _CHILD, key, "1" if spec.needs_xacro else "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        env=env,
        text=True,
        start_new_session=True,  # own process group: a timeout kills git too
    )
    try:
        out, err = proc.communicate(timeout=timeout)
        reason = None if proc.returncode == 0 else _last_error(err, proc.returncode)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.communicate()
        out, reason = "", f"timed out after {timeout:g} s"
    source = None
    if reason is None:
        try:
            info = json.loads(out.strip().splitlines()[-1])
            if not os.path.isfile(info["urdf_path"]):
                raise FileNotFoundError(info["urdf_path"])
            source = Source(f"robot_descriptions {key}", info["urdf_path"], tuple(info["package_dirs"]))
        except (ValueError, KeyError, IndexError, FileNotFoundError) as exc:
            reason = f"unexpected output ({exc!r})"
    if source is None:
        _ONLINE_FAILED[key] = f"{reason} [{time.monotonic() - start:.1f} s]"
        if not existed and clone_dir.exists():
            shutil.rmtree(clone_dir, ignore_errors=True)  # never leave a partial clone
        if not cache_existed and cache.is_dir() and not any(cache.iterdir()):
            cache.rmdir()  # nor an empty cache directory the attempt made
        return None
    _ONLINE_OK[key] = source
    return source


def _last_error(stderr: str, returncode: int) -> str:
    """The child's most telling stderr line (its exception), skipping progress-bar noise."""
    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    errors = [ln for ln in lines if "Error" in ln or "fatal:" in ln]
    return (errors or lines or [f"exit status {returncode}"])[-1]


def online_failure(name: str) -> str | None:
    """Why this process's online attempt for robot ``name`` failed (None if none failed)."""
    return _ONLINE_FAILED.get(SPECS[name].description) if name in SPECS else None
