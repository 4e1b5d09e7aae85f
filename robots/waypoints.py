"""Paths from waypoints (ours, issue 15): a CSV file → a periodic C² cubic spline with exact ẇ, ẅ.

``--path FILE.csv`` (``ExperimentConfig.path``) reads the file:

* columns ``x,y,z`` or ``t,x,y,z`` (metres, seconds); an optional header row naming them; blank
  lines and lines starting with ``#`` are skipped. At least 4 distinct points, all finite.
* without ``t`` the knot times follow the chord length (the closed polygon's arc length, so the
  speed is roughly even), spread over one period T = ``period`` (or ``duration``); with ``t`` the
  times must increase strictly and lie in [t₀, t₀ + T). A last point equal to the first (an
  explicitly closed list) is dropped.
* the points are interpolated by ``scipy.interpolate.CubicSpline(…, bc_type="periodic")``: C²,
  periodic with period T. w, ẇ, ẅ come from the piecewise polynomial itself (exact), so the
  TVQP's ∂/∂t terms are exact. The coefficients go into the path's parameter vector, and the
  compiled path kernel (``robots.paths.spline_eval``) evaluates them, on the fused step too.
* placement: relative (default) — w(t) = p0 + o + c·(s(t) − s(0)), the spline moved so it starts
  at the start pose's end effector p0, as the paper's paths are (a file whose first point is
  (0, 0, 0) lists offsets from p0); ``path_absolute`` — the points are in the base frame,
  w(t) = s(0) + o + c·(s(t) − s(0)) (= s(t) for the default c = 1, o = 0); the arm then starts
  wherever its start pose puts it (a warning says how far from s(0)).

Orientations (ours, issue 23): columns ``x,y,z,qw,qx,qy,qz`` or ``t,x,y,z,qw,qx,qy,qz`` (a unit
quaternion per row, scalar first, the hand's rotation in the base frame). With ``track="pose"`` the
pose task's target follows them (robots.tasks.pose); without these columns nothing changes.

* quaternions: a non-unit one is normalised with a warning naming the row (|‖q‖ − 1| > 1e-6); a zero
  one (‖q‖ < 1e-9) is refused with its row. q and −q are the same rotation: the sequence is made
  sign-consistent (q_i ← −q_i when q_i·q_{i−1} < 0); the scheme below works on the rotations, so the
  sign cannot change the result.
* the scheme: a **cubic spline in exponential coordinates** (rotation vectors) relative to the first
  row's orientation R_ref, R_s(t) = R_ref exp([r(t)]×), r_i = log3(R_refᵀ R_i) — the log-space
  interpolation of Park and Ravani (ACM TOG 16(3), 1997) in its simplest, one-chart form, with the
  position's knots and the same periodic ``CubicSpline``: r is C², so R_s is C² (exp is smooth) and
  passes through every row's orientation. Between two rows it is not the SLERP arc, but it reduces to
  it (constant ω) for rows about one fixed axis through R_ref with evenly spaced angles and times.
  Every row must lie within 170° of the first (``MAX_ANGLE``; the log jumps at 180°): refused otherwise.
* angular velocity, analytic (base frame): ω_s = R_ref J_l(r) ṙ, ω̇_s = R_ref (J̇_l ṙ + J_l r̈), J_l
  SO(3)'s left Jacobian (:func:`orientation_eval`; tests/test_waypoint_orientation.py checks both
  against central differences of R_s).
* placement (our choice, like the position's): ``path_absolute`` — R_d(t) = R_s(t); relative
  (default) — R_d(t) = R_s(t) R_s(0)ᵀ R(q₀): the file's rotation since t = 0, in the base frame, applied
  to the start pose's orientation (so a file whose first row is (1, 0, 0, 0) lists base-frame rotations
  of the start orientation); ω_d = ω_s in both (right-multiplying by a constant keeps the world-frame
  angular velocity). ``path_scale`` and the offset do not touch the orientation.

A bad file raises ValueError naming the file and the row (1-based line number).
"""

from __future__ import annotations

import csv
import math
import warnings
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from .paths import PRM_SHAPE, SPLINE, Path, spline_piece

if TYPE_CHECKING:
    from scipy.interpolate import CubicSpline

