"""Model predictive control of multivariable processes: :class:`ProcessMPC`.

The problem (stated in :mod:`mpc.process_settings`) is transcribed by a
:class:`~mpc.transcription.Transcription` (orthogonal collocation or multiple
shooting) into one sparse NLP, built once at construction
(:class:`~mpc.process_nlp.ProcessProblem`); every :meth:`ProcessMPC.step`
re-solves it with IPOPT for the new numbers — the state x(t), the input applied
last, the parameters and the references — warm-started from the previous
solution. This is the receding-horizon scheme of Bombois (2013) §7.4 for state-space
process models, in do-mpc's shape (model, controller, simulator, data, graphics
apart). Given a :class:`~mpc.multistage.ScenarioSet` it is the robust
multi-stage MPC: one prediction per parameter scenario, the weighted cost, every
branch's constraints, the first ``settings.robust_horizon`` inputs shared; the
scenario values are NLP parameters, so new ones (a re-identification, the
estimator's p̂) are solved for without rebuilding.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.checks import as_float_array
from casadi_oed.errors import DimensionError, InputError, InputTypeError

from .multistage import ScenarioSet, as_scenario_set
from .process_model import ProcessModel
from .process_nlp import CostTerms, ProcessProblem
from .process_settings import (
    PathConstraint,
    ProcessConstraints,
    ProcessMPCSettings,
    ProcessStep,
    ProcessWeights,
    References,
    fit_vector,
    fit_weight,
)
from .transcription import Collocation, Transcription

__all__ = ["ProcessMPC"]


def _model_function(model: ProcessModel, expression: Any, name: str) -> ca.Function:
    """``expression`` in the model's symbols as a Function of (x, z, u, p)."""
    kind = type(model.symbols["x"])
    if isinstance(expression, int | float):
        expression = kind(expression)
    if not isinstance(expression, ca.SX | ca.MX):
        raise InputTypeError(
            f"{name} must be a CasADi expression in the model's symbols, "
            f"got {type(expression).__name__}"
        )
    if type(expression) is not kind:
        raise InputTypeError(
            f"{name} is {type(expression).__name__} but the model is {kind.__name__}"
        )
    symbols = [model.symbols[key] for key in ("x", "z", "u", "p")]
    try:
        return ca.Function(name, symbols, [ca.vec(expression)], ["x", "z", "u", "p"], [name])
    except RuntimeError as error:
        raise InputError(
            f"{name} depends on symbols that are not the model's x, z, u or p: {error}"
        ) from error


