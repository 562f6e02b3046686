"""MISO prediction-error estimate of one module of a network: direct and two-stage methods.

Bombois (2013) §11.3 and J.21. The output is w_j − r_j (its own excitation is
known), the inputs are the predictor inputs w_D; a MISO structure
(:mod:`casadi_oed.multivariable.miso`, one B_k/F_k per predictor input) is
fitted by prediction error.

*Direct*: the measured w_D themselves; the noise model must be full order
(C/D of a MISO Box–Jenkins, or none when the output disturbance is white), and
P_θ is (6.7) of the fit.

*Two-stage*: each predictor input is first projected on the instruments r
(:func:`casadi_oed.network.instruments`) by a long FIR least-squares fit (with a
few leads, :class:`TwoStageSettings`), then
an output-error model is fitted with the projections as inputs. The residual
of that fit is coloured (it holds the unprojected parts of the inputs), so P_θ
is the sandwich M⁻¹ Q M⁻¹ with M = Σ ψ ψᵀ and Q = N Σ_τ R_ψ(τ) R_ε(τ) — ψ is a
function of r only and ε of the disturbances only, so the long-run covariance
of ψ_t ε_t is the sum of products of their autocovariances. ε is the
structural residual w_j − r_j − Ĝ w_D with the measured inputs: with the
leads in the projection, the projection error drops out to first order, as in
two-stage least squares.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import toeplitz

from ..checks import as_flag, check_fields, count, known_fields
from ..dataset import Dataset
from ..errors import DimensionError, InputError, InputTypeError
from ..multivariable import MISOPolynomial, MultivariableEstimate, identify_multivariable
from ..multivariable.pem import MultivariableSettings
from .model import Network
from .paths import path_through
from .selection import Method, _method, check_predictor_inputs, instruments, target_and_inputs
from .simulation import NetworkData

__all__ = ["ModuleEstimate", "TwoStageSettings", "identify_module"]


@known_fields
@dataclass(frozen=True)
class TwoStageSettings:
    """Settings of the two-stage method.

    Parameters
    ----------
    projection_taps : int
        FIR length (lags 0 … taps − 1) of the projection of each predictor input
        on each instrument: long enough for the impulse responses from r to the
        inputs to die out, short enough that the fitted noise (a fraction
        taps × instruments / N of the unprojected part) stays small — that
        fraction biases the estimate towards the direct regression.
    projection_leads : int
        Future samples r(t + 1) … r(t + leads) also in the projection. Their
        true coefficients are zero, but with them the projection residual is
        orthogonal to the leads as well, which the output-error filtering of the
        second stage reads (the error of the projection then drops out of the
        estimate to first order, as in two-stage least squares, and the
        sandwich covariance with the structural residual holds).
    covariance_lags : int
        Lags τ of the autocovariances summed in the sandwich covariance.
    """

    projection_taps: int = 20
    projection_leads: int = 20
    covariance_lags: int = 40

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "projection_taps": count(1),
                "projection_leads": count(0),
                "covariance_lags": count(0),
            },
        )


@dataclass(frozen=True)
class ModuleEstimate:
    """The MISO estimate around one target module.

    Attributes
    ----------
    source, target : str
        The target module's arrow.
    method : Method
    predictor_inputs : tuple of str
        The inputs of the MISO structure, in its input order.
    estimate : MultivariableEstimate
        The fit (for the two-stage method its covariance is the sandwich).
    """

    source: str
    target: str
    method: Method
    predictor_inputs: tuple[str, ...]
    estimate: MultivariableEstimate

    @property
    def module_parameters(self) -> np.ndarray:
        """Indices in θ of the source's b and f coefficients."""
        owner = self.estimate.structure.input_of_parameter()
        column = self.predictor_inputs.index(self.source)
        return np.array([k for k, o in enumerate(owner) if o == column], dtype=int)

    @property
    def covariance(self) -> np.ndarray:
        """P_θ of the module's own parameters (:attr:`module_parameters`)."""
        index = self.module_parameters
        return self.estimate.covariance[np.ix_(index, index)]

    def frequency_response(self, omega: Any) -> np.ndarray:
        """Ĝ_target,source(e^{jω}), (F,)."""
        response, _ = self.estimate.freqresp(omega)
        return response[:, 0, self.predictor_inputs.index(self.source)]

    def frequency_variance(self, omega: Any) -> np.ndarray:
        """Var Re Ĝ and Var Im Ĝ of the module, (F, 2), from P_θ and ∂G/∂θ."""
        d_g, _ = self.estimate.structure.gradients(self.estimate.theta, omega)
        d_g = d_g[:, :, 0, self.predictor_inputs.index(self.source)]
        parts = np.stack([d_g.real, d_g.imag], axis=2)  # (k, F, 2)
        return np.einsum("kfc,kl,lfc->fc", parts, self.estimate.covariance, parts)


