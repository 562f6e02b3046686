"""The true system (Bombois (2013) §6.1), identification experiments and data sets.

Closed loop as in Figure 6.1: ``u = r − C_id y`` with S_id = 1/(1 + C_id G0),
so (6.2)–(6.3): y = G0 S_id r + S_id H0 e and u = S_id r − C_id S_id H0 e.
Open loop is ``controller=None`` (u = r). All signals start at rest (zero
initial conditions), which is what the predictor of
:meth:`PolynomialStructure.prediction_error` assumes too.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, replace
from typing import Any

import numpy as np
from scipy.signal import lfilter

from .checks import as_float_array, as_number
from .dataset import Dataset
from .errors import DimensionError, InputError, InputTypeError, UnstableModelError
from .models import ParametricModel
from .polynomials import (
    characteristic_polynomial,
    check_controller_dimensions,
    max_root_modulus,
    tf_to_polynomials,
)
from .structures import PolynomialStructure

__all__ = [
    "SETTINGS",
    "Dataset",
    "Experiment",
    "Plant",
    "closed_loop_polynomials",
    "simulate",
]


@dataclass(frozen=True)
class Plant:
    """The true system S: y = G(z, θ0) u + H(z, θ0) e, var(e) = σ_e² (6.1).

    Parameters
    ----------
    structure : PolynomialStructure
        The model structure that contains the true system.
    theta : array_like, shape (k,)
        True parameter vector θ0.
    noise_variance : float
        σ_e² ≥ 0.

    Raises
    ------
    UnstableModelError
        If G or H is unstable, or H has zeros outside the unit circle (H must be
        stable and inversely stable to be a noise model).
    """

    structure: PolynomialStructure
    theta: np.ndarray
    noise_variance: float

    def __post_init__(self) -> None:
        if not isinstance(self.structure, PolynomialStructure):
            raise InputTypeError(
                f"structure must be a PolynomialStructure (ARX, OE, ...), "
                f"got {type(self.structure).__name__}"
            )
        theta = self.structure.check_theta(self.theta)
        object.__setattr__(self, "theta", theta)
        variance = as_number(self.noise_variance, "noise_variance", lower=0.0)
        object.__setattr__(self, "noise_variance", variance)
        p = self.structure.polynomials(theta)
        checks = {
            "plant denominator A F": np.convolve(p["a"], p["f"]),
            "noise model denominator A D": np.convolve(p["a"], p["d"]),
            "noise model numerator C (H must be inversely stable)": p["c"],
        }
        for what, polynomial in checks.items():
            radius = max_root_modulus(polynomial)
            if radius >= 1.0:
                raise UnstableModelError(
                    f"theta gives an unstable {what}: largest root modulus {radius:.6g} >= 1"
                )

    def transfer_functions(self) -> tuple[Any, Any]:
        """G0 and H0 as ``control.TransferFunction`` (dt=True)."""
        return self.structure.transfer_functions(self.theta)

    @property
    def n_inputs(self) -> int:
        """Inputs of the system (1: the polynomial structures are SISO)."""
        return self.structure.n_inputs

    @property
    def n_outputs(self) -> int:
        """Outputs of the system (1)."""
        return self.structure.n_outputs


def closed_loop_polynomials(
    plant: Plant, controller: Any
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Transfer functions from r and e to y and u, as (num, den) in z⁻¹.

    With G0 = Bg/Ag, H0 = Nh/Dh, C_id = Nc/Dc and characteristic polynomial
    Ag Dc + Bg Nc: y = Bg Dc/(·) r + Ag Dc Nh/((·) Dh) e, and
    u = Ag Dc/(·) r − Ag Nc Nh/((·) Dh) e.

    Raises
    ------
    UnstableModelError
        If the closed loop [C_id G0] is unstable or ill-posed.
    """
    p = plant.structure.polynomials(plant.theta)
    bg, ag = p["b"], np.convolve(p["a"], p["f"])
    nh, dh = p["c"], np.convolve(p["a"], p["d"])
    nc, dc = tf_to_polynomials(controller, "controller")
    characteristic = characteristic_polynomial(bg, ag, nc, dc)
    if abs(characteristic[0]) < 1e-12:
        raise UnstableModelError(
            "controller: the loop is ill-posed (1 + G0(inf) C_id(inf) = 0); "
            "a plant with nk = 0 needs a strictly proper controller"
        )
    radius = max_root_modulus(characteristic / characteristic[0])
    if radius >= 1.0:
        raise UnstableModelError(
            f"controller does not stabilise the plant: closed-loop pole of modulus {radius:.6g}"
        )
    noise_den = np.convolve(characteristic, dh)
    return {
        "y_r": (np.convolve(bg, dc), characteristic),
        "y_e": (np.convolve(np.convolve(ag, dc), nh), noise_den),
        "u_r": (np.convolve(ag, dc), characteristic),
        "u_e": (-np.convolve(np.convolve(ag, nc), nh), noise_den),
    }


