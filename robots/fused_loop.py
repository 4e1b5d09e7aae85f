"""The Python side of the fused robot step: the loop around the Pinocchio call, and the address table.

:class:`FusedLoop` runs the steps of one Experiment: per step, the Pinocchio call
(``computeJointJacobiansTimeVariation`` into the experiment's Data) and one call of the compiled
step of ``robots.fused`` with the address table (below) and the step's white-noise row. It stops
at the first step that ends the run (a ``STOP_*`` code); ``Experiment`` turns that into a status.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import carray, farray, njit

from . import pointers
from .fused import GO, L_K, L_SPLIT, NEXT_STAGE, STOP_MODEL, STOP_NONFINITE_Q, STOP_SINGULAR_POSE, loop_blocks, qp_step
from .joint_config import config_of

STOP_PLANT = 100  # (Python side only) the plant (robots.plant) failed after the step: the simulation diverged

# The table of addresses (int64) the Python loop hands to the compiled step instead of its nine
# arrays: numba's dispatch costs about 0.1 µs per array argument, so one array and an int cost
# ~0.4 µs instead of ~1.2 µs per step. Every buffer it points at is owned by the experiment (its
# KinematicQP, Stepper, noise, daqp buffers) or by its Pinocchio Data, none is ever reallocated
# while the experiment lives, except the noise block, which FusedLoop.run re-checks.
(T_KWS, T_KWS_SIZE, T_SWS, T_SWS_SIZE, T_J, T_DJ, T_R, T_TP, T_OV, T_NV, T_NOISE, T_NOISE_ROWS, T_NOISE_COLS,
 T_QBUF, T_QBUF_SIZE, T_HANDLE, T_HANDLE_SIZE, T_JP, T_JP_SIZE, T_SIZE) = range(20)


_f64, _i64 = pointers.f64, pointers.i64  # (called from compiled code only, as _f64(address))


@njit(cache=True, nogil=True, inline="always")
def _arrays(t):
    """The arrays of the table t: (kws, Jw, dJw, R, tp, ov, jp, sws); jp: the capsules' joint addresses."""
    nv = t[T_NV]
    return (carray(_f64(t[T_KWS]), (t[T_KWS_SIZE],)), farray(_f64(t[T_J]), (6, nv)),
            farray(_f64(t[T_DJ]), (6, nv)), farray(_f64(t[T_R]), (3, 3)), carray(_f64(t[T_TP]), (3,)),
            carray(_f64(t[T_OV]), (6,)), carray(_i64(t[T_JP]), (t[T_JP_SIZE],)),
            carray(_f64(t[T_SWS]), (t[T_SWS_SIZE],)))


@njit(cache=True, nogil=True)
def qp_step_t(t, rec):
    """:func:`robots.fused.qp_step` on the arrays of the address table ``t``."""
    kws, Jw, dJw, R, tp, ov, jp, sws = _arrays(t)
    return qp_step(kws, Jw, dJw, R, tp, ov, jp, sws, carray(_f64(t[T_QBUF]), (t[T_QBUF_SIZE],)),
                   carray(_i64(t[T_HANDLE]), (t[T_HANDLE_SIZE],)), rec)


