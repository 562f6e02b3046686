"""Receding-horizon control through IPOPT (CasADi), built once and re-solved each step.

At step t the MPC has measured y(t) and solves, over the prediction horizon N_p
and control horizon N_c ≤ N_p (u(t+i) = u(t+N_c−1) for i ≥ N_c),

    min  Σ_{k=1}^{N_p} q (ŷ(t+k) − r(t+k))²  +  Σ_{i=0}^{N_p−1} ρ_u (u(t+i) − ū)²
         + Σ_{i=0}^{N_c−1} ρ_Δ (u(t+i) − u(t+i−1))²  +  Σ_k (σ₁ s_k + σ₂ s_k²)
    s.t. u_min ≤ u(t+i) ≤ u_max                               (hard)
         y_min − s_k ≤ ŷ(t+k) ≤ y_max + s_k,  s_k ≥ 0         (soft, slack reported)
         Δ_min ≤ u(t+i) − u(t+i−1) ≤ Δ_max, i < N_c             (hard, if given)
         [the information constraint of :mod:`mpc.information`, if given]

with ŷ the model's multi-step prediction (:mod:`casadi_oed.nonlinear`: the one-step
predictor iterated with future innovations zero) from the predictor state z(t)
and the measured y(t); u(t−1) is the input applied at the previous step. The
first planned input is applied (clipped to the bounds, which IPOPT meets only to
its tolerance).

The NLP is built once as CasADi SX expressions (``nlpsol`` with
``expand=True``); the state, y(t), u(t−1), the reference preview, θ and the
information terms are NLP *parameters*, so a step only updates numbers. IPOPT
is warm-started from the shifted previous solution. When the problem is a
convex QP (a prediction affine in u, no information constraint) the same
expressions go to qpOASES instead (:mod:`mpc.qp`: exact, hot-started from the
previous active set); ``SolverSettings(method=SolverMethod.NLP)`` keeps IPOPT
for it, told that its Hessian and Jacobians are constant.

A failed solve (an IPOPT status other than Solve_Succeeded or
Solved_To_Acceptable_Level, non-finite numbers, or a CasADi evaluation error)
never stops the loop: the MPC with the information constraint is retried from
its other start (warm vs dithered), then the constraint is dropped for this
step (plain MPC: "relax"), then the shifted previous plan is applied, moved
into every hard bound (each move clipped to the rate bounds from the input
before it, then to the input bounds); each fallback is recorded in
:attr:`MPCSolution.fallback` and :attr:`MPCSolution.status`, and
:func:`mpc.simulate_closed_loop` logs them. A problem IPOPT does not even attempt
(Invalid_Option and the like: wrong settings, the same at every step) raises
:class:`~casadi_oed.errors.SolverError` instead.

A model whose one-step predictor is unstable (:func:`mpc.validation.check_predictor`)
is refused by the constructor and by :meth:`MPC.update_parameters`
(:class:`~casadi_oed.errors.UnstableModelError`).
"""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.checks import as_number
from casadi_oed.errors import DimensionError, InputError, InputTypeError, SolverError
from casadi_oed.nonlinear import PredictionModel, as_model

from .dimensions import shape_of
from .information import InformationConstraint
from .linearisation import PlannedSensitivities
from .qp import QuadraticSolver, is_quadratic_program
from .settings import MPCSettings, MPCSolution, Sensitivities, SolverMethod
from .validation import as_signal, check_predictor

__all__ = ["MPC"]

