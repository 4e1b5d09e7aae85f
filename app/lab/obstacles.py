"""The lab's obstacles (ours, issue 23): the set the user adds, drags and removes, without viser.

The set holds spheres in the run's convention (robots.obstacles): centre c(t) = c₀ + v t, t the
runs' simulated time. Two ways a change reaches the runs:

* **Add / remove** changes how many spheres there are, so the TVQP's rows change: the set's text
  goes into the config field ``obstacles`` (:meth:`ObstacleSet.text`, the spheres where they are
  now, a dragged one at rest) and the runs restart with it (the lab's usual settings path).
* **A drag** moves a sphere while the runs go on: :func:`apply_to_runs` hands every running
  Experiment the new spheres (:func:`set_run_obstacles`) and the stepping child process too
  (``RemoteStepper.set_obstacles``), through the session's command queue (one pending command at
  a time: a drag's updates collapse into the latest). The drag's velocity is estimated from
  successive gizmo positions and the simulated times they arrived at (:meth:`ObstacleSet.move`:
  v = Δp/Δt, exponentially smoothed with weight :data:`VELOCITY_SMOOTHING`; paused, Δt = 0: a
  jump, v = 0), and the sphere is handed over as c₀ = p − v t with that v, so its centre is p now
  and ḋ of the velocity damper includes the drag's velocity ṗ = v. A sphere not moved for
  :data:`SETTLE_AFTER` s of wall time is at rest again (v = 0).

The clearance readout (:func:`clearances`) is the same measure as the summary key
``min_obstacle_clearance_m``: coal's distance between the spheres and the URDF's collision
geometry (robots.collision), at each run's present joint angles. :func:`why_infeasible` says when
an obstacle sits within d_s of the target path: there the hard task and the clearance cannot both
hold (the TVQP is infeasible), and the soft task (``task = soft``) relaxes the task and keeps the
clearance.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from robots.collision import clearance
from robots.obstacles import Sphere, format_obstacles, parse_obstacles

VELOCITY_SMOOTHING = 0.5  # weight of the newest Δp/Δt in the drag-velocity estimate (choice, ours)
SETTLE_AFTER = 0.25  # [s] wall time without a gizmo update after which a dragged sphere is at rest
DEFAULT_RADIUS = 0.05  # [m] of an added obstacle (the 5 cm sphere)
ADD_GAP = 0.12  # [m] an added sphere's surface at least this far from the target path
MAX_OBSTACLES = 8


@dataclass
class Obstacle:
    """One sphere of the set: c(t) = c0 + v·t [m], radius [m]; ``dragged`` once the user moved it."""

    c0: np.ndarray
    radius: float
    v: np.ndarray = field(default_factory=lambda: np.zeros(3))
    dragged: bool = False
    last_p: np.ndarray | None = None  # the last gizmo position …
    last_sim: float = 0.0  # … the simulated time …
    last_wall: float = -math.inf  # … and the wall time it arrived at

    def at(self, t: float) -> np.ndarray:
        return self.c0 + self.v * float(t)

    def sphere(self) -> Sphere:
        return Sphere(tuple(float(x) for x in self.c0), float(self.radius), tuple(float(x) for x in self.v))


class ObstacleSet:
    """The lab's spheres (thread-safe: gizmo callbacks write, the stepping and push threads read)."""

    def __init__(self, spheres=(), clock=time.monotonic):
        self.clock = clock
        self.lock = threading.Lock()
        self.items: list[Obstacle] = [Obstacle(np.array(s.center, float), float(s.radius), np.array(s.velocity, float))
                                      for s in spheres]
        self.count_version = 0  # +1 at every add / remove (the runs restart)
        self.move_version = 0  # +1 at every drag update or settle (the runs get the new spheres)
        self.applied_move = 0  # the move_version the runs have
        self.pending = False  # a set_obstacles command is queued

    @classmethod
    def from_text(cls, text: str | None, clock=time.monotonic) -> ObstacleSet:
        return cls(parse_obstacles(text), clock)

    def __len__(self) -> int:
        return len(self.items)

    def add(self, center, radius: float = DEFAULT_RADIUS) -> int:
        """Add a sphere at rest; returns its index. ValueError for a bad centre or radius, or a full set."""
        c = np.asarray(center, dtype=float)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ValueError(f"obstacle centre must be 3 finite numbers [m], got {center!r}")
        if not (math.isfinite(radius) and 0 < radius <= 1.0):
            raise ValueError(f"obstacle radius must be in (0, 1] m, got {radius!r}")
        with self.lock:
            if len(self.items) >= MAX_OBSTACLES:
                raise ValueError(f"at most {MAX_OBSTACLES} obstacles")
            self.items.append(Obstacle(c.copy(), float(radius)))
            self.count_version += 1
            return len(self.items) - 1

    def remove(self, index: int) -> None:
        with self.lock:
            if not 0 <= index < len(self.items):
                raise ValueError(f"obstacle index must be in [0, {len(self.items) - 1}], got {index}")
            del self.items[index]
            self.count_version += 1

    def move(self, index: int, position, sim_t: float, wall_t: float | None = None) -> None:
        """A gizmo moved sphere ``index`` to ``position`` at simulated time ``sim_t`` (module docstring)."""
        p = np.asarray(position, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            return  # a browser's garbage: ignored
        wall_t = self.clock() if wall_t is None else wall_t
        with self.lock:
            if not 0 <= index < len(self.items):
                return
            ob = self.items[index]
            if ob.last_p is not None and sim_t > ob.last_sim and wall_t - ob.last_wall < SETTLE_AFTER:
                raw = (p - ob.last_p) / (sim_t - ob.last_sim)
                v = VELOCITY_SMOOTHING * raw + (1 - VELOCITY_SMOOTHING) * (ob.v if ob.dragged else 0.0)
            else:  # the first update of a drag, or paused: a jump
                v = np.zeros(3)
            ob.v, ob.c0 = v, p - v * float(sim_t)
            ob.dragged, ob.last_p, ob.last_sim, ob.last_wall = True, p.copy(), float(sim_t), wall_t
            self.move_version += 1

    def settle(self, sim_t: float, wall_t: float | None = None) -> bool:
        """Dragged spheres not moved for SETTLE_AFTER s come to rest where they are now. True if any did."""
        wall_t = self.clock() if wall_t is None else wall_t
        changed = False
        with self.lock:
            for ob in self.items:
                if ob.dragged and np.any(ob.v != 0.0) and wall_t - ob.last_wall >= SETTLE_AFTER:
                    ob.c0, ob.v = ob.at(sim_t), np.zeros(3)
                    changed = True
            if changed:
                self.move_version += 1
        return changed

    def spheres(self) -> tuple[Sphere, ...]:
        """The spheres in the runs' convention c(t) = c₀ + v t (what Experiment.set_obstacles gets)."""
        with self.lock:
            return tuple(ob.sphere() for ob in self.items)

    def positions(self, t: float) -> np.ndarray:
        """(m, 3) centres at simulated time t."""
        return self.snapshot(t)[0]

    def radii(self) -> np.ndarray:
        return self.snapshot(0.0)[1]

    def snapshot(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(centres (m, 3) at simulated time t, radii (m,)) read together: a sphere added or removed by
        a GUI callback between two separate reads would make them disagree."""
        with self.lock:
            return (np.array([ob.at(t) for ob in self.items], dtype=float).reshape(-1, 3),
                    np.array([ob.radius for ob in self.items], dtype=float))

    def text(self, t: float = 0.0) -> str | None:
        """The config field's text (a restart at t = 0): a dragged sphere where it is at time t, at rest;
        one the config set moving keeps its c₀ and v."""
        with self.lock:
            out = [Sphere(tuple(float(x) for x in ob.at(t)), ob.radius) if ob.dragged else ob.sphere()
                   for ob in self.items]
        return format_obstacles(out)

    def restarted(self, t: float = 0.0) -> None:
        """The runs restarted with :meth:`text` at time t: the dragged spheres' c₀ is their position then."""
        with self.lock:
            for ob in self.items:
                if ob.dragged:
                    ob.c0, ob.v = ob.at(t), np.zeros(3)
            self.move_version += 1


def set_run_obstacles(exp, spheres) -> None:
    """Experiment ``exp`` takes ``spheres`` (as many as it has): ``Experiment.set_obstacles``, which checks
    them (ValueError naming ``obstacles``: another count, NaN/inf, a radius ≤ 0) and writes its KinematicQP's
    obstacle block. AttributeError for an object without it."""
    setter = getattr(exp, "set_obstacles", None)
    if setter is None:
        raise AttributeError("this Experiment has no set_obstacles: the runs keep their obstacles")
    setter(tuple(spheres))


def apply_to_runs(session, obstacles: ObstacleSet) -> str:
    """Hand the set's spheres to every run of ``session`` and to its stepping process (module docstring).

    Runs whose config holds another number of spheres are left alone (their restart is pending).
    Returns "" or why the runs did not take them.
    """
    obstacles.pending = False
    version = obstacles.move_version
    spheres = obstacles.spheres()
    why = ""
    which = []
    for i, run in enumerate(session.runs):
        if len(parse_obstacles(run.exp.config.obstacles)) != len(spheres):
            continue
        try:
            set_run_obstacles(run.exp, spheres)
            which.append(i)
        except (AttributeError, ValueError) as exc:
            why = str(exc)
    remote = getattr(session, "remote", None)
    if which and remote is not None and hasattr(remote, "set_obstacles"):
        try:
            remote.set_obstacles(which, spheres)
        except RuntimeError as exc:
            session._remote_failed(exc)
    obstacles.applied_move = version
    return why


def clearances(robot, qs, centres: np.ndarray, radii: np.ndarray) -> list[tuple[float, str, int]]:
    """Per run (its joint angles q): (clearance [m], the nearest link, the obstacle 1-based) now."""
    spheres = [Sphere(tuple(float(x) for x in c), float(r)) for c, r in zip(centres, radii, strict=True)]
    out = []
    for q in qs:
        q = np.asarray(q, dtype=float)
        if not spheres or not np.all(np.isfinite(q)):
            out.append((math.nan, "", 0))
            continue
        c = clearance(robot, q[None, :], spheres, [0.0])
        out.append((c.value, c.link, c.obstacle))
    return out


def path_gaps(path_points: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Per sphere: the distance from its surface to the nearest point of the target path [m]."""
    P = np.asarray(path_points, dtype=float).reshape(-1, 3)
    if len(P) == 0 or len(centres) == 0:
        return np.full(len(centres), math.inf)
    d = np.linalg.norm(P[None, :, :] - np.asarray(centres)[:, None, :], axis=2).min(axis=1)
    return d - np.asarray(radii)


def why_infeasible(path_points, centres, radii, safety_distance: float, task: str) -> str:
    """A sentence when an obstacle is within d_s of the target path (module docstring), else ""."""
    gaps = path_gaps(path_points, centres, radii)
    close = [(i + 1, g) for i, g in enumerate(gaps) if g < safety_distance]
    if not close:
        return ""
    which = ", ".join(f"obstacle {i} ({g * 1e3:.0f} mm)" for i, g in close)
    if task == "soft":
        return (f"⚠️ {which} within d_s = {safety_distance * 1e3:g} mm of the target path: the soft task "
                "relaxes the tracking there and keeps the clearance (the arm lags the target)")
    return (f"⚠️ {which} within d_s = {safety_distance * 1e3:g} mm of the target path: the hard task cannot "
            "track there and keep the clearance (the TVQP is infeasible); set task = soft to relax the "
            "task and keep the clearance")


def place_new(path_points, centres, radii, radius: float = DEFAULT_RADIUS, base=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Where an added sphere goes: beside the target path (ADD_GAP from it, choice), clear of the base
    and of the other spheres; the first free of a few candidates around the path's centre."""
    P = np.asarray(path_points, dtype=float).reshape(-1, 3)
    mid = P.mean(axis=0) if len(P) else np.array([0.4, 0.0, 0.5])
    span = float(np.max(np.linalg.norm(P - mid, axis=1))) if len(P) else 0.1
    cands = []
    for s in (span + radius + ADD_GAP, span + radius + 2 * ADD_GAP):
        for e in ((0, 1, 0), (0, -1, 0), (0, 0, 1), (-1, 0, 0), (1, 0, 0), (0, 0, -1)):
            cands.append(mid + s * np.asarray(e, float))
    C, R = np.asarray(centres, float).reshape(-1, 3), np.asarray(radii, float)
    for c in cands:
        if np.linalg.norm(c - np.asarray(base)) <= radius + 0.15:
            continue
        if len(C) and np.any(np.linalg.norm(C - c, axis=1) < R + radius + 0.02):
            continue
        if path_gaps(P, c[None, :], np.array([radius]))[0] < ADD_GAP:
            continue
        return c
    return cands[0]
