"""``python -m solvers.check my_model.py [MORE.py …]``: the solver side of the check of a new network
(docs/MODELS.md); ``python -m robots.check`` runs the same checks and then the robot run.

For each network the file declares (a file path, a module name, or a registered model name):

1. load: the plugin loads (``solvers.plugins``: fields, name, its functions as plain Python on
   random inputs) and its kernel compiles (numba's message shortened, naming the function);
2. ẏ: the compiled ẏ (``Stepper.derivative``, the structured and the dense KKT path) against a
   plain-numpy evaluation of the same declaration — ε, M, ∂ε/∂t of ``solvers.kkt.evaluate`` and the
   declaration's own functions run as Python (``.py_func``), eq. (8)/(12) solved by
   ``np.linalg.solve`` — on random problems, states and times before, at and after t_c, with a
   constant noise: ≤ 1e-10 relative;
3. eq. (25): the §4 problem at the paper's settings (γ = 2, t_c = 1 s, Δt = 1e-3 s, y₀ = 0, δ = 0,
   10 s): ‖ε‖ at t_c, its median after t_c, at the end, and the time from which it stays below 1e-3
   (the convergence summary); passes when the run finishes with finite ‖ε‖;
4. robot: 0.05 s of the §5 Panda heart, period 10 s: ``robots.check`` (``python -m robots.check``) passes it
   to :func:`main` as an extra step; solvers/ imports nothing from robots/ or app/.

Prints a table of what passed; exit code 0 when everything passed, 1 otherwise, 2 for a usage error.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Sequence

import numpy as np

from .kkt import evaluate
from .network import ZEROING, Network
from .noise import ConstantNoise
from .params import ModelParams
from .tvqp import Snapshot

RTOL = 1e-10
DT = 1e-3
T_C = ModelParams().t_c
TIMES = (0.0, 0.4, T_C - 0.7 * DT, T_C, T_C + 0.5 * DT, 2.5)  # before, at and after t_c


def random_snapshot(rng: np.random.Generator, n: int, m: int, p: int) -> Snapshot:
    """A strictly convex, feasible snapshot with every time derivative non-zero."""
    B, dB = rng.normal(size=(n, n)), rng.normal(size=(n, n))
    A, C, x0 = rng.normal(size=(m, n)), rng.normal(size=(p, n)), 0.3 * rng.normal(size=n)
    return Snapshot(H=B @ B.T + np.eye(n), rho=rng.normal(size=n), A=A, b=A @ x0, C=C,
                    d=C @ x0 + rng.uniform(0.05, 0.8, size=p), dH=dB + dB.T, drho=rng.normal(size=n),
                    dA=rng.normal(size=(m, n)), db=rng.normal(size=m), dC=rng.normal(size=(p, n)),
                    dd=rng.normal(size=p)).check()


def _py(fn):
    return getattr(fn, "py_func", fn)


def numpy_rhs(net: Network, s: Snapshot, y, y_prev, z, t: float, dt: float, delta, prm, tau: float):
    """[ẏ; ż] of the declaration ``net`` in plain numpy, its functions run as Python (``.py_func``)."""
    eps, M, dedt, _ = evaluate(s, y.copy(), tau)
    eps, M, dedt = eps.copy(), M.copy(), dedt.copy()
    size = eps.size
    if net.family == ZEROING:
        g = np.zeros(size)
        if net.phi is not None:
            _py(net.phi.fn)(t, dt, eps, prm, int(net.phi_offset), g)
            g = g * (_py(net.gain)(t, dt, prm) if net.gain is not None else prm[0])
        else:
            _py(net.activation)(t, dt, eps, z, prm, g)
        ydot = np.linalg.solve(M, -dedt - g + delta)
    else:
        v = eps
        if net.phi is not None:
            v = np.zeros(size)
            _py(net.phi.fn)(t, dt, eps, prm, int(net.phi_offset), v)
        elif net.pre is not None:
            v = np.zeros(size)
            _py(net.pre)(t, dt, eps, z, prm, v)
        gM = M.T @ v
        if net.phi is not None:
            c = _py(net.gain)(t, dt, prm) if net.gain is not None else prm[0]
            out = -c * gM
        else:
            out = np.zeros(size)
            _py(net.activation)(t, dt, y, y_prev, eps, dedt, gM, z, prm, out)
        ydot = out + delta
    return np.concatenate([ydot, eps]) if net.integral else ydot


def check_rhs(name: str, cases: int = 24) -> tuple[bool, str]:
    """Compiled ẏ vs :func:`numpy_rhs` on random snapshots, states and :data:`TIMES` (both KKT paths)."""
    from .models import get_spec
    from .stepping import Stepper

    net = get_spec(name)
    if not isinstance(net, Network):
        return False, f"{name} is not a network"
    worst = 0.0
    for ci in range(cases):
        rng = np.random.default_rng(ci)
        dims = [(3, 1, 4), (4, 2, 3), (2, 0, 3), (3, 1, 0)][ci % 4]
        s = random_snapshot(rng, *dims)
        size = sum(dims)
        t = TIMES[ci % len(TIMES)]
        kkt = "structured" if ci % 2 == 0 else "dense"
        st = Stepper(name, dims, DT, ModelParams(), ConstantNoise(0.1), state_limit=math.inf, kkt=kkt)
        y = rng.normal(size=size)
        st.y[:] = y
        st.y_prev[:] = y + 0.1 * rng.normal(size=size)
        z = rng.normal(size=size) if net.integral else np.zeros(0)
        st.z[:] = z
        got = st.derivative(s, t).copy()
        ref = numpy_rhs(net, s, y, st.y_prev.copy(), z, t, DT, np.full(size, 0.1), st.prm.copy(), st.params.tau)
        if got.shape != ref.shape:
            return False, f"ẏ has shape {got.shape}, expected {ref.shape}"
        if not np.all(np.isfinite(got)):
            return False, f"compiled ẏ is not finite at t = {t} ({kkt})"
        err = float(np.linalg.norm(got - ref)) / max(float(np.linalg.norm(ref)), 1e-300)
        worst = max(worst, err)
        if err > RTOL:
            return False, f"relative error {err:.2e} > {RTOL:g} at t = {t} ({kkt} KKT, dims {dims})"
    return True, f"{cases} cases (t = {', '.join(f'{t:g}' for t in TIMES)}), worst relative error {worst:.1e}"


def eq25_summary(name: str, t_end: float = 10.0) -> tuple[bool, str]:
    """eq. (25) at the paper's §4 settings, noise-free: the convergence summary of ‖ε‖."""
    from .stepping import SolverError, simulate
    from .tvqp import paper_eq25

    try:
        run = simulate(paper_eq25(), name, dt=DT, t_end=t_end)
    except SolverError as exc:
        return False, f"run failed: {exc}"
    r, t = run.residual, run.t
    if not np.all(np.isfinite(r)):
        return False, "‖ε‖ not finite"
    k_c = int(round(T_C / DT))
    above = np.flatnonzero(r >= 1e-3)
    stay = "never" if above.size and above[-1] + 1 >= t.size else (
        f"{t[above[-1] + 1]:.3g} s" if above.size else "0 s")
    return True, (f"‖ε(t_c)‖ = {r[k_c]:.2e}, median after t_c {np.median(r[k_c + 1:]):.2e}, "
                  f"end {r[-1]:.2e}, below 1e-3 from {stay}")


