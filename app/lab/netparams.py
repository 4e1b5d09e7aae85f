"""The networks' own parameters as lab controls, generated from their declarations (issue 22, part 1).

Every :class:`solvers.network.Param` of a network in the run gets a control in the folder
"Network parameters", one sub-folder per network: label = the parameter's name, hint = its help
text, its range and its network. The widget comes from the declaration (:func:`control_kind`):

* lo and hi both finite: a slider; a *log slider* (over log₁₀ of the value, labelled
  "name (log₁₀)") where lo > 0 and hi/lo ≥ 100 (the range spans two decades or more);
* an open-ended range: a number field (its finite end as min / max; its step: :func:`number_step`).

Choices where the issue is silent (the one place they are written down):

* Shared: a parameter whose name is both a :class:`~solvers.params.ModelParams` field and a lab
  control (γ, t_c, α, ζ: :func:`shared_names`) takes that control's value (``Network.vector``),
  one value for every network, as ``--gamma`` does on the command line; the network's folder says
  so ("gamma: the shared γ control") instead of showing a second control.
* Not shared: own parameters of the same name in two networks (``r`` of ``znn/sign-bi-power`` and
  of ``znn/power``) are separate controls, one per network folder; the hint names the other
  networks that declare the name ("not shared with …").
* Live (the checkbox "Apply live", on by default): an own parameter only enters the kernel's
  parameter vector ``prm`` (``Stepper.prm``; no recompile), so a change is written into the
  running runs and the stepping process (``Session.set_model_args``) and the run goes on; the
  header says when. Off: a change starts a new run. The shared controls start a new run as before.

A value is guarded like every control (:class:`app.lab.controls.Guard`): not a number, NaN, ±inf or
outside the declared range (open ends included, ``Param.check``) is refused and reverted in every tab.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import solvers
from solvers.network import Network, Param
from solvers.params import ModelParams

from .controls import Guard

LOG_DECADES = 2.0  # a log slider from this many decades of range (the issue: "two or more decades")



def live_vector(session, config, stepper, args: tuple):
    """``(config with model_args=args, its parameter vector)`` for a live change (``set_model_args`` of both
    sessions), or None: a refused value sets ``session.warning`` (nothing changes), a vector of another
    size marks the session dirty (a new run)."""
    import dataclasses

    from solvers.models import resolve

    c = dataclasses.replace(config, model_args=args)
    try:
        vec = resolve(stepper.spec, c.model_params(), stepper.noise.bound, stepper.dt)
    except ValueError as exc:
        session.warning = f"⚠️ **Not applied** — {exc}. Keeping the previous values."
        session.version += 1
        return None
    if vec.size != stepper.prm.size:
        session.mark_dirty()
        return None
    return c, vec

def control_kind(p: Param) -> str:
    """"slider", "log" (a slider over log₁₀ v) or "number" (an open-ended range)."""
    if not (math.isfinite(p.lo) and math.isfinite(p.hi)):
        return "number"
    if p.lo > 0 and math.log10(p.hi / p.lo) >= LOG_DECADES:
        return "log"
    return "slider"


def shared_names(lab_fields) -> frozenset[str]:
    """The parameter names that are the lab's own controls (ModelParams fields with a control)."""
    return frozenset(lab_fields) & frozenset(ModelParams.names())


def network_of(model: str) -> Network | None:
    """The model's network when it declares parameters (None: the exact QP, the Table 1 rows, unknown)."""
    try:
        spec = solvers.get_spec(model)
    except (ValueError, TypeError):
        return None
    if not isinstance(spec, Network) or not spec.params or spec.prepare is not None:
        return None
    return spec


def number_step(p: Param) -> float:
    """A number field's step (the page rounds typed values to its decimals): 1/1000 of the default's
    decade (default 1 → 0.001, 0.1 → 0.0001), at least 1e-7 (viser shows 7 decimals); 0.001 for 0."""
    d = abs(p.default)
    return max(10.0 ** (math.floor(math.log10(d)) - 3), 1e-7) if d > 0 and math.isfinite(d) else 1e-3