#: The identification settings of (6.6): closed loop (Fig. 6.1), open loop, and
#: the stealth excitation of Bombois (2013) §7.4.
SETTINGS = ("closed", "open", "stealth")


def _check_setting(setting: Any, controller_id: Any) -> str:
    """The setting, inferred from C_id when not given; a closed loop needs its C_id."""
    if setting is None:
        return "closed" if controller_id is not None else "open"
    if setting not in SETTINGS:
        raise InputError(f"setting must be one of {SETTINGS} or None, got {setting!r}")
    if setting == "open" and controller_id is not None:
        raise InputError("setting='open' takes no controller; pass controller_id=None")
    if setting == "closed" and controller_id is None:
        raise InputError(
            "setting='closed' needs controller_id, the C_id of the loop u = r − C_id y; "
            "for an open-loop experiment pass setting='open' or leave setting out"
        )
    return setting


def _check_noise(value: Any, n_outputs: int) -> tuple[Any, np.ndarray]:
    """(noise_variance as stored, the p×p covariance) from σ², p variances or a p×p matrix."""
    if value is None:
        raise InputError("noise_variance is required: σ_e² > 0 (a p×p covariance for p outputs)")
    if n_outputs == 1 or np.ndim(value) == 0:
        variance = as_number(value, "noise_variance", lower=0.0, lower_open=True)
        if n_outputs == 1:
            return variance, np.full((1, 1), variance)
        return variance * np.eye(n_outputs), variance * np.eye(n_outputs)
    matrix = as_float_array(value, "noise_variance", ndim=None)
    if matrix.shape == (n_outputs,):
        matrix = np.diag(matrix)
    if matrix.shape != (n_outputs, n_outputs):
        raise DimensionError(
            f"noise_variance must be a number, {n_outputs} variances or a "
            f"{n_outputs}x{n_outputs} covariance for {n_outputs} outputs, got shape {matrix.shape}"
        )
    if not np.allclose(matrix, matrix.T, rtol=1e-12, atol=0.0):
        raise InputError("noise_variance (a covariance matrix) must be symmetric")
    if np.linalg.eigvalsh(0.5 * (matrix + matrix.T)).min() <= 0:
        raise InputError("noise_variance (a covariance matrix) must be positive definite")
    return matrix, matrix


