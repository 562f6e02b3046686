"""The main job: ``casadi-oed demo`` writes its report and figures.

The run is the session's ``main_job`` fixture (``tests/conftest.py``): the whole
chain through the CLI with ``--samples 1500 --seed 3 --quick``, shared with the
registry and ``mpc`` step tests.
"""

import numpy as np
import pytest


def test_demo_writes_report_and_figures(main_job):
    assert main_job.status == 0
    report, output = main_job.report, main_job.output
    identification = report["steps"]["identification"]
    assert report["n_samples"] == 1500
    assert report["quick"] is True and report["failed_steps"] == []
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
    # Bombois (2013)'s point (7.3): shaped excitation perturbs y and u less than white noise at the
    # same guarantee, and white noise needs a longer experiment to be as cheap.
    assert design["cost_ratio_white_over_shaped"] > 1.2
    assert design["white_noise_length_to_match"] > 500
    assert design["shaped"]["passed"] and design["white"]["passed"]
    # The lifetime step (Bombois (2013) chapters 8-9): every criterion is stated pass/FAIL
    # with its number, all hold; the realised Σ T comparisons (lower in the mean only) are
    # measurements (the Monte Carlo is benchmarks/bench_iterative.py).
    lifetime = report["steps"]["lifetime"]
    summary = lifetime["summary"]
    assert summary.count(" pass") + summary.count(" FAIL") == len(lifetime["checks"]) == 8
    assert summary.count("vs once: ") == 3
    assert all(lifetime["checks"].values()), lifetime["checks"]
    runs = lifetime["iterative"]
    once, best = runs["identify once"], runs["iterative, receding horizon"]
    assert best["total_cost"] < once["total_cost"]
    for run in runs.values():  # true and measured Σ T_i: two ways to the same cost
        assert run["measured_cost"] == pytest.approx(run["total_cost"], rel=0.2)
    for step in report["steps"].values():
        for name in step["files"]:
            assert (output / name).stat().st_size > 1000
    assert "report and figures written" in main_job.out
    # One progress line per step, in run order, and every step's summary printed.
    steps = list(report["steps"])
    for index, name in enumerate(steps, start=1):
        assert f"[{index}/{len(steps)}] {name}: " in main_job.err
        assert f"  {name}: {report['steps'][name]['summary']}" in main_job.out
