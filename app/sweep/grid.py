"""The sweep's grid: ``--grid FIELD=v1,v2``, ranges, ``--set FIELD=VALUE`` and ``--scenario NAME``.

Every FIELD is a field of :class:`robots.control.ExperimentConfig` (``t_c`` or ``t-c``), and every
value goes through the same str → value conversion as the generated CLI flags
(:func:`app.cli.field_converter`). Value lists:

  ``dt=1e-4,2e-4,5e-4``        explicit values (booleans ``true,false``; optional numbers ``none``)
  ``seed=0..19``               an inclusive integer range (integer fields only)
  ``dt=log:1e-5:1e-3:5``       n log-spaced values from lo to hi, both included (float fields only)
  ``t_c=lin:0.01:0.1:4``       n evenly spaced values (float fields only)
  ``obstacles=0.4,0,0.6,0.05|0.5,0,0.6,0.05``   "|" between the values of a field whose text holds
                               commas (obstacles, q0, locked, arm_joints, package_dir)

The grid is the Cartesian product of the ``--grid`` axes in the order given (the last one varies
fastest). Every configuration is validated (``ExperimentConfig.validate``) before any task starts;
every error is a ValueError that names the field.

A ``--set NAME=VALUE`` or ``--grid NAME=v1,v2`` whose NAME is not a field but a parameter the
chosen network declares (``--set model=ft-znn --grid r=0.3,0.5``; solvers.network.Param) goes into
``model_args`` (grid values: v1,v2,… or lin:/log:LO:HI:N).

``--scenario NAME`` (robots.scenarios, imported lazily): the scenario's values are the base, ``--set``
overrides them, and unless ``robot`` is set or swept the grid also runs over the scenario's robots.
"""

from __future__ import annotations

import hashlib
import importlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields

import numpy as np

from app.cli import field_converter
from robots.control import ExperimentConfig

FIELDS = {f.name: f for f in fields(ExperimentConfig)}
COMMA_FIELDS = ("obstacles", "q0", "locked", "arm_joints", "package_dir")  # grid values separated by "|"


def field_name(text: str) -> str:
    """``t-c`` / ``t_c`` → ``t_c``; ValueError listing the fields for an unknown one."""
    name = text.strip().replace("-", "_")
    if name not in FIELDS:
        raise ValueError(f"unknown field {text.strip()!r}; valid: {', '.join(FIELDS)}")
    return name


def _kind(name: str) -> str:
    return str(FIELDS[name].type).replace(" ", "").split("|")[0]


def parse_value(name: str, text: str):
    """One value of field ``name`` from text, checked against the field's choices."""
    f = FIELDS[name]
    try:
        value = field_converter(f)(text.strip())
    except ValueError as exc:
        raise ValueError(f"{name}: bad value {text.strip()!r} ({_kind(name)} expected): {exc}") from None
    choices = f.metadata.get("choices")
    if choices is not None and value not in choices:
        raise ValueError(f"{name}: unknown value {value!r}; valid: {', '.join(map(str, choices))}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{name}: value must be finite, got {text.strip()!r}")
    return value


def fmt_value(v) -> str:
    """A field value, short: 1e-3, 2.5e-4, 0.01, 0.5, True, heart."""
    if isinstance(v, bool) or not isinstance(v, float):
        return str(v)
    if v != 0 and abs(v) < 1e-2:
        mant, exp = f"{v:.2e}".split("e")
        return f"{mant.rstrip('0').rstrip('.')}e{int(exp)}"
    return f"{v:g}"


def _clean_float(x: float) -> float:
    """12 significant digits: log/lin ranges give 1e-05, not 1.0000000000000003e-05."""
    return float(f"{x:.12g}")


