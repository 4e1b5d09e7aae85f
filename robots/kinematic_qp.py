"""The kinematic-control TVQP of paper §5, eq. (26)–(27), written in solvers' terms.

    min  ½ q̇ᵀq̇ + ρᵀq̇        s.t.  J(q) q̇ = ẇ(t),   q⁻ ≤ q ≤ q⁺,   q̇⁻ ≤ q̇ ≤ q̇⁺        (eq. 26)

maps to eq. (2) with x = q̇, H = I, ρ = ι(q − q₀), A = J, b = ẇ, C = [I; −I], d = [d⁺; −d⁻]:
the joint-position limits enter through the velocity bounds d⁻(q) ≤ q̇ ≤ d⁺(q) of eq. (27),

    d⁻ = q̇⁻                       for q ∈ [ξ₁, q⁺],      d⁻ = q̇⁻ (1 − ϱ₁(q))  for q ∈ [q⁻, ξ₁]
    d⁺ = q̇⁺                       for q ∈ [q⁻, ξ₂],      d⁺ = q̇⁺ (1 − ϱ₂(q))  for q ∈ [ξ₂, q⁺]
    ϱ₁(x) = sin²(½π sin²(½π (x − ξ₁)/ξ₃)),   ϱ₂(x) = sin²(½π sin²(½π (x − ξ₂)/ξ₄))
    ξ₁ = κ₁ q⁻,  ξ₂ = κ₂ q⁺,  ξ₃ = q⁻ − ξ₁,  ξ₄ = q⁺ − ξ₂,  0 < κ₁, κ₂ < 1

so the admissible velocity towards a limit falls smoothly to 0 at the limit. J is the 3×n
position Jacobian of the end-effector frame (Pinocchio, LOCAL_WORLD_ALIGNED); n = the model's nv.

Any serial chain (robots.arms; ours): the TVQP is posed in velocity space, x = q̇ ∈ ℝ^nv, and q in
ρ and eq. (27) means the nv joint coordinates (a continuous joint's angle θ; Pinocchio's
configuration, nq = 2 for it, only feeds the kinematics). C = [I; −I] is kept for every joint (p = 2n
rows): a joint with position limits gets eq. (27)'s d±(q); a joint without (continuous) the constant
bounds d± = q̇± (its smoothing zones are empty: ``smoothing_zones`` sets ξ₁ = −∞, ξ₂ = +∞). We keep
the rows rather than drop them so that the TVQP's shape stays (n, 3, 2n) for every arm (the
compiled step, the guard and the readouts assume it) and the velocity bound still binds.

The soft task (``task="soft"``; NOT in the paper, ours, off by default) puts a slack s ∈ R³ on
the end-effector task, with weight μ = ``task_weight``:

    min  ½ q̇ᵀq̇ + ρᵀq̇ + (μ/2) sᵀs    s.t.  J(q) q̇ − s = ẇ(t),   d⁻(q) ≤ q̇ ≤ d⁺(q)      (soft)

i.e. eq. (2) with x = [q̇; s] (n + 3), H = diag(I, μI), ρ = [ι(q − q₀); 0], A = [J, −I], b as
above, C = [I 0; −I 0], d as above. It is always feasible (q̇ = 0, s = −b; d⁻ ≤ 0 ≤ d⁺ always)
and A has full row rank at every pose (the −I block), so every model runs on it unchanged: it is
just another TVQP for ``solvers``. As μ → ∞ it tends to the hard task; s = J q̇ − ẇ is the
end-effector velocity the arm fails to follow.

Time derivatives for the ZNN-type models (eq. 7's N and σ), along the current q̇ = x:
  Ȧ = J̇(q, q̇) (Pinocchio's frame Jacobian time variation), ρ̇ = ι q̇, ḃ = ẅ,
  ḋ± = q̇± · (−ϱ′(q)) q̇ inside the smoothing zones (chain rule of eq. 27), 0 elsewhere; Ḣ = Ċ = 0.

Choices where the paper is silent (the defaults live in ``robots.control.ExperimentConfig``):

* ``limit_center`` – eq. (27)'s ξ₁ = κ₁q⁻, ξ₂ = κ₂q⁺ measure κ from 0 and assume q⁻ < 0 < q⁺.
  The Panda's joint 4 (q ∈ [−3.07, −0.07]) breaks that (ξ₂ = κ₂q⁺ would lie *above* q⁺), and so
  does its joint 6 (q⁻ = −0.0175). We generalise by measuring κ from a centre c:
  ξ₁ = c + κ₁(q⁻ − c), ξ₂ = c + κ₂(q⁺ − c) (ξ₃, ξ₄ as in eq. 27). "paper": c = 0 where
  q⁻ < 0 < q⁺ (eq. 27 literally) and c = (q⁻ + q⁺)/2 for the other joints; "midpoint":
  c = (q⁻ + q⁺)/2 for every joint.
* Outside [q⁻, q⁺] (possible only after a forward-Euler overshoot) ϱ is held at 1, i.e. the
  bound towards the violated limit stays 0.
* ``kp`` – optional position feedback b = ẇ + k_p (w − f(q)), ḃ = ẅ + k_p (ẇ − J q̇) (an
  extension; k_p = 0 is the paper's eq. 26).
* The singularity measure is σ_min(J), the smallest singular value of the 3×n position Jacobian,
  from the eigenvalues of the 3×3 matrix J Jᵀ.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numba import njit

from solvers import Snapshot

from .obstacles import checked_rows
from .paths import PRM_SIZE
from .tasks import Layout
from .tasks.compiled import any_task, task_rows
from .tasks.joint_limits import LIMIT_CENTERS, _bounds_into, smoothing_zones  # noqa: F401 - re-exported
from .tasks.obstacles import gather_joint_data, pack_capsules
from .workspace import (  # noqa: F401
    K_ACC0,
    K_AMAXDT,
    K_DMIN,
    K_DS,
    K_GAIN,
    K_HEADER,
    K_IOTA,
    K_KP,
    K_M,
    K_N,
    K_NCAP,
    K_NOBS,
    K_NX,
    K_OBS0,
    K_P,
    K_PATH,
    K_POSE,
    K_SIGMA,
    K_THETA,
    SEG,
    SEGMENTS,
    seg,
    segment_sizes,
)

TRACKS = ("position", "pose")  # the end-effector task (robots.tasks.position / robots.tasks.pose, ours)


def task_layout(n: int, track: str, capsules, spheres, accel_max, user_tasks=()) -> Layout:
    """The rows of the chosen tasks (robots.tasks.Layout); ValueError for an unknown track."""
    if track not in TRACKS:
        raise ValueError(f"unknown track {track!r}; valid: {', '.join(TRACKS)}")
    return Layout(n, pose=track == "pose", accel=accel_max is not None, pairs=len(capsules) * len(spheres),
                  user_eq=sum(t.eq_rows for t in user_tasks), user_ineq=sum(t.ineq_rows for t in user_tasks))
TASKS = ("hard", "soft")  # eq. (26) (the paper) / with the slack of the module docstring (ours)


@njit(cache=True)
def _assemble(q, x, q0, iota, J6, dJ6, p, w, wd, wdd, kp, vmin, vmax, xi1, xi2, xi3, xi4,
              rho, drho, A, dA, b, db, d, dd):
    """Fill the Snapshot arrays in place. Returns σ_min(J)² (smallest eigenvalue of J Jᵀ)."""
    n = q.shape[0]
    for i in range(n):
        rho[i] = iota * (q[i] - q0[i])
        drho[i] = iota * x[i]
    for r in range(3):
        jx = 0.0
        for j in range(n):
            A[r, j] = J6[r, j]
            dA[r, j] = dJ6[r, j]
            jx += J6[r, j] * x[j]
        b[r] = wd[r] + kp * (w[r] - p[r])
        db[r] = wdd[r] + kp * (wd[r] - jx)
    _bounds_into(q, x, vmin, vmax, xi1, xi2, xi3, xi4, d, dd)
    # smallest eigenvalue of the symmetric 3×3 G = J Jᵀ (trigonometric method)
    g00 = g01 = g02 = g11 = g12 = g22 = 0.0
    for j in range(n):
        a0, a1, a2 = J6[0, j], J6[1, j], J6[2, j]
        g00 += a0 * a0
        g01 += a0 * a1
        g02 += a0 * a2
        g11 += a1 * a1
        g12 += a1 * a2
        g22 += a2 * a2
    p1 = g01 * g01 + g02 * g02 + g12 * g12
    tr = (g00 + g11 + g22) / 3.0
    if p1 == 0.0:
        return min(g00, min(g11, g22))
    p2 = (g00 - tr) ** 2 + (g11 - tr) ** 2 + (g22 - tr) ** 2 + 2.0 * p1
    pp = math.sqrt(p2 / 6.0)
    b00, b11, b22 = (g00 - tr) / pp, (g11 - tr) / pp, (g22 - tr) / pp
    b01, b02, b12 = g01 / pp, g02 / pp, g12 / pp
    detb = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02)
    half_det = max(-1.0, min(1.0, detb / 2.0))
    phi = math.acos(half_det) / 3.0
    return tr + 2.0 * pp * math.cos(phi + 2.0 * math.pi / 3.0)


# the workspace layout (K_*, SEGMENTS, seg) lives in robots.workspace; re-exported here

class _Segment:
    """A KinematicQP attribute that is a view of its workspace: assigning copies into it."""

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, objtype=None):
        return self if obj is None else obj._v[self.name]

    def __set__(self, obj, value):
        obj._v[self.name][...] = value


class KinematicQP:
    """Builds the eq. (26)–(27) Snapshot from (q, q̇, t) into ONE preallocated solvers.Snapshot.

    Parameters
    ----------
    model : pinocchio.Model of the arm (n = nv; nq may differ: continuous joints).
    ee_frame_id : id of the end-effector frame in ``model``.
    path : a :class:`robots.paths.Path` (w, ẇ, ẅ).
    q0 : initial joint coordinates q₀ (nv; ρ = ι(q − q₀)).
    q_lower, q_upper : joint-position limits q⁻, q⁺ [rad] (±inf: none, a continuous joint).
    qdot_max : joint-velocity bound, q̇± = ±qdot_max [rad/s] (scalar or (n,)).
    iota, kappa1, kappa2, kp, limit_center : see the module docstring.
    task : "hard" (eq. 26) or "soft" (ours; x = [q̇; s]); task_weight : μ > 0 of the soft task.
    data : the experiment's one pinocchio.Data (None: a new one). Every method writes into it;
        :meth:`update` recomputes everything it reads, so no state leaks between calls.
    extra : floats appended to the workspace for the caller (``self.extra``; the experiment keeps
        its loop state there, so the compiled step takes one array for both).

    Everything lives in one float64 workspace ``ws`` (the segments of ``SEGMENTS``): ``q0``, ``vmin``,
    ``vmax``, ``xi1`` … ``xi4``, ``w``, ``wd``, ``wdd``, ``p`` and the Snapshot's arrays are views
    of it (assigning one of the first eight copies into the workspace), read by the fused step.
    """

    q0, vmin, vmax, xi1, xi2, xi3, xi4 = (_Segment() for _ in range(7))

    def __init__(self, model: pin.Model, ee_frame_id: int, path, q0, q_lower, q_upper,
                 qdot_max, iota: float, kappa1: float, kappa2: float, kp: float = 0.0,
                 limit_center: str = "paper", task: str = "hard", task_weight: float = 1e4,
                 data: pin.Data | None = None, extra: int = 0, *, track: str = "position", capsules=(),
                 spheres=(), obstacle_gain: float = 5.0, safety_distance: float = 0.02,
                 accel_max: float | None = None, dt: float = 1e-3, user_tasks=()):
        n = model.nv
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; valid: {', '.join(TASKS)}")
        if not (isinstance(task_weight, (int, float)) and math.isfinite(task_weight) and task_weight > 0):
            raise ValueError(f"task_weight μ must be a finite number > 0, got {task_weight!r}")
        self.model = model
        self.data = model.createData() if data is None else data
        self.task, self.task_weight = task, float(task_weight)
        self.frame_id = int(ee_frame_id)
        self.path = path
        self.n = n
        lay = self.layout = task_layout(n, track, capsules, spheres, accel_max, user_tasks)
        m, p = lay.m, lay.p
        self.m = m
        nx = n + m if task == "soft" else n  # decision variables: q̇, and the slack s of the soft task
        self.nx = nx
        prm = getattr(path, "prm", None)
        sizes = segment_sizes(n, nx, m, p, int(extra), PRM_SIZE if prm is None else max(PRM_SIZE, len(prm)),
                              len(capsules), len(spheres))
        offs = np.cumsum((K_HEADER + len(SEGMENTS) + 1, *sizes))
        ws = self.ws = np.zeros(int(offs[-1]))
        ws[K_HEADER:K_HEADER + len(SEGMENTS) + 1] = offs
        ws[K_N], ws[K_NX] = n, nx
        ws[K_M], ws[K_P] = m, p
        shapes = {"H": (nx, nx), "A": (m, nx), "C": (p, nx), "dH": (nx, nx), "dA": (m, nx),
                  "dC": (p, nx), "J": (3, n), "dJ": (3, n), "caps": (len(capsules), 9),
                  "jd": (len(capsules), 18), "obs": (len(spheres), 7), "frot": (3, 3), "Rd": (3, 3)}
        v = {name: ws[offs[i]:offs[i + 1]].reshape(shapes.get(name, (sizes[i],)))
             for i, name in enumerate(SEGMENTS)}
        self._v = v
        v["q0"][:] = np.asarray(q0, dtype=np.float64).reshape(n)
        self.q_lower = np.array(q_lower, dtype=np.float64).reshape(n)
        self.q_upper = np.array(q_upper, dtype=np.float64).reshape(n)
        vmax = np.broadcast_to(np.asarray(qdot_max, dtype=np.float64), (n,))
        if not np.all(vmax > 0):
            raise ValueError(f"qdot_max must be > 0 rad/s, got {qdot_max}")
        if not (iota >= 0 and math.isfinite(iota)):
            raise ValueError(f"iota must be ≥ 0, got {iota}")
        if not (kp >= 0 and math.isfinite(kp)):
            raise ValueError(f"kp must be ≥ 0, got {kp}")
        v["vmax"][:] = vmax
        v["vmin"][:] = -vmax
        self.iota, self.kp = float(iota), float(kp)
        ws[K_IOTA], ws[K_KP] = self.iota, self.kp
        for name, arr in zip(("xi1", "xi2", "xi3", "xi4"), smoothing_zones(self.q_lower, self.q_upper, kappa1,
                                                                           kappa2, limit_center), strict=True):
            v[name][:] = arr
        # the end-effector frame: its parent joint's placement (Pinocchio's oMi) times this offset;
        # ``support`` flags the velocity indices of the joints that move the frame (the J columns)
        frame = model.frames[self.frame_id]
        self.parent_joint = int(frame.parentJoint)
        v["frame"][:] = frame.placement.translation
        for j in model.supports[self.parent_joint]:
            if j > 0:
                jm = model.joints[j]
                v["support"][jm.idx_v:jm.idx_v + jm.nv] = 1.0
        code = getattr(path, "code", -1)
        ws[K_PATH] = code
        if prm is not None:
            v["path"][:len(prm)] = prm
        v["H"][:] = np.eye(nx)
        v["H"][n:, n:] *= self.task_weight
        if task == "soft":
            v["A"][:, n:] = -np.eye(m)  # the slack block (constant; _assemble fills A[:, :n])
        v["C"][:2 * n, :n] = np.vstack([np.eye(n), -np.eye(n)])
        self.user_tasks = tuple(user_tasks)
        self.u_prev = np.zeros(n)  # the last applied q̇ (the acceleration limit; Experiment binds its own)
        self._setup_tasks(track, capsules, spheres, obstacle_gain, safety_distance, accel_max, dt, q0)
        self.snap = Snapshot(**{name: v[name] for name in ("H", "rho", "A", "b", "C", "d", "dH", "drho", "dA",
                                                             "db", "dC", "dd")})
        self.w, self.wd, self.wdd = v["w"], v["wd"], v["wdd"]
        self.p = v["p"]  # f(q): end-effector position of the last update
        self.extra = v["extra"]  # the caller's floats (the experiment's loop state, robots.fused)
        self._lwa = pin.LOCAL_WORLD_ALIGNED

    def _setup_tasks(self, track, capsules, spheres, gain, ds, accel_max, dt, q0) -> None:
        """The workspace's header and segments of the tasks beyond eq. (26)–(27) (robots.tasks)."""
        ws, v, lay, n = self.ws, self._v, self.layout, self.n
        if not (isinstance(gain, (int, float)) and math.isfinite(gain) and gain > 0):
            raise ValueError(f"obstacle_gain ξ must be a finite number > 0 [1/s], got {gain!r}")
        if not (isinstance(ds, (int, float)) and math.isfinite(ds) and ds >= 0):
            raise ValueError(f"safety_distance must be a finite number ≥ 0 [m], got {ds!r}")
        self.track = track
        # 1: R_d held at R(q₀); 2: R_d(t) of a waypoint CSV's orientations (robots.waypoints, compiled.POSE_FOLLOW)
        ws[K_POSE] = (2.0 if getattr(self.path, "has_orientation", False) else 1.0) if lay.pose else 0.0
        v["frot"][:] = self.model.frames[self.frame_id].placement.rotation
        if lay.pose and self.model.nq == n:  # the target orientation: held at R(q₀) (nq ≠ nv: hold_orientation)
            self.hold_orientation(q0)
        if accel_max is not None:
            if not (math.isfinite(accel_max) and accel_max > 0):
                raise ValueError(f"accel_max must be a finite number > 0 [rad/s²] (or None: off), got {accel_max!r}")
            ws[K_AMAXDT] = float(accel_max) * float(dt)
            v["C"][lay.accel_row0:lay.obstacle_row0, :n] = np.vstack([np.eye(n), -np.eye(n)])
        ws[K_ACC0], ws[K_OBS0] = lay.accel_row0, lay.obstacle_row0
        ws[K_GAIN], ws[K_DS] = float(gain), float(ds)
        ws[K_NCAP], ws[K_NOBS] = len(capsules), len(spheres)
        ws[K_DMIN] = math.inf
        if len(capsules) and len(spheres):
            v["caps"][:] = pack_capsules(capsules, self.model)
            v["obs"][:] = np.array([s.as_array() for s in spheres]).reshape(-1, 7)
        self._tasks = any_task(ws)

    def hold_orientation(self, q_config) -> None:
        """R_d ← the end-effector frame's rotation at Pinocchio configuration ``q_config`` (track="pose")."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q_config, dtype=np.float64))
        self._v["Rd"][:] = self.data.oMf[self.frame_id].rotation

    def set_obstacles(self, spheres) -> None:
        """The run's spheres ← ``spheres`` (as many as it has; checked: robots.obstacles.checked_rows): the next
        update reads them (the lab's dragged obstacles). ValueError naming ``obstacles``."""
        self._v["obs"][...] = checked_rows(spheres, self._v["obs"].shape[0])

    @property
    def orientation_error(self) -> float:
        """‖log3(R_d R(q)ᵀ)‖ [rad] of the last update (track="pose" only; NaN otherwise)."""
        return float(self.ws[K_THETA]) if self.layout.pose else float("nan")

    @property
    def min_distance(self) -> float:
        """The smallest capsule–sphere distance of the last update [m] (inf without obstacles)."""
        return float(self.ws[K_DMIN])

    @property
    def sigma_min(self) -> float:
        """σ_min(J) of the last update."""
        return float(self.ws[K_SIGMA])

    @sigma_min.setter
    def sigma_min(self, value: float) -> None:
        self.ws[K_SIGMA] = value

    @property
    def dims(self) -> tuple[int, int, int]:
        """(n_x, m, p) of the TVQP: n_x = n (hard) or n + m (soft); m = 3 (position) or 6 (pose), + user
        rows; p = 2n (eq. 27) [+ 2n acceleration] [+ one per capsule–sphere pair] + user rows."""
        return self.nx, self.m, self.layout.p

    def update(self, q: np.ndarray, qdot: np.ndarray, t: float, qv: np.ndarray | None = None) -> Snapshot:
        """Fill and return the (shared) snapshot at (q, q̇ = qdot, t); also sets p, w, σ_min.

        q is Pinocchio's configuration (nq); qdot is the arm's q̇ (n = nv entries: for the soft task
        the first n of x = [q̇; s]); qv the joint coordinates (nv, robots.arms) that ρ = ι(q − q₀)
        and eq. (27) read: None → q itself (an arm with nq = nv).
        """
        model, data, fid = self.model, self.data, self.frame_id
        pin.computeJointJacobiansTimeVariation(model, data, q, qdot)  # FK, J and J̇ of every joint
        self.p[:] = pin.updateFramePlacement(model, data, fid).translation
        J6 = pin.getFrameJacobian(model, data, fid, self._lwa)
        dJ6 = pin.getFrameJacobianTimeVariation(model, data, fid, self._lwa)
        self.path.eval_into(t, self.w, self.wd, self.wdd)
        s = self.snap
        lam = _assemble(q if qv is None else qv, qdot, self.q0, self.iota, J6, dJ6, self.p, self.w, self.wd,
                        self.wdd, self.kp,
                        self.vmin, self.vmax, self.xi1, self.xi2, self.xi3, self.xi4,
                        s.rho, s.drho, s.A, s.dA, s.b, s.db, s.d, s.dd)
        self.sigma_min = math.sqrt(lam) if lam > 0.0 else 0.0
        if self._tasks:  # the rows of pose, the acceleration limit, the obstacles (robots.tasks)
            if self.layout.pairs:
                gather_joint_data(data, self._v["caps"], self._v["jd"])
            task_rows(self.ws, qdot, t, data.J, data.dJ, data.oMi[self.parent_joint].rotation, self.u_prev)
        if self.user_tasks:
            self._user_rows(q, qdot, t)
        return s

    def _user_rows(self, q, qdot, t) -> None:
        """Each user task (robots.tasks.UserTask) fills its own rows, after the compiled ones."""
        s, lay = self.snap, self.layout
        self.q, self.x, self.t = q, qdot, t
        er, ir = lay.m_track, lay.user_row0
        for task in self.user_tasks:
            e, i = er + task.eq_rows, ir + task.ineq_rows
            task.fill(self, s.A[er:e], s.b[er:e], s.dA[er:e], s.db[er:e], s.C[ir:i], s.d[ir:i], s.dC[ir:i],
                      s.dd[ir:i])
            er, ir = e, i

    def velocity_bounds(self, q, qdot=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(d⁻, d⁺, ḋ⁻, ḋ⁺) of eq. (27) at q (ḋ along q̇ = qdot; zeros if None)."""
        q = np.ascontiguousarray(q, dtype=np.float64).reshape(self.n)
        qd = np.zeros(self.n) if qdot is None else np.ascontiguousarray(qdot, dtype=np.float64).reshape(self.n)
        d, dd = np.zeros(2 * self.n), np.zeros(2 * self.n)
        _bounds_into(q, qd, self.vmin, self.vmax, self.xi1, self.xi2, self.xi3, self.xi4, d, dd)
        n = self.n
        return -d[n:], d[:n].copy(), -dd[n:], dd[:n].copy()

    def in_band(self, q) -> np.ndarray:
        """(n,) bool: joint i lies inside its eq. (27) smoothing band (q < ξ₁ or q > ξ₂) at q."""
        q = np.asarray(q, dtype=np.float64).reshape(self.n)
        return (q < self.xi1) | (q > self.xi2)

    def ee_position(self, q) -> np.ndarray:
        """f(q), the end-effector position (in the experiment's Data; update() recomputes it)."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=np.float64))
        return self.data.oMf[self.frame_id].translation.copy()

    def jacobian(self, q) -> np.ndarray:
        """J(q), the 3×n position Jacobian (in the experiment's Data)."""
        pin.computeJointJacobians(self.model, self.data, np.asarray(q, dtype=np.float64))
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobian(self.model, self.data, self.frame_id, self._lwa)[:3].copy()