def _signals(data: NetworkData, target: str, inputs: tuple[str, ...]) -> tuple[Any, Any]:
    if not isinstance(data, NetworkData):
        raise InputTypeError(f"data must be a NetworkData, got {type(data).__name__}")
    if data.w.ndim != 2:
        raise DimensionError(f"data.w must be (N, L) (one run), got shape {data.w.shape}")
    j = data.column(target)
    u = data.w[:, [data.column(node) for node in inputs]]
    return u, data.w[:, j] - data.r[:, j]


def _check_noise_model(
    network: Network, target: str, inputs: tuple[str, ...], structure: MISOPolynomial
) -> None:
    """The direct method's noise model must contain the output disturbance's."""
    measured = (*inputs, target)
    reaching = [
        node
        for node in network.nodes
        if node not in measured
        and (network.is_noisy(node) or node in network.excited)
        and path_through(network.successors(), node, {target}, lambda n: n not in measured)
        is not None
    ]
    numerator, denominator = network.noise_polynomials(target)
    needed = (np.trim_zeros(numerator, "b").size - 1, np.trim_zeros(denominator, "b").size - 1)
    has = (structure.nc, structure.nd)
    if structure.na:
        raise InputError(
            "the direct method needs the module and noise parametrised apart: use a MISOBJ "
            f"or MISOOE structure, got {structure!r}"
        )
    if reaching and has == (0, 0):
        raise InputError(
            f"the direct method needs a full-order noise model: the disturbances of the "
            f"unmeasured nodes {reaching} reach the output {target!r}, so its disturbance is "
            f"not white; use a MISOBJ with nc, nd > 0 (got {structure!r})"
        )
    if not reaching and (has[0] < needed[0] or has[1] < needed[1]):
        raise InputError(
            f"the direct method needs a full-order noise model: H_{target} has numerator "
            f"order {needed[0]} and denominator order {needed[1]}, the structure has nc = "
            f"{has[0]}, nd = {has[1]}"
        )


def _project_on_instruments(
    signals: np.ndarray, excitation: np.ndarray, taps: int, leads: int
) -> np.ndarray:
    """Least-squares projection of each column of ``signals`` on r(t + leads) … r(t − taps + 1)."""
    n = signals.shape[0]
    columns = []
    for m in range(excitation.shape[1]):
        columns.append(toeplitz(excitation[:, m], np.zeros(taps)))
        if leads:
            ahead = toeplitz(excitation[::-1, m], np.zeros(leads + 1))[::-1, 1:]
            columns.append(ahead)
    regressors = np.hstack(columns)
    if regressors.shape[1] >= n:
        raise DimensionError(
            f"the projection needs more samples ({n}) than FIR coefficients "
            f"({regressors.shape[1]}); lower TwoStageSettings.projection_taps"
        )
    # Normal equations: the FIR regressors of white-ish excitations are well conditioned,
    # and this is several times faster than an SVD-based lstsq on N × (instruments · taps).
    gram = regressors.T @ regressors
    try:
        coefficients = np.linalg.solve(gram, regressors.T @ signals)
    except np.linalg.LinAlgError:
        coefficients, *_ = np.linalg.lstsq(regressors, signals, rcond=None)
    return regressors @ coefficients


def _autocovariances(signal: np.ndarray, lags: int) -> np.ndarray:
    """(1/N) Σ_t x_t x_{t−τ}ᵀ for τ = 0 … lags, shape (lags + 1, k, k)."""
    n = signal.shape[0]
    return np.stack([signal[lag:].T @ signal[: n - lag] / n for lag in range(lags + 1)])