class FusedLoop:
    """The fused steps of one Experiment (its KinematicQP, Stepper and Pinocchio Data).

    :meth:`run` takes up to n steps and returns (steps taken, code, model steps taken): code is GO
    or the STOP_* code of the step that ended the run of steps; "model steps" counts the steps whose
    model update happened (the Stepper's step counter advances by it). ``rec`` (None: not
    recording) receives a row per step. For ``qp`` (which needs daqp's direct path,
    :func:`supported`), a failed solve ends with STOP_MODEL and daqp's exit flag in the loop
    state's L_MODEL_STATUS (0: a shape mismatch).
    """

    def __init__(self, kqp, stepper):
        if not supported(stepper):
            raise ValueError(f"no fused step for model {stepper.model!r} without daqp's direct path")
        self.kqp, self.stepper = kqp, stepper
        self.rec: np.ndarray | None = None
        data = kqp.data
        self._pin = (pin.computeJointJacobiansTimeVariation, kqp.model, data)
        oMi = data.oMi[kqp.parent_joint]
        # Pinocchio's memory, read in place
        self._views = (data.J, data.dJ, oMi.rotation, oMi.translation, data.ov[kqp.parent_joint].vector)
        self._jp = joint_addresses(kqp)
        self.table = self._table()
        self._no_rec = np.zeros((1, 1))  # "not recording" (robots.fused._record: fewer than 2 rows)
        if stepper._qp is None:
            from .fused_codegen import robot_module

            self._robot_stage = robot_module(stepper.spec).robot_stage

    def _table(self) -> np.ndarray:
        """The address table of the compiled step (T_*), checked against the arrays it stands for."""
        Jw, dJw, R, tp, ov = self._views
        kws, sws, block = self.kqp.ws, self.stepper._ws, self.stepper._noise_block
        if not (Jw.flags.f_contiguous and dJw.flags.f_contiguous and R.flags.f_contiguous and Jw.shape[0] == 6
                and R.shape == (3, 3) and tp.shape == (3,) and ov.shape == (6,) and block.flags.c_contiguous):
            raise ValueError("Pinocchio's data is not laid out as the fused step reads it")
        t = np.zeros(T_SIZE, dtype=np.int64)
        for slot, arr in ((T_KWS, kws), (T_SWS, sws), (T_J, Jw), (T_DJ, dJw), (T_R, R), (T_TP, tp), (T_OV, ov),
                          (T_NOISE, block)):
            if arr.dtype != np.float64:
                raise ValueError("the fused step reads float64 arrays only")
            t[slot] = arr.ctypes.data
        t[T_KWS_SIZE], t[T_SWS_SIZE], t[T_NV] = kws.size, sws.size, Jw.shape[1]
        t[T_NOISE_ROWS], t[T_NOISE_COLS] = block.shape
        t[T_JP], t[T_JP_SIZE] = self._jp[0].ctypes.data, self._jp[0].size
        qp = self.stepper._qp
        if qp is not None:
            t[T_QBUF], t[T_QBUF_SIZE] = qp.direct.buf.ctypes.data, qp.direct.buf.size
            t[T_HANDLE], t[T_HANDLE_SIZE] = qp.direct.handle.ctypes.data, qp.direct.handle.size
        self._block = block  # the table points at it: keep it (a reset may allocate a new one)
        return t

    def _pin_q(self, ls: np.ndarray, blocks: dict, stage: bool = False) -> np.ndarray:
        """The loop state's vector the Pinocchio call reads: q (nq = nv), else Pinocchio's configuration qc
        (nq ≠ nv, continuous joints), which the compiled step advances by integrate (robots.joint_config);
        ``stage``: those of the stage q (qs, qsc) of a multi-stage integrator."""
        split = ls[L_SPLIT] != 0.0
        o = blocks[("qsc" if split else "qs") if stage else ("qc" if split else "q")][0]
        return ls[o:o + (self.kqp.model.nq if split else self.kqp.n)]

    def run(self, n: int) -> tuple[int, int, int]:
        compute, model, data = self._pin
        rec = self.rec if self.rec is not None else self._no_rec
        st = self.stepper
        if st._noise_block is not self._block:  # a reset gave the noise a new block
            self.table = self._table()
        t = self.table
        nq = self.kqp.n
        x = st.y[:nq]
        ls = self.kqp.extra
        blocks = loop_blocks(nq)
        q = self._pin_q(ls, blocks)  # what Pinocchio reads: q, or its configuration qc when nq ≠ nv
        qs = self._pin_q(ls, blocks, stage=True)  # the stage q of a multi-stage integrator (or its qsc)
        code = GO
        i = 0
        if st._qp is not None:  # qp: daqp's direct path, bound to this experiment's H and ρ
            st._qp.direct.bind(self.kqp.snap.H, self.kqp.snap.rho)
            while i < n and code == GO:
                compute(model, data, q, x)
                code = qp_step_t(t, rec)
                i += 1
        else:
            step_fn = self._robot_stage
            stages = st.integrator.stages
            nz, block = st.noise, st._noise_block
            while i < n and code == GO:
                if st._sampled:  # a noise the kernel cannot evaluate (a user callable): sampled here
                    k = int(ls[L_K])
                    block[0] = nz.sample(k * st.dt, k)
                    row0, rows, step = 0, 1, 0
                elif st._next_row is not None:  # white noise: a run of consecutive rows of its block
                    row0, rows = nz.reserve(n - i)
                    step = 1
                else:  # no white part: the kernel reads row 0 of a dummy block (times 0)
                    row0, rows, step = 0, n - i, 0
                used = 0
                if stages == 1:
                    for j in range(rows):
                        compute(model, data, q, x)
                        code = step_fn(t, row0 + step * j, rec, 0)
                        used += 1
                        if code != GO:
                            break
                else:
                    for j in range(rows):
                        compute(model, data, q, x)
                        code = step_fn(t, row0 + step * j, rec, 0)
                        s = 1
                        while code == NEXT_STAGE:
                            compute(model, data, qs, x)
                            code = step_fn(t, row0 + step * j, rec, s)
                            s += 1
                        used += 1
                        if code != GO:
                            break
                if st._next_row is not None and not st._sampled:
                    nz.release(rows - used)  # rows reserved but not used go back
                i += used
        return i, code, i - (code in (STOP_SINGULAR_POSE, STOP_MODEL))

    # (run_plant repeats run's loop on purpose: the kinematic hot loop keeps no per-step plant branch)
    def run_plant(self, n: int, plant) -> tuple[int, int, int]:
        """:meth:`run` with a plant (robots.plant): after each step that applied u_k, the plant advances
        and its measured q replaces q_{k+1} = q_k + dt·u_k in the loop state (STOP_PLANT: it failed).
        The kinematic plant takes :meth:`run`, unchanged."""
        compute, model, data = self._pin
        rec = self.rec if self.rec is not None else self._no_rec
        st = self.stepper
        if st._noise_block is not self._block:
            self.table = self._table()
        t = self.table
        nq = self.kqp.n
        x = st.y[:nq]
        ls = self.kqp.extra
        blocks = loop_blocks(nq)
        o = blocks["q"][0]
        q = ls[o:o + nq]
        qp = self._pin_q(ls, blocks)
        split = ls[L_SPLIT] != 0.0
        qc, qmap = (ls[blocks[k][0]:blocks[k][0] + blocks[k][1]] for k in ("qc", "qmap"))
        qs = self._pin_q(ls, blocks, stage=True)
        o = blocks["u"][0]
        u = ls[o:o + nq]
        advance = plant.advance
        not_applied = (STOP_SINGULAR_POSE, STOP_MODEL, STOP_NONFINITE_Q)
        code = GO
        i = 0
        if st._qp is not None:
            st._qp.direct.bind(self.kqp.snap.H, self.kqp.snap.rho)
            while i < n and code == GO:
                compute(model, data, qp, x)
                code = qp_step_t(t, rec)
                i += 1
                if code not in not_applied:
                    if not advance(u, q):
                        code = STOP_PLANT
                    elif split:
                        config_of(q, qc, qmap)
            return i, code, i - (code in (STOP_SINGULAR_POSE, STOP_MODEL))
        step_fn = self._robot_stage
        nz, block = st.noise, st._noise_block
        while i < n and code == GO:
            if st._sampled:
                k = int(ls[L_K])
                block[0] = nz.sample(k * st.dt, k)
                row0, rows, step = 0, 1, 0
            elif st._next_row is not None:
                row0, rows = nz.reserve(n - i)
                step = 1
            else:
                row0, rows, step = 0, n - i, 0
            used = 0
            for j in range(rows):
                compute(model, data, qp, x)
                code = step_fn(t, row0 + step * j, rec, 0)
                s = 1
                while code == NEXT_STAGE:
                    compute(model, data, qs, x)
                    code = step_fn(t, row0 + step * j, rec, s)
                    s += 1
                used += 1
                if code not in not_applied:
                    if not advance(u, q):
                        code = STOP_PLANT
                    elif split:
                        config_of(q, qc, qmap)
                if code != GO:
                    break
            if st._next_row is not None and not st._sampled:
                nz.release(rows - used)
            i += used
        return i, code, i - (code in (STOP_SINGULAR_POSE, STOP_MODEL))


