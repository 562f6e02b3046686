"""Bad inputs across the public API of :mod:`mpc` get a named casadi_oed.errors exception.

Each case asserts the exception class (a subclass of
:class:`~casadi_oed.errors.OEDError`, never a bare builtin) and that the message
names the argument. The categories of every settings dataclass are covered: text,
booleans, NaN/inf, negative values, non-integer counts and misspelt keywords.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import casadi_oed as oed
import mpc
from casadi_oed.errors import (
    DimensionError,
    InputError,
    InputTypeError,
    UnstableModelError,
)
from casadi_oed.iterative import IterativeSettings
from mpc.reference import c5_problem
from tests.bad_input_tables import raises_named, table

OE11 = oed.OE(nb=1, nf=1, nk=1)
THETA = np.array([0.6, -0.9])
ARMAX = oed.ARMAX(na=1, nb=1, nc=1, nk=1)
STRICT = ((0.0, 0.5), (1.0,))  # G_init = 0.5 z⁻¹


def _linear() -> mpc.LinearModel:
    return mpc.LinearModel(np.array([[0.9]]), np.array([[1.0]]), np.array([[0.6]]))


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    """Valid objects to spoil, built once (tiny horizons and runs)."""
    folder = tmp_path_factory.mktemp("mpc_bad_inputs")
    plant = oed.Plant(OE11, THETA, 0.1)
    settings = mpc.MPCSettings(prediction_horizon=3)
    controller = mpc.MPC(_linear(), settings)
    controller.step(0.0, 1.0)
    armax = mpc.MPC(mpc.PolynomialModel(ARMAX, [-0.9, 0.6, 0.3]), settings)
    log = mpc.simulate_closed_loop(plant, mpc.MPC(_linear(), settings), 5, rng=0)
    experiment = oed.Experiment(OE11, THETA, 1.0, 20, setting="open")
    rng = np.random.default_rng(0)
    data = oed.simulate(plant, rng.standard_normal(200), rng=1)
    return SimpleNamespace(
        folder=folder,
        plant=plant,
        settings=settings,
        controller=controller,
        armax=armax,
        log=log,
        log_path=log.save(folder / "log.npz"),
        experiment=experiment,
        estimate=oed.identify(OE11, data),
        tracker=mpc.InformationTracker(experiment),
        rule=mpc.MPCRule(settings, length=4),
    )


def _fresh(world: SimpleNamespace) -> mpc.MPC:
    return mpc.MPC(_linear(), world.settings)


def _run(world: SimpleNamespace, n_steps: Any = 3, **options: Any) -> mpc.ClosedLoopLog:
    return mpc.simulate_closed_loop(world.plant, _fresh(world), n_steps, rng=0, **options)


def _simulator(**options: Any) -> mpc.Simulator:
    return mpc.Simulator(oed.Plant(OE11, THETA, 0.1), **{"rng": 0, **options})


def _started(**options: Any) -> mpc.Simulator:
    simulator = _simulator(**options)
    simulator.reset()
    return simulator


def _truncated(world: SimpleNamespace) -> Path:
    content = world.log_path.read_bytes()
    target = world.folder / "half.npz"
    target.write_bytes(content[: len(content) // 2])
    return target


def _information(world: SimpleNamespace, **options: Any) -> mpc.InformationConstraint:
    return mpc.InformationConstraint(np.eye(2), world.experiment, **options)


def _stealth(world: SimpleNamespace, g_init: Any = STRICT, excitation: Any = None, **kw: Any):
    r = np.ones(5) if excitation is None else excitation
    return mpc.Stealth(mpc.LinearController(0.3), g_init, r, **kw)


def _solver(**options: Any) -> mpc.SolverSettings:
    return mpc.SolverSettings(**options)


def _mpc_settings(**options: Any) -> mpc.MPCSettings:
    return mpc.MPCSettings(**{"prediction_horizon": 3, **options})


def _information_settings(**options: Any) -> mpc.InformationSettings:
    return mpc.InformationSettings(**options)


def _loop_settings(**options: Any) -> mpc.ClosedLoopSettings:
    return mpc.ClosedLoopSettings(**options)


def _reidentification(**options: Any) -> mpc.Reidentification:
    return mpc.Reidentification(**{"structure": OE11, "every": 10, **options})


def _iterative(world: SimpleNamespace, **changes: Any) -> Any:
    arguments = {
        "plant": world.plant,
        "initial": world.estimate,
        "rule": world.rule,
        "settings": IterativeSettings(n_intervals=1, n_samples=20, t_max=1.0),
        "rng": 0,
        **changes,
    }
    plant, initial, rule, settings = (
        arguments.pop(k) for k in ("plant", "initial", "rule", "settings")
    )
    return mpc.run_iterative_mpc(plant, initial, rule, settings, **arguments)


def _nonlinear(**changes: Any) -> mpc.NonlinearModel:
    arguments = {
        "update": lambda x, u, theta: 0.5 * x + u,
        "output": lambda x, theta: x[0],
        "n_state": 1,
        **changes,
    }
    return mpc.NonlinearModel(**arguments)


def _application(**changes: Any) -> mpc.ApplicationCost:
    arguments = {
        "structure": OE11,
        "theta0": THETA,
        "settings": mpc.MPCSettings(prediction_horizon=2),
        "reference": [1.0, -1.0],
        **changes,
    }
    return mpc.ApplicationCost(**arguments)


NAN, INF = float("nan"), float("inf")
Case = tuple[str, Callable[[SimpleNamespace], Any], type, tuple[str, ...]]

SOLVER_CASES: list[Case] = [
    (
        "solver linear_solver not installed",
        lambda w: _solver(linear_solver="ma97"),
        InputError,
        ("linear_solver", "ma97", "mumps"),
    ),
    (
        "solver linear_solver unknown",
        lambda w: _solver(linear_solver="umfpack"),
        InputError,
        ("linear_solver", "umfpack"),
    ),
    (
        "solver linear_solver number",
        lambda w: _solver(linear_solver=5),
        InputTypeError,
        ("linear_solver",),
    ),
    ("solver tolerance text", lambda w: _solver(tolerance="1e-8"), InputTypeError, ("tolerance",)),
    ("solver tolerance nan", lambda w: _solver(tolerance=NAN), InputError, ("tolerance",)),
    ("solver tolerance negative", lambda w: _solver(tolerance=-1e-8), InputError, ("tolerance",)),
    (
        "solver acceptable_tolerance bool",
        lambda w: _solver(acceptable_tolerance=True),
        InputTypeError,
        ("acceptable_tolerance",),
    ),
    (
        "solver max_iterations fraction",
        lambda w: _solver(max_iterations=10.5),
        InputTypeError,
        ("max_iterations",),
    ),
    (
        "solver max_iterations negative",
        lambda w: _solver(max_iterations=-1),
        InputError,
        ("max_iterations",),
    ),
    (
        "solver max_iterations text",
        lambda w: _solver(max_iterations="100"),
        InputTypeError,
        ("max_iterations",),
    ),
    ("solver max_cpu_time inf", lambda w: _solver(max_cpu_time=INF), InputError, ("max_cpu_time",)),
    (
        "solver max_cpu_time text",
        lambda w: _solver(max_cpu_time="1"),
        InputTypeError,
        ("max_cpu_time",),
    ),
    ("solver warm_start 'no'", lambda w: _solver(warm_start="no"), InputTypeError, ("warm_start",)),
    (
        "solver misspelt keyword",
        lambda w: _solver(tolerence=1e-6),
        InputTypeError,
        ("tolerence", "tolerance"),
    ),
]

SETTINGS_CASES: list[Case] = [
    (
        "settings horizon float",
        lambda w: _mpc_settings(prediction_horizon=2.0),
        InputTypeError,
        ("prediction_horizon",),
    ),
    (
        "settings horizon zero",
        lambda w: _mpc_settings(prediction_horizon=0),
        InputError,
        ("prediction_horizon",),
    ),
    (
        "settings horizon bool",
        lambda w: _mpc_settings(prediction_horizon=True),
        InputTypeError,
        ("prediction_horizon",),
    ),
    (
        "settings control horizon too long",
        lambda w: _mpc_settings(control_horizon=5),
        InputError,
        ("control_horizon",),
    ),
    (
        "settings control horizon text",
        lambda w: _mpc_settings(control_horizon="2"),
        InputTypeError,
        ("control_horizon",),
    ),
    (
        "settings output_weight zero",
        lambda w: _mpc_settings(output_weight=0.0),
        InputError,
        ("output_weight",),
    ),
    (
        "settings output_weight text",
        lambda w: _mpc_settings(output_weight="1"),
        InputTypeError,
        ("output_weight",),
    ),
    (
        "settings input_weight negative",
        lambda w: _mpc_settings(input_weight=-1.0),
        InputError,
        ("input_weight",),
    ),
    (
        "settings rate_weight nan",
        lambda w: _mpc_settings(rate_weight=NAN),
        InputError,
        ("rate_weight",),
    ),
    (
        "settings input_target inf",
        lambda w: _mpc_settings(input_target=INF),
        InputError,
        ("input_target",),
    ),
    (
        "settings input_bounds reversed",
        lambda w: _mpc_settings(input_bounds=(1.0, -1.0)),
        InputError,
        ("input_bounds",),
    ),
    (
        "settings input_bounds text",
        lambda w: _mpc_settings(input_bounds="-1,1"),
        InputTypeError,
        ("input_bounds",),
    ),
    (
        "settings input_bounds numeric text",
        lambda w: _mpc_settings(input_bounds=(-1, "1")),
        InputTypeError,
        ("input_bounds",),
    ),
    (
        "settings input_bounds bool",
        lambda w: _mpc_settings(input_bounds=(True, 2.0)),
        InputTypeError,
        ("input_bounds",),
    ),
    (
        "settings rate_bounds exclude zero",
        lambda w: _mpc_settings(rate_bounds=(0.1, 1.0)),
        InputError,
        ("rate_bounds",),
    ),
    (
        "settings output_bounds nan",
        lambda w: _mpc_settings(output_bounds=(NAN, 1.0)),
        InputError,
        ("output_bounds",),
    ),
    (
        "settings slack_weight negative",
        lambda w: _mpc_settings(slack_weight=-1.0),
        InputError,
        ("slack_weight",),
    ),
    (
        "settings solver as dict",
        lambda w: _mpc_settings(solver={"tolerance": 1e-6}),
        InputTypeError,
        ("solver",),
    ),
    (
        "settings misspelt keyword",
        lambda w: _mpc_settings(horizon=5),
        InputTypeError,
        ("horizon", "prediction_horizon"),
    ),
]

MPC_CASES: list[Case] = [
    ("MPC model text", lambda w: mpc.MPC("model"), InputTypeError, ("model",)),
    (
        "MPC settings dict",
        lambda w: mpc.MPC(_linear(), {"prediction_horizon": 3}),
        InputTypeError,
        ("settings",),
    ),
    (
        "MPC information text",
        lambda w: mpc.MPC(_linear(), information="yes"),
        InputTypeError,
        ("information",),
    ),
    (
        "MPC unstable 1/C",
        lambda w: mpc.MPC(mpc.PolynomialModel(ARMAX, [-0.9, 0.6, 2.0]), w.settings),
        UnstableModelError,
        ("C", "2"),
    ),
    (
        "MPC unstable F",
        lambda w: mpc.MPC(mpc.PolynomialModel(OE11, [0.6, -1.5]), w.settings),
        UnstableModelError,
        ("F", "1.5"),
    ),
    (
        "MPC unstable linear predictor",
        lambda w: mpc.MPC(
            mpc.LinearModel(np.array([[1.2]]), np.array([[1.0]]), np.array([[1.0]])), w.settings
        ),
        UnstableModelError,
        ("A", "1.2"),
    ),
    (
        "MPC.step reference numeric text",
        lambda w: w.controller.step(0.0, "1.5"),
        InputTypeError,
        ("reference",),
    ),
    (
        "MPC.step reference bool",
        lambda w: w.controller.step(0.0, True),
        InputTypeError,
        ("reference",),
    ),
    (
        "MPC.step reference nan",
        lambda w: w.controller.step(0.0, [1.0, NAN]),
        InputError,
        ("reference",),
    ),
    ("MPC.step reference empty", lambda w: w.controller.step(0.0, []), InputError, ("reference",)),
    (
        "MPC.step reference matrix",
        lambda w: w.controller.step(0.0, np.ones((2, 2))),
        DimensionError,
        ("reference",),
    ),
    ("MPC.step y text", lambda w: w.controller.step("0.5"), InputTypeError, ("y",)),
    ("MPC.step y bool", lambda w: w.controller.step(True), InputTypeError, ("y",)),
    ("MPC.step y nan", lambda w: w.controller.step(NAN), InputError, ("y",)),
    (
        "MPC.update_parameters unstable",
        lambda w: w.armax.update_parameters([-0.9, 0.6, 2.0]),
        UnstableModelError,
        ("C",),
    ),
    (
        "MPC.update_parameters length",
        lambda w: w.armax.update_parameters([0.1, 0.2]),
        DimensionError,
        ("theta",),
    ),
    (
        "MPC.update_parameters text",
        lambda w: w.armax.update_parameters("0.1 0.2 0.3"),
        InputTypeError,
        ("theta",),
    ),
    (
        "MPC.set_applied_input first",
        lambda w: _fresh(w).set_applied_input(0.1),
        InputError,
        ("set_applied_input", "step"),
    ),
    (
        "MPC.set_applied_input text",
        lambda w: w.controller.set_applied_input("1"),
        InputTypeError,
        ("u",),
    ),
    (
        "MPC.reset previous_input text",
        lambda w: _fresh(w).reset(previous_input="1"),
        InputTypeError,
        ("previous_input",),
    ),
    (
        "MPC.reset state length",
        lambda w: _fresh(w).reset(state=[1.0, 2.0, 3.0]),
        DimensionError,
        ("state",),
    ),
    ("MPC.set_state text", lambda w: _fresh(w).set_state("a"), InputTypeError, ("state",)),
]

MODEL_CASES: list[Case] = [
    ("LinearModel A text", lambda w: mpc.LinearModel("a", 1.0, 1.0), InputTypeError, ("A",)),
    (
        "LinearModel B length",
        lambda w: mpc.LinearModel(np.eye(2), [1.0], [1.0, 0.0]),
        DimensionError,
        ("B",),
    ),
    (
        "PolynomialModel nk 0",
        lambda w: mpc.PolynomialModel(oed.OE(1, 1, 0), [0.5, 0.5]),
        InputError,
        ("nk",),
    ),
    (
        "PolynomialModel structure text",
        lambda w: mpc.PolynomialModel("OE", THETA),
        InputTypeError,
        ("structure",),
    ),
    (
        "PolynomialModel theta length",
        lambda w: mpc.PolynomialModel(OE11, [0.5]),
        DimensionError,
        ("theta",),
    ),
    (
        "NonlinearModel n_state fraction",
        lambda w: _nonlinear(n_state=1.5),
        InputError,
        ("n_state",),
    ),
    (
        "NonlinearModel update not callable",
        lambda w: _nonlinear(update=1.0),
        InputTypeError,
        ("update",),
    ),
]

SIMULATOR_CASES: list[Case] = [
    ("Simulator plant text", lambda w: mpc.Simulator("plant"), InputTypeError, ("plant",)),
    (
        "Simulator noise_variance text",
        lambda w: _simulator(noise_variance="1"),
        InputTypeError,
        ("noise_variance",),
    ),
    (
        "Simulator noise_variance negative",
        lambda w: _simulator(noise_variance=-1.0),
        InputError,
        ("noise_variance",),
    ),
    (
        "Simulator sampling_time zero",
        lambda w: _simulator(sampling_time=0.0),
        InputError,
        ("sampling_time",),
    ),
    ("Simulator rng text", lambda w: _simulator(rng="seed"), InputTypeError, ("rng",)),
    (
        "Simulator initial_input text",
        lambda w: _simulator(initial_input="0"),
        InputTypeError,
        ("initial_input",),
    ),
    ("Simulator noise nan", lambda w: _simulator(noise=[0.1, NAN]), InputError, ("noise",)),
    (
        "Simulator prepare beyond noise",
        lambda w: _simulator(noise=[0.1, 0.2]).prepare(5),
        DimensionError,
        ("noise",),
    ),
    ("Simulator.step before reset", lambda w: _simulator().step(0.0), InputError, ("reset",)),
    ("Simulator.step u text", lambda w: _started().step("1"), InputTypeError, ("u",)),
    ("Simulator.step u inf", lambda w: _started().step(INF), InputError, ("u",)),
]

LOOP_CASES: list[Case] = [
    ("simulate n_steps fraction", lambda w: _run(w, 2.5), InputTypeError, ("n_steps",)),
    ("simulate n_steps zero", lambda w: _run(w, 0), InputError, ("n_steps",)),
    ("simulate n_steps text", lambda w: _run(w, "5"), InputTypeError, ("n_steps",)),
    (
        "simulate reference numeric text",
        lambda w: _run(w, reference="1"),
        InputTypeError,
        ("reference",),
    ),
    ("simulate reference bool", lambda w: _run(w, reference=True), InputTypeError, ("reference",)),
    (
        "simulate reference nan",
        lambda w: _run(w, reference=[1.0, NAN, 1.0]),
        InputError,
        ("reference",),
    ),
    (
        "simulate excitation text",
        lambda w: _run(w, excitation="abc"),
        InputTypeError,
        ("excitation",),
    ),
    ("simulate settings dict", lambda w: _run(w, settings={}), InputTypeError, ("settings",)),
    (
        "simulate observers item",
        lambda w: _run(w, observers=[object()]),
        InputTypeError,
        ("observers[0]",),
    ),
    (
        "simulate controller number",
        lambda w: mpc.simulate_closed_loop(w.plant, 5, 3, rng=0),
        InputTypeError,
        ("controller",),
    ),
    ("simulate noise short", lambda w: _run(w, 5, noise=[0.0, 0.1]), DimensionError, ("noise",)),
    (
        "simulate information text",
        lambda w: _run(w, information="tracker"),
        InputTypeError,
        ("information",),
    ),
    (
        "simulate reidentify text",
        lambda w: _run(w, reidentify="yes"),
        InputTypeError,
        ("reidentify",),
    ),
    (
        "simulate reidentify linear controller",
        lambda w: mpc.simulate_closed_loop(
            w.plant, mpc.LinearController(0.3), 3, rng=0, reidentify=_reidentification()
        ),
        InputError,
        ("update_parameters",),
    ),
    (
        "loop settings sampling_time negative",
        lambda w: _loop_settings(sampling_time=-1.0),
        InputError,
        ("sampling_time",),
    ),
    (
        "loop settings progress 'no'",
        lambda w: _loop_settings(progress="no"),
        InputTypeError,
        ("progress",),
    ),
    (
        "loop settings metadata list",
        lambda w: _loop_settings(metadata=[1, 2]),
        InputTypeError,
        ("metadata",),
    ),
    (
        "loop settings misspelt keyword",
        lambda w: _loop_settings(sample_time=1.0),
        InputTypeError,
        ("sample_time", "sampling_time"),
    ),
    (
        "loop settings divergence bound zero",
        lambda w: _loop_settings(divergence_bound=0.0),
        InputError,
        ("divergence_bound",),
    ),
    ("reidentification every zero", lambda w: _reidentification(every=0), InputError, ("every",)),
    (
        "reidentification every float",
        lambda w: _reidentification(every=2.0),
        InputTypeError,
        ("every",),
    ),
    (
        "reidentification structure text",
        lambda w: _reidentification(structure="OE"),
        InputTypeError,
        ("structure",),
    ),
    (
        "reidentification noise_variance negative",
        lambda w: _reidentification(noise_variance=-1.0),
        InputError,
        ("noise_variance",),
    ),
    (
        "reidentification noise_variance text",
        lambda w: _reidentification(noise_variance="1"),
        InputTypeError,
        ("noise_variance",),
    ),
    (
        "reidentification prior text",
        lambda w: _reidentification(prior="x"),
        InputTypeError,
        ("prior",),
    ),
    (
        "log load missing",
        lambda w: mpc.ClosedLoopLog.load(w.folder / "absent.npz"),
        InputError,
        ("absent.npz",),
    ),
    (
        "log load truncated",
        lambda w: mpc.ClosedLoopLog.load(_truncated(w)),
        InputError,
        ("half.npz",),
    ),
    ("log save suffix", lambda w: w.log.save(w.folder / "log.txt"), InputError, ("log.txt",)),
    (
        "log information_margin without",
        lambda w: w.log.information_margin(),
        InputError,
        ("information",),
    ),
    (
        "leakage lengths",
        lambda w: mpc.leakage(w.log, w.log.head(3), 0.5),
        DimensionError,
        ("steps",),
    ),
]

STEALTH_CASES: list[Case] = [
    (
        "Stealth controller number",
        lambda w: mpc.Stealth(5, 0.5, np.ones(3)),
        InputTypeError,
        ("controller",),
    ),
    ("Stealth g_init text", lambda w: _stealth(w, g_init="G"), InputTypeError, ("g_init",)),
    (
        "Stealth excitation text",
        lambda w: _stealth(w, excitation="abc"),
        InputTypeError,
        ("excitation",),
    ),
    (
        "Stealth excitation nan",
        lambda w: _stealth(w, excitation=[1.0, NAN]),
        InputError,
        ("excitation",),
    ),
    (
        "Stealth input_bounds reversed",
        lambda w: _stealth(w, input_bounds=(1.0, -1.0)),
        InputError,
        ("input_bounds",),
    ),
    (
        "Stealth input_bounds text",
        lambda w: _stealth(w, input_bounds=("a", 1.0)),
        InputTypeError,
        ("input_bounds",),
    ),
    (
        "Stealth input_bounds numeric text",
        lambda w: _stealth(w, input_bounds=("-1", 1.0)),
        InputTypeError,
        ("input_bounds",),
    ),
    (
        "Stealth feedthrough with bounds",
        lambda w: _stealth(w, 0.5, input_bounds=(-1.0, 1.0)),
        InputError,
        ("g_init",),
    ),
    (
        "Stealth.from_design text",
        lambda w: mpc.Stealth.from_design(w.controller, "design"),
        InputTypeError,
        ("design",),
    ),
    ("Stealth.step y text", lambda w: _stealth(w).step("1"), InputTypeError, ("y",)),
    (
        "LinearController input_bounds text",
        lambda w: mpc.LinearController(0.3, ("a", 1.0)),
        InputTypeError,
        ("input_bounds",),
    ),
    (
        "LinearController input_bounds numeric text",
        lambda w: mpc.LinearController(0.3, ("-1", 1.0)),
        InputTypeError,
        ("input_bounds",),
    ),
    (
        "LinearController input_bounds reversed",
        lambda w: mpc.LinearController(0.3, (1.0, -1.0)),
        InputError,
        ("input_bounds",),
    ),
    (
        "LinearController y text",
        lambda w: mpc.LinearController(0.3).step("1"),
        InputTypeError,
        ("y",),
    ),
    (
        "LinearController reference text",
        lambda w: mpc.LinearController(0.3).step(0.0, "1"),
        InputTypeError,
        ("reference",),
    ),
    (
        "fit_excitation experiment text",
        lambda w: mpc.fit_excitation_to_slack(np.ones(5), w.log, "x", np.eye(2), (-1.0, 1.0)),
        InputTypeError,
        ("experiment",),
    ),
    (
        "fit_excitation input_bounds text",
        lambda w: mpc.fit_excitation_to_slack(
            np.ones(5), w.log, w.experiment, np.eye(2), ("a", 1.0)
        ),
        InputTypeError,
        ("input_bounds",),
    ),
]

INFORMATION_CASES: list[Case] = [
    (
        "tracker experiment text",
        lambda w: mpc.InformationTracker("exp"),
        InputTypeError,
        ("experiment",),
    ),
    (
        "tracker start negative",
        lambda w: mpc.InformationTracker(w.experiment, start=-1),
        InputError,
        ("start",),
    ),
    (
        "tracker start fraction",
        lambda w: mpc.InformationTracker(w.experiment, start=1.5),
        InputTypeError,
        ("start",),
    ),
    (
        "tracker advance text",
        lambda w: mpc.InformationTracker(w.experiment).advance("1", 0.0),
        InputTypeError,
        ("y",),
    ),
    (
        "constraint requirement text",
        lambda w: mpc.InformationConstraint("R", w.experiment),
        InputTypeError,
        ("requirement",),
    ),
    (
        "constraint requirement indefinite",
        lambda w: mpc.InformationConstraint(-np.eye(2), w.experiment),
        InputError,
        ("requirement",),
    ),
    (
        "constraint window missing",
        lambda w: mpc.InformationConstraint(
            np.eye(2), oed.Experiment(OE11, THETA, 1.0, setting="open")
        ),
        InputError,
        ("n_samples",),
    ),
    (
        "constraint settings dict",
        lambda w: _information(w, settings={}),
        InputTypeError,
        ("settings",),
    ),
    ("constraint start text", lambda w: _information(w, start="0"), InputTypeError, ("start",)),
    (
        "constraint requirement size",
        lambda w: mpc.MPC(
            mpc.PolynomialModel(OE11, THETA),
            w.settings,
            mpc.InformationConstraint(np.eye(3), w.experiment),
        ),
        DimensionError,
        ("requirement",),
    ),
    (
        "information settings slack text",
        lambda w: _information_settings(slack_weight="1"),
        InputTypeError,
        ("slack_weight",),
    ),
    (
        "information settings lead one",
        lambda w: _information_settings(lead=1.0),
        InputError,
        ("lead",),
    ),
    (
        "information settings multistart 'no'",
        lambda w: _information_settings(multistart="no"),
        InputTypeError,
        ("multistart",),
    ),
    (
        "information settings pacing text",
        lambda w: _information_settings(pacing="schedule"),
        InputTypeError,
        ("pacing",),
    ),
    (
        "information settings sensitivities text",
        lambda w: _information_settings(sensitivities="linearised"),
        InputTypeError,
        ("sensitivities", "Sensitivities.LINEARISED"),
    ),
    (
        "information settings dither negative",
        lambda w: _information_settings(dither=-1.0),
        InputError,
        ("dither",),
    ),
    (
        "information settings regularisation nan",
        lambda w: _information_settings(regularisation=NAN),
        InputError,
        ("regularisation",),
    ),
    (
        "information settings backoff text",
        lambda w: _information_settings(backoff="0.1"),
        InputTypeError,
        ("backoff",),
    ),
    (
        "information settings misspelt keyword",
        lambda w: _information_settings(backof=0.1),
        InputTypeError,
        ("backof", "backoff"),
    ),
    (
        "recorder advance 'no'",
        lambda w: mpc.InformationRecorder(w.tracker, advance="no"),
        InputTypeError,
        ("advance",),
    ),
    (
        "recorder tracker text",
        lambda w: mpc.InformationRecorder("t", advance=True),
        InputTypeError,
        ("information",),
    ),
]

ITERATIVE_CASES: list[Case] = [
    ("MPCRule settings none", lambda w: mpc.MPCRule(None), InputTypeError, ("settings",)),
    ("MPCRule length one", lambda w: mpc.MPCRule(w.settings, length=1), InputError, ("length",)),
    (
        "MPCRule length float",
        lambda w: mpc.MPCRule(w.settings, length=10.0),
        InputTypeError,
        ("length",),
    ),
    (
        "MPCRule misspelt keyword",
        lambda w: mpc.MPCRule(w.settings, lenght=10),
        InputTypeError,
        ("lenght", "length"),
    ),
    ("run_iterative_mpc rule text", lambda w: _iterative(w, rule="x"), InputTypeError, ("rule",)),
    (
        "run_iterative_mpc settings text",
        lambda w: _iterative(w, settings="x"),
        InputTypeError,
        ("settings",),
    ),
    (
        "run_iterative_mpc updates",
        lambda w: _iterative(w, updates="sometimes"),
        InputError,
        ("updates",),
    ),
    (
        "ApplicationCost reference empty",
        lambda w: _application(reference=[]),
        InputError,
        ("reference",),
    ),
    (
        "ApplicationCost structure text",
        lambda w: _application(structure="OE"),
        InputTypeError,
        ("structure",),
    ),
    (
        "ApplicationCost jacobian step text",
        lambda w: _application().jacobian("a"),
        InputTypeError,
        ("step",),
    ),
    ("c5_problem window zero", lambda w: c5_problem(window=0), InputError, ("window",)),
    ("c5_problem window float", lambda w: c5_problem(window=10.5), InputTypeError, ("window",)),
    (
        "c5_problem requirement_scale text",
        lambda w: c5_problem(requirement_scale="2"),
        InputTypeError,
        ("requirement_scale",),
    ),
]

C5_CASES: list[Case] = [
    (
        "C5Problem alpha one",
        lambda w: replace(c5_problem(window=10), alpha=1.0),
        InputError,
        ("alpha",),
    ),
    (
        "C5Problem window text",
        lambda w: replace(c5_problem(), window="3000"),
        InputTypeError,
        ("window",),
    ),
    (
        "C5Problem settings dict",
        lambda w: replace(c5_problem(), settings={}),
        InputTypeError,
        ("settings",),
    ),
    (
        "C5Problem misspelt keyword",
        lambda w: replace(c5_problem(), windw=10),
        InputTypeError,
        ("windw", "window"),
    ),
]

CASES: list[Case] = [
    *SOLVER_CASES,
    *C5_CASES,
    *SETTINGS_CASES,
    *MPC_CASES,
    *MODEL_CASES,
    *SIMULATOR_CASES,
    *LOOP_CASES,
    *STEALTH_CASES,
    *INFORMATION_CASES,
    *ITERATIVE_CASES,
]


def test_there_are_enough_cases():
    assert len(CASES) >= 70
    assert len({case[0] for case in CASES}) == len(CASES)


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words):
    raises_named(world, call, error, words)
