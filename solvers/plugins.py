"""Loading networks declared outside the registry: a project module, an installed package, a file.

Three ways (docs/MODELS.md), all ending in :func:`solvers.models.register`:

* a module importable by name (``--plugin mypkg.my_model``): :func:`load_module`;
* an installed package's entry point in the group ``tvqp_lab.models`` (the entry point names a
  module, a Network or a list of them): :func:`load_entry_points`;
* a file path (``--plugin my_model.py``): :func:`load_file` executes it as the module
  ``tvqp_plugin_<stem>_<sha-256 of its text, 12 hex>`` registered in ``sys.modules`` (the generated
  kernel imports the network's functions by that name; the same text gives the same name on every
  machine, so a sweep worker that receives the text loads the same module).

The module's ``NETWORK`` (one :class:`~solvers.network.Network`) or ``NETWORKS`` (several) are
registered with ``Network.file`` set. Each is checked first (:func:`quick_check`): its functions run
as plain Python (``.py_func``) on small random inputs, so a function that writes outside its output,
leaves an entry unwritten or writes NaN is refused before numba compiles anything; ``compile_kernel=True``
then compiles its kernel and evaluates ẏ once, so a function numba cannot type is refused with
numba's message shortened to its first lines and the function named.

Every error is a :class:`PluginError` (a ValueError) whose message starts with the file (or module).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import math
import os
import re
import sys
import traceback
import types
from dataclasses import replace
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from . import models as _m
from .network import GRADIENT, Network

ENTRY_POINT_GROUP = "tvqp_lab.models"


class PluginError(ValueError):
    """A plugin that cannot be loaded; the message names the file (or module) and the problem."""


# module name → (where it came from, its source text): what a sweep ships and fingerprints
LOADED: dict[str, tuple[str, str]] = {}


def module_name_for(path: Path, text: str) -> str:
    stem = re.sub(r"[^0-9a-zA-Z_]", "_", path.stem)
    return f"tvqp_plugin_{stem}_{hashlib.sha256(text.encode()).hexdigest()[:12]}"


def _networks_of(mod: types.ModuleType, where: str) -> list[Network]:
    nets = getattr(mod, "NETWORKS", None)
    if nets is None:
        net = getattr(mod, "NETWORK", None)
        if net is None:
            raise PluginError(f"{where}: defines no NETWORK (a solvers.network.Network) or NETWORKS (a list "
                              "of them); see docs/MODELS.md")
        nets = [net]
    nets = list(nets) if isinstance(nets, (list, tuple)) else [nets]
    for n in nets:
        if not isinstance(n, Network):
            raise PluginError(f"{where}: NETWORK must be a solvers.network.Network, got {type(n).__name__}")
    return nets


def _exec_error(where: str, exc: BaseException) -> PluginError:
    if isinstance(exc, SyntaxError):
        return PluginError(f"{where}: syntax error at line {exc.lineno}: {exc.msg}")
    tb = [f for f in traceback.extract_tb(exc.__traceback__) if f.filename == where]
    line = f" (line {tb[-1].lineno})" if tb else ""
    return PluginError(f"{where}{line}: {type(exc).__name__}: {exc}")


def load_file(path: str | Path, *, check: bool = True, compile_kernel: bool = False,
              text: str | None = None, stem: str | None = None) -> list[Network]:
    """Execute the plugin file ``path`` as a module and register its networks (see the module docstring).

    ``text``: the file's source (a sweep worker passes the text it received); ``stem``: the original
    file's stem (for the module name, when ``path`` is the worker's copy).
    Loading the same text again returns the networks already registered.
    """
    nets, where, text, name = _read(path, text, stem)
    _register_all(nets, where, check, compile_kernel)
    LOADED[name] = (where, text)
    return nets


def check_file(path: str | Path, *, text: str | None = None) -> list[Network]:
    """The load checks of :func:`load_file` (execute, find NETWORK(S), :func:`quick_check`) without
    registering anything (the lab checks an uploaded file before it joins the registry)."""
    nets, where, _, _ = _read(path, text, None)
    for n in nets:
        quick_check(n, where)
    return nets


def _read(path: str | Path, text: str | None, stem: str | None) -> tuple[list[Network], str, str, str]:
    """(networks, where, text, module name) of the plugin file: its module executed once per text."""
    p = Path(path)
    where = str(p)
    if text is None:
        if not p.exists():
            raise PluginError(f"{where}: plugin file does not exist")
        if not p.is_file():
            raise PluginError(f"{where}: plugin path is not a file")
        if p.suffix != ".py":
            raise PluginError(f"{where}: a plugin file must be a Python file (.py)")
        p = p.resolve()
        where = str(p)
        text = p.read_text()
    name = module_name_for(Path(stem + ".py") if stem else p, text)
    mod = sys.modules.get(name)
    if mod is None:
        try:
            code = compile(text, where, "exec")
        except SyntaxError as exc:
            raise _exec_error(where, exc) from None
        mod = types.ModuleType(name)
        mod.__file__ = where
        sys.modules[name] = mod
        try:
            exec(code, mod.__dict__)
        except Exception as exc:  # noqa: BLE001 - any failure of the plugin's own code names the file
            del sys.modules[name]
            raise _exec_error(where, exc) from None
    return [replace(n, file=where) for n in _networks_of(mod, where)], where, text, name


def load_module(modname: str, *, check: bool = True, compile_kernel: bool = False) -> list[Network]:
    """Import the module ``modname`` (a project module or an installed one) and register its networks."""
    try:
        mod = importlib.import_module(modname)
    except ModuleNotFoundError as exc:
        raise PluginError(f"{modname}: cannot import the plugin module ({exc})") from None
    except SyntaxError as exc:
        raise PluginError(f"{exc.filename or modname}: syntax error at line {exc.lineno}: {exc.msg}") from None
    except Exception as exc:  # noqa: BLE001
        raise PluginError(f"{modname}: {type(exc).__name__}: {exc}") from None
    where = getattr(mod, "__file__", None) or modname
    nets = [replace(n, file=n.file or where) for n in _networks_of(mod, where)]
    _register_all(nets, where, check, compile_kernel)
    return nets


def load_entry_points(group: str = ENTRY_POINT_GROUP, *, check: bool = True) -> tuple[list[Network], list[str]]:
    """Register the networks of every installed entry point in ``group``. Returns (networks, errors):
    a broken package is reported, not fatal."""
    nets: list[Network] = []
    errors: list[str] = []
    for ep in metadata.entry_points(group=group):
        try:
            obj = ep.load()
            where = f"entry point {ep.name} ({ep.value})"
            if isinstance(obj, types.ModuleType):
                found = _networks_of(obj, where)
            else:
                found = list(obj) if isinstance(obj, (list, tuple)) else [obj]
                if not all(isinstance(n, Network) for n in found):
                    raise PluginError(f"{where}: must name a module, a Network or a list of them")
            found = [replace(n, file=n.file or where) for n in found]
            _register_all(found, where, check, False)
            nets += found
        except Exception as exc:  # noqa: BLE001 - one broken package must not stop the others
            errors.append(str(exc) if isinstance(exc, PluginError) else f"entry point {ep.name}: {exc}")
    return nets, errors


def load(spec: str, **kw) -> list[Network]:
    """``--plugin SPEC``: a file path (ends in .py or contains a path separator) or a module name."""
    if spec.endswith(".py") or "/" in spec or "\\" in spec:
        return load_file(spec, **kw)
    return load_module(spec, **kw)


def load_all(specs, *, compile_kernel: bool = False, strict: bool = True) -> tuple[list[Network], list[str]]:
    """The installed entry points, then every ``--plugin`` spec. ``strict``: raise the first error
    (the CLI); else collect them (the lab starts without a broken plugin and shows why)."""
    nets, errors = load_entry_points()
    for spec in specs or ():
        try:
            nets += load(spec, compile_kernel=compile_kernel)
        except PluginError as exc:
            if strict:
                raise
            errors.append(str(exc))
    return nets, errors


def _register_all(nets: list[Network], where: str, check: bool, compile_kernel: bool) -> None:
    for n in nets:
        if check:
            quick_check(n, where)
    for n in nets:
        old = _m.MODELS.get(n.name)
        try:
            _m.register(n, replace=True)
        except ValueError as exc:
            raise PluginError(f"{where}: {exc}") from None
        if compile_kernel:
            try:
                compile_check(n, where)
            except PluginError:
                if old is None:
                    del _m.MODELS[n.name]
                else:
                    _m.MODELS[n.name] = old
                raise


# ---------------------------------------------------------------------------------------- checks
def _fn_name(fn) -> str:
    return getattr(fn, "__name__", repr(fn))


def _line(exc: BaseException, where: str) -> str:
    """" (line N)": the plugin file's last line in the exception's traceback ('' if none)."""
    tb = [f for f in traceback.extract_tb(exc.__traceback__) if f.filename == where]
    return f" (line {tb[-1].lineno})" if tb else ""


def quick_check(net: Network, where: str = "", size: int = 5) -> None:
    """Run the declaration's functions as plain Python on random inputs (t before, at and after t = 1):
    refuse an exception, a write outside the output, an entry left unwritten, a NaN, or a return value."""
    where = where or net.file or net.name
    try:
        prm = net.vector(_m.ModelParams(), 0.0, 1e-3)
    except ValueError as exc:
        raise PluginError(f"{where}: {net.name}: its parameters' defaults are invalid: {exc}") from None
    rng = np.random.default_rng(0)
    calls: list[tuple[Any, str, Any]] = []
    for t in (0.0, 0.4, 1.0, 2.5):
        eps = rng.normal(size=size)
        z = rng.normal(size=size)
        if net.phi is not None:
            calls.append((net.phi.fn, "Φ", lambda f, o, t=t, e=eps: f(t, 1e-3, e, prm, int(net.phi_offset), o)))
            if net.gain is not None:
                calls.append((net.gain, "gain", None))
        elif net.family == GRADIENT:
            y, yp, dedt, g = (rng.normal(size=size) for _ in range(4))
            calls.append((net.activation, "activation",
                          lambda f, o, t=t, y=y, yp=yp, e=eps, d=dedt, g=g, z=z: f(t, 1e-3, y, yp, e, d, g, z, prm, o)))
        else:
            calls.append((net.activation, "activation", lambda f, o, t=t, e=eps, z=z: f(t, 1e-3, e, z, prm, o)))
        if net.pre is not None:
            calls.append((net.pre, "pre", lambda f, o, t=t, e=eps, z=z: f(t, 1e-3, e, z, prm, o)))
        for fn, what, call in calls:
            name = f"{what} {_fn_name(fn)}"
            py = getattr(fn, "py_func", fn)
            if call is None:  # the gain: a float of (t, dt, prm)
                try:
                    v = py(t, 1e-3, prm)
                except Exception as exc:  # noqa: BLE001
                    raise PluginError(f"{where}: {name} raised {type(exc).__name__}: {exc} at t = {t}"
                                      f"{_line(exc, where)}") from None
                if not isinstance(v, (int, float, np.floating)) or not math.isfinite(float(v)):
                    raise PluginError(f"{where}: {name} must return a finite float γ(t); got {v!r} at t = {t}")
                continue
            out = np.full(size, np.nan)
            try:
                ret = call(py, out)
            except IndexError as exc:
                raise PluginError(f"{where}: {name} writes outside its output of shape ({size},) ({exc}) "
                                  f"at t = {t}{_line(exc, where)}") from None
            except Exception as exc:  # noqa: BLE001
                raise PluginError(f"{where}: {name} raised {type(exc).__name__}: {exc} at t = {t}"
                                  f"{_line(exc, where)}") from None
            if ret is not None:
                raise PluginError(f"{where}: {name} returns a value ({type(ret).__name__}); it must write its "
                                  f"result into its last argument (shape ({size},)) and return nothing")
            bad = np.flatnonzero(~np.isfinite(out))
            if bad.size:
                raise PluginError(f"{where}: {name} left entries {bad.tolist()} of its output (shape ({size},)) "
                                  f"unwritten, NaN or infinite at t = {t} on random inputs")
        calls.clear()


def shorten_numba(exc: BaseException, limit: int = 4) -> str:
    """The first informative lines of a numba error (without the pipeline banner and the help links)."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(exc))  # numba's terminal colours
    lines = [ln.rstrip() for ln in text.splitlines()]
    keep = [ln for ln in lines if ln.strip() and not ln.startswith(("Failed in ", "During: ", "For further",
                                                                    "http", "Enable logging"))
            and "See http" not in ln]
    out = [ln.strip().rstrip(":") for ln in keep if ln.strip().rstrip(":")][:limit]
    return " | ".join(out)


