"""Target paths of the end effector (paper §5.1, eq. 28–30), with analytic time derivatives.

Each path is a planar closed curve s(t) = (s_x(t), s_y(t), 0) of period T, placed so that it starts
at the end effector's initial position p0 and lies in the plane z = z₀ = p0_z:

    w(t) = p0 + s(t) − s(0),   ẇ(t) = ṡ(t),   ẅ(t) = s̈(t)

* ``heart``      eq. (28): s = a(2 sin θ − sin 2θ,  2 cos θ − cos 2θ − 1),  θ = 2πt/T
* ``lissajous``  eq. (29): s = (A sin(2πa t/T + δ),  B sin(2πb t/T)),  A = B = 0.06 m, a = 3, b = 2, δ = π/2
* ``five-petal`` eq. (30): s = r(cos φ + cos(nφ)/n,  sin φ + sin(nφ)/n),  φ = 2π sin²(πt/(2T)), r = 0.1 m, n = 5

Choices where the paper is silent (the defaults live in ``robots.control.ExperimentConfig``):

* T, "the total simulation time", is not given; we use T = 10 s.
* the heart's scale a is not given; we use a = 0.025 m (the heart is then 0.1 m wide, like the
  other two paths, and its peak speed 4a·2π/T = 0.063 m/s stays well within what the joint
  velocity bounds ±0.65 rad/s allow).

Peak end-effector speeds at T = 10 s: heart 0.063 m/s, Lissajous 0.11 m/s, five-petal 0.20 m/s.
"""

from __future__ import annotations

import math

import numpy as np

PATHS = ("heart", "lissajous", "five-petal")

# eq. (29) and (30) constants (given by the paper)
LISSAJOUS_A = 0.06
LISSAJOUS_B = 0.06
LISSAJOUS_FA = 3.0
LISSAJOUS_FB = 2.0
LISSAJOUS_DELTA = math.pi / 2
PLUM_R = 0.1
PLUM_N = 5


class Path:
    """A planar closed path w(t) through p0 (see the module docstring). Subclasses give ``shape``."""

    name = "path"
    equation = ""

    def __init__(self, p0, period: float):
        p0 = np.asarray(p0, dtype=np.float64).reshape(-1)
        if p0.shape != (3,) or not np.all(np.isfinite(p0)):
            raise ValueError(f"p0 must be a finite 3-vector, got {p0!r}")
        if not (period > 0 and math.isfinite(period)):
            raise ValueError(f"period (duration T) must be > 0 s, got {period}")
        self.p0 = p0.copy()
        self.period = float(period)
        sx, sy = self.shape(0.0)[:2]
        self._origin = (self.p0[0] - sx, self.p0[1] - sy, self.p0[2])

    def shape(self, t: float) -> tuple[float, float, float, float, float, float]:
        """(s_x, s_y, ṡ_x, ṡ_y, s̈_x, s̈_y) at t."""
        raise NotImplementedError

    def eval_into(self, t: float, w: np.ndarray, wd: np.ndarray, wdd: np.ndarray) -> None:
        """Write w(t), ẇ(t), ẅ(t) into the given (3,) arrays (no allocation)."""
        sx, sy, dx, dy, ddx, ddy = self.shape(t)
        ox, oy, oz = self._origin
        w[0] = ox + sx
        w[1] = oy + sy
        w[2] = oz
        wd[0] = dx
        wd[1] = dy
        wd[2] = 0.0
        wdd[0] = ddx
        wdd[1] = ddy
        wdd[2] = 0.0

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


class Heart(Path):
    """Eq. (28): x = a(2 sin θ − sin 2θ), y = a(2 cos θ − cos 2θ) − a, θ = 2πt/T."""

    name = "heart"
    equation = "eq. (28)"

    def __init__(self, p0, period: float, scale: float):
        if not (scale > 0 and math.isfinite(scale)):
            raise ValueError(f"heart_scale must be > 0 m, got {scale}")
        self.scale = float(scale)
        super().__init__(p0, period)

    def shape(self, t):
        a = self.scale
        om = 2.0 * math.pi / self.period
        th = om * t
        s1, c1, s2, c2 = math.sin(th), math.cos(th), math.sin(2 * th), math.cos(2 * th)
        return (a * (2 * s1 - s2), a * (2 * c1 - c2) - a,
                a * om * (2 * c1 - 2 * c2), a * om * (-2 * s1 + 2 * s2),
                a * om * om * (-2 * s1 + 4 * s2), a * om * om * (-2 * c1 + 4 * c2))


class Lissajous(Path):
    """Eq. (29): x = A sin(2πa t/T + δ), y = B sin(2πb t/T)."""

    name = "lissajous"
    equation = "eq. (29)"

    def shape(self, t):
        wa = 2.0 * math.pi * LISSAJOUS_FA / self.period
        wb = 2.0 * math.pi * LISSAJOUS_FB / self.period
        pa, pb = wa * t + LISSAJOUS_DELTA, wb * t
        A, B = LISSAJOUS_A, LISSAJOUS_B
        return (A * math.sin(pa), B * math.sin(pb),
                A * wa * math.cos(pa), B * wb * math.cos(pb),
                -A * wa * wa * math.sin(pa), -B * wb * wb * math.sin(pb))


class FivePetal(Path):
    """Eq. (30): x = r(cos φ + cos(nφ)/n), y = r(sin φ + sin(nφ)/n), φ = 2π sin²(πt/(2T))."""

    name = "five-petal"
    equation = "eq. (30)"

    def shape(self, t):
        r, n, T = PLUM_R, PLUM_N, self.period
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


def make_path(name: str, p0, period: float, heart_scale: float) -> Path:
    """The path ``name`` (one of ``PATHS``) through p0 with period T = ``period``."""
    if name == "heart":
        return Heart(p0, period, heart_scale)
    if name == "lissajous":
        return Lissajous(p0, period)
    if name == "five-petal":
        return FivePetal(p0, period)
    raise ValueError(f"unknown path {name!r}; valid paths: {', '.join(PATHS)}")
