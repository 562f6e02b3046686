"""The NLP (10.4) of :mod:`inkjet.design` in CasADi, with its derivatives by structure.

min s over x = (ζ, t_a, s) subject to J_i(ζ, t_a) − s <= 0 for every grid model,
the slew-rate and length bounds, the parameters p = (b, f of every G_d, G_c,
y_ref, λ). The filters B/F run as one ``mapaccum`` bank; IPOPT gets the
constraint Jacobian and the exact Hessian of the Lagrangian from the filtered
Jacobian of the pulse and the adjoint filters (:func:`_constraint_jacobian`,
:func:`_lagrangian_hessian`) instead of CasADi's AD through the bank, which
cost ≈ 10× more per IPOPT iteration. :func:`_build` builds the solver once per
process and size.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from .pulse import PulseBounds, pulse_signal
from .simulator import SAMPLING_TIME_US

HORIZON_US = 100.0
"""K = 100 µs, the horizon of (10.4) (1000 samples at 10 MHz)."""
ORDER = 6
"""Order of the models G_d and G_c."""
HESSIAN = "exact"
"""IPOPT with the exact Hessian (:func:`_lagrangian_hessian`): 10–30 iterations; L-BFGS
stalls on (10.4)."""


#: Nothing public: :class:`inkjet.design.PulseDesign` builds and solves these problems.
__all__: list[str] = []


@lru_cache(maxsize=16)
def _filter_bank(n_steps: int, n_filters: int, n_columns: int = 1) -> ca.Function:
    """Filters B_j/F_j, each applied to ``n_columns`` signals, over n_steps samples at once.

    One ``mapaccum`` of a step that advances every filter (observer canonical
    form, b and f as inputs, zero initial state given by the caller): CasADi
    differentiates and evaluates one accumulated map instead of one per model.
    Inputs: the stacked states, the sample of every signal (signal c of filter j
    at j · n_columns + c), b and f (ORDER × n_filters, column-major); outputs the
    next states and the filter outputs of the sample, stacked like the signals.
    """
    width = n_filters * n_columns
    x = ca.SX.sym("x", ORDER, width)
    signal = ca.SX.sym("signal", width)
    b = ca.SX.sym("b", ORDER, n_filters)
    f = ca.SX.sym("f", ORDER, n_filters)
    b_wide = ca.horzcat(*(ca.repmat(b[:, j], 1, n_columns) for j in range(n_filters)))
    f_wide = ca.horzcat(*(ca.repmat(f[:, j], 1, n_columns) for j in range(n_filters)))
    y = x[0, :]
    shifted = ca.vertcat(x[1:, :], ca.SX.zeros(1, width))
    x_next = shifted - f_wide * ca.repmat(y, ORDER, 1) + b_wide * ca.repmat(signal.T, ORDER, 1)
    step = ca.Function(
        "filter_bank_step", [ca.vec(x), signal, ca.vec(b), ca.vec(f)], [ca.vec(x_next), y.T]
    )
    return step.mapaccum("filter_bank", n_steps, [0], [0])


@dataclass(frozen=True)
class _Symbols:
    """The symbols of (10.4): decision variables, parameters and their parts."""

    zeta: ca.MX
    delay: ca.MX
    level: ca.MX
    b: ca.MX
    f: ca.MX
    b_cross: ca.MX
    f_cross: ca.MX
    reference: ca.MX
    weight: ca.MX

    @classmethod
    def make(cls, n_models: int, n_steps: int) -> _Symbols:
        """Fresh symbols for ``n_models`` grid models and a y_ref of ``n_steps`` samples."""
        return cls(
            ca.MX.sym("zeta", 9),
            ca.MX.sym("delay"),
            ca.MX.sym("s"),
            ca.MX.sym("b", ORDER, n_models),
            ca.MX.sym("f", ORDER, n_models),
            ca.MX.sym("b_cross", ORDER),
            ca.MX.sym("f_cross", ORDER),
            ca.MX.sym("reference", n_steps),
            ca.MX.sym("weight"),
        )

    @property
    def parameters(self) -> ca.MX:
        """The NLP's parameter vector (the layout of :meth:`PulseDesign._parameters`)."""
        return ca.vertcat(
            ca.vec(self.b), ca.vec(self.f), self.b_cross, self.f_cross, self.reference, self.weight
        )

    def filtered(self, direct: ca.MX, delayed: ca.MX) -> ca.MX:
        """Rows: every G_d of the grid applied to ``direct``, then G_c applied to ``delayed``.

        ``direct`` and ``delayed`` hold one signal per column (n_steps rows each).
        """
        n_models = self.b.shape[1]
        return self.filtered_each(ca.vertcat(ca.repmat(direct.T, n_models, 1), delayed.T))

    def filtered_each(self, signals: ca.MX) -> ca.MX:
        """Rows j · m … j · m + m − 1: G_d of grid model j (G_c last) applied to those rows.

        ``signals`` has m rows per filter and n_steps columns.
        """
        n_models = self.b.shape[1]
        n_columns = signals.shape[0] // (n_models + 1)
        bank = _filter_bank(self.reference.numel(), n_models + 1, n_columns)
        return bank(
            ca.DM.zeros(ORDER * (n_models + 1) * n_columns),
            signals,
            ca.vec(ca.horzcat(self.b, self.b_cross)),
            ca.vec(ca.horzcat(self.f, self.f_cross)),
        )[1]


