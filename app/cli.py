"""Command-line flags generated from :class:`robots.control.ExperimentConfig` (one home per parameter).

Shared by the headless command (``app.headless``) and the browser lab (``app.lab``): every field
becomes ``--field-name`` (and ``--field_name``), with the field's help text, default and choices;
booleans are ``--flag / --no-flag``; optional numbers take ``none``.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import fields
from pathlib import Path

from robots.control import ExperimentConfig
from solvers import get_spec


def prog_name(module_form: str) -> str:
    """argparse's ``prog``: the console script's name (``tvqp-run``, …) when one started us, else ``module_form``."""
    script = Path(sys.argv[0]).name
    return script if script.startswith("tvqp-") else module_form


def _none_or(conv):
    def parse(text: str):
        if text.strip().lower() in ("none", "null", ""):
            return None
        return conv(text)

    parse.__name__ = conv.__name__
    return parse


def _type_name(f) -> str:
    return str(f.type).replace(" ", "")


def _parse_bool(text: str) -> bool:
    low = text.strip().lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"expected a boolean (true/false), got {text!r}")


def field_converter(f):
    """text → value for the ExperimentConfig field ``f`` (``none`` → None where the field is optional)."""
    if "parse" in f.metadata:
        conv = f.metadata["parse"]
        return _none_or(conv) if "None" in _type_name(f) else conv
    typ = _type_name(f)
    conv = {"str": str, "float": float, "int": int, "bool": _parse_bool}[typ.split("|")[0]]
    return _none_or(conv) if "None" in typ else conv


def network_param_names(model: str, activation: str | None = None) -> tuple[str, ...]:
    """The declared parameters (solvers.network.Param) of the network ``model`` (with ``activation``)."""
    name = ExperimentConfig(model=model, activation=activation).solver_model
    return tuple(p.name for p in getattr(get_spec(name), "params", ()))


def parse_assignments(items: list[str], model: str | None = None, activation: str | None = None) -> dict:
    """``["NAME=VALUE", ...]`` → {field: value} for ExperimentConfig fields; ValueError names the bad item.

    A NAME that is not a field but a declared parameter of the network (``model`` with ``activation``,
    or the ``model`` / ``activation`` set among the items) goes into ``model_args`` (ModelParams.extra).
    """
    known = {f.name: f for f in fields(ExperimentConfig) if f.metadata.get("cli", True)}
    out: dict = {}
    pairs = []
    for it in items:
        if "=" not in it:
            raise ValueError(f"expected NAME=VALUE, got {it!r}")
        name, text = (part.strip() for part in it.split("=", 1))
        pairs.append((name.replace("-", "_"), text))
    for name, text in pairs:  # model and activation first: they decide which extra names are valid
        if name in ("model", "activation"):
            out[name] = field_converter(known[name])(text)
    model = out.get("model", model if model is not None else ExperimentConfig.model)
    activation = out.get("activation", activation)
    extra: dict[str, float] = {}
    for name, text in pairs:
        if name in ("model", "activation"):
            continue
        if name not in known:
            declared = network_param_names(model, activation)
            if name not in declared:
                raise ValueError(f"unknown parameter {name!r}; valid: {', '.join(known)}"
                                 + (f", or a parameter of {model}: {', '.join(declared)}" if declared else ""))
            try:
                extra[name] = float(text)
            except ValueError:
                raise ValueError(f"{name}: expected a number, got {text!r}") from None
            continue
        try:
            out[name] = field_converter(known[name])(text)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    if extra:
        out["model_args"] = tuple(sorted(extra.items()))
    return out


def add_config_flags(group, defaults: ExperimentConfig | None = None, skip: tuple[str, ...] = ()) -> None:
    """Add one flag per ExperimentConfig field (except ``skip``) to an argparse parser or group."""
    defaults = ExperimentConfig() if defaults is None else defaults
    for f in fields(ExperimentConfig):
        if f.name in skip or not f.metadata.get("cli", True):
            continue
        names = ["--" + f.name.replace("_", "-")]
        if "_" in f.name:
            names.append("--" + f.name)
        kw = dict(dest=f.name, default=getattr(defaults, f.name), help=f.metadata.get("help", ""))
        if _type_name(f).startswith("bool"):
            group.add_argument(*names, action=argparse.BooleanOptionalAction, **kw)
            continue
        conv = field_converter(f)
        if "choices" in f.metadata and not f.metadata.get("open_choices"):
            kw["choices"] = f.metadata["choices"]
        elif "choices" in f.metadata:  # e.g. path: a built-in name, or a waypoint file
            kw["help"] = f"{{{','.join(f.metadata['choices'])}}} or " + kw["help"]
        if f.metadata.get("multi"):
            kw["nargs"] = "+"
        group.add_argument(*names, type=conv, metavar=f.name.upper() if "choices" not in kw else None, **kw)
        if f.name == "obstacles":  # one sphere per flag, repeatable; appended to --obstacles (robots.obstacles)
            group.add_argument("--obstacle", action="append", default=[], dest="obstacle_items",
                               metavar="X,Y,Z,R[@VX,VY,VZ]",
                               help="a sphere the arm keeps safety_distance from [m, base frame] (ours; "
                                    "repeatable; appended to --obstacles)")


def config_from_args(ns: argparse.Namespace, skip: tuple[str, ...] = ()) -> ExperimentConfig:
    """The ExperimentConfig the parsed flags describe (fields in ``skip`` keep their defaults)."""
    def value(f):
        v = getattr(ns, f.name)
        return ",".join(v) if isinstance(v, list) else v  # a multi flag's values

    values = {f.name: value(f) for f in fields(ExperimentConfig) if f.name not in skip and hasattr(ns, f.name)}
    items = [s for s in getattr(ns, "obstacle_items", None) or [] if s.strip()]
    if items and "obstacles" not in skip:
        values["obstacles"] = ";".join([*([values["obstacles"]] if values.get("obstacles") else []), *items])
    return ExperimentConfig(**values)


def robot_list_requested(argv: list[str]) -> bool:
    """``--robot list`` (or ``--robot=list``) in argv: print the shipped arms instead of running."""
    return any(a == "--robot=list" or (a == "--robot" and i + 1 < len(argv) and argv[i + 1] == "list")
               for i, a in enumerate(argv))


def add_scenario_flag(parser) -> None:
    """``--scenario NAME`` (robots.scenarios): its values become the flags' defaults; ``list`` lists them."""
    parser.add_argument("--scenario", metavar="NAME", default=None,
                        help="start from a named scenario (robots.scenarios): its values become the defaults, "
                             "other flags override them; 'list' prints the scenarios")


