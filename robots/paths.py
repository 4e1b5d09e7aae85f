"""Target paths of the end effector (paper §5.1, eq. 28–30), with analytic time derivatives.

Each path is a planar closed curve s(t) = (s_x(t), s_y(t), 0) of period T, placed so that it starts
at the end effector's initial position p0 and lies in the plane z = z₀ = p0_z:

    w(t) = p0 + o + c·(s(t) − s(0)),   ẇ(t) = c·ṡ(t),   ẅ(t) = c·s̈(t)

with the paper's c = 1 and o = 0. The scale c (``path_scale``) and the offset o (a step of the target
at t = 0, ``target_offset`` along z) are ours, for the scenarios of ``robots.scenarios``.

The registry: every path class is registered with ``@register`` under its ``name``; ``PATHS`` and
:func:`make_path` derive from it. A path's equations are its branch of the compiled
:func:`shape_kernel` (one home, evaluated by the Python classes and by the fused robot step alike),
so a new path is one registered class (its ``code`` and ``shape_params``) plus one branch there.

* ``heart``      eq. (28): s = a(2 sin θ − sin 2θ,  2 cos θ − cos 2θ − 1),  θ = 2πt/T
* ``lissajous``  eq. (29): s = (A sin(2πa t/T + δ),  B sin(2πb t/T)),  A = B = 0.06 m, a = 3, b = 2, δ = π/2
* ``five-petal`` eq. (30): s = r(cos φ + cos(nφ)/n,  sin φ + sin(nφ)/n),  φ = 2π sin²(πt/(2T)), r = 0.1 m, n = 5

Choices where the paper is silent (the defaults live in ``robots.control.ExperimentConfig``):

* T, "the total simulation time", is not given; we use T = 10 s.
* the heart's scale a is not given; we use a = 0.025 m (the heart is then 0.1 m wide, like the
  other two paths, and its peak speed 4a·2π/T = 0.063 m/s stays well within what the joint
  velocity bounds ±0.65 rad/s allow).

Peak end-effector speeds at T = 10 s: heart 0.063 m/s, Lissajous 0.11 m/s, five-petal 0.20 m/s.

Beyond the paper (ours, for the scenarios of ``robots.scenarios``; ``PAPER_PATHS`` are the three above):

* ``reach``  a straight stretch out and back: s = L sin²(πt/T) û, where û is the horizontal unit
  vector from the base's z axis towards p0 and L = ``reach_radius`` − |p0_xy| (the path's far
  point lies ``reach_radius`` from the base axis, at p0's height). It starts and ends at rest.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# eq. (29) and (30) constants (given by the paper)
LISSAJOUS_A = 0.06
LISSAJOUS_B = 0.06
LISSAJOUS_FA = 3.0
LISSAJOUS_FB = 2.0
LISSAJOUS_DELTA = math.pi / 2
PLUM_R = 0.1
PLUM_N = 5

# The path kernel: every registered path's shape s(t) is one branch of ``shape_kernel``, so the
# compiled robot step (robots.fused) evaluates w, ẇ, ẅ without Python. A path is ``code`` and its
# parameter vector ``prm`` = [T, c, origin (3), shape parameters (PRM_SHAPE…)].
HEART, LISSAJOUS, FIVE_PETAL, REACH, SPLINE = 0, 1, 2, 3, 4
PRM_PERIOD, PRM_SCALE, PRM_ORIGIN, PRM_SHAPE, PRM_SIZE = 0, 1, 2, 5, 8
# SPLINE (robots.waypoints, ours): a 3-D periodic cubic, prm[PRM_SHAPE:] = [m, t₀, the m + 1 knots
# x_0 … x_m, the coefficients c (4, m, 3) of scipy's PPoly in C order]; prm grows past PRM_SIZE
# (the KinematicQP workspace sizes its path segment to it).


@njit(cache=True, nogil=True)
def shape_kernel(code, prm, t):
    """(s_x, s_y, ṡ_x, ṡ_y, s̈_x, s̈_y) at t of path ``code`` (the equations of the classes below)."""
    T = prm[PRM_PERIOD]
    if code == HEART:  # eq. (28)
        a = prm[PRM_SHAPE]
        om = 2.0 * math.pi / T
        th = om * t
        s1, c1, s2, c2 = math.sin(th), math.cos(th), math.sin(2 * th), math.cos(2 * th)
        return (a * (2 * s1 - s2), a * (2 * c1 - c2) - a,
                a * om * (2 * c1 - 2 * c2), a * om * (-2 * s1 + 2 * s2),
                a * om * om * (-2 * s1 + 4 * s2), a * om * om * (-2 * c1 + 4 * c2))
    if code == LISSAJOUS:  # eq. (29)
        wa = 2.0 * math.pi * LISSAJOUS_FA / T
        wb = 2.0 * math.pi * LISSAJOUS_FB / T
        pa, pb = wa * t + LISSAJOUS_DELTA, wb * t
        A, B = LISSAJOUS_A, LISSAJOUS_B
        return (A * math.sin(pa), B * math.sin(pb),
                A * wa * math.cos(pa), B * wb * math.cos(pb),
                -A * wa * wa * math.sin(pa), -B * wb * wb * math.sin(pb))
    if code == FIVE_PETAL:  # eq. (30)
        r, n = PLUM_R, PLUM_N
        u = math.pi * t / (2.0 * T)
        phi = 2.0 * math.pi * math.sin(u) ** 2
        dphi = (math.pi ** 2 / T) * math.sin(2 * u)  # d/dt 2π sin²u = 2π sin 2u · π/(2T)
        ddphi = (math.pi ** 3 / T ** 2) * math.cos(2 * u)
        c1, s1, cn, sn = math.cos(phi), math.sin(phi), math.cos(n * phi), math.sin(n * phi)
        dx_dphi, dy_dphi = r * (-s1 - sn), r * (c1 + cn)
        d2x_dphi, d2y_dphi = r * (-c1 - n * cn), r * (-s1 - n * sn)
        return (r * (c1 + cn / n), r * (s1 + sn / n),
                dx_dphi * dphi, dy_dphi * dphi,
                d2x_dphi * dphi * dphi + dx_dphi * ddphi, d2y_dphi * dphi * dphi + dy_dphi * ddphi)
    # REACH (ours): s = L sin²(πt/T) û
    length, ux, uy = prm[PRM_SHAPE], prm[PRM_SHAPE + 1], prm[PRM_SHAPE + 2]
    om = math.pi / T
    d = length * math.sin(om * t) ** 2
    dd = length * om * math.sin(2.0 * om * t)
    ddd = 2.0 * length * om * om * math.cos(2.0 * om * t)
    return ux * d, uy * d, ux * dd, uy * dd, ux * ddd, uy * ddd


@njit(cache=True, nogil=True)
def spline_piece(prm, t):
    """(i, h) of a SPLINE path at t: its piece i (x_i ≤ τ < x_{i+1}, τ = t₀ + (t − t₀) mod T) and h = τ − x_i."""
    T = prm[PRM_PERIOD]
    m = int(prm[PRM_SHAPE])
    t0 = prm[PRM_SHAPE + 1]
    kn = PRM_SHAPE + 2  # the knots x_0 … x_m (x_m = t₀ + T)
    tau = t0 + (t - t0) % T
    lo, hi = 0, m - 1  # the piece i with x_i ≤ τ (the last one at most)
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if prm[kn + mid] <= tau:
            lo = mid
        else:
            hi = mid - 1
    return lo, tau - prm[kn + lo]


@njit(cache=True, nogil=True)
def spline_eval(prm, t, w, wd, wdd):
    """s(t), ṡ(t), s̈(t) of a SPLINE path's periodic cubic into the (3,) arrays (exact derivatives)."""
    m = int(prm[PRM_SHAPE])
    lo, h = spline_piece(prm, t)
    co = PRM_SHAPE + 2 + m + 1
    for d in range(3):
        c0 = prm[co + (0 * m + lo) * 3 + d]
        c1 = prm[co + (1 * m + lo) * 3 + d]
        c2 = prm[co + (2 * m + lo) * 3 + d]
        c3 = prm[co + (3 * m + lo) * 3 + d]
        w[d] = ((c0 * h + c1) * h + c2) * h + c3
        wd[d] = (3.0 * c0 * h + 2.0 * c1) * h + c2
        wdd[d] = 6.0 * c0 * h + 2.0 * c1