Step = Callable[[str], tuple[bool | None, str]]  # model name → (passed; None: skipped, message)


def main(argv: list[str] | None = None, steps: Sequence[tuple[str, Step]] = (),
         prog: str = "python -m solvers.check") -> int:
    """Run the checks of every network named in ``argv``, then each of ``steps`` (label, function)
    unless --no-robot; print the table. 0: all passed, 1: a check failed, 2: a usage error."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("plugins", nargs="+", metavar="FILE|MODULE|MODEL",
                    help="a plugin file, a module name, or a registered model name")
    ap.add_argument("--no-robot", action="store_true", help="skip the robot run (python -m robots.check)")
    ap.add_argument("--t-end", type=float, default=10.0, help="eq. (25) horizon [s] (default 10)")
    try:
        a = ap.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    from . import models
    from .networks.compose import parse_composed
    from .plugins import PluginError, compile_check, load

    rows: list[tuple[str, str, bool | None, str]] = []
    nets: list[Network]
    names: list[str] = []
    for spec in a.plugins:
        tic = time.perf_counter()
        try:
            if spec in models.MODELS or parse_composed(spec):
                found = models.get_spec(spec)
                if not isinstance(found, Network):
                    raise PluginError(f"{spec}: not a network (the exact QP has no ẏ to check)")
                nets = [found]
                compile_check(found)
            else:
                nets = load(spec, compile_kernel=True)
        except PluginError as exc:
            rows.append((spec, "load", False, str(exc)))
            continue
        for n in nets:
            rows.append((n.name, "load + compile", True, f"{n.file or 'registry'} ({time.perf_counter() - tic:.0f} s)"))
            names.append(n.name)
    for name in names:
        ok_rhs, msg = check_rhs(name)
        rows.append((name, "ẏ vs numpy", ok_rhs, msg))
        ok_eq, msg = eq25_summary(name, a.t_end)
        rows.append((name, "eq. (25), §4", ok_eq, msg))
        for label, step in () if a.no_robot else steps:
            rok, msg = step(name)
            rows.append((name, label, rok, msg))
    w = max(len(r[0]) for r in rows)
    for model, what, ok, msg in rows:
        mark = "PASS" if ok else ("skip" if ok is None else "FAIL")
        print(f"{mark}  {model:{w}s}  {what:27s} {msg}")
    failed = any(ok is False for _, _, ok, _ in rows)
    print("all passed" if not failed else "FAILED")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