class ProcessMPC:
    """Nonlinear MPC of a :class:`~mpc.process_model.ProcessModel` (several inputs and outputs).

    Parameters
    ----------
    model : ProcessModel
        The prediction model (continuous or discrete time).
    settings : ProcessMPCSettings, optional
        Horizon, sampling time, scaling, solver.
    transcription : Transcription, optional
        Default: Radau collocation of degree 2 with one element per step.
    weights : ProcessWeights, optional
        Tracking weights Q (outputs), P (terminal state), R (inputs), S (input rates).
    references : References, optional
        Default set points (overridable at every :meth:`step`).
    constraints : ProcessConstraints, optional
        Hard and soft bounds, path and terminal constraints.
    stage_cost, terminal_cost : casadi expression, optional
        Extra scalar costs ℓ(x, z, u, p) at k = 0..N−1 and m(x, z, u, p) at x_N (do-mpc's
        ``lterm`` and ``mterm``), in the model's symbols.
    scenarios : ScenarioSet, ParameterScenarios or array_like (S, n_p), optional
        The parameter scenarios of a multi-stage MPC (weights w_s; an array has equal
        weights); default the nominal MPC with one parameter vector.

    Raises
    ------
    DimensionError
        When a weight, reference or bound does not fit the model, naming both shapes.
    """

    def __init__(
        self,
        model: ProcessModel,
        settings: ProcessMPCSettings | None = None,
        *,
        transcription: Transcription | None = None,
        weights: ProcessWeights | None = None,
        references: References | None = None,
        constraints: ProcessConstraints | None = None,
        stage_cost: Any = None,
        terminal_cost: Any = None,
        scenarios: Any = None,
    ) -> None:
        if not isinstance(model, ProcessModel):
            raise InputTypeError(f"model must be a ProcessModel, got {type(model).__name__}")
        self.model = model
        self.scenarios: ScenarioSet | None = (
            None if scenarios is None else as_scenario_set(scenarios, model.n_parameters)
        )
        self.settings = _typed(settings, ProcessMPCSettings, "settings")
        self.transcription = _typed(transcription, Transcription, "transcription", Collocation)
        self.weights = _typed(weights, ProcessWeights, "weights")
        self.constraints = _typed(constraints, ProcessConstraints, "constraints")
        self.references = self._fit_references(_typed(references, References, "references"))
        sizes = model.sizes
        costs = CostTerms(
            outputs=fit_weight(self.weights.outputs, sizes["y"], "weights.outputs"),
            terminal=fit_weight(self.weights.terminal, sizes["x"], "weights.terminal"),
            inputs=fit_weight(self.weights.inputs, sizes["u"], "weights.inputs"),
            rates=fit_weight(self.weights.rates, sizes["u"], "weights.rates"),
            stage=None if stage_cost is None else self._scalar(stage_cost, "stage_cost"),
            terminal_function=(
                None if terminal_cost is None else self._scalar(terminal_cost, "terminal_cost")
            ),
        )
        self._check_bounds()
        self.problem = ProcessProblem(
            model,
            self.transcription,
            self.settings,
            costs,
            self.constraints,
            path=self._general(self.constraints.path, "constraints.path"),
            terminal=self._general(self.constraints.terminal, "constraints.terminal"),
            n_scenarios=self.n_scenarios,
            robust_horizon=self.settings.robust_horizon,
        )
        self.reset()

    # -- construction checks -----------------------------------------------------------
    def _scalar(self, expression: Any, name: str) -> ca.Function:
        function = _model_function(self.model, expression, name)
        if function.numel_out(0) != 1:
            raise DimensionError(f"{name} must be scalar, got shape {function.size_out(0)}")
        return function

    def _general(self, items: Sequence[PathConstraint], name: str) -> list[tuple[Any, ...]]:
        general = []
        for index, item in enumerate(items):
            label = f"{name}[{index}] ({item.name})"
            function = _model_function(self.model, item.expression, "g")
            rows = function.numel_out(0)
            lower = fit_vector(item.lower, rows, f"{label}.lower", -np.inf)
            upper = fit_vector(item.upper, rows, f"{label}.upper", np.inf)
            if np.any(lower > upper):
                raise InputError(f"{label} must have lower <= upper, got {lower} and {upper}")
            general.append((function, lower, upper, item.soft, item.penalty, item.quadratic))
        return general

    def _check_bounds(self) -> None:
        sizes, con = self.model.sizes, self.constraints
        groups = {
            "states": "x",
            "algebraic": "z",
            "inputs": "u",
            "outputs": "y",
            "rates": "u",
            "soft_states": "x",
            "soft_outputs": "y",
        }
        for name, group in groups.items():
            bounds = getattr(con, name)
            if bounds is not None:
                bounds.vectors(sizes[group], f"constraints.{name}")

    def _fit_references(self, references: References) -> dict[str, np.ndarray]:
        sizes = self.model.sizes
        fitted = {}
        for key, group, label in (
            ("y_ref", "y", "outputs"),
            ("x_ref", "x", "states"),
            ("u_ref", "u", "inputs"),
        ):
            value = getattr(references, label)
            fitted[key] = fit_vector(value, sizes[group], f"references.{label}", 0.0)
        return fitted

    # -- dimensions -------------------------------------------------------------------
    @property
    def n_inputs(self) -> int:
        """Number m of inputs."""
        return self.model.n_inputs

    @property
    def n_outputs(self) -> int:
        """Number p of measured outputs."""
        return self.model.n_outputs

    @property
    def n_states(self) -> int:
        """Number n of states."""
        return self.model.n_states

    @property
    def n_scenarios(self) -> int:
        """S, the scenario branches (1 for the nominal MPC)."""
        return 1 if self.scenarios is None else len(self.scenarios)

    def set_scenarios(self, scenarios: Any) -> None:
        """New scenario values and weights for the following solves (same S, no rebuild)."""
        if self.scenarios is None:
            raise InputError(
                "set_scenarios needs a multi-stage MPC: build the controller with scenarios="
            )
        self.scenarios = self._same_shape(scenarios, "scenarios")

    def _same_shape(self, scenarios: Any, name: str) -> ScenarioSet:
        fitted = as_scenario_set(scenarios, self.model.n_parameters, name)
        if len(fitted) != self.n_scenarios:
            raise DimensionError(
                f"{name} has shape {fitted.points.shape} but the controller was built for "
                f"shape {self.scenarios.points.shape} ({self.n_scenarios} scenarios)"
            )
        return fitted

    def parameter_values(self, p: Any = None, scenarios: Any = None) -> dict[str, np.ndarray]:
        """The NLP's parameter entries ``p`` (and ``weights``) of one solve.

        Nominal MPC: ``p`` or the model's nominal values. Multi-stage: ``scenarios`` (or
        those stored); an (S, n_p) ``p`` replaces their values, a vector ``p`` (the
        estimate p̂) moves the set so that its weighted centre Σ w_s p_s is ``p``.
        """
        if self.scenarios is None:
            if scenarios is not None:
                raise InputError(
                    "scenarios were given but the controller is the nominal MPC: build it "
                    "with scenarios="
                )
            return {"p": self.model.parameters_or_nominal(p)}
        current = self.scenarios if scenarios is None else self._same_shape(scenarios, "scenarios")
        if p is not None:
            array = as_float_array(p, "p", ndim=None)
            if array.ndim == 1:
                current = current.moved_to(self.model.check(array, "p", "p"))
            elif array.shape == current.points.shape:
                current = ScenarioSet(array, current.weights)
            else:
                raise DimensionError(
                    f"p has shape {array.shape} but expected ({self.model.n_parameters},) "
                    f"(the estimate) or {current.points.shape} (the scenario values)"
                )
        values = {"p": current.points.ravel()}
        if self.n_scenarios > 1:
            values["weights"] = current.weights
        return values

    @property
    def u_previous(self) -> np.ndarray:
        """The input applied last, u(t−1) (the first rate term and rate bound use it)."""
        return self._u_previous.copy()

    def reset(self, u_previous: Any = None) -> None:
        """Forget the warm start; u(t−1) becomes ``u_previous`` (default zeros)."""
        self._u_previous = (
            np.zeros(self.n_inputs)
            if u_previous is None
            else self.model.check(u_previous, "u", "u_previous")
        )
        self._w: np.ndarray | None = None
        self._duals: tuple[np.ndarray, np.ndarray] | None = None

    # -- solving ----------------------------------------------------------------------
    def step(
        self,
        x0: Any,
        *,
        p: Any = None,
        scenarios: Any = None,
        references: References | None = None,
        u_previous: Any = None,
    ) -> ProcessStep:
        """Solve the problem from state ``x0`` and return u_0 with the plan and solver record.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            The current state x(t).
        p : array_like, optional
            Model parameters (default: the model's nominal values); for a multi-stage MPC
            see :meth:`parameter_values`.
        scenarios : ScenarioSet, optional
            Multi-stage MPC: scenario values and weights of this solve (same S).
        references : References, optional
            Set points for this solve (default: those given at construction).
        u_previous : array_like, optional
            u(t−1) (default: the input of the previous step, zeros at first).

        Returns
        -------
        ProcessStep
            A failed solve is returned with ``success=False`` and IPOPT's status, never
            silently: :func:`mpc.run_process_loop` records or raises it.
        """
        x0 = self.model.check(x0, "x", "x0")
        parameters = self.parameter_values(p, scenarios)
        if u_previous is not None:
            self._u_previous = self.model.check(u_previous, "u", "u_previous")
        values = dict(self.references)
        if references is not None:
            values = self._fit_references(_typed(references, References, "references"))
        values.update(x0=x0, u_prev=self._u_previous, **parameters)
        problem, solver_settings = self.problem, self.settings.solver
        if self._w is not None and solver_settings.warm_start:
            guess = problem.shifted(self._w) if solver_settings.shift else self._w
        else:
            guess = problem.initial_guess(x0, self._u_previous, np.zeros(self.model.n_algebraic))
        arguments = {
            "x0": guess,
            "p": problem.parameter_vector(values),
            "lbx": problem.lbx,
            "ubx": problem.ubx,
            "lbg": problem.lbg,
            "ubg": problem.ubg,
        }
        if self._duals is not None and solver_settings.warm_start_duals:
            arguments.update(lam_x0=self._duals[0], lam_g0=self._duals[1])
        start, cpu = time.perf_counter(), time.process_time()
        result = problem.solver(**arguments)
        elapsed = (time.perf_counter() - start, time.process_time() - cpu)
        return self._record(result, elapsed)

    def _record(self, result: dict[str, Any], elapsed: tuple[float, float]) -> ProcessStep:
        problem = self.problem
        stats = problem.solver.stats()
        w = np.asarray(result["x"]).ravel()
        finite = bool(np.all(np.isfinite(w)))
        status = str(stats.get("return_status", "unknown"))
        success = bool(stats.get("success", False)) and finite
        if finite:
            self._w = w
            self._duals = (np.asarray(result["lam_x"]).ravel(), np.asarray(result["lam_g"]).ravel())
        states, inputs = problem.plan(w)
        penalty, violation = (float(value) for value in problem.penalty_function(w))
        u0 = inputs[0].copy()
        if finite:
            self._u_previous = u0.copy()
        return ProcessStep(
            u=u0,
            states=states,
            inputs=inputs,
            success=success,
            status=status if finite else f"{status} (non-finite iterate)",
            iterations=int(stats.get("iter_count", -1)),
            solve_time=elapsed[0],
            cpu_time=elapsed[1],
            objective=float(result["f"]),
            penalty=penalty,
            max_violation=violation,
            scenario_states=(
                None
                if self.n_scenarios == 1
                else np.stack([problem.plan(w, s)[0] for s in range(self.n_scenarios)])
            ),
        )

    def __repr__(self) -> str:
        return (
            f"ProcessMPC({self.model!r}, N={self.settings.horizon}, "
            f"{self.transcription.describe()}"
            + (f", {self.n_scenarios} scenarios)" if self.scenarios is not None else ")")
        )


def _typed(value: Any, kind: type, name: str, default: type | None = None) -> Any:
    if value is None:
        return (default or kind)()
    if not isinstance(value, kind):
        raise InputTypeError(f"{name} must be a {kind.__name__}, got {type(value).__name__}")
    return value
