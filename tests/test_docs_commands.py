"""The shell commands of README.md and docs/*.md (issue 21): a renamed flag breaks the build, not the reader.

The rule (what is checked, what is run):

* Commands are the lines of the fenced code blocks tagged ``bash``/``sh``/``shell`` or untagged; a
  trailing ``\\`` joins the next line and ``#`` starts a comment.
* An *entry-point command* starts with ``python -m MODULE`` or ``python FILE.py``. For every one, each
  ``--flag`` it shows must appear in the ``--help`` of its entry point: the module plus its
  sub-command (``app --headless``, ``app.sweep report``, ``app.study_robots envelope``, …).
* An entry-point command is also *run* (from the checkout, ``python`` = this interpreter,
  ``TVQP_OFFLINE=1``; it must exit 0) when it finishes quickly by its form: it ends in ``--help`` or
  it lists (``--robot list``, ``--scenario list``); or when its block follows the marker line
  ``<!-- docs-test: run -->`` (a short headless run with a tiny --duration). (Not ``--dry-run``: its
  calibration compiles the models' kernels, minutes on a cold cache.)
* Every other line (pip, ``bash .ci/run``, dask, a lab that serves until stopped, ``python -c``) is
  neither run nor checked.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
MARKER = "<!-- docs-test: run -->"
SUBCOMMANDS = {"app.sweep": ("report", "map"), "app.study_robots": ("envelope", "soft-weight")}
QUICK = (re.compile(r"--help$"), re.compile(r"--(robot|scenario) list\b"))
ENV = dict(os.environ, TVQP_OFFLINE="1", MPLBACKEND="Agg",
           PYTHONPATH=os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p))


def commands(page: Path) -> list[tuple[str, bool]]:
    """(command, marked to run) for each command line of the page's shell blocks."""
    out: list[tuple[str, bool]] = []
    lines = page.read_text().splitlines()
    i = 0
    while i < len(lines):
        m = re.match(r"^\s*```(\w*)\s*$", lines[i])
        if not m:
            i += 1
            continue
        marked = i > 0 and lines[i - 1].strip() == MARKER
        shell = m.group(1) in ("", "bash", "sh", "shell")
        i += 1
        pending = ""
        while i < len(lines) and not re.match(r"^\s*```\s*$", lines[i]):
            if shell:
                ln = pending + lines[i].strip()
                if ln.endswith("\\"):
                    pending = ln[:-1] + " "
                else:
                    pending = ""
                    if ln:
                        out.append((ln, marked))
            i += 1
        i += 1
    return out


def entry_point(words: list[str]) -> tuple[str, ...] | None:
    """The entry point of ``python -m MODULE …`` / ``python FILE.py …`` with its sub-command, else None."""
    if len(words) < 2 or words[0] != "python" or words[1:3] == ["-m", "pip"]:
        return None
    if words[1] == "-m" and len(words) > 2:
        mod, rest = words[2], words[3:]
        if mod == "app" and "--headless" in rest:
            return ("-m", "app", "--headless")
        if rest and rest[0] in SUBCOMMANDS.get(mod, ()):
            return ("-m", mod, rest[0])
        return ("-m", mod)
    if words[1].endswith(".py") and (ROOT / words[1]).is_file():
        return (words[1],)
    return None


def parse(line: str) -> list[str]:
    """The words of a ``python …`` line (a shell line's quoting); [] for any other line."""
    return shlex.split(line, comments=True) if line.startswith("python ") else []


ALL = [(p.relative_to(ROOT).as_posix(), c, marked) for p in PAGES for c, marked in commands(p)]
ENTRY = [(page, c, marked) for page, c, marked in ALL if entry_point(parse(c))]
RUN = list({" ".join(parse(c)): (page, c) for page, c, marked in reversed(ENTRY)
            if marked or any(q.search(" ".join(parse(c))) for q in QUICK)}.values())[::-1]  # each once


def _python(args, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=ENV, capture_output=True, text=True,
                          timeout=timeout)


@cache
def help_text(ep: tuple[str, ...]) -> str:
    r = _python([*ep, "--help"])
    assert r.returncode == 0, f"python {' '.join(ep)} --help exited {r.returncode}: {r.stderr[-1500:]}"
    return r.stdout


def test_the_rule_finds_the_commands():
    readme = {c for page, c, _ in ENTRY if page == "README.md"}
    assert len(readme) >= 8 and any(c.startswith("python -m app.sweep") for c in readme)
    assert len(RUN) >= 5 and any(page == "README.md" for page, _ in RUN)
    assert any(marked for _, _, marked in ENTRY), f"no block follows {MARKER}"


def test_every_flag_shown_is_a_flag_of_its_entry_point():
    eps = sorted({entry_point(parse(c)) for _, c, _ in ENTRY})
    with ThreadPoolExecutor(4) as pool:  # the --help calls are most of the time: overlap their imports
        list(pool.map(help_text, eps))
    bad = []
    for page, c, _ in ENTRY:
        ep = entry_point(parse(c))
        flags = {w.split("=", 1)[0] for w in parse(c) if w.startswith("--") and len(w) > 2}
        text = help_text(ep)
        bad += [f"{page}: `{c}`: {f} is not in `python {' '.join(ep)} --help`" for f in sorted(flags)
                if not re.search(rf"(?<![\w-]){re.escape(f)}(?![\w-])", text)]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize(("page", "command"), RUN, ids=[f"{p}: {c[:60]}" for p, c in RUN])
def test_the_quick_commands_run(page, command):
    words = parse(command)
    if words[-1] == "--help" and tuple(words[1:-1]) == entry_point(words):
        assert help_text(entry_point(words)).lstrip().startswith("usage"), command  # the same call, cached
        return
    r = _python(words[1:])
    assert r.returncode == 0, f"{page}: `{command}` exited {r.returncode}\n{r.stdout[-1500:]}\n{r.stderr[-1500:]}"
    if words[-1] == "--help":
        assert r.stdout.lstrip().startswith("usage"), r.stdout[:300]


# pages other branches of issue 21 add (the README's table links them already); drop a name once merged
PENDING: set[str] = set()  # pages linked before they exist (none now)


def test_every_relative_link_and_image_resolves():
    bad = []
    for page in PAGES:
        for target in re.findall(r"\]\(([^)\s]+)\)", page.read_text()):
            if re.match(r"^[a-z]+:", target) or target.startswith("#"):
                continue
            path = (page.parent / target.split("#", 1)[0]).resolve()
            rel = path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else str(path)
            if not path.exists() and rel not in PENDING:
                bad.append(f"{page.relative_to(ROOT)}: {target}")
    assert not bad, bad
