"""The lab's controls, generated from the metadata of :class:`robots.control.ExperimentConfig` fields.

A field with ``lab=True`` gets a control; nothing in app/ lists fields. From the metadata:
``label`` (the control's label; ``ours=True`` appends "(ours)": NOT in the paper), ``help`` (the
hint), ``choices`` (a dropdown; ``ours_choices``: the choices that are NOT in the paper, shown as
"rk4 (ours)", while the control's own label then carries no "(ours)"), ``lo``/``hi``/``step``
(the range: a slider when both ends are given, else a number), ``group`` (the folder). The
field's type picks the widget: bool → checkbox, int → integer number, ``float | None`` → a
checkbox for None (its meaning is the help text's "none → …") beside a number. The paper
preset (the fields' defaults) and the status line are derived from the same list.

Adding a control = adding ``lab=True`` (and a label/range) to the field. Nothing else.

Values from a browser are checked before the lab sees them (:class:`Guard`, :meth:`Controls.refusal`): NaN, ±inf,
a number outside the field's range, an integer field given a non-integer or more than 2⁵³, an
option a dropdown does not offer. A refused value is not applied; the control goes back to its
last valid value (in every browser). Integer fields are float number fields with step 1 (rounded
here): viser casts a browser's value to the type of the handle's value and broadcasts it to the
other browsers *before* any callback runs (``GuiApi._handle_gui_updates``), so an int field given
1e30 would become an int beyond 64 bits that its msgpack encoder cannot send, and every other
browser's connection would fail; a float 1e30 is sent, and then reverted.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from robots.control import ExperimentConfig

EXPERIMENT_GROUP = "Experiment"  # robot, path, model: kept by the paper preset
INT_LIMIT = 2 ** 53  # the largest integer a float field (and a browser's number) holds exactly


@dataclass(frozen=True)
class ControlSpec:
    """One generated control (see the module docstring)."""

    name: str
    label: str
    kind: str  # "dropdown" | "checkbox" | "slider" | "number" | "text"
    default: object
    help: str
    group: str
    ours: bool
    optional: bool = False  # None allowed: a "none" checkbox beside the number
    none_text: str = ""  # what None means (from the help text's "none → …")
    integer: bool = False
    choices: tuple | None = None
    lo: float | None = None
    hi: float | None = None
    step: float | None = None
    ours_choices: tuple = ()  # the dropdown's options that are ours (displayed "name (ours)")

    def option(self, value) -> str:
        """The dropdown text of a choice."""
        return f"{value} (ours)" if value in self.ours_choices else str(value)

    def options(self) -> tuple[str, ...]:
        return tuple(self.option(c) for c in self.choices or ())

    def choice(self, text: str):
        """The choice a dropdown text stands for (the text itself if none matches)."""
        return {self.option(c): c for c in self.choices or ()}.get(text, text)


def none_text(help_text: str) -> str:
    """The meaning of None from a help text's "none → X (…); …" convention ("none" if absent)."""
    if "none →" not in help_text:
        return "none"
    text = help_text.split("none →", 1)[1]
    return text.split(";")[0].split(" (")[0].strip() or "none"


def control_specs(cls=ExperimentConfig) -> list[ControlSpec]:
    """The controls of every ``lab=True`` field of ``cls``, in field order."""
    out = []
    for f in dataclasses.fields(cls):
        md = f.metadata
        if not md.get("lab"):
            continue
        typ = str(f.type).replace(" ", "")
        optional = "None" in typ
        base = typ.replace("|None", "").replace("None|", "")
        ours_choices = tuple(md.get("ours_choices", ()))
        label = md.get("label", f.name) + (" (ours)" if md.get("ours") and not ours_choices else "")
        if "choices" in md:
            kind = "dropdown"
        elif base == "bool":
            kind = "checkbox"
        elif base in ("int", "float"):
            kind = "slider" if (md.get("lo") is not None and md.get("hi") is not None and not optional
                               and not md.get("number_field")) else "number"
        else:
            kind = "text"
        out.append(ControlSpec(
            name=f.name, label=label, kind=kind, default=f.default, help=md.get("help", ""),
            group=md.get("group", "Parameters"), ours=bool(md.get("ours")), optional=optional,
            none_text=none_text(md.get("help", "")) if optional else "", integer=base == "int",
            choices=tuple(md["choices"]) if "choices" in md else None,
            lo=md.get("lo"), hi=md.get("hi"), step=md.get("step"), ours_choices=ours_choices))
    return out


def groups(specs: list[ControlSpec]) -> list[str]:
    return list(dict.fromkeys(s.group for s in specs))


def paper_preset(specs: list[ControlSpec]) -> dict[str, object]:
    """§5's settings: every control's default (``ExperimentConfig``), except robot, path and model."""
    return {s.name: s.default for s in specs if s.group != EXPERIMENT_GROUP}


