"""The information constraint (7.7) and stealth excitation on the process MPC (do-mpc's CSTR).

θ = (α, β) of the CSTR, all four states measured with ``CSTR_NOISE``, R from a
required accuracy of α and β (:func:`accuracy_requirement`). Every check of the
information is made by an independent path: central finite differences of CVODES
simulations of the applied inputs (:func:`simulated_information`), not the MPC's
transcription nor its tracker.
"""

from __future__ import annotations

import dataclasses
import json
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.uncertainty import chi2_quantile, information_margin
from mpc.multistage import ScenarioSet
from mpc.process_cases import CSTR, CSTR_NOISE, cstr_controller, cstr_information, cstr_model
from mpc.process_graphics import plot_information_loops
from mpc.process_information import (
    ProcessInformation,
    ProcessInformationTracker,
    accuracy_requirement,
    margin_history,
    simulated_information,
)
from mpc.process_log import ProcessLog
from mpc.process_settings import FailurePolicy
from mpc.process_simulation import ProcessLoopError, ProcessSimulator, run_process_loop
from mpc.process_stealth import ProcessStealth
from mpc.settings import InformationSettings, Sensitivities
from mpc.transcription import MultipleShooting
from tests.bad_input_tables import raises_named, table

WINDOW = 12
#: ±2.5 %: the plain MPC's 12 samples give β to ±3.4 % only (margin −0.45).
ACCURACY = 0.025


def _applied(log: ProcessLog) -> np.ndarray:
    """u(−1) = 0 (the controller's u_previous at step 0), then the applied inputs."""
    return np.vstack([np.zeros(2), log.u])


def _independent_margin(log: ProcessLog, information: ProcessInformation) -> float:
    model = cstr_model()
    matrix = simulated_information(
        model, information, CSTR.t_step, x_initial=CSTR.x0, inputs=_applied(log)
    )
    return float(information_margin(matrix, information.requirement))


@pytest.fixture(scope="module")
def loops() -> SimpleNamespace:
    """The plain and the informed MPC on the noise-free CSTR for the 12-sample window."""
    information = cstr_information(WINDOW, ACCURACY)
    plant = ProcessSimulator(cstr_model(), CSTR.t_step, p=CSTR.parameters)
    plain = run_process_loop(cstr_controller(), plant, WINDOW, x0=CSTR.x0)
    informed = run_process_loop(cstr_controller(information=information), plant, WINDOW, x0=CSTR.x0)
    return SimpleNamespace(information=information, plain=plain, informed=informed)


def test_accuracy_requirement_is_the_ellipsoid_inclusion() -> None:
    """P⁻¹ = R puts the 95 % ellipsoid's extreme points exactly at ±δ_i on each axis."""
    delta = np.array([0.01, 0.05])
    requirement = accuracy_requirement(delta)
    # The ellipsoid's half-width along axis i is sqrt(χ² (P)_ii) with P = R⁻¹.
    half_widths = np.sqrt(chi2_quantile(0.95, 2) * np.diag(np.linalg.inv(requirement)))
    np.testing.assert_allclose(half_widths, delta, rtol=1e-12)


def test_tracker_information_equals_finite_differences_of_simulations() -> None:
    """CVODES forward sensitivities (tracker) against central differences (two paths)."""
    model = cstr_model()
    information = cstr_information(15, ACCURACY)
    rng = np.random.default_rng(0)
    inputs = np.column_stack([rng.uniform(5, 30, 15), rng.uniform(-3000, -500, 15)])
    tracker = ProcessInformationTracker(
        model, information, CSTR.t_step, p=CSTR.parameters, x_initial=CSTR.x0, u_initial=inputs[0]
    )
    for t in range(14):
        tracker.advance(inputs[t + 1])
    ours = tracker.current_information()
    theirs = simulated_information(
        model, information, CSTR.t_step, x_initial=CSTR.x0, inputs=inputs
    )
    # Central differences with h = 1e-5 of CVODES at tolerance 1e-10: the quotient's
    # error is at most ≈ 1e-10/h = 1e-5 relative to ψ (h² terms are far smaller), so
    # at most ≈ 2e-5 relative to the information, quadratic in ψ.
    np.testing.assert_allclose(ours, theirs, rtol=2e-5, atol=2e-5 * np.abs(ours).max())
    assert np.linalg.eigvalsh(ours).min() > 0


