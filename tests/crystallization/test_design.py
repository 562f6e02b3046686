"""Least costly excitation of the C6b cooling profile for the growth kinetics."""

import numpy as np
import pytest

from casadi_oed.errors import InfeasibleDesignError
from casadi_oed.nonlinear import (
    ExcitationCost,
    Experiment,
    IntegratorSettings,
    PathConstraints,
    PiecewiseConstant,
    RequiredInformation,
    design_experiment,
    excitation_cost,
    fisher_information,
    least_costly_experiment,
    scaled_to_requirement,
)
from crystallization import c6b_model

EDGES = np.linspace(0.0, 30.0, 7)
RECIPE = np.array([28.08, 28.08, 34.88, 32.65, 21.80, 21.80])  # the C6b known-answer holds
MINUTES = np.arange(1.0, 30.01, 1.0)
NOISE = [0.05**2, 0.01**2, 1e-4**2]
MEASURED = ("Ln", "CV", "C")
SUPERSATURATED = PathConstraints(output_bounds={"S": (0.5, np.inf)})


@pytest.mark.slow
def test_least_costly_excitation_halves_the_variances_cheaper_than_d_optimal_and_binary():
    model = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1", "kg"])
    recipe = PiecewiseConstant(EDGES, RECIPE)
    nominal = fisher_information(model, Experiment(recipe, MINUTES, NOISE, MEASURED)).information
    required = RequiredInformation(variances=np.diag(np.linalg.inv(nominal)) / 2)
    cost = ExcitationCost(recipe)  # ∫ (T − T_recipe)² dt
    start = PiecewiseConstant(EDGES, RECIPE + np.random.default_rng(1).choice([-2.0, 2.0], 6))
    experiment = Experiment(start, MINUTES, NOISE, MEASURED)
    design = least_costly_experiment(model, experiment, required, cost, constraints=SUPERSATURATED)
    # Independent check at tight tolerances: variances halved, supersaturation kept.
    checker = model.with_settings(IntegratorSettings(abstol=1e-12, reltol=1e-12))
    information = fisher_information(checker, design.experiment).information
    assert np.all(np.diag(np.linalg.inv(information)) <= required.variances)
    assert checker.simulate(design.profile, MINUTES).outputs[:, 3].min() >= 0.5 - 1e-6
    assert np.all((design.profile.values >= 10.0) & (design.profile.values <= 40.0))
    # The D-optimal profile with twice the budget still falls short of the requirement ...
    d_optimal = design_experiment(
        model,
        experiment,
        criterion="D",
        cost=cost,
        budget=2 * design.cost,
        constraints=SUPERSATURATED,
    )
    assert d_optimal.cost > 1.5 * design.cost
    assert required.margin(d_optimal.information) < 0
    with pytest.raises(InfeasibleDesignError, match="does not meet the required information"):
        scaled_to_requirement(model, d_optimal.experiment, recipe, required)
    # ... and so does a binary sequence of ±10 K around the recipe scaled to the bounds.
    binary = PiecewiseConstant(EDGES, RECIPE + np.random.default_rng(0).choice([-10.0, 10.0], 6))
    assert excitation_cost(model, experiment.with_profile(binary), cost) > 2 * design.cost
    with pytest.raises(InfeasibleDesignError, match="does not meet the required information"):
        scaled_to_requirement(model, experiment.with_profile(binary), recipe, required)
