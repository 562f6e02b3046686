"""The CasADi integrators of an :class:`~casadi_oed.nonlinear.ODEModel`, built once per grid.

A mixin of :class:`~casadi_oed.nonlinear.ODEModel`: it builds, caches and
chains the integrators that simulate the scaled states z = x/σ (and their
sensitivities S = ∂z/∂θ) over the grid of an experiment. Three ways:

* one grid step in normalised time τ ∈ [0, 1], parameters (θ, u(a⁺), u(b⁻), h),
  restarted at every step (:meth:`step_integrator`);
* one hold of a piecewise constant input with its samples as output times,
  holds with the same sample pattern chained by ``mapaccum``;
* a piecewise linear input in one integrator call with the input as a
  piecewise linear control (fast, for simulations and sensitivities; not
  differentiated by CasADi, see :meth:`trajectory_function`).
"""

from __future__ import annotations

import itertools
from typing import Any

import casadi as ca
import numpy as np

from .profiles import InputProfile, PiecewiseLinear

__all__ = ["CompiledTrajectories"]


class CompiledTrajectories:
    """Integrator construction and caching for ODE models (mixin; needs the model's attributes).

    The host class provides ``n_states``, ``n_inputs``, ``n_params``,
    ``state_scale``, ``name``, ``settings``, ``base_functions``,
    ``parameter_function`` and a ``_function_cache`` dict.
    """

    def _scaled_symbols(self, sensitivities: bool) -> dict[str, Any]:
        """Symbols of the scaled dynamics on one step, in normalised and in absolute time.

        The input on the step is u = u(a⁺) + (t − a) · slope: in normalised time
        τ = (t − a)/h it is u(a⁺) + τ (u(b⁻) − u(a⁺)).
        """
        n_x, n_u, k = self.n_states, self.n_inputs, self.n_params
        z = ca.SX.sym("z", n_x)
        theta = ca.SX.sym("theta", k)
        start, end = ca.SX.sym("u_start", n_u), ca.SX.sym("u_end", n_u)
        slope, left = ca.SX.sym("slope", n_u), ca.SX.sym("a")
        length, tau, time = ca.SX.sym("h"), ca.SX.sym("tau"), ca.SX.sym("t")
        scale = ca.DM(self.state_scale)
        p = self.parameter_function(theta)
        rhs = self.base_functions["rhs"]
        in_tau = length * rhs(scale * z, start + tau * (end - start), p) / scale
        in_time = rhs(scale * z, start + (time - left) * slope, p) / scale
        state = z
        if sensitivities:
            sens = ca.SX.sym("S", n_x, k)
            state = ca.vertcat(z, ca.vec(sens))
            in_tau = ca.vertcat(
                in_tau,
                ca.vec(ca.jacobian(in_tau, z) @ sens + ca.jacobian(in_tau, theta)),
            )
            in_time = ca.vertcat(
                in_time,
                ca.vec(ca.jacobian(in_time, z) @ sens + ca.jacobian(in_time, theta)),
            )
        return {
            "state": state,
            "theta": theta,
            "tau": tau,
            "time": time,
            "in_tau": in_tau,
            "in_time": in_time,
            "step_parameters": ca.vertcat(theta, start, end, length),
            "controls": ca.vertcat(start, slope, left),
        }

    def step_integrator(self, sensitivities: bool = False) -> ca.Function:
        """CasADi integrator of one grid step in normalised time τ ∈ [0, 1].

        Parameters p = (θ, u(a⁺), u(b⁻), h); with ``sensitivities`` the state is
        (z, vec S), S = ∂z/∂θ column-major. Restarting the integrator at every
        step is what a piecewise constant input needs (its jumps are exact).
        """
        key = ("step", sensitivities)
        if key not in self._function_cache:
            s = self._scaled_symbols(sensitivities)
            dae = {"x": s["state"], "t": s["tau"], "p": s["step_parameters"], "ode": s["in_tau"]}
            self._function_cache[key] = ca.integrator(
                f"{self.name}_step", self.settings.method, dae, 0.0, 1.0, self.settings.options()
            )
        return self._function_cache[key]

    def trajectory_function(
        self,
        profile: InputProfile,
        grid: np.ndarray,
        sensitivities: bool = False,
        restart: bool = False,
    ) -> ca.Function:
        """Function (initial, θ, U_start, U_end) ↦ Z over the steps of ``grid``.

        U_start, U_end (n_u × steps) are the inputs at both ends of each step;
        Z has one column of scaled states (and sensitivities, when asked) per
        step end. A piecewise linear (continuous) input is integrated in one
        integrator call with the step ends as output times and the input as a
        piecewise linear control: no restart, the solution is smooth enough. A
        piecewise constant input restarts the integrator at its knots, where it
        jumps (CVODES does not cross a jump of the right-hand side reliably),
        with one call per hold and the samples inside it as output times.
        ``restart`` makes a piecewise linear input restart at every grid step
        too, with the input's end values as integrator *parameters*: NLPs that
        differentiate with respect to the profile or the initial state use it,
        because CasADi's derivatives of an integrator with piecewise controls
        crash (segfault, CasADi 3.7) when re-evaluated. Built once per grid and
        profile knots.
        """
        grid = np.asarray(grid, dtype=float)
        continuous = isinstance(profile, PiecewiseLinear)
        key = (
            "trajectory",
            grid.tobytes(),
            profile.times.tobytes(),
            continuous,
            sensitivities,
            restart,
        )
        if key in self._function_cache:
            return self._function_cache[key]
        n_steps, n_u = grid.size - 1, self.n_inputs
        lengths = ca.DM(np.diff(grid)).T
        initial = ca.MX.sym("initial", self.n_states * (1 + self.n_params * sensitivities))
        theta = ca.MX.sym("theta", self.n_params)
        start, end = ca.MX.sym("U_start", n_u, n_steps), ca.MX.sym("U_end", n_u, n_steps)
        if continuous and restart:
            step = self.step_integrator(sensitivities)
            state = ca.MX.sym("state", initial.numel())
            parameters = ca.MX.sym("P", step.numel_in("p"))
            one = ca.Function("one_step", [state, parameters], [step(x0=state, p=parameters)["xf"]])
            columns = ca.vertcat(ca.repmat(theta, 1, n_steps), start, end, lengths)
            states = one.mapaccum(f"{self.name}_chain", n_steps)(initial, columns)
        elif continuous:
            s = self._scaled_symbols(sensitivities)
            dae = {
                "x": s["state"],
                "t": s["time"],
                "p": s["theta"],
                "u": s["controls"],
                "ode": s["in_time"],
            }
            integrator = ca.integrator(
                f"{self.name}_grid",
                self.settings.method,
                dae,
                float(grid[0]),
                grid[1:].tolist(),
                self.settings.options(),
            )
            slopes = (end - start) / ca.repmat(lengths, n_u, 1)
            controls = ca.vertcat(start, slopes, ca.DM(grid[:-1]).T)
            states = integrator(x0=initial, p=theta, u=controls)["xf"]
        else:
            knots = np.searchsorted(grid, profile.times)
            holds = []
            for first, last in itertools.pairwise(knots):
                length = float(grid[last] - grid[first])
                fractions = np.round((grid[first + 1 : last + 1] - grid[first]) / length, 12)
                holds.append((int(first), length, fractions))
            # Consecutive holds with the same sample pattern share one integrator,
            # chained by mapaccum (one CasADi node, its memory reused: several
            # times faster than one integrator call per hold).
            state, pieces = initial, []
            for _, group in itertools.groupby(holds, key=lambda hold: hold[2].tobytes()):
                group = list(group)
                integrator = self._hold_integrator(group[0][2], sensitivities)
                one = self._hold_step(integrator, group[0][2], sensitivities)
                firsts = [hold[0] for hold in group]
                columns = ca.vertcat(
                    ca.repmat(theta, 1, len(group)),
                    start[:, firsts],
                    end[:, firsts],
                    ca.DM([hold[1] for hold in group]).T,
                )
                _, blocks = one.mapaccum(len(group))(state, columns)
                pieces.append(blocks)
                state = blocks[:, -1]
            states = ca.horzcat(*pieces)
        function = ca.Function(
            f"{self.name}_trajectory",
            [initial, theta, start, end],
            [states],
            ["initial", "theta", "U_start", "U_end"],
            ["Z"],
        )
        self._function_cache[key] = function
        return function

    def _hold_step(
        self, integrator: ca.Function, fractions: np.ndarray, sensitivities: bool
    ) -> ca.Function:
        """Function (state, p) ↦ (end state, states at ``fractions``) of one hold."""
        key = ("hold_step", fractions.tobytes(), sensitivities)
        if key not in self._function_cache:
            state = ca.MX.sym("state", integrator.numel_in("x0"))
            parameters = ca.MX.sym("p", integrator.numel_in("p"))
            block = integrator(x0=state, p=parameters)["xf"]
            self._function_cache[key] = ca.Function(
                f"{self.name}_hold_step", [state, parameters], [block[:, -1], block]
            )
        return self._function_cache[key]

    def _hold_integrator(self, fractions: np.ndarray, sensitivities: bool) -> ca.Function:
        """Integrator over one hold in τ ∈ [0, 1] with outputs at ``fractions`` (last = 1)."""
        fractions = np.round(fractions, 12)
        fractions[-1] = 1.0
        key = ("hold", fractions.tobytes(), sensitivities)
        if key not in self._function_cache:
            s = self._scaled_symbols(sensitivities)
            dae = {"x": s["state"], "t": s["tau"], "p": s["step_parameters"], "ode": s["in_tau"]}
            self._function_cache[key] = ca.integrator(
                f"{self.name}_hold",
                self.settings.method,
                dae,
                0.0,
                fractions.tolist(),
                self.settings.options(),
            )
        return self._function_cache[key]

    def input_ends(self, profile: InputProfile, grid: np.ndarray, values: Any = None) -> tuple:
        """Inputs at both ends of each grid step, (n_u × steps) each.

        ``values`` replaces ``profile.values`` (e.g. by CasADi symbols in a design).
        """
        values = profile.values if values is None else values
        start, end = profile.end_weights(grid)
        if isinstance(values, (ca.MX, ca.SX)):
            return (ca.DM(start) @ values).T, (ca.DM(end) @ values).T
        return (start @ values).T, (end @ values).T