def scenario_defaults(argv: list[str]) -> tuple[str | None, ExperimentConfig]:
    """(scenario name or 'list' or None, the defaults it gives) from ``--scenario`` in argv.

    Raises ValueError (listing the valid names) for an unknown scenario.
    """
    from robots.scenarios import get_scenario

    pre = argparse.ArgumentParser(add_help=False)
    add_scenario_flag(pre)
    ns, _ = pre.parse_known_args(argv)
    if ns.scenario in (None, "list"):
        return ns.scenario, ExperimentConfig()
    sc = get_scenario(ns.scenario)
    return sc.name, ExperimentConfig(**sc.values)


def add_plugin_flag(parser) -> None:
    """``--plugin FILE|MODULE`` (repeatable): load networks declared outside the project (solvers.plugins)."""
    parser.add_argument("--plugin", action="append", default=[], metavar="FILE|MODULE",
                        help="load a network plugin: a .py file or a module name (repeatable; docs/MODELS.md); "
                             "installed packages' tvqp_lab.models entry points load by themselves")


def add_set_flag(parser) -> None:
    """``--set NAME=VALUE`` (repeatable): a field, or a declared parameter of the chosen network."""
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="assign",
                        help="an ExperimentConfig field or a parameter the network declares (e.g. --model znn "
                             "--activation sign-bi-power --set r=0.5); repeatable")


def preload_plugins(argv: list[str], strict: bool = True) -> tuple[list, list[str]]:
    """Load the entry points and every ``--plugin`` of ``argv`` before the parser is built (so ``--model``
    accepts their names). Returns (networks, errors); ``strict`` raises the first PluginError."""
    from solvers.plugins import load_all

    pre = argparse.ArgumentParser(add_help=False)
    add_plugin_flag(pre)
    ns, _ = pre.parse_known_args(argv)
    return load_all(ns.plugin, strict=strict)


def apply_assignments(cfg: ExperimentConfig, items: list[str]) -> ExperimentConfig:
    """``cfg`` with the ``--set`` items applied (fields, and the network's own parameters → model_args)."""
    from dataclasses import replace

    if not items:
        return cfg
    values = parse_assignments(items, cfg.model, cfg.activation)
    if "model_args" in values:
        values["model_args"] = tuple(sorted({**dict(cfg.model_args), **dict(values["model_args"])}.items()))
    return replace(cfg, **values)
