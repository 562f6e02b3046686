"""The asymptotic model of a structure too simple for the true system, and its covariance.

Bias. For a structure that cannot represent G0, the prediction-error estimate
θ̂_N (6.4) converges (w.p. 1, N → ∞) to the minimiser θ* of the limit criterion
(Ljung's convergence result, Ljung (1999) Theorem 8.2). Bombois (2013)
assumes a full-order structure throughout (§6.1, where (6.7) is stated under that
assumption), names the reduced-order extension of the least costly design in §7.4
(its reference C.28) and lists the variance–bias trade-off among the open
challenges of its conclusions (chapter 13)

    V̄(θ) = ½ Ē ε²(t, θ) = ½ (1/2π)∫ ( |A_r(θ)|² Φ_r + |A_e(θ)|² σ² ) dω,

with A_r = (G0 − G(θ)) S0 / H(θ) and A_e = (1 + C_id G(θ)) S0 H0 / H(θ)
(:mod:`~casadi_oed.bias.frequency`). In open loop this is
(1/2π)∫ |H(θ)|⁻² (|G0 − G(θ)|² Φ_u + |H0|² σ²) dω / 2: the model fit is weighted
by Φ_u/|H(θ)|², so the excitation spectrum decides where G(θ*) is close to G0.
θ* is computed with IPOPT on the quadrature grid, the derivatives by CasADi's
automatic differentiation.

Variance (the sandwich). With V_N(θ) = (1/2N) Σ ε², the estimate solves
V_N'(θ̂) = 0; a Taylor expansion around θ* gives
√N (θ̂_N − θ*) ≈ −Ψ⁻¹ √N V_N'(θ*), Ψ = V̄''(θ*), and √N V_N'(θ*) =
−(1/√N) Σ ψ(t) ε(t) is asymptotically Gaussian with covariance
Q = Σ_τ Ē[ψ(t) ε(t) ψ(t−τ)ᵀ ε(t−τ)] (Ē ψε = 0 at θ*). Hence
(Ljung (1999) Theorem 9.1, the standard asymptotic-normality result)

    N cov θ̂_N → P* = Ψ⁻¹ Q Ψ⁻¹.

For Gaussian r and e, ψ and ε are jointly Gaussian and Isserlis' theorem gives
Ē[ψ_i(t)ε(t)ψ_j(s)ε(s)] = R_{ψiψj}(t−s) R_ε(t−s) + R_{ψiε}(t−s) R_{εψj}(t−s)
(the product of the means is zero), so by Parseval

    Q = Re (1/2π)∫ ( Φ_ψψ(ω) Φ_ε(ω) + Φ_ψε(ω) Φ_ψε(ω)ᵀ ) dω,

Φ_ψψ = C_r C_rᴴ Φ_r + C_e C_eᴴ σ², Φ_ψε = C_r Ā_r Φ_r + C_e Ā_e σ²,
Φ_ε = |A_r|² Φ_r + |A_e|² σ² (C = −∂A/∂θ). The second term is the correlation
of the non-white residual with the gradient at other lags; in the full-order case
(ε = e white, ψ(t) depending on past e only) it vanishes, Φ_ε = σ², Ψ = Ē ψψᵀ and
P* = σ² (Ē ψψᵀ)⁻¹, the full-order formula (6.6)/(6.7) per sample.

What :func:`casadi_oed.identify` reports for a misspecified structure is (6.7),
σ̂² (Σ ψψᵀ)⁻¹ → λ̄ (Ē ψψᵀ)⁻¹ / N with λ̄ = Ē ε² > σ²
(:meth:`AsymptoticModel.full_order_covariance`); it ignores both the curvature
term of Ψ and the colour of ε.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..checks import as_count, as_frequencies, as_number, check_fields, count, known_fields, number
from ..errors import InputError, InputTypeError, SolverError
from ..experiment import Plant
from ..information import evaluate_spectrum
from ..initialisation import stabilise
from ..measures import Measure, QuadraticRatio
from ..spectra import DesignedSpectrum, MultisineSpectrum
from ..structures import PolynomialStructure
from ..uncertainty import chi2_quantile
from .frequency import LoopGrid, error_terms

__all__ = ["AsymptoticModel", "AsymptoticSettings", "asymptotic_model", "measure_ratio"]


@known_fields
@dataclass(frozen=True)
class AsymptoticSettings:
    """Quadrature and IPOPT settings of :func:`asymptotic_model`.

    Parameters
    ----------
    grid_points : int
        m, intervals of the half grid ω_j = πj/m (the quadrature uses 2m points of
        the circle); checked a posteriori against the grid 2m.
    max_iterations : int
        IPOPT iteration limit.
    tolerance : float
        IPOPT tolerance (on the criterion scaled to 1 at the start).
    grid_rtol : float
        Largest relative change of θ*, Ψ and Q allowed between the grids m and 2m.
    """

    grid_points: int = 256
    max_iterations: int = 200
    tolerance: float = 1e-12
    grid_rtol: float = 1e-6

    def __post_init__(self) -> None:
        unit = number(lower=0.0, upper=1.0, lower_open=True, upper_open=True)
        check_fields(
            self,
            {
                "grid_points": count(16),
                "max_iterations": count(1),
                "tolerance": unit,
                "grid_rtol": unit,
            },
        )


def spectrum_on_grid(spectrum: Any, omega: np.ndarray) -> np.ndarray:
    """Φ_r on the grid from a number, a callable or a density :class:`DesignedSpectrum`."""
    if isinstance(spectrum, DesignedSpectrum) and isinstance(
        spectrum.parametrization, MultisineSpectrum
    ):
        raise InputError(
            "spectrum must be a spectral density (a number, a callable of omega or an MA "
            "DesignedSpectrum); a multisine is a line spectrum and its signal is not Gaussian"
        )
    if isinstance(spectrum, bool | np.bool_) or not (
        isinstance(spectrum, int | float | np.integer | np.floating) or callable(spectrum)
    ):
        raise InputTypeError(
            "spectrum must be a number (white-noise variance), a callable Phi_r(omega) or an "
            f"MA DesignedSpectrum, got {type(spectrum).__name__}"
        )
    values = evaluate_spectrum(spectrum, omega)
    if not np.any(values > 0):
        raise InputError("spectrum is zero at every frequency: nothing excites the plant")
    return values


def _check_problem(structure: Any, plant: Any) -> None:
    if not isinstance(structure, PolynomialStructure):
        raise InputTypeError(
            "structure must be a PolynomialStructure (OE, ARX, ...), "
            f"got {type(structure).__name__}"
        )
    if not isinstance(plant, Plant):
        raise InputTypeError(
            f"plant must be a casadi_oed.Plant (the true system), got {type(plant).__name__}"
        )
    if plant.noise_variance <= 0:
        raise InputError(f"plant.noise_variance must be > 0, got {plant.noise_variance}")


def levy_start(structure: PolynomialStructure, loop: LoopGrid, spectrum: np.ndarray) -> np.ndarray:
    """A start for θ*: the linear (Levy) fit min Σ w Φ_u |Z_N θ − G0 (1 + Z_D θ)|².

    The noise coefficients start at zero (C = D = 1); the denominator is made
    stable by reflecting its roots.
    """
    numerator, denominator = structure.plant_fraction(loop.omega)
    weight = np.sqrt(loop.weights * spectrum * loop.input_gain())
    rows = (numerator - loop.plant[:, None] * denominator) * weight[:, None]
    target = loop.plant * weight
    stacked = np.vstack([rows.real, rows.imag])
    theta = np.linalg.lstsq(stacked, np.concatenate([target.real, target.imag]), rcond=None)[0]
    offsets = structure._offsets()
    for letter in ("a", "f"):
        count_ = getattr(structure, f"n{letter}")
        if count_:
            part = slice(offsets[letter], offsets[letter] + count_)
            theta[part] = stabilise(np.concatenate([[1.0], theta[part]]), 0.98)[1:]
    for letter in ("c", "d"):
        part = slice(offsets[letter], offsets[letter] + getattr(structure, f"n{letter}"))
        theta[part] = 0.0
    return theta


def _terms_function(
    structure: PolynomialStructure, loop: LoopGrid, spectrum: np.ndarray, theta: Any
) -> tuple[Any, ca.Function]:
    """The error terms on ``loop``'s grid and θ ↦ (λ̄, Ψ, Ē ψψᵀ, Q, ∇V̄) as a Function."""
    terms = error_terms(structure, loop, theta, ca.DM(spectrum.reshape(1, -1)))
    outputs = [
        terms.residual_variance,
        terms.hessian,
        terms.gram,
        terms.score_covariance,
        terms.gradient,
    ]
    return terms, ca.Function("asymptotic_terms", [theta], outputs)