MIN_POINTS = 4
HEADERS = [h + q for h in (["x", "y", "z"], ["t", "x", "y", "z"]) for q in ([], ["qw", "qx", "qy", "qz"])]
QUAT_ZERO = 1e-9  # a quaternion shorter than this is refused
QUAT_UNIT_TOL = 1e-6  # |‖q‖ − 1| above this: normalised with a warning


def read_waypoints(path: str) -> tuple[np.ndarray | None, np.ndarray]:
    """(times or None, points (N, 3)) of a waypoint CSV; ValueError naming the file and the row."""
    times, pts, _quats, _notes, _lines = read_waypoint_table(path)
    return times, pts


def read_waypoint_table(path: str) -> tuple[np.ndarray | None, np.ndarray, np.ndarray | None, list[str], list[int]]:
    """(times or None, points (N, 3), unit quaternions (N, 4) [w, x, y, z] or None, warnings, the rows' line
    numbers) of a waypoint CSV.

    The quaternions are normalised (a warning names each non-unit row; a zero one is refused) and made
    sign-consistent (see the module docstring)."""
    try:
        fh = open(path, newline="")
    except OSError as exc:
        raise ValueError(f"path: cannot read waypoint file {path!r} ({exc.strerror})") from None
    rows: list[tuple[int, list[float]]] = []
    width = None
    with fh:
        for line_no, row in enumerate(csv.reader(fh), start=1):
            cells = [c.strip() for c in row]
            if not cells or all(not c for c in cells) or cells[0].startswith("#"):
                continue
            if not rows and width is None and not _numeric(cells[0]):
                names = [c.lower() for c in cells]
                if names not in HEADERS:
                    raise ValueError(f"path {path}: row {line_no}: header {cells} — expected x,y,z or t,x,y,z "
                                     f"(optionally followed by qw,qx,qy,qz)")
                width = len(names)
                continue
            if width is None:
                width = len(cells)
                if width not in (3, 4, 7, 8):
                    raise ValueError(f"path {path}: row {line_no} has {width} columns; expected 3 (x,y,z) or "
                                     f"4 (t,x,y,z), optionally followed by qw,qx,qy,qz (7 or 8)")
            if len(cells) != width:
                raise ValueError(f"path {path}: row {line_no} has {len(cells)} columns, expected {width}")
            vals = []
            for col, c in enumerate(cells):
                try:
                    v = float(c)
                except ValueError:
                    raise ValueError(f"path {path}: row {line_no}, column {col + 1}: {c!r} is not a number") from None
                if not math.isfinite(v):
                    raise ValueError(f"path {path}: row {line_no}, column {col + 1}: {c!r} is not finite")
                vals.append(v)
            rows.append((line_no, vals))
    if not rows:
        raise ValueError(f"path {path}: no waypoints (expected rows x,y,z or t,x,y,z)")
    arr = np.array([v for _, v in rows])
    lines = [n for n, _ in rows]
    times = arr[:, 0] if width in (4, 8) else None
    pts = arr[:, 1:4] if width in (4, 8) else arr[:, :3]
    quats = arr[:, -4:].copy() if width in (7, 8) else None
    notes = [] if quats is None else _unit_quaternions(quats, lines, path)
    for i in range(1, len(pts)):
        if np.array_equal(pts[i], pts[i - 1]):
            raise ValueError(f"path {path}: row {lines[i]} repeats the point of row {lines[i - 1]}")
    if len(pts) > 1 and np.array_equal(pts[-1], pts[0]):  # explicitly closed: the spline closes itself
        pts, lines = pts[:-1], lines[:-1]
        times = None if times is None else times[:-1]
        quats = None if quats is None else quats[:-1]
    if len(pts) < MIN_POINTS:
        raise ValueError(f"path {path}: {len(pts)} distinct waypoints; a periodic cubic spline needs at least "
                         f"{MIN_POINTS}")
    if times is not None:
        for i in range(1, len(times)):
            if not times[i] > times[i - 1]:
                raise ValueError(f"path {path}: row {lines[i]}: t = {times[i]:g} s must be > the previous "
                                 f"row's t = {times[i - 1]:g} s")
    return times, pts, quats, notes, lines


