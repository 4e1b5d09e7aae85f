"""Text shown by the lab: the floating label of each arm, the runs table and the status line.

Pure functions of the session's runs (no viser), names and colours from ``solvers.MODELS``.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

import solvers

GREY = (138, 138, 138)


def display_name(model: str) -> str:
    spec = solvers.MODELS.get(model)
    return spec.display if spec is not None else model


def model_color(model: str) -> tuple[int, int, int]:
    spec = solvers.MODELS.get(model)
    return spec.color if spec is not None else (80, 80, 80)


def run_state(run) -> str:
    """"running", or why and when the run stopped ("diverged at t = 0.352 s: …")."""
    if run.active:
        return "running"
    when = f" at t = {run.stopped_at:.3f} s" if run.stopped_at is not None else ""
    msg = run.message
    return f"{run.status}{when}" + (f": {msg}" if msg and run.status not in ("done",) else "")


Line = tuple[str, tuple[int, int, int], bool]  # text, colour, bold

_FONTS: dict = {}


def _font(size: int, bold: bool):
    from PIL import ImageFont

    key = (size, bold)
    if key not in _FONTS:
        import matplotlib

        ttf = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / ("DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf")
        _FONTS[key] = ImageFont.truetype(str(ttf), size)
    return _FONTS[key]


def label_lines(runs: list, k: float | None) -> list[Line]:
    """The floating label of one arm (one run) or of the overlay (every run): name, state, errors, lens k."""
    out: list[Line] = []
    for r in runs:
        e = r.exp
        out.append((display_name(r.model), model_color(r.model) if r.active else GREY, True))
        if r.active:
            out.append(("running", (43, 138, 62), False))
        else:
            when = f" at t = {r.stopped_at:.3f} s" if r.stopped_at is not None else ""
            out.append((f"{r.status}{when}", (201, 42, 42) if r.exp.failed or r.error else GREY, False))
            for chunk in textwrap.wrap(r.message, 34)[:2]:
                out.append((chunk, (110, 110, 110), False))
        out.append((f"‖p − w‖ = {float(np.linalg.norm(e.tracking_error)):.2e} m", (25, 25, 25), False))
        out.append((f"‖ε‖ = {float(e.residual):.2e}", (25, 25, 25), False))
    if k is not None:
        out.append((f"lens: errors × k, k = {k:g}", (90, 90, 90), False))
    return out


def label_image(lines: list[Line], width: int = 420, size: int = 24) -> np.ndarray:
    """The label as an RGBA image (white card, the model's name in its colour)."""
    from PIL import Image, ImageDraw

    pad, gap = 12, 5
    heights = [int(size * 1.4) if bold else size for _, _, bold in lines]
    h = pad * 2 + sum(heights) + gap * (len(lines) - 1)
    img = Image.new("RGBA", (width, max(h, 2 * pad)), (255, 255, 255, 235))
    draw = ImageDraw.Draw(img)
    y = pad
    for (text, color, bold), hh in zip(lines, heights, strict=True):
        draw.text((pad, y), text, fill=(*color, 255), font=_font(int(size * 1.35) if bold else size, bold))
        y += hh + gap
    draw.rectangle((0, 0, width - 1, img.height - 1), outline=(190, 190, 190, 255), width=2)
    return np.asarray(img)


def runs_table(runs: list) -> str:
    rows = ["| model | status | t [s] | ‖p−w‖ [m] | ‖ε‖ |", "|---|---|---|---|---|"]
    for r in runs:
        e = r.exp
        st = run_state(r).replace("|", "/")
        rows.append(f"| {display_name(r.model)} | {st} | {e.t:.3f} | "
                    f"{np.linalg.norm(e.tracking_error):.2e} | {float(e.residual):.2e} |")
    return "\n".join(rows)


def in_band(exp) -> np.ndarray | None:
    """Joints inside their eq. (27) band: ``Experiment.in_band`` when it exists, else from ξ₁, ξ₂."""
    band = getattr(exp, "in_band", None)
    if callable(band):  # a method (robots' Experiment.in_band()) or a property
        band = band()
    if band is not None:
        return np.asarray(band, dtype=bool)
    kqp = getattr(exp, "kqp", None)
    xi1, xi2 = getattr(kqp, "xi1", None), getattr(kqp, "xi2", None)
    if xi1 is None or xi2 is None:
        return None
    return (exp.q < xi1) | (exp.q > xi2)


def joint_bounds(exp) -> dict:
    """q⁻, ξ₁, ξ₂, q⁺ per joint and (κ₁, κ₂), for the joint chart (None where unknown)."""
    kqp = getattr(exp, "kqp", None)
    c = exp.config
    return {"lower": getattr(exp, "q_lower", None), "upper": getattr(exp, "q_upper", None),
            "xi1": getattr(kqp, "xi1", None), "xi2": getattr(kqp, "xi2", None), "kappa": (c.kappa1, c.kappa2)}
