"""Textbook ODE models with closed-form solutions, sensitivities and information."""

from __future__ import annotations

import numpy as np

from casadi_oed.nonlinear import IntegratorSettings, ODEModel, ODEOptions

TIGHT = IntegratorSettings(abstol=1e-12, reltol=1e-12)


def first_order(log: bool = False, **options) -> ODEModel:
    """dx/dt = −a x + b u, y = x, x(0) = 0; nominal a = 0.5, b = 2."""
    return ODEModel(
        lambda x, u, p: -p[0] * x[0] + p[1] * u[0],
        lambda x, u, p: x[0],
        [0.0],
        states=["x"],
        inputs=["u"],
        parameters=["a", "b"],
        outputs=["y"],
        nominal={"a": 0.5, "b": 2.0},
        log_parameters=("a", "b") if log else (),
        options=ODEOptions(input_bounds=options.pop("input_bounds", None), name="first_order"),
        **options,
    )


def decay(**options) -> ODEModel:
    """y = A exp(−k t): dx/dt = −k x, x(0) = A (initial state depending on θ)."""
    return ODEModel(
        lambda x, u, p: -p[1] * x[0],
        lambda x, u, p: x[0],
        lambda p: [p[0]],
        states=["x"],
        inputs=["u"],
        parameters=["A", "k"],
        outputs=["y"],
        nominal={"A": 2.0, "k": 0.3},
        options=ODEOptions(input_bounds=options.pop("input_bounds", None), name="decay"),
        **options,
    )


def first_order_response(a, b, edges, values, times):
    """Closed-form y(t) and ∂y/∂(a, b) of :func:`first_order` under a piecewise constant u."""
    outputs, sensitivities = [], []
    for t in times:
        x, dxa, dxb = 0.0, 0.0, 0.0
        for start, stop, u in zip(edges[:-1], edges[1:], values, strict=True):
            if t <= start:
                break
            tau = min(t, stop) - start
            decay_factor = np.exp(-a * tau)
            dxa = (
                decay_factor * dxa
                - tau * decay_factor * x
                + b * u * (-(1 - decay_factor) / a**2 + tau * decay_factor / a)
            )
            dxb = decay_factor * dxb + u / a * (1 - decay_factor)
            x = decay_factor * x + b * u / a * (1 - decay_factor)
        outputs.append(x)
        sensitivities.append([dxa, dxb])
    return np.array(outputs), np.array(sensitivities)


def decay_information(amplitude, rate, times, variance):
    """Closed-form information of y = A exp(−k t) sampled at ``times``."""
    gradient = np.column_stack([np.exp(-rate * times), -amplitude * times * np.exp(-rate * times)])
    return gradient.T @ gradient / variance
