"""Spherical obstacles of the robot scene (ours, NOT in the paper): their text form and their motion.

The config field ``obstacles`` holds them as text, in the base frame, in metres::

    "x,y,z,r"                      a static sphere (centre x, y, z; radius r > 0)
    "x,y,z,r@vx,vy,vz"             a sphere moving at the constant velocity (vx, vy, vz) [m/s]
    "x,y,z,r;x,y,z,r@vx,vy,vz"     several, separated by ";"

A sphere's centre at time t is c(t) = c₀ + v t (:meth:`Sphere.center_at`). Who uses them:
the obstacle-avoidance limit of the kinematic-control TVQP (robots.tasks, the velocity-damper rows
ḋ ≥ −ξ(d − d_s)) and the physics plant (robots.plant, a MuJoCo body per sphere). This module is
their one home: parsing, validation, text form; it knows nothing of either user.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FIELD = "obstacles"


@dataclass(frozen=True)
class Sphere:
    """A sphere of radius ``radius`` [m] whose centre moves as c(t) = center + velocity·t (base frame)."""

    center: tuple[float, float, float]
    radius: float
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def moving(self) -> bool:
        return any(v != 0.0 for v in self.velocity)

    def center_at(self, t: float) -> np.ndarray:
        """c(t) = c₀ + v t [m]."""
        return np.asarray(self.center, dtype=np.float64) + float(t) * np.asarray(self.velocity, dtype=np.float64)

    def text(self) -> str:
        """The sphere in the field's text form (round-trips through :func:`parse_obstacles`)."""
        s = ",".join(f"{v:g}" for v in (*self.center, self.radius))
        if self.moving:
            s += "@" + ",".join(f"{v:g}" for v in self.velocity)
        return s

    def as_array(self) -> np.ndarray:
        """[cx, cy, cz, r, vx, vy, vz] (the packed form a compiled step reads)."""
        return np.array([*self.center, self.radius, *self.velocity], dtype=np.float64)


def _numbers(text: str, count: int, what: str, index: int) -> tuple[float, ...]:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != count or any(p == "" for p in parts):
        raise ValueError(f"{FIELD}: obstacle {index} {what} needs {count} comma-separated numbers, got {text!r} "
                         "(format x,y,z,r or x,y,z,r@vx,vy,vz; several separated by ';')")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        raise ValueError(f"{FIELD}: obstacle {index} {what} is not numbers: {text!r} "
                         "(format x,y,z,r or x,y,z,r@vx,vy,vz)") from None
    if not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{FIELD}: obstacle {index} {what} must be finite (no NaN or inf), got {text!r}")
    return vals


def parse_obstacles(text: str | None) -> tuple[Sphere, ...]:
    """The spheres of the field's text (None or "" → none). Raises ValueError naming the field and the
    obstacle (1-based) for malformed text, NaN/inf, or a radius ≤ 0."""
    if text is None:
        return ()
    if not isinstance(text, str):
        raise ValueError(f"{FIELD} must be text 'x,y,z,r;…' (metres, base frame), got {text!r}")
    spheres = []
    items = [s for s in text.split(";") if s.strip()]
    for i, item in enumerate(items, start=1):
        pos, _, vel = item.partition("@")
        x, y, z, r = _numbers(pos, 4, "position and radius", i)
        v = _numbers(vel, 3, "velocity", i) if vel.strip() else (0.0, 0.0, 0.0)
        if "@" in item and not vel.strip():
            raise ValueError(f"{FIELD}: obstacle {i} has '@' but no velocity vx,vy,vz: {item!r}")
        if r <= 0.0:
            raise ValueError(f"{FIELD}: obstacle {i} radius must be > 0 m, got {r:g}")
        spheres.append(Sphere((x, y, z), r, (v[0], v[1], v[2])))
    return tuple(spheres)


def format_obstacles(spheres) -> str | None:
    """The field's text of ``spheres`` (None when there are none)."""
    return ";".join(s.text() for s in spheres) or None


def check_base_clear(spheres, base=(0.0, 0.0, 0.0)) -> None:
    """Refuse a sphere that contains the arm's base at t = 0 (ValueError naming the obstacle)."""
    b = np.asarray(base, dtype=np.float64)
    for i, s in enumerate(spheres, start=1):
        dist = float(np.linalg.norm(s.center_at(0.0) - b))
        if dist <= s.radius:
            raise ValueError(f"{FIELD}: obstacle {i} ({s.text()}) contains the robot's base "
                             f"(centre {dist:.3f} m from it, radius {s.radius:g} m)")


def packed(spheres) -> np.ndarray:
    """(m, 7) array of :meth:`Sphere.as_array` rows (m = 0 gives shape (0, 7))."""
    return np.array([s.as_array() for s in spheres], dtype=np.float64).reshape(-1, 7)


def checked_rows(spheres, count: int) -> np.ndarray:
    """The packed rows of ``spheres`` (Sphere objects, or rows [cx, cy, cz, r, vx, vy, vz]) for a run that has
    ``count`` spheres: ValueError naming ``obstacles`` for another count, a non-finite value or a radius ≤ 0."""
    rows = [s.as_array() if isinstance(s, Sphere) else np.asarray(s, dtype=np.float64).reshape(-1) for s in spheres]
    if len(rows) != count:
        raise ValueError(f"{FIELD}: the run has {count} spheres, got {len(rows)} (a new count needs a restart)")
    for i, row in enumerate(rows, start=1):
        if row.shape != (7,):
            raise ValueError(f"{FIELD}: obstacle {i} must be 7 numbers [cx, cy, cz, r, vx, vy, vz], got {row.size}")
        if not np.all(np.isfinite(row)):
            raise ValueError(f"{FIELD}: obstacle {i} must be finite (no NaN or inf), got {row.tolist()}")
        if not row[3] > 0.0:
            raise ValueError(f"{FIELD}: obstacle {i}'s radius must be > 0 m, got {row[3]:g}")
    return np.array(rows, dtype=np.float64).reshape(-1, 7)
