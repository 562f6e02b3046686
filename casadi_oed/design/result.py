"""The result of a least costly design: :class:`Design` (Bombois (2013) §7.2).

The optimal spectrum, its cost, the information it yields at θ_init, the
a-posteriori checks and the solver's record, saved to and read from JSON.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..experiment import Experiment
from ..files import file_fields, read_json, required, save_json
from ..information import excitation_responses
from ..polynomials import controller_from_dict, controller_to_dict
from ..spectra import DesignedSpectrum, spectrum_from_dict, spectrum_to_dict
from ..structures import PolynomialStructure, structure_from_dict
from ..uncertainty import Ellipsoid, chi2_quantile
from .base import ConstraintCheck

__all__ = ["Design"]


@dataclass
class Design:
    """A least costly experiment: the spectrum, its cost and what it guarantees.

    Attributes
    ----------
    spectrum : DesignedSpectrum
        The optimal spectrum: ``design.spectrum(omega)`` is Φ_r(ω),
        ``design.spectrum.parametrization`` its family (MA, multisine, white),
        ``design.coefficients`` its coefficients.
    cost : float
        J_r at the optimum (in the units of :class:`ExcitationCost`).
    information : numpy.ndarray
        P⁻¹ the experiment yields at θ_init, (6.6).
    checks : list of ConstraintCheck
        A-posteriori verification of every constraint on a grid 10× denser.
    solver : dict
        Solver name, status, time, ``positivity_lift`` (how much the solver's
        residual negativity of Φ_r was raised, see :meth:`Spectrum.nonnegative`)
        and the refinement history.
    """

    structure: PolynomialStructure
    theta_init: np.ndarray
    noise_variance: float
    n_samples: int
    setting: str
    controller_id: Any
    spectrum: DesignedSpectrum
    cost: float
    information: np.ndarray
    checks: list[ConstraintCheck]
    solver: dict[str, Any]

    @property
    def passed(self) -> bool:
        """Every constraint holds on the dense check grid."""
        return all(check.passed for check in self.checks)

    @property
    def ratios(self) -> dict[str, float]:
        """Value over bound per constraint on the dense check grid (≤ 1 is satisfied)."""
        return {check.name: check.ratio for check in self.checks}

    @property
    def coefficients(self) -> np.ndarray:
        """The optimal coefficients c of :attr:`spectrum`."""
        return self.spectrum.coefficients

    @property
    def power(self) -> float:
        """Power of r."""
        return self.spectrum.power

    def ellipsoid(self, alpha: float = 0.95) -> Ellipsoid:
        """The ellipsoid the design guarantees, centred at θ_init."""
        k = self.structure.n_params
        return Ellipsoid(self.theta_init, self.information, chi2_quantile(alpha, k), alpha)

    @property
    def experiment(self) -> Experiment:
        """The experiment designed for: structure, θ_init, σ_e², N, C_id and setting."""
        return Experiment(
            self.structure,
            self.theta_init,
            self.noise_variance,
            self.n_samples,
            controller_id=self.controller_id,
            setting=self.setting,
        )

    def realize(
        self,
        n_samples: int | None = None,
        rng: np.random.Generator | int | None = None,
        **options: Any,
    ) -> np.ndarray:
        """An excitation r(t) of ``n_samples`` samples (default the design's N) with this
        spectrum."""
        return self.spectrum.realize(n_samples or self.n_samples, rng, **options)

    def induced_power(self, signal: str = "y") -> float:
        """Power of the excitation-induced y_r or u_r ((7.2) with one β)."""
        if signal not in ("y", "u"):
            raise InputError(f"signal must be 'y' or 'u', got {signal!r}")
        key = f"{signal}_r"

        def weight(omega: np.ndarray) -> np.ndarray:
            responses = excitation_responses(
                self.structure, self.theta_init, self.controller_id, omega, self.setting
            )
            return np.abs(responses[key]) ** 2

        return float(self.spectrum.parametrization.linear_map(weight) @ self.coefficients)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description; spectrum and controller keep their type and settings."""
        return {
            "kind": "casadi_oed.Design",
            "version": 3,
            "structure": self.structure.to_dict(),
            "theta_init": self.theta_init.tolist(),
            "noise_variance": self.noise_variance,
            "n_samples": self.n_samples,
            "setting": self.setting,
            "controller_id": controller_to_dict(self.controller_id),
            "spectrum": spectrum_to_dict(self.spectrum.parametrization),
            "coefficients": self.coefficients.tolist(),
            "cost": self.cost,
            "information": self.information.tolist(),
            "checks": [check.to_dict() for check in self.checks],
            "solver": self.solver,
        }

    def save(self, path: str | Path) -> Path:
        """Write to JSON (lossless for every number; the atomic replace of
        :meth:`casadi_oed.Dataset.save`)."""
        return save_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> Design:
        """Read a file written by :meth:`save` (checks are restored as recorded).

        Files of format version 2 name the length ``"N"``; they load too.

        Raises
        ------
        InputError
            If the file is not a Design, is truncated or lacks a field (names the file).
        """
        kind, source = "casadi_oed.Design", f"path {str(path)!r}"
        content = read_json(path, kind, versions=(2, 3))

        def get(key: str) -> Any:
            return required(content, key, path, kind)

        # Files written before the field was called "ratio" say "margin".
        recorded = ("name", "ratio", "margin", "passed", "failing_omega")
        with file_fields(source, kind):
            checks = [
                ConstraintCheck(
                    c["name"],
                    c["ratio"] if "ratio" in c else c["margin"],
                    c["passed"],
                    np.asarray(c["failing_omega"], dtype=float),
                    {k: v for k, v in c.items() if k not in recorded},
                )
                for c in get("checks")
            ]
            spectrum = spectrum_from_dict(get("spectrum"))
            return cls(
                structure=structure_from_dict(get("structure")),
                theta_init=np.asarray(get("theta_init"), dtype=float),
                noise_variance=get("noise_variance"),
                n_samples=content["n_samples"] if "n_samples" in content else get("N"),
                setting=get("setting"),
                controller_id=controller_from_dict(get("controller_id")),
                spectrum=DesignedSpectrum(spectrum, np.asarray(get("coefficients"), dtype=float)),
                cost=get("cost"),
                information=np.asarray(get("information"), dtype=float),
                checks=checks,
                solver=get("solver"),
            )