def _solve(
    structure: PolynomialStructure,
    loop: LoopGrid,
    spectrum: np.ndarray,
    start: np.ndarray,
    settings: AsymptoticSettings,
) -> dict[str, np.ndarray]:
    """θ* by IPOPT on ``loop``'s grid, and Ψ, Ē ψψᵀ, Q, λ̄ at θ*."""
    theta = ca.MX.sym("theta", structure.n_params)
    terms, evaluate = _terms_function(structure, loop, spectrum, theta)
    scale = float(evaluate(start)[0])
    solver = ca.nlpsol(
        "asymptotic_model",
        "ipopt",
        {"x": theta, "f": terms.criterion / scale},
        {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.max_iter": settings.max_iterations,
            "ipopt.tol": settings.tolerance,
        },
    )
    solution = solver(x0=start)
    status = solver.stats()["return_status"]
    optimum = np.asarray(solution["x"]).ravel()
    variance, hessian, gram, score, gradient = (np.asarray(v) for v in evaluate(optimum))
    # IPOPT may stop on a tiny search direction at a tolerance below rounding; the
    # Newton step decides whether that point is the minimum.
    step = np.linalg.lstsq(hessian, gradient.ravel(), rcond=None)[0]
    converged = np.linalg.norm(step) <= 1e-8 * max(1.0, np.linalg.norm(optimum))
    if not (solver.stats()["success"] or converged):
        raise SolverError(
            f"IPOPT did not find the asymptotic model: {status}", solver="ipopt", status=status
        )
    return {
        "theta": optimum,
        "residual_variance": float(variance.item()),
        "hessian": 0.5 * (hessian + hessian.T),
        "gram": 0.5 * (gram + gram.T),
        "score_covariance": 0.5 * (score + score.T),
    }


