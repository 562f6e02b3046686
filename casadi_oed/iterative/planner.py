"""The plan of (9.12) in force at each interval, shared by the linear and the MPC loops.

Before interval i the plan solved before interval 1 applies, or, with the
receding-horizon redesign (Bombois (2013) §9.1), the plan re-solved around θ̂_i with
V''(θ̂_i) and C(M_i); its spectrum Φ_ri is realised as r_i (zero when the
optimum's power is a solver zero). After the re-identification the fixed rule
gives C(M_{i+1}). :func:`~casadi_oed.iterative.run_iterative` and
:func:`mpc.run_iterative_mpc` differ only in how the loop is simulated.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..checks import as_flag
from ..errors import InputError, InputTypeError, SolverError
from ..identification import Estimate
from ..polynomials import transfer_function
from ..spectra import DesignedSpectrum
from ..structures import PolynomialStructure
from .cost import ModellingErrorCost
from .problem import IterativePlan, IterativeSettings, iterative_design
from .rules import ControllerRule, check_integer, check_positive, check_structure

__all__ = ["SILENT", "IntervalPlanner", "realize_excitation"]

#: Spectra whose power is below this fraction of σ_e² are solver zeros: r = 0.
SILENT = 1e-6


def realize_excitation(spectrum: DesignedSpectrum, n: int, rng: np.random.Generator) -> np.ndarray:
    """r_i (n samples) with the designed spectrum Φ_ri of a (9.12) plan.

    When the optimum touches zero on the circle so closely that
    the spectral factor's check fails, c_0 is raised by 10⁻⁶, 10⁻⁴, then 10⁻² of itself
    (a white floor: Φ_r > 0 everywhere, the power changes by at most 1 %).

    Parameters
    ----------
    spectrum : DesignedSpectrum
    n : int
    rng : numpy.random.Generator

    Returns
    -------
    numpy.ndarray, shape (n,)

    Raises
    ------
    SolverError
        If no lifted spectrum has a spectral factor.
    """
    if not isinstance(spectrum, DesignedSpectrum):
        raise InputTypeError(f"spectrum must be a DesignedSpectrum, got {type(spectrum).__name__}")
    n = check_integer(n, "n")
    error: SolverError | None = None
    for lift in (0.0, 1e-6, 1e-4, 1e-2):
        lifted = spectrum.coefficients.copy()
        lifted[0] *= 1.0 + lift
        try:
            return DesignedSpectrum(spectrum.parametrization, lifted).realize(n, rng)
        except SolverError as failure:
            error = failure
    raise SolverError(
        f"no realisation of the designed spectrum (power {spectrum.power:.3g}): {error}",
        solver="spectral-factor",
        status="inaccurate",
    )


class IntervalPlanner:
    """The (9.12) plan, its excitation and C(M_i)'s gains over the n intervals of a run.

    Parameters
    ----------
    structure : PolynomialStructure
    rule : ControllerRule
        The fixed design rule C(·).
    settings : IterativeSettings
    noise_variance : float
        σ_e² of the model (the silent threshold and V'').
    cost : ModellingErrorCost
        V''(θ̂_1) of M_1 with ``rule``.
    redesign : bool
        Re-solve the remaining intervals after every interval (with ``updates="every"``).
    updates : {"every", "once"}
    plan : IterativePlan, optional
        The plan before interval 1, already solved (not solved again).
    n_grid, step : int, float
        Of the :class:`ModellingErrorCost` of a redesign.

    Attributes
    ----------
    gains : numpy.ndarray
        Numerator of C(M_i) for the next interval.
    cost : ModellingErrorCost
        V'' of the last plan.
    plans : list of IterativePlan
        The first plan, then one per redesign.
    """

    def __init__(
        self,
        structure: PolynomialStructure,
        rule: ControllerRule,
        settings: IterativeSettings,
        noise_variance: float,
        cost: ModellingErrorCost,
        *,
        redesign: bool,
        updates: str,
        plan: IterativePlan | None = None,
        n_grid: int = 1024,
        step: float = 1e-3,
    ) -> None:
        if not isinstance(settings, IterativeSettings):
            raise InputTypeError(
                f"settings must be IterativeSettings, got {type(settings).__name__}"
            )
        if not isinstance(cost, ModellingErrorCost):
            raise InputTypeError(f"cost must be a ModellingErrorCost, got {type(cost).__name__}")
        if updates not in ("every", "once"):
            raise InputError(f"updates must be 'every' or 'once', got {updates!r}")
        self.structure, self.rule, self.settings = check_structure(structure), rule, settings
        self.noise_variance = check_positive(noise_variance, "noise_variance")
        self.cost = cost
        self.redesign, self.updates = as_flag(redesign, "redesign"), updates
        self.n_grid, self.step = n_grid, step
        self.gains = cost.gains
        self.plan = plan
        self.plans: list[IterativePlan] = [] if plan is None else [plan]
        self._offset = 0

    @property
    def controller(self) -> Any:
        """C(M_i) as a transfer function."""
        return transfer_function(self.gains, self.rule.denominator)

    def excitation(
        self, i: int, estimate: Estimate, rng: np.random.Generator
    ) -> tuple[int, DesignedSpectrum, np.ndarray | None]:
        """Before interval i (0-based): the plan's index, Φ_ri and r_i (None when silent).

        The plan is solved when there is none yet, and re-solved around θ̂_i
        (V''(θ̂_i), C(M_i), intervals i+1..n: ``settings.tail(i)``) when the
        receding horizon is on.

        Raises
        ------
        InfeasibleDesignError
            If T_max is infeasible (``t_max=`` named).
        """
        if self.plan is None or (i > 0 and self.redesign and self.updates == "every"):
            if i > 0:
                self.cost = ModellingErrorCost(
                    self.structure,
                    estimate.theta,
                    self.noise_variance,
                    self.rule,
                    n_grid=self.n_grid,
                    step=self.step,
                )
                self.gains = self.cost.gains
            self.plan = iterative_design(
                self.structure,
                estimate.theta,
                estimate.information,
                self.noise_variance,
                self.controller,
                self.cost.hessian,
                self.settings.tail(i),
                updates=self.updates,
            )
            self.plans.append(self.plan)
            self._offset = i
        index = i - self._offset
        spectrum = self.plan.spectra[index]
        if spectrum.power <= SILENT * self.noise_variance:
            return index, spectrum, None
        return index, spectrum, realize_excitation(spectrum, self.settings.n_samples, rng)

    def reidentified(self, estimate: Estimate) -> None:
        """C(M_{i+1}) from θ̂_{i+1} (the rule started from C(M_i)'s gains)."""
        self.gains = self.rule.gains(self.structure, estimate.theta, start=self.gains)