@njit(cache=True, nogil=True)
def path_eval(code, prm, t, w, wd, wdd):
    """w(t), ẇ(t), ẅ(t) of path ``code`` into the (3,) arrays (see :meth:`Path.eval_into`)."""
    c = prm[PRM_SCALE]
    if code == SPLINE:  # 3-D: w = origin + c·s(t)
        spline_eval(prm, t, w, wd, wdd)
        for d in range(3):
            w[d] = prm[PRM_ORIGIN + d] + c * w[d]
            wd[d] = c * wd[d]
            wdd[d] = c * wdd[d]
        return
    sx, sy, dx, dy, ddx, ddy = shape_kernel(code, prm, t)
    w[0] = prm[PRM_ORIGIN] + c * sx
    w[1] = prm[PRM_ORIGIN + 1] + c * sy
    w[2] = prm[PRM_ORIGIN + 2]
    wd[0] = c * dx
    wd[1] = c * dy
    wd[2] = 0.0
    wdd[0] = c * ddx
    wdd[1] = c * ddy
    wdd[2] = 0.0


class Path:
    """A planar closed path w(t) from p0 (see the module docstring). Subclasses give ``shape``.

    scale: c > 0, the factor on s(t) − s(0) (1 = the paper); offset: o, the target's step at t = 0
    [m], a 3-vector (0 = the paper: w(0) = p0).
    """

    name = "path"
    code = -1  # its branch of shape_kernel
    equation = ""
    paper = True  # one of the paper's paths (eq. 28–30); False: ours
    params: tuple[str, ...] = ()  # the shape parameters (ExperimentConfig fields) the path reads

    def __init__(self, p0, period: float, *, scale: float = 1.0, offset=(0.0, 0.0, 0.0)):
        p0 = np.asarray(p0, dtype=np.float64).reshape(-1)
        if p0.shape != (3,) or not np.all(np.isfinite(p0)):
            raise ValueError(f"p0 must be a finite 3-vector, got {p0!r}")
        if not (period > 0 and math.isfinite(period)):
            raise ValueError(f"period (duration T) must be > 0 s, got {period}")
        if not (scale > 0 and math.isfinite(scale)):
            raise ValueError(f"path_scale must be a finite number > 0, got {scale}")
        off = np.asarray(offset, dtype=np.float64).reshape(-1)
        if off.shape != (3,) or not np.all(np.isfinite(off)):
            raise ValueError(f"offset must be a finite 3-vector [m], got {offset!r}")
        self.p0 = p0.copy()
        self.period = float(period)
        self.scale = float(scale)
        self.offset = off
        # the kernel's parameter vector (see shape_kernel): [T, c, origin, shape parameters]
        shape_prm = self.shape_params()
        self.prm = np.zeros(max(PRM_SIZE, PRM_SHAPE + len(shape_prm)))
        self.prm[PRM_PERIOD], self.prm[PRM_SCALE] = self.period, self.scale
        self.prm[PRM_SHAPE:PRM_SHAPE + len(shape_prm)] = shape_prm
        c = self.scale
        if self.code == SPLINE:  # 3-D: w(0) = p0 + o
            s0 = np.empty(3)
            spline_eval(self.prm, 0.0, s0, np.empty(3), np.empty(3))
            self._origin = tuple(float(self.p0[d] + off[d] - c * s0[d]) for d in range(3))
        else:
            sx, sy = self.shape(0.0)[:2]
            self._origin = (self.p0[0] + off[0] - c * sx, self.p0[1] + off[1] - c * sy, self.p0[2] + off[2])
        self.prm[PRM_ORIGIN:PRM_ORIGIN + 3] = self._origin

    def shape_params(self) -> tuple[float, ...]:
        """The shape parameters the kernel reads at prm[PRM_SHAPE:] (at most 3; SPLINE: any number)."""
        return ()

    def shape(self, t: float) -> tuple[float, float, float, float, float, float]:
        """(s_x, s_y, ṡ_x, ṡ_y, s̈_x, s̈_y) at t (the class's branch of :func:`shape_kernel`)."""
        return shape_kernel(self.code, self.prm, t)

    def eval_into(self, t: float, w: np.ndarray, wd: np.ndarray, wdd: np.ndarray) -> None:
        """Write w(t), ẇ(t), ẅ(t) into the given (3,) arrays (no allocation)."""
        path_eval(self.code, self.prm, float(t), w, wd, wdd)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(w, ẇ, ẅ) at t as fresh arrays."""
        w, wd, wdd = np.empty(3), np.empty(3), np.empty(3)
        self.eval_into(t, w, wd, wdd)
        return w, wd, wdd

    def points(self, count: int = 400) -> np.ndarray:
        """(count, 3) samples of w over one period (for drawing the path)."""
        return np.array([self.at(t)[0] for t in np.linspace(0.0, self.period, count)])

    def peak_speed(self, count: int = 2000) -> float:
        """max ‖ẇ‖ over one period [m/s] (sampled)."""
        return max(float(np.linalg.norm(self.at(t)[1])) for t in np.linspace(0.0, self.period, count))


_REGISTRY: dict[str, type[Path]] = {}


def register(cls: type[Path]) -> type[Path]:
    """Class decorator: add a Path subclass to the registry under ``cls.name``."""
    if cls.name in _REGISTRY:
        raise ValueError(f"path {cls.name!r} registered twice")
    _REGISTRY[cls.name] = cls
    return cls


@register
class Heart(Path):
    """Eq. (28): x = a(2 sin θ − sin 2θ), y = a(2 cos θ − cos 2θ) − a, θ = 2πt/T."""

    name = "heart"
    code = HEART
    equation = "eq. (28)"
    params = ("heart_scale",)

    def __init__(self, p0, period: float, heart_scale: float = 0.025, **kw):
        if not (heart_scale > 0 and math.isfinite(heart_scale)):
            raise ValueError(f"heart_scale must be > 0 m, got {heart_scale}")
        self.a = float(heart_scale)
        super().__init__(p0, period, **kw)

    def shape_params(self):
        return (self.a,)


@register
class Lissajous(Path):
    """Eq. (29): x = A sin(2πa t/T + δ), y = B sin(2πb t/T)."""

    name = "lissajous"
    code = LISSAJOUS
    equation = "eq. (29)"


@register
class FivePetal(Path):
    """Eq. (30): x = r(cos φ + cos(nφ)/n), y = r(sin φ + sin(nφ)/n), φ = 2π sin²(πt/(2T))."""

    name = "five-petal"
    code = FIVE_PETAL
    equation = "eq. (30)"


@register
class Reach(Path):
    """Ours: s = L sin²(πt/T) û, out along the horizontal direction û from the base axis to p0 and back."""

    name = "reach"
    code = REACH
    equation = "ours (not in the paper)"
    paper = False
    params = ("reach_radius",)

    def __init__(self, p0, period: float, reach_radius: float = 1.0, **kw):
        xy = np.asarray(p0, dtype=np.float64).reshape(-1)[:2]
        r0 = float(np.hypot(xy[0], xy[1])) if xy.shape == (2,) else 0.0
        if not (math.isfinite(reach_radius) and reach_radius > r0):
            raise ValueError(f"reach_radius must be a finite number > the start's distance from the base "
                             f"axis ({r0:.3f} m), got {reach_radius}")
        self.u = (xy[0] / r0, xy[1] / r0) if r0 > 1e-9 else (1.0, 0.0)
        self.length = float(reach_radius) - r0
        super().__init__(p0, period, **kw)

    def shape_params(self):
        return (self.length, self.u[0], self.u[1])


PATHS: tuple[str, ...] = tuple(_REGISTRY)
PAPER_PATHS: tuple[str, ...] = tuple(n for n, c in _REGISTRY.items() if c.paper)


def make_path(name: str, p0, period: float, heart_scale: float = 0.025, *, scale: float = 1.0,
              offset=(0.0, 0.0, 0.0), reach_radius: float = 1.0) -> Path:
    """The registered path ``name`` (one of ``PATHS``) from p0 with period T = ``period``.

    heart_scale is the heart's a (eq. 28), reach_radius the reach path's far radius; each path reads
    only its own (``cls.params``). scale, offset: see :class:`Path`.
    """
    cls = _REGISTRY.get(name)
    if cls is None:
        raise ValueError(f"unknown path {name!r}; valid paths: {', '.join(PATHS)}")
    shape_params = {"heart_scale": heart_scale, "reach_radius": reach_radius}  # what a path may read
    return cls(p0, period, scale=scale, offset=offset, **{k: shape_params[k] for k in cls.params})