def _refine(
    structure: PolynomialStructure, loop: LoopGrid, spectrum: np.ndarray, theta: np.ndarray
) -> dict[str, Any]:
    """One Newton step from θ on a finer grid, and the terms there (the quadrature check)."""
    _, evaluate = _terms_function(structure, loop, spectrum, ca.MX.sym("theta", theta.size))
    hessian, gradient = (np.asarray(v) for v in evaluate(theta)[1::3])
    refined = theta - np.linalg.solve(hessian, gradient.ravel())
    variance, hessian, gram, score, _ = (np.asarray(v) for v in evaluate(refined))
    return {
        "theta": refined,
        "residual_variance": float(variance.item()),
        "hessian": 0.5 * (hessian + hessian.T),
        "gram": 0.5 * (gram + gram.T),
        "score_covariance": 0.5 * (score + score.T),
    }


def _relative_change(a: dict[str, Any], b: dict[str, Any]) -> float:
    keys = ("theta", "hessian", "score_covariance")
    return max(float(np.linalg.norm(a[k] - b[k]) / max(np.linalg.norm(b[k]), 1e-300)) for k in keys)


def asymptotic_model(
    structure: PolynomialStructure,
    plant: Plant,
    spectrum: float | Callable[[np.ndarray], np.ndarray] | DesignedSpectrum,
    *,
    controller_id: Any = None,
    theta_init: Any = None,
    settings: AsymptoticSettings | None = None,
) -> AsymptoticModel:
    """θ*, the limit of the prediction-error estimate of ``structure`` on ``plant``.

    Parameters
    ----------
    structure : PolynomialStructure
        The model structure (need not contain the true system).
    plant : Plant
        The true system (G0, H0, σ² > 0), e.g. a high-order :class:`~casadi_oed.OE`.
    spectrum : float, callable or DesignedSpectrum
        Φ_r(ω), two-sided (a number is white noise of that variance); in open loop
        r = u. Must be a density (not a multisine): the covariance assumes Gaussian r.
    controller_id : control.TransferFunction or (num, den), optional
        C_id of a closed-loop experiment u = r − C_id y (direct identification).
    theta_init : array_like, optional
        Start of IPOPT; by default the linear Levy fit (:func:`levy_start`).
    settings : AsymptoticSettings, optional

    Returns
    -------
    AsymptoticModel

    Raises
    ------
    SolverError
        If IPOPT fails, θ* has an unstable predictor, Ψ is not positive definite
        (a saddle, not a minimum) or the quadrature has not converged.
    """
    _check_problem(structure, plant)
    settings = AsymptoticSettings() if settings is None else settings
    if not isinstance(settings, AsymptoticSettings):
        raise InputTypeError(f"settings must be AsymptoticSettings, got {type(settings).__name__}")
    loop = LoopGrid.build(plant, controller_id, settings.grid_points)
    values = spectrum_on_grid(spectrum, loop.omega)
    if theta_init is None:
        start = levy_start(structure, loop, values)
    else:
        start = structure.check_theta(theta_init, "theta_init")
    result = _solve(structure, loop, values, start, settings)
    fine = LoopGrid.build(plant, controller_id, 2 * settings.grid_points)
    check = _refine(structure, fine, spectrum_on_grid(spectrum, fine.omega), result["theta"])
    change = _relative_change(result, check)
    if change > settings.grid_rtol:
        raise SolverError(
            f"the quadrature of the asymptotic criterion has not converged on "
            f"grid_points={settings.grid_points} (relative change {change:.3g} on twice the "
            "grid); raise settings.grid_points",
            solver="trapezoidal-quadrature",
            status="not_converged",
        )
    return _model(structure, plant, controller_id, check)