def parse_values(name: str, text: str) -> list:
    """The value list of one ``--grid`` axis (see the module docstring for the forms)."""
    text = text.strip()
    if not text:
        raise ValueError(f"{name}: empty grid (give values, e.g. {name}=v1,v2)")
    kind = _kind(name)
    if text.startswith(("log:", "lin:")):
        if kind != "float":
            raise ValueError(f"{name}: {text[:3]}: ranges are for float fields; {name} is {kind}")
        parts = text.split(":")
        if len(parts) != 4:
            raise ValueError(f"{name}: expected {parts[0]}:LO:HI:N, got {text!r}")
        try:
            lo, hi, n = float(parts[1]), float(parts[2]), int(parts[3])
        except ValueError:
            raise ValueError(f"{name}: expected {parts[0]}:LO:HI:N with numbers, got {text!r}") from None
        if n < 1:
            raise ValueError(f"{name}: the number of values N must be ≥ 1, got {n}")
        if parts[0] == "log":
            if not (lo > 0 and hi > 0):
                raise ValueError(f"{name}: log range needs LO > 0 and HI > 0, got {text!r}")
            raw = np.geomspace(lo, hi, n)
        else:
            raw = np.linspace(lo, hi, n)
        values = [parse_value(name, repr(_clean_float(x))) for x in raw]
    elif ".." in text and "," not in text:
        if kind != "int":
            raise ValueError(f"{name}: A..B ranges are for integer fields; {name} is {kind}")
        a, _, b = text.partition("..")
        try:
            lo_i, hi_i = int(a), int(b)
        except ValueError:
            raise ValueError(f"{name}: expected an integer range A..B, got {text!r}") from None
        if hi_i < lo_i:
            raise ValueError(f"{name}: empty grid: range {text!r} has B < A")
        values = [parse_value(name, str(i)) for i in range(lo_i, hi_i + 1)]
    else:  # values holding commas themselves (obstacles "x,y,z,r;…") are separated by "|" instead
        items = text.split("|") if name in COMMA_FIELDS else text.split(",")
        if any(not v.strip() for v in items):
            raise ValueError(f"{name}: empty value in {text!r}")
        values = [parse_value(name, v) for v in items]
    if len(set(map(repr, values))) != len(values):
        raise ValueError(f"{name}: duplicate values in {text!r}")
    return values


def _split(item: str, flag: str) -> tuple[str, str]:
    if "=" not in item:
        raise ValueError(f"{flag} expects FIELD=VALUE, got {item!r}")
    k, v = item.split("=", 1)
    return field_name(k), v


