"""Bad inputs to the nonlinear design features get a named casadi_oed.errors exception.

The world is a one-state first-order model with four holds and eight samples,
so that the few cases that build an NLP stay fast.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from casadi_oed.errors import DimensionError, InputError, InputTypeError, NotInformativeError
from casadi_oed.nonlinear import (
    BatchExperiment,
    DesignSpace,
    DoESettings,
    ExperimentCost,
    LeastCost,
    MultiStartSettings,
    PiecewiseConstant,
    SampleSelection,
    SequentialSettings,
    as_criterion,
    criterion_at,
    ellipsoid_samples,
    factorial_figure,
    factorial_map,
    latin_hypercube_starts,
    multistart_design,
    optimal_design,
    robust_design,
    sequential_coverage,
    sequential_design,
    sigma_points,
    with_initial_state,
)
from tests.bad_input_tables import raises_named, table

from ._textbook import first_order


@pytest.fixture(scope="module")
def world():
    model = first_order(input_bounds=(-1.0, 1.0))
    template = BatchExperiment(
        PiecewiseConstant(np.linspace(0.0, 8.0, 5), [0.5, -0.5, 0.5, -0.5]),
        np.arange(1.0, 8.01, 1.0),
        1e-2,
    )
    return SimpleNamespace(
        model=model,
        unbounded=first_order(),
        template=template,
        design=optimal_design(model, template, None, "D"),
        cov=np.diag([0.01, 0.02]),
    )


def _design(w, **keywords):
    return optimal_design(w.model, w.template, keywords.pop("space", None), **keywords)


CASES = [
    ("space inputs text", lambda w: DesignSpace(inputs="yes"), InputTypeError, ("inputs",)),
    (
        "space infeasible initial bounds",
        lambda w: DesignSpace(initial_states={"x": (2.0, 1.0)}),
        InputError,
        ("initial_states['x']", "infeasible bound set"),
    ),
    (
        "space initial bound NaN",
        lambda w: DesignSpace(initial_states={"x": (np.nan, 1.0)}),
        InputError,
        ("initial_states['x'] lower",),
    ),
    (
        "space initial bound not a pair",
        lambda w: DesignSpace(initial_states={"x": 1.0}),
        InputTypeError,
        ("initial_states['x']", "pair"),
    ),
    (
        "space duration negative",
        lambda w: DesignSpace(duration=(-1.0, 2.0)),
        InputError,
        ("duration", "positive"),
    ),
    (
        "space input bounds infeasible",
        lambda w: DesignSpace(input_bounds=(1.0, -1.0)),
        InputError,
        ("input_bounds", "infeasible"),
    ),
    (
        "space sampling not a selection",
        lambda w: DesignSpace(sampling=3),
        InputTypeError,
        ("sampling", "SampleSelection"),
    ),
    ("space typo", lambda w: DesignSpace(initial_state={}), InputTypeError, ("initial_state",)),
    ("selection budget 0", lambda w: SampleSelection(budget=0), InputError, ("budget",)),
    ("selection budget text", lambda w: SampleSelection(budget="3"), InputTypeError, ("budget",)),
    (
        "selection rounding 'no'",
        lambda w: SampleSelection(rounding="no"),
        InputTypeError,
        ("rounding",),
    ),
    ("settings tolerance NaN", lambda w: DoESettings(tolerance=np.nan), InputError, ("tolerance",)),
    (
        "settings iterations 0",
        lambda w: DoESettings(max_iterations=0),
        InputError,
        ("max_iterations",),
    ),
    (
        "settings scale text",
        lambda w: DoESettings(scale_variables="no"),
        InputTypeError,
        ("scale_variables",),
    ),
    ("multistart starts 0", lambda w: MultiStartSettings(n_starts=0), InputError, ("n_starts",)),
    (
        "multistart screen negative",
        lambda w: MultiStartSettings(screen=-1),
        InputError,
        ("screen",),
    ),
    ("multistart jobs text", lambda w: MultiStartSettings(n_jobs="2"), InputTypeError, ("n_jobs",)),
    ("cost negative", lambda w: ExperimentCost(sample_cost=-1.0), InputError, ("sample_cost",)),
    (
        "cost reference not a profile",
        lambda w: ExperimentCost(reference=[0.0]),
        InputTypeError,
        ("reference", "InputProfile"),
    ),
    ("sequential level 1.5", lambda w: SequentialSettings(level=1.5), InputError, ("level",)),
    ("sequential rounds 0", lambda w: SequentialSettings(n_rounds=0), InputError, ("n_rounds",)),
    (
        "criterion unknown",
        lambda w: _design(w, criterion="T"),
        InputError,
        ("criterion", "'ME'", "'pseudo-A'"),
    ),
    ("criterion a number", lambda w: as_criterion(3), InputTypeError, ("criterion",)),
    (
        "least cost not a requirement",
        lambda w: LeastCost(np.eye(2)),
        InputTypeError,
        ("required", "RequiredInformation"),
    ),
    (
        "least cost without a cost",
        lambda w: _design(w, criterion=LeastCost.__new__(LeastCost)),
        InputError,
        ("cost=ExperimentCost",),
    ),
    (
        "experiments 0",
        lambda w: _design(w, n_experiments=0),
        InputError,
        ("n_experiments",),
    ),
    (
        "experiments bool",
        lambda w: _design(w, n_experiments=True),
        InputTypeError,
        ("n_experiments",),
    ),
    (
        "start outside bounds",
        lambda w: _design(w, start=[2.0, 0.0, 0.0, 0.0]),
        InputError,
        ("start value 2", "u[0]", "bounds"),
    ),
    (
        "start wrong length",
        lambda w: _design(w, start=[0.5, 0.5]),
        DimensionError,
        ("start", "4"),
    ),
    ("start text", lambda w: _design(w, start="middle"), InputTypeError, ("start",)),
    (
        "start singular",
        lambda w: _design(w, start=np.zeros(4)),
        NotInformativeError,
        ("singular information", "multistart_design"),
    ),
    ("theta wrong length", lambda w: _design(w, theta=[1.0]), DimensionError, ("theta",)),
    (
        "prior wrong shape",
        lambda w: _design(w, prior_information=np.eye(3)),
        DimensionError,
        ("prior_information", "2x2"),
    ),
    (
        "samples wrong shape",
        lambda w: _design(w, samples=np.ones((3, 5))),
        InputError,
        ("samples", "(n, 2)"),
    ),
    (
        "samples and theta",
        lambda w: _design(w, samples=np.ones((3, 2)), theta=[0.5, 2.0]),
        InputError,
        ("theta or samples",),
    ),
    (
        "robust with E",
        lambda w: _design(w, criterion="E", samples=sigma_points([0.5, 2.0], w.cov)),
        InputError,
        ("robust", "smooth"),
    ),
    (
        "order_by unknown",
        lambda w: _design(w, order_by="u[9]"),
        InputError,
        ("order_by", "u[0]"),
    ),
    (
        "initial state unknown",
        lambda w: _design(w, space=DesignSpace(initial_states={"z": (0.0, 1.0)})),
        InputError,
        ("initial_states", "'z'", "['x']"),
    ),
    (
        "budget above candidates",
        lambda w: _design(w, space=DesignSpace(sampling=SampleSelection(budget=9))),
        InputError,
        ("budget 9", "8 candidate"),
    ),
    (
        "input bounds outside the model's",
        lambda w: _design(w, space=DesignSpace(input_bounds=(-2.0, 2.0))),
        InputError,
        ("input_bounds", "only tighter"),
    ),
    (
        "nothing designed",
        lambda w: _design(w, space=DesignSpace(inputs=False)),
        InputError,
        ("designs nothing",),
    ),
    (
        "multistart unknown keyword",
        lambda w: multistart_design(w.model, w.template, None, "D", start=np.zeros(4)),
        InputError,
        ("unknown keywords", "'start'"),
    ),
    (
        "multistart infinite bounds",
        lambda w: multistart_design(w.unbounded, w.template, None, "D"),
        InputError,
        ("finite bounds", "u[0]"),
    ),
    (
        "hypercube infinite bounds",
        lambda w: latin_hypercube_starts(DesignSpace().layout(w.unbounded, w.template), 3),
        InputError,
        ("finite bounds",),
    ),
    (
        "robust covariance shape",
        lambda w: robust_design(w.model, w.template, theta=[0.5, 2.0], covariance=np.eye(3)),
        DimensionError,
        ("covariance", "2x2"),
    ),
    (
        "robust covariance indefinite",
        lambda w: robust_design(w.model, w.template, theta=[0.5, 2.0], covariance=-np.eye(2)),
        InputError,
        ("covariance",),
    ),
    (
        "robust draws without rng",
        lambda w: robust_design(
            w.model, w.template, theta=[0.5, 2.0], covariance=w.cov, n_samples=5
        ),
        InputError,
        ("rng",),
    ),
    (
        "ellipsoid rng not a generator",
        lambda w: ellipsoid_samples([0.5, 2.0], w.cov, 5, rng=3),
        InputTypeError,
        ("rng",),
    ),
    (
        "ellipsoid n 0",
        lambda w: ellipsoid_samples([0.5, 2.0], w.cov, 0, rng=np.random.default_rng()),
        InputError,
        ("n",),
    ),
    (
        "criterion_at not a design",
        lambda w: criterion_at(w.model, w.template, None, "design", np.ones((2, 2))),
        InputTypeError,
        ("design", "DesignResult"),
    ),
    (
        "criterion_at thetas columns",
        lambda w: criterion_at(w.model, w.template, None, w.design, np.ones((2, 3))),
        DimensionError,
        ("thetas", "2 columns"),
    ),
    (
        "factorial one axis",
        lambda w: factorial_map(w.model, w.template, None, {"u[0]": [0.0]}),
        InputError,
        ("exactly two",),
    ),
    (
        "factorial typo",
        lambda w: factorial_map(w.model, w.template, None, {"u[0]": [0.0], "u[l]": [0.0]}),
        InputError,
        ("u[l]",),
    ),
    (
        "factorial outside bounds",
        lambda w: factorial_map(w.model, w.template, None, {"u[0]": [3.0], "u[1]": [0.0]}),
        InputError,
        ("axes['u[0]']", "bounds"),
    ),
    (
        "factorial not a mapping",
        lambda w: factorial_map(w.model, w.template, None, [("u[0]", [0.0])]),
        InputTypeError,
        ("axes",),
    ),
    ("figure not a map", lambda w: factorial_figure({}), InputTypeError, ("FactorialMap",)),
    (
        "initial state typo",
        lambda w: with_initial_state(w.model, {"xx": 1.0}),
        InputError,
        ("xx",),
    ),
    (
        "initial state text",
        lambda w: with_initial_state(w.model, {"x": "one"}),
        InputTypeError,
        ("values['x']",),
    ),
    (
        "sequential rng missing",
        lambda w: sequential_design(w.model, w.template, rng=None),
        InputTypeError,
        ("rng",),
    ),
    (
        "coverage runs 0",
        lambda w: sequential_coverage(w.model, w.template, n_runs=0),
        InputError,
        ("n_runs",),
    ),
]


@table(CASES)
def test_bad_input_is_named(world, call, error, words):
    raises_named(world, call, error, words)
