"""Performance measures J(G, C, ω) of a closed loop, as ratios of quadratic forms in θ.

Bombois (2013) §6.2.2: the performance of the loop [C G] at a frequency ω is the modulus of a
weighted closed-loop transfer function, e.g. the weighted sensitivity (6.10)
W/(1 + GC), or the largest singular value (6.12) of the weighted four-block matrix
(6.11)

    T(G, C) = W_l [GC G; C 1] W_r / (1 + GC),   W_l = diag(W_l1, W_l2), W_r = diag(W_r1, W_r2).

For every structure of :mod:`casadi_oed.structures`, G(e^{jω}, θ) = (Z_N θ)/(1 + Z_D θ)
is linear-fractional in θ (``PolynomialStructure.plant_fraction``). With
θ̃ = [θ; 1] and the controller C = C_num/C_den, each measure here is therefore

    J(θ)² = Σ_i |a_i θ̃|² / |b θ̃|²                                            (∗)

with complex rows a_i, b ∈ C^{k+1} per frequency; b θ̃ = C_den (1 + Z_D θ) + C_num Z_N θ
is the closed-loop characteristic polynomial on the unit circle (up to the fixed
factor of the weights), so a controller with an integrator (C_den(1) = 0) is fine.
(∗) gives, with the real symmetric matrices N = Re Σ a_iᴴ a_i and D = Re bᴴ b,

    J(θ)² ≤ ζ   ⇔   θ̃ᵀ (N − ζ D) θ̃ ≤ 0          (when b θ̃ ≠ 0),

which is the quadratic form the S-lemma turns into the exact LMI (6.17), and which
the experiment-design constraint (7.6) reuses with the ellipsoid's information
matrix as decision variable. For the four-block matrix the SISO structure is rank
one, T = W_l [G; 1] [C 1] W_r / (1 + GC), so σ_max(T) = ‖W_l [G; 1]‖ ‖[C 1] W_r‖ / |1 + GC|
and (∗) has two numerator rows.

Weights are a number, a ``control.TransferFunction`` (``dt=True``), a
``(numerator, denominator)`` pair in z⁻¹ (ascending) or an array of (complex)
values on the frequency grid. Frequencies are in rad/sample.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import control
import numpy as np

from .checks import as_frequencies, known_fields
from .errors import DimensionError, InputError, InputTypeError
from .polynomials import controller_response, polynomial_on_circle, tf_to_polynomials

__all__ = [
    "ComplementarySensitivity",
    "ControlSensitivity",
    "FourBlock",
    "Measure",
    "ProcessSensitivity",
    "QuadraticRatio",
    "RelativeModelError",
    "Sensitivity",
    "check_weight",
    "weight_response",
]


def weight_response(weight: Any, omega: Any, name: str = "weight") -> np.ndarray:
    """Frequency response of a weight on ``omega``.

    Parameters
    ----------
    weight : number, control.TransferFunction, (num, den) tuple or array_like
        A (real or complex) constant, a discrete system (``dt=True``), a
        ``(numerator, denominator)`` pair in z⁻¹ ascending, or the values of the
        weight on ``omega`` (a list or array of length ``len(omega)``).
    omega : array_like, shape (n,)
    name : str
        Argument name for error messages.

    Returns
    -------
    numpy.ndarray, complex, shape (n,)
    """
    omega = as_frequencies(omega)
    if isinstance(weight, bool):
        raise InputTypeError(f"{name} must be a number, a TransferFunction or values, got bool")
    if isinstance(weight, int | float | complex | np.number):
        value = complex(weight)
        if not np.isfinite(value):
            raise InputError(f"{name} must be finite, got {weight}")
        return np.full(omega.size, value)
    if isinstance(weight, control.TransferFunction | control.StateSpace | tuple):
        numerator, denominator = tf_to_polynomials(weight, name)
        return polynomial_on_circle(numerator, omega) / polynomial_on_circle(denominator, omega)
    if isinstance(weight, list | np.ndarray):
        try:
            values = np.asarray(weight, dtype=complex)
        except (TypeError, ValueError) as error:
            raise InputTypeError(f"{name} values must be numeric") from error
        if values.shape != omega.shape:
            raise DimensionError(
                f"{name} given as values must have one entry per frequency, shape "
                f"{omega.shape}, got shape {values.shape}"
            )
        if not np.all(np.isfinite(values)):
            raise InputError(f"{name} contains NaN or infinite values; only finite allowed")
        return values
    raise InputTypeError(
        f"{name} must be a number, a control.TransferFunction (dt=True), a (num, den) pair "
        f"in z^-1 or an array of values on omega, got {type(weight).__name__}"
    )


def check_weight(weight: Any, name: str = "weight") -> Any:
    """``weight`` unchanged if :func:`weight_response` can evaluate it, else a named error.

    Called when a measure is built, so a weight given as text, a bool or NaN fails
    there rather than at the first evaluation. Values on a grid are checked for
    type and finiteness only (their length is checked against ``omega`` later).
    """
    probe = np.array([0.1]) if not isinstance(weight, list | np.ndarray) else None
    if probe is None:
        size = np.size(np.asarray(weight, dtype=object))
        probe = np.linspace(0.1, 3.0, max(size, 1))
        if size == 0:
            raise InputError(f"{name} given as values must not be empty")
    weight_response(weight, probe, name)
    return weight


def _theta_tilde(theta: Any, n: int, k: int) -> np.ndarray:
    theta = np.asarray(theta, dtype=float)
    if theta.shape[-1:] != (k,):
        raise DimensionError(f"theta must have {k} entries on its last axis, got {theta.shape}")
    if theta.ndim == 1:
        theta = np.broadcast_to(theta, (n, k))
    if theta.shape[-2] != n:
        raise DimensionError(
            f"theta of shape {theta.shape} must be (k,) or (..., n, k) with n = {n} frequencies"
        )
    ones = np.ones((*theta.shape[:-1], 1))
    return np.concatenate([theta, ones], axis=-1)


@dataclass(frozen=True, eq=False)
class QuadraticRatio:
    """J(θ)² = Σ_i |a_i θ̃|² / |b θ̃|² with θ̃ = [θ; 1], per frequency (form (∗)).

    Parameters
    ----------
    omega : numpy.ndarray, shape (n,)
    numerator : numpy.ndarray, complex, shape (n, m, k + 1)
        The rows a_i.
    denominator : numpy.ndarray, complex, shape (n, k + 1)
        The row b.
    """

    omega: np.ndarray
    numerator: np.ndarray
    denominator: np.ndarray

    @property
    def n_params(self) -> int:
        """k, the number of parameters (θ̃ has k + 1 entries)."""
        return self.denominator.shape[-1] - 1

    def forms(self) -> tuple[np.ndarray, np.ndarray]:
        """Real symmetric N = Re Σ a_iᴴ a_i and D = Re bᴴ b, shape (n, k+1, k+1) each."""
        a, b = self.numerator, self.denominator
        numerator = np.einsum("nmi,nmj->nij", a.conj(), a).real
        denominator = (b.conj()[:, :, None] * b[:, None, :]).real
        return numerator, denominator

    def constraint_matrix(self, zeta: Any) -> np.ndarray:
        """A_ζ = N − ζ D: J(θ)² ≤ ζ ⇔ θ̃ᵀ A_ζ θ̃ ≤ 0 (with b θ̃ ≠ 0); ζ scalar or (n,)."""
        numerator, denominator = self.forms()
        zeta = np.broadcast_to(np.asarray(zeta, dtype=float), self.omega.shape)
        return numerator - zeta[:, None, None] * denominator

    def squared_parts(self, theta: Any) -> tuple[np.ndarray, np.ndarray]:
        """Σ_i |a_i θ̃|² and |b θ̃|² for θ of shape (k,) or (..., n, k)."""
        tilde = _theta_tilde(theta, self.omega.size, self.n_params)
        top = np.abs(np.einsum("nmj,...nj->...nm", self.numerator, tilde)) ** 2
        bottom = np.abs(np.einsum("nj,...nj->...n", self.denominator, tilde)) ** 2
        return top.sum(axis=-1), bottom

    def evaluate(self, theta: Any) -> np.ndarray:
        """J(θ) at each frequency (``inf`` where the denominator vanishes)."""
        top, bottom = self.squared_parts(theta)
        with np.errstate(divide="ignore", invalid="ignore"):
            value = np.sqrt(top / bottom)
        return np.where(bottom > 0, value, np.inf)

    def congruence(self, transform: np.ndarray) -> QuadraticRatio:
        """The same ratio in coordinates x̃ with θ̃ = transform · x̃ ((k+1) × (k'+1))."""
        return QuadraticRatio(self.omega, self.numerator @ transform, self.denominator @ transform)


@dataclass(frozen=True, eq=False)
class Measure(ABC):
    """A performance measure J(G, C, ω) of Bombois (2013) §6.2.2, in the form (∗) of this module.

    Subclasses provide the rows (:meth:`ratio`) and an independent direct
    formula (:meth:`evaluate`) used to cross-check them.
    """

    symbol: ClassVar[str] = "J"

    def __post_init__(self) -> None:
        if hasattr(self, "weight"):
            check_weight(self.weight, "weight")

    @property
    def label(self) -> str:
        """The measure's symbol for plots; an unweighted measure (W = 1) drops its W."""
        weight = getattr(self, "weight", None)
        if isinstance(weight, int | float) and not isinstance(weight, bool) and weight == 1:
            return self.symbol.replace("W ", "")
        return self.symbol

    def ratio(
        self,
        omega: Any,
        controller: Any,
        fraction: tuple[np.ndarray, np.ndarray],
        nominal: np.ndarray | None = None,
    ) -> QuadraticRatio:
        """The quadratic-form ratio (∗) of J(G(θ), C, ω)² on ``omega``.

        Parameters
        ----------
        omega : array_like, shape (n,)
            Frequencies in rad/sample.
        controller : control.TransferFunction, (num, den), number, or (c_num, c_den) arrays
            The controller, or its numerator/denominator responses on ``omega``
            (a pair of complex arrays of length n; :func:`controller_response`).
        fraction : (Z_N, Z_D), complex arrays of shape (n, k)
            From ``structure.plant_fraction(omega)``: G = Z_N θ / (1 + Z_D θ).
        nominal : numpy.ndarray, complex, shape (n,), optional
            G(e^{jω}, θ̂), the centre's response (used by :class:`RelativeModelError`).

        Returns
        -------
        QuadraticRatio
        """
        omega = as_frequencies(omega)
        z_num, z_den = (np.asarray(part, dtype=complex) for part in fraction)
        if z_num.ndim != 2 or z_num.shape != z_den.shape or z_num.shape[0] != omega.size:
            raise DimensionError(
                f"fraction must be two (n, k) arrays with n = {omega.size}, got shapes "
                f"{z_num.shape} and {z_den.shape}"
            )
        c_num, c_den = _controller_pair(controller, omega)
        n = z_num.shape[0]
        plant_num = np.concatenate([z_num, np.zeros((n, 1))], axis=1)  # Z_N θ
        plant_den = np.concatenate([z_den, np.ones((n, 1))], axis=1)  # 1 + Z_D θ
        rows = self._rows(omega, c_num, c_den, plant_num, plant_den, nominal)
        loop = c_den[:, None] * plant_den + c_num[:, None] * plant_num
        denominator = rows.pop("denominator", loop)
        numerator = np.stack(rows["numerator"], axis=1)
        return QuadraticRatio(omega, numerator, denominator)

    @abstractmethod
    def _rows(
        self,
        omega: np.ndarray,
        c_num: np.ndarray,
        c_den: np.ndarray,
        plant_num: np.ndarray,
        plant_den: np.ndarray,
        nominal: np.ndarray | None,
    ) -> dict[str, Any]:
        """Numerator rows (list of (n, k+1) arrays) and optionally a denominator row."""

    @abstractmethod
    def evaluate(self, plant: Any, controller: Any, omega: Any) -> np.ndarray:
        """J(G, C, ω) from the plant's response G(e^{jω}) (complex, shape (n,))."""

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description (weights as their class name or value)."""
        return {"measure": type(self).__name__, **{k: _describe(v) for k, v in vars(self).items()}}


def _controller_pair(controller: Any, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if (
        isinstance(controller, tuple)
        and len(controller) == 2
        and all(isinstance(part, np.ndarray) and np.iscomplexobj(part) for part in controller)
    ):
        c_num, c_den = controller
        if c_num.shape != omega.shape or c_den.shape != omega.shape:
            raise DimensionError(
                f"controller responses must have shape {omega.shape}, got {c_num.shape} "
                f"and {c_den.shape}"
            )
        return c_num, c_den
    return controller_response(controller, omega)


def _plain_controller(controller: Any, omega: np.ndarray) -> np.ndarray:
    c_num, c_den = _controller_pair(controller, omega)
    with np.errstate(divide="ignore", invalid="ignore"):
        return c_num / c_den


def _describe(value: Any) -> Any:
    if isinstance(value, int | float):
        return value
    if isinstance(value, complex):
        return [value.real, value.imag]
    if isinstance(value, tuple):
        return [_describe(v) for v in value]
    if isinstance(value, control.TransferFunction):
        numerator, denominator = tf_to_polynomials(value)
        return {"numerator": numerator.tolist(), "denominator": denominator.tolist()}
    if value is None:
        return None
    return type(value).__name__


@known_fields
@dataclass(frozen=True, eq=False)
class Sensitivity(Measure):
    """|W / (1 + GC)|: the weighted sensitivity (6.10).

    Parameters
    ----------
    weight : number, TransferFunction, (num, den) or values on omega
    """

    weight: Any = 1.0
    symbol: ClassVar[str] = "|W S|"

    def _rows(self, omega, c_num, c_den, plant_num, plant_den, nominal):
        w = weight_response(self.weight, omega, "weight")
        return {"numerator": [(w * c_den)[:, None] * plant_den]}

    def evaluate(self, plant: Any, controller: Any, omega: Any) -> np.ndarray:
        """|W / (1 + G C)| from G(e^{jω})."""
        omega = as_frequencies(omega)
        c = _plain_controller(controller, omega)
        return np.abs(weight_response(self.weight, omega) / (1.0 + np.asarray(plant) * c))


@known_fields
@dataclass(frozen=True, eq=False)
class ComplementarySensitivity(Measure):
    """|W G C / (1 + GC)|: the weighted complementary sensitivity.

    Parameters
    ----------
    weight : number, TransferFunction, (num, den) or values on omega
    """

    weight: Any = 1.0
    symbol: ClassVar[str] = "|W T|"

    def _rows(self, omega, c_num, c_den, plant_num, plant_den, nominal):
        w = weight_response(self.weight, omega, "weight")
        return {"numerator": [(w * c_num)[:, None] * plant_num]}

    def evaluate(self, plant: Any, controller: Any, omega: Any) -> np.ndarray:
        """|W G C / (1 + G C)| from G(e^{jω})."""
        omega = as_frequencies(omega)
        gc = np.asarray(plant) * _plain_controller(controller, omega)
        return np.abs(weight_response(self.weight, omega) * gc / (1.0 + gc))


@known_fields
@dataclass(frozen=True, eq=False)
class ProcessSensitivity(Measure):
    """|W G / (1 + GC)|: input disturbance to output.

    Parameters
    ----------
    weight : number, TransferFunction, (num, den) or values on omega
    """

    weight: Any = 1.0
    symbol: ClassVar[str] = "|W G S|"

    def _rows(self, omega, c_num, c_den, plant_num, plant_den, nominal):
        w = weight_response(self.weight, omega, "weight")
        return {"numerator": [(w * c_den)[:, None] * plant_num]}

    def evaluate(self, plant: Any, controller: Any, omega: Any) -> np.ndarray:
        """|W G / (1 + G C)| from G(e^{jω})."""
        omega = as_frequencies(omega)
        g = np.asarray(plant)
        c = _plain_controller(controller, omega)
        return np.abs(weight_response(self.weight, omega) * g / (1.0 + g * c))


@known_fields
@dataclass(frozen=True, eq=False)
class ControlSensitivity(Measure):
    """|W C / (1 + GC)|: output disturbance (or reference) to control input.

    Parameters
    ----------
    weight : number, TransferFunction, (num, den) or values on omega
    """

    weight: Any = 1.0
    symbol: ClassVar[str] = "|W C S|"

    def _rows(self, omega, c_num, c_den, plant_num, plant_den, nominal):
        w = weight_response(self.weight, omega, "weight")
        return {"numerator": [(w * c_num)[:, None] * plant_den]}

    def evaluate(self, plant: Any, controller: Any, omega: Any) -> np.ndarray:
        """|W C / (1 + G C)| from G(e^{jω})."""
        omega = as_frequencies(omega)
        c = _plain_controller(controller, omega)
        return np.abs(weight_response(self.weight, omega) * c / (1.0 + np.asarray(plant) * c))


def _weight_pair(value: Any, name: str) -> tuple[Any, Any]:
    if not (isinstance(value, tuple | list) and len(value) == 2):
        raise InputTypeError(
            f"{name} must be a pair (W{name[0]}1, W{name[0]}2) of weights, got {value!r}"
        )
    return tuple(value)  # type: ignore[return-value]


@known_fields
@dataclass(frozen=True, eq=False)
class FourBlock(Measure):
    """σ_max of the weighted four-block matrix (6.11)–(6.12), the default measure.

    T = W_l [GC G; C 1] W_r / (1 + GC) with W_l = diag(left), W_r = diag(right).
    In SISO T is rank one, σ_max(T) = ‖W_l [G; 1]‖ ‖[C 1] W_r‖ / |1 + GC|.

    Parameters
    ----------
    left : (W_l1, W_l2)
        Output weights (each a number, TransferFunction, (num, den) or values on omega).
    right : (W_r1, W_r2)
        Input weights.
    """

    left: tuple[Any, Any] = (1.0, 1.0)
    right: tuple[Any, Any] = (1.0, 1.0)
    symbol: ClassVar[str] = "σ_max(T)"

    def __post_init__(self) -> None:
        object.__setattr__(self, "left", _weight_pair(self.left, "left"))
        object.__setattr__(self, "right", _weight_pair(self.right, "right"))

    def _responses(self, omega: np.ndarray) -> list[np.ndarray]:
        names = ("left[0]", "left[1]", "right[0]", "right[1]")
        return [
            weight_response(w, omega, name)
            for w, name in zip((*self.left, *self.right), names, strict=True)
        ]

    def _rows(self, omega, c_num, c_den, plant_num, plant_den, nominal):
        wl1, wl2, wr1, wr2 = self._responses(omega)
        # ‖[C 1] W_r‖ · |C_den| = ‖[C_num W_r1, C_den W_r2]‖, constant in θ.
        gain = np.sqrt(np.abs(c_num * wr1) ** 2 + np.abs(c_den * wr2) ** 2)
        return {"numerator": [(gain * wl1)[:, None] * plant_num, (gain * wl2)[:, None] * plant_den]}

    def evaluate(self, plant: Any, controller: Any, omega: Any) -> np.ndarray:
        """σ_max of the full 2 × 2 matrix (6.11) by an SVD (independent of the rank-one form)."""
        omega = as_frequencies(omega)
        g = np.asarray(plant, dtype=complex)
        c = _plain_controller(controller, omega)
        wl1, wl2, wr1, wr2 = self._responses(omega)
        block = np.stack([np.stack([g * c, g], -1), np.stack([c, np.ones_like(g)], -1)], -2)
        block = block / (1.0 + g * c)[:, None, None]
        left = np.zeros((omega.size, 2, 2), dtype=complex)
        right = np.zeros((omega.size, 2, 2), dtype=complex)
        left[:, 0, 0], left[:, 1, 1], right[:, 0, 0], right[:, 1, 1] = wl1, wl2, wr1, wr2
        return np.linalg.svd(left @ block @ right, compute_uv=False)[:, 0]


@known_fields
@dataclass(frozen=True, eq=False)
class RelativeModelError(Measure):
    """|W (G − G0) / G|: the weighted relative distance to a reference model.

    Parameters
    ----------
    weight : number, TransferFunction, (num, den) or values on omega
    reference : TransferFunction, (num, den), values on omega, or None
        G0. ``None`` uses the ellipsoid centre's model G(θ̂).
    """

    weight: Any = 1.0
    reference: Any = None
    symbol: ClassVar[str] = "|W (G − G0)/G|"

    def _reference(self, omega: np.ndarray, nominal: np.ndarray | None) -> np.ndarray:
        if self.reference is not None:
            return weight_response(self.reference, omega, "reference")
        if nominal is None:
            raise InputError(
                "RelativeModelError without a reference needs the nominal response "
                "G(θ̂) (argument nominal), got None"
            )
        nominal = np.asarray(nominal, dtype=complex)
        if nominal.shape != omega.shape:
            raise DimensionError(f"nominal must have shape {omega.shape}, got {nominal.shape}")
        return nominal

    def _rows(self, omega, c_num, c_den, plant_num, plant_den, nominal):
        w = weight_response(self.weight, omega, "weight")
        g0 = self._reference(omega, nominal)
        row = w[:, None] * (plant_num - g0[:, None] * plant_den)
        return {"numerator": [row], "denominator": plant_num}

    def evaluate(
        self, plant: Any, controller: Any, omega: Any, nominal: np.ndarray | None = None
    ) -> np.ndarray:
        """|W (G − G0) / G| from G(e^{jω}) (``controller`` is not used)."""
        omega = as_frequencies(omega)
        g = np.asarray(plant, dtype=complex)
        g0 = self._reference(omega, nominal)
        return np.abs(weight_response(self.weight, omega) * (g - g0) / g)