def _costs_expression(symbols: _Symbols) -> ca.MX:
    """J_i of (10.4) for every grid model, normalised by ‖y_ref‖²."""
    n_models, reference = symbols.b.shape[1], symbols.reference
    time = ca.DM(SAMPLING_TIME_US * np.arange(reference.numel()))
    u = pulse_signal(symbols.zeta, time)
    u_delayed = pulse_signal(symbols.zeta, time, symbols.delay)
    outputs = symbols.filtered(u, u_delayed)
    cross = 2 * outputs[n_models, :].T
    scale = ca.sumsqr(reference)
    costs = []
    for i in range(n_models):
        direct = outputs[i, :].T
        j_siso = ca.sumsqr(reference - direct)
        j_wc = ca.sumsqr(reference - direct - cross)
        costs.append((j_siso + symbols.weight * j_wc) / scale)
    return ca.vertcat(*costs)


def _reversed(signal: ca.MX) -> ca.MX:
    return signal[list(range(signal.numel() - 1, -1, -1))]


@dataclass(frozen=True)
class _Sensitivities:
    """Residuals of (10.4) and their Jacobians over (ζ, t_a), as MX expressions.

    ``errors[i]`` is e_i = y_ref − G_i u(ζ), ``errors_wc[i]`` e'_i = e_i − 2 G_c u(ζ, t_a),
    ``direct_jacobians[i]`` D_i = G_i ∂u/∂(ζ, t_a) and ``cross_jacobian`` C = 2 G_c ∂u_d/∂(ζ, t_a)
    (n_steps × 10 each); ``u`` and ``u_delayed`` the pulse and its delayed copy.
    """

    variables: ca.MX
    u: ca.MX
    u_delayed: ca.MX
    errors: list[ca.MX]
    errors_wc: list[ca.MX]
    direct_jacobians: list[ca.MX]
    cross_jacobian: ca.MX

    @classmethod
    def of(cls, symbols: _Symbols) -> _Sensitivities:
        """One pass of the filter bank over the pulse and its Jacobian columns."""
        n_models, reference = symbols.b.shape[1], symbols.reference
        time = ca.DM(SAMPLING_TIME_US * np.arange(reference.numel()))
        variables = ca.vertcat(symbols.zeta, symbols.delay)
        u = pulse_signal(symbols.zeta, time)
        u_delayed = pulse_signal(symbols.zeta, time, symbols.delay)
        outputs = symbols.filtered(
            ca.horzcat(u, ca.jacobian(u, variables)),
            ca.horzcat(u_delayed, ca.jacobian(u_delayed, variables)),
        )
        width = variables.numel() + 1
        cross = 2 * outputs[n_models * width, :].T
        errors = [reference - outputs[i * width, :].T for i in range(n_models)]
        return cls(
            variables,
            u,
            u_delayed,
            errors,
            [error - cross for error in errors],
            [outputs[i * width + 1 : (i + 1) * width, :].T for i in range(n_models)],
            2 * outputs[n_models * width + 1 :, :].T,
        )


