"""daqp's C solver called from compiled code: the ``qp`` model's step without Python around daqp.

``daqp.solve`` (the Python binding) spends about 3 µs per call converting arguments and building
its result; its C solve of a robot-sized QP (n = 7, 17 constraints) takes about 1 µs. The binding's
extension module exports the C entry point ``daqp_quadprog(DAQPResult*, DAQPProblem*,
DAQPSettings*)``; :class:`DirectDaqp` lays out those three structs once in arrays it owns, pointing
at its own buffers (A, bu, bl, sense, x, λ), and :func:`solve` calls the entry point from numba
(``nogil``), so a compiled caller packs the QP, solves it and reads x*, λ* with no Python at all.

The struct layouts are daqp's ABI, which is not a public API. They are used only for the daqp
versions in ``VERIFIED`` (checked field by field against the binding), and only after a self-check
at first use: random robot-sized QPs (feasible and infeasible) must give the binding's x*, λ* and
exit flag bit for bit, with the inputs untouched. Otherwise :func:`available` is False and
``solvers.exact.QPSolver`` keeps calling ``daqp.solve`` (same results, slower).
"""

from __future__ import annotations

import ctypes
import importlib.metadata

import daqp
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

VERIFIED = ("0.11.0",)
# DAQPProblem: int n, m, ms; then pointers H, f, A, bupper, blower, sense, break_points; int nh.
P_INTS, P_H, P_F, P_A, P_BU, P_BL, P_SENSE, P_BREAK, P_WORDS = 0, 2, 3, 4, 5, 6, 7, 8, 16
# DAQPResult: pointers x, lam; doubles fval, soft_slack; int exitflag (int64 word 4, low half), …
R_X, R_LAM, R_FLAG_WORD, R_WORDS = 0, 1, 4, 16
# DAQPSettings (filled by daqp_default_settings): doubles; primal_tol at 0, eps_prox at 7
S_PRIMAL_TOL, S_EPS_PROX, S_WORDS = 0, 7, 64
# the handle array (int64): [entry point, &result, &problem, &settings, result words …]
H_FN, H_RES, H_PROB, H_SETT, H_RESULT = 0, 1, 2, 3, 4

_state: dict = {}


