"""Bad inputs across the public API get a casadi_oed.errors exception naming the argument.

Every case below once ended in a bare ``LinAlgError``, a builtin
``TypeError``/``ValueError``/``KeyError``, ``JSONDecodeError``, ``BadZipFile``, a silent
success, or an error that blamed the wrong argument. Each case asserts the exception
class (a subclass of :class:`~casadi_oed.errors.OEDError`) and that the message names
the argument (for files: the file and the kind of result expected).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import control
import numpy as np
import pytest

import casadi_oed as oed
import mpc
from casadi_oed.design.duration import costless_duration
from casadi_oed.errors import (
    DimensionError,
    InputError,
    InputTypeError,
    NotInformativeError,
)
from tests.bad_input_tables import raises_named, table

OE22 = oed.OE(nb=2, nf=2, nk=1)
THETA = np.array([0.5, 0.3, -1.2, 0.5])
FIR2 = oed.FIR(nb=2, nk=1)


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    """Valid objects to spoil, and saved files to corrupt, built once."""
    folder = tmp_path_factory.mktemp("bad_inputs")
    rng = np.random.default_rng(0)
    data = oed.simulate(oed.Plant(OE22, THETA, 0.1), rng.standard_normal(400), rng=1)
    estimate = oed.identify(OE22, data)
    design = oed.least_costly_design(
        oed.Experiment(FIR2, [10.0, -9.0], 1.0, 500, setting="open"),
        [oed.ApplicationConstraint.moose2(np.eye(2), 100.0)],
        spectrum=oed.MASpectrum(3),
        cost=oed.ExcitationCost.input_power(),
    )
    model = mpc.LinearModel(np.array([[0.9]]), np.array([[1.0]]), np.array([[0.6]]))
    controller = mpc.MPC(model, mpc.MPCSettings(prediction_horizon=3))
    log = mpc.simulate_closed_loop(
        oed.Plant(oed.OE(1, 1, 1), [0.6, -0.9], 0.1), controller, 5, rng=0
    )
    paths = {
        "estimate_path": estimate.save(folder / "estimate.json"),
        "dataset_json": data.save(folder / "dataset.json"),
        "dataset_npz": data.save(folder / "dataset.npz"),
        "design_path": design.save(folder / "design.json"),
        "ellipsoid_path": estimate.ellipsoid().save(folder / "ellipsoid.json"),
        "log_path": log.save(folder / "log.npz"),
    }
    return SimpleNamespace(
        folder=folder,
        data=data,
        estimate=estimate,
        design=design,
        controller=controller,
        **paths,
    )


def _truncated(world: SimpleNamespace, source: Path, name: str) -> Path:
    content = source.read_bytes()
    target = world.folder / name
    target.write_bytes(content[: len(content) // 2])
    return target


def _edited(world: SimpleNamespace, source: Path, name: str, edit: Callable[[Any], Any]) -> Path:
    target = world.folder / name
    target.write_text(json.dumps(edit(json.loads(source.read_text()))))
    return target


def _without(key: str) -> Callable[[dict], dict]:
    return lambda content: {k: v for k, v in content.items() if k != key}


def _negated_covariance(content: dict) -> dict:
    content["covariance"] = (-np.asarray(content["covariance"])).tolist()
    return content


def _object_array_npz(world: SimpleNamespace) -> Path:
    target = world.folder / "object.npz"
    header = json.dumps({"kind": "casadi_oed.Dataset", "version": 1, "metadata": {}})
    u = np.empty(3, dtype=object)
    u[:] = [1.0, "a", None]
    np.savez(target, header=header, u=u, y=np.zeros(3))
    return target


def _headerless_npz(world: SimpleNamespace) -> Path:
    target = world.folder / "headerless.npz"
    np.savez(target, u=np.zeros(3), y=np.zeros(3))
    return target


def _scaled(world: SimpleNamespace, factor: float) -> oed.Dataset:
    return oed.Dataset(u=world.data.u * factor, y=world.data.y * factor)


def _estimate(world: SimpleNamespace, **changes: Any) -> oed.Estimate:
    fields = {
        "structure": OE22,
        "theta": THETA,
        "covariance": world.estimate.covariance,
        "noise_variance": 0.1,
        "n_samples": 400,
    }
    return oed.Estimate(**{**fields, **changes})


def _step(world: SimpleNamespace, y: Any, reference: Any = 0.0) -> float:
    world.controller.reset()
    return world.controller.step(y, reference)


def _c2_constraint(**changes: Any) -> oed.RobustPerformanceConstraint:
    arguments = {
        "measure": oed.ComplementarySensitivity(),
        "controller": 1.0,
        "gamma": 0.6,
        "omega": np.linspace(0.01, 3.0, 5),
    }
    return oed.RobustPerformanceConstraint(**{**arguments, **changes})


def _design(constraints: Any) -> oed.Design:
    return oed.least_costly_design(
        oed.Experiment(FIR2, [10.0, -9.0], 1.0, 500, setting="open"),
        constraints,
        spectrum=oed.MASpectrum(2),
    )


NAN_TF = control.tf([np.nan, 1.0], [1.0, 0.5], True)

# (id, call on the world, exception class, words the message must contain)
CASES: list[tuple[str, Callable[[SimpleNamespace], Any], type, tuple[str, ...]]] = [
    # -- identification ------------------------------------------------
    (
        "identify all-zero data",
        lambda w: oed.identify(OE22, _scaled(w, 0.0)),
        InputError,
        ("data.y",),
    ),
    (
        "identify zero input",
        lambda w: oed.identify(OE22, oed.Dataset(u=np.zeros(400), y=w.data.y)),
        NotInformativeError,
        ("data.u", "b1", "f1"),
    ),
    (
        "identify data x 1e160",
        lambda w: oed.identify(OE22, _scaled(w, 1e160)),
        InputError,
        ("data.y", "rescale"),
    ),
    (
        "identify data x 1e200",
        lambda w: oed.identify(OE22, _scaled(w, 1e200)),
        InputError,
        ("data.y", "rescale"),
    ),
    (
        "identify data x 1e-200",
        lambda w: oed.identify(OE22, _scaled(w, 1e-200)),
        InputError,
        ("data.y", "rescale"),
    ),
    (
        "identify noise_variance text",
        lambda w: oed.identify(OE22, w.data, noise_variance="abc"),
        InputTypeError,
        ("noise_variance", "'abc'"),
    ),
    (
        "identify noise_variance negative",
        lambda w: oed.identify(OE22, w.data, noise_variance=-1.0),
        InputError,
        ("noise_variance", "> 0"),
    ),
    (
        "identify noise_variance nan",
        lambda w: oed.identify(OE22, w.data, noise_variance=np.nan),
        InputError,
        ("noise_variance", "nan"),
    ),
    (
        "identify structure text",
        lambda w: oed.identify("OE", w.data),
        InputTypeError,
        ("structure",),
    ),
    (
        "identify data tuple",
        lambda w: oed.identify(OE22, (w.data.u, w.data.y)),
        InputTypeError,
        ("data",),
    ),
    (
        "identify prior text",
        lambda w: oed.identify(OE22, w.data, prior="flat"),
        InputTypeError,
        ("prior",),
    ),
    (
        "identify theta_init length",
        lambda w: oed.identify(OE22, w.data, theta_init=[0.5, 0.3]),
        DimensionError,
        ("theta_init",),
    ),
    (
        "settings max_iterations 0",
        lambda w: oed.IdentificationSettings(max_iterations=0),
        InputError,
        ("max_iterations",),
    ),
    (
        "prior indefinite",
        lambda w: oed.Prior(THETA, -np.eye(4)),
        InputError,
        ("prior.information", "semidefinite"),
    ),
    # -- Estimate -----------------------------------------------------
    (
        "Estimate covariance zeros",
        lambda w: _estimate(w, covariance=np.zeros((4, 4))),
        InputError,
        ("covariance",),
    ),
    (
        "Estimate covariance indefinite",
        lambda w: _estimate(w, covariance=np.diag([1.0, 1.0, 1.0, -1.0])),
        InputError,
        ("covariance", "positive definite"),
    ),
    (
        "Estimate covariance off-diagonal",
        lambda w: _estimate(w, covariance=np.array([[1.0, 2.0], [2.0, 1.0]])),
        DimensionError,
        ("covariance", "4x4"),
    ),
    (
        "Estimate information indefinite",
        lambda w: _estimate(w, information=-np.eye(4)),
        InputError,
        ("information",),
    ),
    (
        "Estimate noise_variance negative",
        lambda w: _estimate(w, noise_variance=-1.0),
        InputError,
        ("noise_variance",),
    ),
    (
        "Estimate noise_variance text",
        lambda w: _estimate(w, noise_variance="0.1"),
        InputTypeError,
        ("noise_variance",),
    ),
    (
        "Estimate n_samples negative",
        lambda w: _estimate(w, n_samples=-5),
        InputError,
        ("n_samples",),
    ),
    (
        "Estimate n_samples float",
        lambda w: _estimate(w, n_samples=400.5),
        InputTypeError,
        ("n_samples",),
    ),
    (
        "Estimate iterations negative",
        lambda w: _estimate(w, iterations=-1),
        InputError,
        ("iterations",),
    ),
    ("Estimate metadata list", lambda w: _estimate(w, metadata=[1]), InputTypeError, ("metadata",)),
    # -- plant, controller, data ---------------------------------------
    (
        "Plant noise_variance text",
        lambda w: oed.Plant(OE22, THETA, noise_variance="abc"),
        InputTypeError,
        ("noise_variance",),
    ),
    (
        "Plant noise_variance negative",
        lambda w: oed.Plant(OE22, THETA, -0.1),
        InputError,
        ("noise_variance", ">= 0"),
    ),
    (
        "Plant noise_variance nan",
        lambda w: oed.Plant(OE22, THETA, np.nan),
        InputError,
        ("noise_variance",),
    ),
    (
        "simulate nan gain",
        lambda w: oed.simulate(oed.Plant(OE22, THETA, 0.1), np.ones(50), controller=np.nan, rng=0),
        InputError,
        ("controller", "nan"),
    ),
    (
        "simulate inf gain",
        lambda w: oed.simulate(oed.Plant(OE22, THETA, 0.1), np.ones(50), controller=np.inf, rng=0),
        InputError,
        ("controller", "inf"),
    ),
    (
        "simulate bool gain",
        lambda w: oed.simulate(oed.Plant(OE22, THETA, 0.1), np.ones(50), controller=True, rng=0),
        InputTypeError,
        ("controller",),
    ),
    (
        "simulate nan transfer function",
        lambda w: oed.simulate(oed.Plant(OE22, THETA, 0.1), np.ones(50), controller=NAN_TF, rng=0),
        InputError,
        ("controller numerator",),
    ),
    (
        "simulate r text",
        lambda w: oed.simulate(oed.Plant(OE22, THETA, 0.1), "1 2 3", rng=0),
        InputTypeError,
        ("r",),
    ),
    (
        "simulate r list with text",
        lambda w: oed.simulate(oed.Plant(OE22, THETA, 0.1), [1.0, "2"], rng=0),
        InputTypeError,
        ("r",),
    ),
    (
        "simulate r nan",
        lambda w: oed.simulate(oed.Plant(OE22, THETA, 0.1), [1.0, np.nan], rng=0),
        InputError,
        ("r", "NaN"),
    ),
    (
        "Dataset lengths",
        lambda w: oed.Dataset(u=np.ones(10), y=np.ones(9)),
        DimensionError,
        ("u has 10", "y has 9"),
    ),
    ("Dataset u text", lambda w: oed.Dataset(u="abc", y=np.ones(3)), InputTypeError, ("u",)),
    (
        "Experiment N zero",
        lambda w: oed.Experiment.from_plant(oed.Plant(OE22, THETA, 0.1), n_samples=0),
        InputError,
        ("N",),
    ),
    # -- uncertainty ---------------------------------------------------
    (
        "Ellipsoid chi2 text",
        lambda w: oed.Ellipsoid(THETA, np.eye(4), "abc"),
        InputTypeError,
        ("chi2", "'abc'"),
    ),
    (
        "Ellipsoid chi2 negative",
        lambda w: oed.Ellipsoid(THETA, np.eye(4), -1.0),
        InputError,
        ("chi2", "> 0"),
    ),
    (
        "Ellipsoid information singular",
        lambda w: oed.Ellipsoid(THETA, np.zeros((4, 4)), 9.49),
        InputError,
        ("information", "positive definite"),
    ),
    (
        "from_covariance singular",
        lambda w: oed.Ellipsoid.from_covariance(THETA, np.ones((4, 4))),
        InputError,
        ("covariance", "positive definite"),
    ),
    (
        "from_covariance zeros",
        lambda w: oed.Ellipsoid.from_covariance(THETA, np.zeros((4, 4))),
        InputError,
        ("covariance",),
    ),
    (
        "from_covariance shape",
        lambda w: oed.Ellipsoid.from_covariance(THETA, np.eye(3)),
        DimensionError,
        ("covariance", "4x4"),
    ),
    (
        "ellipsoid alpha text",
        lambda w: w.estimate.ellipsoid(alpha="95%"),
        InputTypeError,
        ("alpha", "'95%'"),
    ),
    ("ellipsoid alpha 95", lambda w: w.estimate.ellipsoid(alpha=95), InputError, ("alpha", "< 1")),
    (
        "scaled factor text",
        lambda w: w.estimate.ellipsoid().scaled("2"),
        InputTypeError,
        ("factor",),
    ),
    # -- information -------------------------------------------------------
    (
        "information_matrix noise_variance text",
        lambda w: oed.information_matrix(oed.Experiment(OE22, THETA, "abc", 100), 1.0),
        InputTypeError,
        ("noise_variance",),
    ),
    (
        "information_matrix N zero",
        lambda w: oed.information_matrix(oed.Experiment(OE22, THETA, 0.1, 0), 1.0),
        InputError,
        ("N",),
    ),
    (
        "information_matrix setting",
        lambda w: oed.information_matrix(
            oed.Experiment(OE22, THETA, 0.1, 100, setting="loop"), 1.0
        ),
        InputError,
        ("setting", "'loop'"),
    ),
    # -- design ------------------------------------------------------------
    (
        "ApplicationConstraint gamma text",
        lambda w: oed.ApplicationConstraint(np.eye(4), gamma="x"),
        InputTypeError,
        ("gamma", "'x'"),
    ),
    (
        "ApplicationConstraint gamma zero",
        lambda w: oed.ApplicationConstraint(np.eye(4), gamma=0.0),
        InputError,
        ("gamma", "> 0"),
    ),
    (
        "ApplicationConstraint hessian shape",
        lambda w: oed.ApplicationConstraint(np.ones((2, 3)), gamma=1.0),
        InputError,
        ("hessian", "square"),
    ),
    (
        "PowerBound upper text",
        lambda w: oed.PowerBound("u", "big"),
        InputTypeError,
        ("upper", "'big'"),
    ),
    (
        "PowerBound upper negative",
        lambda w: oed.PowerBound("u", -1.0),
        InputError,
        ("upper", "> 0"),
    ),
    ("PowerBound signal", lambda w: oed.PowerBound("v", 1.0), InputError, ("signal", "'v'")),
    (
        "RobustPerformance gamma text",
        lambda w: _c2_constraint(gamma="x"),
        InputTypeError,
        ("gamma",),
    ),
    (
        "RobustPerformance radius_factor",
        lambda w: _c2_constraint(radius_factor=0.5),
        InputError,
        ("radius_factor", ">= 1"),
    ),
    ("RobustPerformance alpha", lambda w: _c2_constraint(alpha=2.0), InputError, ("alpha",)),
    ("RobustPerformance omega", lambda w: _c2_constraint(omega=[0.1, 4.0]), InputError, ("omega",)),
    ("design constraints empty", lambda w: _design([]), InputError, ("constraints",)),
    ("design constraints text", lambda w: _design("application"), InputTypeError, ("constraints",)),
    (
        "design constraints item",
        lambda w: _design([oed.ApplicationConstraint(np.eye(2), 1.0), "power"]),
        InputTypeError,
        ("constraints[1]",),
    ),
    ("MASpectrum M zero", lambda w: oed.MASpectrum(0), InputError, ("M",)),
    ("MultisineSpectrum empty", lambda w: oed.MultisineSpectrum([]), InputError, ("frequencies",)),
    (
        "costless_duration N_max",
        lambda w: costless_duration(
            oed.Experiment(FIR2, [10.0, -9.0], 1.0, setting="open"), [], n_samples_max=1
        ),
        InputError,
        ("n_samples_max",),
    ),
    # -- mpc ---------------------------------------------------------------
    (
        "MPCSettings output_weight text",
        lambda w: mpc.MPCSettings(output_weight="1"),
        InputTypeError,
        ("output_weight", "'1'"),
    ),
    (
        "MPCSettings output_weight zero",
        lambda w: mpc.MPCSettings(output_weight=0.0),
        InputError,
        ("output_weight", "> 0"),
    ),
    (
        "MPCSettings rate_weight text",
        lambda w: mpc.MPCSettings(rate_weight="0"),
        InputTypeError,
        ("rate_weight",),
    ),
    (
        "MPCSettings input_bounds text",
        lambda w: mpc.MPCSettings(input_bounds=("a", 1.0)),
        InputTypeError,
        ("input_bounds",),
    ),
    (
        "MPCSettings input_bounds order",
        lambda w: mpc.MPCSettings(input_bounds=(1.0, -1.0)),
        InputError,
        ("input_bounds",),
    ),
    (
        "MPCSettings input_bounds scalar",
        lambda w: mpc.MPCSettings(input_bounds=1.5),
        InputTypeError,
        ("input_bounds",),
    ),
    (
        "MPCSettings horizon zero",
        lambda w: mpc.MPCSettings(prediction_horizon=0),
        InputError,
        ("prediction_horizon",),
    ),
    ("MPC.step text", lambda w: _step(w, "abc"), InputTypeError, ("y", "'abc'")),
    ("MPC.step nan", lambda w: _step(w, np.nan), InputError, ("y must be finite",)),
    ("MPC.step reference text", lambda w: _step(w, 0.0, "up"), InputTypeError, ("reference",)),
    # -- files -------------------------------------------------------------
    (
        "Estimate.load truncated",
        lambda w: oed.Estimate.load(_truncated(w, w.estimate_path, "half_estimate.json")),
        InputError,
        ("half_estimate.json", "casadi_oed.Estimate", "not valid JSON"),
    ),
    (
        "Dataset.load truncated json",
        lambda w: oed.Dataset.load(_truncated(w, w.dataset_json, "half_dataset.json")),
        InputError,
        ("half_dataset.json", "casadi_oed.Dataset"),
    ),
    (
        "Design.load truncated",
        lambda w: oed.Design.load(_truncated(w, w.design_path, "half_design.json")),
        InputError,
        ("half_design.json", "casadi_oed.Design"),
    ),
    (
        "Ellipsoid.load truncated",
        lambda w: oed.Ellipsoid.load(_truncated(w, w.ellipsoid_path, "half_ellipsoid.json")),
        InputError,
        ("half_ellipsoid.json", "casadi_oed.Ellipsoid"),
    ),
    (
        "Dataset.load truncated npz",
        lambda w: oed.Dataset.load(_truncated(w, w.dataset_npz, "half_dataset.npz")),
        InputError,
        ("half_dataset.npz", "casadi_oed.Dataset", "truncated"),
    ),
    (
        "ClosedLoopLog.load truncated npz",
        lambda w: mpc.ClosedLoopLog.load(_truncated(w, w.log_path, "half_log.npz")),
        InputError,
        ("half_log.npz", "mpc.ClosedLoopLog", "truncated"),
    ),
    (
        "Dataset.load of an Estimate",
        lambda w: oed.Dataset.load(w.estimate_path),
        InputError,
        ("estimate.json", "casadi_oed.Dataset", "found a casadi_oed.Estimate"),
    ),
    (
        "ClosedLoopLog.load of a Dataset",
        lambda w: mpc.ClosedLoopLog.load(w.dataset_npz),
        InputError,
        ("dataset.npz", "mpc.ClosedLoopLog", "found a casadi_oed.Dataset"),
    ),
    (
        "Estimate.load of a JSON list",
        lambda w: oed.Estimate.load(_edited(w, w.estimate_path, "list.json", lambda c: [c])),
        InputError,
        ("list.json", "casadi_oed.Estimate", "JSON list"),
    ),
    (
        "Estimate.load missing field",
        lambda w: oed.Estimate.load(
            _edited(w, w.estimate_path, "no_cov.json", _without("covariance"))
        ),
        InputError,
        ("no_cov.json", "'covariance'"),
    ),
    (
        "Estimate.load edited covariance",
        lambda w: oed.Estimate.load(
            _edited(w, w.estimate_path, "indefinite.json", _negated_covariance)
        ),
        InputError,
        ("indefinite.json", "covariance", "positive definite"),
    ),
    (
        "Design.load missing field",
        lambda w: oed.Design.load(
            _edited(w, w.design_path, "no_spectrum.json", _without("spectrum"))
        ),
        InputError,
        ("no_spectrum.json", "'spectrum'"),
    ),
    (
        "Ellipsoid.load missing field",
        lambda w: oed.Ellipsoid.load(
            _edited(w, w.ellipsoid_path, "no_chi2.json", _without("chi2"))
        ),
        InputError,
        ("no_chi2.json", "'chi2'"),
    ),
    (
        "Dataset.load json missing arrays",
        lambda w: oed.Dataset.load(
            _edited(w, w.dataset_json, "no_arrays.json", _without("arrays"))
        ),
        InputError,
        ("no_arrays.json", "'arrays'"),
    ),
    (
        "Dataset.load json missing y",
        lambda w: oed.Dataset.load(
            _edited(w, w.dataset_json, "no_y.json", lambda c: {**c, "arrays": {"u": [1.0]}})
        ),
        InputError,
        ("no_y.json", "'y'"),
    ),
    (
        "Dataset.load npz object array",
        lambda w: oed.Dataset.load(_object_array_npz(w)),
        InputError,
        ("object.npz", "pickle"),
    ),
    (
        "Dataset.load npz without header",
        lambda w: oed.Dataset.load(_headerless_npz(w)),
        InputError,
        ("headerless.npz", "header"),
    ),
    (
        "Estimate.load of binary data",
        lambda w: oed.Estimate.load(
            Path(w.folder / "binary.json").write_bytes(w.dataset_npz.read_bytes())
            and w.folder / "binary.json"
        ),
        InputError,
        ("binary.json", "binary"),
    ),
    (
        "Estimate.save suffix",
        lambda w: w.estimate.save(w.folder / "estimate.txt"),
        InputError,
        ("path", ".json"),
    ),
]


def test_there_are_enough_cases():
    assert len(CASES) >= 60


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words):
    raises_named(world, call, error, words)


def test_a_truncated_file_leaves_the_original_untouched(world):
    # Loading never rewrites what the user saved (docs/conventions.rst, "Errors and files").
    before = world.estimate_path.read_bytes()
    with pytest.raises(InputError):
        oed.Estimate.load(_truncated(world, world.estimate_path, "half_again.json"))
    assert world.estimate_path.read_bytes() == before
    assert oed.Estimate.load(world.estimate_path).to_dict() == world.estimate.to_dict()