@dataclass(frozen=True, eq=False)
class Experiment:
    """An identification experiment to evaluate or design (Bombois (2013) §6.1, §7.1).

    The one carrier of an experiment's facts — the model and θ it is evaluated
    at (θ0, or θ_init in a design), the noise variance, the length N, the
    controller C_id running the loop, the setting and the sampling time —
    validated once and passed as ``experiment=`` to
    :func:`~casadi_oed.information_matrix`, :func:`~casadi_oed.least_costly_design`,
    the duration functions of :mod:`casadi_oed.design.duration`, the
    informativity checks and the diagnosis designs.

    Parameters
    ----------
    model : ParametricModel
        A :class:`PolynomialStructure` (ARX, OE, ...) or any other model
        (a :mod:`casadi_oed.nonlinear` prediction or ODE model).
    theta : array_like, shape (k,), optional
        θ; default the model's own (:attr:`ParametricModel.nominal_theta`), required
        for a polynomial structure, which carries none.
    noise_variance : float or array_like
        σ_e² > 0 for one output. For a model with p outputs: σ² (σ² I), p
        variances (a diagonal covariance) or a p×p symmetric positive definite
        covariance; :attr:`noise_covariance` is always the p×p matrix.
    n_samples : int, optional
        N; ``None`` for the duration functions, which vary N themselves.
    controller_id : control.TransferFunction, (num, den) in z⁻¹, float or None
        C_id of the loop u = r − C_id y; ``None`` is no controller. Keyword only.
    setting : {"closed", "open", "stealth"} or None
        ``None`` (default): ``"closed"`` when ``controller_id`` is given, else
        ``"open"``. ``"open"`` forbids a controller, ``"closed"`` needs one;
        ``"stealth"`` is Bombois (2013) §7.4 (C_id optional). A model other
        than a polynomial structure has no closed loop here (its experiment is
        a simulation driven by its inputs): only ``"open"`` or ``None``, without
        a controller. Keyword only.
    sampling_time : float, optional
        Ts in seconds; ``None`` is unspecified (python-control's ``dt=True``,
        frequencies in rad/sample). Keyword only.

    Two experiments compare equal only when they are the same object (θ is an
    array and C_id may be a transfer function: compare the fields you mean).

    Raises
    ------
    InputError, InputTypeError
        Bad θ, noise variance, N, sampling time or setting (text, booleans, NaN,
        negative or non-integer counts are refused by name), a controller with
        ``setting="open"`` or none with ``setting="closed"``.
    DimensionError
        θ of the wrong length, a covariance of the wrong shape, a MIMO controller.
    UnstableModelError
        If C_id does not stabilise G(θ) (or the loop is ill-posed).
    """

    model: ParametricModel
    theta: Any = None
    noise_variance: Any = None
    n_samples: int | None = None
    _: KW_ONLY
    controller_id: Any = None
    setting: str | None = None
    sampling_time: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.model, ParametricModel):
            raise InputTypeError(
                f"model must be a ParametricModel (a PolynomialStructure such as ARX or OE, "
                f"or a casadi_oed.nonlinear model), got {type(self.model).__name__}"
            )
        theta = self.theta if self.theta is not None else self.model.nominal_theta
        if theta is None:
            raise InputError(
                f"theta is required: {self.model!r} carries no parameter values of its own"
            )
        object.__setattr__(self, "theta", self.model.check_theta(theta))
        stored, _ = _check_noise(self.noise_variance, self.model.n_outputs)
        object.__setattr__(self, "noise_variance", stored)
        if self.n_samples is not None:
            object.__setattr__(self, "n_samples", _check_length(self.n_samples))
        if self.sampling_time is not None:
            ts = as_number(self.sampling_time, "sampling_time", lower=0.0, lower_open=True)
            object.__setattr__(self, "sampling_time", ts)
        if self.controller_id is not None:
            check_controller_dimensions(
                self.controller_id, "controller_id", self.model.n_inputs, self.model.n_outputs
            )
        if not isinstance(self.model, PolynomialStructure) and (
            self.setting not in (None, "open") or self.controller_id is not None
        ):
            raise InputError(
                f"setting must be 'open' or None and controller_id None for a "
                f"{type(self.model).__name__}: only the polynomial structures have the closed "
                f"loop of Fig. 6.1, got setting={self.setting!r}"
            )
        object.__setattr__(self, "setting", _check_setting(self.setting, self.controller_id))
        if self.controller_id is not None:
            closed_loop_polynomials(self.plant, self.controller_id)

    @classmethod
    def from_plant(
        cls,
        plant: Plant,
        n_samples: int | None = None,
        *,
        controller_id: Any = None,
        setting: str | None = None,
        sampling_time: float | None = None,
    ) -> Experiment:
        """The experiment on the true system: its structure, θ0 and σ_e² (> 0 here)."""
        if not isinstance(plant, Plant):
            raise InputTypeError(f"plant must be a Plant, got {type(plant).__name__}")
        return cls(
            plant.structure,
            plant.theta,
            plant.noise_variance,
            n_samples,
            controller_id=controller_id,
            setting=setting,
            sampling_time=sampling_time,
        )

    @classmethod
    def from_estimate(
        cls,
        estimate: Any,
        n_samples: int | None = None,
        *,
        controller_id: Any = None,
        setting: str | None = None,
    ) -> Experiment:
        """The experiment designed around an identified model: θ_init = θ̂, σ_e² = σ̂_e², Ts of
        the data (an :class:`~casadi_oed.Estimate`)."""
        for name in ("structure", "theta", "noise_variance"):
            if not hasattr(estimate, name):
                raise InputTypeError(
                    f"estimate must be a casadi_oed.Estimate, got {type(estimate).__name__}"
                )
        return cls(
            estimate.structure,
            estimate.theta,
            estimate.noise_variance,
            n_samples,
            controller_id=controller_id,
            setting=setting,
            sampling_time=getattr(estimate, "sampling_time", None),
        )

    def with_samples(self, n_samples: int | None) -> Experiment:
        """The same experiment with N = ``n_samples``."""
        return replace(self, n_samples=n_samples)

    def require_samples(self, what: str) -> int:
        """N, or an InputError saying that ``what`` needs it."""
        if self.n_samples is None:
            raise InputError(
                f"{what} needs experiment.n_samples (N); use experiment.with_samples(N)"
            )
        return self.n_samples

    @property
    def structure(self) -> PolynomialStructure:
        """The model as a :class:`PolynomialStructure`.

        Raises
        ------
        InputTypeError
            If the model is not one (the frequency-domain tools of chapters 6–7
            need G and H).
        """
        if not isinstance(self.model, PolynomialStructure):
            raise InputTypeError(
                f"this needs a polynomial model structure (ARX, OE, ...); the experiment's "
                f"model is a {type(self.model).__name__}"
            )
        return self.model

    @property
    def plant(self) -> Plant:
        """The system (structure, θ, σ_e²) as a :class:`Plant` (polynomial models)."""
        return Plant(self.structure, self.theta, self.noise_variance)

    @property
    def noise_covariance(self) -> np.ndarray:
        """The p×p noise covariance (1×1 [σ_e²] for one output)."""
        return _check_noise(self.noise_variance, self.model.n_outputs)[1]

    @property
    def n_inputs(self) -> int:
        """Inputs of the model."""
        return self.model.n_inputs

    @property
    def n_outputs(self) -> int:
        """Outputs of the model."""
        return self.model.n_outputs


