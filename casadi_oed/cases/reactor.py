"""The reactor kinetics example of Pyomo.DoE (Wang and Dowling, AIChE J. 68(12):e17813, 2022).

A → B → C in a batch reactor at temperature T(t):

    dCA/dt = −k1 CA,   dCB/dt = k1 CA − k2 CB,   dCC/dt = k2 CB,
    k_i = A_i exp(−1000 E_i / (R T)),   R = 8.314 J/(mol K),

θ = (log A1, log A2, log E1, log E2) — Pyomo.DoE's "scaled" information
(sensitivities times the nominal values) is the information in these
log-parameters. CA, CB and CC are measured at t = 0, 0.125, …, 1 h with a
standard deviation of 0.01 M; the design variables are CA(0) ∈ [1, 5] M and
the temperature, piecewise constant on the eight control intervals, in
[300, 700] K. Pyomo's example starts from CA(0) = 5 M, T = 500 K on the first
interval and 300 K after. (Pyomo's example holds T at a control point's value
on the interval that ends there in its collocation, so its rates on each
element's last collocation point use the next interval's temperature: its
asserted informations differ from the exact integration's.)
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..nonlinear import (
    BatchExperiment,
    DesignSpace,
    IntegratorSettings,
    ODEModel,
    ODEOptions,
    PiecewiseConstant,
)

__all__ = ["GAS_CONSTANT", "ReactorCase", "reactor_kinetics", "reference_information"]

#: R in J/(mol K), as in Pyomo.DoE's example (E in kJ/mol, hence the factor 1000).
GAS_CONSTANT = 8.314


@dataclass(frozen=True)
class ReactorCase:
    """The reactor model, Pyomo.DoE's starting experiment and its design space.

    Attributes
    ----------
    model : ODEModel
    template : BatchExperiment
        Pyomo's start: T = 500 K then 300 K, all nine sampling times.
    space : DesignSpace
        CA(0) ∈ [1, 5] M and the eight temperatures in [300, 700] K.
    nominal : dict of str to float
        A1, A2, E1, E2 of the example.
    """

    model: ODEModel
    template: BatchExperiment
    space: DesignSpace
    nominal: dict[str, float]


def _rhs(x, u, p):
    import casadi as ca

    k1 = p[0] * ca.exp(-1000.0 * p[2] / (GAS_CONSTANT * u[0]))
    k2 = p[1] * ca.exp(-1000.0 * p[3] / (GAS_CONSTANT * u[0]))
    return [-k1 * x[0], k1 * x[0] - k2 * x[1], k2 * x[1]]


def reactor_kinetics(
    *, initial_concentration: float = 5.0, settings: IntegratorSettings | None = None
) -> ReactorCase:
    """Pyomo.DoE's reactor kinetics example as an :class:`ODEModel` with its design space.

    Parameters
    ----------
    initial_concentration : float
        CA(0) of the model's default initial state (M).
    settings : IntegratorSettings, optional
        The model's integrator (default tolerances 1e-9).
    """
    nominal = {"A1": 84.79, "A2": 371.72, "E1": 7.78, "E2": 15.05}
    model = ODEModel(
        _rhs,
        lambda x, u, p: [x[0], x[1], x[2]],
        [initial_concentration, 0.0, 0.0],
        states=["CA", "CB", "CC"],
        inputs=["T"],
        parameters=list(nominal),
        outputs=["CA", "CB", "CC"],
        nominal=nominal,
        log_parameters=list(nominal),
        settings=settings,
        options=ODEOptions(
            state_scale=[5.0, 5.0, 5.0], input_bounds=(300.0, 700.0), name="reactor"
        ),
    )
    edges = np.linspace(0.0, 1.0, 9)
    profile = PiecewiseConstant(edges, [500.0] + [300.0] * 7)
    template = BatchExperiment(profile, edges, noise_variance=1e-4)
    space = DesignSpace(initial_states={"CA": (1.0, 5.0)})
    return ReactorCase(model, template, space, nominal)


def reference_information(
    temperatures: Any,
    initial_concentration: float,
    *,
    edges: Any = None,
    times: Any = None,
    noise_variance: float = 1e-4,
    tolerance: float = 1e-10,
) -> np.ndarray:
    """The reactor's information in (log A1, log A2, log E1, log E2), independently of CasADi.

    scipy's Radau integrates the states and their sensitivity equations
    (written out by hand) hold by hold with relative tolerance ``tolerance``.

    Parameters
    ----------
    temperatures : array_like
        T on each hold (K).
    initial_concentration : float
        CA(0) (M); CB(0) = CC(0) = 0.
    edges : array_like, optional
        Hold edges (default: nine points 0 … 1).
    times : array_like, optional
        Sampling times (default: the edges).
    noise_variance : float
        σ² of every measured concentration.
    tolerance : float
        Radau's rtol (atol is 1e-3 of it); at 1e-10 det M agrees with the
        1e-12 integration to 2e-13.
    """
    from scipy.integrate import solve_ivp

    edges = np.linspace(0.0, 1.0, 9) if edges is None else np.asarray(edges, dtype=float)
    times = edges if times is None else np.asarray(times, dtype=float)
    temperatures = np.asarray(temperatures, dtype=float).ravel()
    values = np.array([84.79, 371.72, 7.78, 15.05])

    state = np.concatenate([[initial_concentration, 0.0, 0.0], np.zeros(12)])
    information = np.zeros((4, 4))
    for index, (start, stop) in enumerate(itertools.pairwise(edges)):
        inside = times[(times > start) & (times <= stop)]
        # On a hold the states and sensitivities obey a linear ODE with a constant
        # matrix: Radau gets it as its exact Jacobian (no finite differences).
        matrix = _hold_matrix(temperatures[index], values)
        solution = solve_ivp(
            lambda _, y, a=matrix: a @ y,
            (start, stop),
            state,
            method="Radau",
            t_eval=np.union1d(inside, [stop]),
            rtol=tolerance,
            atol=1e-3 * tolerance,
            jac=matrix,
        )
        for column, t in enumerate(solution.t):
            if t in inside:
                sens = solution.y[3:, column].reshape(3, 4)
                information += sens.T @ sens / noise_variance
        state = solution.y[:, -1]
    return information


def _hold_matrix(temperature: float, values: np.ndarray) -> np.ndarray:
    """d/dt (x, vec S) = A (x, vec S) at constant T, written out by hand (S row-major 3 × 4).

    x' = J x with J = [[−k1, 0, 0], [k1, −k2, 0], [0, k2, 0]]; S' = J S + ∂(J x)/∂θ,
    whose columns are linear in x: ∂k_i/∂log A_i = k_i, ∂k_i/∂log E_i = −1000 E_i/(R T) k_i.
    """
    factor = -1000.0 * values[2:] / (GAS_CONSTANT * temperature)
    k1, k2 = values[:2] * np.exp(factor)
    d1, d2 = factor * np.array([k1, k2])
    jacobian = np.array([[-k1, 0.0, 0.0], [k1, -k2, 0.0], [0.0, k2, 0.0]])
    matrix = np.zeros((15, 15))
    matrix[:3, :3] = jacobian
    rows = 3 + 4 * np.arange(3)  # S[i, j] sits at 3 + 4 i + j
    for j in range(4):
        matrix[np.ix_(rows + j, rows + j)] = jacobian
    first, second = np.array([-1.0, 1.0, 0.0]), np.array([0.0, -1.0, 1.0])
    # (column of S, rate derivative, the state it multiplies, the stoichiometry)
    for j, rate, state, stoichiometry in (
        (0, k1, 0, first),
        (2, d1, 0, first),
        (1, k2, 1, second),
        (3, d2, 1, second),
    ):
        matrix[rows + j, state] += stoichiometry * rate
    return matrix
