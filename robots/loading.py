"""Load a robot arm by name into Pinocchio (kinematics) and yourdfpy (meshes for viser).

``load_robot(name, offline=None)`` (``name`` one of :data:`ROBOTS`, derived from :data:`SPECS`)
returns a :class:`Robot`: a Pinocchio model of the arm joints (n = nv from the model: 7 for the
Panda and the Rizon 4, 6 for the UR5; nq = nv but for continuous joints, robots.arms), its own joint
and velocity limits from the URDF, the end-effector frame, a home pose, and a lazily loaded
``yourdfpy.URDF`` whose meshes resolve (for ``viser.extras.ViserUrdf``). A new robot is one
:class:`RobotSpec` entry in ``SPECS``. ``load_urdf(file, ee_frame, …)`` builds one from any URDF of a
fixed-base serial arm, and ``load_arm(config)`` the arm an ExperimentConfig describes (its
``urdf``, ``ee_frame``, ``package_dir``, ``arm_joints``, ``locked``, or ``robot``).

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
    * ur5: always offline (robot_descriptions has no description of this UR5 release):
      ``ur_description/urdf/ur5_robot.urdf`` of the example-robot-data wheel (ROS-Industrial's
      ``ur_description``, the arm's own ±2π joint ranges, elbow ±π).

End effector, home pose and offline source of each robot: ``robots.specs`` (the robot registry).
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from . import arms
from .robot import Robot, Source, _package_handler  # noqa: F401 - re-exported (the arm and its meshes)
from .specs import ROBOTS, SPECS, RobotSpec

__all__ = ["ROBOTS", "SPECS", "RobotSpec", "Robot", "Source", "arm_key", "load_arm", "load_robot", "load_urdf",
           "online_failure"]

DEFAULT_ONLINE_TIMEOUT = 60.0  # seconds for the whole online attempt (clone + xacro), child process
_URDF_DIR = Path(__file__).resolve().parent / "urdf"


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

    source = None if offline or spec.description is None else _online_source(spec, timeout)
    if source is not None:
        try:
            return _build(spec, source)
        except (RuntimeError, ValueError, OSError) as exc:  # an upstream URDF we cannot use as is
            key = str(spec.description)
            _ONLINE_OK.pop(key, None)
            _ONLINE_FAILED[key] = f"unusable URDF {source.urdf_path}: {exc}"
    return _build(spec, _offline_source(spec, fallback=not offline and spec.description is not None))


def _build(spec: RobotSpec, source: Source, key: tuple = ()) -> Robot:
    """The Robot of ``spec`` from the URDF of ``source`` (robots.arms: the chain, locked joints, limits)."""
    path = source.urdf_path
    full = arms.read_urdf(path)
    # the frame the chain runs to: the end effector, or the frame an added TCP hangs on (Panda)
    chain_frame = spec.ee_frame
    if not full.existFrame(spec.ee_frame) and spec.tcp_parent is not None and full.existFrame(spec.tcp_parent):
        chain_frame = spec.tcp_parent
    arm = arms.arm_joints_of(full, arms.check_frame(full, chain_frame, path), spec.arm_joints, path)
    model = arms.reduce(full, arm, dict(spec.locked), spec.locked_value, path)
    joint_names = [model.names[j] for j in range(1, model.njoints)]
    if joint_names != arm:
        raise RuntimeError(f"{spec.name}: expected the arm joints {arm}, got {joint_names}")
    if not model.existFrame(spec.ee_frame):
        assert spec.tcp_parent is not None
        parent_id = arms.frame_id(model, spec.tcp_parent)
        parent = model.frames[parent_id]
        model.addFrame(
            pin.Frame(
                spec.ee_frame,
                parent.parentJoint,
                parent_id,
                parent.placement * pin.SE3(np.eye(3), np.array(spec.tcp_offset, dtype=float)),
                pin.FrameType.OP_FRAME,
            )
        )
    joints = arms.arm_joint_table(model)
    lo = np.array([j.lower for j in joints])
    up = np.array([j.upper for j in joints])
    q_home = arms.default_pose(joints) if spec.q_home is None else np.array(spec.q_home, dtype=float)
    if q_home.shape != (model.nv,):
        raise RuntimeError(f"{spec.name}: home pose has {q_home.size} values, the arm {model.nv} joints")
    if not np.all((lo < q_home) & (q_home < up)):
        raise RuntimeError(f"{spec.name}: home pose {q_home} outside the URDF limits [{lo}, {up}]")
    return Robot(
        name=spec.name,
        source=source.label,
        model=model,
        ee_frame=spec.ee_frame,
        ee_frame_id=arms.frame_id(model, spec.ee_frame),
        joint_names=joint_names,
        q_lower=lo,
        q_upper=up,
        v_max=np.array([j.velocity for j in joints]),
        q_home=q_home,
        urdf_path=path,
        package_dirs=source.package_dirs,
        locked_value=spec.locked_value,
        joints=tuple(joints),
        key=key or (spec.name,),
        locked=dict(spec.locked),
    )


def arm_key(cfg) -> tuple:
    """What identifies the arm of an ExperimentConfig (robots.config): a cache key for loaded robots."""
    if cfg.urdf is None and cfg.ee_frame is None and cfg.arm_joints is None and cfg.locked is None:
        return (cfg.robot,)
    base = ("urdf", os.path.abspath(cfg.urdf), cfg.package_dir) if cfg.urdf is not None else (cfg.robot,)
    return (*base, cfg.ee_frame, cfg.arm_joints, cfg.locked)


def load_arm(cfg) -> Robot:
    """The arm an ExperimentConfig describes: ``cfg.urdf`` (with its ee_frame, package_dir, arm_joints,
    locked) if given, else the shipped arm ``cfg.robot`` (ee_frame, arm_joints, locked override its spec)."""
    key = arm_key(cfg)
    if cfg.urdf is None:
        spec = SPECS[cfg.robot]
        if key == (cfg.robot,):
            return load_robot(cfg.robot, offline=cfg.offline)
        arm = arms.split_names(cfg.arm_joints)
        spec = replace(spec, ee_frame=cfg.ee_frame or spec.ee_frame, arm_joints=arm or spec.arm_joints,
                       locked=tuple(arms.parse_locked(cfg.locked).items()) or spec.locked,
                       q_home=spec.q_home if arm is None and cfg.ee_frame is None else None)
        offline = cfg.offline if cfg.offline is not None else os.environ.get("TVQP_OFFLINE", "") == "1"
        if offline or spec.description is None:
            source = _offline_source(spec, fallback=False)
        else:
            source = _online_source(spec, DEFAULT_ONLINE_TIMEOUT) or _offline_source(spec, fallback=True)
        return _build(spec, source, key)
    return load_urdf(cfg.urdf, cfg.ee_frame, package_dirs=arms.split_names(cfg.package_dir) or (),
                     arm_joints=arms.split_names(cfg.arm_joints), locked=arms.parse_locked(cfg.locked), key=key)


def load_urdf(path: str, ee_frame: str | None, *, package_dirs: tuple[str, ...] = (),
              arm_joints: tuple[str, ...] | None = None, locked: dict[str, float] | None = None,
              key: tuple = ()) -> Robot:
    """A Robot from any URDF of a fixed-base serial arm (robots.arms; ValueError naming the file and problem).

    package_dirs: where ``package://`` URIs resolve, besides the URDF's own folder and its three parents.
    """
    if not ee_frame:
        raise ValueError(f"ee_frame: give the end-effector frame of {path} (--ee-frame NAME)")
    path = os.path.abspath(path)
    for d in package_dirs:
        if not os.path.isdir(d):
            raise ValueError(f"package_dir: no such directory {d!r}")
    here = Path(path).parent
    dirs = (*package_dirs, *(str(p) for p in (here, *list(here.parents)[:3])))
    spec = RobotSpec(name=Path(path).stem, arm_joints=arm_joints, ee_frame=ee_frame, q_home=None,
                     offline_base="file", offline_urdf=path, locked=tuple((locked or {}).items()))
    return _build(spec, Source(f"URDF {path}", path, dirs), key or ("urdf", path, ee_frame))


def _offline_source(spec: RobotSpec, fallback: bool) -> Source:
    suffix = " (offline fallback)" if fallback else " (offline)"
    if spec.offline_base == "file":
        return Source(f"URDF {spec.offline_urdf}", spec.offline_urdf, spec.package_dirs)
    if spec.offline_base == "example-robot-data":
        share = Path(str(importlib.metadata.distribution("example-robot-data").locate_file(
            "cmeel.prefix/share"
        )))
        urdf = share / "example-robot-data" / spec.offline_urdf
        if not urdf.is_file():
            raise FileNotFoundError(f"example-robot-data's {spec.offline_urdf} not found at {urdf}")
        # package://example-robot-data/robots/... resolves against the share directory
        return Source("example-robot-data" + suffix, str(urdf), (str(share),))
    if spec.offline_base != "robots/urdf":
        raise ValueError(f"{spec.name}: unknown offline_base {spec.offline_base!r}")
    urdf = _URDF_DIR / spec.offline_urdf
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
    if spec.description is None or spec.cache_dir_name is None:
        return None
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
    key = SPECS[name].description if name in SPECS else None
    return None if key is None else _ONLINE_FAILED.get(key)


def describe_arms() -> str:
    """One line per shipped arm (``--robot list``): name, DOF, joint kinds, end effector, home pose, URDF.

    Loads each arm offline (no network); the URDF column is the file ``--urdf`` takes.
    """
    rows = []
    for name, spec in SPECS.items():
        try:
            r = load_robot(name, offline=True)
        except (RuntimeError, ValueError, OSError) as exc:
            rows.append((name, "?", "?", spec.ee_frame, f"cannot load: {exc}", ""))
            continue
        kinds = ", ".join(f"{r.joint_kinds.count(k)} {k}" for k in arms.JOINT_KINDS if k in r.joint_kinds)
        home = spec.note or "the spec's home"
        sig = arms.position_sigma_min(r.model, r.ee_frame_id, r.configuration(r.q_home))
        rows.append((name, f"{r.nv}" + ("" if r.nq == r.nv else f" (nq {r.nq})"), kinds, r.ee_frame,
                     f"{home} (σ_min {sig:.3f})", r.urdf_path))
    head = ("robot", "DOF", "joints", "ee frame", "home pose (σ_min(J) m/rad)", "URDF (for --urdf)")
    widths = [max(len(str(x[i])) for x in (head, *rows)) for i in range(5)]
    return "\n".join("  ".join(f"{str(c):{w}s}" for c, w in zip(row[:5], widths, strict=True)) + "  " + row[5]
                     for row in (head, *rows))