def _unit_quaternions(quats: np.ndarray, lines: list[int], path: str) -> list[str]:
    """Normalise the rows of ``quats`` in place (a warning per non-unit row; a zero row is refused) and make
    the sequence sign-consistent (q_i ← −q_i when q_i·q_{i−1} < 0). Returns the warnings."""
    notes = []
    for i, q in enumerate(quats):
        norm = float(np.linalg.norm(q))
        if norm < QUAT_ZERO:
            raise ValueError(f"path {path}: row {lines[i]}: the quaternion (qw,qx,qy,qz) = {tuple(q.tolist())} "
                             f"has norm {norm:.3g}: not a rotation")
        if abs(norm - 1.0) > QUAT_UNIT_TOL:
            notes.append(f"path {path}: row {lines[i]}: the quaternion has norm {norm:.6g}; normalised")
            warnings.warn(notes[-1], stacklevel=3)
        quats[i] = q / norm
        if i and float(quats[i] @ quats[i - 1]) < 0.0:  # q and −q: the same rotation; keep the previous sign
            quats[i] = -quats[i]
    return notes


def _numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def periodic_spline(times: np.ndarray | None, points: np.ndarray, period: float, source: str = "waypoints"):
    """The periodic cubic spline (scipy CubicSpline) through ``points`` with period ``period``.

    times None: chord-length knot times over [0, period); else ``times`` (in [t₀, t₀ + period)).
    """
    from scipy.interpolate import CubicSpline  # imported on use: it costs ~0.5 s at start-up

    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"period must be > 0 s, got {period}")
    closed = np.vstack([points, points[:1]])
    if times is None:
        seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
        knots = period * np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    else:
        t0 = float(times[0])
        if not times[-1] < t0 + period:
            raise ValueError(f"path {source}: the last t = {times[-1]:g} s must be < t₀ + period = "
                             f"{t0 + period:g} s (the spline closes back to the first point at t₀ + period)")
        knots = np.concatenate([times, [t0 + period]])
    return CubicSpline(knots, closed, bc_type="periodic")


# The orientation block of a SPLINE prm (after the position's coefficients): [R_ref (9), K (9), the
# coefficients (4, m, 3) of the rotation-vector spline r(t)], row-major; see orientation_eval.
ORI_SIZE = 18  # + 12 m coefficients


@njit(cache=True, nogil=True)
def orientation_offset(m):
    """Where the orientation block of an m-piece SPLINE prm starts."""
    return PRM_SHAPE + 2 + (m + 1) + 12 * m


@njit(cache=True, nogil=True)
def _so3_coeffs(s):
    """(sin θ/θ, a = (1 − cos θ)/θ², b = (θ − sin θ)/θ³, da/ds, db/ds) at s = θ² (Taylor series at small θ)."""
    if s < 4e-4:  # θ < 0.02
        return (1.0 - s / 6.0 + s * s / 120.0 - s * s * s / 5040.0,
                0.5 - s / 24.0 + s * s / 720.0 - s * s * s / 40320.0,
                1.0 / 6.0 - s / 120.0 + s * s / 5040.0 - s * s * s / 362880.0,
                -1.0 / 24.0 + s / 360.0 - s * s / 13440.0,
                -1.0 / 120.0 + s / 2520.0 - s * s / 120960.0)
    th = math.sqrt(s)
    sn, cs = math.sin(th), math.cos(th)
    return (sn / th, (1.0 - cs) / s, (th - sn) / (s * th),
            (th * sn - 2.0 * (1.0 - cs)) / (2.0 * s * s),
            ((1.0 - cs) * th - 3.0 * (th - sn)) / (2.0 * s * s * th))