_ACCEPTED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: Statuses meaning IPOPT did not attempt the problem (its set-up is wrong, the same at every
#: step): an error, never a fallback — re-solving after Invalid_Option can crash the process.
_NOT_ATTEMPTED = (
    "Invalid_Option",
    "Invalid_Problem_Definition",
    "Not_Enough_Degrees_Of_Freedom",
    "Insufficient_Memory",
    "Internal_Error",
)


def _prediction(
    model: PredictionModel, state: ca.SX, measured: ca.SX, plan: list[ca.SX], theta: ca.SX
) -> list[ca.SX]:
    """ŷ(t+1), ..., ŷ(t+N_p) along ``plan`` (future innovations zero)."""
    outputs = []
    z = ca.vec(model.update(state, measured, plan[0], theta))
    for index in range(1, len(plan) + 1):
        outputs.append(model.output(z, theta))
        if index < len(plan):
            z = ca.vec(model.update(z, outputs[-1], plan[index], theta))
    return outputs


def _sensitivity_prediction(
    model: PredictionModel, start: tuple[ca.SX, ca.SX, ca.SX], plan: list[ca.SX], theta: ca.SX
) -> tuple[list[ca.SX], list[ca.SX]]:
    """ŷ(t+k) and ψ(t+k) along ``plan`` from (z(t), S(t), y(t)) = ``start``."""
    state, sensitivity, measured = start
    step = model.sensitivity_function
    outputs, psi = [], []
    z, sens = step(state, sensitivity, measured, plan[0], theta)[:2]
    for index in range(1, len(plan) + 1):
        _, _, y_hat, psi_k = step(z, sens, 0.0, 0.0, theta)
        outputs.append(y_hat)
        psi.append(psi_k)
        if index < len(plan):
            z, sens = step(z, sens, y_hat, plan[index], theta)[:2]
    return outputs, psi


class _Program:
    """One NLP (with or without the information constraint), solved with new numbers."""

    def __init__(
        self,
        model: PredictionModel,
        settings: MPCSettings,
        information: InformationConstraint | None,
    ) -> None:
        horizon, moves = settings.prediction_horizon, settings.moves
        nz, k = model.n_state, model.n_params
        inputs = ca.SX.sym("u", moves)
        state, measured = ca.SX.sym("z", nz), ca.SX.sym("y")
        previous, reference = ca.SX.sym("u_prev"), ca.SX.sym("ref", horizon)
        theta = ca.SX.sym("theta", k)
        parts = [state, measured, previous, reference, theta]
        plan = [inputs[min(i, moves - 1)] for i in range(horizon)]
        psi: list[ca.SX] = []
        self.linearisation: PlannedSensitivities | None = None
        if information is None:
            outputs = _prediction(model, state, measured, plan, theta)
        else:
            sensitivity = ca.SX.sym("S", nz * k)
            parts.append(sensitivity)
            outputs, psi = _sensitivity_prediction(
                model, (state, sensitivity, measured), plan, theta
            )
            chosen = information.settings
            if chosen.sensitivities is Sensitivities.LINEARISED:
                self.linearisation = PlannedSensitivities(inputs, ca.vertcat(*parts), psi)
                parts.append(self.linearisation.symbols)
                # The NLP's prediction without the sensitivity recursion (as the plain one's).
                outputs = _prediction(model, state, measured, plan, theta)
                psi = self.linearisation.psi
        base = ca.vertcat(*parts)
        predicted = ca.vertcat(*outputs)
        s = settings
        cost = s.output_weight * ca.sumsqr(predicted - reference)
        if s.input_weight > 0:
            cost += s.input_weight * ca.sumsqr(ca.vertcat(*plan) - s.input_target)
        if s.rate_weight > 0:
            cost += s.rate_weight * ca.sumsqr(ca.diff(ca.vertcat(previous, inputs)))
        variables, lower, upper = [inputs], [np.full(moves, s.input_bounds[0])], []
        upper.append(np.full(moves, s.input_bounds[1]))
        constraints, g_low, g_up = [], [], []
        low_y, high_y = s.output_bounds
        self.slack_slice = slice(moves, moves)
        if np.isfinite(low_y) or np.isfinite(high_y):
            slack = ca.SX.sym("s", horizon)
            variables.append(slack)
            lower.append(np.zeros(horizon))
            upper.append(np.full(horizon, np.inf))
            self.slack_slice = slice(moves, moves + horizon)
            cost += s.slack_weight * ca.sum1(slack) + s.slack_quadratic_weight * ca.sumsqr(slack)
            for bound, sign in ((high_y, 1.0), (low_y, -1.0)):
                if np.isfinite(bound):
                    constraints.append(sign * (predicted - bound) - slack)
                    g_low.append(np.full(horizon, -np.inf))
                    g_up.append(np.zeros(horizon))
        low_rate, high_rate = s.rate_bounds
        if np.isfinite(low_rate) or np.isfinite(high_rate):
            # Hard bounds on the moves, the first one from the applied u(t−1).
            constraints.append(ca.diff(ca.vertcat(previous, inputs)))
            g_low.append(np.full(moves, low_rate))
            g_up.append(np.full(moves, high_rate))
        parameters = base
        self.information_slice = slice(0, 0)
        self.terms = None
        if information is not None:
            terms = information.build(inputs, psi, base)
            start = sum(int(v.numel()) for v in variables)
            variables.append(terms.variables)
            lower.append(terms.lower)
            upper.append(terms.upper)
            self.information_slice = slice(start, start + int(terms.variables.numel()))
            constraints.append(terms.constraints)
            g_low.append(terms.constraint_lower)
            g_up.append(terms.constraint_upper)
            cost += terms.cost
            parameters = ca.vertcat(base, terms.parameters)
            self.terms = terms
        x = ca.vertcat(*variables)
        g = ca.vertcat(*constraints) if constraints else ca.SX(0, 1)
        quadratic = information is None and is_quadratic_program(cost, g, x)
        self.quadratic = quadratic
        problem = {"x": x, "p": parameters, "f": cost, "g": g}
        if quadratic and s.solver.method is SolverMethod.AUTO:
            self.solver = QuadraticSolver(problem, max_iterations=s.solver.max_iterations)
        else:
            self.solver = ca.nlpsol("mpc", "ipopt", problem, s.solver.options(quadratic))
        self.lbx, self.ubx = np.concatenate(lower), np.concatenate(upper)
        self.lbg = np.concatenate(g_low) if g_low else np.zeros(0)
        self.ubg = np.concatenate(g_up) if g_up else np.zeros(0)
        self.n_x, self.moves = int(x.numel()), moves
        self.predict = ca.Function("predict", [inputs, base], [predicted])

    def base_at(self, u0: np.ndarray, base: np.ndarray) -> np.ndarray:
        """The NLP's base parameters for start plan ``u0``: ``base``, and for linearised
        sensitivities [ψ(u₀), ∂ψ/∂u (filled in by :meth:`solve`), u₀]."""
        return base if self.linearisation is None else self.linearisation.at(u0, base)

    def solve(
        self, x0: np.ndarray, parameters: np.ndarray
    ) -> tuple[np.ndarray, str, bool, int, float]:
        """(x, status, success, iterations, objective).

        A failed solve is returned (the caller falls back); a problem IPOPT did not
        even attempt (:data:`_NOT_ATTEMPTED`, invalid options) raises.

        Raises
        ------
        SolverError
            IPOPT refused the problem or its options.
        """
        if self.linearisation is not None:
            parameters = self.linearisation.with_slope(parameters)
        try:
            result = self.solver(
                x0=x0, p=parameters, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg
            )
        except RuntimeError as error:  # CasADi evaluation errors (NaN, ...)
            text = str(error).strip()
            if "Invalid options" in text:
                raise SolverError(
                    f"IPOPT refused the MPC's options ({text.splitlines()[-1]}); check "
                    "SolverSettings",
                    "ipopt",
                    "Invalid_Option",
                ) from error
            first = text.splitlines()[0] if text else "error"
            return x0, f"exception: {first}", False, 0, np.nan
        stats = self.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        if status in _NOT_ATTEMPTED:
            raise SolverError(
                f"IPOPT did not attempt the MPC problem: return status {status} (the "
                "SolverSettings or the problem are invalid, at every step alike)",
                "ipopt",
                status,
            )
        x = np.asarray(result["x"]).ravel()
        success = status in _ACCEPTED and bool(np.all(np.isfinite(x)))
        iterations = int(np.clip(stats.get("iter_count", 0), 0, 10**6))
        return x, status, success, iterations, float(result["f"])


class MPC:
    """Receding-horizon controller through IPOPT, for linear and nonlinear models.

    Parameters
    ----------
    model : PredictionModel, casadi_oed.Estimate, casadi_oed.Plant or transfer function
        The prediction model (:class:`casadi_oed.nonlinear.PredictionModel`).
    settings : MPCSettings, optional
    information : InformationConstraint, optional
        Make the MPC produce its own excitation (Bombois (2013) §7.4, C.58).

    Notes
    -----
    Call :meth:`step` once per sample with the measured y(t); the returned input
    is assumed applied unless :meth:`set_applied_input` says otherwise before the
    next step (e.g. when an excitation is added to it outside the controller).
    """

    def __init__(
        self,
        model: Any,
        settings: MPCSettings | None = None,
        information: InformationConstraint | None = None,
    ) -> None:
        self.model = as_model(model)
        check_predictor(self.model)
        n_inputs, n_outputs = shape_of(self.model)
        if (n_inputs, n_outputs) != (1, 1):
            raise DimensionError(
                f"mpc.MPC is single-input single-output (1 input, 1 output: its NLP has one u "
                f"and one y); model has {n_inputs} input(s) and {n_outputs} output(s)"
            )
        self.settings = MPCSettings() if settings is None else settings
        if not isinstance(self.settings, MPCSettings):
            raise InputTypeError(
                f"settings must be MPCSettings, got {type(self.settings).__name__}"
            )
        if information is not None and not isinstance(information, InformationConstraint):
            raise InputTypeError(
                f"information must be an InformationConstraint, got {type(information).__name__}"
            )
        self.information = information
        if information is not None:
            information.attach(self.model)
        self._plain = _Program(self.model, self.settings, None)
        self._constrained = (
            None if information is None else _Program(self.model, self.settings, information)
        )
        self.theta = self.model.theta
        self.reset()

    # -- state -------------------------------------------------------------------------
    @property
    def n_inputs(self) -> int:
        """Inputs u the MPC computes (its model's: 1)."""
        return shape_of(self.model)[0]

    @property
    def n_outputs(self) -> int:
        """Outputs y the MPC measures (its model's: 1)."""
        return shape_of(self.model)[1]

    @property
    def preview(self) -> int:
        """N_p: how many future reference values :meth:`step` uses."""
        return int(self.settings.prediction_horizon)

    @property
    def state(self) -> np.ndarray:
        """Predictor state z(t) for the next step (the pending input included)."""
        self._commit()
        return self._z.copy()

    @property
    def steps(self) -> int:
        """Number of steps taken since the last :meth:`reset`."""
        return self._t

    def reset(self, state: Any = None, previous_input: float = 0.0) -> None:
        """Start again at rest (or at predictor ``state``) with u(−1) = ``previous_input``."""
        self._z = self.model.initial_state() if state is None else self.model.check_state(state)
        self._pending: list[float] | None = None
        self._override: np.ndarray | None = None
        self._plan: np.ndarray | None = None
        self._u_prev = as_number(previous_input, "previous_input")
        self._t = 0
        self._history: list[tuple[float, float]] = []
        self.last_solution: MPCSolution | None = None
        if isinstance(self._plain.solver, QuadraticSolver):
            self._plain.solver.restart()
        if self.information is not None:
            self.information.attach(self.model)
            self.information.tracker.set_theta(self.theta)

    def set_state(self, state: Any) -> None:
        """Use ``state`` as the predictor state z(t) at the next step (state feedback)."""
        self._override = self.model.check_state(state)

    def set_applied_input(self, u: float) -> None:
        """The input actually applied at the last step (default: the MPC's own output)."""
        if self._pending is None:
            raise InputError("set_applied_input needs a previous step; call step() first")
        value = as_number(u, "u")
        self._pending[1] = value
        self._u_prev = value

    def update_parameters(self, theta: Any) -> None:
        """Use a new model θ (a re-estimate) from the next step on.

        The predictor state and the collected information are recomputed at the
        new θ by replaying the recorded (y, u) (a :meth:`set_state` override is
        then lost).
        """
        theta = self.model.check_theta(theta)
        check_predictor(self.model, theta)
        self._commit()
        self.theta = theta
        z, predictor = self.model.initial_state(), self.model.numeric_predictor(self.theta)
        for y, u in self._history:
            z = predictor.update(z, y, u)
        self._z = z
        if self.information is not None:
            self.information.tracker.set_theta(self.theta)

    def _commit(self) -> None:
        if self._pending is None:
            return
        y, u = self._pending
        if self._override is not None:
            self._z, self._override = self._override, None
        else:
            self._z = self.model.numeric_predictor(self.theta).update(self._z, y, u)
        if self.information is not None:
            self.information.tracker.advance(y, u)
        self._history.append((y, u))
        self._pending = None

    # -- the step ---------------------------------------------------------------------
    def _reference(self, reference: Any) -> np.ndarray:
        values = as_signal(reference, "reference")
        if values.size == 0:
            raise InputError("reference must hold at least one value")
        horizon = self.preview
        if values.size >= horizon:
            return values[:horizon]
        return np.concatenate([values, np.full(horizon - values.size, values[-1])])

    def __call__(self, y: float, reference: Any = 0.0) -> float:
        """Same as :meth:`step`."""
        return self.step(y, reference)

    def step(self, y: float, reference: Any = 0.0) -> float:
        """Measure y(t), solve, and return u(t).

        Parameters
        ----------
        y : float
            Measured output y(t).
        reference : float or array_like
            r(t+1), ..., r(t+N_p) (a scalar is held; a shorter array is padded
            with its last value).

        Returns
        -------
        float
            u(t); details in :attr:`last_solution`.
        """
        value = as_number(y, "y")
        reference = self._reference(reference)
        self._commit()
        if self._override is not None:
            self._z, self._override = self._override, None
        base = [self._z, [value, self._u_prev], reference, self.theta]
        info_values, active = None, False
        if self.information is not None:
            base.append(self.information.tracker.S)
            info_values, active = self.information.parameter_values(self._t, self.preview)
        solution = self._solve(np.concatenate(base), info_values if active else None)
        self._pending = [value, solution.u]
        self._u_prev, self._plan = solution.u, solution.plan
        self._t += 1
        self.last_solution = solution
        return solution.u

    def _start(self) -> np.ndarray:
        moves = self.settings.moves
        if self._plan is None or not self.settings.solver.warm_start:
            start = np.full(moves, self._u_prev)
        else:
            start = np.concatenate([self._plan[1:], self._plan[-1:]])
        low, high = self.settings.input_bounds
        return np.clip(start, low, high)

    def _solve(self, base: np.ndarray, info_values: np.ndarray | None) -> MPCSolution:
        clock = time.perf_counter()
        iterations, last_status = 0, "not solved"
        # The plain NLP has no sensitivity parameters (the last n_state·k entries).
        n_plain = self._plain.predict.size1_in(1)
        plain_base = base[:n_plain]
        warm = self._start()
        attempts: list[tuple[_Program, np.ndarray, np.ndarray, str]] = []
        if info_values is not None:
            program = self._constrained
            starts = [warm, np.clip(warm + self._dither(), *self.settings.input_bounds)]
            # Each start with its own base parameters (linearised sensitivities: at that start).
            starts = [(u0, program.base_at(u0, base)) for u0 in starts]
            scored = sorted(starts, key=lambda pair: self._start_slack(*pair, info_values))
            for (u0, full), label in zip(scored, ("", "retry from the other start"), strict=True):
                x0 = self._initial(program, u0, full, info_values)
                attempts.append((program, x0, np.concatenate([full, info_values]), label))
            attempts.append((self._plain, self._pad(self._plain, warm), plain_base, "plain MPC"))
        else:
            attempts.append((self._plain, self._pad(self._plain, warm), plain_base, ""))
        multistart = info_values is not None and self.information.settings.multistart
        best: tuple | None = None
        for index, (program, x0, parameters, label) in enumerate(attempts):
            if best is not None and (not multistart or index >= 2):
                break
            x, status, success, count, objective = program.solve(x0, parameters)
            iterations += count
            last_status = status
            if success and (best is None or objective < best[4]):
                best = (program, x, parameters, status, objective, label)
            if success and not multistart:
                break
        if best is not None:
            program, x, parameters, status, objective, label = best
            if multistart and label == "retry from the other start":
                label = ""
            return self._solution(
                program,
                x,
                parameters,
                status=status,
                success=True,
                fallback=label,
                clock=clock,
                iterations=iterations,
                objective=objective,
            )
        x0 = self._pad(self._plain, self._within_bounds(warm))
        solution = self._solution(
            self._plain,
            x0,
            plain_base,
            status=f"previous plan ({last_status})",
            success=False,
            fallback="previous plan",
            clock=clock,
            iterations=iterations,
            objective=np.nan,
        )
        return solution

    def _within_bounds(self, plan: np.ndarray) -> np.ndarray:
        """``plan`` moved into every hard bound: each move clipped to the rate bounds from
        the input before it (u(t−1) first), then to the input bounds.

        Holding the input is always allowed (lower rate <= 0 <= upper), so both hold
        whenever u(t−1) is inside the input bounds; when it is not (a start outside
        them), the input bounds win — they are physical.
        """
        low, high = self.settings.input_bounds
        low_rate, high_rate = self.settings.rate_bounds
        moved, previous = np.empty_like(plan), self._u_prev
        for index, value in enumerate(plan):
            value = min(max(value, previous + low_rate), previous + high_rate)
            moved[index] = previous = min(max(value, low), high)
        return moved

    def _dither(self) -> np.ndarray:
        return self.information.dither(self.settings.input_bounds, self.settings.moves)

    def _start_slack(self, u0: np.ndarray, base: np.ndarray, info_values: np.ndarray) -> float:
        whitened = self._constrained.terms.whitened_information(u0, base, info_values)
        return self.information.start_slack(np.asarray(whitened), info_values, self.preview)

    def _initial(
        self, program: _Program, u0: np.ndarray, base: np.ndarray, info_values: np.ndarray
    ) -> np.ndarray:
        x0 = self._pad(program, u0)
        whitened = np.asarray(program.terms.whitened_information(u0, base, info_values))
        x0[program.information_slice] = self.information.initial_variables(
            whitened, info_values, self.preview
        )
        return x0

    def _pad(self, program: _Program, u0: np.ndarray) -> np.ndarray:
        x0 = np.zeros(program.n_x)
        x0[: program.moves] = u0
        return x0

    def _solution(
        self,
        program: _Program,
        x: np.ndarray,
        parameters: np.ndarray,
        *,
        status: str,
        success: bool,
        fallback: str,
        clock: float,
        iterations: int,
        objective: float,
    ) -> MPCSolution:
        low, high = self.settings.input_bounds
        plan = np.clip(x[: program.moves], low, high)
        n_base = program.predict.size1_in(1)
        predicted = np.asarray(program.predict(plan, parameters[:n_base])).ravel()
        low_y, high_y = self.settings.output_bounds
        violation = np.maximum(predicted - high_y, low_y - predicted)
        info_slack = np.nan
        if program.terms is not None and success:
            slack = float(x[program.information_slice][program.terms.slack_index])
            info_values = parameters[-program.terms.parameters.numel() :]
            info_slack = self.information.relative_slack(slack, info_values, self.preview)
        return MPCSolution(
            u=float(plan[0]),
            plan=plan,
            predicted_output=predicted,
            output_slack=float(max(0.0, violation.max())),
            information_slack=info_slack,
            status=status,
            success=success,
            fallback=fallback,
            solve_time=time.perf_counter() - clock,
            iterations=iterations,
            cost=objective,
            information_active=program.terms is not None and success,
        )