def _cost_gradients(symbols: _Symbols, sensitivities: _Sensitivities) -> ca.MX:
    """Rows ∇J_iᵀ over (ζ, t_a): −2 (D_iᵀ e_i + λ (D_i + C)ᵀ e'_i) / ‖y_ref‖²."""
    rows = []
    for error, error_wc, direct in zip(
        sensitivities.errors,
        sensitivities.errors_wc,
        sensitivities.direct_jacobians,
        strict=True,
    ):
        both = direct + sensitivities.cross_jacobian
        rows.append((ca.mtimes(direct.T, error) + symbols.weight * ca.mtimes(both.T, error_wc)).T)
    return -2 * ca.vertcat(*rows) / ca.sumsqr(symbols.reference)


def _hessian_of_costs(
    symbols: _Symbols, sensitivities: _Sensitivities, multipliers: ca.MX
) -> ca.MX:
    """Σ_i λ_i ∇²J_i over (ζ, t_a): the exact Hessian of (10.4)'s Lagrangian, by its structure.

    With y_i = G_i u(ζ), c = 2 G_c u(ζ, t_a), e_i = y_ref − y_i, e'_i = e_i − c and
    D_i, C the Jacobians of y_i and c (the filters applied to the pulse's
    Jacobian columns), J_i ‖y_ref‖² = ‖e_i‖² + λ ‖e'_i‖² has the Hessian

        2 [D_iᵀD_i + λ (D_i + C)ᵀ(D_i + C) − Σ_t (G_iᵀ(e_i + λ e'_i))_t ∇²u_t
           − 2λ Σ_t (G_cᵀ e'_i)_t ∇²u_d,t],

    G_iᵀ the adjoint filter (the filter run backwards in time, G_i being lower
    triangular Toeplitz). It equals CasADi's own forward-over-reverse Hessian
    (tests/inkjet/test_shortcuts.py checks both) at a small fraction of its cost:
    AD through the filters' ``mapaccum`` is what made each IPOPT iteration slow.
    """
    n_models, reference, weight = symbols.b.shape[1], symbols.reference, symbols.weight
    gauss_newton, adjoint_inputs, weighted_cross = 0, [], 0
    for i in range(n_models):
        direct = sensitivities.direct_jacobians[i]
        error, error_wc = sensitivities.errors[i], sensitivities.errors_wc[i]
        both = direct + sensitivities.cross_jacobian
        gauss_newton += multipliers[i] * (
            ca.mtimes(direct.T, direct) + weight * ca.mtimes(both.T, both)
        )
        adjoint_inputs.append(_reversed(multipliers[i] * (error + weight * error_wc)))
        weighted_cross += multipliers[i] * error_wc
    adjoint_inputs.append(_reversed(weighted_cross))
    # The adjoints: every filter run on its time-reversed signal, reversed back.
    adjoints = symbols.filtered_each(ca.horzcat(*adjoint_inputs).T)
    alpha = sum(_reversed(adjoints[i, :].T) for i in range(n_models))
    beta = 2 * weight * _reversed(adjoints[n_models, :].T)
    a, c = ca.MX.sym("a", reference.numel()), ca.MX.sym("c", reference.numel())
    variables = sensitivities.variables
    curvature = ca.Function(
        "pulse_curvature",
        [symbols.zeta, symbols.delay, a, c],
        [ca.hessian(ca.dot(a, sensitivities.u) + ca.dot(c, sensitivities.u_delayed), variables)[0]],
    )
    second_order = curvature(symbols.zeta, symbols.delay, alpha, beta)
    return 2 * (gauss_newton - second_order) / ca.sumsqr(reference)


@dataclass(frozen=True)
class _Problem:
    """The built NLP (10.4): IPOPT, the cost function and the constraint bounds."""

    solver: ca.Function
    costs: ca.Function
    lbg: np.ndarray
    ubg: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray


def _nlp(n_models: int, bounds: PulseBounds) -> tuple[_Symbols, dict[str, ca.MX], ca.MX]:
    """The symbols, the NLP dict and the vector of costs of (10.4)."""
    symbols = _Symbols.make(n_models, round(HORIZON_US / SAMPLING_TIME_US))
    zeta, level = symbols.zeta, symbols.level
    costs = _costs_expression(symbols)
    nlp = {
        "x": ca.vertcat(zeta, symbols.delay, level),
        "f": level,
        "g": ca.vertcat(costs - level, _linear_constraints(zeta, bounds)),
        "p": symbols.parameters,
    }
    return symbols, nlp, costs


