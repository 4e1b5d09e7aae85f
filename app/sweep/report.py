"""``python -m app.sweep report OUT``: per-cell tables over the seeds, stability maps, box plots.

A *cell* is one combination of the swept fields other than ``seed``; its statistics are over the
seeds (n = 1 if the seed is not swept). Columns: the runs, the success rate (status ``done``), the
other statuses, then the median and p95 of the max tracking error and of the median residual after
t_c, over the runs that reached T (``done`` or ``limit``; a diverged run's error before it blew up
would flatter it). ``—``: no run of the cell reached T.

Plugins (``--plugin``): the networks of the plugin files the sweep kept in ``OUT/plugins/``
(``store.save_plugins``) are loaded first, then the ``--plugin`` files or modules given here (an
installed package's entry points load by themselves), so a sweep of a plugin network reports
without its original file.

Writes ``OUT/report.md``, ``OUT/report.csv`` and, in ``OUT/figures/``:
  stability_<model>.png  per model, two swept fields (``--axes X,Y``; default dt × t_c, else the
                         swept numbers, else the model), coloured by the median max tracking error,
                         failed cells grey and marked ✗ with their status; one panel per remaining cell
  montecarlo.png         (seed swept) box plots of the max tracking error over the seeds, per cell,
                         coloured by model
"""

from __future__ import annotations

import argparse
import csv
import itertools
import math
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .grid import FIELDS, fmt_value, sweep_from_spec
from .store import load_plugins, read_rows, read_spec

REACHED = ("done", "limit")
STATS = (("max_tracking_error_m", "max err"), ("median_residual_after_tc", "median residual"))
# a sweep of the §4 example (problem=eq25, app.sweep.eq25): the error is max |x − x*| after t_c
EQ25_STATS = (("max_error_after_tc", "max ‖x−x*‖∞ after t_c"), ("median_residual_after_tc", "median residual"))


def stats_for(spec: dict) -> tuple:
    """The two figures of a sweep's cells: STATS, or EQ25_STATS for a sweep of eq. (25)."""
    problem = spec["fixed"].get("problem") or (spec["axes"].get("problem") or [None])[0]
    return EQ25_STATS if problem == "eq25" else STATS


def load(out: Path | str) -> tuple[dict, list[dict], int]:
    """(spec, the rows of the sweep OUT holds, the number of other rows in the folder)."""
    spec = read_spec(out)
    if spec is None:
        raise ValueError(f"{out} holds no sweep (no sweep.json)")
    wanted = set(sweep_from_spec(spec).hashes())
    rows = read_rows(out)
    mine = [r for r in rows if r["config_hash"] in wanted]
    return spec, mine, len(rows) - len(mine)


def cell_fields(axes: dict) -> list[str]:
    return [k for k in axes if k != "seed"]


def _q(values: list[float], q: float) -> float | None:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return float(np.percentile(v, q)) if v else None


def _grid_order(axes: dict, fields_: list[str]):
    def key(values: tuple) -> tuple:
        return tuple(axes[k].index(v) if v in axes[k] else len(axes[k]) for k, v in zip(fields_, values, strict=True))

    return key


def cells(rows: list[dict], axes: dict, stats: tuple = STATS) -> list[dict]:
    """Per cell: its field values, n, success rate, statuses, median/p95 of the STATS (grid order)."""
    fields_ = cell_fields(axes)
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(k) for k in fields_), []).append(r)
    out = []
    for key in sorted(groups, key=_grid_order(axes, fields_)):
        rs = groups[key]
        reached = [r for r in rs if r["status"] in REACHED]
        statuses: dict[str, int] = {}
        for r in rs:
            statuses[r["status"]] = statuses.get(r["status"], 0) + 1
        c = dict(zip(fields_, key, strict=True))
        c.update(n=len(rs), success=sum(r["status"] == "done" for r in rs) / len(rs),
                 statuses=", ".join(f"{k} {v}" for k, v in sorted(statuses.items())),
                 reached=len(reached),
                 failure=max((s for s in statuses if s not in REACHED), key=statuses.get, default=None))
        for col, _ in stats:
            vals = [r.get(col) for r in reached]
            c[f"{col}_median"] = _q(vals, 50)
            c[f"{col}_p95"] = _q(vals, 95)
        out.append(c)
    return out


def _fmt(v) -> str:
    return "—" if v is None else (f"{v:.2e}" if isinstance(v, float) else str(v))


