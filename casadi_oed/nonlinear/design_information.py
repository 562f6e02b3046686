"""The Fisher information of one experiment as a CasADi Function of its design vector.

    P_θ⁻¹(z) = Σ_i w_i Σ_j (∂y_j(t_i)/∂θ)ᵀ (∂y_j(t_i)/∂θ) / σ_j²        (Bombois (2013), (9.2)),

with z the design vector of :class:`~casadi_oed.nonlinear.space.DesignLayout`
(profile values, initial states, duration, sample weights). Every grid step
(knots ∪ sampling times, in the template's time) is one call of the model's
step integrator in normalised time with the step length h = ratio · Δt as a
parameter, ratio = duration / template duration; the steps are chained by
``mapaccum``, so that CasADi differentiates the whole experiment, duration and
initial state included. A designed initial state enters z0 = x0/σ with a zero
sensitivity S0 (it is not a function of θ).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from .ode import ODEModel
from .profiles import merged_grid
from .space import DesignLayout

__all__ = ["information_function"]


def information_function(model: ODEModel, layout: DesignLayout) -> ca.Function:
    """CasADi Function (z, θ) ↦ P_θ⁻¹ (k × k) of one experiment of ``layout``.

    Cached on the model per layout (its names, bounds aside, and template).
    """
    template = layout.template
    key = (
        "design_information",
        layout.names,
        template.profile.times.tobytes(),
        type(template.profile).__name__,
        template.sampling_times.tobytes(),
        template.noise_variance.tobytes(),
        template.outputs,
        layout.states,
    )
    cache = model._function_cache
    if key not in cache:
        cache[key] = _build(model, layout)
    return cache[key]


def _initial(model: ODEModel, theta: ca.MX, states: Any, designed: tuple[int, ...]) -> ca.MX:
    """(z0, vec S0) with the designed initial states replacing x0(p)."""
    z0, s0 = model.initial_function(theta)
    if not designed:
        return ca.vertcat(z0, s0)
    n_x, k = model.n_states, model.n_params
    entries = [z0[i] for i in range(n_x)]
    sens = ca.reshape(s0, n_x, k)
    rows = [sens[i, :] for i in range(n_x)]
    for position, index in enumerate(designed):
        entries[index] = states[position] / float(model.state_scale[index])
        rows[index] = ca.MX.zeros(1, k)
    return ca.vertcat(ca.vertcat(*entries), ca.vec(ca.vertcat(*rows)))


def _build(model: ODEModel, layout: DesignLayout) -> ca.Function:
    template = layout.template
    profile = template.profile
    z = ca.MX.sym("z", layout.size)
    theta = ca.MX.sym("theta", model.n_params)
    values, states, duration, weights = layout.split(z)
    grid, positions = merged_grid(profile, template.sampling_times)
    ratio = duration / (profile.end - profile.start)
    lengths = ratio * ca.DM(np.diff(grid)).T
    first, last = profile.end_weights(grid)
    start, end = (ca.DM(first) @ values).T, (ca.DM(last) @ values).T
    initial = _initial(model, theta, states, layout.states)
    step = model.step_integrator(True)
    state = ca.MX.sym("state", initial.numel())
    parameters = ca.MX.sym("P", step.numel_in("p"))
    one = ca.Function("one_step", [state, parameters], [step(x0=state, p=parameters)["xf"]])
    n_steps = grid.size - 1
    columns = ca.vertcat(ca.repmat(theta, 1, n_steps), start, end, lengths)
    chained = one.mapaccum(f"{model.name}_design_chain", n_steps)(initial, columns)
    everything = ca.horzcat(initial, chained)
    inputs = ca.horzcat(start[:, 0], end)
    picked = [int(i) for i in positions]
    n_x, k = model.n_states, model.n_params
    sampled = everything[:, picked]
    _, dy = model.output_function.map(len(picked))(
        sampled[:n_x, :], sampled[n_x:, :], inputs[:, picked], theta
    )
    indices, variance = template.measured(model)
    rows = [int(i) for i in indices]
    weight = ca.DM(1.0 / np.sqrt(variance))
    information = ca.MX.zeros(k, k)
    for sample in range(len(picked)):
        block = ca.reshape(dy[:, sample], model.n_outputs, k)[rows, :]
        block = ca.diag(weight) @ block
        information = information + weights[sample] * (block.T @ block)
    information = 0.5 * (information + information.T)
    return ca.Function(
        f"{model.name}_design_information", [z, theta], [information], ["z", "theta"], ["M"]
    )
