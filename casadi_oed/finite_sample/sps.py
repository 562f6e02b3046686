"""Sign-perturbed sums (SPS): an exact finite-sample confidence region for ARX and FIR models.

The method of Csáji, Campi and Weyer: B. Cs. Csáji, M. C. Campi, E. Weyer,
"Sign-Perturbed Sums: A New System Identification Approach for Constructing Exact
Non-Asymptotic Confidence Regions in Linear Regression Models", IEEE Trans. Signal
Processing 63(1):169–181, 2015 (FIR, linear regression, and the outer ellipsoid of its
§VI); and "Sign-perturbed sums (SPS): a method for constructing exact finite-sample
confidence regions for general linear systems", Proc. 51st IEEE CDC, 2012 (ARX: the
perturbed sums are built from outputs regenerated with sign-perturbed residuals).

For a parameter θ the m − 1 sign-perturbed sums

    S_i(θ) = R̄_i(θ)^(-1/2) (1/n) Σ_t φ̄_i,t(θ) α_i,t ε_t(θ),  α_i,t = ±1 at random,

and the unperturbed S_0(θ) (α = 1, the measured regressors) are compared through
Z_i = ‖S_i‖²: θ belongs to the region when Z_0(θ) is not among the q largest
(ties broken by a random permutation). If the true system is in the structure, the
input does not depend on the noise (open loop), the initial conditions are known
(:class:`SPSSettings` ``from_rest``) and the noise is independent and symmetric about
zero — no other assumption, Gaussian or not, any N — the region contains the true θ0
with probability exactly 1 − q/m. Where the asymptotic ellipsoid (6.8)
of Bombois (2013) is only right as N → ∞, this region is right at every N.

Z_i(θ) = g_iᵀ R̄_i⁻¹ g_i with g_i the sum, so no matrix square root is needed; the
membership of many θ is one batch of numpy operations (a rank among m numbers).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..checks import as_float_array, check_fields, count, flag, known_fields
from ..dataset import Dataset
from ..errors import DimensionError, InputError, InputTypeError, NotInformativeError
from ..structures import ARX, FIR, PolynomialStructure
from ..uncertainty import Ellipsoid

__all__ = ["SPSRegion", "SPSSettings", "sps_region"]

#: Floats per batch of the ARX membership test (θ count × sums × samples × parameters).
_BATCH_FLOATS = 4_000_000


@known_fields
@dataclass(frozen=True)
class SPSSettings:
    """The size of an SPS region: confidence exactly 1 − ``n_excluded`` / ``n_sums``.

    Parameters
    ----------
    n_sums : int
        m, the number of sums (the unperturbed one and m − 1 sign-perturbed ones), >= 2.
    n_excluded : int
        q, 1 <= q < m: θ is rejected when Z_0(θ) is among the q largest of the m.
    from_rest : bool
        True: the system was at rest before the first sample (every sample enters the
        sums, the regressors start from zeros, as :func:`casadi_oed.simulate`
        produces). False: the first max(na, nk + nb − 1) samples are the initial
        conditions and only the later ones enter the sums.
    """

    n_sums: int = 100
    n_excluded: int = 5
    from_rest: bool = True

    def __post_init__(self) -> None:
        check_fields(self, {"n_sums": count(2), "n_excluded": count(1), "from_rest": flag()})
        if self.n_excluded >= self.n_sums:
            raise InputError(
                f"n_excluded must be < n_sums = {self.n_sums} (the confidence is "
                f"1 - n_excluded/n_sums > 0), got n_excluded={self.n_excluded}"
            )

    @property
    def confidence(self) -> float:
        """1 − q/m, the exact probability that the region contains θ0."""
        return 1.0 - self.n_excluded / self.n_sums


def _regressors(y: np.ndarray, u: np.ndarray, na: int, nb: int, nk: int) -> np.ndarray:
    """φ_t = [−y(t−1) … −y(t−na), u(t−nk) … u(t−nk−nb+1)] with zeros before t = 0."""
    n = y.size
    phi = np.zeros((n, na + nb))
    for j in range(1, na + 1):
        phi[j:, j - 1] = -y[: n - j]
    for j in range(nb):
        lag = nk + j
        if lag < n:
            phi[lag:, na + j] = u[: n - lag]
    return phi


def _structure_orders(structure: Any) -> tuple[int, int, int]:
    if not isinstance(structure, ARX | FIR) and not (
        isinstance(structure, PolynomialStructure)
        and structure.nc == structure.nd == structure.nf == 0
    ):
        raise InputTypeError(
            f"structure must be an ARX or FIR structure (SPS needs a linear regression), "
            f"got {structure!r}"
        )
    return structure.na, structure.nb, structure.nk


def _data_arrays(data: Any) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(data, Dataset):
        raise InputTypeError(f"data must be a casadi_oed Dataset, got {type(data).__name__}")
    y, u = np.asarray(data.y, dtype=float), np.asarray(data.u, dtype=float)
    if y.ndim != 1 or u.ndim != 1:
        raise DimensionError(
            f"data must have one input and one output channel, got u {u.shape}, y {y.shape}"
        )
    return y, u


@dataclass(frozen=True, eq=False)
class SPSRegion:
    """The SPS confidence region of one data record; built by :func:`sps_region`.

    Attributes
    ----------
    structure : PolynomialStructure
        The ARX or FIR structure.
    theta_ls : numpy.ndarray, shape (k,)
        The least-squares estimate (always in the region: Z_0(θ̂) = 0).
    settings : SPSSettings
    information : numpy.ndarray, shape (k, k)
        R = (1/n) Σ φ_t φ_tᵀ of the measured regressors.
    """

    structure: PolynomialStructure
    theta_ls: np.ndarray
    settings: SPSSettings
    information: np.ndarray
    _y: np.ndarray = field(repr=False)
    _u: np.ndarray = field(repr=False)
    _phi: np.ndarray = field(repr=False)
    _signs: np.ndarray = field(repr=False)
    _order: np.ndarray = field(repr=False)

    @property
    def confidence(self) -> float:
        """1 − q/m: P(θ0 in the region), exactly."""
        return self.settings.confidence

    @property
    def _start(self) -> int:
        return self.n_samples - self._phi.shape[0]

    @property
    def n_samples(self) -> int:
        """N, the length of the record."""
        return int(self._y.size)

    def _theta_rows(self, theta: Any) -> np.ndarray:
        rows = as_float_array(np.atleast_2d(theta), "theta", ndim=2)
        k = self.structure.n_params
        if rows.shape[1] != k:
            raise DimensionError(
                f"theta must have {k} entries ({', '.join(self.structure.parameter_names)}) "
                f"per row, got {rows.shape[1]}"
            )
        return rows

    def contains(self, theta: Any) -> bool | np.ndarray:
        """θ in the region; vectorised over the rows of a 2-D ``theta``.

        Parameters
        ----------
        theta : array_like, shape (k,) or (K, k)

        Returns
        -------
        bool, or numpy.ndarray of bool, shape (K,)
        """
        inside = self.ranks(theta) <= self.settings.n_sums - self.settings.n_excluded
        return bool(inside[0]) if np.ndim(theta) == 1 else inside

    def ranks(self, theta: Any) -> np.ndarray:
        """The rank (1 … m) of Z_0(θ) among the m values Z_i(θ), ties by the permutation.

        Parameters
        ----------
        theta : array_like, shape (k,) or (K, k)

        Returns
        -------
        numpy.ndarray of int, shape (K,)
        """
        rows = self._theta_rows(theta)
        z0, zi = self._fir_values(rows) if self.structure.na == 0 else self._arx_values(rows)
        below = zi < z0[:, None]
        tied = (zi == z0[:, None]) & (self._order[1:] < self._order[0])[None, :]
        return 1 + np.count_nonzero(below | tied, axis=1)

    def _fir_values(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Z_0 and Z_i of an FIR model: quadratic in θ, from sums computed once."""
        phi, y = self._phi, self._y[self._start :]
        n = phi.shape[0]
        inverse = np.linalg.inv(self.information)
        g0 = (phi.T @ y)[None, :] / n - rows @ self.information
        perturbed = (self._signs * y) @ phi / n  # (m−1, k)
        mixed = np.einsum("it,td,te->ide", self._signs, phi, phi) / n
        gi = perturbed[None] - np.einsum("ide,ke->kid", mixed, rows)
        z0 = np.einsum("kd,de,ke->k", g0, inverse, g0)
        zi = np.einsum("kid,de,kie->ki", gi, inverse, gi)
        return z0, zi

    def _arx_values(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Z_0 and Z_i of an ARX model, in batches of θ (outputs regenerated per θ)."""
        n, k = self._phi.shape
        size = max(1, _BATCH_FLOATS // max(1, self._signs.shape[0] * n * k))
        parts = [self._arx_batch(rows[i : i + size]) for i in range(0, rows.shape[0], size)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def _arx_batch(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        na, start = self.structure.na, self._start
        y, u = self._y, self._u
        full = _regressors(y, u, na, self.structure.nb, self.structure.nk)
        residual = y[None, :] - rows @ full.T  # ε_t(θ), (K, N)
        residual[:, :start] = 0.0
        signs = np.zeros((self._signs.shape[0], y.size))
        signs[:, start:] = self._signs
        drive = (full[:, na:] @ rows[:, na:].T).T[:, None, :] + signs[None] * residual[:, None]
        outputs = np.zeros(drive.shape)
        outputs[:, :, :start] = y[:start]
        a = rows[:, :na]
        for t in range(start, y.size):  # ȳ = (B u + α ε) / A, all θ and sums at once
            lags = min(na, t)
            past = outputs[:, :, t - lags : t][:, :, ::-1]
            outputs[:, :, t] = drive[:, :, t] - np.einsum("kj,kij->ki", a[:, :lags], past)
        phi_bar = np.zeros((*outputs.shape, na + self.structure.nb))
        for j in range(1, na + 1):
            phi_bar[:, :, j:, j - 1] = -outputs[:, :, :-j]
        phi_bar[..., na:] = full[None, None, :, na:]
        phi_bar = phi_bar[:, :, start:]
        weighted = (signs[None] * residual[:, None])[:, :, start:]
        n = y.size - start
        gi = np.einsum("kitd,kit->kid", phi_bar, weighted) / n
        ri = np.einsum("kitd,kite->kide", phi_bar, phi_bar) / n
        zi = np.einsum("kid,kid->ki", gi, np.linalg.solve(ri, gi[..., None])[..., 0])
        g0 = residual[:, start:] @ self._phi / n
        z0 = np.einsum("kd,kd->k", g0, np.linalg.solve(self.information, g0.T).T)
        return z0, zi

    def bounding_ellipsoid(self) -> Ellipsoid:
        """An ellipsoid that contains the whole region (FIR), Csáji et al. (2015) §VI.

        The region lies in {θ : (θ − θ̂)ᵀ R (θ − θ̂) ≤ r}, r the q-th largest of
        γ_i = max {Z_0(θ) : Z_0(θ) ≤ Z_i(θ)}. Each γ_i is a one-constraint quadratic
        programme: by the S-lemma it is the minimum over λ of the closed-form dual
        value, a one-dimensional convex search (no SDP); any λ gives an upper bound,
        so an inexact search only enlarges the ellipsoid.

        Returns
        -------
        Ellipsoid
            Centred at :attr:`theta_ls`, information R, χ = r (``alpha`` is the
            region's confidence: the ellipsoid contains θ0 at least that often).

        Raises
        ------
        InputError
            For an ARX structure (its sums are not quadratic in θ).
        NotInformativeError
            If q or more perturbed sums are unbounded along a direction (a very short
            record: with N samples and k = 2, a sign pattern with a single −1 makes
            one sum degenerate with probability about 2N/2^N); :attr:`bounded` says
            so beforehand.
        """
        radius, direction = self._outer_radius
        if not np.isfinite(radius):
            raise NotInformativeError(
                f"the data are too short to bound the SPS region: at least n_excluded="
                f"{self.settings.n_excluded} of the perturbed sums are unbounded along a "
                f"direction (see .directions); use more samples (N = {self.n_samples})",
                direction[:, None],
                self.structure.parameter_names,
                self.theta_ls,
            )
        return Ellipsoid(self.theta_ls, self.information, radius, self.confidence)

    @property
    def bounded(self) -> bool:
        """Whether :meth:`bounding_ellipsoid` is finite (FIR; False for a short record)."""
        return bool(np.isfinite(self._outer_radius[0]))

    @functools.cached_property
    def _outer_radius(self) -> tuple[float, np.ndarray]:
        if self.structure.na != 0:
            raise InputError(
                f"bounding_ellipsoid is available for an FIR structure only, got "
                f"{self.structure!r}; use contains() on a grid for ARX"
            )
        gammas, directions = _dual_bounds(self)
        order = np.argsort(gammas)[::-1]
        chosen = order[self.settings.n_excluded - 1]
        return float(gammas[chosen]), directions[order[0]]

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners of the box around :meth:`bounding_ellipsoid` (FIR)."""
        ellipsoid = self.bounding_ellipsoid()
        half = np.sqrt(ellipsoid.chi2 * np.diag(ellipsoid.covariance))
        return ellipsoid.center - half, ellipsoid.center + half


def _dual_bounds(region: SPSRegion) -> tuple[np.ndarray, np.ndarray]:
    """γ_i for every perturbed sum: min over λ of λ‖h‖² + λ² Σ μ_j² c_j² / (λ(1−μ_j²) − 1).

    In x = R^(1/2)(θ − θ̂), Z_0 = ‖x‖² and S_i = h_i − M_i x; M_i = V diag(μ) Vᵀ and
    c = Vᵀ h_i. The dual is finite for λ > λ_low = 1/(1 − max μ²) and convex in λ,
    so a golden-section search on log(λ/λ_low − 1), all sums at once, finds its minimum.
    """
    phi, y = region._phi, region._y[region._start :]
    n = phi.shape[0]
    values, vectors = np.linalg.eigh(region.information)
    root_inverse = vectors @ np.diag(values**-0.5) @ vectors.T
    residual = y - phi @ region.theta_ls
    h = (region._signs * residual) @ phi @ root_inverse / n  # (m−1, k)
    mixed = np.einsum("it,td,te->ide", region._signs, phi, phi) / n
    mixed = root_inverse @ mixed @ root_inverse
    mu, basis = np.linalg.eigh(0.5 * (mixed + np.swapaxes(mixed, 1, 2)))
    mu2 = mu**2
    c2 = np.einsum("idj,id->ij", basis, h) ** 2
    h2 = np.sum(h**2, axis=1)
    top = np.max(mu2, axis=1)
    bounded = top < 1.0 - 1e-12
    low = 1.0 / (1.0 - np.where(bounded, top, 0.0))

    def dual(t: np.ndarray) -> np.ndarray:
        lam = low * (1.0 + np.exp(t))
        denominator = lam[:, None] * (1.0 - mu2) - 1.0  # >= (λ − λ_low)(1 − μ²) > 0
        with np.errstate(divide="ignore", invalid="ignore"):  # unbounded sums: set to inf
            return lam * h2 + lam**2 * (mu2 * c2 / denominator).sum(axis=1)

    left, right = np.full(low.shape, -20.0), np.full(low.shape, 25.0)
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    a, b = right - ratio * (right - left), left + ratio * (right - left)
    fa, fb = dual(a), dual(b)
    for _ in range(50):  # one new point a step; the bracket shrinks to 45 · 0.618^50 < 1e-8
        lower = fa < fb
        right, left = np.where(lower, b, right), np.where(lower, left, a)
        keep, f_keep = np.where(lower, a, b), np.where(lower, fa, fb)
        new = np.where(lower, right - ratio * (right - left), left + ratio * (right - left))
        f_new = dual(new)
        a, fa = np.where(lower, new, keep), np.where(lower, f_new, f_keep)
        b, fb = np.where(lower, keep, new), np.where(lower, f_keep, f_new)
    best = np.minimum(fa, fb)  # any λ bounds γ_i from above: the smaller is still valid
    top_vectors = basis[np.arange(basis.shape[0]), :, np.argmax(mu2, axis=1)]
    directions = top_vectors @ root_inverse  # back to θ coordinates (rows)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return np.where(bounded, best, np.inf), directions


def sps_region(
    structure: PolynomialStructure,
    data: Dataset,
    *,
    settings: SPSSettings | None = None,
    rng: np.random.Generator | int | None = None,
) -> SPSRegion:
    """The SPS confidence region of an ARX or FIR model from one record (Csáji et al. 2015).

    Parameters
    ----------
    structure : ARX or FIR
        The model structure (A y = B u + e; FIR when na = 0).
    data : Dataset
        One open-loop record (SISO). The noise must be independent and symmetric
        about zero; its distribution need not be known.
    settings : SPSSettings, optional
        m, q and whether the system started at rest (default m = 100, q = 5: 95 %).
    rng : numpy.random.Generator or int, optional
        Source of the random signs and of the tie-breaking permutation (the
        exactness of the confidence holds over these too).

    Returns
    -------
    SPSRegion
        ``contains(theta)``, ``ranks(theta)``, and for FIR ``bounding_ellipsoid()``
        and ``bounding_box()``.

    Raises
    ------
    InputTypeError
        A structure other than ARX/FIR, data that are not a Dataset, bad settings or rng.
    DimensionError
        Multichannel data, or fewer usable samples than parameters.
    NotInformativeError
        If the regressors do not excite every parameter (R singular).
    """
    na, nb, nk = _structure_orders(structure)
    settings = SPSSettings() if settings is None else settings
    if not isinstance(settings, SPSSettings):
        raise InputTypeError(f"settings must be an SPSSettings, got {type(settings).__name__}")
    if rng is not None and not isinstance(rng, np.random.Generator | int | np.integer):
        raise InputTypeError(f"rng must be a numpy Generator, an int seed or None, got {rng!r}")
    if isinstance(rng, bool):
        raise InputTypeError(f"rng must be a numpy Generator, an int seed or None, got {rng!r}")
    y, u = _data_arrays(data)
    start = 0 if settings.from_rest else max(na, nk + nb - 1)
    phi = _regressors(y, u, na, nb, nk)[start:]
    k = na + nb
    if phi.shape[0] <= k:
        raise DimensionError(
            f"data must have more than {k} usable samples for {structure!r}, got {phi.shape[0]}"
        )
    information = phi.T @ phi / phi.shape[0]
    values, vectors = np.linalg.eigh(information)
    if values[0] <= 1e-12 * max(values[-1], 1e-300):
        raise NotInformativeError(
            f"data do not excite every parameter of {structure!r} (the regressor matrix is "
            f"singular, eigenvalues {values}); use a richer input",
            vectors[:, values <= 1e-12 * max(values[-1], 1e-300)],
            structure.parameter_names,
        )
    generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    signs = generator.choice(np.array([-1.0, 1.0]), size=(settings.n_sums - 1, phi.shape[0]))
    order = generator.permutation(settings.n_sums)
    theta_ls = np.linalg.solve(information, phi.T @ y[start:] / phi.shape[0])
    return SPSRegion(structure, theta_ls, settings, information, y, u, phi, signs, order)