def write_tables(cs: list[dict], fields_: list[str], out: Path, stats: tuple = STATS) -> str:
    cols = fields_ + ["n", "success", "statuses"] + [f"{c}_{s}" for c, _ in stats for s in ("median", "p95")]
    heads = fields_ + ["runs", "success", "statuses"] + [f"{lab} {s}" for _, lab in stats for s in ("median", "p95")]
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for c in cs:
        cells_ = ([fmt_value(c[k]) for k in fields_] + [str(c["n"]), f"{100 * c['success']:.0f} %", c["statuses"]]
                  + [_fmt(c[k]) for k in cols[len(fields_) + 3:]])
        lines.append("| " + " | ".join(cells_) + " |")
    md = "\n".join(lines) + "\n"
    (out / "report.md").write_text(md)
    with open(out / "report.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(cs)
    return md


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def choose_axes(axes: dict, requested: str | None = None) -> tuple[str, str | None]:
    """(x, y) of the stability map: ``requested`` "X,Y", else dt × t_c, else the swept numbers, else model."""
    swept = cell_fields(axes)
    if requested:
        names = [n.strip().replace("-", "_") for n in requested.split(",")]
        bad = [n for n in names if n not in swept]
        if bad or not 1 <= len(names) <= 2:
            raise ValueError(f"--axes: give one or two swept fields (swept: {', '.join(swept)}), got {requested!r}")
        return names[0], names[1] if len(names) == 2 else None
    numeric = [k for k in swept if str(FIELDS[k].type).split("|")[0].strip() in ("float", "int")]
    numeric.sort(key=lambda k: {"dt": 0, "t_c": 1}.get(k, 2))
    if len(numeric) >= 2:
        return numeric[0], numeric[1]
    rest = [k for k in swept if k not in numeric and k != "model"]
    first = numeric or rest or swept
    second = "model" if "model" in swept and first[0] != "model" else None
    return first[0], second


def _label(k: str, v) -> str:
    return f"{k}={fmt_value(v)}"


def plot_stability(cs: list[dict], axes: dict, out: Path, x: str, y: str | None,
                   per_file: tuple[str, ...] | None = None, note: str | Callable[[dict], str] = "",
                   cell: tuple[float, float] = (1.45, 0.75), stat: str = "max_tracking_error_m",
                   stat_label: str = "max tracking error [m]") -> list[Path]:
    """Stability maps: one PNG per combination of ``per_file`` (default: the model, unless it is an axis),
    one panel per combination of the remaining swept fields, x × y cells coloured by the median max
    tracking error. A file with no measured cell is not written."""
    from matplotlib.colors import LogNorm

    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    if per_file is None:
        per_file = ("model",) if "model" in axes and "model" not in (x, y) else ()
    facets = [k for k in cell_fields(axes) if k not in (x, y, *per_file)]
    xs, ys = axes[x], (axes[y] if y else [None])
    col = f"{stat}_median"
    vals = [c[col] for c in cs if c[col] is not None and c[col] > 0]
    norm = LogNorm(min(vals), max(vals)) if vals and min(vals) < max(vals) else None
    combos = list(itertools.product(*(axes[k] for k in facets)))
    ncol = len(axes[facets[-1]]) if facets and len(axes[facets[-1]]) <= 4 else min(3, len(combos))
    nrow = math.ceil(len(combos) / ncol)
    fs = 8 if cell[0] >= 1.2 else 7
    paths = []
    for fv in itertools.product(*(axes[k] for k in per_file)):
        file_sel = dict(zip(per_file, fv, strict=True))
        mine = [c for c in cs if all(c[k] == v for k, v in file_sel.items())]
        if not mine:
            continue
        fig, axs = plt.subplots(nrow, ncol, squeeze=False, layout="constrained",
                                figsize=(1.6 + cell[0] * len(xs) * ncol, 0.8 + (cell[1] * len(ys) + 0.8) * nrow))
        for ax in axs.flat[len(combos):]:
            ax.axis("off")
        im = None
        for ax, combo in zip(axs.flat, combos, strict=False):
            sel = dict(zip(facets, combo, strict=True))
            grid = np.full((len(ys), len(xs)), np.nan)
            for c in mine:
                if any(c[k] != v for k, v in sel.items()) or c[x] not in xs or (y and c[y] not in ys):
                    continue
                i, j = (ys.index(c[y]) if y else 0), xs.index(c[x])
                v = c[col]
                grid[i, j] = v if v is not None else np.nan
                failed = c["n"] - c["reached"]
                if c["reached"] == 0:
                    ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor="0.82", hatch="///",
                                               edgecolor="0.55", lw=0))
                    ax.text(j, i, f"✗\n{c['failure']}", ha="center", va="center", fontsize=fs, color="0.1")
                else:
                    txt = f"{v:.1e}" + (f"\n✗ {failed}/{c['n']}" if failed else "")
                    ax.text(j, i, txt, ha="center", va="center", fontsize=fs, color="w", path_effects=_outline())
            im = ax.imshow(np.ma.masked_invalid(grid), cmap="viridis", norm=norm, aspect="auto", origin="lower")
            ax.set_xticks(range(len(xs)), [fmt_value(v) for v in xs], fontsize=8)
            ax.set_yticks(range(len(ys)), [fmt_value(v) for v in ys] if y else [], fontsize=8)
            ax.set_xlabel(x, fontsize=9)
            if y:
                ax.set_ylabel(y, fontsize=9)
            ax.set_title(", ".join(fmt_value(v) for v in sel.values()), fontsize=9)
        if im is not None:
            fig.colorbar(im, ax=axs.ravel().tolist(), shrink=0.9,
                         label=f"{stat_label}\n(median over seeds)")
        head = ", ".join(_label(k, v) for k, v in file_sel.items())
        text = note(file_sel) if callable(note) else note
        fig.suptitle(f"stability map{': ' + head if head else ''}\n{text + '; ' if text else ''}"
                     f"✗ = no run reached T, k/n = runs that failed", fontsize=9)
        name = "stability" + "".join(("_clamp" if v else "") if k == "euler_clamp" else
                                     "" if (k, v) == ("integrator", "euler") else f"_{fmt_value(v)}"
                                     for k, v in file_sel.items()) + ".png"  # Euler, the paper's: no suffix
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        paths.append(out / name)
    return paths