def _fmt(value) -> str:
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def status_line(config: ExperimentConfig, specs: list[ControlSpec]) -> str:
    """``label=value`` of every parameter control; an ``ours`` field away from its default is flagged."""
    parts, ours = [], []
    for s in specs:
        if s.group == EXPERIMENT_GROUP:
            continue
        v = getattr(config, s.name)
        short = s.label.replace(" (ours)", "").split(" [")[0]
        if s.ours:
            if v != s.default:
                ours.append(f"{short}={_fmt(v)}")
            continue
        parts.append(f"{short}: {s.none_text}" if v is None else f"{short}={_fmt(v)}")
    line = " · ".join(parts)
    if ours:
        line += " · **" + ", ".join(ours) + " (ours, not the paper)**"
    else:
        line += " · literal (paper)"
    return line


def number_refusal(value, lo: float | None, hi: float | None, integer: bool = False) -> str | None:
    """Why ``value`` is not a valid number for a field with range [lo, hi] (None: it is)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"{value!r} is not a number"
    if not math.isfinite(value):
        return f"{value} is not a finite number"
    if integer:
        if abs(value) > INT_LIMIT:
            return f"{value:g} is beyond ±2^53"
        if value != round(value):
            return f"{value:g} is not an integer"
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        return f"{value:g} is outside [{'−∞' if lo is None else f'{lo:g}'}, {'∞' if hi is None else f'{hi:g}'}]"
    return None


class Guard:
    """Refuses invalid values from browsers for the handles it watches (see the module docstring).

    Two entry points, one check: (1) before viser broadcasts a browser's value to the other
    browsers (it calls the handle's ``sync_cb`` first; :meth:`watch` wraps it), a refused value is
    put back to the last valid one on the server and sent back to every browser, the sender too,
    so no other browser ever sees it; (2) the handle's update callback checks again (the fallback
    should a viser version lack the hook) and then calls ``on_valid``. The last valid value follows
    both the browsers and the lab's own assignments (which run the callbacks too).
    """

    def __init__(self):
        self.count = 0  # values refused so far
        self.latest: deque[str] = deque(maxlen=3)
        self.lock = threading.RLock()  # re-entered: a revert runs the callback again
        self.hooked = 0  # handles whose pre-broadcast hook is installed

    def _refuse(self, what: str) -> None:
        self.count += 1
        self.latest.append(what)

    def watch(self, handle, check: Callable[[object], str | None], on_valid: Callable[[], None],
              label: str = "") -> None:
        """Guard ``handle``: ``check(value)`` says why a value is refused (None: valid)."""
        impl = handle._impl
        # reverted: the next callback is the revert's echo; echo: a revert went to the sender, so the
        # next value it sends (say its field clamped on blur, after the refused one) goes back to it too
        last = {"value": impl.value, "reverted": False, "echo": False}
        label = label or handle.label

        def send_to_all(value) -> None:
            from viser._messages import GuiUpdateMessage  # the message the handle's setter sends

            impl.gui_api._websock_interface.queue_message(GuiUpdateMessage(impl.uuid, {"value": value}))

        def revert() -> None:
            impl.value = last["value"]
            send_to_all(last["value"])

        sync = getattr(impl, "sync_cb", None)
        if callable(sync):
            def guarded_sync(client_id, updates: dict) -> None:
                with self.lock:
                    if "value" in updates:
                        why = check(updates["value"])
                        if why is not None:
                            self._refuse(f"{label}: {why}")
                            last["reverted"] = last["echo"] = True
                            revert()
                            return
                        last["value"] = updates["value"]
                        if last["echo"]:
                            last["echo"] = False
                            send_to_all(updates["value"])
                            return
                sync(client_id, updates)

            impl.sync_cb = guarded_sync
            self.hooked += 1

        def update(_event) -> None:
            with self.lock:
                why = check(handle.value)
                if why is not None:
                    self._refuse(f"{label}: {why}")
                    last["reverted"] = True
                    handle.value = last["value"]  # every browser; runs this again with a valid value
                    return
                last["value"] = handle.value
                if last["reverted"]:  # nothing changed for the lab
                    last["reverted"] = False
                    return
            on_valid()

        handle.on_update(update)


def option_refusal(handle) -> Callable[[object], str | None]:
    """The check of a dropdown: a value it offers (its options may change later)."""
    return lambda v: None if v in tuple(handle.options) else f"{str(v)[:40]!r} is not an option"


def guard_dropdown(handle, on_valid: Callable[[], None], guard: Guard, label: str = "") -> None:
    guard.watch(handle, option_refusal(handle), on_valid, label)


class Controls:
    """The generated widgets. Their callbacks only call ``on_change`` (the session applies it) once
    the value passed :meth:`refusal`; a refused value is reverted."""

    def __init__(self, gui, specs: list[ControlSpec], config: ExperimentConfig, on_change: Callable[[], None],
                 auto_values: dict[str, Callable[[ExperimentConfig], float]] | None = None):
        self.gui, self.specs, self.on_change = gui, specs, on_change
        self.auto_values = auto_values or {}  # what None resolves to, shown in the disabled number
        self.handles: dict[str, object] = {}
        self.none_boxes: dict[str, object] = {}
        self._config = config
        self._built: set[str] = set()
        self.guard = Guard()
        self._bounds: dict[str, tuple[float | None, float | None]] = {}

    def build(self, group: str) -> None:
        """Create the controls of one group in the current GUI container."""
        for s in self.specs:
            if s.group == group and s.name not in self._built:
                self._built.add(s.name)
                self._add(s, getattr(self._config, s.name))

    def _add(self, s: ControlSpec, value) -> None:
        gui, hint = self.gui, s.help or None
        if s.optional:
            box = gui.add_checkbox(f"{s.label}: {s.none_text}", value is None, hint=hint)
            self.none_boxes[s.name] = box
            box.on_update(lambda _e, name=s.name: self._on_none(name))
            value = self._auto(s, value)
        if s.kind == "dropdown":
            options = s.options()
            if s.option(value) not in options:  # an open choice (path: a waypoint file given on the command line)
                options += (str(value),)
            h = gui.add_dropdown(s.label, options, initial_value=s.option(value), hint=hint)
        elif s.kind == "checkbox":
            h = gui.add_checkbox(s.label, bool(value), hint=hint)
        elif s.kind == "slider":
            lo, hi = min(s.lo, value), max(s.hi, value)
            self._bounds[s.name] = (lo, hi)
            h = gui.add_slider(s.label, lo, hi, s.step or (s.hi - s.lo) / 100, float(value), hint=hint)
        elif s.kind == "number":
            self._bounds[s.name] = (s.lo, s.hi)
            # an integer field is a float field with step 1 (see the module docstring)
            h = gui.add_number(s.label, float(value), min=s.lo, max=s.hi,
                               step=s.step or (1.0 if s.integer else None), hint=hint,
                               disabled=s.optional and s.name in self.none_boxes and self.none_boxes[s.name].value)
        else:
            h = gui.add_text(s.label, str(value), hint=hint)
        self.guard.watch(h, lambda v, s=s: self.refusal(s, v), self.on_change, s.label)
        self.handles[s.name] = h

    def refusal(self, s: ControlSpec, value) -> str | None:
        """Why a browser's value for control ``s`` is refused (None: it is valid)."""
        if s.kind == "dropdown":  # the texts the dropdown offers now ("rk4 (ours)", an uploaded path)
            h = self.handles.get(s.name)
            offered = tuple(h.options) if h is not None else s.options()
            return None if value in offered else f"{str(value)[:40]!r} is not an option"
        if s.kind in ("slider", "number"):
            return number_refusal(value, *self._bounds[s.name], integer=s.integer)
        return None


    def _auto(self, s: ControlSpec, value):
        if value is not None:
            return value
        fn = self.auto_values.get(s.name)
        v = fn(self._config) if fn is not None else (s.lo or 0.0)
        return int(v) if s.integer else float(v)

    def _on_none(self, name: str) -> None:
        self.handles[name].disabled = bool(self.none_boxes[name].value)
        self.on_change()

    def show_auto(self, config: ExperimentConfig) -> None:
        """Show what a None field resolves to (e.g. ζ = 5Δ) in its disabled number."""
        for name, box in self.none_boxes.items():
            if box.value and name in self.auto_values:
                v = round(float(self.auto_values[name](config)), 6)
                if self.handles[name].value != v:
                    self.handles[name].value = v

    def values(self) -> dict[str, object]:
        """The field values the widgets describe (ValueError for a value that is not a number)."""
        out: dict[str, object] = {}
        for s in self.specs:
            h = self.handles.get(s.name)
            if h is None:
                continue
            if s.optional and self.none_boxes[s.name].value:
                out[s.name] = None
                continue
            v = h.value
            if s.kind == "checkbox":
                out[s.name] = bool(v)
            elif s.integer:
                out[s.name] = int(round(float(v)))
            elif s.kind in ("slider", "number"):
                out[s.name] = float(v)
                if not math.isfinite(out[s.name]):
                    raise ValueError(f"{s.name} must be a finite number, got {v!r}")
            elif s.kind == "dropdown":
                out[s.name] = s.choice(v)
            else:
                out[s.name] = str(v)
        return out

    def config(self, base: ExperimentConfig) -> ExperimentConfig:
        return dataclasses.replace(base, **self.values())

    def set_values(self, values: dict[str, object]) -> None:
        """Set widgets (the paper preset, a scenario); their callbacks then mark the settings dirty."""
        for name, v in values.items():
            h = self.handles.get(name)
            if h is None:
                continue
            if name in self.none_boxes:
                self.none_boxes[name].value = v is None
                h.disabled = v is None
                if v is None:
                    continue
            spec = next((s for s in self.specs if s.name == name), None)
            if spec is not None and spec.kind == "dropdown":
                v = spec.option(v)
            h.value = str(v) if isinstance(h.value, str) else v
        self.on_change()
