"""The sparse NLP of :class:`mpc.ProcessMPC`, built once and re-solved with new numbers.

Decision variables (scaled by σ_x, σ_z, σ_u, in this order): the node states
x̃_0..x̃_N, the node algebraic states z̃_0..z̃_N, the transcription's variables
v_0..v_{N−1}, the inputs ũ_0..ũ_{N−1} and the slacks ε ≥ 0 of the soft
constraints. Parameters of the NLP (numbers given at each solve): x(t), u(t−1),
the model parameters p and the references y_ref, x_ref, u_ref. The problem is
stated in :mod:`mpc.process_settings`; z̃_N and the terminal output use u_{N−1}.

The dynamics, costs and constraints are built per *branch* (one model parameter
vector with its own states, transcription variables and inputs); the nominal
problem is the single branch of weight 1. The multi-stage (scenario-tree)
problem has S branches, one per parameter scenario p_s: the NLP parameter p is
then the S × n_p block of the scenarios (row by row) followed by their weights
w_s, the cost is Σ_s w_s J_s (the soft-constraint penalties are added unweighted,
per branch, as do-mpc does, so the L1 penalty stays exact in every branch), every
branch carries all constraints, and the inputs u_0..u_{R−1} of the robust
horizon R are one set of variables shared by the branches (non-anticipativity:
the scenario is revealed after R steps). Decision vector of S branches: the
states of branch 1, 2, .., S, likewise the algebraic states and transcription
variables, then the R shared inputs, the N − R inputs of each branch, the slacks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .process_model import ProcessModel
from .process_settings import ProcessConstraints, ProcessMPCSettings, fit_vector
from .transcription import Transcription

__all__ = ["CostTerms", "ProcessProblem"]


@dataclass
class CostTerms:
    """The fitted cost of a :class:`ProcessProblem` (matrices and optional Functions)."""

    outputs: np.ndarray
    terminal: np.ndarray
    inputs: np.ndarray
    rates: np.ndarray
    stage: ca.Function | None = None
    terminal_function: ca.Function | None = None


@dataclass
class _Soft:
    """Soft rows collected while building: expression, bounds, ρ₁, ρ₂."""

    rows: list[Any] = field(default_factory=list)
    lower: list[np.ndarray] = field(default_factory=list)
    upper: list[np.ndarray] = field(default_factory=list)
    linear: list[np.ndarray] = field(default_factory=list)
    quadratic: list[np.ndarray] = field(default_factory=list)

    def add(self, expression: Any, bounds: tuple[np.ndarray, np.ndarray], rho: tuple[float, float]):
        lower, upper = bounds
        keep = np.isfinite(lower) | np.isfinite(upper)
        for index in np.flatnonzero(keep):
            self.rows.append(expression[int(index)])
            self.lower.append(np.array([lower[index]]))
            self.upper.append(np.array([upper[index]]))
            self.linear.append(np.array([rho[0]]))
            self.quadratic.append(np.array([rho[1]]))

    @property
    def size(self) -> int:
        return len(self.rows)


def _constraint_bounds(rows: list[Any], lower: list[Any], upper: list[Any]):
    if not rows:
        return [], np.zeros(0), np.zeros(0)
    return rows, np.concatenate(lower), np.concatenate(upper)


class ProcessProblem:
    """The NLP, its solver and the maps between its vectors and the plan.

    Parameters
    ----------
    model : ProcessModel
    transcription : Transcription
    settings : ProcessMPCSettings
    costs : CostTerms
    constraints : ProcessConstraints
    path, terminal : list of (casadi.Function, lower, upper, soft, ρ₁, ρ₂)
        The general constraints as Functions of (x, z, u, p).
    n_scenarios : int
        S, the branches (1: the nominal problem).
    robust_horizon : int
        R, 1 ≤ R ≤ N: the first R inputs are shared by the branches (S > 1 only).
    """

    def __init__(
        self,
        model: ProcessModel,
        transcription: Transcription,
        settings: ProcessMPCSettings,
        costs: CostTerms,
        constraints: ProcessConstraints,
        *,
        path: list[tuple[Any, ...]],
        terminal: list[tuple[Any, ...]],
        n_scenarios: int = 1,
        robust_horizon: int = 1,
    ) -> None:
        self.model, self.transcription, self.settings = model, transcription, settings
        self.n_scenarios, self.robust_horizon = n_scenarios, robust_horizon
        self.costs, self.constraints = costs, constraints
        self.path, self.terminal = path, terminal
        sizes = model.sizes
        self.horizon = settings.horizon
        self.scales = {
            "x": fit_vector(settings.state_scale, sizes["x"], "state_scale", 1.0),
            "z": fit_vector(settings.algebraic_scale, sizes["z"], "algebraic_scale", 1.0),
            "u": fit_vector(settings.input_scale, sizes["u"], "input_scale", 1.0),
        }
        self.n_v = transcription.n_variables(model)
        self.kind = transcription.symbol_kind(model)
        self.interval = transcription.interval(model, settings.t_step, self.scales)
        self._build()

    # -- symbols ------------------------------------------------------------------------
    def _parameters(self) -> dict[str, Any]:
        s, kind = self.model.sizes, self.kind
        return {
            "x0": kind.sym("x0", s["x"]),
            "u_prev": kind.sym("u_prev", s["u"]),
            "p": kind.sym("p", self.n_scenarios * s["p"]),
            "y_ref": kind.sym("y_ref", s["y"]),
            "x_ref": kind.sym("x_ref", s["x"]),
            "u_ref": kind.sym("u_ref", s["u"]),
        } | ({"weights": kind.sym("weights", self.n_scenarios)} if self.n_scenarios > 1 else {})

    def _branch(
        self, parameters: dict[str, Any], p: Any = None, shared: list[Any] = ()
    ) -> dict[str, Any]:
        """Variables, dynamics, cost and constraints of one branch (one parameter vector).

        ``p`` is the branch's parameter vector (default the NLP's p), ``shared`` its first
        inputs u_0.. taken from the other branches (non-anticipativity).
        """
        s, kind, n_steps = self.model.sizes, self.kind, self.horizon
        x = [kind.sym(f"x_{k}", s["x"]) for k in range(n_steps + 1)]
        z = [kind.sym(f"z_{k}", s["z"]) for k in range(n_steps + 1)]
        v = [kind.sym(f"v_{k}", self.n_v) for k in range(n_steps)]
        u = list(shared) + [kind.sym(f"u_{k}", s["u"]) for k in range(len(shared), n_steps)]
        sx, sz, su = (ca.DM(self.scales[key]) for key in ("x", "z", "u"))
        p = parameters["p"] if p is None else p
        rows = [x[0] - parameters["x0"] / sx]
        for k in range(n_steps):
            defects, end = self.interval(x[k], v[k], su * u[k], p)
            rows.extend([defects, x[k + 1] - end])
        algebraic = self.model.functions["algebraic"]
        physical = {
            "x": [sx * item for item in x],
            "z": [sz * item for item in z],
            "u": [su * item for item in u] + [su * u[-1]],
        }
        if s["z"]:
            rows.extend(
                algebraic(physical["x"][k], physical["z"][k], physical["u"][k], p)
                for k in range(n_steps + 1)
            )
        return {
            "x": x,
            "z": z,
            "v": v,
            "u": u,
            "physical": physical,
            "equalities": ca.vertcat(*rows),
            "p": p,
        }

    # -- cost ---------------------------------------------------------------------------
    def _cost(self, branch: dict[str, Any], parameters: dict[str, Any]) -> Any:
        c, output = self.costs, self.model.functions["output"]
        phys, p = branch["physical"], branch["p"]
        cost = 0
        previous = parameters["u_prev"]
        for k in range(self.horizon):
            xk, zk, uk = phys["x"][k], phys["z"][k], phys["u"][k]
            error = output(xk, zk, uk, p) - parameters["y_ref"]
            if np.any(c.outputs):
                cost += ca.bilin(ca.DM(c.outputs), error, error)
            if np.any(c.inputs):
                du = uk - parameters["u_ref"]
                cost += ca.bilin(ca.DM(c.inputs), du, du)
            if np.any(c.rates):
                rate = uk - previous
                cost += ca.bilin(ca.DM(c.rates), rate, rate)
            if c.stage is not None:
                cost += c.stage(xk, zk, uk, p)
            previous = uk
        xn, zn, un = phys["x"][-1], phys["z"][-1], phys["u"][-1]
        if np.any(c.terminal):
            error = xn - parameters["x_ref"]
            cost += ca.bilin(ca.DM(c.terminal), error, error)
        if c.terminal_function is not None:
            cost += c.terminal_function(xn, zn, un, p)
        return cost

    # -- inequality rows ------------------------------------------------------------------
    def _inequalities(self, branch: dict[str, Any], parameters: dict[str, Any], soft: _Soft):
        """Hard rows (rate bounds, output bounds, general constraints) and the soft rows."""
        model, con, phys, p = self.model, self.constraints, branch["physical"], branch["p"]
        output = model.functions["output"]
        rows, lower, upper = [], [], []
        n_steps = self.horizon
        if con.rates is not None:
            bounds = con.rates.vectors(model.n_inputs, "constraints.rates")
            previous = parameters["u_prev"]
            for k in range(n_steps):
                rows.append(phys["u"][k] - previous)
                lower.append(bounds[0])
                upper.append(bounds[1])
                previous = phys["u"][k]
        outputs = [
            output(phys["x"][k], phys["z"][k], phys["u"][k], p) for k in range(1, n_steps + 1)
        ]
        if con.outputs is not None:
            bounds = con.outputs.vectors(model.n_outputs, "constraints.outputs")
            for y in outputs:
                rows.append(y)
                lower.append(bounds[0])
                upper.append(bounds[1])
        rho = (con.soft_penalty, con.soft_quadratic)
        if con.soft_outputs is not None:
            bounds = con.soft_outputs.vectors(model.n_outputs, "constraints.soft_outputs")
            for y in outputs:
                soft.add(y, bounds, rho)
        if con.soft_states is not None:
            bounds = con.soft_states.vectors(model.n_states, "constraints.soft_states")
            for k in range(1, n_steps + 1):
                soft.add(phys["x"][k], bounds, rho)
        stages = [(k, self.path) for k in range(n_steps)] + [(n_steps, self.terminal)]
        for k, items in stages:
            for function, low, up, is_soft, rho_1, rho_2 in items:
                value = function(phys["x"][k], phys["z"][k], phys["u"][k], p)
                if is_soft:
                    soft.add(value, (low, up), (rho_1, rho_2))
                else:
                    rows.append(value)
                    lower.append(low)
                    upper.append(up)
        return _constraint_bounds(rows, lower, upper)

    def _soft_rows(self, soft: _Soft) -> tuple[Any, list[Any], np.ndarray, np.ndarray, Any]:
        """Slack ε per soft row: g + ε ≥ lower, g − ε ≤ upper; the penalty Σ ρ₁ε + ρ₂ε²."""
        slack = self.kind.sym("slack", soft.size)
        rows, lower, upper = [], [], []
        for index, row in enumerate(soft.rows):
            if np.isfinite(soft.lower[index][0]):
                rows.append(row + slack[index])
                lower.append(soft.lower[index])
                upper.append(np.array([np.inf]))
            if np.isfinite(soft.upper[index][0]):
                rows.append(row - slack[index])
                lower.append(np.array([-np.inf]))
                upper.append(soft.upper[index])
        penalty = reported = 0
        if soft.size:
            linear = ca.DM(np.concatenate(soft.linear))
            quadratic = ca.DM(np.concatenate(soft.quadratic))
            penalty = ca.dot(linear, slack) + ca.dot(quadratic, slack**2)
            # IPOPT may end a hair below ε ≥ 0 (its bound relaxation): report ε⁺.
            positive = ca.fmax(slack, 0)
            reported = ca.dot(linear, positive) + ca.dot(quadratic, positive**2)
        rows, lower, upper = _constraint_bounds(rows, lower, upper)
        self._reported = reported if soft.size else 0
        return slack, rows, lower, upper, penalty

    # -- assembly -------------------------------------------------------------------------
    def _branches(self, parameters: dict[str, Any]) -> list[dict[str, Any]]:
        """One branch per scenario; the first R inputs shared (the first branch's symbols)."""
        n_p, n_s = self.model.sizes["p"], self.n_scenarios
        if n_s == 1:
            return [self._branch(parameters)]
        p = parameters["p"]
        first = self._branch(parameters, p[0:n_p])
        shared = first["u"][: self.robust_horizon]
        return [first] + [
            self._branch(parameters, p[index * n_p : (index + 1) * n_p], shared)
            for index in range(1, n_s)
        ]

    def _decision_blocks(self, branches: list[dict[str, Any]], slack: Any) -> list[list[Any]]:
        """States, algebraic, inner variables, inputs (shared first) and slacks, in w's order."""
        inputs = list(branches[0]["u"])
        for branch in branches[1:]:
            inputs.extend(branch["u"][self.robust_horizon :])
        return [
            [item for branch in branches for item in branch["x"]],
            [item for branch in branches for item in branch["z"]],
            [item for branch in branches for item in branch["v"]],
            inputs,
            [slack],
        ]

    def _build(self) -> None:
        parameters = self._parameters()
        branches = self._branches(parameters)
        soft = _Soft()
        hard = [self._inequalities(branch, parameters, soft) for branch in branches]
        hard_rows = [row for rows, _, _ in hard for row in rows]
        hard_lower = np.concatenate([item[1] for item in hard])
        hard_upper = np.concatenate([item[2] for item in hard])
        slack, soft_rows, soft_lower, soft_upper, penalty = self._soft_rows(soft)
        blocks = self._decision_blocks(branches, slack)
        self.block_sizes = [int(sum(item.numel() for item in block)) for block in blocks]
        w = ca.vertcat(*[ca.vertcat(*block) for block in blocks if block])
        equalities = ca.vertcat(*[branch["equalities"] for branch in branches])
        g = ca.vertcat(equalities, *hard_rows, *soft_rows)
        n_eq = int(equalities.numel())
        self.lbg = np.concatenate([np.zeros(n_eq), hard_lower, soft_lower])
        self.ubg = np.concatenate([np.zeros(n_eq), hard_upper, soft_upper])
        p_vector = ca.vertcat(*parameters.values())
        self.parameter_sizes = {key: int(item.numel()) for key, item in parameters.items()}
        if len(branches) == 1:
            cost = self._cost(branches[0], parameters) + penalty
        else:
            weights = parameters["weights"]
            cost = penalty
            for index, branch in enumerate(branches):
                cost += weights[index] * self._cost(branch, parameters)
        nlp = {"x": w, "p": p_vector, "f": cost, "g": g}
        self.solver = ca.nlpsol("process_mpc", "ipopt", nlp, self.settings.solver.options())
        reported, max_slack = (
            (self._reported, ca.mmax(ca.fmax(slack, 0))) if soft.size else (0, self.kind(0))
        )
        self.penalty_function = ca.Function("penalty", [w], [reported, max_slack])
        self.n_w, self.n_g, self.n_soft = int(w.numel()), int(g.numel()), soft.size
        self._layout()
        self._variable_bounds()

    def _layout(self) -> None:
        """``layout[key]``: indices into w, shape (S, stages, width), of x, z, v and u."""
        sizes, n_s, n_steps = self.model.sizes, self.n_scenarios, self.horizon
        offsets = np.concatenate([[0], np.cumsum(self.block_sizes)])
        layout = {}
        for block, (key, width, stages) in enumerate(
            (
                ("x", sizes["x"], n_steps + 1),
                ("z", sizes["z"], n_steps + 1),
                ("v", self.n_v, n_steps),
            )
        ):
            layout[key] = offsets[block] + np.arange(n_s * stages * width).reshape(
                n_s, stages, width
            )
        width = sizes["u"]
        shared = self.robust_horizon if n_s > 1 else n_steps
        rows = np.empty((n_s, n_steps), dtype=int)
        rows[:, :shared] = np.arange(shared)
        rest = n_steps - shared
        rows[:, shared:] = shared + np.arange(n_s * rest).reshape(n_s, rest)
        layout["u"] = offsets[3] + rows[:, :, None] * width + np.arange(width)
        self.layout, self.offsets = layout, offsets

    def _variable_bounds(self) -> None:
        """lbx/ubx: state, algebraic, inner and input bounds (scaled), every branch; ε ≥ 0."""
        model, con, layout = self.model, self.constraints, self.layout
        lower, upper = np.full(self.n_w, -np.inf), np.full(self.n_w, np.inf)
        sizes, offsets = model.sizes, self.offsets
        inner_x, inner_z = self.transcription.inner_indices(model)
        if con.states is not None:
            low, up = con.states.vectors(sizes["x"], "constraints.states")
            lower[layout["x"][:, 1:]] = low / self.scales["x"]
            upper[layout["x"][:, 1:]] = up / self.scales["x"]
            if self.settings.bound_collocation_points and inner_x.size:
                lower[layout["v"][:, :, inner_x]] = low / self.scales["x"]
                upper[layout["v"][:, :, inner_x]] = up / self.scales["x"]
        if con.algebraic is not None and sizes["z"]:
            low, up = con.algebraic.vectors(sizes["z"], "constraints.algebraic")
            lower[layout["z"]] = low / self.scales["z"]
            upper[layout["z"]] = up / self.scales["z"]
            if inner_z.size:
                lower[layout["v"][:, :, inner_z]] = low / self.scales["z"]
                upper[layout["v"][:, :, inner_z]] = up / self.scales["z"]
        if con.inputs is not None:
            low, up = con.inputs.vectors(sizes["u"], "constraints.inputs")
            lower[layout["u"]] = low / self.scales["u"]
            upper[layout["u"]] = up / self.scales["u"]
        lower[offsets[4] : offsets[5]] = 0.0
        self.lbx, self.ubx = lower, upper

    # -- numbers in and out ---------------------------------------------------------------
    def parameter_vector(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """The NLP's p from the named parts (x0, u_prev, p, y_ref, x_ref, u_ref)."""
        return np.concatenate([values[key] for key in self.parameter_sizes])

    def initial_guess(self, x0: np.ndarray, u: np.ndarray, z0: np.ndarray) -> np.ndarray:
        """Every node and inner state at x(t), every input at ``u``, algebraic at ``z0``."""
        n_steps, n_s = self.horizon, self.n_scenarios
        x_scaled = x0 / self.scales["x"]
        z_scaled = z0 / self.scales["z"]
        inner = self.transcription.initial_variables(self.model, x_scaled, z_scaled)
        n_u = self.block_sizes[3] // max(self.model.sizes["u"], 1) if self.model.sizes["u"] else 0
        return np.concatenate(
            [
                np.tile(x_scaled, n_s * (n_steps + 1)),
                np.tile(z_scaled, n_s * (n_steps + 1)),
                np.tile(inner, n_s * n_steps),
                np.tile(u / self.scales["u"], n_u),
                np.zeros(self.block_sizes[4]),
            ]
        )

    def shifted(self, w: np.ndarray) -> np.ndarray:
        """``w`` moved one step ahead in every branch (the last step repeated); slacks kept."""
        moved = w.copy()
        for key in ("x", "z", "v", "u"):
            index = self.layout[key]
            if index.size and index.shape[1] > 1:
                moved[index[:, :-1]] = w[index[:, 1:]]
        return moved

    def plan(self, w: np.ndarray, branch: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Physical states (N + 1, n) and inputs (N, m) of ``w`` in one branch."""
        states = w[self.layout["x"][branch]] * self.scales["x"]
        inputs = w[self.layout["u"][branch]] * self.scales["u"]
        return states, inputs
