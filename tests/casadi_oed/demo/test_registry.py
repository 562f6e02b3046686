"""The demo-step registry: discovery through entry points, subsets, errors, CLI options."""

from __future__ import annotations

import json
from importlib import metadata

import pytest

import casadi_oed
from casadi_oed.demo import ENTRY_POINT_GROUP, DemoRun, DemoStep, available_steps, registry
from casadi_oed.demo.cli import main
from casadi_oed.errors import InputError, InputTypeError


def test_packages_built_on_casadi_oed_register_their_steps():
    steps = available_steps()
    # casadi_oed's own steps first, in chain order; mpc and inkjet come from entry points.
    assert list(steps)[:4] == ["experiment", "identification", "validation", "design"]
    assert {"mpc", "inkjet"} <= set(steps)
    names = {entry.name for entry in metadata.entry_points(group=ENTRY_POINT_GROUP)}
    assert {"mpc", "inkjet"} <= names
    assert steps["mpc"].run.__module__ == "mpc.demo"
    orders = [step.order for step in steps.values()]
    assert orders == sorted(orders)


def test_requirements_are_added_in_run_order():
    steps = available_steps()
    assert registry._plan(steps, ["design"]) == [
        "experiment",
        "identification",
        "validation",
        "design",
    ]
    assert registry._plan(steps, ["mpc", "experiment"]) == ["experiment", "identification", "mpc"]
    with pytest.raises(InputError, match=r"\['nope'\] are not demo steps; available: experiment"):
        registry._plan(steps, ["nope"])


def test_an_entry_point_that_is_not_a_step_is_refused(monkeypatch):
    class Entry:
        name, value = "broken", "somewhere:thing"

        def load(self):
            return lambda run: {}

    monkeypatch.setattr(registry.metadata, "entry_points", lambda group: [Entry()])
    with pytest.raises(InputTypeError, match=r"entry point 'broken' .* must be a casadi_oed.demo"):
        available_steps()


def test_a_step_run_without_what_it_needs_names_the_missing_step(tmp_path):
    import numpy as np

    run = DemoRun(tmp_path, 0, 200, np.random.default_rng(0))
    with pytest.raises(InputError, match="run the 'identification' step first"):
        available_steps()["validation"].run(run)


def test_cli_runs_a_subset_and_reports_progress(tmp_path, capsys):
    assert main(["demo", "--output", str(tmp_path), "--steps", "identification"]) == 0
    report = json.loads((tmp_path / "report.json").read_text())
    assert list(report["steps"]) == ["experiment", "identification"]
    assert report["identified_structure"]["structure"] == "ARX"
    captured = capsys.readouterr()
    assert "[1/2] experiment:" in captured.err and "[2/2] identification:" in captured.err
    assert "identification: theta0 in U" in captured.out
    assert main(["demo", "--output", str(tmp_path), "--steps", "experiment", "--quiet"]) == 0
    assert "[1/1]" not in capsys.readouterr().err


def test_cli_rejects_unknown_steps_and_short_experiments(tmp_path, capsys):
    assert main(["demo", "--output", str(tmp_path), "--steps", "experiment,typo"]) == 2
    assert "unknown step(s) typo" in capsys.readouterr().err
    assert main(["demo", "--output", str(tmp_path), "--samples", "10"]) == 2
    assert "--samples must be >= 100, got 10" in capsys.readouterr().err
    assert not (tmp_path / "report.json").exists()


def test_cli_help_shows_the_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["demo", "--help"])
    text = capsys.readouterr().out
    assert "(default: 2000)" in text and "(default: demo-output)" in text


def test_cli_lists_steps_and_prints_its_version(capsys):
    assert main(["demo", "--list"]) == 0
    listing = capsys.readouterr().out
    assert "mpc" in listing and "(needs identification)" in listing
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"casadi-oed {casadi_oed.__version__}"
    assert casadi_oed.__version__ == metadata.version("casadi-oed")


def test_demo_step_is_a_small_value():
    step = DemoStep("x", lambda run: {"summary": "", "files": []}, "a step")
    assert step.requires == () and step.order == 100


def test_a_failing_step_is_reported_and_the_others_still_run(tmp_path, monkeypatch, capsys):
    from casadi_oed.errors import SolverError

    def broken(run):
        raise SolverError("did not converge", solver="IPOPT", status="Maximum_Iterations_Exceeded")

    steps = dict(available_steps())
    steps["validation"] = DemoStep("validation", broken, "broken", ("identification",), 30)
    monkeypatch.setattr(registry, "available_steps", lambda: steps)
    report = registry.run_demo(tmp_path, steps=["design", "identification"])
    assert report["failed_steps"] == ["validation", "design"]
    assert report["steps"]["validation"]["summary"].startswith("FAILED — SolverError")
    assert "needs validation, which failed" in report["steps"]["design"]["summary"]
    assert "theta0 in U" in report["steps"]["identification"]["summary"]
    monkeypatch.setattr("casadi_oed.demo.available_steps", lambda: steps)
    assert main(["demo", "--output", str(tmp_path), "--steps", "validation", "--quiet"]) == 1
    assert "failed steps: validation" in capsys.readouterr().err


def test_step_generators_depend_on_the_seed_and_the_name_only(tmp_path):
    import numpy as np

    first = DemoRun(tmp_path, 7, 200, np.random.default_rng(7))
    second = DemoRun(tmp_path, 7, 200, np.random.default_rng(7))
    second.rng.standard_normal(1000)  # other steps drew from the shared generator
    assert first.step_rng("inkjet").random() == second.step_rng("inkjet").random()
    assert first.step_rng("inkjet").random() != first.step_rng("crystallization").random()
    assert (
        first.step_rng("inkjet").random()
        != DemoRun(tmp_path, 8, 200, None).step_rng("inkjet").random()
    )


def test_quick_is_a_flag_and_defaults_to_the_full_sizes(tmp_path):
    from casadi_oed.demo import run_demo

    with pytest.raises(InputTypeError, match="quick must be True or False, got str 'no'"):
        run_demo(tmp_path, quick="no")
    assert not (tmp_path / "report.json").exists()
    assert DemoRun(tmp_path, 0, 200, None).quick is False