@njit(cache=True, nogil=True)
def orientation_eval(prm, t, Rd, om, dom):
    """R_d(t) (3×3), ω_d(t), ω̇_d(t) (3,) of a SPLINE prm's orientation block (module docstring).

    R_d = R_ref exp([r]×) K,  ω_d = R_ref J_l(r) ṙ,  ω̇_d = R_ref (J̇_l ṙ + J_l r̈), with the left
    Jacobian J_l(r) = I + a [r]× + b [r]×² and J̇_l = a [ṙ]× + ȧ [r]× + b ([ṙ]×[r]× + [r]×[ṙ]×) + ḃ [r]×²
    (ȧ = (da/ds) ṡ, s = θ² = rᵀr, ṡ = 2 rᵀṙ), all analytic."""
    m = int(prm[PRM_SHAPE])
    lo, h = spline_piece(prm, t)
    o = orientation_offset(m)
    co = o + ORI_SIZE
    r, rd, rdd = np.empty(3), np.empty(3), np.empty(3)
    for d in range(3):
        c0 = prm[co + (0 * m + lo) * 3 + d]
        c1 = prm[co + (1 * m + lo) * 3 + d]
        c2 = prm[co + (2 * m + lo) * 3 + d]
        c3 = prm[co + (3 * m + lo) * 3 + d]
        r[d] = ((c0 * h + c1) * h + c2) * h + c3
        rd[d] = (3.0 * c0 * h + 2.0 * c1) * h + c2
        rdd[d] = 6.0 * c0 * h + 2.0 * c1
    s = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    sds = 2.0 * (r[0] * rd[0] + r[1] * rd[1] + r[2] * rd[2])
    sinc, a, b, da, db = _so3_coeffs(s)
    W, Wd = _hat(r), _hat(rd)
    W2 = W @ W
    ex = np.eye(3) + sinc * W + a * W2  # exp([r]×), Rodrigues
    Jl = np.eye(3) + a * W + b * W2
    dJl = a * Wd + (da * sds) * W + b * (Wd @ W + W @ Wd) + (db * sds) * W2
    Rref, K = prm[o:o + 9].reshape((3, 3)), prm[o + 9:o + 18].reshape((3, 3))
    Rd[:, :] = Rref @ ex @ K
    om[:] = Rref @ (Jl @ rd)
    dom[:] = Rref @ (dJl @ rd + Jl @ rdd)


@njit(cache=True, nogil=True)
def _hat(v):
    W = np.zeros((3, 3))
    W[0, 1], W[0, 2], W[1, 0], W[1, 2], W[2, 0], W[2, 1] = -v[2], v[1], v[2], -v[0], -v[1], v[0]
    return W


def rotation_vectors(quats: np.ndarray, source: str = "waypoints", lines=None) -> tuple[np.ndarray, np.ndarray]:
    """(R_ref, r (N, 3)): the first row's rotation and every row's rotation vector relative to it,
    r_i = log3(R_refᵀ R_i) (the principal log, ‖r_i‖ < π); ValueError for a row ≥ MAX_ANGLE from the first."""
    import pinocchio as pin

    Rs = [pin.Quaternion(float(q[0]), float(q[1]), float(q[2]), float(q[3])).toRotationMatrix() for q in quats]
    Rref = np.asarray(Rs[0])
    r = np.array([pin.log3(Rref.T @ R) for R in Rs])
    for i, ri in enumerate(r):
        if np.linalg.norm(ri) > MAX_ANGLE:
            row = f"row {lines[i]}" if lines is not None else f"waypoint {i + 1}"
            raise ValueError(f"path {source}: {row}: the orientation is {math.degrees(np.linalg.norm(ri)):.1f}° "
                             f"from the first row's; the rotation-vector spline needs < "
                             f"{math.degrees(MAX_ANGLE):.0f}° (add the first row's orientation nearer)")
    return Rref, r


MAX_ANGLE = math.radians(170.0)  # rotation vectors stay away from ‖r‖ = π, where log3 jumps


