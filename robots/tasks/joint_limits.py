"""The eq. (27) limits (paper §5): joint-position limits entering as smooth velocity bounds.

    C = [I; −I],   d = [d⁺(q); −d⁻(q)],   ḋ = chain rule of eq. (27) along q̇,   Ċ = 0

2n inequality rows, the first of C q̇ ≤ d (robots.kinematic_qp's docstring has d±(q) and the
centre rule). Compiled in ``robots.kinematic_qp._bounds_into``; the command guard (robots.guard)
reads these rows.
"""

NAME = "joint_limits"


def rows(n: int) -> int:
    return 2 * n
