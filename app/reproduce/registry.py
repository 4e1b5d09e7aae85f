"""The section registry of ``python -m app.reproduce`` (docs/REPRODUCE.md).

A section is a name, a title, a compute function ``compute(check: bool) -> data`` (JSON-serialisable:
``{"rows": [{"id": …, …}, …], …}``; with ``check=True`` a fast subset of the same rows) and a render
function ``render(data) -> {name: markdown}``: each name fills the block
``<!-- BEGIN GENERATED: name -->…<!-- END GENERATED: name -->`` or the inline span
``<!-- VALUE: name -->…<!-- /VALUE -->`` of REPRODUCTION.md.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

Data = dict
Render = Callable[[Data], dict[str, str]]


@dataclass(frozen=True)
class Section:
    name: str
    title: str
    compute: Callable[[bool], Data]
    render: Render
    cost: str = ""  # what a full compute costs, for --list


SECTIONS: dict[str, Section] = {}


def section(name: str, title: str, render: Render, cost: str = ""):
    """Decorator: register ``compute`` as section ``name`` (rendered by ``render``)."""

    def wrap(compute: Callable[[bool], Data]) -> Callable[[bool], Data]:
        if name in SECTIONS:
            raise ValueError(f"section {name!r} is registered twice")
        SECTIONS[name] = Section(name, title, compute, render, cost)
        return compute

    return wrap


def get_section(name: str) -> Section:
    if name not in SECTIONS:
        raise ValueError(f"unknown section {name!r}; valid: {', '.join(SECTIONS)}")
    return SECTIONS[name]
