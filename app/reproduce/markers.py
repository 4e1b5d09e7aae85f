"""Markers in REPRODUCTION.md and the comparison of ``--check``.

Blocks:  ``<!-- BEGIN GENERATED: name -->`` … ``<!-- END GENERATED: name -->`` (whole lines; the text
between them is replaced by the rendered markdown). Inline:  ``<!-- VALUE: name -->…<!-- /VALUE -->``
(the text between is replaced by the rendered value, e.g. one number quoted in hand-written prose).
Everything outside the markers is left byte for byte as it is.
"""

from __future__ import annotations

import math
import re

BLOCK = re.compile(r"(<!-- BEGIN GENERATED: (?P<name>[\w.:-]+) -->\n)(?P<body>.*?)(<!-- END GENERATED: (?P=name) -->)",
                   re.S)
VALUE = re.compile(r"(<!-- VALUE: (?P<name>[\w.:-]+) -->)(?P<body>.*?)(<!-- /VALUE -->)", re.S)


def names_in(text: str) -> tuple[list[str], list[str]]:
    """(block names, value names) found in ``text``."""
    return [m["name"] for m in BLOCK.finditer(text)], [m["name"] for m in VALUE.finditer(text)]


def rewrite(text: str, rendered: dict[str, str]) -> tuple[str, list[str]]:
    """``text`` with every marker whose name is in ``rendered`` filled; returns (new text, names filled)."""
    filled: list[str] = []

    def block(m: re.Match) -> str:
        if m["name"] not in rendered:
            return m[0]
        filled.append(m["name"])
        body = rendered[m["name"]].rstrip("\n") + "\n"
        return m[1] + body + m[4]

    def value(m: re.Match) -> str:
        if m["name"] not in rendered:
            return m[0]
        filled.append(m["name"])
        return m[1] + rendered[m["name"]].strip() + m[4]

    return VALUE.sub(value, BLOCK.sub(block, text)), filled


def current(text: str) -> dict[str, str]:
    """{name: the text now between its markers}."""
    out = {m["name"]: m["body"] for m in BLOCK.finditer(text)}
    out.update({m["name"]: m["body"] for m in VALUE.finditer(text)})
    return out


SIG_DIGITS = 3  # the tables print at most 3 significant digits
NOT_COMPARED = frozenset({"cpu_s_batch"})  # timings: stored for the record, never a reproduction failure


def same_number(a, b, digits: int = SIG_DIGITS) -> bool:
    """True when a and b print the same at ``digits`` significant digits, or differ by < half a unit of
    the last printed digit (so a value next to a rounding boundary does not fail)."""
    if a is None or b is None:
        return a is None and b is None
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if a == b or f"{a:.{digits - 1}e}" == f"{b:.{digits - 1}e}":
        return True
    scale = max(abs(a), abs(b))
    return abs(a - b) <= 0.5 * 10 ** (math.floor(math.log10(scale)) - digits + 1)


def compare(section: str, committed: dict, fresh: dict) -> list[str]:
    """Differences between ``fresh`` (a --check run: a subset of the rows) and the ``committed`` data:
    one line per cell, naming the section, the row id and the field."""
    out: list[str] = []
    stored = {r["id"]: r for r in committed.get("rows", [])}
    for row in fresh.get("rows", []):
        rid = row["id"]
        if rid not in stored:
            out.append(f"{section}: row {rid!r} is not in the committed data")
            continue
        for k, v in row.items():
            if k in NOT_COMPARED:
                continue
            old = stored[rid].get(k)
            if isinstance(v, (int, float)) and not isinstance(v, bool) or v is None:
                ok = (isinstance(old, (int, float)) or old is None) and same_number(old, v)
            else:
                ok = old == v
            if not ok:
                out.append(f"{section}: row {rid!r}, {k}: committed {old!r}, now {v!r}")
    return out
