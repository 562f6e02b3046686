"""The abstract multivariable model structure of prediction-error identification.

A multivariable structure maps θ ∈ R^k to a model with m inputs and p outputs,

    y(t) = G(q, θ) u(t) + H(q, θ) e(t),     e white, E e eᵀ = Λ (p × p),

with G (p × m) and H (p × p) matrices of discrete-time transfer functions and H
monic (H(∞) = I), so that the one-step-ahead predictor is
ŷ(t | t−1, θ) = (I − H⁻¹) y(t) + H⁻¹ G u(t) and the prediction error is
ε(t, θ) = H⁻¹ (y − G u) (Bombois (2013) §6.1, written for vectors). The
identification criterion, the covariance P_θ = (Σ_t ψ_t Λ⁻¹ ψ_tᵀ)⁻¹ — (6.7) with
the scalar σ_e² replaced by the matrix Λ — and the frequency-response uncertainty
only need what :class:`MultivariableStructure` declares; each concrete structure
(MIMO ARX, MISO polynomial models, innovations state space) documents its θ
layout in its class docstring.

Conventions every subclass keeps:

* signals are arrays u of shape (N, m) and y of shape (N, p), sample-major;
* every signal starts at rest (zero initial conditions), as the SISO structures
  of :mod:`casadi_oed.structures` assume;
* frequencies ω are in rad/sample; responses are stacked frequency-major,
  G of shape (F, p, m), H of shape (F, p, p);
* ψ(t) = ∂ŷ(t | t−1, θ)/∂θ = −∂ε(t, θ)/∂θ, the sign of the ψ of (6.7).
"""

from __future__ import annotations

from abc import abstractmethod
from typing import Any

import numpy as np

from ..checks import as_float_array
from ..errors import DimensionError
from ..models import ParametricModel

__all__ = ["MultivariableStructure"]


