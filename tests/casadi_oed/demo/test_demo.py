"""The main job: ``casadi-oed demo`` writes its report and figures."""

import json

import numpy as np

from casadi_oed.cli import main


def test_demo_writes_report_and_figures(tmp_path, capsys):
    assert main(["demo", "--output", str(tmp_path), "--samples", "1500", "--seed", "3"]) == 0
    report = json.loads((tmp_path / "report.json").read_text())
    identification = report["steps"]["identification"]
    assert report["n_samples"] == 1500
    # The identified θ̂ is within a few standard deviations of the Landau θ0.
    theta = np.array(identification["theta"])
    theta0 = np.array(report["steps"]["experiment"]["plant"]["theta0"])
    sd = np.array(identification["standard_deviation"])
    assert np.all(np.abs(theta - theta0) < 5 * sd)
    assert identification["covariance_vs_asymptotic_relative_error"] < 0.3
    validation = report["steps"]["validation"]
    # C(θ̂) from the PID design method is robustly stable over the identified D.
    assert validation["report"]["stability"]["stable"] is True
    design = report["steps"]["design"]
    # The seed's point (7.3): shaped excitation perturbs y and u less than white noise at the
    # same guarantee, and white noise needs a longer experiment to be as cheap.
    assert design["cost_ratio_white_over_shaped"] > 1.2
    assert design["white_noise_length_to_match"] > 500
    assert design["shaped"]["passed"] and design["white"]["passed"]
    for step in report["steps"].values():
        for name in step["files"]:
            assert (tmp_path / name).stat().st_size > 1000
    assert "report and figures written" in capsys.readouterr().out
