"""Command-line flags generated from :class:`robots.control.ExperimentConfig` (one home per parameter).

Shared by the headless command (``app.headless``) and the browser lab (``app.lab``): every field
becomes ``--field-name`` (and ``--field_name``), with the field's help text, default and choices;
booleans are ``--flag / --no-flag``; optional numbers take ``none``.
"""

from __future__ import annotations

import argparse
from dataclasses import fields

from robots.control import ExperimentConfig


def _none_or(conv):
    def parse(text: str):
        if text.strip().lower() in ("none", "null", ""):
            return None
        return conv(text)

    parse.__name__ = conv.__name__
    return parse


def _bool(text: str) -> bool:
    t = text.strip().lower()
    if t in ("1", "true", "yes", "on"):
        return True
    if t in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"expected true or false, got {text!r}")


def value_parser(f):
    """The str → value conversion of an ExperimentConfig field (the flags' ``type=``; bools too)."""
    typ = str(f.type).replace(" ", "")
    conv = {"bool": _bool, "str": str, "float": float, "int": int}[typ.split("|")[0]]
    return _none_or(conv) if "None" in typ else conv


def add_config_flags(group, defaults: ExperimentConfig | None = None, skip: tuple[str, ...] = ()) -> None:
    """Add one flag per ExperimentConfig field (except ``skip``) to an argparse parser or group."""
    defaults = ExperimentConfig() if defaults is None else defaults
    for f in fields(ExperimentConfig):
        if f.name in skip:
            continue
        names = ["--" + f.name.replace("_", "-")]
        if "_" in f.name:
            names.append("--" + f.name)
        kw = dict(dest=f.name, default=getattr(defaults, f.name), help=f.metadata.get("help", ""))
        typ = str(f.type).replace(" ", "")
        if typ.startswith("bool"):
            group.add_argument(*names, action=argparse.BooleanOptionalAction, **kw)
            continue
        conv = value_parser(f)
        if "choices" in f.metadata:
            kw["choices"] = f.metadata["choices"]
        group.add_argument(*names, type=conv, metavar=f.name.upper() if "choices" not in kw else None, **kw)


def config_from_args(ns: argparse.Namespace, skip: tuple[str, ...] = ()) -> ExperimentConfig:
    """The ExperimentConfig the parsed flags describe (fields in ``skip`` keep their defaults)."""
    return ExperimentConfig(**{f.name: getattr(ns, f.name) for f in fields(ExperimentConfig)
                               if f.name not in skip})
