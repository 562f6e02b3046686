"""The innovations-form state-space structure with several inputs and outputs.

x(t+1) = A x(t) + B u(t) + K e(t),   y(t) = C x(t) + D u(t) + e(t),   cov e = Λ,

so that G(z) = C(zI − A)⁻¹B + D and H(z) = I + C(zI − A)⁻¹K (monic), and the
one-step-ahead predictor of Bombois (2013) §6.1, (6.4) is the state-space filter
x̂(t+1) = (A − KC) x̂ + (B − KD) u + K y, ŷ = C x̂ + D u.

Two parametrisations (:class:`StateSpaceParametrisation`):

``OBSERVABLE`` (the default) — the observable canonical form with observability
indices ν_1 … ν_p, Σ ν_i = n (Ljung (1999), Appendix 4A). The state is
x = (ŷ_1, …, ŷ_1 shifted ν_1 − 1 times, ŷ_2, …): row r_i = ν_1 + … + ν_{i−1} of C
is the unit vector e_{r_i}, the rows of A inside block i shift (row r of A is
e_{r+1}) and the last row of each block is free, as are B, K (and D). An output
with ν_i = 0 has a free row of C instead. Each system whose observability
matrix has full rank on the rows those indices pick has exactly one θ: the
parametrisation is identifiable, so P_θ of (6.7) is an ordinary inverse and the
ellipsoid U of (6.8) is a χ²(k) region. The default indices are the generic
ones (ν_i = ⌊n/p⌋, plus one for the first n mod p outputs), which cover almost
every system of order n; a system near the edge of that set shows up as an
ill-conditioned change of basis and a named error (:meth:`StateSpaceStructure.to_theta`).

``FULL`` — every entry of A, B, C, K (and D). Similar realisations (T A T⁻¹,
T B, C T⁻¹, T K) give the same G and H, so n² directions of θ are not
identifiable and Σ ψ Λ⁻¹ ψᵀ is singular; the covariance is then the
pseudo-inverse on the identifiable subspace, the orthogonal complement of the
tangent of the similarity orbit at θ̂ (data-driven local coordinates, McKelvey,
Helmersson and Ribarits (2004)) — see
:func:`casadi_oed.multivariable.state_space_fit.identifiable_covariance`. It
avoids the conditioning of the canonical form for systems close to a
different set of indices, at the price of a degenerate θ-ellipsoid: only
parametrisation-invariant quantities (frequency responses, Markov parameters)
have an ordinary covariance. The prediction-error method
(:func:`casadi_oed.identify`), whose P_θ must be an inverse, therefore names the n²
directions as not identifiable and refuses it: identify with ``OBSERVABLE``.

θ layout (``OBSERVABLE``): the free rows of A (n entries each, outputs with
ν_i > 0 in order), then the free rows of C (outputs with ν_i = 0), then B
row-major (n × m), K row-major (n × p) and, with ``feedthrough=True``, D row-major
(p × m). ``FULL``: A, C, B, K (and D), each row-major. The names in
:attr:`StateSpaceStructure.parameter_names` are the matrix entries, e.g. ``"A[1,0]"``.

Every matrix is affine in θ, so the derivatives ∂M/∂θ_j are constant tensors
computed once; the prediction errors and their exact gradients ψ run through
the filters of :mod:`casadi_oed.multivariable.state_space_filter`.
"""

from __future__ import annotations

import enum
from typing import Any

import numpy as np

from ..checks import as_count, as_flag, as_float_array, check_keys
from ..errors import DimensionError, InputError, InputTypeError, NotInformativeError
from ..models import register_model_kind
from ..subspace import SubspaceOptions, subspace_identify
from ..subspace_model import SubspaceEstimate
from .state_space_filter import predictor_with_sensitivities, run_recursion
from .structure import MultivariableStructure

__all__ = ["StateSpaceParametrisation", "StateSpaceStructure", "generic_indices"]

# A change of basis into the canonical form with a condition number above this loses
# more than half of the float64 digits: the indices do not fit the system.
_CONDITION_LIMIT = 1e8
# Subspace singular values below this fraction of the largest are rounding: the data
# (noise-free) have no state direction there.
_ROUNDING = 1e-10


