"""Figs. 1–2 of the §4 study (``app.study_tvqp``): states vs x* and residuals, one column per noise."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from solvers import get_spec

if TYPE_CHECKING:
    from .study_tvqp import Case


def case_styles(cases: list[Case]) -> tuple[dict[str, tuple], dict[str, object]]:
    """Line colour (RGB in [0, 1]) and dash per case label: each model's registry colour; the
    variants of one model (the α of Fig. 1) get shades of it, from darker to lighter, and dashes."""
    colors: dict[str, tuple] = {}
    dashes: dict[str, object] = {}
    by_model: dict[str, list[str]] = {}
    for c in cases:
        by_model.setdefault(c.model, [])
        if c.label not in by_model[c.model]:
            by_model[c.model].append(c.label)
    for model, labels in by_model.items():
        rgb = np.array(get_spec(model).color) / 255.0
        for i, lab in enumerate(labels):
            f = 0.0 if len(labels) == 1 else -0.35 + 0.7 * i / (len(labels) - 1)  # < 0: darker, > 0: lighter
            target = 1.0 if f > 0 else 0.0
            colors[lab] = tuple(float(v) for v in rgb + abs(f) * (target - rgb))
            dashes[lab] = "-" if i == 0 else (0, (4, 1.5 * i))
    return colors, dashes


def plot_figures(results, x_star: np.ndarray, dt: float, out: Path) -> list[Path]:
    """Fig. 1 (states, x_star = x* on the runs' grid, dashed) and Fig. 2 (residuals) for the runs at step dt."""
    import matplotlib

    from .study_tvqp import NOISE_CASES

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paper = [(c, r) for c, r, _ in results if r.t[1] - r.t[0] == dt]
    colors, dashes = case_styles([c for c, _ in paper])
    cases = [nc for nc in NOISE_CASES if any(c.noise == nc[0] for c, _ in paper)]
    ncol = len(cases)
    how = paper[0][1].info.get("integrator", "euler")
    suffix = "" if how == "euler" else f", integrator {how} (ours)"
    paths = []
    # Fig. 1: states.
    fig, axes = plt.subplots(2, ncol, figsize=(5 * ncol, 7), sharex=True, squeeze=False)
    for j, (key, title, _) in enumerate(cases):
        for c, r in paper:
            if c.noise != key:
                continue
            for i in range(2):
                axes[i, j].plot(r.t, r.x[:, i], color=colors[c.label], ls=dashes[c.label], lw=0.9,
                                label=c.label)
        t = paper[0][1].t
        for i in range(2):
            axes[i, j].plot(t, x_star[:, i], "k--", lw=1.4, label="x* (quadprog)")
            axes[i, j].set_ylabel(f"x{i + 1}")
            axes[i, j].set_ylim(-1.6, 1.6)
        axes[0, j].set_title(title)
        axes[1, j].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=6, ncol=2, loc="lower right")
    fig.suptitle(f"Eq. (25): neural states vs exact solution (cf. Fig. 1){suffix}")
    fig.tight_layout()
    paths.append(out / "fig1_states.png")
    fig.savefig(paths[-1], dpi=130)
    plt.close(fig)
    # Fig. 2: residuals.
    fig, axes = plt.subplots(1, ncol, figsize=(5 * ncol, 4.2), sharey=True, squeeze=False)
    for j, (key, title, _) in enumerate(cases):
        ax = axes[0, j]
        for c, r in paper:
            if c.noise == key:
                ax.semilogy(r.t, np.maximum(r.residual, 1e-16), color=colors[c.label], ls=dashes[c.label],
                            lw=0.9, label=c.label)
        ax.axvline(paper[0][1].params.t_c, color="grey", ls=":", lw=1)
        ax.set_title(title)
        ax.set_xlabel("t [s]")
        ax.set_ylim(1e-12, 1e1)
    axes[0, 0].set_ylabel("‖ε(t)‖₂")
    axes[0, -1].legend(fontsize=6, ncol=2, loc="lower right")
    fig.suptitle(f"Eq. (25): residual errors (cf. Fig. 2){suffix}")
    fig.tight_layout()
    paths.append(out / "fig2_residuals.png")
    fig.savefig(paths[-1], dpi=130)
    plt.close(fig)
    return paths
