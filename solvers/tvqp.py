"""The time-variant quadratic program of eq. (2) and its per-instant snapshot.

    min  ½ xᵀ H(t) x + ρ(t)ᵀ x
    s.t. A(t) x = b(t)          (m rows, may be absent: m = 0)
         C(t) x ≤ d(t)          (p rows, may be absent: p = 0)

A :class:`TVQP` is given as callables of t. Time derivatives are optional: an analytic callable is
used when given, a central finite difference (step ``fd_step``) otherwise.

Every solver works on a :class:`Snapshot`: the matrices and their time derivatives frozen at one
instant. The numerical study builds snapshots from a :class:`TVQP`; the robot loop
(``robots.control``) builds them from (q, q̇, t). The models never see where a snapshot came from.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

ArrayFn = Callable[[float], np.ndarray]

_FIELDS = ("H", "rho", "A", "b", "C", "d")


@dataclass
class Snapshot:
    """The TVQP data of eq. (2) at one instant t, and their time derivatives (eq. 7's N and σ).

    Shapes: H (n,n), rho (n,), A (m,n), b (m,), C (p,n), d (p,); dH … dd the same shapes.
    The arrays must be float64 and C-contiguous (the hot path passes them straight to numba);
    :meth:`TVQP.snapshot` builds them so, and :meth:`check` validates shapes and finiteness only.
    """

    H: np.ndarray
    rho: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    d: np.ndarray
    dH: np.ndarray
    drho: np.ndarray
    dA: np.ndarray
    db: np.ndarray
    dC: np.ndarray
    dd: np.ndarray

    @property
    def dims(self) -> tuple[int, int, int]:
        return self.H.shape[0], self.A.shape[0], self.C.shape[0]

    def check(self) -> Snapshot:
        """Validate shapes and finiteness; raise ValueError naming the offending field."""
        n = self.H.shape[0] if self.H.ndim == 2 else -1
        if self.H.ndim != 2 or self.H.shape != (n, n):
            raise ValueError(f"H must be a square (n, n) matrix, got shape {self.H.shape}")
        m = self.A.shape[0] if self.A.ndim == 2 else -1
        p = self.C.shape[0] if self.C.ndim == 2 else -1
        want = {
            "H": (n, n), "rho": (n,), "A": (m, n), "b": (m,), "C": (p, n), "d": (p,),
            "dH": (n, n), "drho": (n,), "dA": (m, n), "db": (m,), "dC": (p, n), "dd": (p,),
        }
        for name, shape in want.items():
            arr = getattr(self, name)
            if arr.shape != shape:
                raise ValueError(
                    f"mismatched shapes: {name} has shape {arr.shape}, expected {shape} "
                    f"for n={n}, m={m}, p={p}"
                )
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} contains NaN or inf")
        return self


def _as(arr, ndim: int) -> np.ndarray:
    out = np.ascontiguousarray(np.asarray(arr, dtype=np.float64))
    if ndim == 1:
        out = out.reshape(-1)
    elif out.ndim == 1:
        out = out.reshape(1, -1)
    return out


class TVQP:
    """A time-variant QP (eq. 2) given by callables of t.

    Parameters
    ----------
    H, rho : callables t ↦ (n,n), (n,)
    A, b : callables t ↦ (m,n), (m,); both None for a problem without equality constraints
    C, d : callables t ↦ (p,n), (p,); both None for a problem without inequality constraints
    dH, drho, dA, db, dC, dd : optional analytic time derivatives; missing ones are central finite
        differences with step ``fd_step``.
    fd_step : step of the central finite differences, seconds.
    """

    def __init__(
        self,
        H: ArrayFn,
        rho: ArrayFn,
        A: ArrayFn | None = None,
        b: ArrayFn | None = None,
        C: ArrayFn | None = None,
        d: ArrayFn | None = None,
        *,
        dH: ArrayFn | None = None,
        drho: ArrayFn | None = None,
        dA: ArrayFn | None = None,
        db: ArrayFn | None = None,
        dC: ArrayFn | None = None,
        dd: ArrayFn | None = None,
        fd_step: float = 1e-6,
    ):
        if (A is None) != (b is None):
            raise ValueError("A and b must be given together (or both None for no equality block)")
        if (C is None) != (d is None):
            raise ValueError("C and d must be given together (or both None for no inequality block)")
        if not fd_step > 0:
            raise ValueError(f"fd_step must be > 0, got {fd_step}")
        n = _as(H(0.0), 2).shape[0]
        empty_mat = np.zeros((0, n))
        empty_vec = np.zeros(0)
        zero_mat = lambda t: empty_mat  # noqa: E731
        zero_vec = lambda t: empty_vec  # noqa: E731
        self._fn = {
            "H": H, "rho": rho,
            "A": A if A is not None else zero_mat, "b": b if b is not None else zero_vec,
            "C": C if C is not None else zero_mat, "d": d if d is not None else zero_vec,
        }
        given = {"H": dH, "rho": drho, "A": dA, "b": db, "C": dC, "d": dd}
        if A is None:
            given["A"], given["b"] = zero_mat, zero_vec
        if C is None:
            given["C"], given["d"] = zero_mat, zero_vec
        self._dfn = given
        self.fd_step = float(fd_step)
        self.n = n
        self.m = self._value("A", 0.0).shape[0]
        self.p = self._value("C", 0.0).shape[0]
        self.snapshot(0.0).check()

    @property
    def dims(self) -> tuple[int, int, int]:
        """(n, m, p): decision variables, equality rows, inequality rows."""
        return self.n, self.m, self.p

    def _value(self, name: str, t: float) -> np.ndarray:
        return _as(self._fn[name](t), 1 if name in ("rho", "b", "d") else 2)

    def _deriv(self, name: str, t: float) -> np.ndarray:
        fn = self._dfn[name]
        if fn is not None:
            return _as(fn(t), 1 if name in ("rho", "b", "d") else 2)
        h = self.fd_step
        return (self._value(name, t + h) - self._value(name, t - h)) / (2.0 * h)

    def snapshot(self, t: float) -> Snapshot:
        """Evaluate every matrix and time derivative at t."""
        vals = {k: self._value(k, t) for k in _FIELDS}
        ders = {"d" + k: self._deriv(k, t) for k in _FIELDS}
        return Snapshot(**vals, **ders)


def paper_eq25() -> TVQP:
    """The numerical example of §4, eq. (25), with analytic time derivatives.

    H = [[sin t/4 + 1, cos t/2], [cos t/2, cos t/4 + 1]], ρ = [cos 3t, sin 3t],
    A = [cos 4t, sin 4t], b = sin 2t, C = [I; −I], d = 1.3·1₄.
    """
    I2 = np.eye(2)
    C = np.vstack([I2, -I2])
    d = np.full(4, 1.3)
    zC, zd = np.zeros((4, 2)), np.zeros(4)
    return TVQP(
        H=lambda t: np.array([[np.sin(t) / 4 + 1, np.cos(t) / 2], [np.cos(t) / 2, np.cos(t) / 4 + 1]]),
        rho=lambda t: np.array([np.cos(3 * t), np.sin(3 * t)]),
        A=lambda t: np.array([[np.cos(4 * t), np.sin(4 * t)]]),
        b=lambda t: np.array([np.sin(2 * t)]),
        C=lambda t: C,
        d=lambda t: d,
        dH=lambda t: np.array([[np.cos(t) / 4, -np.sin(t) / 2], [-np.sin(t) / 2, -np.sin(t) / 4]]),
        drho=lambda t: np.array([-3 * np.sin(3 * t), 3 * np.cos(3 * t)]),
        dA=lambda t: np.array([[-4 * np.sin(4 * t), 4 * np.cos(4 * t)]]),
        db=lambda t: np.array([2 * np.cos(2 * t)]),
        dC=lambda t: zC,
        dd=lambda t: zd,
    )
