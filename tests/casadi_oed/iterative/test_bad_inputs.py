"""Bad inputs to :mod:`casadi_oed.iterative` get a casadi_oed.errors exception naming the argument.

Each case asserts the exception class (a subclass of :class:`~casadi_oed.errors.OEDError`,
never a bare builtin) and the words its message must contain: the argument and what
is allowed. The settings classes and rules are tried with text, booleans, NaN,
negative and non-integer counts and misspelt keywords.
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.iterative import (
    IntervalPlanner,
    IterativeSettings,
    ModellingErrorCost,
    PIDRule,
    PolePlacementPI,
    excitation_cost,
    iterative_design,
    measured_costs,
    modelling_error,
    realize_excitation,
    run_iterative,
    smallest_gamma,
    validate_interval,
)
from tests.bad_input_tables import raises_named, table

from .rules_for_tests import FIRST_ORDER, THETA0, VARIANCE

RULE = PolePlacementPI()


def make_world() -> SimpleNamespace:
    """Valid objects to spoil: M_1 from 200 closed-loop samples, its V'', one plan."""
    plant = oed.Plant(FIRST_ORDER, THETA0, VARIANCE)
    rng = np.random.default_rng(3)
    controller = RULE.controller(FIRST_ORDER, THETA0)
    data = oed.simulate(plant, 0.3 * rng.standard_normal(200), controller=controller, rng=rng)
    initial = oed.identify(FIRST_ORDER, data)
    cost = ModellingErrorCost(FIRST_ORDER, initial.theta, initial.noise_variance, RULE, n_grid=64)
    gamma = smallest_gamma(initial.information, cost.hessian, 0.95)
    settings = IterativeSettings(2, 200, 1.5 * gamma)
    plan = iterative_design(
        FIRST_ORDER,
        initial.theta,
        initial.information,
        initial.noise_variance,
        controller,
        cost.hessian,
        settings,
    )
    return SimpleNamespace(
        plant=plant,
        controller=controller,
        data=data,
        initial=initial,
        cost=cost,
        gamma=gamma,
        settings=settings,
        plan=plan,
    )


@pytest.fixture(scope="module")
def world() -> SimpleNamespace:
    """The valid objects, built once for the module."""
    return make_world()


def _settings(**changes: Any) -> IterativeSettings:
    return IterativeSettings(**{"n_intervals": 2, "n_samples": 100, "t_max": 1.0, **changes})


def _cost(w: SimpleNamespace, **changes: Any) -> ModellingErrorCost:
    arguments = {
        "structure": FIRST_ORDER,
        "theta_hat": w.initial.theta,
        "noise_variance": w.initial.noise_variance,
        "rule": RULE,
        "n_grid": 32,
        **changes,
    }
    options = {key: arguments.pop(key) for key in ("n_grid", "step") if key in arguments}
    return ModellingErrorCost(**arguments, **options)


def _design(w: SimpleNamespace, **changes: Any) -> Any:
    arguments = {
        "structure": FIRST_ORDER,
        "theta": w.initial.theta,
        "information": w.initial.information,
        "noise_variance": w.initial.noise_variance,
        "controller": w.controller,
        "hessian": w.cost.hessian,
        "settings": w.settings,
        **changes,
    }
    updates = arguments.pop("updates", "every")
    return iterative_design(**arguments, updates=updates)


def _run(w: SimpleNamespace, **changes: Any) -> Any:
    options = {"rng": 0, "initial_cost": w.cost, "initial_plan": w.plan, **changes}
    settings = options.pop("settings", w.settings)
    return run_iterative(w.plant, w.initial, RULE, settings, **options)


def _planner(w: SimpleNamespace, **changes: Any) -> IntervalPlanner:
    options = {"redesign": True, "updates": "every", **changes}
    return IntervalPlanner(
        FIRST_ORDER, RULE, w.settings, w.initial.noise_variance, w.cost, **options
    )


INDEFINITE = np.diag([1.0, 1.0, -1.0])

# (id, call on the world, exception class, words the message must contain)
CASES: list[tuple[str, Callable[[SimpleNamespace], Any], type, tuple[str, ...]]] = [
    # -- IterativeSettings ----------------------------------------------------------------
    (
        "IterativeSettings n_intervals zero",
        lambda w: _settings(n_intervals=0),
        InputError,
        ("n_intervals", "positive integer"),
    ),
    (
        "IterativeSettings n_intervals float",
        lambda w: _settings(n_intervals=2.0),
        InputTypeError,
        ("n_intervals",),
    ),
    (
        "IterativeSettings n_intervals bool",
        lambda w: _settings(n_intervals=True),
        InputTypeError,
        ("n_intervals",),
    ),
    (
        "IterativeSettings n_samples text",
        lambda w: _settings(n_samples="100"),
        InputTypeError,
        ("n_samples",),
    ),
    (
        "IterativeSettings n_samples negative",
        lambda w: _settings(n_samples=-100),
        InputError,
        ("n_samples", "positive integer"),
    ),
    (
        "IterativeSettings t_max text",
        lambda w: _settings(t_max="1"),
        InputTypeError,
        ("t_max",),
    ),
    (
        "IterativeSettings t_max negative",
        lambda w: _settings(t_max=-1.0),
        InputError,
        ("t_max", "> 0"),
    ),
    (
        "IterativeSettings t_max nan",
        lambda w: _settings(t_max=np.nan),
        InputError,
        ("t_max",),
    ),
    (
        "IterativeSettings t_max bool",
        lambda w: _settings(t_max=True),
        InputTypeError,
        ("t_max",),
    ),
    (
        "IterativeSettings t_max length",
        lambda w: _settings(t_max=(1.0, 2.0, 3.0)),
        InputError,
        ("t_max", "one per interval"),
    ),
    (
        "IterativeSettings alpha text",
        lambda w: _settings(alpha="0.95"),
        InputTypeError,
        ("alpha",),
    ),
    (
        "IterativeSettings alpha above 1",
        lambda w: _settings(alpha=95),
        InputError,
        ("alpha",),
    ),
    (
        "IterativeSettings spectrum text",
        lambda w: _settings(spectrum="MA"),
        InputTypeError,
        ("spectrum",),
    ),
    (
        "IterativeSettings cost text",
        lambda w: _settings(cost="output power"),
        InputTypeError,
        ("cost",),
    ),
    (
        "IterativeSettings objective",
        lambda w: _settings(objective="cheapest"),
        InputError,
        ("objective", "'bound'"),
    ),
    (
        "IterativeSettings unknown keyword",
        lambda w: _settings(n_interval=3),
        InputTypeError,
        ("n_interval", "n_intervals"),
    ),
    (
        "IterativeSettings tail start",
        lambda w: w.settings.tail(5),
        InputError,
        ("start",),
    ),
    (
        "IterativeSettings tail start float",
        lambda w: w.settings.tail(0.5),
        InputTypeError,
        ("start",),
    ),
    # -- the rules ------------------------------------------------------------------------
    (
        "PolePlacementPI pole zero",
        lambda w: PolePlacementPI(pole=0.0),
        InputError,
        ("pole", "(0, 1)"),
    ),
    (
        "PolePlacementPI pole text",
        lambda w: PolePlacementPI(pole="0.6"),
        InputTypeError,
        ("pole",),
    ),
    (
        "PolePlacementPI pole bool",
        lambda w: PolePlacementPI(pole=True),
        InputTypeError,
        ("pole",),
    ),
    (
        "PolePlacementPI pole nan",
        lambda w: PolePlacementPI(pole=np.nan),
        InputError,
        ("pole",),
    ),
    (
        "PolePlacementPI unknown keyword",
        lambda w: PolePlacementPI(poles=0.5),
        InputTypeError,
        ("poles", "pole"),
    ),
    (
        "PolePlacementPI structure",
        lambda w: PolePlacementPI().gains(oed.OE(2, 2, 1), [0.1, 0.1, 0.1, 0.1]),
        InputError,
        ("structure",),
    ),
    (
        "PIDRule pole_radius above 1",
        lambda w: PIDRule(pole_radius=1.5),
        InputError,
        ("pole_radius", "(0, 1)"),
    ),
    (
        "PIDRule pole_radius text",
        lambda w: PIDRule(pole_radius="0.8"),
        InputTypeError,
        ("pole_radius",),
    ),
    (
        "PIDRule start length",
        lambda w: PIDRule(start=(1.0, 2.0)),
        InputError,
        ("start", "3 gains"),
    ),
    (
        "PIDRule start text",
        lambda w: PIDRule(start="0 0 0"),
        InputTypeError,
        ("start",),
    ),
    (
        "PIDRule unknown keyword",
        lambda w: PIDRule(radius=0.8),
        InputTypeError,
        ("radius", "pole_radius"),
    ),
    # -- the modelling-error cost ---------------------------------------------------------
    (
        "ModellingErrorCost noise_variance text",
        lambda w: _cost(w, noise_variance="0.1"),
        InputTypeError,
        ("noise_variance",),
    ),
    (
        "ModellingErrorCost noise_variance negative",
        lambda w: _cost(w, noise_variance=-0.1),
        InputError,
        ("noise_variance", "> 0"),
    ),
    (
        "ModellingErrorCost rule text",
        lambda w: _cost(w, rule="PID"),
        InputTypeError,
        ("rule",),
    ),
    (
        "ModellingErrorCost n_grid small",
        lambda w: _cost(w, n_grid=8),
        InputError,
        ("n_grid", ">= 16"),
    ),
    (
        "ModellingErrorCost n_grid float",
        lambda w: _cost(w, n_grid=32.0),
        InputTypeError,
        ("n_grid",),
    ),
    (
        "ModellingErrorCost step zero",
        lambda w: _cost(w, step=0.0),
        InputError,
        ("step", "(0, 1)"),
    ),
    (
        "ModellingErrorCost step text",
        lambda w: _cost(w, step="1e-3"),
        InputTypeError,
        ("step",),
    ),
    (
        "ModellingErrorCost structure text",
        lambda w: _cost(w, structure="BJ"),
        InputTypeError,
        ("structure",),
    ),
    (
        "ModellingErrorCost theta_hat length",
        lambda w: _cost(w, theta_hat=[0.3]),
        DimensionError,
        ("theta_hat",),
    ),
    (
        "modelling_error plant text",
        lambda w: modelling_error("G0", w.controller, w.controller),
        InputTypeError,
        ("plant",),
    ),
    (
        "modelling_error controller text",
        lambda w: modelling_error(w.plant, "C", w.controller),
        InputTypeError,
        ("ideal_controller",),
    ),
    # -- the n-interval design ------------------------------------------------------------
    (
        "smallest_gamma information indefinite",
        lambda w: smallest_gamma(INDEFINITE, w.cost.hessian, 0.95),
        InputError,
        ("information", "positive definite"),
    ),
    (
        "smallest_gamma hessian shape",
        lambda w: smallest_gamma(w.initial.information, np.eye(2), 0.95),
        DimensionError,
        ("hessian",),
    ),
    (
        "smallest_gamma alpha text",
        lambda w: smallest_gamma(w.initial.information, w.cost.hessian, "0.95"),
        InputTypeError,
        ("alpha",),
    ),
    (
        "iterative_design information indefinite",
        lambda w: _design(w, information=INDEFINITE),
        InputError,
        ("information", "positive definite"),
    ),
    (
        "iterative_design hessian shape",
        lambda w: _design(w, hessian=np.eye(2)),
        InputError,
        ("hessian", "3x3"),
    ),
    (
        "iterative_design hessian negative",
        lambda w: _design(w, hessian=-np.eye(3)),
        InputError,
        ("hessian", "semidefinite"),
    ),
    (
        "iterative_design noise_variance text",
        lambda w: _design(w, noise_variance="0.1"),
        InputTypeError,
        ("noise_variance",),
    ),
    (
        "iterative_design noise_variance zero",
        lambda w: _design(w, noise_variance=0.0),
        InputError,
        ("noise_variance", "> 0"),
    ),
    (
        "iterative_design settings text",
        lambda w: _design(w, settings="default"),
        InputTypeError,
        ("settings",),
    ),
    (
        "iterative_design updates",
        lambda w: _design(w, updates="sometimes"),
        InputError,
        ("updates", "'every'"),
    ),
    (
        "iterative_design structure text",
        lambda w: _design(w, structure="BJ"),
        InputTypeError,
        ("structure",),
    ),
    # -- the scheme -----------------------------------------------------------------------
    ("run_iterative settings text", lambda w: _run(w, settings="x"), InputTypeError, ("settings",)),
    ("run_iterative loop text", lambda w: _run(w, loop="linear"), InputTypeError, ("loop",)),
    ("run_iterative measure text", lambda w: _run(w, measure="S"), InputTypeError, ("measure",)),
    ("run_iterative updates", lambda w: _run(w, updates="never"), InputError, ("updates",)),
    ("run_iterative rng missing", lambda w: _run(w, rng=None), InputError, ("rng",)),
    ("run_iterative rng text", lambda w: _run(w, rng="seed"), InputTypeError, ("rng",)),
    (
        "run_iterative redesign no",
        lambda w: _run(w, redesign="no"),
        InputTypeError,
        ("redesign",),
    ),
    ("run_iterative omega text", lambda w: _run(w, omega="log"), InputTypeError, ("omega",)),
    (
        "run_iterative initial_plan other",
        lambda w: _run(w, initial_plan=w.plan, updates="once"),
        InputError,
        ("initial_plan",),
    ),
    (
        "run_iterative initial_cost text",
        lambda w: _run(w, initial_cost="V"),
        InputTypeError,
        ("initial_cost",),
    ),
    (
        "run_iterative plant text",
        lambda w: run_iterative("G0", w.initial, RULE, w.settings, rng=0),
        InputTypeError,
        ("plant",),
    ),
    (
        "run_iterative initial text",
        lambda w: run_iterative(w.plant, "M1", RULE, w.settings, rng=0),
        InputTypeError,
        ("initial",),
    ),
    (
        "run_iterative rule text",
        lambda w: run_iterative(w.plant, w.initial, "PID", w.settings, rng=0),
        InputTypeError,
        ("rule",),
    ),
    (
        "IntervalPlanner redesign no",
        lambda w: _planner(w, redesign="no"),
        InputTypeError,
        ("redesign",),
    ),
    (
        "IntervalPlanner updates",
        lambda w: _planner(w, updates="never"),
        InputError,
        ("updates",),
    ),
    (
        "IntervalPlanner noise_variance text",
        lambda w: IntervalPlanner(
            FIRST_ORDER, RULE, w.settings, "0.1", w.cost, redesign=True, updates="every"
        ),
        InputTypeError,
        ("noise_variance",),
    ),
    (
        "realize_excitation n zero",
        lambda w: realize_excitation(w.plan.spectra[0], 0, np.random.default_rng(0)),
        InputError,
        ("n must be a positive integer",),
    ),
    (
        "realize_excitation spectrum text",
        lambda w: realize_excitation("white", 100, np.random.default_rng(0)),
        InputTypeError,
        ("spectrum",),
    ),
    (
        "excitation_cost plant text",
        lambda w: excitation_cost("G0", w.controller, w.plan.spectra[0], w.settings),
        InputTypeError,
        ("plant",),
    ),
    (
        "excitation_cost settings text",
        lambda w: excitation_cost(w.plant, w.controller, w.plan.spectra[0], "default"),
        InputTypeError,
        ("settings",),
    ),
    (
        "excitation_cost spectrum text",
        lambda w: excitation_cost(w.plant, w.controller, "white", w.settings),
        InputTypeError,
        ("spectrum",),
    ),
    (
        "validate_interval estimate text",
        lambda w: validate_interval("M1", w.controller, oed.Sensitivity(), [0.1, 1.0], 0.95),
        InputTypeError,
        ("estimate",),
    ),
    (
        "validate_interval measure text",
        lambda w: validate_interval(w.initial, w.controller, "S", [0.1, 1.0], 0.95),
        InputTypeError,
        ("measure",),
    ),
    (
        "validate_interval alpha text",
        lambda w: validate_interval(w.initial, w.controller, oed.Sensitivity(), [0.1], "0.95"),
        InputTypeError,
        ("alpha",),
    ),
    (
        "measured_costs lengths",
        lambda w: measured_costs(
            w.data, oed.Dataset(u=np.zeros(5), y=np.zeros(5)), w.data, w.settings
        ),
        DimensionError,
        ("unexcited",),
    ),
    (
        "measured_costs settings text",
        lambda w: measured_costs(w.data, w.data, w.data, "default"),
        InputTypeError,
        ("settings",),
    ),
    (
        "measured_costs data text",
        lambda w: measured_costs("data", w.data, w.data, w.settings),
        InputTypeError,
        ("excited",),
    ),
]


def test_there_are_enough_cases():
    assert len(CASES) >= 50


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words):
    raises_named(world, call, error, words)
