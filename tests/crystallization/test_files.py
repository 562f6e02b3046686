"""The crystalliser study writes its figures and report atomically."""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import pytest

from crystallization.main import save_figure, write_report


class _Failing:
    """A figure whose rendering fails halfway, as a full disk or a crash would."""

    def get_layout_engine(self) -> object:
        return object()

    def savefig(self, handle, **_) -> None:
        handle.write(b"\x89PNG half")
        raise OSError("disk full")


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
    name = save_figure(figure, tmp_path / "figure.png")
    assert name == "figure.png"
    content = (tmp_path / "figure.png").read_bytes()
    assert content.startswith(b"\x89PNG\r\n\x1a\n") and content.endswith(b"IEND\xaeB`\x82")
    report = {"summary": "ok", "gaps_percent": [1.5, 0.25]}
    write_report(report, tmp_path / "crystallization_report.json")
    assert json.loads((tmp_path / "crystallization_report.json").read_text()) == report
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "crystallization_report.json",
        "figure.png",
    ]
