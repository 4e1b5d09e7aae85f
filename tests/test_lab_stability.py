"""The lab warns from the shipped stability map before a run starts (and does not guess outside it)."""

from __future__ import annotations

from app.lab.runs import stability_notes
from robots.control import ExperimentConfig


def test_measured_diverging_cell_warns_with_the_evidence():
    notes = stability_notes(ExperimentConfig(dt=1e-3), ["sptc-an-foznn", "qp"])
    assert len(notes) == 1  # qp finishes in its cell: nothing said about it
    assert notes[0].startswith("⚠️ measured: the literal SPTC-AN-FOZNN diverges at dt = 1e-3, t_c = 0.01")
    assert "Euler clamp" in notes[0]


def test_measured_fine_cell_says_nothing():
    assert stability_notes(ExperimentConfig(), ["sptc-an-foznn", "qp"]) == []


def test_outside_the_map_is_said_once_and_not_guessed():
    notes = stability_notes(ExperimentConfig(gamma=3.0), ["sptc-an-foznn", "qp"])
    assert notes == ["ℹ️ outside the measured stability map: gamma = 3 (measured only at 2); no advice"]