def _sandwich(
    structure: MISOPolynomial,
    theta: np.ndarray,
    projected: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    lags: int,
) -> np.ndarray:
    """M⁻¹ Q M⁻¹ with Q = N Σ_τ R_ψ(τ) R_ε(τ): ψ (from r) and ε (from e) are independent.

    The long-run covariance of g_t = ψ_t ε_t is then the sum of the products of
    the two autocovariances, each estimated on its own (a rectangular window,
    no Bartlett shrinkage needed).
    """
    _, psi = structure.prediction_error_and_gradient(theta, projected, y[:, None])
    psi = psi[:, 0, :]
    residual = y - structure.simulate(theta, u)[:, 0]
    r_psi = _autocovariances(psi, lags)
    r_eps = _autocovariances(residual[:, None], lags)[:, 0, 0]
    moment = r_psi[0] * r_eps[0]
    for lag in range(1, lags + 1):
        moment = moment + r_eps[lag] * (r_psi[lag] + r_psi[lag].T)
    n = y.size
    bread = np.linalg.inv(psi.T @ psi / n)
    covariance = bread @ moment @ bread / n
    return (covariance + covariance.T) / 2


def identify_module(
    network: Network,
    data: NetworkData,
    structure: MISOPolynomial,
    *,
    source: str,
    target: str,
    predictor_inputs: Iterable[str],
    method: Method = Method.DIRECT,
    settings: TwoStageSettings | None = None,
    require_consistency: bool = True,
    pem_settings: MultivariableSettings | None = None,
) -> ModuleEstimate:
    """Estimate the module source → target with a MISO structure on the predictor inputs.

    Parameters
    ----------
    network : Network
        The known topology (its modules are used only by the informativity check).
    data : NetworkData
        One experiment: w (N, L) and r.
    structure : MISOPolynomial
        One input per predictor input, in the network's node order.
    source, target : str
    predictor_inputs : collection of str
    method : Method
    settings : TwoStageSettings, optional
    require_consistency : bool
        True: refuse predictor inputs that fail a condition (named); False: fit
        anyway (the estimate then tends to the immersed module).
    pem_settings : MultivariableSettings, optional

    Raises
    ------
    InputError
        A failing consistency condition, or a noise model that is not full order.
    NotInformativeError
        The excitation does not reach the regressors.
    """
    method = _method(method)
    source, target, inputs = target_and_inputs(network, source, target, predictor_inputs)
    settings = TwoStageSettings() if settings is None else settings
    if not isinstance(settings, TwoStageSettings):
        raise InputTypeError(f"settings must be a TwoStageSettings, got {type(settings).__name__}")
    if not isinstance(structure, MISOPolynomial) or structure.n_inputs != len(inputs):
        raise InputTypeError(
            f"structure must be a MISO structure with {len(inputs)} inputs (one per predictor "
            f"input {list(inputs)}), got {structure!r}"
        )
    if as_flag(require_consistency, "require_consistency"):
        check_predictor_inputs(network, source, target, inputs, method=method)
        if method is Method.DIRECT:
            _check_noise_model(network, target, inputs, structure)
    u, y = _signals(data, target, inputs)
    if method is Method.DIRECT:
        fit = identify_multivariable(structure, Dataset(u, y), settings=pem_settings)
        return ModuleEstimate(source, target, method, inputs, fit)
    chosen = instruments(network, target, inputs)
    if not chosen:
        raise InputError(
            f"the two-stage method has no instrument: none of the excited nodes "
            f"{list(network.excited)} can be projected on without correlating with w_{target}"
        )
    excitation = data.r[:, [data.column(node) for node in chosen]]
    projected = _project_on_instruments(
        u, excitation, settings.projection_taps, settings.projection_leads
    )
    fit = identify_multivariable(structure, Dataset(projected, y), settings=pem_settings)
    covariance = _sandwich(structure, fit.theta, projected, u, y, settings.covariance_lags)
    fit = dataclasses.replace(fit, covariance=covariance, information=None)
    return ModuleEstimate(source, target, method, inputs, fit)
