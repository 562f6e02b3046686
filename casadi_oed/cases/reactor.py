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

from dataclasses import dataclass

import numpy as np

from ..nonlinear import (
    BatchExperiment,
    DesignSpace,
    IntegratorSettings,
    ODEModel,
    ODEOptions,
    PiecewiseConstant,
)

__all__ = ["GAS_CONSTANT", "ReactorCase", "reactor_kinetics"]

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