class MultivariableStructure(ParametricModel):
    """A model structure θ ↦ (G(q, θ), H(q, θ)) with several inputs and outputs.

    Abstract base class: a concrete structure defines :attr:`n_inputs`,
    :attr:`n_outputs`, :attr:`n_params`, :attr:`longest_lag`, the predictor
    (:meth:`prediction_error_and_gradient`), the noise-free response
    (:meth:`simulate`), the frequency responses and their θ-gradients
    (:meth:`freqresp`, :meth:`gradients`), a linear start (:meth:`initial_theta`),
    the predictor stability test (:meth:`predictor_is_stable`) and its JSON
    description (:meth:`to_dict`, whose loader it registers with
    :func:`casadi_oed.models.register_model_kind`). Its docstring states the
    layout of θ; :attr:`parameter_names` names every entry.

    The generic parts — :meth:`check_theta`, :meth:`check_signals`,
    :meth:`check_omega`, :meth:`prediction_error`, :meth:`transient_length`,
    :meth:`theta_scale` and equality through :meth:`to_dict` — are implemented
    here; a subclass may refine them.
    """

    @property
    @abstractmethod
    def n_inputs(self) -> int:
        """Number m of inputs u."""

    @property
    @abstractmethod
    def n_outputs(self) -> int:
        """Number p of outputs y (and of noise sources e: H is p × p)."""

    @property
    @abstractmethod
    def longest_lag(self) -> int:
        """Samples of start-up: the largest delay at which u or y enters the predictor.

        An experiment must be longer than this for the prediction error to use
        any data; identification asks for several times more.
        """

    def transient_length(self, theta: Any) -> int:
        """First sample from which the predictor's start-up transient has died out.

        ψ(t) and ε(t) depend on the unknown signals before t = 0 only through
        this transient; informativity is judged on the samples after it. The
        default, :attr:`longest_lag`, is exact for predictors with finite memory
        (ARX, FIR); structures whose predictor has poles override it.
        """
        return int(self.longest_lag)

    def theta_scale(self, input_scale: np.ndarray, output_scale: np.ndarray) -> np.ndarray | None:
        """Factors s (k,) such that θ/s is the model of u/input_scale, y/output_scale.

        ``input_scale`` (m,) and ``output_scale`` (p,) divide each channel. The
        prediction-error method uses this to bring data of extreme magnitude to
        O(1) before forming Gram matrices. The default None says the structure
        cannot rescale θ channel by channel; the data are then used as they are.
        """
        return None

    def check_theta(self, theta: Any, name: str = "theta") -> np.ndarray:
        """Return θ as a finite float vector of length :attr:`n_params` or raise.

        Raises
        ------
        InputError, InputTypeError
            If θ holds text, NaN or inf.
        DimensionError
            If θ does not have :attr:`n_params` entries; the message lists the names.
        """
        return super().check_theta(theta, name)

    def check_signals(self, u: Any, y: Any = None) -> tuple[np.ndarray, np.ndarray | None]:
        """Return u as (N, m) and y as (N, p) float arrays, or raise.

        A one-dimensional u (or y) is accepted as one channel when the structure
        has one input (or one output).

        Raises
        ------
        DimensionError
            If the number of columns differs from :attr:`n_inputs` /
            :attr:`n_outputs` or u and y have different lengths; the message
            names the channel counts.
        """
        u = _as_channels(u, "u", self.n_inputs, "input", self)
        if y is None:
            return u, None
        y = _as_channels(y, "y", self.n_outputs, "output", self)
        if y.shape[0] != u.shape[0]:
            raise DimensionError(
                f"u has {u.shape[0]} samples but y has {y.shape[0]}; they must match"
            )
        return u, y

    @staticmethod
    def check_omega(omega: Any) -> np.ndarray:
        """Return ω as a finite one-dimensional float array (rad/sample) or raise."""
        return as_float_array(np.atleast_1d(omega), "omega", ndim=1)

    def prediction_error(self, theta: Any, u: Any, y: Any) -> np.ndarray:
        """ε(t, θ) = H⁻¹(y − G u) of shape (N, p), zero initial conditions.

        The default takes the first output of
        :meth:`prediction_error_and_gradient`; structures with a cheaper error
        alone override it.
        """
        return self.prediction_error_and_gradient(theta, u, y)[0]

    @abstractmethod
    def prediction_error_and_gradient(
        self, theta: Any, u: Any, y: Any
    ) -> tuple[np.ndarray, np.ndarray]:
        """ε(t, θ) of shape (N, p) and ψ(t) = −∂ε/∂θ of shape (N, p, k).

        u is (N, m) and y is (N, p); all filters start at rest.
        """

    @abstractmethod
    def simulate(self, theta: Any, u: Any) -> np.ndarray:
        """Noise-free output G(q, θ) u of shape (N, p) for u of shape (N, m), from rest."""

    @abstractmethod
    def freqresp(self, theta: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """G(e^{jω}, θ) of shape (F, p, m) and H(e^{jω}, θ) of shape (F, p, p)."""

    @abstractmethod
    def gradients(self, theta: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """∂G/∂θ of shape (k, F, p, m) and ∂H/∂θ of shape (k, F, p, p), complex."""

    @abstractmethod
    def initial_theta(self, u: Any, y: Any) -> np.ndarray:
        """A linear (least-squares or instrumental-variable) estimate to start from."""

    @abstractmethod
    def predictor_is_stable(self, theta: Any) -> bool:
        """True when the predictor filters (H⁻¹ and H⁻¹G) are stable at θ."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description with a ``"model"`` key naming the registered kind."""

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.to_dict() == self.to_dict()

    def __hash__(self) -> int:
        return hash(repr(sorted(self.to_dict().items(), key=lambda item: item[0])))


def _as_channels(
    value: Any, name: str, channels: int, kind: str, structure: MultivariableStructure
) -> np.ndarray:
    """``value`` as an (N, channels) float array; a vector is one channel."""
    array = as_float_array(value, name, ndim=None)
    if array.ndim == 1 and channels == 1:
        array = array[:, None]
    if array.ndim != 2 or array.shape[1] != channels:
        columns = "a vector" if array.ndim == 1 else f"shape {array.shape}"
        raise DimensionError(
            f"{name} must have shape (N, {channels}): {structure!r} has {channels} "
            f"{kind}(s), got {columns}"
        )
    return array