def test_informed_mpc_meets_the_requirement_the_plain_one_misses(loops) -> None:
    """λ_min(T (P⁻¹ − R) Tᵀ) of the applied inputs, recomputed by finite differences."""
    plain = _independent_margin(loops.plain, loops.information)
    informed = _independent_margin(loops.informed, loops.information)
    assert plain < -0.3  # the plain closed loop is not informative enough
    assert informed >= 0.0  # (7.7) met after the window, judged independently
    # The logged margin at the window's last step is the same number (two paths).
    assert abs(loops.informed.information_margin[WINDOW - 1] - informed) < 1e-5
    assert loops.informed.success.all() and loops.informed.information_active.any()
    assert np.isnan(loops.plain.information_margin).all()
    # margin_history replays the tracker over any record: the logged margins again.
    replayed = margin_history(
        cstr_model(),
        loops.information,
        CSTR.t_step,
        x_initial=CSTR.x0,
        inputs=_applied(loops.informed),
    )
    np.testing.assert_allclose(replayed, loops.informed.information_margin, atol=1e-9)
    # The margin grows step by step from −1 (nothing collected yet: I_c(0) = 0).
    margins = loops.informed.information_margin
    assert margins[0] == pytest.approx(-1.0, abs=1e-3) and np.all(np.diff(margins) >= -1e-12)


def test_constraint_off_reproduces_the_plain_mpc_exactly(loops) -> None:
    """A window after the loop: the informed controller never solves its NLP."""
    late = cstr_information(WINDOW, ACCURACY, start=50)
    plant = ProcessSimulator(cstr_model(), CSTR.t_step, p=CSTR.parameters)
    log = run_process_loop(cstr_controller(information=late), plant, 6, x0=CSTR.x0)
    np.testing.assert_array_equal(log.u, loops.plain.u[:6])
    np.testing.assert_array_equal(log.iterations, loops.plain.iterations[:6])
    assert not log.information_active.any() and np.isnan(log.information_margin).all()


def test_log_with_information_saves_and_loads(loops, tmp_path) -> None:
    path = loops.informed.save(tmp_path / "informed.npz")
    loaded = ProcessLog.load(path)
    np.testing.assert_array_equal(loaded.information_margin, loops.informed.information_margin)
    np.testing.assert_array_equal(loaded.information_active, loops.informed.information_active)


def test_log_written_before_the_information_arrays_still_loads(loops, tmp_path) -> None:
    """A file without the information arrays (an older ProcessLog) reads as nan / False."""
    path = loops.plain.save(tmp_path / "plain.json")
    content = json.loads(path.read_text())
    for name in ("information_margin", "information_active", "information_slack"):
        del content["arrays"][name]
    path.write_text(json.dumps(content))
    loaded = ProcessLog.load(path)
    assert np.isnan(loaded.information_margin).all() and not loaded.information_active.any()
    np.testing.assert_array_equal(loaded.u, loops.plain.u)


def test_infeasible_requirement_is_a_recorded_failed_step_or_a_named_error() -> None:
    """±0.01 % in 4 samples is far out of reach: the window's last step fails, named."""
    plant = ProcessSimulator(cstr_model(), CSTR.t_step, p=CSTR.parameters)
    information = cstr_information(4, 1e-4)
    log = run_process_loop(cstr_controller(information=information), plant, 5, x0=CSTR.x0)
    assert log.success.tolist() == [True, True, True, False, True]
    assert "information requirement missed" in log.status[3]
    assert log.information_margin[3] < -0.5
    controller = cstr_controller(information=information)
    # The failure policy is read by the loop only: the same controller, raising.
    controller.settings = dataclasses.replace(controller.settings, on_failure=FailurePolicy.RAISE)
    with pytest.raises(ProcessLoopError, match="information requirement missed") as caught:
        run_process_loop(controller, plant, 5, x0=CSTR.x0)
    assert caught.value.step == 3 and caught.value.log.n_steps == 4


def test_stealth_excitation_is_unseen_per_channel_and_adds_information() -> None:
    """With model = plant the controller computes the inputs of the unexcited loop.

    Both loops see the same measurement noise (same seed) through x̂ = y; the stealth
    loop's controller outputs u_c equal the unexcited loop's inputs to solver
    precision, every applied input stays within its bounds, and the information of
    the applied inputs (independent computation) is larger.
    """
    model, steps = cstr_model(), 10
    observe = lambda y, u: y  # noqa: E731  (all states measured)
    plant = ProcessSimulator(model, CSTR.t_step, p=CSTR.parameters, noise=CSTR_NOISE, seed=3)
    unexcited = run_process_loop(cstr_controller(), plant, steps, x0=CSTR.x0, estimator=observe)
    pattern = np.where(np.arange(steps) % 4 < 2, 1.0, -1.0)
    excitation = np.column_stack([5.0 * pattern, 400.0 * pattern])
    stealth = ProcessStealth(cstr_controller(), excitation, x0=CSTR.x0)
    outputs = []
    original = stealth.controller.step

    def recorded(*args: Any, **kwargs: Any) -> Any:
        result = original(*args, **kwargs)
        outputs.append(result.u)
        return result

    stealth.controller.step = recorded
    excited = run_process_loop(stealth, plant, steps, x0=CSTR.x0, estimator=observe)
    np.testing.assert_allclose(np.array(outputs), unexcited.u, rtol=1e-6, atol=1e-6)
    lower, upper = stealth.bounds
    assert np.all(excited.u >= lower - 1e-9) and np.all(excited.u <= upper + 1e-9)
    applied = excited.u - np.array(outputs)
    clipped = np.sum(~np.isclose(applied, excitation), axis=0)
    np.testing.assert_array_equal(clipped, stealth.clipped_steps)
    np.testing.assert_allclose(np.abs(applied).max(axis=0), [5.0, 400.0], rtol=1e-12)
    information = cstr_information(steps, ACCURACY)
    gain = _independent_margin(excited, information) - _independent_margin(unexcited, information)
    assert gain > 0.01


