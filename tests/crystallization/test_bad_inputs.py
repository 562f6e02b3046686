"""Bad inputs to the crystalliser case study get a casadi_oed.errors exception naming the argument.

Each case asserts the exception class (a subclass of
:class:`~casadi_oed.errors.OEDError`, never a bare builtin) and that the message
names the argument. Every argument is checked before any batch is simulated or
any NLP solved, so the table runs in seconds.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.nonlinear import Batch
from crystallization import (
    RecipeOptimizer,
    RecipeSettings,
    SupersaturationILC,
    TruePlant,
    batch_to_batch,
    c6_experiment,
    c6_linear_cooling,
    c6_model,
    c6b_experiment,
    c6b_hold_profile,
    c6b_model,
    cooling_profile,
    estimate_kinetics,
    excitation_study,
    learn_recipe,
    learning_model,
    measured_supersaturation,
    metastable_limit,
    nominal_prior,
    recipe_quality,
    run_closed_loop,
    run_ilc,
    run_steps,
    sampled_model,
    solubility,
)
from crystallization.closed_loop import batch_reference, tracking_settings
from crystallization.informed import (
    growth_monte_carlo,
    growth_requirement,
    informed_study,
    reachable_multiple,
)
from crystallization.main import run_study
from tests.bad_input_tables import raises_named, table

RNG = np.random.default_rng(0)


def build_world(folder: Path) -> SimpleNamespace:
    """Valid objects to spoil (a plain function so that a script can build it too)."""
    model = learning_model()
    profile = c6_linear_cooling(10)
    experiment = c6_experiment(profile, interval=600.0)
    batch = Batch(experiment, np.zeros((3, 2)))
    blocker = folder / "a_file"
    blocker.write_text("not a directory")
    return SimpleNamespace(
        model=model,
        profile=profile,
        experiment=experiment,
        batch=batch,
        reference=np.full(30, 0.02),
        blocker=blocker,
        prior=nominal_prior(model),
    )


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    """Valid objects to spoil, built once."""
    return build_world(tmp_path_factory.mktemp("crystallization_bad_inputs"))


def _settings(**changes: Any) -> RecipeSettings:
    return RecipeSettings(**changes)


def _ilc(w: SimpleNamespace, **changes: Any) -> Any:
    arguments = {"reference": w.reference, "input_weight": 1e-2}
    arguments.update(changes)
    return SupersaturationILC(w.model, **arguments)


def _closed_loop(w: SimpleNamespace, **changes: Any) -> Any:
    arguments: dict[str, Any] = {"rng": np.random.default_rng(0)}
    arguments.update(changes)
    reference = arguments.pop("reference", w.reference)
    return run_closed_loop(w.model, reference, **arguments)


def _informed(w: SimpleNamespace, **changes: Any) -> Any:
    arguments: dict[str, Any] = {"rng": np.random.default_rng(0), "prior": w.prior}
    arguments.update(changes)
    plain = arguments.pop("plain", None)
    return informed_study(w.model, plain, np.eye(4), w.reference, **arguments)


CASES = [
    # -- models ---------------------------------------------------------------------------------
    (
        "c6_model nominal misspelt",
        lambda w: c6_model(nominal={"kgg": 1.0e8}),
        InputError,
        ("nominal", "'kgg'", "did you mean 'kg'"),
    ),
    (
        "c6_model nominal negative activation energy",
        lambda w: c6_model(nominal={"Eb/R": -7517.0}, log_parameters=()),
        InputError,
        ("nominal['Eb/R']", ">= 0"),
    ),
    (
        "c6_model nominal negative growth constant",
        lambda w: c6_model(nominal={"kg": -1.0}, log_parameters=()),
        InputError,
        ("nominal['kg']", "> 0"),
    ),
    (
        "c6_model nominal text",
        lambda w: c6_model(nominal={"kg": "1.44e8"}),
        InputTypeError,
        ("nominal['kg']",),
    ),
    (
        "c6_model nominal bool",
        lambda w: c6_model(nominal={"g": True}),
        InputTypeError,
        ("nominal['g']",),
    ),
    (
        "c6_model nominal not a dict",
        lambda w: c6_model(nominal=[1.0, 2.0]),
        InputTypeError,
        ("nominal",),
    ),
    ("c6_model fixed text", lambda w: c6_model(fixed="kb"), InputTypeError, ("fixed",)),
    (
        "c6_model log_parameters text",
        lambda w: c6_model(log_parameters="kb"),
        InputTypeError,
        ("log_parameters",),
    ),
    (
        "c6_model fixed unknown",
        lambda w: c6_model(fixed=["kbb"]),
        InputError,
        ("fixed", "'kbb'"),
    ),
    (
        "c6b_model nominal misspelt",
        lambda w: c6b_model(nominal={"kaa": 1.0}),
        InputError,
        ("nominal", "'kaa'", "did you mean 'ka'"),
    ),
    (
        "c6b_model nominal nan",
        lambda w: c6b_model(nominal={"k2": np.nan}),
        InputError,
        ("nominal['k2']",),
    ),
    (
        "c6b_model nominal log of negative",
        lambda w: c6b_model(nominal={"kg": -1.0}),
        InputError,
        ("kg",),
    ),
    (
        "c6_linear_cooling zero intervals",
        lambda w: c6_linear_cooling(0),
        InputError,
        ("n_intervals",),
    ),
    (
        "c6_linear_cooling fraction",
        lambda w: c6_linear_cooling(2.5),
        InputTypeError,
        ("n_intervals",),
    ),
    (
        "c6_linear_cooling text",
        lambda w: c6_linear_cooling("3"),
        InputTypeError,
        ("n_intervals",),
    ),
    (
        "c6b_hold_profile empty",
        lambda w: c6b_hold_profile([]),
        InputError,
        ("temperatures",),
    ),
    (
        "c6b_hold_profile text",
        lambda w: c6b_hold_profile(["warm"]),
        InputTypeError,
        ("temperatures",),
    ),
    (
        "c6b_hold_profile below absolute zero",
        lambda w: c6b_hold_profile([-300.0]),
        InputError,
        ("temperatures", "-273.15"),
    ),
    ("solubility text", lambda w: solubility("25"), InputTypeError, ("celsius",)),
    (
        "solubility below absolute zero",
        lambda w: solubility(-300.0),
        InputError,
        ("celsius", "-273.15"),
    ),
    ("metastable_limit text", lambda w: metastable_limit("25"), InputTypeError, ("celsius",)),
    (
        "c6_experiment interval negative",
        lambda w: c6_experiment(w.profile, interval=-60.0),
        InputError,
        ("interval",),
    ),
    (
        "c6_experiment interval text",
        lambda w: c6_experiment(w.profile, interval="60"),
        InputTypeError,
        ("interval",),
    ),
    (
        "c6b_experiment interval longer than the batch",
        lambda w: c6b_experiment(c6b_hold_profile(), interval=60.0),
        InputError,
        ("interval",),
    ),
    # -- the plant ------------------------------------------------------------------------------
    (
        "TruePlant kinetics misspelt",
        lambda w: TruePlant(kinetics={"kgg": 1.0}),
        InputError,
        ("kinetics", "'kgg'", "did you mean 'kg'"),
    ),
    (
        "TruePlant kinetics negative",
        lambda w: TruePlant(kinetics={"kg": -1.0}),
        InputError,
        ("kinetics['kg']",),
    ),
    (
        "TruePlant kinetics negative activation energy",
        lambda w: TruePlant(kinetics={"Eg/R": -1.0}),
        InputError,
        ("kinetics['Eg/R']",),
    ),
    (
        "TruePlant kinetics text",
        lambda w: TruePlant(kinetics="fast"),
        InputTypeError,
        ("kinetics",),
    ),
    (
        "TruePlant settings wrong type",
        lambda w: TruePlant(settings="tight"),
        InputTypeError,
        ("settings",),
    ),
    (
        "TruePlant misspelt keyword",
        lambda w: TruePlant(kinetic={"kg": 1.0}),
        InputTypeError,
        ("kinetic", "did you mean 'kinetics'"),
    ),
    (
        "TruePlant kinetics bool",
        lambda w: TruePlant(kinetics={"b": True}),
        InputTypeError,
        ("kinetics['b']",),
    ),
    (
        "TruePlant kinetics nan",
        lambda w: TruePlant(kinetics={"g": np.nan}),
        InputError,
        ("kinetics['g']",),
    ),
    (
        "TruePlant.run rng seed",
        lambda w: TruePlant().run(w.profile, rng=0),
        InputTypeError,
        ("rng",),
    ),
    (
        "TruePlant.theta model wrong type",
        lambda w: TruePlant().theta("model"),
        InputTypeError,
        ("model",),
    ),
    (
        "learning_model nominal misspelt",
        lambda w: learning_model({"bb": 1.5}),
        InputError,
        ("nominal", "'bb'"),
    ),
    (
        "nominal_prior model wrong type",
        lambda w: nominal_prior("model"),
        InputTypeError,
        ("model",),
    ),
    # -- the recipe -----------------------------------------------------------------------------
    (
        "RecipeSettings n_intervals zero",
        lambda w: _settings(n_intervals=0),
        InputError,
        ("n_intervals",),
    ),
    (
        "RecipeSettings n_intervals fraction",
        lambda w: _settings(n_intervals=2.5),
        InputTypeError,
        ("n_intervals",),
    ),
    (
        "RecipeSettings max_cooling_rate text",
        lambda w: _settings(max_cooling_rate="1.5"),
        InputTypeError,
        ("max_cooling_rate",),
    ),
    (
        "RecipeSettings max_cooling_rate zero",
        lambda w: _settings(max_cooling_rate=0.0),
        InputError,
        ("max_cooling_rate", "> 0"),
    ),
    (
        "RecipeSettings nucleation_penalty negative",
        lambda w: _settings(nucleation_penalty=-1.0),
        InputError,
        ("nucleation_penalty",),
    ),
    (
        "RecipeSettings nucleation_penalty bool",
        lambda w: _settings(nucleation_penalty=True),
        InputTypeError,
        ("nucleation_penalty",),
    ),
    (
        "RecipeSettings smoothing nan",
        lambda w: _settings(smoothing=np.nan),
        InputError,
        ("smoothing",),
    ),
    (
        "RecipeSettings min_supersaturation inf",
        lambda w: _settings(min_supersaturation=np.inf),
        InputError,
        ("min_supersaturation",),
    ),
    (
        "RecipeSettings n_intervals negative",
        lambda w: _settings(n_intervals=-2),
        InputError,
        ("n_intervals", ">= 1"),
    ),
    (
        "RecipeSettings max_iterations fraction",
        lambda w: _settings(max_iterations=2.5),
        InputTypeError,
        ("max_iterations",),
    ),
    (
        "RecipeSettings max_iterations text",
        lambda w: _settings(max_iterations="200"),
        InputTypeError,
        ("max_iterations",),
    ),
    (
        "RecipeSettings tolerance one",
        lambda w: _settings(tolerance=1.0),
        InputError,
        ("tolerance",),
    ),
    (
        "RecipeSettings misspelt keyword",
        lambda w: _settings(n_interval=5),
        InputTypeError,
        ("n_interval", "did you mean 'n_intervals'"),
    ),
    (
        "cooling_profile rates count",
        lambda w: cooling_profile([-1.0, -1.0]),
        DimensionError,
        ("rates", "10"),
    ),
    (
        "cooling_profile rates text",
        lambda w: cooling_profile("fast"),
        InputTypeError,
        ("rates",),
    ),
    (
        "cooling_profile settings wrong type",
        lambda w: cooling_profile(np.zeros(10), "default"),
        InputTypeError,
        ("settings",),
    ),
    (
        "recipe_quality profile wrong type",
        lambda w: recipe_quality(w.model, "linear"),
        InputTypeError,
        ("profile",),
    ),
    (
        "recipe_quality model wrong type",
        lambda w: recipe_quality("model", w.profile),
        InputTypeError,
        ("model",),
    ),
    (
        "recipe_quality nucleation_penalty negative",
        lambda w: recipe_quality(w.model, w.profile, nucleation_penalty=-1.0),
        InputError,
        ("nucleation_penalty",),
    ),
    (
        "RecipeOptimizer model wrong type",
        lambda w: RecipeOptimizer("model"),
        InputTypeError,
        ("model",),
    ),
    (
        "RecipeOptimizer not a C6 model",
        lambda w: RecipeOptimizer(c6b_model()),
        InputError,
        ("C6", "L10"),
    ),
    (
        "RecipeOptimizer settings wrong type",
        lambda w: RecipeOptimizer(w.model, "default"),
        InputTypeError,
        ("settings",),
    ),
    # -- learning and ILC -----------------------------------------------------------------------
    (
        "batch_to_batch n_batches zero",
        lambda w: batch_to_batch(0, rng=RNG),
        InputError,
        ("n_batches",),
    ),
    (
        "batch_to_batch n_batches fraction",
        lambda w: batch_to_batch(2.5, rng=RNG),
        InputTypeError,
        ("n_batches",),
    ),
    ("batch_to_batch rng seed", lambda w: batch_to_batch(1, rng=0), InputTypeError, ("rng",)),
    (
        "batch_to_batch refit_all text",
        lambda w: batch_to_batch(1, rng=RNG, refit_all="no"),
        InputTypeError,
        ("refit_all",),
    ),
    (
        "batch_to_batch prior wrong type",
        lambda w: batch_to_batch(1, rng=RNG, prior=np.eye(4)),
        InputTypeError,
        ("prior",),
    ),
    (
        "batch_to_batch plant wrong type",
        lambda w: batch_to_batch(1, rng=RNG, plant="true"),
        InputTypeError,
        ("plant",),
    ),
    (
        "batch_to_batch model wrong type",
        lambda w: batch_to_batch(1, rng=RNG, model="c6"),
        InputTypeError,
        ("model",),
    ),
    (
        "batch_to_batch recipe_settings wrong type",
        lambda w: batch_to_batch(1, rng=RNG, recipe_settings={"n_intervals": 5}),
        InputTypeError,
        ("recipe_settings",),
    ),
    (
        "batch_to_batch estimation_settings wrong type",
        lambda w: batch_to_batch(1, rng=RNG, estimation_settings="single"),
        InputTypeError,
        ("estimation_settings",),
    ),
    (
        "estimate_kinetics batches text",
        lambda w: estimate_kinetics(w.model, "batch"),
        InputTypeError,
        ("batches",),
    ),
    (
        "estimate_kinetics model wrong type",
        lambda w: estimate_kinetics("model", w.batch),
        InputTypeError,
        ("model",),
    ),
    (
        "run_ilc n_batches zero",
        lambda w: run_ilc(0, rng=RNG, optimum_quality=400.0),
        InputError,
        ("n_batches",),
    ),
    (
        "run_ilc optimum_quality text",
        lambda w: run_ilc(1, rng=RNG, optimum_quality="400"),
        InputTypeError,
        ("optimum_quality",),
    ),
    (
        "run_ilc optimum_quality zero",
        lambda w: run_ilc(1, rng=RNG, optimum_quality=0.0),
        InputError,
        ("optimum_quality",),
    ),
    (
        "run_ilc input_weight negative",
        lambda w: run_ilc(1, rng=RNG, optimum_quality=400.0, input_weight=-1.0),
        InputError,
        ("input_weight",),
    ),
    (
        "run_ilc nominal_recipe wrong type",
        lambda w: run_ilc(1, rng=RNG, optimum_quality=400.0, nominal_recipe=[-1.0] * 10),
        InputTypeError,
        ("nominal_recipe",),
    ),
    (
        "SupersaturationILC reference count",
        lambda w: _ilc(w, reference=np.zeros(5)),
        DimensionError,
        ("reference", "30"),
    ),
    (
        "SupersaturationILC input_weight text",
        lambda w: _ilc(w, input_weight="0.01"),
        InputTypeError,
        ("input_weight",),
    ),
    (
        "SupersaturationILC input_weight negative",
        lambda w: _ilc(w, input_weight=-1.0),
        InputError,
        ("input_weight",),
    ),
    (
        "SupersaturationILC settings wrong type",
        lambda w: _ilc(w, settings="default"),
        InputTypeError,
        ("settings",),
    ),
    (
        "measured_supersaturation wrong type",
        lambda w: measured_supersaturation(np.zeros(3)),
        InputTypeError,
        ("batch",),
    ),
    # -- the closed loop ------------------------------------------------------------------------
    (
        "sampled_model model wrong type",
        lambda w: sampled_model("c6"),
        InputTypeError,
        ("model",),
    ),
    (
        "sampled_model interval negative",
        lambda w: sampled_model(w.model, interval=-60.0),
        InputError,
        ("interval",),
    ),
    (
        "sampled_model interval text",
        lambda w: sampled_model(w.model, interval="60"),
        InputTypeError,
        ("interval",),
    ),
    (
        "sampled_model substeps fraction",
        lambda w: sampled_model(w.model, substeps=2.5),
        InputTypeError,
        ("substeps",),
    ),
    (
        "tracking_settings horizon zero",
        lambda w: tracking_settings(0),
        InputError,
        ("horizon",),
    ),
    (
        "batch_reference horizon bool",
        lambda w: batch_reference(w.model, w.profile, horizon=True),
        InputTypeError,
        ("horizon",),
    ),
    (
        "batch_reference profile wrong type",
        lambda w: batch_reference(w.model, "recipe"),
        InputTypeError,
        ("profile",),
    ),
    ("run_closed_loop rng seed", lambda w: _closed_loop(w, rng=0), InputTypeError, ("rng",)),
    (
        "run_closed_loop reference short",
        lambda w: _closed_loop(w, reference=np.zeros(5)),
        DimensionError,
        ("reference", "30"),
    ),
    (
        "run_closed_loop reference text",
        lambda w: _closed_loop(w, reference="flat"),
        InputTypeError,
        ("reference",),
    ),
    (
        "run_closed_loop noise_std negative",
        lambda w: _closed_loop(w, noise_std=-1e-3),
        InputError,
        ("noise_std",),
    ),
    (
        "run_closed_loop noise_std text",
        lambda w: _closed_loop(w, noise_std="1e-3"),
        InputTypeError,
        ("noise_std",),
    ),
    (
        "run_closed_loop plant wrong type",
        lambda w: _closed_loop(w, plant="true"),
        InputTypeError,
        ("plant",),
    ),
    (
        "run_closed_loop settings wrong type",
        lambda w: _closed_loop(w, settings={"prediction_horizon": 8}),
        InputTypeError,
        ("settings",),
    ),
    # -- the informed NMPC ----------------------------------------------------------------------
    (
        "growth_requirement information shape",
        lambda w: growth_requirement(np.eye(3), w.model.parameter_names),
        DimensionError,
        ("information",),
    ),
    (
        "growth_requirement divisor one",
        lambda w: growth_requirement(np.eye(4), w.model.parameter_names, divisor=1.0),
        InputError,
        ("divisor",),
    ),
    (
        "growth_requirement divisor text",
        lambda w: growth_requirement(np.eye(4), w.model.parameter_names, divisor="2"),
        InputTypeError,
        ("divisor",),
    ),
    (
        "growth_requirement singular information",
        lambda w: growth_requirement(np.zeros((4, 4)), w.model.parameter_names),
        InputError,
        ("information", "positive definite"),
    ),
    (
        "growth_requirement parameters unknown",
        lambda w: growth_requirement(np.eye(4), w.model.parameter_names, parameters=["kg"]),
        InputError,
        ("parameters", "'kg'"),
    ),
    (
        "reachable_multiple shapes",
        lambda w: reachable_multiple(np.eye(2), np.eye(3)),
        DimensionError,
        ("requirement",),
    ),
    (
        "reachable_multiple text",
        lambda w: reachable_multiple("eye", np.eye(2)),
        InputTypeError,
        ("information",),
    ),
    (
        "growth_monte_carlo runs one",
        lambda w: growth_monte_carlo(w.model, np.full(30, 320.0), w.prior, runs=1, rng=RNG),
        InputError,
        ("runs",),
    ),
    (
        "growth_monte_carlo rng seed",
        lambda w: growth_monte_carlo(w.model, np.full(30, 320.0), w.prior, runs=2, rng=0),
        InputTypeError,
        ("rng",),
    ),
    (
        "growth_monte_carlo prior wrong type",
        lambda w: growth_monte_carlo(w.model, np.full(30, 320.0), np.eye(4), runs=2, rng=RNG),
        InputTypeError,
        ("prior",),
    ),
    (
        "informed_study plain wrong type",
        lambda w: _informed(w, plain="batch"),
        InputTypeError,
        ("plain",),
    ),
    # -- the study ------------------------------------------------------------------------------
    ("run_steps rng seed", lambda w: run_steps(0), InputTypeError, ("rng",)),
    (
        "run_steps full text",
        lambda w: run_steps(RNG, full="no"),
        InputTypeError,
        ("full",),
    ),
    (
        "run_steps ilc_batches zero",
        lambda w: run_steps(RNG, ilc_batches=0),
        InputError,
        ("ilc_batches",),
    ),
    (
        "run_steps n_batches text",
        lambda w: run_steps(RNG, n_batches="5"),
        InputTypeError,
        ("n_batches",),
    ),
    ("learn_recipe n_batches zero", lambda w: learn_recipe(0), InputError, ("n_batches",)),
    ("learn_recipe rng seed", lambda w: learn_recipe(1, rng=0), InputTypeError, ("rng",)),
    (
        "run_study output is a file",
        lambda w: run_study(w.blocker, RNG, full=False),
        InputError,
        ("output", "a_file"),
    ),
    (
        "run_study output under a file",
        lambda w: run_study(w.blocker / "figures", RNG, full=False),
        InputError,
        ("output", "a_file"),
    ),
    (
        "excitation_study rng seed",
        lambda w: excitation_study(c6b_model(), c6b_hold_profile(), rng=0),
        InputTypeError,
        ("rng",),
    ),
    (
        "excitation_study variance_divisor text",
        lambda w: excitation_study(c6b_model(), c6b_hold_profile(), rng=RNG, variance_divisor="2"),
        InputTypeError,
        ("variance_divisor",),
    ),
    (
        "excitation_study budget_factor negative",
        lambda w: excitation_study(c6b_model(), c6b_hold_profile(), rng=RNG, budget_factor=-1.0),
        InputError,
        ("budget_factor",),
    ),
]


def test_there_are_enough_cases():
    assert len(CASES) >= 60


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words):
    raises_named(world, call, error, words)