def config_hash(cfg: ExperimentConfig | Mapping) -> str:
    """16 hex digits of SHA-256 over the canonical JSON of the full config (the row's identity)."""
    d = cfg.to_dict() if isinstance(cfg, ExperimentConfig) else dict(cfg)
    blob = json.dumps(d, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def load_scenarios():
    """robots.scenarios, imported only when --scenario is used (it may not exist on every branch)."""
    try:
        return importlib.import_module("robots.scenarios")
    except ModuleNotFoundError as exc:
        if exc.name not in ("robots.scenarios", "robots"):
            raise
        raise ValueError("--scenario needs robots.scenarios (the scenario library), which this "
                         "installation does not have; use --set / --grid instead") from None


@dataclass
class Sweep:
    """A parsed sweep: fixed values, the axes, and the validated configurations (grid order)."""

    axes: dict[str, list] = field(default_factory=dict)  # field → values, in --grid order
    fixed: dict[str, object] = field(default_factory=dict)  # --set (and the scenario's values)
    scenario: str | None = None
    configs: list[ExperimentConfig] = field(default_factory=list)

    @property
    def swept(self) -> list[str]:
        return list(self.axes)

    def spec(self) -> dict:
        """What identifies the sweep (saved as OUT/sweep.json; a different spec is a different sweep)."""
        return {"axes": self.axes, "fixed": self.fixed, "scenario": self.scenario}

    def hashes(self) -> list[str]:
        return [config_hash(c) for c in self.configs]

    @property
    def total_steps(self) -> int:
        return sum(c.steps for c in self.configs)


def build_sweep(grid: Sequence[str] = (), sets: Sequence[str] = (), scenario: str | None = None) -> Sweep:
    """Parse ``--grid`` / ``--set`` / ``--scenario`` and validate every configuration."""
    axes: dict[str, list] = {}
    for item in grid:
        if "=" in item and item.split("=", 1)[0].strip().replace("-", "_") not in FIELDS:
            name, text = (part.strip() for part in item.split("=", 1))
            _check_model_param(name, sets)
            axes[name] = _model_param_values(name, text)
            continue
        name, text = _split(item, "--grid")
        if name in axes:
            raise ValueError(f"{name}: given twice in --grid")
        axes[name] = parse_values(name, text)
    fixed: dict[str, object] = {}
    model_sets = [it for it in sets if "=" in it and it.split("=", 1)[0].strip().replace("-", "_") not in FIELDS]
    if model_sets:  # a network's own declared parameters (solvers.network.Param) → model_args
        from app.cli import parse_assignments

        head = [it for it in sets if it not in model_sets and it.split("=", 1)[0].strip() in ("model", "activation")]
        fixed["model_args"] = parse_assignments(head + model_sets)["model_args"]
        sets = [it for it in sets if it not in model_sets]
    for item in sets:
        name, text = _split(item, "--set")
        if name in axes:
            raise ValueError(f"{name}: both in --grid and --set")
        if name in fixed:
            raise ValueError(f"{name}: given twice in --set")
        fixed[name] = parse_value(name, text)
    if scenario is not None:
        mod = load_scenarios()
        sc = mod.get_scenario(scenario)  # ValueError listing the valid names
        robots = tuple(sc.robots)
        for r in ([fixed["robot"]] if "robot" in fixed else axes.get("robot", [])):
            if robots and r not in robots:
                raise ValueError(f"robot: scenario {sc.name!r} runs on {', '.join(robots)}, not {r!r}")
        if "robot" not in fixed and "robot" not in axes and robots:
            axes = {"robot": list(robots), **axes}
        scenario = sc.name
    if not axes:
        raise ValueError("empty grid: give at least one --grid FIELD=v1,v2,… (or --scenario NAME)")
    return sweep_from_spec({"axes": axes, "fixed": fixed, "scenario": scenario})


def _check_model_param(name: str, sets: Sequence[str]) -> None:
    """A --grid NAME that is not a field must be a parameter the --set model (and activation) declares."""
    from app.cli import network_param_names

    head = dict(it.split("=", 1) for it in sets if it.split("=", 1)[0].strip() in ("model", "activation"))
    model = head.get("model", ExperimentConfig.model).strip()
    declared = network_param_names(model, (head.get("activation") or "").strip() or None)
    if name not in declared:
        raise ValueError(f"unknown field {name!r}; valid: {', '.join(FIELDS)}"
                         + (f", or a parameter of {model}: {', '.join(declared)}" if declared else ""))


def _model_param_values(name: str, text: str) -> list[float]:
    """The values of a network parameter's axis: v1,v2,… or lin:/log:LO:HI:N."""
    if text.startswith(("log:", "lin:")):
        parts = text.split(":")
        try:
            lo, hi, n = float(parts[1]), float(parts[2]), int(parts[3])
        except (IndexError, ValueError):
            raise ValueError(f"{name}: expected {parts[0]}:LO:HI:N with numbers, got {text!r}") from None
        raw = np.geomspace(lo, hi, n) if parts[0] == "log" else np.linspace(lo, hi, n)
        return [_clean_float(x) for x in raw]
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{name}: expected numbers v1,v2,…, got {text!r}") from None


def sweep_from_spec(spec: Mapping) -> Sweep:
    """The configurations of a parsed spec (``Sweep.spec()``, as saved in OUT/sweep.json), validated."""
    axes, fixed, scenario = dict(spec["axes"]), dict(spec["fixed"]), spec.get("scenario")
    make = ExperimentConfig
    if scenario is not None:
        mod = load_scenarios()

        def make(**values):
            return mod.scenario_config(scenario, **values)

    configs = []
    names = list(axes)
    for combo in itertools.product(*(axes[n] for n in names)):
        point = dict(zip(names, combo, strict=True))
        values = {**fixed, **{k: v for k, v in point.items() if k in FIELDS}}
        own = {k: v for k, v in point.items() if k not in FIELDS}  # a network's own parameters
        if own:
            values["model_args"] = tuple(sorted({**dict(fixed.get("model_args", ())), **own}.items()))
        try:
            configs.append(make(**values).validate())
        except ValueError as exc:
            where = ", ".join(f"{k}={v}" for k, v in point.items())
            raise ValueError(f"{exc} (grid point {where})") from None
    return Sweep(axes=axes, fixed=fixed, scenario=scenario, configs=configs)
