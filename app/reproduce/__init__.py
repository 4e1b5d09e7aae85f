"""``python -m app.reproduce``: REPRODUCTION.md's tables and quoted numbers, generated (docs/REPRODUCE.md).

Sections register themselves in :mod:`app.reproduce.registry`; importing this package loads them.
"""

from .registry import SECTIONS, Section, get_section, section

__all__ = ["SECTIONS", "Section", "get_section", "section", "load_sections"]


def load_sections() -> dict[str, Section]:
    """Import the modules that register sections; returns the registry."""
    from . import envelope, physics, s4, s5, tasks  # noqa: F401

    return SECTIONS
