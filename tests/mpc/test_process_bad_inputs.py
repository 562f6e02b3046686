"""Bad inputs to the process MPC (model, transcriptions, controller, simulator, loop, log).

Every case raises a :mod:`casadi_oed.errors` exception whose message names the
argument and, for a dimension mismatch, both shapes.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np
import pytest

from casadi_oed.errors import DimensionError, InputError, InputTypeError
from mpc.process_cases import CSTR, cstr_model
from mpc.process_controller import ProcessMPC
from mpc.process_graphics import plot_process_loop
from mpc.process_log import ProcessLog
from mpc.process_model import ProcessModel
from mpc.process_settings import (
    Bounds,
    PathConstraint,
    ProcessConstraints,
    ProcessMPCSettings,
    ProcessSolverSettings,
    ProcessWeights,
    References,
)
from mpc.process_simulation import ProcessSimulator, run_process_loop
from mpc.transcription import CollocationSettings, MultipleShooting, ShootingSettings
from tests.bad_input_tables import raises_named, table


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    """A CSTR model, a short-horizon controller on it, a plant and a log, built once."""
    model = cstr_model()
    settings = ProcessMPCSettings(horizon=3, t_step=CSTR.t_step)
    controller = ProcessMPC(model, settings)
    plant = ProcessSimulator(model, CSTR.t_step)
    log = run_process_loop(controller, plant, 1, x0=CSTR.x0)
    linear = ProcessModel.from_state_space(np.eye(2), np.ones((2, 1)))
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
    return SimpleNamespace(
        model=model,
        settings=settings,
        controller=controller,
        plant=plant,
        log=log,
        linear=linear,
        x=x,
        u=u,
        folder=tmp_path_factory.mktemp("process_bad_inputs"),
    )


def _mpc(world: SimpleNamespace, **arguments: Any) -> ProcessMPC:
    return ProcessMPC(world.model, world.settings, **arguments)


def _model(world: SimpleNamespace, **arguments: Any) -> ProcessModel:
    return ProcessModel(world.x, world.u, world.x + ca.vertcat(world.u, 0), **arguments)


CASES = [
    # -- ProcessModel
    ("model-x-numbers", lambda w: ProcessModel(np.zeros(3), w.u, w.x), InputTypeError, ("x", "SX")),
    (
        "model-rhs-length",
        lambda w: ProcessModel(w.x, w.u, w.x[:2]),
        DimensionError,
        ("rhs", "(2, 1)", "(3, 1)"),
    ),
    (
        "model-algebraic-without-z",
        lambda w: _model(w, algebraic=w.x[0]),
        DimensionError,
        ("algebraic", "z", "(1, 1)", "(0, 1)"),
    ),
    (
        "model-z-in-discrete-time",
        lambda w: _model(w, z=ca.SX.sym("z"), algebraic=ca.SX.sym("z"), time="discrete"),
        InputError,
        ("z", "continuous"),
    ),
    ("model-time-typo", lambda w: _model(w, time="cont"), InputError, ("time", "'continuous'")),
    (
        "model-names-key-typo",
        lambda w: _model(w, names={"xs": ("a", "b", "c")}),
        InputError,
        ("names", "did you mean 'x'"),
    ),
    (
        "model-names-count",
        lambda w: _model(w, names={"x": ("a", "b")}),
        DimensionError,
        ("names['x']", "2 entries", "3 state"),
    ),
    (
        "model-names-duplicate",
        lambda w: _model(w, names={"u": ("a", "a")}),
        InputError,
        ("names['u']", "distinct"),
    ),
    (
        "model-nominal-length",
        lambda w: _model(w, p=ca.SX.sym("p", 2), nominal=[1.0, 2.0, 3.0]),
        DimensionError,
        ("nominal", "(3,)", "(2,)"),
    ),
    (
        "model-nominal-nan",
        lambda w: _model(w, p=ca.SX.sym("p", 1), nominal=[np.nan]),
        InputError,
        ("nominal", "NaN"),
    ),
    (
        "model-stray-symbol",
        lambda w: ProcessModel(w.x, w.u, w.x * ca.SX.sym("k")),
        InputError,
        ("rhs", "k", "x, z, u, p"),
    ),
    (
        "model-mixed-kinds",
        lambda w: ProcessModel(w.x, ca.MX.sym("u", 1), w.x),
        InputTypeError,
        ("u", "MX", "SX"),
    ),
    (
        "model-state-space-b-rows",
        lambda w: ProcessModel.from_state_space(np.eye(2), np.ones((3, 1))),
        DimensionError,
        ("b", "(3, 1)", "(2, 2)"),
    ),
    (
        "model-state-space-text",
        lambda w: ProcessModel.from_state_space("eye", np.ones((2, 1))),
        InputTypeError,
        ("a",),
    ),
    ("model-from-ode-not-ode", lambda w: ProcessModel.from_ode(w.model), InputTypeError, ("ode",)),
    (
        "model-check-shape",
        lambda w: w.model.check([1.0, 2.0, 3.0], "x", "x0"),
        DimensionError,
        ("x0", "(3,)", "(4,)"),
    ),
    ("model-check-group", lambda w: w.model.check([1.0], "w", "v"), InputError, ("group",)),
    ("model-index-name", lambda w: w.model.index("x", "T"), InputError, ("T", "T_R")),
    (
        "model-step-negative",
        lambda w: w.model.step_function(-1.0),
        InputError,
        ("t_step", "> 0"),
    ),
    (
        "model-step-method",
        lambda w: w.model.step_function(0.1, method="euler"),
        InputError,
        ("method", "'cvodes'"),
    ),
    # -- settings
    ("settings-horizon-zero", lambda w: ProcessMPCSettings(horizon=0), InputError, ("horizon",)),
    ("settings-t-step-text", lambda w: ProcessMPCSettings(t_step="1"), InputTypeError, ("t_step",)),
    (
        "settings-scale-negative",
        lambda w: ProcessMPCSettings(state_scale=[1.0, -1.0]),
        InputError,
        ("state_scale", "positive"),
    ),
    ("settings-solver-dict", lambda w: ProcessMPCSettings(solver={}), InputTypeError, ("solver",)),
    (
        "settings-policy-text",
        lambda w: ProcessMPCSettings(on_failure="raise"),
        InputTypeError,
        ("on_failure", "FailurePolicy"),
    ),
    (
        "solver-linear-solver-number",
        lambda w: ProcessSolverSettings(linear_solver=3),
        InputTypeError,
        ("linear_solver", "text"),
    ),
    (
        "solver-keyword-typo",
        lambda w: ProcessSolverSettings(tolerence=1e-6),
        InputTypeError,
        ("tolerence", "did you mean 'tolerance'"),
    ),
    (
        "solver-barrier-negative",
        lambda w: ProcessSolverSettings(barrier_start=-1.0),
        InputError,
        ("barrier_start",),
    ),
    ("bounds-text", lambda w: Bounds(lower="0"), InputTypeError, ("lower", "text")),
    ("bounds-nan", lambda w: Bounds(upper=[1.0, np.nan]), InputError, ("upper", "NaN")),
    (
        "path-penalty-zero",
        lambda w: PathConstraint(w.x[0], penalty=0.0),
        InputError,
        ("penalty", "> 0"),
    ),
    ("path-soft-text", lambda w: PathConstraint(w.x[0], soft="yes"), InputTypeError, ("soft",)),
    (
        "constraints-states-tuple",
        lambda w: ProcessConstraints(states=(0.0, 1.0)),
        InputTypeError,
        ("states", "Bounds"),
    ),
    (
        "constraints-path-numbers",
        lambda w: ProcessConstraints(path=[1.0]),
        InputTypeError,
        ("path", "PathConstraint"),
    ),
    ("weights-text", lambda w: ProcessWeights(outputs="1"), InputTypeError, ("outputs", "text")),
    ("collocation-roots", lambda w: CollocationSettings(roots="gauss"), InputError, ("roots",)),
    ("collocation-degree", lambda w: CollocationSettings(degree=0), InputError, ("degree",)),
    ("shooting-method", lambda w: ShootingSettings(method="euler"), InputError, ("method",)),
    (
        "shooting-rk4-dae",
        lambda w: MultipleShooting(ShootingSettings("rk4")).interval(
            ProcessModel(
                ca.SX.sym("a"),
                ca.SX.sym("b"),
                ca.SX.sym("c"),
                z=ca.SX.sym("c"),
                algebraic=ca.SX.sym("c"),
            ),
            1.0,
            {"x": np.ones(1), "z": np.ones(1), "u": np.ones(1)},
        ),
        InputError,
        ("rk4", "DAE"),
    ),
    # -- ProcessMPC
    (
        "mpc-model-type",
        lambda w: ProcessMPC("cstr"),
        InputTypeError,
        ("model", "ProcessModel"),
    ),
    (
        "mpc-weight-length",
        lambda w: _mpc(w, weights=ProcessWeights(outputs=[1.0, 2.0, 3.0])),
        DimensionError,
        ("weights.outputs", "(3,)", "(4,)"),
    ),
    (
        "mpc-weight-matrix-shape",
        lambda w: _mpc(w, weights=ProcessWeights(terminal=np.eye(3))),
        DimensionError,
        ("weights.terminal", "(3, 3)", "(4, 4)"),
    ),
    (
        "mpc-weight-not-psd",
        lambda w: _mpc(w, weights=ProcessWeights(inputs=[1.0, -1.0])),
        InputError,
        ("weights.inputs", "positive semidefinite"),
    ),
    (
        "mpc-reference-length",
        lambda w: _mpc(w, references=References(outputs=[0.6, 0.1])),
        DimensionError,
        ("references.outputs",),
    ),
    (
        "mpc-bounds-length",
        lambda w: _mpc(w, constraints=ProcessConstraints(states=Bounds(lower=[0.0, 0.0]))),
        DimensionError,
        ("constraints.states.lower", "(2,)", "(4,)"),
    ),
    (
        "mpc-bounds-crossed",
        lambda w: _mpc(w, constraints=ProcessConstraints(inputs=Bounds(lower=1.0, upper=0.0))),
        InputError,
        ("constraints.inputs", "lower <= upper"),
    ),
    (
        "mpc-path-stray-symbol",
        lambda w: _mpc(w, constraints=ProcessConstraints(path=(PathConstraint(ca.SX.sym("q")),))),
        InputError,
        ("g", "x, z, u or p"),
    ),
    (
        "mpc-stage-cost-vector",
        lambda w: _mpc(w, stage_cost=w.model.symbols["x"]),
        DimensionError,
        ("stage_cost", "scalar"),
    ),
    (
        "mpc-stage-cost-text",
        lambda w: _mpc(w, stage_cost="C_b**2"),
        InputTypeError,
        ("stage_cost",),
    ),
    (
        "mpc-transcription-type",
        lambda w: _mpc(w, transcription="radau"),
        InputTypeError,
        ("transcription", "Transcription"),
    ),
    (
        "step-x0-shape",
        lambda w: w.controller.step([1.0, 2.0, 3.0]),
        DimensionError,
        ("x0", "(3,)", "(4,)"),
    ),
    ("step-x0-nan", lambda w: w.controller.step([1.0, np.nan, 3.0, 4.0]), InputError, ("x0",)),
    (
        "step-parameters-length",
        lambda w: w.controller.step(CSTR.x0, p=[1.0]),
        DimensionError,
        ("p", "(1,)", "(2,)"),
    ),
    (
        "step-references-type",
        lambda w: w.controller.step(CSTR.x0, references={"outputs": 1.0}),
        InputTypeError,
        ("references", "References"),
    ),
    (
        "step-u-previous-text",
        lambda w: w.controller.step(CSTR.x0, u_previous="zero"),
        InputTypeError,
        ("u_previous",),
    ),
    # -- simulator, loop, log, figure
    (
        "plant-t-step",
        lambda w: ProcessSimulator(w.model, -1.0),
        InputError,
        ("t_step",),
    ),
    (
        "plant-noise-length",
        lambda w: ProcessSimulator(w.model, 0.1, noise=[0.1, 0.1]),
        DimensionError,
        ("noise", "(2,)", "(4,)"),
    ),
    (
        "plant-noise-negative",
        lambda w: ProcessSimulator(w.model, 0.1, noise=-0.1),
        InputError,
        ("noise", ">= 0"),
    ),
    (
        "plant-seed-negative",
        lambda w: ProcessSimulator(w.model, 0.1, seed=-1),
        InputError,
        ("seed",),
    ),
    ("plant-u-shape", lambda w: w.plant.step([1.0]), DimensionError, ("u", "(1,)", "(2,)")),
    (
        "loop-steps-zero",
        lambda w: run_process_loop(w.controller, w.plant, 0, x0=CSTR.x0),
        InputError,
        ("steps",),
    ),
    (
        "loop-controller-type",
        lambda w: run_process_loop("mpc", w.plant, 1, x0=CSTR.x0),
        InputTypeError,
        ("controller", "ProcessMPC"),
    ),
    (
        "loop-plant-shape",
        lambda w: run_process_loop(w.controller, ProcessSimulator(w.linear, 1.0), 1, x0=[0, 0]),
        DimensionError,
        ("plant", "2 states", "controller", "4 states"),
    ),
    (
        "loop-estimator-type",
        lambda w: run_process_loop(w.controller, w.plant, 1, x0=CSTR.x0, estimator=1.0),
        InputTypeError,
        ("estimator",),
    ),
    (
        "log-missing-file",
        lambda w: ProcessLog.load(w.folder / "none.npz"),
        InputError,
        ("path", "mpc.ProcessLog"),
    ),
    (
        "log-wrong-kind",
        lambda w: ProcessLog.load(
            w.folder.joinpath("other.json").write_text('{"kind": "x", "version": 1}')
            and w.folder / "other.json"
        ),
        InputError,
        ("mpc.ProcessLog",),
    ),
    ("log-excess-group", lambda w: w.log.bound_excess("z", 0, 1.0), InputError, ("group",)),
    (
        "plot-unknown-state",
        lambda w: plot_process_loop(w.log, states=["T"]),
        InputError,
        ("states", "T_R"),
    ),
    ("plot-log-type", lambda w: plot_process_loop({}), InputTypeError, ("log", "ProcessLog")),
]


def test_there_are_enough_cases() -> None:
    assert len(CASES) >= 60


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words) -> None:
    raises_named(world, call, error, words)
