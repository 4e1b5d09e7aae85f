"""Time integrators of the networks' ODE ẏ = R(y, t): forward Euler (the paper's §4), and ours.

The paper integrates by forward Euler (§4: "discretized using the forward Euler method"); the
others are additions of ours, labelled "(ours)" in the lab. An integrator is *data*: an explicit
Runge–Kutta tableau (c, A, b) plus the coefficients β of an optional multistep term on the past
increments Δ_j = y_{j+1} − y_j. One compiled stage function (``solvers.codegen``) runs all of them:

    k_s     = R(y_k + dt Σ_{j<s} A[s][j] k_j,  t_k + c_s dt)           s = 0 … S−1
    Δ_k     = dt Σ_s b_s k_s + Σ_h β_h Δ_{k−1−h}
    y_{k+1} = y_k + Δ_k

so the model never knows which integrator drives it. ``step`` below is the same map in plain
numpy (the reference of the tests).

* ``euler``        S = 1, b = (1): y_{k+1} = y_k + dt ẏ_k, bit for bit the former kernel.
* ``rk4``          the classical four-stage Runge–Kutta method (Kutta 1901), order 4.
* ``taylor-zhang`` the 4-instant Taylor–Zhang discretisation of discrete-time ZNN,
                   ẏ_k ≈ (2y_{k+1} − 3y_k + 2y_{k−1} − y_{k−2}) / (2τ), i.e.
                   y_{k+1} = (3/2)y_k − y_{k−1} + (1/2)y_{k−2} + τ ẏ_k
                   (Y. Zhang, L. Jin, D. Guo, Y. Yin, Y. Chou, "Taylor-type 1-step-ahead numerical
                   differentiation rule for first-order derivative approximation and ZNN
                   discretization", J. Comput. Appl. Math. 273 (2015) 29–40). Written on increments:
                   Δ_k = τ ẏ_k + ½Δ_{k−1} − ½Δ_{k−2}. Truncation error O(τ³) per step, so global
                   order 2. Start-up: the first two steps (k = 0, 1), before Δ_{k−2} exists, are
                   forward-Euler steps. On ẏ = −γy (h = γτ) it is zero-stable and convergent for
                   h ∈ (0, 1): z³ − (3/2 − h)z² + z − ½ has its roots in the unit disc exactly there
                   (at h = 1 it is (z − ½)(z² + 1), roots ±i on the circle); fastest decay at h ≈ 0.24
                   (spectral radius 0.794). Measured by the roots and by simulation through the
                   Stepper in tests/test_integrators.py.
* ``rk45``         scipy's ``solve_ivp`` (Dormand–Prince 5(4), adaptive step; ``rtol``/``atol``),
                   §4 only (``solvers.stepping.simulate``), sampled on the dt grid. Not available in
                   the robot loop (its adaptive step would need the arm's state rolled back), nor with
                   white noise (a per-step random sample has no meaning for an adaptive step).
* ``backward-euler`` (ours) implicit Euler with Newton and a finite-difference Jacobian of the compiled
                   ẏ: the stiff-capable reference that finishes where rk45 crawls (``solvers.stiff``),
                   §4 only, same restrictions as rk45.

Stage times that fall on or across t_c (the singular gains 1/(t_c − t), the t ≥ t_c branch of eq.
13): every model evaluates its gain at the *stage* time t_s with the rules of ``solvers.params``
(pre-t_c branch while t_s < t_c − dt/2, divisors floored at dt, dt being the outer step; rk45:
the output grid's dt). A later stage's time is t_s = t_k + c_s dt + 1e-9 dt
(``solvers.kernel.stage_time``): an RK4 step from t_k = t_c − dt has its midpoint stages exactly on
the test t_s < t_c − dt/2, where round-off alone would pick the branch (measured: pre-t_c at
(t_c, dt) = (0.01, 2e-4) and (1, 1e-3), post at (0.01, 1e-4)); the nudge puts such a tie on the
post-t_c side, always. No stage divides by less than dt.
Noise at stage times: the deterministic parts (constant, cos t) are evaluated at t_s; the white
part is one sample per step, held over the step's stages. FO-GNN's y_{i−1} is the previous step's
state during all stages.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_STAGES, MAX_HISTORY = 4, 2
STAGE_NUDGE = 1e-9  # × dt, added to a later stage's time (solvers.kernel.stage_time; the docstring)
# (c, A (row-major, MAX_STAGES²), b, β) packed into the kernel's workspace header after these slots
TABLEAU_SIZE = MAX_STAGES + MAX_STAGES * MAX_STAGES + MAX_STAGES + MAX_HISTORY


@dataclass(frozen=True)
class Integrator:
    """An explicit RK tableau plus a multistep term on past increments (module docstring)."""

    name: str
    display: str
    order: int  # the global order of accuracy on smooth problems
    c: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    beta: tuple[float, ...] = ()
    source: str = ""
    ours: bool = True

    @property
    def stages(self) -> int:
        return len(self.b)

    @property
    def startup(self) -> int:
        """Steps taken by forward Euler before the multistep term has its history."""
        return len(self.beta)

    def packed(self) -> np.ndarray:
        """The tableau as the kernel reads it (TABLEAU_SIZE floats)."""
        out = np.zeros(TABLEAU_SIZE)
        S = self.stages
        out[:S] = self.c
        for i, row in enumerate(self.a):
            out[MAX_STAGES + i * MAX_STAGES:MAX_STAGES + i * MAX_STAGES + len(row)] = row
        o = MAX_STAGES + MAX_STAGES * MAX_STAGES
        out[o:o + S] = self.b
        out[o + MAX_STAGES:o + MAX_STAGES + len(self.beta)] = self.beta
        return out

    def step(self, y, rhs, t: float, dt: float, history: list | None = None) -> np.ndarray:
        """y_{k+1} from y_k = ``y`` (plain numpy reference). ``history``: past increments, newest first
        (updated in place); None or too short → the Euler start-up step."""
        ks: list[np.ndarray] = []
        for s in range(self.stages):
            ys = y + dt * sum((self.a[s][j] * ks[j] for j in range(s)), np.zeros_like(y)) if s else y
            ts = t + self.c[s] * dt + (STAGE_NUDGE * dt if self.c[s] > 0 else 0.0)  # solvers.kernel.stage_time
            ks.append(np.asarray(rhs(ys, ts), dtype=np.float64))
        hist = history if history is not None else []
        if len(hist) < len(self.beta):
            inc = dt * ks[0]
        else:
            inc = dt * sum((self.b[s] * ks[s] for s in range(self.stages)), np.zeros_like(y))
            for h, bh in enumerate(self.beta):
                inc = inc + bh * hist[h]
        if history is not None:
            history.insert(0, inc)
            del history[len(self.beta):]
        return y + inc


INTEGRATORS: dict[str, Integrator] = {}
ODE_INTEGRATORS = ("rk45", "backward-euler")  # §4 only: scipy's solve_ivp (the docstring); ours: solvers.stiff


def register(integ: Integrator) -> Integrator:
    if integ.stages > MAX_STAGES or len(integ.beta) > MAX_HISTORY:
        raise ValueError(f"integrator {integ.name}: at most {MAX_STAGES} stages and {MAX_HISTORY} history terms")
    INTEGRATORS[integ.name] = integ
    return integ


EULER = register(Integrator("euler", "forward Euler", 1, (0.0,), ((),), (1.0,),
                            source="the paper's §4 (forward Euler)", ours=False))
register(Integrator("rk4", "RK4", 4, (0.0, 0.5, 0.5, 1.0), ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
                    (1 / 6, 1 / 3, 1 / 3, 1 / 6), source="classical Runge–Kutta (Kutta 1901)"))
register(Integrator("taylor-zhang", "Taylor–Zhang (4-instant)", 2, (0.0,), ((),), (1.0,), (0.5, -0.5),
                    source="Zhang, Jin, Guo, Yin, Chou, J. Comput. Appl. Math. 273 (2015) 29–40"))

ALL_INTEGRATORS = tuple(INTEGRATORS) + ODE_INTEGRATORS


def get_integrator(name: str, *, robot: bool = False) -> Integrator | None:
    """The registered integrator ``name`` (None for rk45, which ``simulate`` runs through scipy)."""
    if name in INTEGRATORS:
        return INTEGRATORS[name]
    if name in ODE_INTEGRATORS:
        if robot:
            raise ValueError(f"integrator {name!r} is not available in the robot loop (its adaptive step would "
                             f"need the arm rolled back); valid there: {', '.join(INTEGRATORS)}")
        return None
    raise ValueError(f"unknown integrator {name!r}; valid: {', '.join(ALL_INTEGRATORS)}")