def _model(
    structure: PolynomialStructure, plant: Plant, controller_id: Any, result: dict[str, Any]
) -> AsymptoticModel:
    theta = result["theta"]
    if not structure.predictor_is_stable(theta):
        raise SolverError(
            "the asymptotic model has an unstable predictor (roots of C or F outside the "
            "unit circle); give theta_init",
            solver="ipopt",
            status="unstable_predictor",
        )
    if np.linalg.eigvalsh(result["hessian"]).min() <= 0:
        raise SolverError(
            "the Hessian of the asymptotic criterion is not positive definite at the solution "
            "(a saddle point, or the spectrum does not identify every parameter)",
            solver="ipopt",
            status="not_a_minimum",
        )
    return AsymptoticModel(
        structure=structure,
        plant=plant,
        theta=theta,
        residual_variance=result["residual_variance"],
        hessian=result["hessian"],
        gram=result["gram"],
        score_covariance=result["score_covariance"],
        controller_id=controller_id,
    )


def measure_ratio(
    measure: Measure,
    structure: PolynomialStructure,
    plant: Plant,
    controller: Any,
    omega: Any,
) -> tuple[QuadraticRatio, np.ndarray]:
    """J(G(θ), C, ω) as a :class:`~casadi_oed.measures.QuadraticRatio`, and J at G0.

    A :class:`~casadi_oed.RelativeModelError` without a reference measures the
    distance to the true G0 (its J at G0 is 0: the measure is then the model error).
    """
    if not isinstance(measure, Measure):
        raise InputTypeError(
            f"measure must be a casadi_oed Measure (RelativeModelError, FourBlock, ...), "
            f"got {type(measure).__name__}"
        )
    omega = as_frequencies(omega)
    g0, _ = plant.structure.freqresp(plant.theta, omega)
    ratio = measure.ratio(omega, controller, structure.plant_fraction(omega), nominal=g0)
    plant_fraction = plant.structure.plant_fraction(omega)
    reference = measure.ratio(omega, controller, plant_fraction, nominal=g0)
    return ratio, reference.evaluate(plant.theta)