def _outline():
    from matplotlib import patheffects

    return [patheffects.withStroke(linewidth=2, foreground="k")]


def plot_montecarlo(rows: list[dict], axes: dict, out: Path, per_page: int = 40, stat: str = "max_tracking_error_m",
                    stat_label: str = "max tracking error [m]") -> list[Path]:
    """Box plots of the max tracking error over the seeds, one box per cell, coloured by model."""
    import solvers

    if len(axes.get("seed", [])) < 2:
        return []
    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    fields_ = cell_fields(axes)
    if "model" in fields_:
        fields_ = ["model"] + [k for k in fields_ if k != "model"]
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(k) for k in fields_), []).append(r)
    keys = sorted(groups, key=_grid_order(axes, fields_))
    paths = []
    for page in range(0, len(keys), per_page):
        ks = keys[page: page + per_page]
        fig, ax = plt.subplots(figsize=(2.0 + 0.95 * len(ks), 4.2), layout="constrained")
        for i, k in enumerate(ks):
            rs = groups[k]
            v = [r[stat] for r in rs if r["status"] in REACHED and r.get(stat)]
            model = dict(zip(fields_, k, strict=True)).get("model")
            color = solvers.get_spec(model).color_hex if model in solvers.MODELS else "C0"
            if v:
                b = ax.boxplot([v], positions=[i], widths=0.6, patch_artist=True, showfliers=True)
                b["boxes"][0].set(facecolor=color, alpha=0.7)
                b["medians"][0].set(color="k")
            failed = len(rs) - len(v)
            if failed:
                ax.annotate(f"✗{failed}", (i, 1.0), xycoords=("data", "axes fraction"), ha="center", va="bottom",
                            fontsize=7, color="C3")
        ax.set_yscale("log")
        ax.set_xticks(range(len(ks)), ["\n".join(fmt_value(v) for v in k) for k in ks], fontsize=7)
        ax.set_xlim(-0.7, len(ks) - 0.3)
        ax.set_ylabel(stat_label)
        ax.set_title(f"Monte-Carlo over {len(axes['seed'])} seeds ({' / '.join(fields_)}; ✗k = runs not reaching T)",
                     fontsize=9, pad=14)
        name = "montecarlo.png" if page == 0 else f"montecarlo_{page // per_page + 1}.png"
        fig.savefig(out / name, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(out / name)
    return paths


def fixed_note(spec: dict, row: dict) -> str:
    """The settings every run shares that a reader needs (robot, path, model if not swept; the --set values)."""
    shared = {k: row[k] for k in ("robot", "path", "model") if k not in spec["axes"]}
    shared.update({k: v for k, v in spec["fixed"].items() if k not in shared})
    return ", ".join(f"{k}={fmt_value(v)}" for k, v in shared.items())


def report(out: Path | str, axes_arg: str | None = None) -> tuple[str, list[Path], int]:
    """Write the tables and figures of sweep folder ``out``. Returns (markdown, figure paths, other rows)."""
    out = Path(out)
    load_plugins(out)  # the networks of the plugin files the sweep kept (a PluginError is a ValueError)
    spec, rows, other = load(out)
    if not rows:
        raise ValueError(f"{out} holds no finished run of its sweep yet")
    axes = spec["axes"]
    fields_ = cell_fields(axes)
    stats = stats_for(spec)
    cs = cells(rows, axes, stats)
    md = write_tables(cs, fields_, out, stats)
    x, y = choose_axes(axes, axes_arg)
    label = "max tracking error [m]" if stats is STATS else stats[0][1]
    figs = (plot_stability(cs, axes, out / "figures", x, y, note=fixed_note(spec, rows[0]), stat=stats[0][0],
                           stat_label=label)
            + plot_montecarlo(rows, axes, out / "figures", stat=stats[0][0], stat_label=label))
    return md, figs, other


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m app.sweep report", description=__doc__.split("\n")[0])
    ap.add_argument("out", help="the sweep folder (--out of the sweep)")
    ap.add_argument("--axes", default=None, metavar="X,Y", help="the stability map's two swept fields")
    from app.cli import add_plugin_flag, preload_plugins

    add_plugin_flag(ap)
    ns = ap.parse_args(argv)
    try:
        preload_plugins(list(argv) if argv is not None else sys.argv[1:])  # --plugin, entry points
        md, figs, other = report(ns.out, ns.axes)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(md)
    if other:
        print(f"({other} rows in {ns.out} belong to an earlier sweep and are not in this report)")
    print(f"wrote {Path(ns.out) / 'report.md'}, {Path(ns.out) / 'report.csv'}")
    for p in figs:
        print(f"wrote {p}")
    return 0
