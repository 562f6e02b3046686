"""Multi-input single-output polynomial structures (MATLAB's ``arx``/``armax``/``oe``/``bj``
with vectors of orders and delays).

The structure, Bombois (2013) §6.1 with one plant path per input,

    A(q) y(t) = Σ_i B_i(q)/F_i(q) u_i(t) + C(q)/D(q) e(t),     i = 1 … m,
    G(q, θ) = [B_1/(A F_1), …, B_m/(A F_m)]   (1 × m),     H(q, θ) = C/(A D),

all polynomials in q⁻¹ (ascending coefficient vectors), A, C, D, F_i monic and
B_i = q^{-nk_i}(b_{i,1} + b_{i,2} q⁻¹ + …) with its own delay nk_i. θ stacks the
free coefficients as MATLAB's ``idpoly`` does,

    θ = [a_1 … a_na, b_1 (nb_1 entries) … b_m (nb_m), c_1 … c_nc, d_1 … d_nd,
         f_1 (nf_1 entries) … f_m (nf_m)],

named ``a1``, ``b1[u2]`` (first coefficient of B_2), ``c1``, ``d1``, ``f1[u2]``. With one
input the layout is that of :class:`casadi_oed.structures.PolynomialStructure`.

The prediction error ε = (D/C)(A y − Σ_i B_i/F_i u_i) and ψ = −∂ε/∂θ are filtered
record-wide by :func:`~casadi_oed.multivariable.miso_filters.filter_miso_errors`;
G, H and their θ-gradients have the closed forms

    ∂G_i/∂a_j = −G_i z^{-j}/A,  ∂G_i/∂b_{i,j} = z^{-(nk_i+j-1)}/(A F_i),
    ∂G_i/∂f_{i,j} = −G_i z^{-j}/F_i,  ∂H/∂a_j = −H z^{-j}/A,
    ∂H/∂c_j = z^{-j}/(A D),  ∂H/∂d_j = −H z^{-j}/D.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.signal import lfilter

from ..checks import as_float_array
from ..errors import DimensionError, InputError, InputTypeError
from ..models import register_model_kind
from ..polynomials import max_root_modulus, polynomial_on_circle
from .miso_filters import filter_miso_errors, miso_initial_theta
from .structure import MultivariableStructure

__all__ = ["MISOARMAX", "MISOARX", "MISOBJ", "MISOOE", "MISOPolynomial"]

_TRANSIENT_DECAY = 1e-8
"""Start-up transients count as decayed below this fraction of their initial size."""


def _order(value: Any, name: str) -> int:
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise InputTypeError(f"{name} must be a non-negative integer, got {value!r}")
    if value < 0:
        raise InputError(f"{name} must be >= 0, got {value}")
    return int(value)


def _per_input(value: Any, name: str, n_inputs: int, minimum: int = 0) -> tuple[int, ...]:
    """Orders per input: a sequence of ``n_inputs`` integers, or one integer for all."""
    if isinstance(value, Sequence | np.ndarray) and not isinstance(value, str):
        values = list(np.asarray(value, dtype=object).ravel()) if len(value) else []
        if len(values) != n_inputs:
            raise DimensionError(
                f"{name} must have one entry per input ({n_inputs}, as nb), got {len(values)}: "
                f"{list(value)!r}"
            )
    else:
        values = [value] * n_inputs
    orders = tuple(_order(v, f"{name}[{i}]") for i, v in enumerate(values))
    low = [i + 1 for i, v in enumerate(orders) if v < minimum]
    if low:
        raise InputError(
            f"{name} must be >= {minimum} for every input (each needs a path), "
            f"got {list(orders)}: input(s) u{', u'.join(map(str, low))}"
        )
    return orders


def _count_inputs(nb: Any) -> int:
    if isinstance(nb, Sequence | np.ndarray) and not isinstance(nb, str):
        if len(nb) == 0:
            raise InputError("nb must have one entry per input (at least one input), got []")
        return len(nb)
    return 1


class MISOPolynomial(MultivariableStructure):
    """A MISO structure A y = Σ_i B_i/F_i u_i + C/D e (the module docstring has θ's layout).

    Use :class:`MISOARX`, :class:`MISOARMAX`, :class:`MISOOE` or :class:`MISOBJ`;
    this class holds what they share.

    Parameters
    ----------
    na, nc, nd : int
        Free coefficients of A, C and D.
    nb, nf, nk : sequence of int (one per input) or int
        Free coefficients of each B_i (>= 1) and F_i, and the delay nk_i >= 0 of
        each input (``nk_i = 0``: direct feedthrough). ``nb`` fixes the number of
        inputs m; an integer ``nf`` or ``nk`` applies to every input.
    """

    kind = "MISOPolynomial"

    def __init__(
        self, *, na: int = 0, nb: Any = 1, nc: int = 0, nd: int = 0, nf: Any = 0, nk: Any = 1
    ) -> None:
        m = _count_inputs(nb)
        self.na, self.nc, self.nd = _order(na, "na"), _order(nc, "nc"), _order(nd, "nd")
        self.nb = _per_input(nb, "nb", m, minimum=1)
        self.nf = _per_input(nf, "nf", m)
        self.nk = _per_input(nk, "nk", m)

    # -- bookkeeping ------------------------------------------------------------------
    @property
    def n_inputs(self) -> int:
        """Number m of inputs (the length of ``nb``)."""
        return len(self.nb)

    @property
    def n_outputs(self) -> int:
        """One output."""
        return 1

    @property
    def n_params(self) -> int:
        """k = na + Σ nb_i + nc + nd + Σ nf_i."""
        return self.na + sum(self.nb) + self.nc + self.nd + sum(self.nf)

    @property
    def longest_lag(self) -> int:
        """max(na, nb_i + nk_i, nc, nd, nf_i): the oldest sample the predictor reads."""
        plant = [b + k for b, k in zip(self.nb, self.nk, strict=True)]
        return max(self.na, *plant, self.nc, self.nd, *self.nf)

    @property
    def orders(self) -> dict[str, Any]:
        """``{"na", "nb", "nc", "nd", "nf", "nk"}``: integers and per-input lists."""
        return {
            "na": self.na,
            "nb": list(self.nb),
            "nc": self.nc,
            "nd": self.nd,
            "nf": list(self.nf),
            "nk": list(self.nk),
        }

    def offsets(self) -> dict[str, Any]:
        """Start of each block of θ: ints for a, c, d, lists (per input) for b and f."""
        start = self.na
        b = []
        for count in self.nb:
            b.append(start)
            start += count
        c = start
        d = c + self.nc
        start = d + self.nd
        f = []
        for count in self.nf:
            f.append(start)
            start += count
        return {"a": 0, "b": b, "c": c, "d": d, "f": f}

    @property
    def parameter_names(self) -> list[str]:
        """``a1 …, b1[u1] …, b1[u2] …, c1 …, d1 …, f1[u1] …`` in θ order."""
        names = [f"a{j + 1}" for j in range(self.na)]
        for i, count in enumerate(self.nb):
            names += [f"b{j + 1}[u{i + 1}]" for j in range(count)]
        names += [f"c{j + 1}" for j in range(self.nc)]
        names += [f"d{j + 1}" for j in range(self.nd)]
        for i, count in enumerate(self.nf):
            names += [f"f{j + 1}[u{i + 1}]" for j in range(count)]
        return names

    def input_of_parameter(self) -> list[int | None]:
        """For each entry of θ the input index it belongs to (b_i, f_i), None if shared."""
        owner: list[int | None] = [None] * self.n_params
        offsets = self.offsets()
        for letter, counts in (("b", self.nb), ("f", self.nf)):
            for i, (start, count) in enumerate(zip(offsets[letter], counts, strict=True)):
                owner[start : start + count] = [i] * count
        return owner

    def _constructor_args(self) -> dict[str, Any]:
        return self.orders

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v}" for k, v in self._constructor_args().items())
        return f"{type(self).__name__}({fields})"

    def to_dict(self) -> dict[str, Any]:
        """``{"model": "MISOOE", "nb": [...], ...}``; :func:`miso_from_dict` inverts it."""
        return {"model": self.kind, **self._constructor_args()}

    # -- polynomials ------------------------------------------------------------------
    def polynomials(self, theta: Any) -> dict[str, Any]:
        """θ as polynomials: arrays a, c, d and lists (per input) b, f; b_i has nk_i zeros."""
        return self._split(self.check_theta(theta))

    def _split(self, theta: np.ndarray) -> dict[str, Any]:
        offsets = self.offsets()

        def monic(start: int, count: int) -> np.ndarray:
            return np.concatenate([[1.0], theta[start : start + count]])

        b = [
            np.concatenate([np.zeros(nk), theta[start : start + count]])
            for start, count, nk in zip(offsets["b"], self.nb, self.nk, strict=True)
        ]
        f = [monic(start, count) for start, count in zip(offsets["f"], self.nf, strict=True)]
        return {
            "a": monic(0, self.na),
            "b": b,
            "c": monic(offsets["c"], self.nc),
            "d": monic(offsets["d"], self.nd),
            "f": f,
        }

    def theta_from_polynomials(
        self, *, a: Any = (1.0,), b: Any = None, c: Any = (1.0,), d: Any = (1.0,), f: Any = None
    ) -> np.ndarray:
        """Inverse of :meth:`polynomials`: monic a, c, d; b and f one polynomial per input."""
        m = self.n_inputs
        b = [np.zeros(nk + 1) for nk in self.nk] if b is None else b
        f = [np.ones(1)] * m if f is None else f
        for name, value in (("b", b), ("f", f)):
            if not isinstance(value, Sequence | np.ndarray) or len(value) != m:
                raise DimensionError(f"{name} must be a list of {m} polynomials (one per input)")
        parts = [_free(a, "a", self.na)]
        for i in range(m):
            poly = as_float_array(b[i], f"b[{i}]")
            if np.any(poly[: self.nk[i]] != 0.0):
                raise InputError(f"b[{i}] must start with nk[{i}]={self.nk[i]} zeros, got {poly}")
            parts.append(_fit(poly[self.nk[i] :], f"b[{i}]", self.nb[i]))
        parts += [_free(c, "c", self.nc), _free(d, "d", self.nd)]
        parts += [_free(f[i], f"f[{i}]", self.nf[i]) for i in range(m)]
        return np.concatenate(parts)

    # -- time domain ------------------------------------------------------------------
    def prediction_error_and_gradient(
        self, theta: Any, u: Any, y: Any
    ) -> tuple[np.ndarray, np.ndarray]:
        """ε (N, 1) and ψ = −∂ε/∂θ (N, 1, k), from rest.

        ψ columns are filtered, shifted copies of y, u_i, B_i/F_i u_i, ε and
        A y − Σ B_i/F_i u_i, e.g. ψ_{b_{i,j}} = D/(C F_i) u_i(t − nk_i − j + 1).
        """
        polys = self._split(self.check_theta(theta))
        u, y = self.check_signals(u, y)
        eps, psi = filter_miso_errors(self, polys, u.T, y[:, 0])
        return eps[:, None], np.ascontiguousarray(psi.T)[:, None, :]

    def prediction_error(self, theta: Any, u: Any, y: Any) -> np.ndarray:
        """ε(t, θ) = (D/C)(A y − Σ_i B_i/F_i u_i), shape (N, 1), from rest."""
        polys = self._split(self.check_theta(theta))
        u, y = self.check_signals(u, y)
        return filter_miso_errors(self, polys, u.T, y[:, 0], gradient=False)[0][:, None]

    def simulate(self, theta: Any, u: Any) -> np.ndarray:
        """Noise-free y = Σ_i B_i/(A F_i) u_i, shape (N, 1), from rest."""
        polys = self._split(self.check_theta(theta))
        u, _ = self.check_signals(u)
        y = np.zeros(u.shape[0])
        for i, (b, f) in enumerate(zip(polys["b"], polys["f"], strict=True)):
            y += lfilter(b, np.convolve(polys["a"], f), u[:, i])
        return y[:, None]

    def predictor_is_stable(self, theta: Any, margin: float = 0.0) -> bool:
        """True when the predictor filters 1/C and 1/F_i are stable."""
        return self.predictor_radius(theta) < 1.0 - margin

    def predictor_radius(self, theta: Any) -> float:
        """Largest root modulus of C and every F_i (the predictor's poles)."""
        polys = self._split(self.check_theta(theta))
        return max(max_root_modulus(p) for p in [polys["c"], *polys["f"]])

    def transient_length(self, theta: Any) -> int:
        """Samples until the predictor's start-up transient is below 1e-8 of its size.

        The free response of the predictor filters is a sum of modes t^j ρ^t
        (j < 4, ρ the largest root modulus of C and F_i), after the lags:
        the smallest t with (t + 1)^3 ρ^t ≤ 1e-8, plus the sum of the orders.
        """
        lags = self.na + sum(self.nb) + self.nc + self.nd + sum(self.nf) + sum(self.nk)
        radius = self.predictor_radius(theta)
        if radius <= 0.0:
            return int(lags)
        if radius >= 1.0:
            return np.iinfo(np.int64).max // 2
        rate, settle, decay = -math.log(radius), 0.0, math.log(_TRANSIENT_DECAY)
        for _ in range(200):
            previous, settle = settle, (3.0 * math.log1p(settle) - decay) / rate
            if settle == previous:
                break
        return int(lags + math.ceil(settle))

    def theta_scale(self, input_scale: np.ndarray, output_scale: np.ndarray) -> np.ndarray:
        """θ of u/s_u, y/s_y is θ / s with s = s_y/s_{u,i} on b_i and 1 elsewhere."""
        scale = np.ones(self.n_params)
        output = float(np.asarray(output_scale).ravel()[0])
        inputs = np.asarray(input_scale, dtype=float).ravel()
        for i, (start, count) in enumerate(zip(self.offsets()["b"], self.nb, strict=True)):
            scale[start : start + count] = output / inputs[i]
        return scale

    def initial_theta(self, u: Any, y: Any) -> np.ndarray:
        """A predictor-stable linear start (least squares, IV, Hannan–Rissanen).

        ARX: least squares (the PEM optimum). Otherwise a long MISO ARX fit gives
        each input's contribution G_i u_i, to which B_i/F_i is fitted by
        instrumental variables (the SISO start of :mod:`casadi_oed.initialisation`),
        then C and D by Hannan–Rissanen on the residual. One input: the SISO start.
        A structure with both A and F_i (only :class:`MISOPolynomial` itself) starts
        from A = 1.
        """
        u, y = self.check_signals(u, y)
        return miso_initial_theta(self, u.T, y[:, 0])

    # -- frequency domain -------------------------------------------------------------
    def freqresp(self, theta: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """G(e^{jω}) of shape (F, 1, m) and H(e^{jω}) of shape (F, 1, 1)."""
        parts = self._responses(self.check_theta(theta), self.check_omega(omega))
        g = np.stack([b / (parts["a"] * f) for b, f in zip(parts["b"], parts["f"], strict=True)])
        h = parts["c"] / (parts["a"] * parts["d"])
        return g.T[:, None, :], h[:, None, None]

    def gradients(self, theta: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """∂G/∂θ (k, F, 1, m) and ∂H/∂θ (k, F, 1, 1), closed form (module docstring)."""
        omega = self.check_omega(omega)
        parts = self._responses(self.check_theta(theta), omega)
        a, c, d = parts["a"], parts["c"], parts["d"]
        g = [b / (a * f) for b, f in zip(parts["b"], parts["f"], strict=True)]
        h = c / (a * d)
        dg = np.zeros((self.n_params, omega.size, 1, self.n_inputs), dtype=complex)
        dh = np.zeros((self.n_params, omega.size, 1, 1), dtype=complex)
        offsets = self.offsets()
        for j in range(self.na):
            shift = np.exp(-1j * (j + 1) * omega) / a
            dh[j, :, 0, 0] = -h * shift
            for i in range(self.n_inputs):
                dg[j, :, 0, i] = -g[i] * shift
        for i in range(self.n_inputs):
            for j in range(self.nb[i]):
                lag = self.nk[i] + j
                dg[offsets["b"][i] + j, :, 0, i] = np.exp(-1j * lag * omega) / (a * parts["f"][i])
            for j in range(self.nf[i]):
                shift = np.exp(-1j * (j + 1) * omega)
                dg[offsets["f"][i] + j, :, 0, i] = -g[i] * shift / parts["f"][i]
        for j in range(self.nc):
            dh[offsets["c"] + j, :, 0, 0] = np.exp(-1j * (j + 1) * omega) / (a * d)
        for j in range(self.nd):
            dh[offsets["d"] + j, :, 0, 0] = -h * np.exp(-1j * (j + 1) * omega) / d
        return dg, dh

    def _responses(self, theta: np.ndarray, omega: np.ndarray) -> dict[str, Any]:
        polys = self._split(theta)
        on = {key: polynomial_on_circle(polys[key], omega) for key in ("a", "c", "d")}
        on["b"] = [polynomial_on_circle(b, omega) for b in polys["b"]]
        on["f"] = [polynomial_on_circle(f, omega) for f in polys["f"]]
        return on


def _free(poly: Any, name: str, count: int) -> np.ndarray:
    poly = as_float_array(poly, name)
    if poly.size == 0 or poly[0] != 1.0:
        raise InputError(f"{name} must be monic (start with 1), got {poly}")
    return _fit(poly[1:], name, count)


def _fit(free: np.ndarray, name: str, count: int) -> np.ndarray:
    if free.size > count and np.any(free[count:] != 0.0):
        raise DimensionError(
            f"{name} has {free.size} free coefficients, the structure allows {count}"
        )
    return np.pad(free[:count], (0, max(0, count - free.size)))


class MISOARX(MISOPolynomial):
    """MISO ARX: A y = Σ_i B_i u_i + e, θ = [a; b_1; …; b_m]. G_i = B_i/A, H = 1/A.

    ``MISOARX(na, nb=[nb_1, …], nk=[nk_1, …])`` is MATLAB's ``arx(data, [na nb nk])``.
    """

    kind = "MISOARX"

    def __init__(self, na: int, nb: Any, nk: Any = 1) -> None:
        super().__init__(na=na, nb=nb, nk=nk)

    def _constructor_args(self) -> dict[str, Any]:
        return {"na": self.na, "nb": list(self.nb), "nk": list(self.nk)}


class MISOARMAX(MISOPolynomial):
    """MISO ARMAX: A y = Σ_i B_i u_i + C e, θ = [a; b_1; …; b_m; c]. G_i = B_i/A, H = C/A."""

    kind = "MISOARMAX"

    def __init__(self, na: int, nb: Any, nc: int, nk: Any = 1) -> None:
        super().__init__(na=na, nb=nb, nc=nc, nk=nk)

    def _constructor_args(self) -> dict[str, Any]:
        return {"na": self.na, "nb": list(self.nb), "nc": self.nc, "nk": list(self.nk)}


class MISOOE(MISOPolynomial):
    """MISO output error: y = Σ_i B_i/F_i u_i + e, θ = [b_1; …; b_m; f_1; …; f_m]. H = 1.

    ``MISOOE(nb=[…], nf=[…], nk=[…])`` is MATLAB's ``oe(data, [nb nf nk])``.
    """

    kind = "MISOOE"

    def __init__(self, nb: Any, nf: Any, nk: Any = 1) -> None:
        super().__init__(nb=nb, nf=nf, nk=nk)

    def _constructor_args(self) -> dict[str, Any]:
        return {"nb": list(self.nb), "nf": list(self.nf), "nk": list(self.nk)}


class MISOBJ(MISOPolynomial):
    """MISO Box–Jenkins: y = Σ_i B_i/F_i u_i + C/D e, θ = [b_1 … b_m; c; d; f_1 … f_m].

    ``MISOBJ(nb=[…], nc, nd, nf=[…], nk=[…])`` is MATLAB's ``bj(data, [nb nc nd nf nk])``.
    """

    kind = "MISOBJ"

    def __init__(self, nb: Any, nc: int, nd: int, nf: Any, nk: Any = 1) -> None:
        super().__init__(nb=nb, nc=nc, nd=nd, nf=nf, nk=nk)

    def _constructor_args(self) -> dict[str, Any]:
        return {
            "nb": list(self.nb),
            "nc": self.nc,
            "nd": self.nd,
            "nf": list(self.nf),
            "nk": list(self.nk),
        }


_KINDS = {cls.kind: cls for cls in (MISOARX, MISOARMAX, MISOOE, MISOBJ, MISOPolynomial)}


def miso_from_dict(description: dict[str, Any]) -> MISOPolynomial:
    """Rebuild a MISO structure from its :meth:`MISOPolynomial.to_dict`."""
    if not isinstance(description, dict):
        raise InputTypeError(f"description must be a dict, got {type(description).__name__}")
    kind = description.get("model")
    if kind not in _KINDS:
        raise InputError(f"model must be one of {sorted(_KINDS)}, got {kind!r}")
    args = {key: value for key, value in description.items() if key != "model"}
    try:
        return _KINDS[kind](**args)
    except TypeError as error:
        raise InputError(f"{kind} description has bad fields {sorted(args)}: {error}") from None


for _kind in _KINDS:
    register_model_kind(_kind, miso_from_dict)