def compile_check(net: Network, where: str = "") -> None:
    """Compile the network's kernel and evaluate ẏ once on a small problem; a numba typing error is a
    PluginError naming the function and numba's first lines."""
    from numba.core.errors import NumbaError

    from .stepping import Stepper
    from .tvqp import Snapshot

    where = where or net.file or net.name
    rng = np.random.default_rng(1)
    n, m, p = 2, 1, 1
    B = rng.normal(size=(n, n))
    snap = Snapshot(H=B @ B.T + np.eye(n), rho=rng.normal(size=n), A=rng.normal(size=(m, n)), b=rng.normal(size=m),
                    C=rng.normal(size=(p, n)), d=np.ones(p), dH=np.zeros((n, n)), drho=rng.normal(size=n),
                    dA=np.zeros((m, n)), db=np.zeros(m), dC=np.zeros((p, n)), dd=np.zeros(p))
    try:
        st = Stepper(net.name, (n, m, p), 1e-3, state_limit=math.inf)
        st.y[:] = rng.normal(size=n + m + p)
        st.derivative(snap, 0.3)
    except NumbaError as exc:
        raise PluginError(numba_failure(net, exc, where)) from None


def numba_failure(net: Network, exc: BaseException, where: str = "") -> str:
    """'<file>: numba cannot compile <function> (<network>): <numba's first lines>'."""
    fns = [f for f in (net.activation, net.pre, net.gain, getattr(net.phi, "fn", None)) if f is not None]
    culprit = next((_fn_name(f) for f in fns if _fn_name(f) in str(exc)), _fn_name(fns[0]) if fns else "?")
    return f"{where or net.file or net.name}: numba cannot compile {culprit} ({net.name}): {shorten_numba(exc)}"