class WaypointPath(Path):
    """A periodic cubic spline through waypoints (see the module docstring); kernel code SPLINE.

    quats (N, 4) [w, x, y, z] (optional): the rows' orientations, on the same knots (module
    docstring); R0: the start pose's end-effector rotation R(q₀) (the relative placement)."""

    name = "waypoints"
    code = SPLINE
    equation = "periodic cubic spline through waypoints (ours)"
    paper = False

    def __init__(self, p0, period: float, spline: CubicSpline, *, absolute: bool = False, quats=None, R0=None,
                 source: str = "waypoints", lines=None, **kw):
        self.spline = spline
        self.absolute = bool(absolute)
        x, c = np.asarray(spline.x, dtype=np.float64), np.asarray(spline.c, dtype=np.float64)
        if not math.isclose(x[-1] - x[0], period, rel_tol=0, abs_tol=1e-9 * max(1.0, period)):
            raise ValueError(f"the spline's period {x[-1] - x[0]:g} s differs from period = {period:g} s")
        self._shape = np.concatenate([[x.size - 1, x[0]], x, c.reshape(-1)])
        self.has_orientation = quats is not None
        self.notes: list[str] = []  # warnings of the file (non-unit quaternions), said before the run
        if quats is not None:
            from scipy.interpolate import CubicSpline

            quats = np.asarray(quats, dtype=np.float64)
            if quats.shape != (x.size - 1, 4):
                raise ValueError(f"path {source}: {quats.shape[0]} quaternions for {x.size - 1} waypoints")
            Rref, r = rotation_vectors(quats, source, lines)
            self.ori_spline = CubicSpline(x, np.vstack([r, r[:1]]), bc_type="periodic")
            block = np.concatenate([Rref.reshape(-1), np.eye(3).reshape(-1),
                                    np.asarray(self.ori_spline.c, dtype=np.float64).reshape(-1)])
            self._shape = np.concatenate([self._shape, block])
        super().__init__(spline(x[0] + (0.0 - x[0]) % period) if absolute else p0, period, **kw)
        if quats is not None and not absolute:  # R_d(t) = R_s(t) R_s(0)ᵀ R(q₀): the CSV's rotation in the base frame
            if R0 is None:
                raise ValueError("R0 (the start orientation) is needed for a relative path with orientations")
            Rs0 = self.rotation_at(0.0)[0]
            o = orientation_offset(x.size - 1)
            self.prm[o + 9:o + 18] = (Rs0.T @ np.asarray(R0, dtype=np.float64)).reshape(-1)

    def shape_params(self):
        return tuple(self._shape.tolist())

    def rotation_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(R_d, ω_d, ω̇_d) at t as fresh arrays (a path with orientations; :func:`orientation_eval`)."""
        if not self.has_orientation:
            raise ValueError("this waypoint path carries no orientations (qw,qx,qy,qz columns)")
        Rd, om, dom = np.empty((3, 3)), np.empty(3), np.empty(3)
        orientation_eval(self.prm, float(t), Rd, om, dom)
        return Rd, om, dom


def waypoint_path(path: str, p0, period: float, *, absolute: bool = False, scale: float = 1.0,
                  offset=(0.0, 0.0, 0.0), R0=None) -> WaypointPath:
    """The WaypointPath of the CSV file ``path`` (see the module docstring); R0: the start orientation R(q₀)
    (used when the file has qw,qx,qy,qz columns and the placement is relative)."""
    times, pts, quats, notes, lines = read_waypoint_table(path)
    wp = WaypointPath(p0, period, periodic_spline(times, pts, period, path), absolute=absolute, scale=scale,
                      offset=offset, quats=quats, R0=R0, source=path, lines=lines)
    wp.notes = notes
    return wp


def experiment_path(cfg, p0, R0, warnings_out: list[str]) -> Path:
    """An Experiment's path of ``cfg.path``: a waypoint file (:func:`waypoint_path`, R0 = R(q₀)) or a built-in
    path (robots.paths.make_path); the file's warnings go to ``warnings_out``."""
    from .config import is_waypoint_file
    from .paths import make_path

    if not is_waypoint_file(cfg.path):
        return make_path(cfg.path, p0, cfg.period, cfg.heart_scale, scale=cfg.path_scale,
                         offset=(0.0, 0.0, cfg.target_offset), reach_radius=cfg.reach_radius)
    path = waypoint_path(cfg.path, p0, cfg.period, absolute=cfg.path_absolute, scale=cfg.path_scale,
                         offset=(0.0, 0.0, cfg.target_offset), R0=R0)
    warnings_out.extend(path.notes)
    gap = float(np.linalg.norm(path.at(0.0)[0] - p0))
    if gap > 1e-3:
        warnings_out.append(f"the waypoint path starts {gap:.3f} m from the start pose's end effector "
                            f"(path_absolute): the error stays unless kp > 0")
    if path.has_orientation and cfg.track != "pose":
        warnings_out.append("the waypoint file's orientations (qw,qx,qy,qz) are tracked with track=pose only")
    return path
