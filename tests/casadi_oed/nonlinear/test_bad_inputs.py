"""Bad inputs to casadi_oed.nonlinear get a casadi_oed.errors exception naming the argument.

Each case asserts the exception class (a subclass of
:class:`~casadi_oed.errors.OEDError`, never a bare builtin) and that the message
names the argument and, where it matters, what is allowed. The model is a
one-state ODE with a horizon of two time units, so the table runs in seconds.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from casadi_oed.errors import (
    DimensionError,
    InputError,
    InputTypeError,
    NotInformativeError,
)
from casadi_oed.nonlinear import (
    Batch,
    BatchExperiment,
    DesignSettings,
    EstimationSettings,
    Estimator,
    IntegratorSettings,
    ODEModel,
    ODEOptions,
    PathConstraints,
    PiecewiseConstant,
    PiecewiseLinear,
    ProfileCost,
    RequiredInformation,
    batch_multilevel_design,
    describe_combination,
    design_experiment,
    estimate,
    excitation_cost,
    fisher_information,
    identifiability,
    least_costly_experiment,
    merged_grid,
    multilevel_design,
    scaled_to_requirement,
    simulate_batch,
    subsequence_information,
)
from tests.bad_input_tables import raises_named, table


def _rhs(x: Any, u: Any, p: Any) -> list[Any]:
    return [-p[0] * x[0] + p[1] * u[0]]


def _product_rhs(x: Any, u: Any, p: Any) -> list[Any]:
    # Only the product a·b enters: the information is singular along log a − log b.
    return [-x[0] + p[0] * p[1] * u[0]]


def _output(x: Any, u: Any, p: Any) -> list[Any]:
    return [x[0]]


def _model(rhs: Any = _rhs, **changes: Any) -> ODEModel:
    arguments: dict[str, Any] = {
        "states": ["x"],
        "inputs": ["u"],
        "parameters": ["a", "b"],
        "outputs": ["y"],
        "nominal": {"a": 1.0, "b": 2.0},
        "log_parameters": ["a", "b"],
        "options": ODEOptions(input_bounds=(-5.0, 5.0), name="first_order"),
    }
    arguments.update(changes)
    return ODEModel(rhs, _output, [0.0], **arguments)


def build_world() -> SimpleNamespace:
    """Valid objects to spoil (a plain function so that a script can build it too)."""
    model = _model()
    profile = PiecewiseConstant([0.0, 1.0, 2.0], [1.0, -1.0])
    experiment = BatchExperiment(profile, [0.5, 1.0, 1.5, 2.0], 0.01)
    batch = simulate_batch(model, experiment, rng=np.random.default_rng(0))
    singular = _model(_product_rhs)
    information = fisher_information(model, experiment).information
    required = RequiredInformation(matrix=0.5 * information)
    cost = ProfileCost(PiecewiseConstant([0.0, 1.0, 2.0], [0.0, 0.0]))
    multilevel = multilevel_design(model, [-1.0, 1.0], 1, 1.0, 0.5, 0.01)
    batch_design = batch_multilevel_design(model, [experiment])
    return SimpleNamespace(
        model=model,
        profile=profile,
        experiment=experiment,
        batch=batch,
        singular=singular,
        information=information,
        required=required,
        cost=cost,
        multilevel=multilevel,
        batch_design=batch_design,
    )


@pytest.fixture(scope="module")
def world() -> SimpleNamespace:
    """Valid objects to spoil, built once."""
    return build_world()


def _experiment(w: SimpleNamespace, **changes: Any) -> BatchExperiment:
    arguments = {
        "profile": w.profile,
        "sampling_times": [0.5, 1.0, 1.5, 2.0],
        "noise_variance": 0.01,
    }
    arguments.update(changes)
    return BatchExperiment(**arguments)


def _design(w: SimpleNamespace, **changes: Any) -> Any:
    return design_experiment(w.model, w.experiment, **changes)


def _subsequences(w: SimpleNamespace, **changes: Any) -> Any:
    arguments: dict[str, Any] = {
        "levels": [-1.0, 1.0],
        "order": 1,
        "hold": 1.0,
        "sampling_interval": 0.5,
        "noise_variance": 0.01,
    }
    arguments.update(changes)
    return subsequence_information(
        w.model,
        arguments.pop("levels"),
        arguments.pop("order"),
        arguments.pop("hold"),
        arguments.pop("sampling_interval"),
        arguments.pop("noise_variance"),
        **arguments,
    )


def _without_version(w: SimpleNamespace) -> dict[str, Any]:
    description = w.model.to_dict()
    description["version"] = 99
    return description


def _without_key(w: SimpleNamespace, key: str) -> dict[str, Any]:
    description = w.model.to_dict()
    del description[key]
    return description


def _short_nominal(w: SimpleNamespace) -> dict[str, Any]:
    description = w.model.to_dict()
    description["nominal"] = description["nominal"][:1]
    return description


def _profile_times(w: SimpleNamespace) -> Any:
    return w.profile("1.0")


CASES = [
    # -- ODEModel and its options ---------------------------------------------------------------
    (
        "ODEModel nominal unknown key",
        lambda w: _model(nominal={"a": 1.0, "b": 2.0, "c": 3.0}),
        InputError,
        ("nominal", "'c'"),
    ),
    (
        "ODEModel nominal misspelt key",
        lambda w: _model(nominal={"a": 1.0, "bb": 2.0}),
        InputError,
        ("nominal", "'bb'", "did you mean 'b'"),
    ),
    (
        "ODEModel nominal bool",
        lambda w: _model(nominal={"a": True, "b": 2.0}),
        InputTypeError,
        ("nominal['a']",),
    ),
    (
        "ODEModel nominal text",
        lambda w: _model(nominal={"a": "1.0", "b": 2.0}),
        InputTypeError,
        ("nominal",),
    ),
    (
        "ODEModel nominal nan",
        lambda w: _model(nominal={"a": np.nan, "b": 2.0}),
        InputError,
        ("nominal",),
    ),
    (
        "ODEModel log of negative",
        lambda w: _model(nominal={"a": -1.0, "b": 2.0}),
        InputError,
        ("a", "logarithm"),
    ),
    ("ODEModel fixed text", lambda w: _model(fixed="a"), InputTypeError, ("fixed",)),
    ("ODEModel fixed unknown", lambda w: _model(fixed=["z"]), InputError, ("fixed", "'z'")),
    (
        "ODEModel log_parameters text",
        lambda w: _model(log_parameters="ab"),
        InputTypeError,
        ("log_parameters",),
    ),
    (
        "ODEModel states repeated",
        lambda w: _model(states=["x", "x"]),
        InputError,
        ("states", "distinct"),
    ),
    (
        "ODEModel settings wrong type",
        lambda w: _model(settings="cvodes"),
        InputTypeError,
        ("settings",),
    ),
    (
        "ODEModel options wrong type",
        lambda w: _model(options={"name": "x"}),
        InputTypeError,
        ("options",),
    ),
    (
        "ODEOptions state_scale negative",
        lambda w: _model(options=ODEOptions(state_scale=[-1.0])),
        InputError,
        ("state_scale",),
    ),
    (
        "ODEOptions input_bounds text",
        lambda w: _model(options=ODEOptions(input_bounds=("low", "high"))),
        InputTypeError,
        ("input_bounds",),
    ),
    (
        "ODEOptions input_bounds scalar",
        lambda w: _model(options=ODEOptions(input_bounds=5.0)),
        InputTypeError,
        ("input_bounds",),
    ),
    (
        "ODEOptions input_bounds reversed",
        lambda w: _model(options=ODEOptions(input_bounds=(1.0, 0.0))),
        InputError,
        ("input_bounds", "lower <= upper"),
    ),
    (
        "ODEOptions name not text",
        lambda w: ODEOptions(name=5),
        InputTypeError,
        ("name",),
    ),
    (
        "ODEOptions misspelt keyword",
        lambda w: ODEOptions(state_scal=[1.0]),
        InputTypeError,
        ("state_scal", "did you mean 'state_scale'"),
    ),
    (
        "IntegratorSettings abstol text",
        lambda w: IntegratorSettings(abstol="1e-6"),
        InputTypeError,
        ("abstol",),
    ),
    (
        "IntegratorSettings reltol nan",
        lambda w: IntegratorSettings(reltol=np.nan),
        InputError,
        ("reltol",),
    ),
    (
        "IntegratorSettings abstol inf",
        lambda w: IntegratorSettings(abstol=np.inf),
        InputError,
        ("abstol",),
    ),
    (
        "IntegratorSettings reltol negative",
        lambda w: IntegratorSettings(reltol=-1e-9),
        InputError,
        ("reltol", "> 0"),
    ),
    (
        "IntegratorSettings max_steps fraction",
        lambda w: IntegratorSettings(max_steps=2.5),
        InputTypeError,
        ("max_steps", "integer"),
    ),
    (
        "IntegratorSettings max_steps bool",
        lambda w: IntegratorSettings(max_steps=True),
        InputTypeError,
        ("max_steps",),
    ),
    (
        "IntegratorSettings method unknown",
        lambda w: IntegratorSettings(method="rk4"),
        InputError,
        ("method", "'cvodes'"),
    ),
    (
        "IntegratorSettings misspelt keyword",
        lambda w: IntegratorSettings(abstoll=1e-6),
        InputTypeError,
        ("abstoll", "did you mean 'abstol'"),
    ),
    (
        "ODEModel.simulate sampling_times text",
        lambda w: w.model.simulate(w.profile, "abc"),
        InputTypeError,
        ("sampling_times",),
    ),
    (
        "ODEModel.simulate sensitivities text",
        lambda w: w.model.simulate(w.profile, [1.0], sensitivities="no"),
        InputTypeError,
        ("sensitivities",),
    ),
    (
        "ODEModel.simulate theta length",
        lambda w: w.model.simulate(w.profile, [1.0], theta=[1.0]),
        DimensionError,
        ("theta",),
    ),
    (
        "ODEModel.simulate profile wrong type",
        lambda w: w.model.simulate([1.0, 2.0], [1.0]),
        InputTypeError,
        ("profile",),
    ),
    (
        "ODEModel.simulate profile outside bounds",
        lambda w: w.model.simulate(PiecewiseConstant([0.0, 2.0], [9.0]), [1.0]),
        InputError,
        ("input u", "input bounds"),
    ),
    (
        "ODEModel.with_nominal unknown",
        lambda w: w.model.with_nominal({"aa": 1.0}),
        InputError,
        ("values", "'aa'", "did you mean 'a'"),
    ),
    (
        "ODEModel.with_nominal text",
        lambda w: w.model.with_nominal({"a": "2"}),
        InputTypeError,
        ("values['a']",),
    ),
    (
        "ODEModel.with_fixed values unknown",
        lambda w: w.model.with_fixed(["a"], {"bb": 1.0}),
        InputError,
        ("values", "'bb'"),
    ),
    (
        "ODEModel.theta_from unknown",
        lambda w: w.model.theta_from({"aa": 1.0}),
        InputError,
        ("values", "'aa'"),
    ),
    (
        "ODEModel.theta_from text",
        lambda w: w.model.theta_from({"a": "1"}),
        InputTypeError,
        ("values['a']",),
    ),
    (
        "ODEModel.from_dict version",
        lambda w: ODEModel.from_dict(_without_version(w)),
        InputError,
        ("version", "99"),
    ),
    (
        "ODEModel.from_dict missing field",
        lambda w: ODEModel.from_dict(_without_key(w, "states")),
        InputError,
        ("description", "'states'"),
    ),
    (
        "ODEModel.from_dict short nominal",
        lambda w: ODEModel.from_dict(_short_nominal(w)),
        DimensionError,
        ("nominal", "2 entries"),
    ),
    (
        "ODEModel.from_dict not a dict",
        lambda w: ODEModel.from_dict("ode"),
        InputTypeError,
        ("description",),
    ),
    # -- profiles -------------------------------------------------------------------------------
    (
        "PiecewiseConstant values rows",
        lambda w: PiecewiseConstant([0.0, 1.0], [1.0, 2.0]),
        DimensionError,
        ("values", "1 rows"),
    ),
    (
        "PiecewiseConstant times decreasing",
        lambda w: PiecewiseConstant([1.0, 0.0], [1.0]),
        InputError,
        ("times", "strictly increasing"),
    ),
    (
        "PiecewiseLinear times text",
        lambda w: PiecewiseLinear("0 1", [1.0, 2.0]),
        InputTypeError,
        ("times",),
    ),
    (
        "PiecewiseLinear values nan",
        lambda w: PiecewiseLinear([0.0, 1.0], [1.0, np.nan]),
        InputError,
        ("values",),
    ),
    (
        "PiecewiseLinear single knot",
        lambda w: PiecewiseLinear([0.0], [1.0]),
        DimensionError,
        ("times", "at least 2"),
    ),
    ("InputProfile call text", _profile_times, InputTypeError, ("t",)),
    (
        "InputProfile call outside",
        lambda w: w.profile(5.0),
        InputError,
        ("t", "span"),
    ),
    (
        "merged_grid outside",
        lambda w: merged_grid(w.profile, [3.0]),
        InputError,
        ("sampling_times", "span"),
    ),
    # -- experiments and batches ----------------------------------------------------------------
    (
        "BatchExperiment noise_variance negative",
        lambda w: _experiment(w, noise_variance=-1.0),
        InputError,
        ("noise_variance", "positive"),
    ),
    (
        "BatchExperiment noise_variance bool",
        lambda w: _experiment(w, noise_variance=True),
        InputTypeError,
        ("noise_variance",),
    ),
    (
        "BatchExperiment noise_variance text",
        lambda w: _experiment(w, noise_variance="0.01"),
        InputTypeError,
        ("noise_variance",),
    ),
    (
        "BatchExperiment outputs text",
        lambda w: _experiment(w, outputs="y"),
        InputTypeError,
        ("outputs",),
    ),
    (
        "BatchExperiment profile wrong type",
        lambda w: _experiment(w, profile=[1.0, 2.0]),
        InputTypeError,
        ("profile",),
    ),
    (
        "BatchExperiment sampling_times outside",
        lambda w: _experiment(w, sampling_times=[1.0, 3.0]),
        InputError,
        ("sampling_times", "span"),
    ),
    (
        "BatchExperiment outputs unknown",
        lambda w: fisher_information(w.model, _experiment(w, outputs=["z"])),
        InputError,
        ("outputs", "'z'"),
    ),
    (
        "BatchExperiment misspelt keyword",
        lambda w: _experiment(w, noise_varaince=0.01),
        InputTypeError,
        ("noise_varaince", "did you mean 'noise_variance'"),
    ),
    (
        "Batch misspelt keyword",
        lambda w: Batch(w.experiment, measurement=np.zeros((4, 1))),
        InputTypeError,
        ("measurement", "did you mean 'measurements'"),
    ),
    (
        "Batch measurements rows",
        lambda w: Batch(w.experiment, np.zeros((3, 1))),
        DimensionError,
        ("measurements", "sampling time"),
    ),
    (
        "Batch measurements text",
        lambda w: Batch(w.experiment, "abcd"),
        InputTypeError,
        ("measurements",),
    ),
    (
        "simulate_batch rng seed",
        lambda w: simulate_batch(w.model, w.experiment, rng=0),
        InputTypeError,
        ("rng",),
    ),
    # -- estimation -----------------------------------------------------------------------------
    (
        "EstimationSettings shooting",
        lambda w: EstimationSettings(shooting="double"),
        InputError,
        ("shooting", "'single'"),
    ),
    (
        "EstimationSettings max_iterations zero",
        lambda w: EstimationSettings(max_iterations=0),
        InputError,
        ("max_iterations",),
    ),
    (
        "EstimationSettings max_iterations text",
        lambda w: EstimationSettings(max_iterations="5"),
        InputTypeError,
        ("max_iterations",),
    ),
    (
        "EstimationSettings knots_per_segment fraction",
        lambda w: EstimationSettings(knots_per_segment=1.5),
        InputTypeError,
        ("knots_per_segment",),
    ),
    (
        "EstimationSettings tolerance nan",
        lambda w: EstimationSettings(tolerance=np.nan),
        InputError,
        ("tolerance",),
    ),
    (
        "EstimationSettings max_iterations bool",
        lambda w: EstimationSettings(max_iterations=True),
        InputTypeError,
        ("max_iterations",),
    ),
    (
        "EstimationSettings tolerance text",
        lambda w: EstimationSettings(tolerance="1e-6"),
        InputTypeError,
        ("tolerance",),
    ),
    (
        "EstimationSettings identifiability_tolerance negative",
        lambda w: EstimationSettings(identifiability_tolerance=-1.0),
        InputError,
        ("identifiability_tolerance",),
    ),
    (
        "EstimationSettings integrator wrong type",
        lambda w: EstimationSettings(integrator="cvodes"),
        InputTypeError,
        ("integrator",),
    ),
    (
        "EstimationSettings misspelt keyword",
        lambda w: EstimationSettings(shootng="single"),
        InputTypeError,
        ("shootng", "did you mean 'shooting'"),
    ),
    (
        "estimate batches text",
        lambda w: estimate(w.model, "batch"),
        InputTypeError,
        ("batches",),
    ),
    ("estimate batches empty", lambda w: estimate(w.model, []), InputError, ("batches",)),
    (
        "estimate model wrong type",
        lambda w: estimate("model", w.batch),
        InputTypeError,
        ("model",),
    ),
    (
        "estimate settings wrong type",
        lambda w: estimate(w.model, w.batch, settings="fast"),
        InputTypeError,
        ("settings",),
    ),
    (
        "estimate theta_init text",
        lambda w: estimate(w.model, w.batch, theta_init=["a", "b"]),
        InputTypeError,
        ("theta_init",),
    ),
    (
        "estimate prior wrong type",
        lambda w: estimate(w.model, w.batch, prior=np.eye(2)),
        InputTypeError,
        ("prior",),
    ),
    (
        "estimate unidentifiable",
        lambda w: estimate(w.singular, Batch(w.experiment, w.batch.measurements)),
        NotInformativeError,
        ("log a", "log b"),
    ),
    (
        "Estimator.fit measurement count",
        lambda w: Estimator(w.model, [w.experiment]).fit([]),
        DimensionError,
        ("measurement",),
    ),
    # -- information ----------------------------------------------------------------------------
    (
        "fisher_information model wrong type",
        lambda w: fisher_information("model", w.experiment),
        InputTypeError,
        ("model",),
    ),
    (
        "fisher_information experiments hold text",
        lambda w: fisher_information(w.model, [w.experiment, "second"]),
        InputTypeError,
        ("experiments",),
    ),
    (
        "fisher_information experiments empty",
        lambda w: fisher_information(w.model, []),
        InputError,
        ("experiments",),
    ),
    (
        "identifiability tolerance above one",
        lambda w: identifiability(np.eye(2), tolerance=2.0),
        InputError,
        ("tolerance",),
    ),
    (
        "identifiability tolerance text",
        lambda w: identifiability(np.eye(2), tolerance="1e-10"),
        InputTypeError,
        ("tolerance",),
    ),
    (
        "identifiability not square",
        lambda w: identifiability(np.ones((2, 3))),
        DimensionError,
        ("information", "square"),
    ),
    (
        "identifiability names count",
        lambda w: identifiability(np.eye(2), ["a"]),
        DimensionError,
        ("parameter names",),
    ),
    (
        "describe_combination zero direction",
        lambda w: describe_combination([0.0, 0.0], ["a", "b"]),
        InputError,
        ("direction",),
    ),
    (
        "describe_combination names count",
        lambda w: describe_combination([1.0, 0.0], ["a"]),
        DimensionError,
        ("names",),
    ),
    # -- design ---------------------------------------------------------------------------------
    (
        "design_experiment criterion",
        lambda w: _design(w, criterion="G"),
        InputError,
        ("criterion", "'D'"),
    ),
    (
        "design_experiment cost without budget",
        lambda w: _design(w, cost=w.cost),
        InputError,
        ("cost", "budget"),
    ),
    (
        "design_experiment budget text",
        lambda w: _design(w, cost=w.cost, budget="5"),
        InputTypeError,
        ("budget",),
    ),
    (
        "design_experiment budget negative",
        lambda w: _design(w, cost=w.cost, budget=-1.0),
        InputError,
        ("budget",),
    ),
    (
        "design_experiment prior_information shape",
        lambda w: _design(w, prior_information=np.eye(3)),
        DimensionError,
        ("prior_information",),
    ),
    (
        "design_experiment prior_information indefinite",
        lambda w: _design(w, prior_information=-np.eye(2)),
        InputError,
        ("prior_information", "positive semidefinite"),
    ),
    (
        "design_experiment settings wrong type",
        lambda w: _design(w, settings="fast"),
        InputTypeError,
        ("settings",),
    ),
    (
        "design_experiment constraints wrong type",
        lambda w: _design(w, constraints={"rate_limit": 1.0}),
        InputTypeError,
        ("constraints",),
    ),
    (
        "design_experiment experiment wrong type",
        lambda w: design_experiment(w.model, w.profile),
        InputTypeError,
        ("experiment",),
    ),
    (
        "design_experiment singular start",
        lambda w: design_experiment(w.singular, w.experiment),
        NotInformativeError,
        ("log a", "log b"),
    ),
    (
        "DesignSettings max_iterations fraction",
        lambda w: DesignSettings(max_iterations=2.5),
        InputTypeError,
        ("max_iterations",),
    ),
    (
        "DesignSettings tolerance negative",
        lambda w: DesignSettings(tolerance=-1e-7),
        InputError,
        ("tolerance",),
    ),
    (
        "DesignSettings tolerance bool",
        lambda w: DesignSettings(tolerance=True),
        InputTypeError,
        ("tolerance",),
    ),
    (
        "DesignSettings max_iterations negative",
        lambda w: DesignSettings(max_iterations=-3),
        InputError,
        ("max_iterations", ">= 1"),
    ),
    (
        "DesignSettings safety text",
        lambda w: DesignSettings(safety="small"),
        InputTypeError,
        ("safety",),
    ),
    (
        "DesignSettings check_settings wrong type",
        lambda w: DesignSettings(check_settings=None),
        InputTypeError,
        ("check_settings",),
    ),
    (
        "DesignSettings misspelt keyword",
        lambda w: DesignSettings(max_iteration=5),
        InputTypeError,
        ("max_iteration", "did you mean 'max_iterations'"),
    ),
    (
        "least_costly required wrong type",
        lambda w: least_costly_experiment(w.model, w.experiment, np.eye(2), w.cost),
        InputTypeError,
        ("required",),
    ),
    (
        "least_costly required size",
        lambda w: least_costly_experiment(
            w.model, w.experiment, RequiredInformation(matrix=np.eye(3)), w.cost
        ),
        DimensionError,
        ("required",),
    ),
    (
        "least_costly cost wrong type",
        lambda w: least_costly_experiment(w.model, w.experiment, w.required, 1.0),
        InputTypeError,
        ("cost",),
    ),
    (
        "scaled_to_requirement tolerance negative",
        lambda w: scaled_to_requirement(
            w.model, w.experiment, w.cost.reference, w.required, tolerance=-1.0
        ),
        InputError,
        ("tolerance",),
    ),
    (
        "scaled_to_requirement reference knots",
        lambda w: scaled_to_requirement(
            w.model, w.experiment, PiecewiseConstant([0.0, 2.0], [0.0]), w.required
        ),
        InputError,
        ("reference",),
    ),
    # -- requirements ---------------------------------------------------------------------------
    ("RequiredInformation empty", lambda w: RequiredInformation(), InputError, ("matrix",)),
    (
        "RequiredInformation matrix indefinite",
        lambda w: RequiredInformation(matrix=-np.eye(2)),
        InputError,
        ("positive semidefinite",),
    ),
    (
        "RequiredInformation variances negative",
        lambda w: RequiredInformation(variances=[-1.0, 1.0]),
        InputError,
        ("variances",),
    ),
    (
        "RequiredInformation variances text",
        lambda w: RequiredInformation(variances=["a", "b"]),
        InputTypeError,
        ("variances",),
    ),
    (
        "RequiredInformation.application gamma negative",
        lambda w: RequiredInformation.application(np.eye(2), -1.0),
        InputError,
        ("gamma",),
    ),
    (
        "RequiredInformation.application gamma text",
        lambda w: RequiredInformation.application(np.eye(2), "1"),
        InputTypeError,
        ("gamma",),
    ),
    (
        "RequiredInformation.margin shape",
        lambda w: w.required.margin(np.eye(3)),
        DimensionError,
        ("information",),
    ),
    (
        "RequiredInformation misspelt keyword",
        lambda w: RequiredInformation(matrx=np.eye(2)),
        InputTypeError,
        ("matrx", "did you mean 'matrix'"),
    ),
    (
        "ProfileCost misspelt keyword",
        lambda w: ProfileCost(w.cost.reference, input_weigth=1.0),
        InputTypeError,
        ("input_weigth", "did you mean 'input_weight'"),
    ),
    (
        "ProfileCost input_weight bool",
        lambda w: ProfileCost(w.cost.reference, input_weight=True),
        InputTypeError,
        ("input_weight",),
    ),
    (
        "PathConstraints misspelt keyword",
        lambda w: PathConstraints(rate_limt=1.0),
        InputTypeError,
        ("rate_limt", "did you mean 'rate_limit'"),
    ),
    (
        "PathConstraints rate_limit nan",
        lambda w: PathConstraints(rate_limit=np.nan),
        InputError,
        ("rate_limit",),
    ),
    (
        "ProfileCost reference wrong type",
        lambda w: ProfileCost([0.0, 0.0]),
        InputTypeError,
        ("reference",),
    ),
    (
        "ProfileCost input_weight negative",
        lambda w: ProfileCost(w.cost.reference, input_weight=-1.0),
        InputError,
        ("input_weight",),
    ),
    (
        "ProfileCost input_weight text",
        lambda w: ProfileCost(w.cost.reference, input_weight="1"),
        InputTypeError,
        ("input_weight",),
    ),
    (
        "ProfileCost output_weight negative",
        lambda w: ProfileCost(w.cost.reference, output_weight={"y": -1.0}),
        InputError,
        ("output_weight['y']",),
    ),
    (
        "excitation_cost output_weight unknown",
        lambda w: excitation_cost(
            w.model, w.experiment, ProfileCost(w.cost.reference, output_weight={"yy": 1.0})
        ),
        InputError,
        ("output_weight", "'yy'", "did you mean 'y'"),
    ),
    (
        "PathConstraints monotone",
        lambda w: PathConstraints(monotone="down"),
        InputError,
        ("monotone",),
    ),
    (
        "PathConstraints rate_limit negative",
        lambda w: PathConstraints(rate_limit=-1.0),
        InputError,
        ("rate_limit",),
    ),
    (
        "PathConstraints rate_limit text",
        lambda w: PathConstraints(rate_limit="1"),
        InputTypeError,
        ("rate_limit",),
    ),
    (
        "PathConstraints output_bounds reversed",
        lambda w: PathConstraints(output_bounds={"y": (1.0, 0.0)}),
        InputError,
        ("output_bounds['y']",),
    ),
    (
        "PathConstraints output_bounds scalar",
        lambda w: PathConstraints(output_bounds={"y": 5.0}),
        InputTypeError,
        ("output_bounds['y']",),
    ),
    (
        "design output_bounds unknown output",
        lambda w: _design(w, constraints=PathConstraints(output_bounds={"yy": (0.0, 1.0)})),
        InputError,
        ("output_bounds", "'yy'"),
    ),
    # -- multilevel -----------------------------------------------------------------------------
    (
        "subsequence_information one level",
        lambda w: _subsequences(w, levels=[1.0]),
        InputError,
        ("levels",),
    ),
    (
        "subsequence_information order fraction",
        lambda w: _subsequences(w, order=1.5),
        InputTypeError,
        ("order",),
    ),
    (
        "subsequence_information order text",
        lambda w: _subsequences(w, order="2"),
        InputTypeError,
        ("order",),
    ),
    (
        "subsequence_information hold negative",
        lambda w: _subsequences(w, hold=-1.0),
        InputError,
        ("hold",),
    ),
    (
        "subsequence_information sampling_interval text",
        lambda w: _subsequences(w, sampling_interval="0.5"),
        InputTypeError,
        ("sampling_interval",),
    ),
    (
        "subsequence_information noise_variance negative",
        lambda w: _subsequences(w, noise_variance=-1.0),
        InputError,
        ("noise_variance",),
    ),
    (
        "multilevel_design equal levels",
        lambda w: multilevel_design(w.model, [1.0, 1.0], 1, 1.0, 0.5, 0.01),
        InputError,
        ("levels",),
    ),
    (
        "batch_multilevel_design no candidates",
        lambda w: batch_multilevel_design(w.model, []),
        InputError,
        ("candidates",),
    ),
    (
        "batch_multilevel_design model text",
        lambda w: batch_multilevel_design("model", [w.experiment]),
        InputTypeError,
        ("experiment",),
    ),
    (
        "batch_multilevel_design candidates text",
        lambda w: batch_multilevel_design(w.model, "candidates"),
        InputTypeError,
        ("candidates",),
    ),
    (
        "MultilevelDesign.realize n_holds fraction",
        lambda w: w.multilevel.realize(2.5, rng=np.random.default_rng(0)),
        InputTypeError,
        ("n_holds",),
    ),
    (
        "MultilevelDesign.realize rng seed",
        lambda w: w.multilevel.realize(3, rng=0),
        InputTypeError,
        ("rng",),
    ),
    (
        "MultilevelDesign.realize start text",
        lambda w: w.multilevel.realize(3, rng=np.random.default_rng(0), start="0"),
        InputTypeError,
        ("start",),
    ),
    (
        "BatchMultilevelDesign.draw rng seed",
        lambda w: w.batch_design.draw(0),
        InputTypeError,
        ("rng",),
    ),
    (
        "BatchMultilevelDesign.draw uniform text",
        lambda w: w.batch_design.draw(np.random.default_rng(0), uniform="no"),
        InputTypeError,
        ("uniform",),
    ),
]


def test_there_are_enough_cases():
    assert len(CASES) >= 100


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words):
    raises_named(world, call, error, words)


def test_a_singular_start_is_never_returned_as_solved(world):
    # The start of a design where a parameter combination is unidentifiable is a
    # stationary point IPOPT accepts; returning it as a design would be silent.
    with pytest.raises(NotInformativeError) as caught:
        design_experiment(world.singular, world.experiment, criterion="D")
    assert caught.value.parameter_names == ["log a", "log b"]
    assert caught.value.directions.shape == (2, 1)


def test_a_singular_information_does_not_meet_variance_bounds():
    # Inverting it would be a bare LinAlgError; it bounds no variance, so the margin is −inf.
    required = RequiredInformation(variances=[1.0, 1.0])
    assert required.margin(np.array([[1.0, 1.0], [1.0, 1.0]])) == -np.inf
    assert required.margin(np.diag([4.0, 2.0])) == pytest.approx(0.5)
