"""Exact solution of one TVQP snapshot by an established QP solver: daqp (default) or quadprog.

Used as the ground truth x*(t) of the §4 study and as the ``qp`` baseline of the robot loop. Both
return y* = [x*; φ*; ψ*] in the sign convention of eq. (3) (H x + ρ + Aᵀφ + Cᵀψ = 0, ψ ≥ 0), which
zeroes the KKT residual up to the FB perturbation τ.

* ``daqp`` (Arnström, Bemporad, Axehill 2022; dual active set with recursive LDLᵀ updates) solves
  min ½xᵀHx + fᵀx s.t. bl ≤ A_d x ≤ bu, rows flagged 5 being equalities, with H x + f + A_dᵀλ = 0.
  So eq. (2) maps to f = ρ, A_d = [A; C], bu = [b; d], bl = [b; −∞], and φ = λ_eq, ψ = λ_ineq.
  Settings (our choice, the paper uses no QP solver): ``primal_tol = 1e-10`` (daqp's default 1e-6
  would accept constraint violations that large; with 1e-10 daqp and quadprog agree to ~1e-13 on
  random robot-sized problems), ``eps_prox = 0`` (no proximal regularisation: H must be positive
  definite, as for quadprog, and a non-convex H is an error rather than silently regularised).
* ``quadprog`` (Goldfarb–Idnani) solves min ½xᵀGx − aᵀx s.t. Cqᵀx ≥ bq (first ``meq`` rows
  equalities), so G = H, a = −ρ, Cq = [Aᵀ, −Cᵀ], bq = [b, −d]; its multipliers λ ≥ 0 give
  φ = −λ_eq and ψ = λ_ineq. Kept as the cross-check of daqp in the tests.

An infeasible snapshot, or an H that is not positive definite, raises :class:`QPError`.
"""

from __future__ import annotations

import daqp
import numpy as np
import quadprog
from numba import njit

from .daqp_direct import DirectDaqp, available
from .daqp_direct import solve as direct_solve
from .tvqp import Snapshot

QP_SOLVERS = ("daqp", "quadprog")
DAQP_SETTINGS = {"primal_tol": 1e-10, "eps_prox": 0.0}
_PRIMAL_TOL, _EPS_PROX = DAQP_SETTINGS["primal_tol"], DAQP_SETTINGS["eps_prox"]
_daqp_solve = daqp.solve
_DAQP_EXIT = {-1: "infeasible constraints", -2: "cycling", -3: "unbounded", -4: "iteration limit",
              -5: "H is not positive definite", -6: "overdetermined initial active set"}


@njit(cache=True)
def pack_daqp(H, rho, A, b, C, d, Ad, bu, bl):
    """Ad = [A; C], bu = [b; d], bl[:m] = b (bl[m:] stays −∞). False if a shape does not fit."""
    m, n = A.shape
    p = C.shape[0]
    if not (H.shape[0] == n and H.shape[1] == n and rho.shape[0] == n and b.shape[0] == m and C.shape[1] == n
            and d.shape[0] == p and Ad.shape[0] == m + p and Ad.shape[1] == n):
        return False
    for k in range(m):
        for j in range(n):
            Ad[k, j] = A[k, j]
        bu[k] = b[k]
        bl[k] = b[k]
    for k in range(p):
        for j in range(n):
            Ad[m + k, j] = C[k, j]
        bu[m + k] = d[k]
    return True


class QPError(ValueError):
    """The snapshot's QP has no solution (inconsistent constraints) or H is not positive definite."""


def daqp_error(flag: int) -> QPError:
    """The QPError of daqp's exit flag ``flag`` (≠ 1)."""
    return QPError(f"QP has no solution: daqp exit flag {flag} ({_DAQP_EXIT.get(flag, 'not solved')})")