def sources_fingerprint() -> str:
    """SHA-256 (12 hex) of the loaded plugin files' texts, by module name ('' when none)."""
    if not LOADED:
        return ""
    h = hashlib.sha256()
    for name in sorted(LOADED):
        h.update(name.encode())
        h.update(LOADED[name][1].encode())
    return h.hexdigest()[:12]


def shipped() -> list[tuple[str, str]]:
    """(where, text) of every plugin file loaded here: what a child process or a sweep worker loads."""
    return [LOADED[name] for name in sorted(LOADED)]


def load_shipped(items) -> list[Network]:
    """Load plugin files received as (where, text) (:func:`shipped` of another process). Where the file
    does not exist on this machine (a sweep worker), the text is first written under the kernel cache
    dir (``<kernel_dir>/plugins/<module name>.py``): numba caches a function only if its file exists."""
    from .codegen import kernel_dir

    nets: list[Network] = []
    for where, text in items or ():
        p = Path(where)
        if not (p.is_file() and p.read_text() == text):
            d = kernel_dir() / "plugins"
            d.mkdir(parents=True, exist_ok=True)
            target = d / f"{module_name_for(p, text)}.py"
            if not target.exists() or target.read_text() != text:
                tmp = target.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_text(text)
                os.replace(tmp, target)
            p = target
        nets += load_file(p, text=text, check=False, stem=Path(where).stem)
    return nets