def _check_length(value: Any) -> int:
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise InputTypeError(
            f"n_samples (N) must be a positive integer, got {type(value).__name__} {value!r}"
        )
    if value < 1:
        raise InputError(f"n_samples (N) must be a positive integer, got {value!r}")
    return int(value)


def simulate(
    plant: Plant,
    r: Any,
    *,
    controller: Any = None,
    rng: np.random.Generator | int | None = None,
    noise: Any = None,
    sampling_time: float | None = None,
) -> Dataset:
    """Run an identification experiment on the true system.

    Parameters
    ----------
    plant : Plant
        The true system.
    r : array_like, shape (N,)
        Excitation. In open loop (``controller=None``) it is the input u; in
        closed loop it is added to the controller output, u = r − C_id y.
    controller : control.TransferFunction or (num, den) or float, optional
        The identification controller C_id (discrete time).
    rng : numpy.random.Generator or int, optional
        Source of the white noise e ~ N(0, σ_e²). Required unless ``noise`` is
        given or σ_e² = 0.
    noise : array_like, shape (N,), optional
        The noise realisation e itself (for reproducing a run exactly).
    sampling_time : float, optional
        Ts in seconds, recorded in the Dataset (models identified from it carry it).

    Returns
    -------
    Dataset
        u, y, r and the noise e used, plus the experiment description: C_id,
        Ts (``None`` when not given) and the plant's σ_e² as ``noise_variance``.
    """
    if not isinstance(plant, Plant):
        raise InputTypeError(f"plant must be a Plant, got {type(plant).__name__}")
    if controller is not None:
        check_controller_dimensions(controller, "controller", plant.n_inputs, plant.n_outputs)
    r = as_float_array(r, "r")
    if r.size < 1:
        raise DimensionError("r must contain at least one sample")
    if noise is not None:
        e = as_float_array(noise, "noise")
        if e.size != r.size:
            raise DimensionError(f"noise has {e.size} samples but r has {r.size}")
    elif plant.noise_variance == 0.0:
        e = np.zeros_like(r)
    else:
        if rng is None:
            raise InputError(
                "rng is required (a numpy Generator or a seed) when noise_variance > 0"
            )
        generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        e = np.sqrt(plant.noise_variance) * generator.standard_normal(r.size)
    if controller is None:
        p = plant.structure.polynomials(plant.theta)
        u = r.copy()
        y = lfilter(p["b"], np.convolve(p["a"], p["f"]), u) + lfilter(
            p["c"], np.convolve(p["a"], p["d"]), e
        )
    else:
        loop = closed_loop_polynomials(plant, controller)
        y = lfilter(*loop["y_r"], r) + lfilter(*loop["y_e"], e)
        u = lfilter(*loop["u_r"], r) + lfilter(*loop["u_e"], e)
    controller_polys = None if controller is None else tf_to_polynomials(controller, "controller")
    return Dataset(
        u=u,
        y=y,
        r=r,
        noise=e,
        controller=controller_polys,
        sampling_time=sampling_time,
        noise_variance=plant.noise_variance,
    )