class QPSolver:
    """A per-step QP solver for snapshots of fixed dims, with its buffers allocated once.

    ``solve(snap)`` returns y* = [x*; φ*; ψ*] in a buffer owned by the solver (copy to keep);
    ``solve_parts(snap)`` returns (x*, [φ*; ψ*]) as the solver gave them (no packing; with daqp's
    direct path, buffers owned by the solver, overwritten by the next solve).
    """

    def __init__(self, dims: tuple[int, int, int], solver: str = "daqp"):
        if solver not in QP_SOLVERS:
            raise ValueError(f"qp_solver must be one of {', '.join(QP_SOLVERS)}, got {solver!r}")
        n, m, p = dims
        self.dims = (n, m, p)
        self.solver = solver
        self.y = np.zeros(n + m + p)
        # daqp's C entry point called from compiled code where verified (solvers.daqp_direct), else
        # the binding daqp.solve: the same buffers, the same results bit for bit
        self.direct = DirectDaqp(n, m, p, _PRIMAL_TOL, _EPS_PROX) if solver == "daqp" and available() else None
        if self.direct is not None:
            self._A, self._bu, self._bl, self._sense = self.direct.A, self.direct.bu, self.direct.bl, self.direct.sense
        else:
            self._A = np.zeros((m + p, n))
            self._bu = np.zeros(m + p)
            self._bl = np.full(m + p, -1e30)  # daqp's "−∞"
            self._sense = np.zeros(m + p, dtype=np.int32)
            self._sense[:m] = 5  # equality rows
        self._solve = self._daqp if solver == "daqp" else self._quadprog

    def solve(self, snap: Snapshot) -> np.ndarray:
        x, lam = self.solve_parts(snap)
        n = self.dims[0]
        self.y[:n] = x
        self.y[n:] = lam
        return self.y

    def solve_parts(self, snap: Snapshot) -> tuple[np.ndarray, np.ndarray]:
        return self._solve(snap)

    def _mismatch(self, snap: Snapshot) -> ValueError:
        return ValueError(f"mismatched shapes: snapshot dims {snap.dims}, solver dims {self.dims}")

    def _daqp(self, snap: Snapshot) -> tuple[np.ndarray, np.ndarray]:
        if not pack_daqp(snap.H, snap.rho, snap.A, snap.b, snap.C, snap.d, self._A, self._bu, self._bl):
            raise self._mismatch(snap)
        return self.solve_packed(snap.H, snap.rho)

    def solve_packed(self, H: np.ndarray, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """daqp on the constraint buffers ``_A``, ``_bu``, ``_bl`` as :func:`pack_daqp` filled them.

        For a caller that packs them in its own compiled code (the fused robot step): (x*, [φ*; ψ*]).
        """
        direct = self.direct
        if direct is not None:
            direct.bind(H, rho)
            flag = direct_solve(direct.handle)
            x, lam = direct.x, direct.lam
        else:
            x, _, flag, info = _daqp_solve(H, rho, self._A, self._bu, self._bl, self._sense,
                                           primal_tol=_PRIMAL_TOL, eps_prox=_EPS_PROX)
            lam = info["lam"]
        if flag != 1:
            raise daqp_error(flag)
        return x, lam

    def _quadprog(self, snap: Snapshot) -> tuple[np.ndarray, np.ndarray]:
        n, m, p = self.dims
        if snap.dims != self.dims:
            raise self._mismatch(snap)
        try:
            if m + p == 0:  # quadprog cannot index an empty constraint matrix: pass none
                x, _, _, _, lagr, _ = quadprog.solve_qp(snap.H, -snap.rho)
            else:
                Cq = np.empty((n, m + p))
                Cq[:, :m] = snap.A.T
                Cq[:, m:] = -snap.C.T
                x, _, _, _, lagr, _ = quadprog.solve_qp(snap.H, -snap.rho, Cq, np.concatenate([snap.b, -snap.d]), m)
        except ValueError as exc:
            raise QPError(f"QP has no solution: {exc}") from exc
        lagr[:m] *= -1.0  # φ = −λ_eq
        return x, lagr


def solve_snapshot(snap: Snapshot, solver: str = "daqp") -> np.ndarray:
    """y* = [x*; φ*; ψ*] of the snapshot's QP (a fresh array), by ``solver`` (one of QP_SOLVERS)."""
    return QPSolver(snap.dims, solver).solve(snap).copy()
