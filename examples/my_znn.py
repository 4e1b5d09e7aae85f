"""An example network plugin: a ZNN with a linear-plus-saturation activation and its own parameters.

    python -m robots.check examples/my_znn.py                      # the check (ẏ, eq. 25, a robot run)
    python -m app --headless --plugin examples/my_znn.py --model my-znn --set beta=2 --json
    python -m app --plugin examples/my_znn.py --also my-znn,qp    # in the lab, next to the exact QP

Design formula (ours, an illustration, not from a paper): for the KKT residual ε of eq. (3)–(4),

    ε̇ = −γ Φ(ε),   Φ(x) = x + β tanh(x / w)        (element-wise; β ≥ 0, w > 0)

i.e. the zeroing family of eq. (8): M ẏ = −∂ε/∂t − γ Φ(ε) + δ. Near ε = 0 the slope is 1 + β/w
(a faster start), far from it the extra term saturates at β (bounded, unlike a power activation).
Its parameters are declared below: γ takes the lab's γ (a ModelParams field of the same name), β
and w come from ``--set beta=… --set width=…`` or their defaults.
"""

import math

from numba import njit

from solvers.network import ZEROING, Network, Param


@njit(cache=True)
def activation(t, dt, eps, z, prm, g):
    """g = γ (ε + β tanh(ε / w)); prm = [γ, β, w] in the order of ``params`` below."""
    gamma = prm[0]
    beta = prm[1]
    width = prm[2]
    for i in range(eps.shape[0]):
        g[i] = gamma * (eps[i] + beta * math.tanh(eps[i] / width))


NETWORK = Network(
    name="my-znn",
    display="My ZNN (tanh)",
    family=ZEROING,
    color=(0, 170, 255),
    source="examples/my_znn.py: ε̇ = −γ(ε + β tanh(ε/w)) (an example plugin)",
    activation=activation,
    params=(
        Param("gamma", 2.0, lo=0.0, lo_open=True, help="gain γ > 0"),
        Param("beta", 1.0, lo=0.0, help="height β ≥ 0 of the saturating term"),
        Param("width", 0.1, lo=0.0, lo_open=True, help="width w > 0 of the saturating term"),
    ),
    uses=frozenset({"gamma", "tau", "euler_clamp"}),
)