def joint_addresses(kqp) -> tuple[np.ndarray, list]:
    """(addresses, the views they point at) of each capsule's joint in Pinocchio's Data: 3 per capsule
    (oMi[j].rotation, oMi[j].translation, ov[j]); at least one entry (a valid array when there are none)."""
    data, views = kqp.data, []
    caps = kqp._v["caps"] if kqp.layout.pairs else np.zeros((0, 9))
    addr = np.zeros(max(1, 3 * caps.shape[0]), dtype=np.int64)
    for k in range(caps.shape[0]):
        j = int(caps[k, 0])
        M = data.oMi[j]
        arrs = (M.rotation, M.translation, data.ov[j].vector)
        if not (arrs[0].flags.f_contiguous and arrs[0].shape == (3, 3)):
            raise ValueError("Pinocchio's data is not laid out as the fused step reads it")
        for i, a in enumerate(arrs):
            addr[3 * k + i] = a.ctypes.data
        views.append(arrs)
    return addr, views


SELF_CHECK_TOL = 1e-12  # relative: the fused snapshot reads Pinocchio's Data in place (bit for bit expected)


def self_check(kqp, views, q, x, q_config=None) -> float:
    """The fused snapshot's p, J, J̇ at (q, x) against Pinocchio's own API; returns the largest relative
    difference. The fused step reads ``data.J``, ``data.dJ``, ``oMi`` and ``ov`` through raw addresses
    (``_table``), which holds for the Pinocchio versions it was checked on: this is the check that
    it still holds for the one installed (``robots.control.Experiment`` runs it at the start).
    q: the joint coordinates (nv); q_config: Pinocchio's configuration of q (None: q itself, nq = nv)."""
    from .fused import S_DJ, S_J, S_P, snapshot
    from .kinematic_qp import seg

    model, data, fid = kqp.model, kqp.data, kqp.frame_id
    qpin = q if q_config is None else q_config
    pin.computeJointJacobiansTimeVariation(model, data, qpin, x)
    Jw, dJw, R, tp, ov = views
    snapshot(kqp.ws, q, x, 0.0, Jw, dJw, R, tp, ov, joint_addresses(kqp)[0])
    n = kqp.n
    got = (seg(kqp.ws, S_P).copy(), seg(kqp.ws, S_J).reshape((3, n)).copy(), seg(kqp.ws, S_DJ).reshape((3, n)).copy())
    pin.updateFramePlacements(model, data)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    ref = (data.oMf[fid].translation.copy(), pin.getFrameJacobian(model, data, fid, lwa)[:3],
           pin.getFrameJacobianTimeVariation(model, data, fid, lwa)[:3])
    worst = 0.0
    for a, b in zip(got, ref, strict=True):
        scale = max(float(np.max(np.abs(b))), 1e-300)
        worst = max(worst, float(np.max(np.abs(a - b))) / scale)
    return worst


def supported(stepper) -> bool:
    """A fused step exists for every network model, and for ``qp`` with daqp's direct path."""
    return stepper._qp is None or stepper._qp.direct is not None
