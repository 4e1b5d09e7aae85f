"""The recurrent neural networks of §2.2 and Table 1, as right-hand sides ẏ = R(y, t).

Gradient type (explicit ẏ; noise δ enters additively on ẏ, see ``params``):

* ``gnn``        – eq. (6⁺):  ẏ = −γ Mᵀε.
* ``fo-gnn``     – Table 1 row 1:  ẏ = −γ Mᵀε / Γ(2−α) ⊙ |y_i − y_{i−1} + ε_fo|^{1−α}.
* ``pragnn``     – Table 1 row 2:  ẏ = −k(t) Mᵀε − γ₂ Mᵀε − γ₃ Mᵀε / ‖Mᵀε‖.
* ``nifznn``     – Table 1 row 4:  ẏ = −Mᵀε/‖Mᵀε‖² · (εᵀ ∂ε/∂t + γ‖ε‖²/2).

Zeroing type (implicit; eq. 8 and eq. 12):  M ẏ = −N y − σ − γ(t) Φ(ε) + δ(t),  N y + σ = ∂ε/∂t.

* ``znn``           – eq. (7)/(8), linear activation Φ(x) = x, γ(t) = γ.
* ``sptc-nt-znn``   – Table 1 row 3, γ(t) = γ:
      Φ(x) = x/(t_c − t)                           for t < t_c
      Φ(x) = x + |x|^p sign(x) + ξ sign(x)         for t ≥ t_c          (element-wise)
* ``ptc-foznn``     – Table 1 row 5, γ(t) = γ t^{α−1} (eq. 12):
      Φ(x) = π/(2κγ t_c^α) (‖x‖^{1−κ} + ‖x‖^{1+κ}) x/‖x‖
* ``sptc-an-foznn`` – eq. (12)–(13), Table 1 row 6, γ(t) = γ t^{α−1}:
      Φ(x) = 1/(γ t_c^{α−1}) (x/(t_c − t) + γ‖x‖²/(t_c − t)² · x/‖x‖)                    t < t_c
      Φ(x) = 1/(γ t^{α−1}) (x/(t_p − t) + (ζ + γ t^{α−1}‖x‖²/(t_p − t)²) · x/‖x‖)      t ≥ t_c
      t_p = (1 − exp(−π/(2√(ζ(ζ − Δ))))) t_c

x/‖x‖ is taken as 0 at x = 0 (the sign convention); NIFZNN's step is 0 when Mᵀε = 0.
Every hazard safeguard is listed in one place: the docstring of ``solvers.params``.

Beyond the paper, ``qp`` is the exact per-step QP solution by daqp, quadprog as the cross-check
(ground truth / the baseline a robotics user would pick); see ``solvers.exact``.

The ZNN-type solve of M ẏ = … is done here with the dense M (:func:`model_rhs`, the reference) or
without forming M (``solvers.kernel.structured_rhs``, the default); both share the activations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .params import PRAGNN_K_MODES, ModelParams, resolve_zeta

# Model families, named (the kernel receives the family code, never a list of kinds).
GRADIENT, ZEROING, EXACT = "gradient", "zeroing", "exact"
FAMILY_CODE = {GRADIENT: 0, ZEROING: 1, EXACT: -1}


@dataclass(frozen=True)
class ModelSpec:
    """One entry of the model registry: everything app/, studies and benchmarks need to know.

    Adding a model = one entry here + its branch in :func:`model_rhs` (keyed by ``kind``).
    """

    name: str  # CLI / config name
    display: str  # name shown in plots, labels and tables
    kind: int  # the model's branch in the numba kernel (-1: not a network)
    family: str  # GRADIENT (explicit ẏ), ZEROING (M ẏ = …, eq. 8/12) or EXACT (per-step QP)
    uses: frozenset  # ModelParams fields the model reads (others are accepted and ignored)
    anti_noise: bool  # requires ζ > Δ when Δ > 0
    fractional: bool  # uses the gain t^{α−1}
    source: str  # where in the paper (equation or Table 1 row)
    color: tuple[int, int, int]  # plot / arm colour, RGB 0–255
    table1: bool = False  # one of the six models compared in Table 1

    @property
    def family_code(self) -> int:
        return FAMILY_CODE[self.family]

    @property
    def euler_clamp_applies(self) -> bool:
        """``euler_clamp`` acts on the activation γ(t)Φ(ε): zeroing-type models only.

        For the other families the flag is rejected by :func:`resolve` (ValueError).
        """
        return self.family == ZEROING

    @property
    def is_network(self) -> bool:
        return self.family != EXACT

    @property
    def color_hex(self) -> str:
        return "#{:02x}{:02x}{:02x}".format(*self.color)


_COMMON = {"tau", "euler_clamp"}
_SPECS = (
    # The six models of Table 1, in the paper's order, then GNN, ZNN and the exact QP.
    ModelSpec("fo-gnn", "FO-GNN", 2, GRADIENT, frozenset({"gamma", "alpha", "fo_gnn_alpha", "fo_gnn_eps", "tau"}),
              False, False, "Table 1 row 1", (120, 80, 200), True),
    ModelSpec("pragnn", "PRAGNN", 3, GRADIENT,
              frozenset({"gamma", "t_c", "zeta", "zeta_factor", "gamma2", "gamma3", "pragnn_k", "tau"}),
              True, False, "Table 1 row 2", (130, 150, 20), True),
    ModelSpec("sptc-nt-znn", "SPTC-NT-ZNN", 4, ZEROING,
              frozenset({"gamma", "t_c", "p", "zeta", "zeta_factor", "xi"}) | _COMMON,
              True, False, "Table 1 row 3, with eq. (8)", (20, 160, 200), True),
    ModelSpec("nifznn", "NIFZNN", 5, GRADIENT, frozenset({"gamma", "tau"}), False, False, "Table 1 row 4",
              (210, 80, 190), True),
    ModelSpec("ptc-foznn", "PTC-FOZNN", 6, ZEROING,
              frozenset({"gamma", "t_c", "alpha", "ptc_foznn_alpha", "kappa", "t_floor"}) | _COMMON,
              False, True, "Table 1 row 5, with eq. (12)", (240, 140, 20), True),
    ModelSpec("sptc-an-foznn", "SPTC-AN-FOZNN", 7, ZEROING,
              frozenset({"gamma", "t_c", "alpha", "zeta", "zeta_factor", "t_floor"}) | _COMMON,
              True, True, "eq. (12)–(13), Table 1 row 6", (220, 40, 40), True),
    ModelSpec("gnn", "GNN", 0, GRADIENT, frozenset({"gamma", "tau"}), False, False, "eq. (6+), §2.2.1",
              (110, 110, 110)),
    ModelSpec("znn", "ZNN", 1, ZEROING, frozenset({"gamma"}) | _COMMON, False, False, "eq. (6)–(8), §2.2.2",
              (140, 90, 50)),
    ModelSpec("qp", "QP (exact)", -1, EXACT, frozenset({"tau"}), False, False,
              "exact per-step QP (not in the paper)", (30, 160, 70)),
)
MODELS: dict[str, ModelSpec] = {s.name: s for s in _SPECS}
NETWORKS = tuple(n for n, s in MODELS.items() if s.is_network)
# The six models compared in Table 1, in the paper's order.
TABLE1 = tuple(n for n, s in MODELS.items() if s.table1)
ZEROING_MODELS = tuple(n for n, s in MODELS.items() if s.family == ZEROING)
GRADIENT_MODELS = tuple(n for n, s in MODELS.items() if s.family == GRADIENT)
EXACT_MODELS = tuple(n for n, s in MODELS.items() if s.family == EXACT)
# The paper's own model (Table 1's last row), and the one its §4 claim is measured against
# ("reducing residual error by over 90 % relative to the SPTC-NT-ZNN").
PROPOSED = "sptc-an-foznn"
CLAIM_BASELINE = "sptc-nt-znn"


def get_spec(model: str) -> ModelSpec:
    try:
        return MODELS[model]
    except KeyError:
        raise ValueError(f"unknown model {model!r}; valid models: {', '.join(MODELS)}") from None


# Layout of the resolved parameter vector handed to the numba kernel.
(P_GAMMA, P_TC, P_ALPHA, P_P, P_KAPPA, P_ZETA, P_G2, P_G3, P_XI, P_TP, P_FO_EPS, P_FO_ALPHA,
 P_FO_GINV, P_PTC_ALPHA, P_TFLOOR, P_PRAGNN_K, P_TAU, P_CLAMP, P_SIZE) = range(19)


def _in_open01(name, v):
    if not (0.0 < v <= 1.0):
        raise ValueError(f"{name} must be in (0, 1], got {v}")


def resolve(spec: ModelSpec, params: ModelParams, bound: float, dt: float) -> np.ndarray:
    """Validate ``params`` for ``spec`` and return the numeric vector for the kernel.

    Raises ValueError naming the parameter and its allowed range.
    """
    u = spec.uses
    if params.euler_clamp and not spec.euler_clamp_applies:
        raise ValueError(f"euler_clamp applies to the zeroing-type models only "
                         f"({', '.join(ZEROING_MODELS)}); {spec.name} is {spec.family}-type")
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt must be > 0, got {dt}")
    if not (bound >= 0.0 and math.isfinite(bound)):
        raise ValueError(f"noise bound Δ must be finite and ≥ 0, got {bound}")
    if "gamma" in u and not params.gamma > 0:
        raise ValueError(f"gamma must be > 0, got {params.gamma}")
    if "tau" in u and not params.tau > 0:
        raise ValueError(f"tau must be > 0, got {params.tau}")
    if "t_c" in u:
        if not params.t_c > 0:
            raise ValueError(f"t_c must be > 0, got {params.t_c}")
        if dt >= params.t_c:
            raise ValueError(f"dt must be < t_c = {params.t_c} (dt in (0, t_c)), got dt = {dt}")
    alpha = params.alpha
    fo_alpha = params.fo_gnn_alpha if params.fo_gnn_alpha is not None else alpha
    ptc_alpha = params.ptc_foznn_alpha if params.ptc_foznn_alpha is not None else alpha
    if spec.name == "sptc-an-foznn":
        _in_open01("alpha", alpha)
    if spec.name == "fo-gnn":
        _in_open01("fo_gnn_alpha" if params.fo_gnn_alpha is not None else "alpha", fo_alpha)
        if not params.fo_gnn_eps >= 0:
            raise ValueError(f"fo_gnn_eps must be ≥ 0, got {params.fo_gnn_eps}")
    if spec.name == "ptc-foznn":
        _in_open01("ptc_foznn_alpha" if params.ptc_foznn_alpha is not None else "alpha", ptc_alpha)
        if not (0.0 < params.kappa < 1.0):
            raise ValueError(f"kappa must be in (0, 1), got {params.kappa}")
    if spec.name == "sptc-nt-znn" and not params.p > 0:
        raise ValueError(f"p must be > 0, got {params.p}")
    if spec.name == "pragnn":
        if params.pragnn_k not in PRAGNN_K_MODES:
            raise ValueError(f"pragnn_k must be one of {PRAGNN_K_MODES}, got {params.pragnn_k!r}")
        if not params.gamma2 >= 0:
            raise ValueError(f"gamma2 must be ≥ 0, got {params.gamma2}")
    if params.t_floor is not None and not params.t_floor > 0:
        raise ValueError(f"t_floor must be > 0 (or None for dt), got {params.t_floor}")
    zeta, gamma3, xi, t_p = resolve_zeta(params, bound) if "t_c" in u or "zeta" in u else (0.0, 0.0, 0.0, 0.0)
    if spec.anti_noise:
        if zeta < 0:
            raise ValueError(f"zeta must be ≥ 0, got {zeta}")
        if bound > 0 and not zeta > bound:
            raise ValueError(
                f"zeta must be > Δ = {bound:g} (the noise bound) for {spec.name}, got zeta = {zeta:g}; "
                f"allowed range: ({bound:g}, inf), the paper's rule is zeta = 5Δ = {5 * bound:g}"
            )
    prm = np.zeros(P_SIZE)
    prm[P_GAMMA] = params.gamma
    prm[P_TC] = params.t_c
    prm[P_ALPHA] = alpha
    prm[P_P] = params.p
    prm[P_KAPPA] = params.kappa
    prm[P_ZETA] = zeta
    prm[P_G2] = params.gamma2
    prm[P_G3] = gamma3
    prm[P_XI] = xi
    prm[P_TP] = t_p
    prm[P_FO_EPS] = params.fo_gnn_eps
    prm[P_FO_ALPHA] = fo_alpha
    prm[P_FO_GINV] = 1.0 / math.gamma(2.0 - fo_alpha) if 0 < fo_alpha <= 1 else 1.0
    prm[P_PTC_ALPHA] = ptc_alpha
    prm[P_TFLOOR] = params.t_floor if params.t_floor is not None else dt
    prm[P_PRAGNN_K] = float(PRAGNN_K_MODES.index(params.pragnn_k)) if params.pragnn_k in PRAGNN_K_MODES else 0.0
    prm[P_TAU] = params.tau
    prm[P_CLAMP] = 1.0 if params.euler_clamp else 0.0
    return prm


# Status codes returned by the kernel: OK; SINGULAR (M lost rank: the solve failed on finite input);
# NONFINITE (ẏ, its right-hand side or the new state is not finite); LIMIT (|y_i| > state_limit).
OK, SINGULAR, NONFINITE, LIMIT = 0, 1, 2, 3


@njit(cache=True)
def _norm(v):
    s = 0.0
    for i in range(v.shape[0]):
        s += v[i] * v[i]
    return math.sqrt(s)


@njit(cache=True)
def _mt_eps(M, eps, g):
    """g = Mᵀ ε."""
    size = eps.shape[0]
    for j in range(size):
        s = 0.0
        for i in range(size):
            s += M[i, j] * eps[i]
        g[j] = s


@njit(cache=True)
def gradient_rhs(kind, t, dt, y, y_prev, eps, dedt, delta, prm, g, out):
    """ẏ of the gradient-type model ``kind`` into ``out``, given g = Mᵀε. Returns OK or NONFINITE."""
    size = y.shape[0]
    gamma = prm[P_GAMMA]
    if kind == 0:  # GNN, eq. (6+)
        for i in range(size):
            out[i] = -gamma * g[i] + delta[i]
    elif kind == 2:  # FO-GNN, Table 1 row 1
        a = prm[P_FO_ALPHA]
        c = gamma * prm[P_FO_GINV]
        fe = prm[P_FO_EPS]
        for i in range(size):
            out[i] = -c * g[i] * abs(y[i] - y_prev[i] + fe) ** (1.0 - a) + delta[i]
    elif kind == 3:  # PRAGNN, Table 1 row 2
        k = gamma
        if prm[P_PRAGNN_K] == 1.0:
            tc = prm[P_TC]
            if t < tc - 0.5 * dt:
                k = gamma * tc / max(tc - t, dt)
        ng = _norm(g)
        inv = 1.0 / ng if ng > 0.0 else 0.0
        for i in range(size):
            out[i] = -(k + prm[P_G2]) * g[i] - prm[P_G3] * g[i] * inv + delta[i]
    else:  # NIFZNN, Table 1 row 4
        ng2 = 0.0
        for i in range(size):
            ng2 += g[i] * g[i]
        s = 0.0
        e2 = 0.0
        for i in range(size):
            s += eps[i] * dedt[i]
            e2 += eps[i] * eps[i]
        s += gamma * e2 / 2.0
        scale = s / ng2 if ng2 > 0.0 else 0.0
        for i in range(size):
            out[i] = -g[i] * scale + delta[i]
    for i in range(size):
        if not math.isfinite(out[i]):
            return NONFINITE
    return OK


@njit(cache=True)
def zeroing_activation(kind, t, dt, eps, prm, g):
    """g ← γ(t) Φ(ε) of the zeroing-type model ``kind`` (eq. 8 / eq. 12), with the optional clamp."""
    size = eps.shape[0]
    gamma = prm[P_GAMMA]
    # g ← γ(t) Φ(ε)
    ne = _norm(eps)
    unit = 1.0 / ne if ne > 0.0 else 0.0  # x/‖x‖ := 0 at x = 0
    tc = prm[P_TC]
    if kind == 1:  # ZNN, linear activation
        for i in range(size):
            g[i] = gamma * eps[i]
    elif kind == 4:  # SPTC-NT-ZNN, Table 1 row 3
        if t < tc - 0.5 * dt:
            gap = max(tc - t, dt)
            for i in range(size):
                g[i] = gamma * eps[i] / gap
        else:
            pp = prm[P_P]
            xi = prm[P_XI]
            for i in range(size):
                e = eps[i]
                sg = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
                g[i] = gamma * (e + abs(e) ** pp * sg + xi * sg)
    elif kind == 6:  # PTC-FOZNN, Table 1 row 5:  γ t^{α−1} Φ(ε)
        a = prm[P_PTC_ALPHA]
        kap = prm[P_KAPPA]
        te = max(t, prm[P_TFLOOR])
        c = math.pi * te ** (a - 1.0) / (2.0 * kap * tc ** a)
        mag = c * (ne ** (1.0 - kap) + ne ** (1.0 + kap)) * unit
        for i in range(size):
            g[i] = mag * eps[i]
    else:  # SPTC-AN-FOZNN, eq. (13) times γ t^{α−1} (eq. 12)
        a = prm[P_ALPHA]
        te = max(t, prm[P_TFLOOR])
        if t < tc - 0.5 * dt:
            gap = max(tc - t, dt)
            r = (te / tc) ** (a - 1.0)  # γ t^{α−1} / (γ t_c^{α−1})
            lin = r / gap
            quad = r * gamma * ne * ne / (gap * gap) * unit
            for i in range(size):
                g[i] = (lin + quad) * eps[i]
        else:
            tp = prm[P_TP]
            gap = -max(t - tp, dt)  # t_p − t < 0, magnitude floored at dt
            gt = gamma * te ** (a - 1.0)
            lin = 1.0 / gap
            sat = (prm[P_ZETA] + gt * ne * ne / (gap * gap)) * unit
            for i in range(size):
                g[i] = (lin + sat) * eps[i]
    if prm[P_CLAMP] != 0.0:  # not the paper: overshoot-free Euler step (solvers.params, euler_clamp)
        for i in range(size):
            e = eps[i]
            if e * g[i] > 0.0 and dt * abs(g[i]) > abs(e):
                g[i] = e / dt


@njit(cache=True)
def model_rhs(kind, family, t, dt, y, y_prev, eps, M, dedt, delta, prm, g, out):
    """Write ẏ of model ``kind`` (of family code ``family``) into ``out``. ``g`` is scratch.

    The dense reference: Mᵀε and the solve of M ẏ = … use the dense M. Returns a status code:
    OK; SINGULAR when the solve of M ẏ = r fails on finite M and r (M has lost rank); NONFINITE
    when r, M or the computed ẏ is not finite (divergence).
    """
    size = y.shape[0]
    if family == 0:  # ---------------------------------------------- gradient family
        _mt_eps(M, eps, g)
        return gradient_rhs(kind, t, dt, y, y_prev, eps, dedt, delta, prm, g, out)
    # ---------------------------------------------------------------- zeroing family
    zeroing_activation(kind, t, dt, eps, prm, g)
    rhs = np.empty(size)
    for i in range(size):
        rhs[i] = -dedt[i] - g[i] + delta[i]
    try:
        sol = np.linalg.solve(M, rhs)
    except Exception:  # noqa: BLE001 - numba raises LinAlgError for a singular M and for non-finite input
        for i in range(size):
            if not math.isfinite(rhs[i]):
                return NONFINITE  # the right-hand side blew up: divergence, not a rank problem
            for j in range(size):
                if not math.isfinite(M[i, j]):
                    return NONFINITE
        return SINGULAR
    for i in range(size):
        v = sol[i]
        if not math.isfinite(v):
            return NONFINITE  # reported as divergence
        out[i] = v
    return OK
