"""The KinematicQP workspace layout: one float64 vector holding everything the compiled robot step
(robots.fused) reads or writes, so that step takes one array instead of thirty. A header of scalars
(``K_*``), then the offset table of the segments below, then the segments themselves.

The task rows (robots.tasks) size the snapshot's segments: m equality rows (3 for ``position``, 6
for ``pose``) and p inequality rows (2n for eq. 27, + 2n for the acceleration limit, + one per
capsule–sphere pair); the default (position, no obstacles, no acceleration limit) is today's
(n, 3, 2n).
"""

from __future__ import annotations

from numba import njit

from .paths import PRM_SIZE

(K_N, K_NX, K_IOTA, K_KP, K_PATH, K_SIGMA, K_M, K_P, K_POSE, K_NCAP, K_NOBS, K_GAIN, K_DS, K_AMAXDT, K_ACC0,
 K_OBS0, K_THETA, K_DMIN, K_HEADER) = range(19)
SEGMENTS = ("q0", "vmin", "vmax", "xi1", "xi2", "xi3", "xi4", "support", "frame", "path", "w", "wd", "wdd",
            "p", "J", "dJ", "H", "rho", "A", "b", "C", "d", "dH", "drho", "dA", "db", "dC", "dd",
            "frot", "Rd", "E", "eR", "Jl", "caps", "jd", "obs", "dist", "extra")
SEG = {name: i for i, name in enumerate(SEGMENTS)}


def segment_sizes(n: int, nx: int, m: int = 3, p: int | None = None, extra: int = 0, path: int = PRM_SIZE,
                  ncap: int = 0, nobs: int = 0) -> tuple[int, ...]:
    """Floats per segment of an n-joint arm's workspace (nx decision variables, m / p rows)."""
    p = 2 * n if p is None else p
    sizes = {"extra": extra, "frame": 3, "path": path, "w": 3, "wd": 3, "wdd": 3, "p": 3, "J": 3 * n, "dJ": 3 * n,
             "H": nx * nx, "rho": nx, "A": m * nx, "b": m, "C": p * nx, "d": p, "dH": nx * nx,
             "drho": nx, "dA": m * nx, "db": m, "dC": p * nx, "dd": p, "frot": 9, "Rd": 9, "E": 9, "eR": 3,
             "Jl": 9, "caps": 9 * ncap, "jd": 18 * ncap, "obs": 7 * nobs, "dist": ncap * nobs}
    return tuple(sizes.get(name, n) for name in SEGMENTS)


@njit(cache=True, nogil=True, inline="always")
def seg(ws, i):
    """Segment i (an index of SEGMENTS) of a KinematicQP workspace, as a 1-D view."""
    return ws[int(ws[K_HEADER + i]):int(ws[K_HEADER + i + 1])]
