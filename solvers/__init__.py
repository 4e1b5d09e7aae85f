"""Recurrent-neural-network solvers of time-variant QPs (pure numpy + numba).

Layout, after the paper's concepts:
  tvqp      the TVQP of eq. (2) and its per-instant Snapshot; the §4 example eq. (25)
  kkt       the KKT residual ε with the perturbed Fischer–Burmeister function, M, ∂ε/∂t (eq. 3–7)
  params    every model parameter in one place, with the choices where the paper is silent
  models    GNN, ZNN and the six models of Table 1 (eq. 6–13)
  noise     δ(t) with its bound Δ
  stepping  forward Euler: Stepper (one step at a time) and simulate()
  exact     the exact QP optimum by daqp or quadprog (ground truth and the ``qp`` baseline)
  kkt_reduced  the structured solve of M ẏ = r (complementarity rows eliminated, no dense M)
  kernel    the model-independent parts of a compiled step (stages, noise, the step itself)
  network   the model API: a network is a declaration (family, activation, gain, parameters)
  networks  the shipped networks, one declaration per file (and compose: a ZNN/GNN with any activation)
  activations, gains  the activation library Φ and the gains γ(t) (docs/MODELS.md)
  plugins   loading a network from a file, a module or an entry point; python -m solvers.check, robots.check
  codegen   each network's compiled stage functions, generated from its declaration and cached
  integrators  forward Euler (the paper's), RK4, Taylor–Zhang (ours); rk45 via scipy in simulate()
"""

from . import numba_cache  # noqa: F401 - first: NUMBA_CACHE_DIR before numba is imported
from .exact import QP_SOLVERS, QPError, QPSolver, solve_snapshot
from .integrators import ALL_INTEGRATORS, INTEGRATORS, Integrator, get_integrator
from .kkt import evaluate, residual
from .models import (
                     CLAIM_BASELINE,
                     EXACT,
                     EXACT_MODELS,
                     GRADIENT,
                     GRADIENT_MODELS,
                     MODELS,
                     MORE_NETWORKS,
                     NETWORKS,
                     PROPOSED,
                     TABLE1,
                     ZEROING,
                     ZEROING_MODELS,
                     ModelSpec,
                     get_spec,
                     network_names,
                     register,
)
from .network import Network, Param
from .noise import (
                     NOISE_KINDS,
                     ConstantNoise,
                     CosineNoise,
                     CosinePlusWhite,
                     FunctionNoise,
                     Noise,
                     NoNoise,
                     WhiteNoise,
                     make_noise,
)
from .params import FIG1_ALPHAS, ModelParams, UnknownParameterError
from .stepping import DivergenceError, Run, SingularMatrixError, SolverError, Stepper, simulate
from .tvqp import TVQP, Snapshot, paper_eq25

__all__ = [
    "TVQP", "Snapshot", "paper_eq25", "simulate", "Stepper", "Run", "ModelParams", "MODELS", "NETWORKS",
    "MORE_NETWORKS",
    "TABLE1", "FIG1_ALPHAS", "ModelSpec", "GRADIENT", "ZEROING", "EXACT", "GRADIENT_MODELS",
    "ZEROING_MODELS", "EXACT_MODELS", "PROPOSED", "CLAIM_BASELINE",
    "get_spec", "Noise", "NoNoise", "ConstantNoise", "CosineNoise", "WhiteNoise",
    "CosinePlusWhite", "FunctionNoise", "NOISE_KINDS", "make_noise", "evaluate", "residual",
    "solve_snapshot", "QPSolver", "QP_SOLVERS", "QPError", "SolverError", "DivergenceError", "SingularMatrixError",
    "UnknownParameterError", "Network", "Param", "register", "network_names", "INTEGRATORS", "ALL_INTEGRATORS",
    "Integrator", "get_integrator",
]