@intrinsic
def _call3(typingctx, fn, a, b, c):
    """Call the C function at address ``fn`` with three pointer arguments (given as int64)."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(ir.VoidType(), [i64, i64, i64])
        fp = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(fp, list(args[1:]))
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True, nogil=True)
def parts(buf, n, rows):
    """The views (A, bu, bl, x, λ) of a :class:`DirectDaqp` buffer for n variables and ``rows`` rows."""
    o = rows * n
    return (buf[:o].reshape((rows, n)), buf[o:o + rows], buf[o + rows:o + 2 * rows],
            buf[o + 2 * rows:o + 2 * rows + n], buf[o + 2 * rows + n:o + 3 * rows + n])


@njit(cache=True, nogil=True)
def solve(handle):
    """Solve the QP the handle's buffers hold. Returns daqp's exit flag (1: solved)."""
    _call3(handle[H_FN], handle[H_RES], handle[H_PROB], handle[H_SETT])  # type: ignore[call-arg]
    flag = handle[H_RESULT + R_FLAG_WORD] & 0xFFFFFFFF
    return flag - (1 << 32) if flag >= (1 << 31) else flag


class DirectDaqp:
    """The structs and buffers of one QP shape: n variables, m equality rows, p inequality rows.

    ``A`` ((m + p) × n), ``bu``, ``bl`` are the packed constraint rows (as for ``daqp.solve``),
    ``x`` and ``lam`` receive the solution, all views of one array ``buf`` (:func:`parts`); H and
    f are given by address (:meth:`bind`).
    """

    def __init__(self, n: int, m: int, p: int, primal_tol: float, eps_prox: float):
        lib = _library()
        rows = m + p
        self.n, self.rows = n, rows
        self.buf = np.zeros(rows * n + 3 * rows + n)  # A, bu, bl, x, λ in one array (see parts)
        self.A, self.bu, self.bl, self.x, self.lam = parts(self.buf, n, rows)
        self.bl[:] = -1e30  # daqp's "−∞"
        self.sense = np.zeros(rows, dtype=np.int32)
        self.sense[:m] = 5  # equality rows
        self._prob = np.zeros(P_WORDS, dtype=np.int64)
        ints = self._prob.view(np.int32)
        ints[0], ints[1], ints[2] = n, rows, 0
        for slot, arr in ((P_A, self.A), (P_BU, self.bu), (P_BL, self.bl), (P_SENSE, self.sense)):
            self._prob[slot] = arr.ctypes.data
        self._sett = np.zeros(S_WORDS)
        lib.daqp_default_settings(ctypes.c_void_p(self._sett.ctypes.data))
        self._sett[S_PRIMAL_TOL], self._sett[S_EPS_PROX] = primal_tol, eps_prox
        self.handle = np.zeros(H_RESULT + R_WORDS, dtype=np.int64)
        res = self.handle[H_RESULT:]
        res[R_X], res[R_LAM] = self.x.ctypes.data, self.lam.ctypes.data
        entry = ctypes.cast(lib.daqp_quadprog, ctypes.c_void_p).value
        if not entry:
            raise RuntimeError("daqp_quadprog not found in the daqp module")
        self.handle[H_FN] = entry
        self.handle[H_RES] = res.ctypes.data
        self.handle[H_PROB] = self._prob.ctypes.data
        self.handle[H_SETT] = self._sett.ctypes.data
        self._bound: tuple = ()

    def bind(self, H: np.ndarray, f: np.ndarray) -> None:
        """Point the problem at H (n × n, C-contiguous float64) and f (n,); they must stay alive."""
        if not (H.dtype == np.float64 and H.flags.c_contiguous):
            H = np.ascontiguousarray(H, dtype=np.float64)
        if not (f.dtype == np.float64 and f.flags.c_contiguous):
            f = np.ascontiguousarray(f, dtype=np.float64)
        self._bound = (H, f)  # keeps them alive as long as they are pointed at
        self._prob[P_H], self._prob[P_F] = H.ctypes.data, f.ctypes.data


def _library():
    lib = ctypes.CDLL(daqp.__file__)
    lib.daqp_quadprog.restype = None
    lib.daqp_default_settings.restype = None
    return lib


def available() -> bool:
    """True if the direct path is verified for the installed daqp and passed its self-check."""
    if "ok" not in _state:
        _state["ok"] = False
        try:
            if importlib.metadata.version("daqp") in VERIFIED:
                _state["ok"] = _self_check()
        except Exception:  # noqa: BLE001 - any doubt about the ABI: use the Python binding
            _state["ok"] = False
    return bool(_state["ok"])


def _self_check(trials: int = 40) -> bool:
    rng = np.random.default_rng(12345)
    n, m, p = 7, 3, 14
    direct = DirectDaqp(n, m, p, 1e-10, 0.0)
    H, f = np.eye(n), np.zeros(n)
    direct.bind(H, f)
    flags = set()
    for trial in range(trials):
        B = rng.normal(size=(n, n))
        H[:] = np.eye(n) if trial % 2 else B @ B.T + np.eye(n)
        f[:] = rng.normal(size=n)
        J = rng.normal(size=(m, n))
        b = J @ rng.uniform(-0.3, 0.3, n) * (40.0 if trial % 5 == 4 else 1.0)  # some infeasible
        d = 0.65 * rng.uniform(0.1, 1.0, 2 * n)
        direct.A[:m], direct.A[m:] = J, np.vstack([np.eye(n), -np.eye(n)])
        direct.bu[:m], direct.bu[m:], direct.bl[:m] = b, d, b
        # annotated: mypy would otherwise join the tuple's array types (shape, dtype) into ``object``
        before: tuple[np.ndarray, ...] = (direct.A.copy(), direct.bu.copy(), direct.bl.copy(),
                                          direct.sense.copy(), H.copy(), f.copy())
        x0, _, flag0, info = daqp.solve(H, f, direct.A, direct.bu, direct.bl, direct.sense,
                                        primal_tol=1e-10, eps_prox=0.0)
        flag = solve(direct.handle)
        after: tuple[np.ndarray, ...] = (direct.A, direct.bu, direct.bl, direct.sense, H, f)
        if flag != flag0 or not all(np.array_equal(u, v) for u, v in zip(before, after, strict=True)):
            return False
        if flag == 1 and not (np.array_equal(direct.x, x0) and np.array_equal(direct.lam, info["lam"])):
            return False
        flags.add(flag)
    return 1 in flags and len(flags) > 1  # both solved and infeasible problems were seen