@dataclass(frozen=True, eq=False)
class AsymptoticModel:
    """θ* of a (possibly misspecified) structure and the covariance around it.

    Attributes
    ----------
    structure : PolynomialStructure
    plant : Plant
        The true system.
    theta : numpy.ndarray, shape (k,)
        θ*, the minimiser of V̄.
    residual_variance : float
        λ̄ = Ē ε²(t, θ*) (≥ σ²; = σ² only without bias).
    hessian : numpy.ndarray, shape (k, k)
        Ψ = V̄''(θ*).
    gram : numpy.ndarray, shape (k, k)
        Ē ψψᵀ at θ*.
    score_covariance : numpy.ndarray, shape (k, k)
        Q = lim N cov V_N'(θ*).
    controller_id : object
        C_id of the experiment (None in open loop).
    """

    structure: PolynomialStructure
    plant: Plant
    theta: np.ndarray
    residual_variance: float
    hessian: np.ndarray
    gram: np.ndarray
    score_covariance: np.ndarray
    controller_id: Any = None

    def covariance(self, n_samples: int) -> np.ndarray:
        """The sandwich Ψ⁻¹ Q Ψ⁻¹ / N: the covariance of θ̂_N around θ*."""
        n = as_count(n_samples, "n_samples", 1)
        inverse = np.linalg.inv(self.hessian)
        value = inverse @ self.score_covariance @ inverse / n
        return 0.5 * (value + value.T)

    def full_order_covariance(self, n_samples: int) -> np.ndarray:
        """λ̄ (Ē ψψᵀ)⁻¹ / N: the limit of what (6.7) reports for this structure."""
        n = as_count(n_samples, "n_samples", 1)
        value = self.residual_variance * np.linalg.inv(self.gram) / n
        return 0.5 * (value + value.T)

    def plant_response(self, omega: Any) -> np.ndarray:
        """G(e^{jω}, θ*)."""
        return self.structure.freqresp(self.theta, as_frequencies(omega))[0]

    def measure_bias(self, measure: Measure, controller: Any, omega: Any) -> np.ndarray:
        """J(G(θ*), C, ω) − J(G0, C, ω): the bias of the control measure at each ω."""
        ratio, at_plant = measure_ratio(measure, self.structure, self.plant, controller, omega)
        return ratio.evaluate(self.theta) - at_plant

    def measure_spread(
        self,
        measure: Measure,
        controller: Any,
        omega: Any,
        n_samples: int,
        *,
        alpha: float = 0.95,
        full_order: bool = False,
    ) -> np.ndarray:
        """√χ²_α(k) · √λ_max(Z P Zᵀ): the variance error of J over the α-ellipsoid.

        With J = ‖z(θ)‖ (z = the rows a θ̃ / (b θ̃) of the measure's ratio) and
        Z = [Re ∂z/∂θ; Im ∂z/∂θ], every θ̂_N in {(θ − θ*)ᵀ P⁻¹ (θ − θ*) ≤ χ²_α(k)}
        (probability α) has J(θ̂_N) ≤ J(θ*) + this bound at every ω, to first order
        in θ̂_N − θ* (the triangle inequality, valid also where J(θ*) = 0).
        ``full_order`` uses :meth:`full_order_covariance` instead of the sandwich.
        """
        alpha = as_number(alpha, "alpha", lower=0.0, upper=1.0, lower_open=True, upper_open=True)
        ratio, _ = measure_ratio(measure, self.structure, self.plant, controller, omega)
        covariance = (
            self.full_order_covariance(n_samples) if full_order else self.covariance(n_samples)
        )
        return spread_bound(ratio, self.theta, covariance, alpha)


def spread_bound(
    ratio: QuadraticRatio, theta: np.ndarray, covariance: np.ndarray, alpha: float
) -> np.ndarray:
    """√χ²_α(k) √λ_max(Z P Zᵀ) per frequency (:meth:`AsymptoticModel.measure_spread`)."""
    jacobian = _measure_jacobian(ratio, theta)  # (n, m, k) complex
    stacked = np.concatenate([jacobian.real, jacobian.imag], axis=1)
    blocks = np.einsum("nik,kl,njl->nij", stacked, covariance, stacked)
    largest = np.linalg.eigvalsh(0.5 * (blocks + blocks.transpose(0, 2, 1)))[:, -1]
    return np.sqrt(chi2_quantile(alpha, theta.size) * np.clip(largest, 0.0, None))


def _measure_jacobian(ratio: QuadraticRatio, theta: np.ndarray) -> np.ndarray:
    """∂z/∂θ (n, m, k) of z_m = a_m θ̃ / (b θ̃), exact."""
    tilde = np.append(theta, 1.0)
    k = theta.size
    top = np.einsum("nmj,j->nm", ratio.numerator, tilde)
    bottom = ratio.denominator @ tilde
    if np.any(bottom == 0):
        raise InputError("the measure's denominator vanishes at some frequency")
    return (
        ratio.numerator[:, :, :k] * bottom[:, None, None]
        - top[:, :, None] * ratio.denominator[:, None, :k]
    ) / (bottom**2)[:, None, None]
