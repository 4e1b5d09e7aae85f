"""python -m app.reproduce: marker rewriting, the --check comparison, and --check on the fastest section."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from app.reproduce.__main__ import DATA, DOC, main
from app.reproduce.markers import compare, current, rewrite, same_number

DOCTEXT = """# Title

Hand-written text quoting <!-- VALUE: s.x -->1.0e-3<!-- /VALUE --> and keeping its | pipes |.

<!-- BEGIN GENERATED: s-table -->
| a | b |
|---|---|
| 1 | 2 |
<!-- END GENERATED: s-table -->

More hand-written text, a table that is not generated:

| c |
|---|
| 3 |

<!-- BEGIN GENERATED: other -->
untouched: no data for it
<!-- END GENERATED: other -->
"""


def test_rewrite_replaces_the_tables_and_values_and_leaves_the_hand_written_text():
    new, filled = rewrite(DOCTEXT, {"s-table": "| a | b |\n|---|---|\n| 7 | 8 |", "s.x": "5.7e-4"})
    assert sorted(filled) == ["s-table", "s.x"]
    assert "| 7 | 8 |" in new and "| 1 | 2 |" not in new
    assert "quoting <!-- VALUE: s.x -->5.7e-4<!-- /VALUE --> and keeping its | pipes |." in new
    # everything outside the filled markers is byte for byte the same
    assert new.replace("5.7e-4", "1.0e-3").replace("| 7 | 8 |", "| 1 | 2 |") == DOCTEXT
    assert current(new)["other"] == "untouched: no data for it\n"
    again, _ = rewrite(new, {"s-table": "| a | b |\n|---|---|\n| 7 | 8 |", "s.x": "5.7e-4"})
    assert again == new  # idempotent


def test_compare_names_a_changed_cell_and_tolerates_unprinted_digits():
    committed = {"rows": [{"id": "cos | AN", "eps_end": 5.7312e-4, "status": "done"}]}
    assert same_number(5.7312e-4, 5.7349e-4) and not same_number(5.73e-4, 5.80e-4)
    assert compare("s", committed, {"rows": [{"id": "cos | AN", "eps_end": 5.7330e-4, "status": "done"}]}) == []
    diffs = compare("s", committed, {"rows": [{"id": "cos | AN", "eps_end": 7.0e-5, "status": "done"}]})
    assert len(diffs) == 1 and "cos | AN" in diffs[0] and "eps_end" in diffs[0]
    assert compare("s", committed, {"rows": [{"id": "white | AN", "eps_end": 1.0}]})[0].endswith(
        "is not in the committed data")


FASTEST = "s4-paper"  # its check subset: 2 runs of 10 000 Euler steps (the 7.0e-5 cell)


def test_check_on_the_fastest_section_passes_and_a_changed_committed_number_fails(tmp_path: Path, capsys):
    if not (DATA / f"{FASTEST}.json").exists():
        pytest.skip("no stored data for the section")
    data = tmp_path / "data"
    data.mkdir()
    shutil.copy(DATA / f"{FASTEST}.json", data)
    doc = tmp_path / "REPRODUCTION.md"
    shutil.copy(DOC, doc)
    stored = json.loads((data / f"{FASTEST}.json").read_text())
    target = next(r for r in stored["rows"] if r["noise"] == "cos" and r["model"] == "sptc-an-foznn"
                  and r["label"].endswith("α=0.5"))
    target["eps_end"] *= 1.05  # a committed number off in its printed digits
    (data / f"{FASTEST}.json").write_text(json.dumps(stored))
    assert main(["--check", "--section", FASTEST, "--doc", str(doc), "--data", str(data)]) == 1
    err = capsys.readouterr().err
    fails = [ln for ln in err.splitlines() if ln.startswith("FAIL")]
    assert any(target["id"] in ln and "eps_end" in ln for ln in fails), err
    # every other re-run cell agrees with the committed data (the doc mismatch is the tampered table)
    assert all(("eps_end" in ln and target["id"] in ln) or "differs from its stored data" in ln for ln in fails), err


@pytest.mark.parametrize("name", ["tasks", "physics"])  # check subsets measured < 60 s (report of branch wire)
def test_check_of_the_beyond_the_paper_sections_passes_on_the_committed_data(name: str, capsys):
    if not (DATA / f"{name}.json").exists():
        pytest.skip("no stored data for the section")
    assert main(["--check", "--section", name]) == 0, capsys.readouterr().err
    assert "ok" in capsys.readouterr().out
