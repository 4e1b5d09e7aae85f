"""The activation library: Φ of a zeroing (M ẏ = −∂ε/∂t − γ(t)Φ(ε)) or gradient (ẏ = −γ(t)MᵀΦ(ε)) network.

Each entry is an :class:`Activation`: a numba function ``fn(t, dt, x, prm, o, out)`` that writes
``out = Φ(x)`` (element-wise, or of the whole vector for the Table 1 ones), reading its own
parameters at ``prm[o], prm[o + 1], …`` in the order of ``params``. A network uses one with
``Network(phi=ACTIVATIONS[name], …)`` (``solvers.network``) or in one line with
``solvers.networks.compose.znn(name)`` / ``gnn(name)``; on the command line
``--model znn --activation NAME --set r=0.5`` (docs/MODELS.md).

Notation: lip^r(x) = |x|^r sign(x) (applied element-wise), x/‖x‖ := 0 at x = 0.

=====================  ===================================================  ===========================
name                   Φ(x)                                                 parameters
=====================  ===================================================  ===========================
linear                 x                                                    –
power                  lip^r(x)  (= x^r for odd integer r)                  r ≥ 1
bipolar-sigmoid        (1 + e^{−ξ})/(1 − e^{−ξ}) · (1 − e^{−ξx})/(1 + e^{−ξx})  xi > 0
power-sigmoid          lip^r(x) for |x| ≥ 1, else bipolar-sigmoid(x; ξ)      r ≥ 1, xi > 0
hyperbolic-sine        (e^{ξx} − e^{−ξx})/2                                  xi > 0
sign-bi-power          ½ lip^r(x) + ½ lip^{1/r}(x)                          r ∈ (0, 1)
weighted-sign-bi-power k₁ lip^r(x) + k₂ x + k₃ lip^{1/r}(x)                  r ∈ (0, 1), k1, k2, k3 ≥ 0
sptc-nt                Table 1 row 3 (x/(t_c − t); then x + lip^p(x) + ξ sign x)  t_c, p, xi
ptc                    Table 1 row 5 (with γ: reads the network's γ at prm[0])     kappa, t_c, alpha
sptc-an                Table 1 row 6, eq. (13) (reads γ at prm[0])          t_c, alpha, zeta, t_p
=====================  ===================================================  ===========================

The Table 1 entries keep the safeguards of ``solvers.params`` (pre-t_c branch while t < t_c − dt/2,
divisors floored at dt, t^{α−1} evaluated at max(t, dt)). ``ptc`` and ``sptc-an`` contain the
network's γ (Table 1 normalises Φ by it): they read it at ``prm[0]``, so they compose only with a
gain whose first parameter is ``gamma`` (:func:`solvers.networks.compose.compose` checks).
With the gain γ t^{α−1} (``solvers.gains``: ``fractional``) ``ptc`` and ``sptc-an`` give PTC-FOZNN and
SPTC-AN-FOZNN (tests/test_activations.py compares them with the shipped kernels).

A parameter whose name is a :class:`~solvers.params.ModelParams` field (t_c, alpha, kappa, p, zeta, …)
takes that field's value when it is set (the lab's t_c and α controls drive it); the others come
from ``--set NAME=VALUE`` (``ModelParams.extra``) or their default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from .network import Param


@dataclass(frozen=True)
class Activation:
    """One activation Φ: ``fn(t, dt, x, prm, o, out)`` writes out = Φ(x), its parameters at prm[o:]."""

    name: str
    fn: object
    params: tuple[Param, ...] = ()
    source: str = ""
    doc: str = ""
    elementwise: bool = True
    reads_gamma: bool = False  # reads the network's γ at prm[0] (Table 1's normalised Φ)

    def __post_init__(self):
        if not hasattr(self.fn, "py_func"):
            raise ValueError(f"activation {self.name!r}: fn must be a numba @njit function, got "
                             f"{type(self.fn).__name__}")


ACTIVATIONS: dict[str, Activation] = {}


def register(name: str, params: tuple[Param, ...] = (), source: str = "", *, elementwise: bool = True,
             reads_gamma: bool = False):
    """Decorator: declare the numba function below as the activation ``name`` (its docstring: the doc)."""

    def deco(fn):
        if name in ACTIVATIONS:
            raise ValueError(f"activation {name!r} is already registered")
        ACTIVATIONS[name] = Activation(name, fn, tuple(params), source, (fn.__doc__ or "").strip(),
                                       elementwise, reads_gamma)
        return fn

    return deco


def get_activation(name: str) -> Activation:
    """The activation ``name``, or a ValueError listing the library."""
    try:
        return ACTIVATIONS[name]
    except KeyError:
        raise ValueError(f"unknown activation {name!r}; valid: {', '.join(ACTIVATIONS)}") from None


@njit(cache=True, inline="always")
def _lip(x, r):
    """|x|^r sign(x)."""
    if x > 0.0:
        return x ** r
    if x < 0.0:
        return -((-x) ** r)
    return 0.0


@njit(cache=True, inline="always")
def _sign(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@njit(cache=True, inline="always")
def _norm(x):
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * x[i]
    return math.sqrt(s)


@njit(cache=True, inline="always")
def _bipolar(x, xi):
    # (1 + e^{−ξ})/(1 − e^{−ξ}) · (1 − e^{−ξx})/(1 + e^{−ξx}) = tanh(ξx/2)/tanh(ξ/2) (no overflow)
    return math.tanh(0.5 * xi * x) / math.tanh(0.5 * xi)


R_POWER = Param("r", 3.0, lo=1.0, help="exponent r ≥ 1 (odd integer in the source: 3, 5, …)")
XI_SIG = Param("xi", 4.0, lo=0.0, lo_open=True, help="steepness ξ > 0 of the sigmoid (the sources: ξ ≥ 2)")
R_SBP = Param("r", 0.5, lo=0.0, hi=1.0, lo_open=True, hi_open=True, help="exponent r ∈ (0, 1)")


@register("linear", source="Y. Zhang, D. Jiang, J. Wang, IEEE Trans. Neural Netw. 13(5), 2002 (the original ZNN)")
@njit(cache=True)
def linear(t, dt, x, prm, o, out):
    """Φ(x) = x (the linear activation of the original ZNN and of eq. 8 with Φ(x) = x)."""
    for i in range(x.shape[0]):
        out[i] = x[i]


# (the activations are alike by shape: one compiled function per registry entry, by design)
@register("power", (R_POWER,), "Y. Zhang, S. S. Ge, IEEE Trans. Neural Netw. 16(6), 2005")
@njit(cache=True)
def power(t, dt, x, prm, o, out):
    """Φ(x) = lip^r(x) = |x|^r sign(x), i.e. x^r for an odd integer r (the power activation)."""
    r = prm[o]
    for i in range(x.shape[0]):
        out[i] = _lip(x[i], r)


@register("bipolar-sigmoid", (XI_SIG,), "Y. Zhang, S. S. Ge, IEEE Trans. Neural Netw. 16(6), 2005")
@njit(cache=True)
def bipolar_sigmoid(t, dt, x, prm, o, out):
    """Φ(x) = (1 + e^{−ξ})/(1 − e^{−ξ}) · (1 − e^{−ξx})/(1 + e^{−ξx}) (evaluated as tanh(ξx/2)/tanh(ξ/2))."""
    xi = prm[o]
    for i in range(x.shape[0]):
        out[i] = _bipolar(x[i], xi)


@register("power-sigmoid", (R_POWER, XI_SIG), "Y. Zhang, S. S. Ge, IEEE Trans. Neural Netw. 16(6), 2005")
@njit(cache=True)
def power_sigmoid(t, dt, x, prm, o, out):
    """Φ(x) = lip^r(x) where |x| ≥ 1, the bipolar sigmoid of steepness ξ where |x| < 1."""
    r = prm[o]
    xi = prm[o + 1]
    for i in range(x.shape[0]):
        v = x[i]
        out[i] = _lip(v, r) if abs(v) >= 1.0 else _bipolar(v, xi)


@register("hyperbolic-sine", (Param("xi", 1.0, lo=0.0, lo_open=True, help="ξ > 0 (the sources: ξ ≥ 1)"),),
          "as used in the ZNN literature (e.g. Zhang-neural-network papers on time-varying QP)")
@njit(cache=True)
def hyperbolic_sine(t, dt, x, prm, o, out):
    """Φ(x) = (e^{ξx} − e^{−ξx})/2 = sinh(ξx)."""
    xi = prm[o]
    for i in range(x.shape[0]):
        out[i] = math.sinh(xi * x[i])


@register("sign-bi-power", (R_SBP,),
          "S. Li, S. Chen, B. Liu, Neural Process. Lett. 37, 2013 (finite-time convergence)")
@njit(cache=True)
def sign_bi_power(t, dt, x, prm, o, out):
    """Φ(x) = ½ lip^r(x) + ½ lip^{1/r}(x), 0 < r < 1."""
    r = prm[o]
    ir = 1.0 / r
    for i in range(x.shape[0]):
        out[i] = 0.5 * _lip(x[i], r) + 0.5 * _lip(x[i], ir)


@register("weighted-sign-bi-power",
          (R_SBP, Param("k1", 1.0, lo=0.0, help="weight k₁ ≥ 0 of lip^r"),
           Param("k2", 1.0, lo=0.0, help="weight k₂ ≥ 0 of the linear term"),
           Param("k3", 1.0, lo=0.0, help="weight k₃ ≥ 0 of lip^{1/r}")),
          "as used in the ZNN literature (the weighted sign-bi-power of finite-time ZNNs)")
@njit(cache=True)
def weighted_sign_bi_power(t, dt, x, prm, o, out):
    """Φ(x) = k₁ lip^r(x) + k₂ x + k₃ lip^{1/r}(x), 0 < r < 1."""
    r = prm[o]
    k1 = prm[o + 1]
    k2 = prm[o + 2]
    k3 = prm[o + 3]
    ir = 1.0 / r
    for i in range(x.shape[0]):
        v = x[i]
        out[i] = k1 * _lip(v, r) + k2 * v + k3 * _lip(v, ir)


TC = Param("t_c", 1.0, lo=0.0, lo_open=True, help="predefined convergence time t_c > 0 [s]")
ALPHA = Param("alpha", 0.5, lo=0.0, hi=1.0, lo_open=True, help="fractional order α ∈ (0, 1]")


@register("sptc-nt", (TC, Param("p", 0.5, lo=0.0, lo_open=True, help="exponent p > 0"),
                      Param("xi", 0.0, lo=0.0, help="ξ ≥ 0 of the sign term (the paper: ζ/γ)")),
          "the paper's Table 1 row 3 (SPTC-NT-ZNN)")
@njit(cache=True)
def sptc_nt(t, dt, x, prm, o, out):
    """Φ(x) = x/(t_c − t) for t < t_c, x + lip^p(x) + ξ sign(x) after (Table 1 row 3; divisor ≥ dt)."""
    tc = prm[o]
    if t < tc - 0.5 * dt:
        gap = max(tc - t, dt)
        for i in range(x.shape[0]):
            out[i] = x[i] / gap
    else:
        pp = prm[o + 1]
        xi = prm[o + 2]
        for i in range(x.shape[0]):
            v = x[i]
            out[i] = v + _lip(v, pp) + xi * _sign(v)


@register("ptc", (Param("kappa", 0.5, lo=0.0, hi=1.0, lo_open=True, hi_open=True, help="κ ∈ (0, 1)"), TC, ALPHA),
          "the paper's Table 1 row 5 (PTC-FOZNN)", elementwise=False, reads_gamma=True)
@njit(cache=True)
def ptc(t, dt, x, prm, o, out):
    """Φ(x) = π/(2κγ t_c^α) (‖x‖^{1−κ} + ‖x‖^{1+κ}) x/‖x‖ (Table 1 row 5; γ = prm[0])."""
    kap = prm[o]
    tc = prm[o + 1]
    a = prm[o + 2]
    ne = _norm(x)
    unit = 1.0 / ne if ne > 0.0 else 0.0
    mag = math.pi / (2.0 * kap * prm[0] * tc ** a) * (ne ** (1.0 - kap) + ne ** (1.0 + kap)) * unit
    for i in range(x.shape[0]):
        out[i] = mag * x[i]


@register("sptc-an", (TC, ALPHA, Param("zeta", 0.0, lo=0.0, help="ζ ≥ 0 (the paper: 5Δ)"),
                      Param("t_p", 0.0, lo=0.0, help="t_p of eq. (13) [s]; 0 → t_c (the limit ζ(ζ − Δ) → 0)")),
          "the paper's eq. (13), Table 1 row 6 (SPTC-AN-FOZNN)", elementwise=False, reads_gamma=True)
@njit(cache=True)
def sptc_an(t, dt, x, prm, o, out):
    """Φ of eq. (13) (γ = prm[0]; t^{α−1} at max(t, dt)):
    1/(γ t_c^{α−1}) (x/(t_c − t) + γ‖x‖²/(t_c − t)² x/‖x‖) before t_c,
    1/(γ t^{α−1}) (x/(t_p − t) + (ζ + γ t^{α−1}‖x‖²/(t_p − t)²) x/‖x‖) after."""
    gamma = prm[0]
    tc = prm[o]
    a = prm[o + 1]
    zeta = prm[o + 2]
    tp = prm[o + 3] if prm[o + 3] > 0.0 else tc
    ne = _norm(x)
    unit = 1.0 / ne if ne > 0.0 else 0.0
    te = max(t, dt)
    if t < tc - 0.5 * dt:
        gap = max(tc - t, dt)
        c = 1.0 / (gamma * tc ** (a - 1.0))
        lin = c / gap
        quad = c * gamma * ne * ne / (gap * gap) * unit
    else:
        gap = -max(t - tp, dt)
        gt = gamma * te ** (a - 1.0)
        lin = 1.0 / (gt * gap)
        quad = (zeta + gt * ne * ne / (gap * gap)) * unit / gt
    for i in range(x.shape[0]):
        out[i] = (lin + quad) * x[i]
