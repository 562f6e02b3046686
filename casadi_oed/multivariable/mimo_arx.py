"""The multivariable ARX structure A(q) y(t) = B(q) u(t) + e(t) with matrix polynomials.

Bombois (2013) §6.1 written for p outputs and m inputs: A(q) is a p × p matrix
polynomial with A(∞) = I and B(q) a p × m one, so G = A⁻¹B and H = A⁻¹ (monic).
The predictor ŷ(t | t−1) = (I − A) y + B u is linear in θ, so the prediction-error
estimate with the criterion log det((1/N) Σ ε εᵀ) is a multivariate least-squares
problem: with the same regressors in every output row it is ordinary least squares
row by row, otherwise the generalised (seemingly unrelated) regression the
prediction-error method converges to.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.signal import lfilter

from ..checks import as_float_array
from ..errors import DimensionError, InputError, InputTypeError
from ..models import register_model_kind
from .structure import MultivariableStructure

__all__ = ["MIMOARX"]


def _order_matrix(value: Any, name: str, shape: tuple[int, int], minimum: int) -> np.ndarray:
    """An integer matrix of orders of ``shape`` (a scalar fills every entry)."""
    array = np.asarray(value, dtype=object)
    flat = array.ravel()
    bad = [
        item for item in flat if isinstance(item, bool) or not isinstance(item, int | np.integer)
    ]
    if bad:
        raise InputTypeError(f"{name} must hold integers, got {bad[0]!r}")
    if array.ndim == 0:
        array = np.full(shape, int(array.item()), dtype=object)
    if array.shape != shape:
        raise DimensionError(
            f"{name} must be an integer or a {shape[0]}x{shape[1]} matrix, got shape {array.shape}"
        )
    orders = array.astype(int)
    if orders.min() < minimum:
        raise InputError(f"{name} entries must be >= {minimum}, got {orders.min()}")
    return orders


def _dimension(value: Any, name: str) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise InputError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class MIMOARX(MultivariableStructure):
    """Multivariable ARX: A(q) y(t) = B(q) u(t) + e(t), p outputs, m inputs.

    Orders as MATLAB's ``arx(data, [na nb nk])``:

    * ``na`` (p × p): A_ij(q) = δ_ij + a(i,j)_1 q⁻¹ + … + a(i,j)_na_ij q^{−na_ij};
      A_ii is monic, the off-diagonal A_ij start at q⁻¹.
    * ``nb`` (p × m): B_ij(q) = b(i,j)_1 q^{−nk_ij} + … + b(i,j)_nb_ij
      q^{−(nk_ij + nb_ij − 1)} (nb_ij = 0: input j does not enter output i).
    * ``nk`` (p × m): the delays, ≥ 0.

    A scalar fills every entry. A is **full** by default (a scalar ``na`` gives
    every A_ij order na, so every output sees every other output's past); with
    ``diagonal=True`` a scalar ``na`` fills the diagonal only (A_ij = 0 for
    i ≠ j: p decoupled noise models and denominators). A matrix ``na`` is taken
    as given (zeros mark absent entries). ``n_outputs`` and ``n_inputs`` are
    needed only when no matrix fixes p and m.

    θ layout: output rows in turn, θ = [θ_1; …; θ_p], where θ_i stacks
    a(i,1)_1..a(i,1)_na_i1, …, a(i,p)_1..a(i,p)_na_ip, then b(i,1)_1..b(i,1)_nb_i1,
    …, b(i,m)_1..b(i,m)_nb_im. :attr:`parameter_names` spells them ``a(i,j)_l`` and
    ``b(i,j)_l`` (channels and lags counted from 1).
    """

    def __init__(
        self,
        na: Any,
        nb: Any,
        nk: Any = 1,
        *,
        n_outputs: int | None = None,
        n_inputs: int | None = None,
        diagonal: bool = False,
    ) -> None:
        if not isinstance(diagonal, bool):
            raise InputTypeError(f"diagonal must be True or False, got {diagonal!r}")
        p, m = _dimension(n_outputs, "n_outputs"), _dimension(n_inputs, "n_inputs")
        shapes = {name: np.shape(value) for name, value in (("na", na), ("nb", nb), ("nk", nk))}
        p = _agree(p, [("na", shapes["na"], 0), ("na", shapes["na"], 1)], "n_outputs")
        p = _agree(p, [("nb", shapes["nb"], 0), ("nk", shapes["nk"], 0)], "n_outputs")
        m = _agree(m, [("nb", shapes["nb"], 1), ("nk", shapes["nk"], 1)], "n_inputs")
        if p is None or m is None:
            raise InputError(
                "give n_outputs and n_inputs (keywords) when na, nb and nk are all integers: "
                f"got n_outputs={p!r}, n_inputs={m!r}"
            )
        self.na = _order_matrix(na, "na", (p, p), 0)
        if diagonal and np.ndim(na) == 0:
            self.na = np.diag(np.diag(self.na))
        self.nb = _order_matrix(nb, "nb", (p, m), 0)
        self.nk = _order_matrix(nk, "nk", (p, m), 0)
        if self.n_params == 0:
            raise InputError("na and nb are all zero: the model has no parameter")
        self._slices = np.cumsum([0] + [int(self.na[i].sum() + self.nb[i].sum()) for i in range(p)])

    @property
    def n_inputs(self) -> int:
        """Number m of inputs."""
        return int(self.nb.shape[1])

    @property
    def n_outputs(self) -> int:
        """Number p of outputs."""
        return int(self.na.shape[0])

    @property
    def n_params(self) -> int:
        """k = Σ na_ij + Σ nb_ij."""
        return int(self.na.sum() + self.nb.sum())

    @property
    def parameter_names(self) -> list[str]:
        """``a(i,j)_l`` and ``b(i,j)_l`` in θ order (see the class docstring)."""
        names = []
        for i in range(self.n_outputs):
            for j in range(self.n_outputs):
                names += [f"a({i + 1},{j + 1})_{lag}" for lag in range(1, self.na[i, j] + 1)]
            for j in range(self.n_inputs):
                names += [f"b({i + 1},{j + 1})_{lag}" for lag in range(1, self.nb[i, j] + 1)]
        return names

    @property
    def longest_lag(self) -> int:
        """max(na_ij, nk_ij + nb_ij − 1): the oldest sample the predictor uses."""
        lags = np.where(self.nb > 0, self.nk + self.nb - 1, 0)
        return int(max(self.na.max(), lags.max()))

    def __repr__(self) -> str:
        return f"MIMOARX(na={self.na.tolist()}, nb={self.nb.tolist()}, nk={self.nk.tolist()})"

    def to_dict(self) -> dict[str, Any]:
        """``{"model": "MIMOARX", "na": …, "nb": …, "nk": …}`` (lists of lists)."""
        return {
            "model": "MIMOARX",
            "na": self.na.tolist(),
            "nb": self.nb.tolist(),
            "nk": self.nk.tolist(),
        }

    # θ ↔ matrix polynomials ---------------------------------------------------------------

    def matrix_polynomials(self, theta: Any) -> tuple[np.ndarray, np.ndarray]:
        """A as (n_a + 1, p, p) with A[0] = I and B as (n_b + 1, p, m), by power of q⁻¹."""
        theta = self.check_theta(theta)
        p, m = self.n_outputs, self.n_inputs
        a = np.zeros((int(self.na.max()) + 1, p, p))
        a[0] = np.eye(p)
        b = np.zeros((int((self.nk + self.nb).max()) + 1, p, m))
        position = 0
        for i in range(p):
            for j in range(p):
                count = self.na[i, j]
                a[1 : count + 1, i, j] = theta[position : position + count]
                position += count
            for j in range(m):
                count, delay = self.nb[i, j], self.nk[i, j]
                b[delay : delay + count, i, j] = theta[position : position + count]
                position += count
        return a, b

    # time domain --------------------------------------------------------------------------

    def regressors(self, u: Any, y: Any) -> list[np.ndarray]:
        """Φ_i of shape (N, k_i) per output, ŷ_i(t | t−1) = Φ_i(t) θ_i, zero initial conditions."""
        u, y = self.check_signals(u, y)
        blocks = []
        for i in range(self.n_outputs):
            columns = [
                -_shifted(y[:, j], lag)
                for j in range(self.n_outputs)
                for lag in range(1, self.na[i, j] + 1)
            ]
            columns += [
                _shifted(u[:, j], self.nk[i, j] + lag)
                for j in range(self.n_inputs)
                for lag in range(self.nb[i, j])
            ]
            blocks.append(np.column_stack(columns) if columns else np.zeros((u.shape[0], 0)))
        return blocks

    def prediction_error_and_gradient(
        self, theta: Any, u: Any, y: Any
    ) -> tuple[np.ndarray, np.ndarray]:
        """ε = A(q) y − B(q) u (N, p) and ψ (N, p, k): ψ[:, i, θ_i] = Φ_i, zero elsewhere."""
        theta = self.check_theta(theta)
        u, y = self.check_signals(u, y)
        blocks = self.regressors(u, y)
        eps = np.empty_like(y)
        psi = np.zeros((y.shape[0], self.n_outputs, self.n_params))
        for i, block in enumerate(blocks):
            part = slice(self._slices[i], self._slices[i + 1])
            eps[:, i] = y[:, i] - block @ theta[part]
            psi[:, i, part] = block
        return eps, psi

    def simulate(self, theta: Any, u: Any) -> np.ndarray:
        """y = A⁻¹ B u from rest, (N, p)."""
        a, b = self.matrix_polynomials(theta)
        u, _ = self.check_signals(u)
        forced = np.zeros((u.shape[0], self.n_outputs))
        for i in range(self.n_outputs):
            for j in range(self.n_inputs):
                if np.any(b[:, i, j]):
                    forced[:, i] += lfilter(b[:, i, j], [1.0], u[:, j])
        off_diagonal = a[1:] * (1.0 - np.eye(self.n_outputs))
        if not np.any(off_diagonal):
            return np.column_stack(
                [lfilter([1.0], a[:, i, i], forced[:, i]) for i in range(self.n_outputs)]
            )
        return _autoregression(a, forced)

    def initial_theta(self, u: Any, y: Any) -> np.ndarray:
        """Least squares row by row: θ_i = argmin ‖y_i − Φ_i θ_i‖² (minimum norm if singular)."""
        u, y = self.check_signals(u, y)
        parts = [
            np.linalg.lstsq(block, y[:, i], rcond=None)[0] if block.size else np.zeros(0)
            for i, block in enumerate(self.regressors(u, y))
        ]
        return np.concatenate(parts)

    def predictor_is_stable(self, theta: Any) -> bool:
        """Always True: the ARX predictor (I − A) y + B u has finite memory."""
        self.check_theta(theta)
        return True

    def theta_scale(self, input_scale: np.ndarray, output_scale: np.ndarray) -> np.ndarray:
        """a(i,j) scales by s_y,j/s_y,i and b(i,j) by s_u,j/s_y,i."""
        factors = []
        for i in range(self.n_outputs):
            for j in range(self.n_outputs):
                factors += [output_scale[i] / output_scale[j]] * int(self.na[i, j])
            for j in range(self.n_inputs):
                factors += [output_scale[i] / input_scale[j]] * int(self.nb[i, j])
        return np.asarray(factors, dtype=float)

    # frequency domain ---------------------------------------------------------------------

    def _on_circle(self, theta: Any, omega: Any) -> tuple[np.ndarray, ...]:
        omega = self.check_omega(omega)
        a, b = self.matrix_polynomials(theta)
        za = np.exp(-1j * np.outer(omega, np.arange(a.shape[0])))
        zb = np.exp(-1j * np.outer(omega, np.arange(b.shape[0])))
        a_w = np.einsum("fl,lij->fij", za, a)
        b_w = np.einsum("fl,lij->fij", zb, b)
        inverse = np.linalg.inv(a_w)
        return omega, inverse, inverse @ b_w

    def freqresp(self, theta: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """G = A⁻¹B (F, p, m) and H = A⁻¹ (F, p, p) at e^{jω}."""
        _, inverse, g = self._on_circle(theta, omega)
        return g, inverse

    def gradients(self, theta: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """dG/dθ (k, F, p, m) and dH/dθ (k, F, p, p), exact.

        For a(i,j)_l: dG = −A⁻¹ E_ij G z^{-l}, dH = −A⁻¹ E_ij A⁻¹ z^{-l};
        for b(i,j)_l: dG = A⁻¹ E_ij z^{-(nk_ij + l − 1)}, dH = 0 (z = e^{jω}).
        """
        omega, inverse, g = self._on_circle(theta, omega)
        k, f, p, m = self.n_params, omega.size, self.n_outputs, self.n_inputs
        d_g = np.zeros((k, f, p, m), dtype=complex)
        d_h = np.zeros((k, f, p, p), dtype=complex)
        index = 0
        for i in range(p):
            for j in range(p):
                for lag in range(1, self.na[i, j] + 1):
                    shift = np.exp(-1j * lag * omega)[:, None, None]
                    d_g[index] = -shift * inverse[:, :, i, None] * g[:, None, j, :]
                    d_h[index] = -shift * inverse[:, :, i, None] * inverse[:, None, j, :]
                    index += 1
            for j in range(m):
                for lag in range(self.nb[i, j]):
                    shift = np.exp(-1j * (self.nk[i, j] + lag) * omega)
                    d_g[index, :, :, j] = shift[:, None] * inverse[:, :, i]
                    index += 1
        return d_g, d_h


def _agree(
    value: int | None, sources: list[tuple[str, tuple[int, ...], int]], name: str
) -> int | None:
    """The dimension fixed by ``value`` and the matrix shapes, refusing disagreement."""
    for source, shape, axis in sources:
        if len(shape) == 0:
            continue
        if len(shape) != 2:
            raise DimensionError(f"{source} must be an integer or a matrix, got shape {shape}")
        if value is not None and shape[axis] != value:
            raise DimensionError(
                f"{source} has shape {shape}, which disagrees with {name}={value} "
                "(na is p x p, nb and nk are p x m)"
            )
        value = shape[axis]
    return value


def _shifted(signal: np.ndarray, lag: int) -> np.ndarray:
    """signal(t − lag) with zeros before t = 0."""
    out = np.zeros_like(signal)
    if lag < signal.size:
        out[lag:] = signal[: signal.size - lag]
    return out


def _autoregression(a: np.ndarray, forced: np.ndarray) -> np.ndarray:
    """Solve Σ_l A_l y(t − l) = w(t) from rest (A_0 = I), sample by sample."""
    order, p = a.shape[0] - 1, a.shape[1]
    # Stack −[A_1 … A_n] against [y(t−1); …; y(t−n)] so each step is one product.
    stacked = -np.concatenate(list(a[1:]), axis=1)
    padded = np.zeros((forced.shape[0] + order, p))
    for t in range(forced.shape[0]):
        past = padded[t : t + order][::-1].ravel()
        padded[t + order] = forced[t] + stacked @ past
    return padded[order:]


def _load(description: dict[str, Any]) -> MIMOARX:
    return MIMOARX(
        as_float_array(description["na"], "na", ndim=2).astype(int).tolist(),
        as_float_array(description["nb"], "nb", ndim=2).astype(int).tolist(),
        as_float_array(description["nk"], "nk", ndim=2).astype(int).tolist(),
    )


register_model_kind("MIMOARX", _load)
