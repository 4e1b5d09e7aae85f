"""``python -m app.reproduce``: run the studies behind REPRODUCTION.md and rewrite its generated parts.

    python -m app.reproduce                     every section: compute, store, render
    python -m app.reproduce --section NAME      one section (repeatable)
    python -m app.reproduce --list              the sections, their markers and what a full run costs
    python -m app.reproduce --render-only       re-render from the stored data (no run)
    python -m app.reproduce --check             re-run each section's fast subset; exit 1 naming every
                                                cell that differs beyond its printed digits, or a
                                                generated block that does not match the stored data

Stored data: docs/reproduce_data/NAME.json (committed). Exit codes: 0 ok, 1 check failed or a run
failed, 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from . import load_sections
from .markers import compare, current, names_in, rewrite

ROOT = Path(__file__).resolve().parents[2]
DOC, DATA = ROOT / "REPRODUCTION.md", ROOT / "docs" / "reproduce_data"


def data_path(folder: Path, name: str) -> Path:
    return folder / f"{name}.json"


def load_data(folder: Path, name: str) -> dict | None:
    p = data_path(folder, name)
    return json.loads(p.read_text()) if p.exists() else None


def save_data(folder: Path, name: str, data: dict) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = data_path(folder, name)
    p.write_text(json.dumps(data, indent=1, sort_keys=False, allow_nan=True) + "\n")
    return p


def render_all(sections, folder: Path) -> tuple[dict[str, str], list[str]]:
    """Everything the stored data renders to, and the sections without stored data."""
    rendered: dict[str, str] = {}
    missing = []
    for s in sections.values():
        d = load_data(folder, s.name)
        if d is None:
            missing.append(s.name)
            continue
        rendered.update(s.render(d))
    return rendered, missing


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m app.reproduce", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="See docs/REPRODUCE.md (markers, the data folder, adding a section).")
    ap.add_argument("--section", action="append", default=[], metavar="NAME", help="only this section (repeatable)")
    ap.add_argument("--list", action="store_true", help="list the sections and exit")
    ap.add_argument("--render-only", action="store_true", help="re-render REPRODUCTION.md from the stored data")
    ap.add_argument("--check", action="store_true", help="re-run the fast subsets and compare with the stored data")
    ap.add_argument("--doc", type=Path, default=DOC, help="the document to rewrite (default REPRODUCTION.md)")
    ap.add_argument("--data", type=Path, default=DATA, help="the stored data folder (default docs/reproduce_data)")
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    sections = load_sections()
    try:
        chosen = {n: sections[n] for n in a.section} if a.section else dict(sections)
    except KeyError as exc:
        ap.error(f"unknown section {exc.args[0]!r}; valid: {', '.join(sections)}")
    if a.list:
        for s in sections.values():
            d = load_data(a.data, s.name)
            names = sorted(s.render(d)) if d else []
            tail = f"\n{'':16s} markers: {', '.join(names)}" if names else "  (no stored data)"
            print(f"{s.name:16s} {s.title}  [{s.cost or '?'}]" + tail)
        return 0
    if not a.doc.exists():
        ap.error(f"--doc {a.doc}: no such file")
    if a.check:
        return _check(chosen, a.doc, a.data)
    if not a.render_only:
        for s in chosen.values():
            tic = time.perf_counter()
            print(f"[{s.name}] {s.title}: running ({s.cost or 'cost unknown'})", flush=True)
            try:
                data = s.compute(False)
            except (RuntimeError, ValueError) as exc:  # a failed sweep, a refused configuration
                print(f"error: section {s.name}: {exc}", file=sys.stderr)
                return 1
            path = save_data(a.data, s.name, data)
            print(f"[{s.name}] stored {path} ({time.perf_counter() - tic:.0f} s)", flush=True)
    rendered, missing = render_all(sections, a.data)
    text = a.doc.read_text()
    new, filled = rewrite(text, rendered)
    blocks, values = names_in(text)
    unfilled = sorted(set(blocks + values) - set(filled))
    a.doc.write_text(new)
    print(f"{a.doc}: {len(set(filled))} markers filled" + (f"; no data for: {', '.join(unfilled)}" if unfilled else "")
          + (f"; sections without stored data: {', '.join(missing)}" if missing else ""))
    return 0


def _check(chosen, doc: Path, folder: Path) -> int:
    problems: list[str] = []
    text = current(doc.read_text())
    for s in chosen.values():
        stored = load_data(folder, s.name)
        if stored is None:  # nothing committed, nothing to compare: said, not failed
            print(f"[{s.name}] not checked: no stored data in {folder} (python -m app.reproduce --section {s.name} "
                  f"computes it: {s.cost or 'cost unknown'})", flush=True)
            continue
        for name, body in s.render(stored).items():  # the document shows what the stored data renders to
            if name in text and text[name].strip() != body.strip():
                problems.append(f"{s.name}: the text of marker {name!r} in {doc.name} differs from its stored data "
                                f"(re-render with --render-only)")
        tic = time.perf_counter()
        fresh = s.compute(True)
        diffs = compare(s.name, stored, fresh)
        print(f"[{s.name}] {len(fresh.get('rows', []))} rows re-run in {time.perf_counter() - tic:.0f} s: "
              + ("ok" if not diffs else f"{len(diffs)} differ"), flush=True)
        problems += diffs
    for p in problems:
        print("FAIL " + p, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
