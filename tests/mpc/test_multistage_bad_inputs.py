"""Bad inputs to the multi-stage process MPC (scenario sets, robust horizon, study).

Every case raises a :mod:`casadi_oed.errors` exception whose message names the
argument and, for a dimension mismatch, both shapes.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from casadi_oed.errors import DimensionError, InputError, InputTypeError
from mpc.estimation_run import LoopEstimator
from mpc.multistage import ScenarioSet, as_scenario_set
from mpc.multistage_study import compare_over_plants, plot_bound_traces
from mpc.process_cases import CSTR, cstr_model
from mpc.process_controller import ProcessMPC
from mpc.process_settings import ProcessMPCSettings
from mpc.process_simulation import ProcessLoopError, ProcessSimulator, run_process_loop
from mpc.scenarios import scenarios_from_ellipsoid
from tests.bad_input_tables import raises_named, table

GRID = np.array([[1.0, 1.0], [1.05, 1.1], [0.95, 0.9]])


@pytest.fixture(scope="module")
def world() -> SimpleNamespace:
    """A CSTR model, a three-scenario controller of horizon 3 and a plant, built once."""
    model = cstr_model()
    settings = ProcessMPCSettings(horizon=3, t_step=CSTR.t_step)
    return SimpleNamespace(
        model=model,
        settings=settings,
        controller=ProcessMPC(model, settings, scenarios=GRID),
        nominal=ProcessMPC(model, settings),
        plant=ProcessSimulator(model, CSTR.t_step),
        beta_only=scenarios_from_ellipsoid((np.array([1.0]), np.array([[0.01]])), 0.95),
    )


class _Fixed:
    """An estimator returning a triple (refused by the loop)."""

    def __call__(self, y, u):
        return y, np.ones(2), 0


CASES = [
    ("points-text", lambda w: ScenarioSet("alpha"), InputTypeError, ("points", "text")),
    ("points-nan", lambda w: ScenarioSet([[1.0, np.nan]]), InputError, ("points", "NaN")),
    ("points-inf", lambda w: ScenarioSet([[1.0, np.inf]]), InputError, ("points",)),
    (
        "points-3d",
        lambda w: ScenarioSet(np.ones((2, 2, 2))),
        DimensionError,
        ("points", "(2, 2, 2)"),
    ),
    ("points-empty", lambda w: ScenarioSet(np.ones((0, 2))), DimensionError, ("points", "(0, 2)")),
    (
        "weights-count",
        lambda w: ScenarioSet(GRID, [0.5, 0.5]),
        DimensionError,
        ("weights", "(2,)", "(3, 2)"),
    ),
    ("weights-negative", lambda w: ScenarioSet(GRID, [1.5, -0.25, -0.25]), InputError, (">= 0",)),
    ("weights-nan", lambda w: ScenarioSet(GRID, [np.nan, 0.5, 0.5]), InputError, ("weights",)),
    ("weights-sum", lambda w: ScenarioSet(GRID, [0.5, 0.3, 0.3]), InputError, ("sum to 1", "1.1")),
    ("weights-text", lambda w: ScenarioSet(GRID, "equal"), InputTypeError, ("weights", "text")),
    (
        "grid-unknown-name",
        lambda w: ScenarioSet.grid(w.model, {"alpa": [1.0]}),
        InputError,
        ("alpa", "alpha"),
    ),
    ("grid-no-values", lambda w: ScenarioSet.grid(w.model, {}), InputTypeError, ("values",)),
    ("grid-empty-list", lambda w: ScenarioSet.grid(w.model, {"alpha": []}), InputError, ("alpha",)),
    ("grid-model", lambda w: ScenarioSet.grid("cstr", {"alpha": [1]}), InputTypeError, ("model",)),
    (
        "ellipsoid-dimension",
        lambda w: ScenarioSet.from_ellipsoid(w.beta_only, w.model),
        DimensionError,
        ("(3, 1)", "2 parameters", "indices"),
    ),
    (
        "ellipsoid-index",
        lambda w: ScenarioSet.from_ellipsoid(w.beta_only, w.model, [5]),
        InputError,
        ("indices", "0..1"),
    ),
    (
        "ellipsoid-type",
        lambda w: ScenarioSet.from_ellipsoid(GRID, w.model),
        InputTypeError,
        ("ParameterScenarios",),
    ),
    (
        "mpc-scenario-width",
        lambda w: ProcessMPC(w.model, w.settings, scenarios=np.ones((3, 3))),
        DimensionError,
        ("scenarios", "(3, 3)", "2 parameters"),
    ),
    (
        "mpc-scenarios-text",
        lambda w: ProcessMPC(w.model, w.settings, scenarios="grid"),
        InputTypeError,
        ("scenarios",),
    ),
    (
        "mpc-scenarios-dict",
        lambda w: ProcessMPC(w.model, w.settings, scenarios={"alpha": [1.0]}),
        InputTypeError,
        ("scenarios", "ScenarioSet"),
    ),
    (
        "robust-horizon-zero",
        lambda w: ProcessMPCSettings(horizon=3, robust_horizon=0),
        InputError,
        ("robust_horizon",),
    ),
    (
        "robust-horizon-beyond",
        lambda w: ProcessMPCSettings(horizon=3, robust_horizon=4),
        InputError,
        ("robust_horizon", "1..horizon = 3", "4"),
    ),
    (
        "robust-horizon-float",
        lambda w: ProcessMPCSettings(horizon=3, robust_horizon=1.5),
        InputTypeError,
        ("robust_horizon",),
    ),
    (
        "robust-horizon-bool",
        lambda w: ProcessMPCSettings(horizon=3, robust_horizon=True),
        InputTypeError,
        ("robust_horizon",),
    ),
    (
        "set-scenarios-count",
        lambda w: w.controller.set_scenarios(GRID[:2]),
        DimensionError,
        ("scenarios", "(2, 2)", "(3, 2)"),
    ),
    (
        "set-scenarios-nominal",
        lambda w: w.nominal.set_scenarios(GRID),
        InputError,
        ("multi-stage", "scenarios="),
    ),
    (
        "step-scenarios-nominal",
        lambda w: w.nominal.step(CSTR.x0, scenarios=GRID),
        InputError,
        ("scenarios", "nominal"),
    ),
    (
        "step-p-shape",
        lambda w: w.controller.step(CSTR.x0, p=np.ones((2, 2))),
        DimensionError,
        ("p", "(2, 2)", "(3, 2)", "(2,)"),
    ),
    (
        "step-p-vector-length",
        lambda w: w.controller.step(CSTR.x0, p=np.ones(3)),
        DimensionError,
        ("p",),
    ),
    ("step-p-nan", lambda w: w.controller.step(CSTR.x0, p=[np.nan, 1.0]), InputError, ("p",)),
    ("moved-to-shape", lambda w: ScenarioSet(GRID).moved_to([1.0]), DimensionError, ("center",)),
    (
        "as-set-width",
        lambda w: as_scenario_set(ScenarioSet(GRID), 3, "uncertainty"),
        DimensionError,
        ("uncertainty", "(3, 2)", "(S, 3)"),
    ),
    (
        "loop-estimator-triple",
        lambda w: run_process_loop(w.nominal, w.plant, 1, x0=CSTR.x0, estimator=_Fixed()).x,
        ProcessLoopError,
        ("pair", "3"),
    ),
    (
        "loop-estimator-flag",
        lambda w: LoopEstimator(object(), feed_parameters="yes"),
        InputTypeError,
        (),
    ),
    (
        "study-plants-width",
        lambda w: compare_over_plants(
            {"n": w.nominal},
            w.model,
            np.ones((2, 3)),
            1,
            x0=CSTR.x0,
            t_step=0.005,
            state=2,
            upper=1,
        ),
        DimensionError,
        ("plants", "(2, 3)", "(M, 2)"),
    ),
    (
        "study-controller-type",
        lambda w: compare_over_plants(
            {"n": "mpc"}, w.model, GRID, 1, x0=CSTR.x0, t_step=0.005, state=2, upper=1
        ),
        InputTypeError,
        ("controllers['n']", "ProcessMPC"),
    ),
    (
        "study-state-index",
        lambda w: compare_over_plants(
            {"n": w.nominal}, w.model, GRID, 1, x0=CSTR.x0, t_step=0.005, state=7, upper=1
        ),
        InputError,
        ("state", "0..3"),
    ),
    (
        "study-upper-nan",
        lambda w: compare_over_plants(
            {"n": w.nominal}, w.model, GRID, 1, x0=CSTR.x0, t_step=0.005, state=2, upper=np.nan
        ),
        InputError,
        ("upper",),
    ),
    (
        "study-steps-negative",
        lambda w: compare_over_plants(
            {"n": w.nominal}, w.model, GRID, -1, x0=CSTR.x0, t_step=0.005, state=2, upper=1
        ),
        InputError,
        ("steps",),
    ),
    ("plot-empty", lambda w: plot_bound_traces({}, t_step=0.005), InputTypeError, ("studies",)),
]


def test_there_are_enough_cases() -> None:
    assert len(CASES) >= 35


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words) -> None:
    raises_named(world, call, error, words)