def refusal(p: Param, kind: str, value) -> str | None:
    """Why a browser's value for parameter ``p`` (a control of ``kind``) is refused (None: valid)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"{value!r} is not a number"
    if not math.isfinite(value):
        return f"{value} is not a finite number"
    v = 10.0 ** value if kind == "log" else float(value)
    try:
        p.check(v)
    except ValueError as exc:
        return str(exc)
    return None


def _fmt(v: float) -> str:
    return f"{v:.6g}"


class NetParams:
    """The controls of the networks' own parameters (see the module docstring).

    ``values``: the values set here, by lab model name ({model: {param: value}}), which become the
    model's ``ExperimentConfig.model_args`` (``all_args``). ``on_change(model)``: a valid change.
    """

    def __init__(self, gui, guard: Guard, shared: frozenset[str], on_change: Callable[[str], None],
                 initial: dict[str, dict[str, float]] | None = None):
        self.gui, self.guard, self.shared, self.on_change = gui, guard, shared, on_change
        self.values: dict[str, dict[str, float]] = {m: dict(v) for m, v in (initial or {}).items()}
        self.folders: dict[str, object] = {}
        self.handles: dict[tuple[str, str], tuple[object, Param, str]] = {}
        self._showing = False  # show() sets the controls: their callbacks are echoes, not changes
        self.root = gui.add_folder("Network parameters")
        with self.root:
            self.cb_live = gui.add_checkbox("Apply live", True, hint="on: a change is written into the running "
                                            "runs' parameter vector (no restart, no recompile); off: a new run")
            self.md_none = gui.add_markdown("_no network in the run declares parameters of its own_")

    @property
    def live(self) -> bool:
        return bool(self.cb_live.value)

    def all_args(self) -> dict[str, tuple[tuple[str, float], ...]]:
        """{model: model_args} of every model given a value here (the session's ``args_source``)."""
        return {m: tuple(sorted(list(v.items()))) for m, v in list(self.values.items()) if v}

    def reset(self) -> None:
        """Every network's own parameters back to their declared defaults (the paper preset button)."""
        self.values.clear()
        self._showing = True
        try:
            for h, p, kind in self.handles.values():
                h.value = round(math.log10(p.default), 6) if kind == "log" else float(p.default)
        finally:
            self._showing = False

    def show(self, runs) -> None:
        """Show the folders of the networks in ``runs`` (building them on first use), hide the others,
        and set each control to the value its run's kernel reads (``Stepper.prm``)."""
        in_run: dict[str, Network] = {}
        for r in runs:
            net = network_of(r.exp.config.solver_model)
            if net is not None:
                in_run.setdefault(r.model, net)
        declared: dict[str, list[str]] = {}
        for m, net in in_run.items():
            for p in net.params:
                declared.setdefault(p.name, []).append(m)
        for m, net in in_run.items():
            if m not in self.folders:
                self._build(m, net, declared)
        for m, folder in self.folders.items():
            vis = m in in_run
            if getattr(folder, "visible", vis) != vis:
                folder.visible = vis
        self.md_none.visible = not in_run
        for r in runs:
            net = in_run.get(r.model)
            if net is None:
                continue
            prm = r.exp.stepper.prm
            for i, p in enumerate(net.params):
                entry = self.handles.get((r.model, p.name))
                if entry is None or i >= prm.size:
                    continue
                h, _, kind = entry
                shown = round(math.log10(prm[i]), 6) if kind == "log" else float(prm[i])
                if h.value != shown:
                    self._showing = True
                    try:
                        h.value = shown
                    finally:
                        self._showing = False

    def _build(self, model: str, net: Network, declared: dict[str, list[str]]) -> None:
        gui = self.gui
        with self.root:
            folder = gui.add_folder(f"{net.display} ({model})")
        self.folders[model] = folder
        with folder:
            shared = [p.name for p in net.params if p.name in self.shared]
            if shared:
                gui.add_markdown(", ".join(shared) + ": the shared control(s) of the same name "
                                 "(one value for every network; a change starts a new run)")
            for p in net.params:
                if p.name in self.shared:
                    continue
                self._add(model, net, p, [o for o in declared.get(p.name, []) if o != model])

    def _add(self, model: str, net: Network, p: Param, others: list[str]) -> None:
        gui, kind = self.gui, control_kind(p)
        value = self.values.get(model, {}).get(p.name, p.default)
        hint = (p.help + " · " if p.help else "") + f"range {p.range_text} · own to {model}"
        if others:
            hint += f" (not shared with {', '.join(others)}: each its own control)"
        if kind == "log":
            lo, hi = math.log10(p.lo), math.log10(p.hi)
            h = gui.add_slider(f"{p.name} (log₁₀)", lo, hi, 0.01, min(max(math.log10(value), lo), hi), hint=hint)
        elif kind == "slider":
            step = (p.hi - p.lo) / 100
            h = gui.add_slider(p.name, p.lo, p.hi, step, float(value), hint=hint)
        else:
            h = gui.add_number(p.name, float(value), min=p.lo if math.isfinite(p.lo) else None,
                               max=p.hi if math.isfinite(p.hi) else None, step=number_step(p), hint=hint)
        self.handles[(model, p.name)] = (h, p, kind)
        self.guard.watch(h, lambda v, p=p, kind=kind: refusal(p, kind, v),
                         lambda model=model, p=p, h=h, kind=kind: self._changed(model, p, kind, h.value),
                         f"{p.name} ({model})")

    def _changed(self, model: str, p: Param, kind: str, value) -> None:
        if self._showing:
            return
        v = 10.0 ** float(value) if kind == "log" else float(value)
        v = float(_fmt(v)) if kind == "log" else v  # 10^x to 6 digits: the value the header shows
        if self.values.get(model, {}).get(p.name) == v:
            return  # nothing changed
        self.values.setdefault(model, {})[p.name] = v
        self.on_change(model)


def header_lines(runs, shared: frozenset[str], live_changes: dict[str, str] | None = None) -> list[str]:
    """One line per network with declared parameters: ``model: name=value · …`` (the values its
    kernel reads now, ``Stepper.prm``), for the run header (a screenshot records the settings)."""
    out = []
    for r in runs:
        net = network_of(r.exp.config.solver_model)
        if net is None:
            continue
        prm = r.exp.stepper.prm
        parts = [f"{p.name}={_fmt(float(prm[i]))}" + (" (shared)" if p.name in shared else "")
                 for i, p in enumerate(net.params) if i < prm.size]
        note = (live_changes or {}).get(r.model, "")
        out.append(f"{r.model}: " + " · ".join(parts) + (f" ({note})" if note else ""))
    return out
