"""The information constraint in the process MPC's NLP (see :mod:`mpc.process_information`).

:class:`InformationExtension` adds to the nominal NLP of
:class:`~mpc.process_nlp.ProcessProblem` the lifted sensitivities S̃_k, V_k of the
transcription (the differentiated interval equations), the planned whitened
information Q = Σ m_k (Tψ_k)(Tψ_k)ᵀ as k(k+1)/2 variables and the PSD constraint of
:mod:`mpc.information` on T I_c Tᵀ + φ Q. :class:`InformedSolver` holds that NLP, the
:class:`~mpc.process_information.ProcessInformationTracker` of the window, and the
per-step bookkeeping of :class:`mpc.ProcessMPC` (active or not, start values, margin).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.errors import InputError, InputTypeError
from casadi_oed.uncertainty import inverse_square_root

from .information import InformationConstraint
from .process_information import (
    ProcessInformation,
    ProcessInformationTracker,
    output_sensitivity,
)
from .process_model import ProcessModel
from .process_nlp import Extension
from .settings import PSDFormulation

__all__ = ["InformationExtension", "InformationStep", "InformedSolver"]


class ProcessInformationConstraint(InformationConstraint):
    """:class:`mpc.InformationConstraint` for p outputs: one ψ column per output and sample.

    Σ_k ψ_kᵀ Σ_e⁻¹ ψ_k = Σ_k Σ_j (ψ_k[j]/σ_j)ᵀ (ψ_k[j]/σ_j), so the SISO machinery
    (schedule, whitening, slack, PSD formulation) applies with σ² = 1 and the
    sample mask repeated over the outputs.
    """

    def __init__(self, information: ProcessInformation, n_outputs: int) -> None:
        settings = information.settings
        self.settings = settings
        self.noise_variance = 1.0
        self.n_samples, self.start = int(information.n_samples), int(information.start)
        self.n_outputs = int(n_outputs)
        self.requirement = np.asarray(information.requirement, dtype=float)
        self.k = self.requirement.shape[0]
        self.transform = inverse_square_root(self.requirement, settings.regularisation)
        whitened = self.transform @ self.requirement @ self.transform.T
        self.whitened_requirement = (1.0 + settings.backoff) * 0.5 * (whitened + whitened.T)
        formulation = settings.formulation
        if formulation is None:
            formulation = PSDFormulation.MINORS if self.k <= 3 else PSDFormulation.CHOLESKY
        if formulation is PSDFormulation.MINORS and self.k > 4:
            raise InputError(f"PSDFormulation.MINORS is limited to k <= 4 parameters, k = {self.k}")
        self.formulation = formulation
        self.tracker: ProcessInformationTracker | None = None

    def _planned(self, psi: list[ca.SX], mask: ca.SX) -> ca.SX:
        """The planned whitened information as k(k+1)/2 variables Q, with rows Q = Σ m (Tψ)(Tψ)ᵀ.

        Lifting the sum keeps the NLP sparse: each row is a sum of per-step terms, so
        its Hessian is block-diagonal over the steps; the PSD constraint then involves
        Q only (the minors of a sum over all steps would couple every step with every
        other in the Hessian).
        """
        k = self.k
        planned = super()._planned(psi, mask)
        matrix = ca.SX.zeros(k, k)
        rows = []
        for column in range(k):
            for row in range(column, k):
                matrix[row, column] = matrix[column, row] = self.aggregate[len(rows)]
                rows.append(self.aggregate[len(rows)] - planned[row, column])
        self.aggregate_rows = ca.vertcat(*rows)
        self.planned_expression = planned
        return matrix

    def values_at(self, t: int, horizon: int) -> tuple[np.ndarray, bool]:
        """Parameter values of the constraint at step t (mask repeated per output), active."""
        values, active = self.parameter_values(t, horizon)
        mask = np.repeat(values[:horizon], self.n_outputs)
        return np.concatenate([mask, values[horizon:]]), active


@dataclass
class _Sensitivities:
    """The lifted sensitivity variables of the NLP and the maps to fill them numerically."""

    variables: Any
    rows: Any
    start: Any
    columns: list[Any]
    fill: ca.Function


class InformationExtension:
    """The information terms of the NLP (passed to :class:`~mpc.process_nlp.ProcessProblem`)."""

    def __init__(self, information: ProcessInformation, model: ProcessModel) -> None:
        if type(model.symbols["x"]) is not ca.SX:
            raise InputTypeError("the information constraint needs a model built from casadi.SX")
        if model.n_algebraic:
            raise InputError("the information constraint needs an ODE model (no algebraic states)")
        self.information = information
        self.indices = information.indices(model)
        self.sigma = information.noise_of(model)
        self.constraint = ProcessInformationConstraint(information, model.n_outputs)

    def horizon(self, problem: Any) -> int:
        """N_I: the planned steps whose information counts (at most the MPC's N)."""
        given = self.information.horizon
        return problem.horizon if given is None else min(int(given), problem.horizon)

    def _stage(self, problem: Any) -> tuple[ca.Function, ca.Function]:
        """(x̃, v, u, p, S̃, V) ↦ (differentiated defects, S̃_next), and its solved form."""
        model, k = problem.model, self.indices.size
        n, n_v = model.n_states, problem.n_v
        x, v = ca.SX.sym("x", n), ca.SX.sym("v", n_v)
        u, p = ca.SX.sym("u", model.n_inputs), ca.SX.sym("p", model.n_parameters)
        sens, inner = ca.SX.sym("S", n, k), ca.SX.sym("V", n_v, k)
        defects, end = problem.interval(x, v, u, p)
        theta = (
            ca.horzcat(*[ca.jacobian(defects, p)[:, int(i)] for i in self.indices])
            if n_v
            else ca.SX(0, k)
        )
        d_x, d_v = ca.jacobian(defects, x), ca.jacobian(defects, v)
        e_theta = ca.horzcat(*[ca.jacobian(end, p)[:, int(i)] for i in self.indices])
        residual = d_x @ sens + d_v @ inner + theta
        e_x, e_v = ca.jacobian(end, x), ca.jacobian(end, v)
        following = e_x @ sens + e_v @ inner + e_theta
        stage = ca.Function("sensitivity_stage", [x, v, u, p, sens, inner], [residual, following])
        solved_inner = -ca.solve(d_v, d_x @ sens + theta) if n_v else ca.SX(0, k)
        solved = ca.Function(
            "sensitivity_fill",
            [x, v, u, p, sens],
            [solved_inner, e_x @ sens + e_v @ solved_inner + e_theta],
        )
        return stage, solved

    def _sensitivities(self, problem: Any, branch: dict[str, Any]) -> _Sensitivities:
        model, k, horizon = problem.model, self.indices.size, self.horizon(problem)
        n, n_v = model.n_states, problem.n_v
        stage, solved = self._stage(problem)
        su, sx = ca.DM(problem.scales["u"]), problem.scales["x"]
        start = ca.SX.sym("info_sensitivity", n * k)
        states = [ca.reshape(start, n, k)] + [
            ca.SX.sym(f"S_{j}", n, k) for j in range(1, horizon + 1)
        ]
        inner = [ca.SX.sym(f"V_{j}", n_v, k) for j in range(horizon)]
        rows = []
        for j in range(horizon):
            args = (branch["x"][j], branch["v"][j], su * branch["u"][j], branch["p"], states[j])
            residual, following = stage(*args, inner[j])
            rows.extend([ca.vec(residual), ca.vec(states[j + 1] - following)])
        psi = output_sensitivity(model, self.indices)
        columns = []
        for j in range(1, horizon + 1):
            # y(t+j) is measured at x_j with u_{j−1} held (the simulator's convention).
            value = psi(
                branch["physical"]["x"][j],
                su * branch["u"][j - 1],
                branch["p"],
                ca.diag(ca.DM(sx)) @ states[j],
            )
            columns.extend(
                value[row, :].T / float(self.sigma[row]) for row in range(model.n_outputs)
            )
        variables = ca.vertcat(
            *[ca.vec(item) for item in states[1:]], *[ca.vec(item) for item in inner]
        )
        return _Sensitivities(variables, ca.vertcat(*rows), start, columns, solved)

    def terms(self, problem: Any, branch: dict[str, Any], w: Any, p: Any) -> Extension:
        """The Extension: lifted sensitivities, then the constraint's slack (and factor)."""
        if problem.kind is not ca.SX:
            raise InputError(
                f"the information constraint needs an NLP built from casadi.SX (a Collocation "
                f"transcription); {problem.transcription!r} builds it from "
                f"{problem.kind.__name__}"
            )
        self.problem = problem
        lifted = self._sensitivities(problem, branch)
        k = self.indices.size
        constraint = self.constraint
        constraint.aggregate = ca.SX.sym("info_planned", k * (k + 1) // 2)
        variables = ca.vertcat(lifted.variables, constraint.aggregate)
        inputs = ca.vertcat(w, variables)
        base = ca.vertcat(p, lifted.start)
        info = constraint.build(inputs, lifted.columns, base)
        rows = ca.vertcat(lifted.rows, constraint.aggregate_rows)
        self.fill, self.n_lifted = lifted.fill, int(variables.numel())
        self.whitened_information = info.whitened_information
        mask = info.parameters[: len(lifted.columns)]
        self.planned = ca.Function(
            "planned",
            [ca.vertcat(w, lifted.variables), base, mask],
            [constraint.planned_expression],
        )
        n_rows = int(rows.numel())
        return Extension(
            variables=ca.vertcat(variables, info.variables),
            lower=np.concatenate([np.full(self.n_lifted, -np.inf), info.lower]),
            upper=np.concatenate([np.full(self.n_lifted, np.inf), info.upper]),
            parameters=ca.vertcat(lifted.start, info.parameters),
            constraints=ca.vertcat(rows, info.constraints),
            constraint_lower=np.concatenate([np.zeros(n_rows), info.constraint_lower]),
            constraint_upper=np.concatenate([np.zeros(n_rows), info.constraint_upper]),
            cost=info.cost,
        )

    def lifted_guess(self, w: np.ndarray, p: np.ndarray, start: np.ndarray) -> np.ndarray:
        """S̃_1..S̃_N, V_0..V_{N−1} consistent with the plain part ``w`` (forward recursion)."""
        problem, k = self.problem, self.indices.size
        n = problem.model.n_states
        x, u = problem.layout["x"][0], problem.layout["u"][0]
        v = problem.layout["v"][0]
        sens = start.reshape(n, k, order="F")
        states, inner = [], []
        for j in range(self.horizon(problem)):
            solved_inner, sens = self.fill(w[x[j]], w[v[j]], w[u[j]] * problem.scales["u"], p, sens)
            sens = np.asarray(sens)
            states.append(sens.ravel(order="F"))
            inner.append(np.asarray(solved_inner).ravel(order="F"))
        return np.concatenate(states + inner)


@dataclass
class InformationStep:
    """What the information constraint did at one step (merged into the ProcessStep)."""

    margin: float
    active: bool
    slack: float = np.nan
    missed: bool = False


class InformedSolver:
    """The informed NLP of a :class:`mpc.ProcessMPC`, its tracker and its bookkeeping per step.

    Built once with the controller; :meth:`begin` advances the tracker to step t and
    says whether the constraint is active, :meth:`solve` solves the informed NLP
    from the plain warm start.
    """

    def __init__(
        self, information: ProcessInformation, problem_factory: Any, cold_options: dict[str, Any]
    ) -> None:
        if not isinstance(information, ProcessInformation):
            raise InputTypeError(
                f"information must be a ProcessInformation, got {type(information).__name__}"
            )
        self.information = information
        self.extension = None
        self.problem = problem_factory(self._extension, information.solver)
        self.constraint = self.extension.constraint
        # Without multipliers to restart from (the first informed step), a small μ₀ would
        # start the barrier far from a central path: that step uses the controller's IPOPT
        # settings (``cold_options``) on the same NLP.
        self.cold = None
        if information.solver is not None and information.solver.warm_start_duals:
            self.cold = ca.nlpsol("process_mpc_informed", "ipopt", self.problem.nlp, cold_options)
        self.reset()

    def solve(self, arguments: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
        """Solve the informed NLP (cold at the first informed step); result and stats."""
        solver = self.problem.solver
        if self.cold is not None and "lam_x0" not in arguments:
            solver = self.cold
        result = solver(**arguments)
        self.keep(result)
        return result, solver.stats()

    def _extension(self, model: ProcessModel) -> InformationExtension:
        self.extension = InformationExtension(self.information, model)
        return self.extension

    def reset(self) -> None:
        """Back to step 0: no tracker, nothing collected."""
        self.t = -1
        self.constraint.tracker = None
        self._duals: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def tracker(self) -> ProcessInformationTracker | None:
        """The tracker of the window (None before its first step)."""
        return self.constraint.tracker

    def begin(self, x0: np.ndarray, p: np.ndarray, u_previous: np.ndarray) -> InformationStep:
        """Move to the next step (u_previous: the input applied at the step before)."""
        self.t += 1
        info, problem = self.information, self.problem
        if self.t < info.start:
            return InformationStep(np.nan, False)
        if self.tracker is None:
            state = x0 if info.initial_state is None else info.initial_state
            self.constraint.tracker = ProcessInformationTracker(
                problem.model,
                info,
                problem.settings.t_step,
                p=p,
                x_initial=state,
                u_initial=u_previous,
            )
        else:
            self.tracker.advance(u_previous)
        self.values, active = self.constraint.values_at(self.t, self.extension.horizon(problem))
        margin = self.constraint.margin(self.tracker.current_information())
        done = self.t == info.start + info.n_samples - 1
        return InformationStep(margin, bool(active), missed=bool(done and margin < 0))

    def arguments(self, guess: np.ndarray, base: np.ndarray, p: np.ndarray) -> dict[str, Any]:
        """The informed NLP's arguments from the plain guess and parameter vector."""
        problem, extension, constraint = self.problem, self.extension, self.constraint
        tracker = self.tracker
        start = (tracker.sensitivity / problem.scales["x"][:, None]).ravel(order="F")
        lifted = extension.lifted_guess(guess, p, start)
        parameters = np.concatenate([base, start])
        width = self.extension.horizon(problem) * problem.model.n_outputs
        planned = np.asarray(
            extension.planned(np.concatenate([guess, lifted]), parameters, self.values[:width])
        )
        k = planned.shape[0]
        aggregate = [planned[row, column] for column in range(k) for row in range(column, k)]
        inputs = np.concatenate([guess, lifted, aggregate])
        whitened = np.asarray(extension.whitened_information(inputs, parameters, self.values))
        extra = constraint.initial_variables(whitened, self.values, width)
        arguments = {
            "x0": np.concatenate([inputs, extra]),
            **self._dual_start(),
            "p": np.concatenate([parameters, self.values]),
            "lbx": problem.lbx,
            "ubx": problem.ubx,
            "lbg": problem.lbg,
            "ubg": problem.ubg,
        }
        return arguments

    def _dual_start(self) -> dict[str, np.ndarray]:
        if self._duals is None or not self.problem.settings.solver.warm_start_duals:
            return {}
        return {"lam_x0": self._duals[0], "lam_g0": self._duals[1]}

    def keep(self, result: dict[str, Any]) -> None:
        """Keep the multipliers of a finite solution (the next informed solve's dual start)."""
        lam_x, lam_g = (np.asarray(result[key]).ravel() for key in ("lam_x", "lam_g"))
        if np.all(np.isfinite(lam_x)) and np.all(np.isfinite(lam_g)):
            self._duals = (lam_x, lam_g)

    def relative_slack(self, w: np.ndarray) -> float:
        """s/(cβ) of a solution ``w`` of the informed NLP."""
        problem = self.problem
        index = problem.n_plain + self.extension.n_lifted
        width = self.extension.horizon(problem) * problem.model.n_outputs
        return self.constraint.relative_slack(float(w[index]), self.values, width)