def _linear_constraints(zeta: ca.MX, bounds: PulseBounds) -> ca.MX:
    """The slew rates (± V over each flank, <= 0) and the pulse length (<= max_length)."""
    slew = []
    for time_index, volt_index in ((0, 3), (2, 3), (5, 8), (7, 8)):
        rate_limit = bounds.max_slew_rate * zeta[time_index]
        slew += [zeta[volt_index] - rate_limit, -zeta[volt_index] - rate_limit]
    length = zeta[0] + zeta[1] + zeta[2] + zeta[4] + zeta[5] + zeta[6] + zeta[7]
    return ca.vertcat(*slew, length)


def _lagrangian_hessian(symbols: _Symbols, nlp: dict[str, ca.MX]) -> ca.Function:
    """IPOPT's ``hess_lag``: the upper triangle of the Lagrangian's Hessian over x.

    The objective s and the slew and length constraints are linear in x; only
    the costs J_i (the first n_models constraints) have curvature.
    """
    n_models = symbols.b.shape[1]
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", nlp["g"].numel())
    block = _hessian_of_costs(symbols, _Sensitivities.of(symbols), lam_g[:n_models])
    hessian = ca.diagcat(block, ca.MX(1, 1))
    return ca.Function(
        "nlp_hess_l",
        [nlp["x"], nlp["p"], lam_f, lam_g],
        [ca.triu(hessian)],
        ["x", "p", "lam_f", "lam_g"],
        ["triu_hess_gamma_x_x"],
    )


def _constraint_jacobian(
    symbols: _Symbols, nlp: dict[str, ca.MX], bounds: PulseBounds
) -> ca.Function:
    """IPOPT's ``jac_g``: g and its Jacobian, the cost rows from :func:`_cost_gradients`.

    g's cost rows J_i − s are evaluated from the same filter pass; the slew and
    length rows are linear and CasADi differentiates them (built apart from g:
    differentiating a slice of g would differentiate the costs too).
    """
    n_models = symbols.b.shape[1]
    sensitivities = _Sensitivities.of(symbols)
    scale = ca.sumsqr(symbols.reference)
    costs = ca.vertcat(
        *(
            (ca.sumsqr(error) + symbols.weight * ca.sumsqr(error_wc)) / scale
            for error, error_wc in zip(sensitivities.errors, sensitivities.errors_wc, strict=True)
        )
    )
    linear = _linear_constraints(symbols.zeta, bounds)
    g = ca.vertcat(costs - symbols.level, linear)
    jacobian = ca.vertcat(
        ca.horzcat(_cost_gradients(symbols, sensitivities), -ca.DM.ones(n_models, 1)),
        ca.jacobian(linear, nlp["x"]),
    )
    return ca.Function(
        "nlp_jac_g", [nlp["x"], nlp["p"]], [g, jacobian], ["x", "p"], ["g", "jac_g_x"]
    )


@lru_cache(maxsize=8)
def _build(n_models: int, bounds: PulseBounds, max_iterations: int) -> _Problem:
    """The NLP (10.4), built once per process for each (n_models, bounds, max_iterations).

    Building it costs seconds; every later :class:`PulseDesign` of the same
    size re-solves it with new numbers. The exact Hessian and the constraint
    Jacobian are :func:`_lagrangian_hessian` and :func:`_constraint_jacobian`.
    """
    symbols, nlp, costs = _nlp(n_models, bounds)
    options = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.sb": "yes",
        "ipopt.hessian_approximation": HESSIAN,
        "ipopt.max_iter": int(max_iterations),
        "ipopt.tol": 1e-8,
        "hess_lag": _lagrangian_hessian(symbols, nlp),
        "jac_g": _constraint_jacobian(symbols, nlp, bounds),
    }
    n_g = nlp["g"].numel()
    ubg = np.zeros(n_g)
    ubg[-1] = bounds.max_length
    return _Problem(
        solver=ca.nlpsol("pulse_design", "ipopt", nlp, options),
        costs=ca.Function("costs", [symbols.zeta, symbols.delay, nlp["p"]], [costs]),
        lbg=-np.inf * np.ones(n_g),
        ubg=ubg,
        lbx=np.concatenate([bounds.lower, [0.0, 0.0]]),
        ubx=np.concatenate([bounds.upper, [bounds.max_delay, np.inf]]),
    )
