"""Figures and study reports are written atomically, by one writer each for every study."""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import pytest

import crystallization.main
import inkjet.main
from casadi_oed.files import save_report
from casadi_oed.plotting import save_figure


class _Failing:
    """A figure whose rendering fails halfway, as a full disk or a crash would."""

    def get_layout_engine(self) -> object:
        return object()

    def savefig(self, handle, **_) -> None:
        handle.write(b"\x89PNG half")
        raise OSError("disk full")


def test_the_studies_write_through_the_shared_writers():
    for study in (crystallization.main, inkjet.main):
        assert study.save_figure is save_figure and study.save_report is save_report


def test_a_failed_figure_leaves_the_earlier_file_untouched(tmp_path):
    target = tmp_path / "crystallization_ilc.png"
    target.write_bytes(b"the earlier figure")
    with pytest.raises(OSError, match="disk full"):
        save_figure(_Failing(), target)
    assert target.read_bytes() == b"the earlier figure"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["crystallization_ilc.png"]


def test_a_figure_is_a_complete_png_and_the_report_round_trips(tmp_path):
    figure, axes = plt.subplots()
    axes.plot([0, 1], [1, 0])
    assert save_figure(figure, tmp_path / "figure.png") == "figure.png"
    content = (tmp_path / "figure.png").read_bytes()
    assert content.startswith(b"\x89PNG\r\n\x1a\n") and content.endswith(b"IEND\xaeB`\x82")
    report = {"summary": "ok", "gaps_percent": [1.5, 0.25]}
    save_report(report, tmp_path / "inkjet_report.json")
    assert json.loads((tmp_path / "inkjet_report.json").read_text()) == report
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figure.png", "inkjet_report.json"]