class StateSpaceParametrisation(enum.Enum):
    """How θ maps to (A, B, C, D, K); see the module docstring."""

    OBSERVABLE = "observable"
    FULL = "full"


def generic_indices(n_states: int, n_outputs: int) -> tuple[int, ...]:
    """ν_i = ⌊n/p⌋, plus one for the first n mod p outputs."""
    base, extra = divmod(n_states, n_outputs)
    return tuple(base + (1 if i < extra else 0) for i in range(n_outputs))


class StateSpaceStructure(MultivariableStructure):
    """Innovations-form state space of order n with m inputs and p outputs.

    Parameters
    ----------
    n_states : int
        n ≥ 1, the order.
    n_inputs, n_outputs : int
        m ≥ 1 and p ≥ 1.
    parametrisation : StateSpaceParametrisation or str
        ``"observable"`` (identifiable canonical form, default) or ``"full"``.
    observability_indices : sequence of int or None
        ν_1 … ν_p ≥ 0 summing to n (``OBSERVABLE`` only); ``None``: the generic ones.
    feedthrough : bool
        Estimate D (``False``, the default: D = 0, y(t) does not react to u(t)).
    noise_model : bool
        Estimate K (``False``: K = 0, an output-error model).

    Notes
    -----
    The θ layout and the reasons for each parametrisation are in the module
    docstring of :mod:`casadi_oed.multivariable.state_space`.
    """

    def __init__(
        self,
        n_states: int,
        n_inputs: int,
        n_outputs: int,
        *,
        parametrisation: StateSpaceParametrisation | str = StateSpaceParametrisation.OBSERVABLE,
        observability_indices: Any = None,
        feedthrough: bool = False,
        noise_model: bool = True,
    ) -> None:
        self.n_states = as_count(n_states, "n_states", 1)
        self._m = as_count(n_inputs, "n_inputs", 1)
        self._p = as_count(n_outputs, "n_outputs", 1)
        self.parametrisation = _as_parametrisation(parametrisation)
        self.feedthrough = as_flag(feedthrough, "feedthrough")
        self.noise_model = as_flag(noise_model, "noise_model")
        self.observability_indices = self._checked_indices(observability_indices)
        self._names, self._jacobians = self._layout()
        # All five matrices as one affine map θ ↦ constant + θ J (one product per call).
        constant, shapes = self._constant(), self._shapes()
        self._flat_layout, start = {}, 0
        for key, shape in shapes.items():
            self._flat_layout[key] = (start, start + shape[0] * shape[1], shape)
            start += shape[0] * shape[1]
        self._flat_constant = np.concatenate([constant[key].ravel() for key in shapes])
        self._flat_jacobian = np.concatenate(
            [self._jacobians[key].reshape(self.n_params, -1) for key in shapes], axis=1
        )

    def _checked_indices(self, indices: Any) -> tuple[int, ...] | None:
        if self.parametrisation is StateSpaceParametrisation.FULL:
            if indices is not None:
                raise InputError(
                    "observability_indices applies to parametrisation='observable' only, "
                    f"got {indices!r} with parametrisation='full'"
                )
            return None
        if indices is None:
            return generic_indices(self.n_states, self._p)
        if isinstance(indices, str) or not hasattr(indices, "__len__"):
            raise InputTypeError(
                f"observability_indices must be a sequence of {self._p} counts, got {indices!r}"
            )
        if len(indices) != self._p:
            raise DimensionError(
                f"observability_indices must have one entry per output ({self._p}), "
                f"got {len(indices)}: {tuple(indices)!r}"
            )
        values = tuple(as_count(v, f"observability_indices[{i}]", 0) for i, v in enumerate(indices))
        if sum(values) != self.n_states:
            raise InputError(
                f"observability_indices must sum to n_states={self.n_states}, got "
                f"{values!r} (sum {sum(values)})"
            )
        return values

    # ------------------------------------------------------------------ layout
    def _free_entries(self) -> list[tuple[str, int, int]]:
        """(matrix, row, column) of every entry of θ, in θ order."""
        n, m, p = self.n_states, self._m, self._p
        entries: list[tuple[str, int, int]] = []
        if self.parametrisation is StateSpaceParametrisation.FULL:
            entries += [("A", r, c) for r in range(n) for c in range(n)]
            entries += [("C", r, c) for r in range(p) for c in range(n)]
        else:
            ends = np.cumsum(self.observability_indices) - 1
            for i, nu in enumerate(self.observability_indices):
                if nu > 0:
                    entries += [("A", int(ends[i]), c) for c in range(n)]
            for i, nu in enumerate(self.observability_indices):
                if nu == 0:
                    entries += [("C", i, c) for c in range(n)]
        entries += [("B", r, c) for r in range(n) for c in range(m)]
        if self.noise_model:
            entries += [("K", r, c) for r in range(n) for c in range(p)]
        if self.feedthrough:
            entries += [("D", r, c) for r in range(p) for c in range(m)]
        return entries

    def _shapes(self) -> dict[str, tuple[int, int]]:
        n, m, p = self.n_states, self._m, self._p
        return {"A": (n, n), "B": (n, m), "C": (p, n), "D": (p, m), "K": (n, p)}

    def _layout(self) -> tuple[list[str], dict[str, np.ndarray]]:
        entries = self._free_entries()
        jacobians = {key: np.zeros((len(entries), *shape)) for key, shape in self._shapes().items()}
        for j, (key, row, column) in enumerate(entries):
            jacobians[key][j, row, column] = 1.0
        names = [f"{key}[{row},{column}]" for key, row, column in entries]
        return names, jacobians

    def _constant(self) -> dict[str, np.ndarray]:
        """The matrices at θ = 0: the fixed ones and zeros for the free entries."""
        constant = {key: np.zeros(shape) for key, shape in self._shapes().items()}
        if self.parametrisation is StateSpaceParametrisation.OBSERVABLE:
            start = 0
            for i, nu in enumerate(self.observability_indices):
                if nu > 0:
                    constant["C"][i, start] = 1.0
                    for r in range(start, start + nu - 1):
                        constant["A"][r, r + 1] = 1.0
                start += nu
        return constant

    @property
    def n_inputs(self) -> int:
        """m, the number of input channels."""
        return self._m

    @property
    def n_outputs(self) -> int:
        """p, the number of output channels."""
        return self._p

    @property
    def n_params(self) -> int:
        """k, the length of θ (module docstring: the layout)."""
        return len(self._names)

    @property
    def parameter_names(self) -> list[str]:
        """The matrix entry of every parameter, e.g. ``"A[1,0]"``, in θ order."""
        return list(self._names)

    @property
    def longest_lag(self) -> int:
        """n: the predictor state carries the last n samples' worth of memory."""
        return self.n_states

    def __repr__(self) -> str:
        extra = (
            f", observability_indices={self.observability_indices}"
            if self.observability_indices is not None
            else ""
        )
        return (
            f"StateSpaceStructure(n_states={self.n_states}, n_inputs={self._m}, "
            f"n_outputs={self._p}, parametrisation={self.parametrisation.value!r}{extra}, "
            f"feedthrough={self.feedthrough}, noise_model={self.noise_model})"
        )

    def transient_length(self, theta: Any) -> int:
        """Samples until ρ(A − KC)^t < 10⁻³: the predictor's start-up has died out by then."""
        mats = self.matrices(theta)
        radius = float(np.max(np.abs(np.linalg.eigvals(mats["A"] - mats["K"] @ mats["C"]))))
        if radius >= 1.0:
            return 10**9
        if radius <= 1e-3:
            return self.n_states
        return max(self.n_states, int(np.ceil(np.log(1e-3) / np.log(radius))))

    def theta_scale(self, input_scale: np.ndarray, output_scale: np.ndarray) -> np.ndarray | None:
        """s with θ/s the model of u/input_scale, y/output_scale (an exact change of units).

        The canonical state entries of block i carry the units of output i (state
        scale s_x[r] = output_scale[i]); the full parametrisation keeps the state
        units (s_x = 1). Then A[r,c] scales by s_x[r]/s_x[c], B[r,c] by
        s_x[r]/s_u[c], C[r,c] by s_y[r]/s_x[c], K[r,c] by s_x[r]/s_y[c] and D[r,c]
        by s_y[r]/s_u[c].
        """
        s_u = as_float_array(input_scale, "input_scale")
        s_y = as_float_array(output_scale, "output_scale")
        for name, value, size in (("input_scale", s_u, self._m), ("output_scale", s_y, self._p)):
            if value.shape != (size,) or np.any(value <= 0):
                raise DimensionError(
                    f"{name} must hold {size} positive factors (one per channel), got {value!r}"
                )
        s_x = np.ones(self.n_states)
        if self.observability_indices is not None:
            s_x = np.repeat(s_y, self.observability_indices)
        ratio = {
            "A": lambda r, c: s_x[r] / s_x[c],
            "B": lambda r, c: s_x[r] / s_u[c],
            "C": lambda r, c: s_y[r] / s_x[c],
            "K": lambda r, c: s_x[r] / s_y[c],
            "D": lambda r, c: s_y[r] / s_u[c],
        }
        return np.array([ratio[key](row, col) for key, row, col in self._free_entries()])

    # ----------------------------------------------------------------- θ ↔ matrices
    def matrices(self, theta: Any) -> dict[str, np.ndarray]:
        """A, B, C, D, K at θ, as a dict of arrays."""
        theta = self.check_theta(theta)
        flat = self._flat_constant + theta @ self._flat_jacobian
        return {
            key: flat[start:stop].reshape(shape)
            for key, (start, stop, shape) in self._flat_layout.items()
        }

    def jacobians(self) -> dict[str, np.ndarray]:
        """∂M/∂θ_j of shape (k, rows, columns) for M = A, B, C, D, K (constant in θ)."""
        return {key: value.copy() for key, value in self._jacobians.items()}

    def to_theta(self, a: Any, b: Any, c: Any, d: Any = None, k: Any = None) -> np.ndarray:
        """θ of a realisation (A, B, C, D, K), after the similarity transform into the form.

        ``OBSERVABLE``: T stacks the rows c_i A^j, j < ν_i, of the observability
        matrix, and (T A T⁻¹, T B, C T⁻¹, T K) is in canonical form. D (or K)
        given to a structure without feedthrough (or noise model) is dropped.

        Raises
        ------
        DimensionError
            If the matrices do not have the structure's dimensions.
        NotInformativeError
            If T is singular or ill-conditioned: the realisation is not
            observable through the rows the indices pick; the message names the
            output channel whose rows are dependent.
        """
        realisation = _checked_realisation(self, a, b, c, d, k)
        if self.parametrisation is StateSpaceParametrisation.OBSERVABLE:
            realisation = self._canonical(realisation)
        theta = np.empty(self.n_params)
        for j, (key, row, column) in enumerate(self._free_entries()):
            theta[j] = realisation[key][row, column]
        return theta

    def _canonical(self, realisation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        a, c = realisation["A"], realisation["C"]
        rows, owners = [], []
        for i, nu in enumerate(self.observability_indices):
            row = c[i]
            for _ in range(nu):
                rows.append(row)
                owners.append(i)
                row = row @ a
        transform = np.array(rows)
        condition = np.linalg.cond(transform)
        if not np.isfinite(condition) or condition > _CONDITION_LIMIT:
            _, _, right = np.linalg.svd(transform.T)
            weakest = owners[int(np.argmax(np.abs(right[-1])))]
            raise NotInformativeError(
                f"the realisation is not observable through the observability indices "
                f"{self.observability_indices}: the rows of output y[:, {weakest}] in the "
                f"observability matrix are (nearly) dependent (condition {condition:.3g}); "
                f"choose other observability_indices, a lower n_states or "
                f"parametrisation='full'",
                np.eye(self._p)[:, [weakest]],
                [f"y[:, {i}]" for i in range(self._p)],
            )
        inverse = np.linalg.inv(transform)
        return {
            "A": transform @ a @ inverse,
            "B": transform @ realisation["B"],
            "C": c @ inverse,
            "D": realisation["D"],
            "K": transform @ realisation["K"],
        }

    def from_subspace(self, estimate: SubspaceEstimate) -> np.ndarray:
        """θ of a :class:`~casadi_oed.SubspaceEstimate` of the same dimensions.

        The similarity transform of :meth:`to_theta` brings it into the form.
        """
        if not isinstance(estimate, SubspaceEstimate):
            raise InputTypeError(
                f"estimate must be a SubspaceEstimate, got {type(estimate).__name__}"
            )
        return self.to_theta(estimate.A, estimate.B, estimate.C, estimate.D, estimate.K)

    # ------------------------------------------------------------------ predictor
    def prediction_error(self, theta: Any, u: Any, y: Any) -> np.ndarray:
        """ε(t, θ) of shape (N, p) from rest (no sensitivities computed)."""
        u, y = self.check_signals(u, y)
        return predictor_with_sensitivities(
            self.matrices(theta), self._jacobians, u, y, gradient=False
        )[0]

    def prediction_error_and_gradient(
        self, theta: Any, u: Any, y: Any
    ) -> tuple[np.ndarray, np.ndarray]:
        """ε(t, θ) of shape (N, p) and ψ(t) = ∂ŷ/∂θ = −∂ε/∂θ of shape (N, p, k), from rest."""
        u, y = self.check_signals(u, y)
        eps, psi = predictor_with_sensitivities(self.matrices(theta), self._jacobians, u, y)
        return eps, psi

    def simulate(self, theta: Any, u: Any) -> np.ndarray:
        """Noise-free output G(q, θ) u of shape (N, p), from a zero state."""
        u, _ = self.check_signals(u)
        mats = self.matrices(theta)
        states = run_recursion(mats["A"], (mats["B"] @ u.T)[:, None, :])[:, 0, :].T
        return states @ mats["C"].T + u @ mats["D"].T

    def predictor_is_stable(self, theta: Any) -> bool:
        """True when ρ(A − KC) < 1 (the predictor filters are stable)."""
        mats = self.matrices(theta)
        f = mats["A"] - mats["K"] @ mats["C"]
        return bool(np.max(np.abs(np.linalg.eigvals(f))) < 1.0)

    # ------------------------------------------------------------------ frequency domain
    def _resolvent(self, theta: Any, omega: Any) -> tuple[dict[str, np.ndarray], np.ndarray]:
        mats = self.matrices(theta)
        omega = self.check_omega(omega)
        z = np.exp(1j * omega)[:, None, None]
        resolvent = np.linalg.inv(z * np.eye(self.n_states) - mats["A"])
        return mats, resolvent

    def freqresp(self, theta: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """G(e^{jω}) (F, p, m) and H(e^{jω}) (F, p, p) at ω in rad/sample."""
        mats, resolvent = self._resolvent(theta, omega)
        left = mats["C"] @ resolvent
        return left @ mats["B"] + mats["D"], np.eye(self._p) + left @ mats["K"]

    def gradients(self, theta: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """∂G/∂θ (k, F, p, m) and ∂H/∂θ (k, F, p, p), exact (product rule on the resolvent).

        With R = (zI − A)⁻¹: ∂G = ∂C R B + C R ∂A R B + C R ∂B + ∂D, and the same for
        H with K in place of B (and no D).
        """
        mats, resolvent = self._resolvent(theta, omega)
        jac = self._jacobians
        left = mats["C"] @ resolvent  # (F, p, n)
        d_left = np.einsum("jpa,fab->jfpb", jac["C"], resolvent)
        d_left += np.einsum("fpa,jab->jfpb", left, jac["A"]) @ resolvent
        dg = d_left @ mats["B"] + np.einsum("fpa,jam->jfpm", left, jac["B"]) + jac["D"][:, None]
        dh = d_left @ mats["K"] + np.einsum("fpa,jaq->jfpq", left, jac["K"])
        return dg, dh

    def markov_parameters(self, theta: Any, count: int) -> np.ndarray:
        """G's impulse response D, CB, CAB, …: ``count`` matrices, shape (count, p, m)."""
        count = as_count(count, "count", 1)
        mats = self.matrices(theta)
        result = [mats["D"]]
        power = mats["B"]
        for _ in range(count - 1):
            result.append(mats["C"] @ power)
            power = mats["A"] @ power
        return np.array(result)

    # ------------------------------------------------------------------ start and files
    def initial_theta(self, u: Any, y: Any) -> np.ndarray:
        """The subspace estimate (PO-MOESP, :func:`casadi_oed.subspace_identify`) in this form.

        Horizons: future 2⌈n/p⌉ + 2 block rows (at least n/p + 1, so that order n
        is within reach), past the same.

        Raises
        ------
        InputError
            If the data are too short for the horizons order n needs.
        NotInformativeError
            If the data carry a lower order (the singular values beyond it are
            rounding), or the estimate is not observable through the
            observability indices (the output channel is named).
        DimensionError
            If u or y have another channel count than the structure.
        """
        u, y = self.check_signals(u, y)
        estimate = subspace_identify(u, y, self.n_states, options=self.subspace_options())
        values = estimate.singular_values
        carried = int(np.sum(values > _ROUNDING * values[0]))
        if carried < self.n_states:
            raise NotInformativeError(
                f"the data carry a state-space order of at most {carried}, not n_states="
                f"{self.n_states}: the subspace singular values beyond {carried} are rounding "
                f"({values[carried]:.3g} against {values[0]:.3g}; noise-free data of a "
                f"lower-order system); choose n_states <= {carried}",
                np.zeros((self.n_params, 0)),
                self.parameter_names,
            )
        return self.from_subspace(estimate)

    def subspace_options(self) -> SubspaceOptions:
        """The subspace settings :meth:`initial_theta` uses for this structure."""
        future = 2 * int(np.ceil(self.n_states / self._p)) + 2
        return SubspaceOptions(
            future_horizon=future,
            feedthrough=self.feedthrough,
            noise_model=self.noise_model,
            max_order=max(10, self.n_states),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (kind ``"StateSpaceStructure"``)."""
        return {
            "model": "StateSpaceStructure",
            "n_states": self.n_states,
            "n_inputs": self._m,
            "n_outputs": self._p,
            "parametrisation": self.parametrisation.value,
            "observability_indices": (
                None if self.observability_indices is None else list(self.observability_indices)
            ),
            "feedthrough": self.feedthrough,
            "noise_model": self.noise_model,
        }

    @classmethod
    def from_dict(cls, description: dict[str, Any]) -> StateSpaceStructure:
        """Inverse of :meth:`to_dict`."""
        keys = (
            "n_states n_inputs n_outputs parametrisation observability_indices "
            "feedthrough noise_model"
        ).split()
        check_keys(description, "description", [*keys, "model"])
        missing = [key for key in keys if key not in description]
        if missing:
            raise InputError(f"a StateSpaceStructure description needs the keys {missing}")
        return cls(
            description["n_states"],
            description["n_inputs"],
            description["n_outputs"],
            parametrisation=description["parametrisation"],
            observability_indices=description["observability_indices"],
            feedthrough=description["feedthrough"],
            noise_model=description["noise_model"],
        )


register_model_kind("StateSpaceStructure", StateSpaceStructure.from_dict)


def _as_parametrisation(value: Any) -> StateSpaceParametrisation:
    if isinstance(value, StateSpaceParametrisation):
        return value
    allowed = ", ".join(repr(member.value) for member in StateSpaceParametrisation)
    if not isinstance(value, str):
        raise InputTypeError(
            f"parametrisation must be a StateSpaceParametrisation or one of {allowed}, "
            f"got {type(value).__name__} {value!r}"
        )
    try:
        return StateSpaceParametrisation(value)
    except ValueError:
        raise InputError(f"parametrisation must be one of {allowed}, got {value!r}") from None


def _checked_realisation(
    structure: StateSpaceStructure, a: Any, b: Any, c: Any, d: Any, k: Any
) -> dict[str, np.ndarray]:
    """The five matrices with the structure's shapes; D and K zero where not estimated."""
    shapes = structure._shapes()
    given = {"A": a, "B": b, "C": c, "D": d, "K": k}
    dropped = {"D": not structure.feedthrough, "K": not structure.noise_model}
    result = {}
    for key, value in given.items():
        if dropped.get(key, False) or (key in dropped and value is None):
            result[key] = np.zeros(shapes[key])
            continue
        if value is None:
            raise InputTypeError(f"{key} must be an array of shape {shapes[key]}, got None")
        array = as_float_array(value, key, ndim=None)
        if array.shape != shapes[key]:
            raise DimensionError(
                f"{key} must have shape {shapes[key]} for {structure!r}, got {array.shape}"
            )
        result[key] = array
    return result
