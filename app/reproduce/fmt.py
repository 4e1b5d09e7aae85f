"""Number formats of the generated tables (at most 3 significant digits, as --check compares)."""

from __future__ import annotations

import math


def _significant(v, digits: int) -> str:
    """``digits`` significant digits: 0.887, 1.31e-5 (an exponent below 1e-2); – for None/nan."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    v = float(v)
    if v == 0:
        return "0"
    if abs(v) >= 1e-2:
        return f"{v:.{digits}g}"
    m, e = f"{v:.{digits - 1}e}".split("e")
    return f"{m}e{int(e)}"


def g3(v) -> str:
    """3 significant digits: 0.887, 1.31e-5 (an exponent below 1e-2); – for None/nan."""
    return _significant(v, 3)


def g2(v) -> str:
    """2 significant digits (the same rules as :func:`g3`)."""
    return _significant(v, 2)


def pct(v) -> str:
    """A fraction as a whole percent: 0.687 → 69 %."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    p = 100 * float(v)
    return f"{p:.1e} %" if abs(p) >= 1e4 else f"{p:.0f} %"


def table(header: list[str], rows: list[list[str]], align: str | None = None) -> str:
    """A markdown table; ``align``: one of l/r per column (default: first two left, the rest right)."""
    align = align or "ll" + "r" * (len(header) - 2)
    sep = ["---:" if a == "r" else "---" for a in align]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(sep) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def clean(v):
    """A JSON-safe number (nan → None)."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v
