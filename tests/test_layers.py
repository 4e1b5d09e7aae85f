"""The house's layers (docs: DESIGN.md): imports flow app → robots → solvers. solvers/ imports
nothing from robots/ or app/, and robots/ nothing from app/ — at module level or inside a function
(an import in a function body is a dependency too: ``solvers.check`` once reached robots/ that way)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {"solvers": ("robots", "app"), "robots": ("app",)}


def _imports(path: Path) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
    return found


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_a_layer_imports_nothing_from_the_layers_above(layer):
    bad = [f"{p.relative_to(ROOT)}:{line} imports {mod}"
           for p in sorted((ROOT / layer).rglob("*.py")) for line, mod in _imports(p)
           if mod.split(".")[0] in FORBIDDEN[layer]]
    assert not bad, bad
