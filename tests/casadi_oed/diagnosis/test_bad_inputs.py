"""Bad inputs to :mod:`casadi_oed.diagnosis` get a casadi_oed.errors exception naming the argument.

Each case asserts the exception class (a subclass of :class:`~casadi_oed.errors.OEDError`,
never a bare builtin) and the words its message must contain: the argument and what
is allowed. The settings classes are tried with text, booleans, NaN, negative and
non-integer counts and misspelt keywords.
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from scipy.signal import lfilter

import casadi_oed as oed
from casadi_oed.cases.lifetime import lifetime_case_d2
from casadi_oed.diagnosis import (
    AdmissibleSet,
    DetectionConstraint,
    JointOptions,
    JointSettings,
    best_case_performance,
    diagnose,
    diagnosis_rate,
    fit_ar,
    fixed_part_estimate,
    harris_index,
    monitor_variances,
    predicted_rate,
    two_scenario_initialisation,
)
from casadi_oed.errors import (
    DimensionError,
    InputError,
    InputTypeError,
    NotInformativeError,
    UnstableModelError,
)
from tests.bad_input_tables import raises_named, table


def make_world() -> SimpleNamespace:
    """Valid objects to spoil: case D2's admissible set, routine data, signals."""
    case = lifetime_case_d2()
    admissible = AdmissibleSet(
        case.structure, case.controller, case.measure, omega=np.linspace(0.01, np.pi, 50)
    )
    rng = np.random.default_rng(0)
    data = oed.simulate(
        oed.Plant(case.structure, case.theta_com, case.noise_variance),
        0.3 * rng.standard_normal(300),
        controller=case.controller,
        rng=1,
    )
    information = np.diag([400.0, 300.0, 500.0])
    stationary = lfilter([1.0], [1.0, -0.6], rng.standard_normal(600))
    walk = np.cumsum(rng.standard_normal(600))
    return SimpleNamespace(
        case=case,
        admissible=admissible,
        data=data,
        information=information,
        stationary=stationary,
        walk=walk,
    )


@pytest.fixture(scope="module")
def world() -> SimpleNamespace:
    """The valid objects, built once for the module."""
    return make_world()


def _joint(w: SimpleNamespace, **changes: Any) -> JointSettings:
    fields = {
        "admissible": w.admissible,
        "theta_h0": w.case.theta_com,
        "theta_h1": w.case.plant_change.theta,
        "noise_variance_h0": 0.1,
        "noise_variance_h1": 0.1,
        "N": 500,
        "beta": 1.0,
        "new_controller": w.case.controller,
    }
    return JointSettings(**{**fields, **changes})


def _admissible(w: SimpleNamespace, **changes: Any) -> AdmissibleSet:
    fields = {"structure": w.case.structure, "controller": w.case.controller}
    fields["measure"] = w.case.measure
    fields["omega"] = np.linspace(0.01, np.pi, 20)
    return AdmissibleSet(**{**fields, **changes})


def _detection(w: SimpleNamespace, **changes: Any) -> DetectionConstraint:
    fields = {"measure": w.case.measure, "controller": w.case.controller, "omega_star": 0.5}
    return DetectionConstraint(**{**fields, **changes})


def _predicted(w: SimpleNamespace, information: Any = None, **options: Any) -> Any:
    information = w.information if information is None else information
    return predicted_rate(w.admissible, w.case.theta_com, information, **options)


def _reliability(w: SimpleNamespace, covariance: Any = None, **options: Any) -> Any:
    covariance = np.linalg.inv(w.information) if covariance is None else covariance
    return w.admissible.reliability(w.case.theta_com, covariance, **options)


def _rate(w: SimpleNamespace, n_runs: Any = 1, **options: Any) -> Any:
    return diagnosis_rate(w.case.plant_change, w.admissible, np.zeros(50), n_runs, **options)


def _fixed(w: SimpleNamespace, free: Any = (True, False, False), **options: Any) -> Any:
    return fixed_part_estimate(w.case.structure, w.data, w.case.theta_com, free, **options)