def _information(**changes: Any) -> ProcessInformation:
    arguments: dict[str, Any] = {
        "requirement": np.eye(2),
        "parameters": ("alpha", "beta"),
        "noise": CSTR_NOISE,
        "n_samples": 5,
    }
    arguments.update(changes)
    return ProcessInformation(**arguments)


CASES = [
    (
        "requirement-shape",
        lambda w: _information(requirement=np.eye(3)),
        DimensionError,
        ("requirement", "(3, 3)", "(2, 2)"),
    ),
    (
        "requirement-not-psd",
        lambda w: _information(requirement=-np.eye(2)),
        InputError,
        ("requirement", "positive semidefinite"),
    ),
    (
        "requirement-nan",
        lambda w: _information(requirement=[[np.nan, 0], [0, 1]]),
        InputError,
        ("requirement", "NaN"),
    ),
    (
        "parameters-string",
        lambda w: _information(parameters="alpha"),
        InputTypeError,
        ("parameters", "tuple of names"),
    ),
    (
        "parameters-duplicate",
        lambda w: _information(parameters=("alpha", "alpha"), requirement=np.eye(2)),
        InputError,
        ("parameters", "distinct"),
    ),
    (
        "parameters-unknown",
        lambda w: cstr_controller(information=_information(parameters=("alpha", "gamma"))),
        InputError,
        ("parameters", "'gamma'", "alpha", "beta"),
    ),
    (
        "noise-shape",
        lambda w: cstr_controller(information=_information(noise=[0.1, 0.1, 0.1])),
        DimensionError,
        ("noise", "(3,)", "(4,)"),
    ),
    ("noise-negative", lambda w: _information(noise=-1.0), InputError, ("noise", "> 0")),
    (
        "n-samples-negative",
        lambda w: _information(n_samples=-3),
        InputError,
        ("n_samples", "-3"),
    ),
    ("n-samples-text", lambda w: _information(n_samples="5"), InputTypeError, ("n_samples",)),
    (
        "keyword-typo",
        lambda w: _information(n_sample=5),
        InputTypeError,
        ("n_sample", "did you mean 'n_samples'"),
    ),
    (
        "linearised-refused",
        lambda w: _information(
            settings=InformationSettings(sensitivities=Sensitivities.LINEARISED)
        ),
        InputError,
        ("sensitivities", "EXACT"),
    ),
    (
        "with-scenarios",
        lambda w: cstr_controller(
            scenarios=ScenarioSet([[1.0, 1.0], [1.1, 1.0]]), information=_information()
        ),
        InputError,
        ("information", "scenarios"),
    ),
    (
        "multiple-shooting-refused",
        lambda w: cstr_controller(MultipleShooting(), information=_information()),
        InputError,
        ("information", "Collocation", "MX"),
    ),
    (
        "simulated-inputs-shape",
        lambda w: simulated_information(
            cstr_model(), _information(), CSTR.t_step, x_initial=CSTR.x0, inputs=np.zeros((5, 3))
        ),
        DimensionError,
        ("inputs", "(5, 3)", "(5, 2)"),
    ),
    (
        "stealth-excitation-shape",
        lambda w: ProcessStealth(cstr_controller(), np.zeros((4, 3)), x0=CSTR.x0),
        DimensionError,
        ("excitation", "(4, 3)", "(T, 2)"),
    ),
    (
        "stealth-around-informed",
        lambda w: ProcessStealth(
            cstr_controller(information=_information()), np.zeros((4, 2)), x0=CSTR.x0
        ),
        InputError,
        ("controller", "information"),
    ),
    (
        "plot-logs-not-a-dict",
        lambda w: plot_information_loops([1], {}),
        InputTypeError,
        ("logs", "dict of ProcessLog"),
    ),
    (
        "plot-margins-keys",
        lambda w: plot_information_loops({"plain": None}, {"plan": [0.0]}),
        InputError,
        ("margins", "'plain'", "'plan'"),
    ),
]


@table(CASES)
def test_bad_input_is_named(call, error, words) -> None:
    raises_named(None, call, error, words)