def _ellipsoid(w: SimpleNamespace) -> oed.Ellipsoid:
    return oed.Ellipsoid(w.case.theta_com, w.information, 6.25)


INDEFINITE = np.diag([400.0, 300.0, -500.0])

# (id, call on the world, exception class, words the message must contain)
CASES: list[tuple[str, Callable[[SimpleNamespace], Any], type, tuple[str, ...]]] = [
    # -- rates and reliability ----------------------------------------------------------
    (
        "predicted_rate information indefinite",
        lambda w: _predicted(w, INDEFINITE),
        InputError,
        ("information", "positive definite"),
    ),
    (
        "predicted_rate information singular",
        lambda w: _predicted(w, np.zeros((3, 3))),
        InputError,
        ("information", "positive definite"),
    ),
    (
        "predicted_rate information text",
        lambda w: _predicted(w, "identity"),
        InputTypeError,
        ("information",),
    ),
    (
        "predicted_rate information shape",
        lambda w: _predicted(w, np.eye(2)),
        DimensionError,
        ("information", "3x3"),
    ),
    (
        "predicted_rate n_samples zero",
        lambda w: _predicted(w, n_samples=0),
        InputError,
        ("n_samples", ">= 1"),
    ),
    (
        "predicted_rate n_samples float",
        lambda w: _predicted(w, n_samples=100.5),
        InputTypeError,
        ("n_samples",),
    ),
    (
        "predicted_rate n_samples text",
        lambda w: _predicted(w, n_samples="100"),
        InputTypeError,
        ("n_samples",),
    ),
    (
        "predicted_rate theta length",
        lambda w: predicted_rate(w.admissible, [0.3, 0.1], w.information),
        DimensionError,
        ("theta",),
    ),
    (
        "predicted_rate admissible text",
        lambda w: predicted_rate("D_adm", w.case.theta_com, w.information),
        InputTypeError,
        ("admissible",),
    ),
    (
        "reliability covariance indefinite",
        lambda w: _reliability(w, np.linalg.inv(INDEFINITE)),
        InputError,
        ("covariance", "positive definite"),
    ),
    (
        "reliability covariance zeros",
        lambda w: _reliability(w, np.zeros((3, 3))),
        InputError,
        ("covariance",),
    ),
    (
        "reliability n_samples bool",
        lambda w: _reliability(w, n_samples=True),
        InputTypeError,
        ("n_samples",),
    ),
    (
        "reliability tolerance zero",
        lambda w: _reliability(w, tolerance=0.0),
        InputError,
        ("tolerance", "> 0"),
    ),
    (
        "reliability tolerance text",
        lambda w: _reliability(w, tolerance="1e-3"),
        InputTypeError,
        ("tolerance",),
    ),
    ("diagnosis_rate n_runs zero", lambda w: _rate(w, 0), InputError, ("n_runs", ">= 1")),
    ("diagnosis_rate n_runs text", lambda w: _rate(w, "5"), InputTypeError, ("n_runs",)),
    ("diagnosis_rate n_runs float", lambda w: _rate(w, 2.5), InputTypeError, ("n_runs",)),
    ("diagnosis_rate seed text", lambda w: _rate(w, seed="0"), InputTypeError, ("seed",)),
    ("diagnosis_rate seed negative", lambda w: _rate(w, seed=-1), InputError, ("seed", ">= 0")),
    (
        "diagnosis_rate excitation text",
        lambda w: diagnosis_rate(w.case.plant_change, w.admissible, "white", 1),
        InputTypeError,
        ("excitation",),
    ),
    (
        "diagnosis_rate plant text",
        lambda w: diagnosis_rate("G0", w.admissible, np.zeros(50), 1),
        InputTypeError,
        ("plant",),
    ),
    (
        "diagnosis_rate admissible text",
        lambda w: diagnosis_rate(w.case.plant_change, "D_adm", np.zeros(50), 1),
        InputTypeError,
        ("admissible",),
    ),
    (
        "diagnose admissible text",
        lambda w: diagnose(w.data, "D_adm"),
        InputTypeError,
        ("admissible",),
    ),
    (
        "diagnose data tuple",
        lambda w: diagnose((w.data.u, w.data.y), w.admissible),
        InputTypeError,
        ("data",),
    ),
    (
        "diagnose with_reliability no",
        lambda w: diagnose(w.data, w.admissible, with_reliability="no"),
        InputTypeError,
        ("with_reliability",),
    ),
    (
        "diagnose structure other",
        lambda w: diagnose(w.data, w.admissible, structure=oed.OE(1, 1, 1)),
        InputError,
        ("structure",),
    ),
    # -- the admissible set -------------------------------------------------------------
    (
        "AdmissibleSet threshold text",
        lambda w: _admissible(w, threshold="1"),
        InputTypeError,
        ("threshold",),
    ),
    (
        "AdmissibleSet threshold bool",
        lambda w: _admissible(w, threshold=True),
        InputTypeError,
        ("threshold",),
    ),
    (
        "AdmissibleSet threshold nan",
        lambda w: _admissible(w, threshold=np.nan),
        InputError,
        ("threshold", "> 0"),
    ),
    (
        "AdmissibleSet threshold negative",
        lambda w: _admissible(w, threshold=-1.0),
        InputError,
        ("threshold", "> 0"),
    ),
    (
        "AdmissibleSet structure text",
        lambda w: _admissible(w, structure="BJ"),
        InputTypeError,
        ("structure",),
    ),
    (
        "AdmissibleSet measure text",
        lambda w: _admissible(w, measure="four-block"),
        InputTypeError,
        ("measure",),
    ),
    (
        "AdmissibleSet omega one point",
        lambda w: _admissible(w, omega=[0.5]),
        InputError,
        ("omega", "at least 2"),
    ),
    (
        "AdmissibleSet omega above pi",
        lambda w: _admissible(w, omega=[0.5, 4.0]),
        InputError,
        ("omega",),
    ),
    (
        "AdmissibleSet controller text",
        lambda w: _admissible(w, controller="PID"),
        InputTypeError,
        ("controller",),
    ),
    (
        "AdmissibleSet unknown keyword",
        lambda w: _admissible(w, thresold=1.0),
        InputTypeError,
        ("thresold", "threshold"),
    ),
    (
        "performance theta length",
        lambda w: w.admissible.performance([0.3, 0.1]),
        DimensionError,
        ("theta",),
    ),
    (
        "performance_curve theta text",
        lambda w: w.admissible.performance_curve("theta"),
        InputTypeError,
        ("theta",),
    ),
    (
        "best_case_performance ellipsoid text",
        lambda w: best_case_performance("U", w.case.structure, w.case.controller, [0.5]),
        InputTypeError,
        ("ellipsoid",),
    ),
    # -- the joint design's settings ----------------------------------------------------
    ("JointSettings beta text", lambda w: _joint(w, beta="1"), InputTypeError, ("beta",)),
    ("JointSettings beta zero", lambda w: _joint(w, beta=0.0), InputError, ("beta", "> 0")),
    ("JointSettings beta nan", lambda w: _joint(w, beta=np.nan), InputError, ("beta",)),
    ("JointSettings N float", lambda w: _joint(w, N=500.5), InputTypeError, ("N",)),
    ("JointSettings N bool", lambda w: _joint(w, N=True), InputTypeError, ("N",)),
    (
        "JointSettings N zero",
        lambda w: _joint(w, N=0),
        InputError,
        ("N", "positive integer"),
    ),
    (
        "JointSettings noise_variance_h0 text",
        lambda w: _joint(w, noise_variance_h0="0.1"),
        InputTypeError,
        ("noise_variance_h0",),
    ),
    (
        "JointSettings noise_variance_h1 negative",
        lambda w: _joint(w, noise_variance_h1=-0.1),
        InputError,
        ("noise_variance_h1", "> 0"),
    ),
    (
        "JointSettings use_prior no",
        lambda w: _joint(w, use_prior="no"),
        InputTypeError,
        ("use_prior",),
    ),
    ("JointSettings alpha0 above 1", lambda w: _joint(w, alpha0=1.5), InputError, ("alpha",)),
    (
        "JointSettings alpha_id text",
        lambda w: _joint(w, alpha_id="0.9"),
        InputTypeError,
        ("alpha_id",),
    ),
    (
        "JointSettings theta_h1 length",
        lambda w: _joint(w, theta_h1=[0.3]),
        DimensionError,
        ("theta_h1",),
    ),
    (
        "JointSettings unknown keyword",
        lambda w: _joint(w, use_priors=True),
        InputTypeError,
        ("use_priors", "use_prior"),
    ),
    (
        "JointOptions n_candidates zero",
        lambda w: JointOptions(n_candidates=0),
        InputError,
        ("n_candidates",),
    ),
    (
        "JointOptions n_candidates float",
        lambda w: JointOptions(n_candidates=2.5),
        InputTypeError,
        ("n_candidates",),
    ),
    (
        "JointOptions max_refinements negative",
        lambda w: JointOptions(max_refinements=-1),
        InputError,
        ("max_refinements",),
    ),
    (
        "JointOptions alpha1 text",
        lambda w: JointOptions(alpha1="0.9"),
        InputTypeError,
        ("alpha1",),
    ),
    (
        "JointOptions alpha0 nan",
        lambda w: JointOptions(alpha0=np.nan),
        InputError,
        ("alpha0",),
    ),
    (
        "JointOptions spectrum text",
        lambda w: JointOptions(spectrum="MA"),
        InputTypeError,
        ("spectrum",),
    ),
    (
        "JointOptions cost text",
        lambda w: JointOptions(cost="output"),
        InputTypeError,
        ("cost",),
    ),
    (
        "JointOptions unknown keyword",
        lambda w: JointOptions(n_candidate=4),
        InputTypeError,
        ("n_candidate", "n_candidates"),
    ),
    (
        "DetectionConstraint omega_star text",
        lambda w: _detection(w, omega_star="0.5"),
        InputTypeError,
        ("omega_star",),
    ),
    (
        "DetectionConstraint omega_star above pi",
        lambda w: _detection(w, omega_star=4.0),
        InputError,
        ("omega_star", "3.14"),
    ),
    (
        "DetectionConstraint alpha above 1",
        lambda w: _detection(w, alpha=1.5),
        InputError,
        ("alpha",),
    ),
    (
        "DetectionConstraint threshold negative",
        lambda w: _detection(w, threshold=-1.0),
        InputError,
        ("threshold", "> 0"),
    ),
    (
        "DetectionConstraint measure text",
        lambda w: _detection(w, measure="four-block"),
        InputTypeError,
        ("measure",),
    ),
    # -- monitoring: the AR fit, the Harris index, the variances ------------------------
    (
        "fit_ar random walk",
        lambda w: fit_ar(w.walk, 2),
        UnstableModelError,
        ("signal", "unit root"),
    ),
    (
        "harris_index random walk",
        lambda w: harris_index(w.walk, 2, order=5),
        UnstableModelError,
        ("y", "unit root"),
    ),
    (
        "monitor_variances random walk",
        lambda w: monitor_variances(w.stationary, w.walk, {"y": 1.0}, order=5),
        UnstableModelError,
        ("y", "unit root"),
    ),
    ("fit_ar order zero", lambda w: fit_ar(w.stationary, 0), InputError, ("order", ">= 1")),
    ("fit_ar order float", lambda w: fit_ar(w.stationary, 2.0), InputTypeError, ("order",)),
    ("fit_ar order bool", lambda w: fit_ar(w.stationary, True), InputTypeError, ("order",)),
    ("fit_ar signal text", lambda w: fit_ar("abc", 2), InputTypeError, ("signal",)),
    ("fit_ar signal short", lambda w: fit_ar(np.ones(5), 2), DimensionError, ("signal",)),
    (
        "fit_ar signal constant",
        lambda w: fit_ar(np.ones(100), 2),
        InputError,
        ("signal", "constant"),
    ),
    (
        "harris_index delay zero",
        lambda w: harris_index(w.stationary, 0),
        InputError,
        ("delay", "positive integer"),
    ),
    (
        "harris_index delay float",
        lambda w: harris_index(w.stationary, 1.5),
        InputTypeError,
        ("delay",),
    ),
    (
        "harris_index alpha text",
        lambda w: harris_index(w.stationary, 2, alpha="0.95"),
        InputTypeError,
        ("alpha",),
    ),
    (
        "harris_index alpha nan",
        lambda w: harris_index(w.stationary, 2, alpha=np.nan),
        InputError,
        ("alpha",),
    ),
    (
        "monitor_variances requirement text",
        lambda w: monitor_variances(w.stationary, w.stationary, {"y": "1"}, order=5),
        InputTypeError,
        ("requirements['y']",),
    ),
    (
        "monitor_variances requirement negative",
        lambda w: monitor_variances(w.stationary, w.stationary, {"u": -1.0}, order=5),
        InputError,
        ("requirements['u']", "> 0"),
    ),
    (
        "monitor_variances unknown signal",
        lambda w: monitor_variances(w.stationary, w.stationary, {"r": 1.0}, order=5),
        InputError,
        ("requirements", "'r'"),
    ),
    (
        "monitor_variances requirements list",
        lambda w: monitor_variances(w.stationary, w.stationary, [1.0], order=5),
        InputTypeError,
        ("requirements",),
    ),
    (
        "monitor_variances alpha above 1",
        lambda w: monitor_variances(w.stationary, w.stationary, {"y": 1.0}, alpha=1.5),
        InputError,
        ("alpha",),
    ),
    # -- the two-scenario initialisation ------------------------------------------------
    (
        "fixed_part_estimate free length",
        lambda w: _fixed(w, free=[True]),
        InputError,
        ("free",),
    ),
    (
        "fixed_part_estimate free text",
        lambda w: _fixed(w, free="b1"),
        InputTypeError,
        ("free",),
    ),
    (
        "fixed_part_estimate max_iterations zero",
        lambda w: _fixed(w, max_iterations=0),
        InputError,
        ("max_iterations", ">= 1"),
    ),
    (
        "fixed_part_estimate tolerance negative",
        lambda w: _fixed(w, tolerance=-1.0),
        InputError,
        ("tolerance",),
    ),
    (
        "fixed_part_estimate data tuple",
        lambda w: fixed_part_estimate(
            w.case.structure, (w.data.u, w.data.y), w.case.theta_com, [True, False, False]
        ),
        InputTypeError,
        ("data",),
    ),
    (
        "fixed_part_estimate zero input and output",
        lambda w: fixed_part_estimate(
            w.case.structure,
            oed.Dataset(u=np.zeros(300), y=np.zeros(300)),
            w.case.theta_com,
            [True, False, False],
        ),
        NotInformativeError,
        ("free parameters", "b1"),
    ),
    (
        "two_scenario_initialisation OE",
        lambda w: two_scenario_initialisation(oed.OE(1, 1, 1), w.data, [0.3, -0.7]),
        InputTypeError,
        ("Box–Jenkins",),
    ),
    (
        "two_scenario_initialisation data tuple",
        lambda w: two_scenario_initialisation(
            w.case.structure, (w.data.u, w.data.y), w.case.theta_com
        ),
        InputTypeError,
        ("routine_data",),
    ),
    (
        "two_scenario_initialisation theta_com length",
        lambda w: two_scenario_initialisation(w.case.structure, w.data, [0.3]),
        DimensionError,
        ("theta_com",),
    ),
]


def test_there_are_enough_cases():
    assert len(CASES) >= 60


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words):
    raises_named(world, call, error, words)
