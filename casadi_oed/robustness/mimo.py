"""Worst-case σ_max of multivariable loop transfers over D, as a bracket per frequency.

For a MIMO ARX model (A and B affine in θ), a MIMO controller given by its
frequency response C(e^{jω}) (m × p, u = −C y) and the identified ellipsoid U
(6.8), :func:`mimo_worst_case` returns, at every frequency,

* ``upper``: the least γ of the multiplier LMI (‡) of
  :mod:`~casadi_oed.robustness.mimo_lft` (Bombois (2013), J.09: separation of
  graphs with Δ = I ⊗ θ; a sufficient bound, exact for one output);
* ``lower``: the largest σ_max(T(θ)) over sampled θ on the boundary of U and the
  axes of U, improved by a projected gradient ascent on the boundary from the
  best sample (every value is attained by a θ ∈ U);

so sup_{θ∈U} σ_max(T(e^{jω}, θ)) ∈ [lower, upper]. :func:`mimo_robust_stability`
gives the structured-singular-value bound μ(ω) of the closed-loop characteristic
matrix A + BC over U; μ < 1 on the grid with a nominally stable loop is the
sufficient robust-stability condition (Bombois (2013) §6.3, remarks on MIMO).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import as_float_array, check_fields, count, known_fields
from ..errors import DimensionError, InputError, InputTypeError, SolverError
from ..threads import one_blas_thread
from ..uncertainty import Ellipsoid
from .mimo_lft import (
    MIMO_TRANSFERS,
    affine_arx,
    centred,
    lmi_blocks,
    parameter_rows,
    row_whitened,
    transfer_fraction,
    transfer_value,
)
from .mimo_solve import (
    certified_level,
    clarabel_bound,
    cvxpy_bound,
    lmi_data,
    lmi_terms,
    solve_lmi,
    solve_lmi_batch,
    solve_lmi_multipliers,
)

__all__ = [
    "MIMOBracketSettings",
    "MIMORobustStability",
    "MIMOWorstCase",
    "mimo_robust_stability",
    "mimo_worst_case",
]

_SOLVERS = ("dense", "clarabel", "cvxpy")


@known_fields
@dataclass(frozen=True)
class MIMOBracketSettings:
    """Settings of :func:`mimo_worst_case` and :func:`mimo_robust_stability`.

    Parameters
    ----------
    samples : int
        θ on the boundary of U (uniform directions) for the lower bound, ≥ 1.
    ascent_steps : int
        Projected gradient steps on the boundary from the best sample (0: none).
    seed : int
        Seed of the sampled directions.
    solver : {"dense", "clarabel", "cvxpy"}
        ``"dense"``: the LMI solved by the small dense interior-point method of
        :mod:`~casadi_oed.robustness.mimo_ipm` on its complex Hermitian form,
        Clarabel when that run does not converge to agreement; ``"clarabel"``:
        the LMI's conic data assembled here, Clarabel called directly;
        ``"cvxpy"``: one cvxpy Problem per frequency (the reference). Every
        path's bound is certified a posteriori.
    bisection_steps : int
        The resolution of μ in :func:`mimo_robust_stability`, ≥ 1: the level
        iteration stops when a step lowers the certified μ by less than
        2^−bisection_steps relative (the resolution of as many bisection steps on a
        factor-2 bracket).
    """

    samples: int = 400
    ascent_steps: int = 30
    seed: int = 0
    solver: str = "dense"
    bisection_steps: int = 14

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "samples": count(1),
                "ascent_steps": count(0),
                "seed": count(0),
                "bisection_steps": count(1),
            },
        )
        if self.solver not in _SOLVERS:
            raise InputError(f"solver must be one of {', '.join(_SOLVERS)}, got {self.solver!r}")


@dataclass(frozen=True)
class MIMOWorstCase:
    """sup_{θ∈U} σ_max(T(e^{jω}, θ)) ∈ [lower, upper] per frequency.

    Attributes
    ----------
    omega : numpy.ndarray, shape (F,)
    lower, upper : numpy.ndarray, shape (F,)
        The attained (sampled and ascended) and the certified (LMI) bounds;
        ``upper`` is the least γ certified by the solver's multipliers (an
        eigenvalue computation after the solve), so it is a valid bound up to
        floating-point round-off whatever the solver's accuracy, and at most
        about 1e-8 relative above the LMI's optimum when the solve succeeds.
    nominal : numpy.ndarray, shape (F,)
        σ_max(T(θ̂)).
    theta : numpy.ndarray, shape (F, k)
        The θ ∈ U attaining ``lower``.
    transfer : str
    """

    omega: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    nominal: np.ndarray
    theta: np.ndarray
    transfer: str

    @property
    def gap(self) -> np.ndarray:
        """Relative gap (upper − lower) / upper per frequency."""
        return (self.upper - self.lower) / self.upper

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "omega": self.omega.tolist(),
            "lower": self.lower.tolist(),
            "upper": self.upper.tolist(),
            "nominal": self.nominal.tolist(),
            "theta": self.theta.tolist(),
            "transfer": self.transfer,
        }


@dataclass(frozen=True)
class MIMORobustStability:
    """The μ bound of A + BC over U per frequency (sufficient: μ < 1 everywhere).

    Attributes
    ----------
    omega : numpy.ndarray, shape (F,)
    mu_upper : numpy.ndarray, shape (F,)
        An upper bound of the structured singular value, certified by the
        multipliers of an LMI solve (λ_max of their combination below −1e-9), the
        level iteration stopped when a step gains less than 2^−bisection_steps.
    """

    omega: np.ndarray
    mu_upper: np.ndarray

    @property
    def certified(self) -> bool:
        """True when μ < 1 at every grid frequency (the loop must be nominally stable)."""
        return bool(np.all(self.mu_upper < 1.0))


def _checked(structure: Any, ellipsoid: Any, controller: Any, omega: Any) -> tuple[Any, ...]:
    from ..multivariable import MIMOARX

    if not isinstance(structure, MIMOARX):
        raise InputTypeError(
            f"structure must be a MIMOARX (A and B affine in θ), got {type(structure).__name__}"
        )
    if not isinstance(ellipsoid, Ellipsoid):
        raise InputTypeError(f"ellipsoid must be an Ellipsoid, got {type(ellipsoid).__name__}")
    if ellipsoid.dimension != structure.n_params:
        raise DimensionError(
            f"ellipsoid has dimension {ellipsoid.dimension} but the structure has "
            f"{structure.n_params} parameters"
        )
    omega = as_float_array(np.atleast_1d(omega), "omega", ndim=1)
    if np.any(omega < 0) or np.any(omega > np.pi):
        raise InputError(f"omega must lie in [0, π] rad/sample, got [{omega.min()}, {omega.max()}]")
    response = np.asarray(controller)
    if response.dtype.kind not in "biufc":
        raise InputTypeError(f"controller must be a complex array (F, m, p), got {response.dtype}")
    shape = (omega.size, structure.n_inputs, structure.n_outputs)
    if response.shape != shape:
        raise DimensionError(
            f"controller must be the frequency response C(e^(jω)) of shape {shape} "
            f"(F, m, p), got {response.shape}"
        )
    if not np.all(np.isfinite(response)):
        raise InputError("controller must be finite (no NaN or inf)")
    return omega, response.astype(complex)


def _fraction(structure, ellipsoid, controller, omega, transfer):
    if transfer not in MIMO_TRANSFERS:
        raise InputError(f"transfer must be one of {', '.join(MIMO_TRANSFERS)}, got {transfer!r}")
    center = ellipsoid.center
    a, b = affine_arx(structure, omega)
    a, b = centred(a, center), centred(b, center)
    reference = structure.freqresp(center, omega)[0] if transfer == "relative_error" else None
    parts = transfer_fraction(transfer, a, b, controller, reference)
    if np.any(np.abs(np.linalg.det(parts[2][0])) < 1e-12):
        raise InputError(
            f"the nominal loop is singular on the unit circle for {transfer} (det D(θ̂) = 0 at "
            "some ω): choose a stabilising controller"
        )
    return parts, parameter_rows(a, b)


def _lower(parts, root, settings):
    """Sampled boundary and axes of U, then projected gradient ascent per frequency."""
    e0, left, d, r = parts
    k = root.shape[0]
    rng = np.random.default_rng(settings.seed)
    x = rng.standard_normal((settings.samples, k))
    x = np.vstack([x / np.linalg.norm(x, axis=1, keepdims=True), np.eye(k), -np.eye(k)])
    values = transfer_value(e0, left, d, r, x @ root.T)
    best = np.argmax(values, axis=0)
    point, value = x[best], values[best, np.arange(values.shape[1])]
    step = np.full(point.shape[0], 0.3)
    for _ in range(settings.ascent_steps):
        grad = _gradient(parts, root, point)
        trial = point + step[:, None] * grad
        trial /= np.linalg.norm(trial, axis=1, keepdims=True)
        new = _values_at(parts, root, trial)
        better = new > value
        point[better], value[better] = trial[better], new[better]
        step = np.where(better, step * 1.5, step * 0.5)
    return value, point


def _values_at(parts, root, x):
    """σ_max at one whitened point per frequency, x (F, k)."""
    e0, left, d, r = parts
    delta = x @ root.T
    d_x = d[0] + np.einsum("fk,kfij->fij", delta, d[1:])
    r_x = r[0] + np.einsum("fk,kfij->fij", delta, r[1:])
    t = e0 + left @ np.linalg.solve(d_x, r_x)
    return np.linalg.svd(t, compute_uv=False)[:, 0]


def _gradient(parts, root, x):
    """∂σ_max/∂x at one point per frequency: Re(uᴴ ∂T v), ∂T = L D⁻¹(R_j − D_j D⁻¹ R)."""
    e0, left, d, r = parts
    delta = x @ root.T
    d_x = d[0] + np.einsum("fk,kfij->fij", delta, d[1:])
    r_x = r[0] + np.einsum("fk,kfij->fij", delta, r[1:])
    z = np.linalg.solve(d_x, r_x)
    u, _, vh = np.linalg.svd(e0 + left @ z)
    u1, v1 = u[:, :, 0], vh[:, 0, :].conj()
    lu = np.einsum("fi,fij->fj", u1.conj(), left)
    wl = np.linalg.solve(np.swapaxes(d_x, 1, 2), lu[:, :, None])[:, :, 0]
    change = r[1:] - d[1:] @ z[None]
    grad_theta = np.einsum("fi,kfij,fj->fk", wl, change, v1).real
    grad = grad_theta @ root
    # the tangent part only: the boundary of the ball is kept by renormalising.
    return grad - np.sum(grad * x, axis=1, keepdims=True) * x


def _upper(e0, left, d_w, r_w, sorted_rows, solver):
    """The certified γ of the multiplier LMI at each frequency."""
    blocks = [
        lmi_blocks(e0[f], left[f], d_w[:, f], r_w[:, f], sorted_rows) for f in range(e0.shape[0])
    ]
    values = np.full(len(blocks), np.inf)
    if solver == "dense":
        data = [lmi_data(*block) for block in blocks]
        stacked = [np.array([item[i] for item in data]) for i in range(3)]
        values = np.array([value for value, _ in solve_lmi_batch(*stacked, data[0][3])])
    for f, block in enumerate(blocks):
        if np.isfinite(values[f]):
            continue
        try:
            # "dense" reaches here only when the batch's Clarabel retry failed too.
            if solver == "clarabel":
                values[f] = clarabel_bound(*block, dense=False)
            else:
                values[f] = cvxpy_bound(*block)
        except SolverError:
            if solver != "clarabel":
                raise
            # Clarabel on the raw data failed numerically: cvxpy's scaled copy of the
            # same LMI is the fallback; its failure is raised.
            values[f] = cvxpy_bound(*block)
    return np.sqrt(np.maximum(values, 0.0))


def mimo_worst_case(
    structure: Any,
    ellipsoid: Ellipsoid,
    controller: Any,
    omega: Any,
    *,
    transfer: str = "four_block",
    settings: MIMOBracketSettings | None = None,
) -> MIMOWorstCase:
    """The bracket [lower, upper] of sup_{θ∈U} σ_max(T(e^{jω}, θ)) per frequency.

    Parameters
    ----------
    structure : MIMOARX
    ellipsoid : Ellipsoid
        U of (6.8) (e.g. ``estimate.ellipsoid(0.95)``).
    controller : array_like, complex, shape (F, m, p)
        C(e^{jω}) on ``omega``, in the loop u = −C y.
    omega : array_like, shape (F,)
        Frequencies in [0, π] rad/sample.
    transfer : {"four_block", "sensitivity", "complementary_sensitivity", "relative_error"}
        T: [G; I](I + CG)⁻¹[C, I], (I + GC)⁻¹, GC(I + GC)⁻¹ or G⁻¹(G − G(θ̂)).
    settings : MIMOBracketSettings, optional

    Returns
    -------
    MIMOWorstCase

    Raises
    ------
    InputError, InputTypeError, DimensionError
        For inputs outside what is allowed (named in the message).
    SolverError
        If an LMI is solved neither by Clarabel directly nor through cvxpy.
    """
    settings = MIMOBracketSettings() if settings is None else settings
    if not isinstance(settings, MIMOBracketSettings):
        raise InputTypeError(
            f"settings must be a MIMOBracketSettings, got {type(settings).__name__}"
        )
    omega, controller = _checked(structure, ellipsoid, controller, omega)
    parts, rows = _fraction(structure, ellipsoid, controller, omega, transfer)
    covariance = np.linalg.inv(ellipsoid.information)
    root = np.linalg.cholesky(ellipsoid.chi2 * covariance)
    lower, point = _lower(parts, root, settings)
    e0, left, d, r = parts
    d_w = row_whitened(d, covariance, ellipsoid.chi2, rows)
    r_w = row_whitened(r, covariance, ellipsoid.chi2, rows)
    with one_blas_thread():
        upper = _upper(e0, left, d_w, r_w, np.sort(rows), settings.solver)
    nominal = transfer_value(e0, left, d, r, np.zeros((1, root.shape[0])))[0]
    theta = ellipsoid.center + point @ root.T
    return MIMOWorstCase(omega, lower, upper, nominal, theta, transfer)


def mimo_robust_stability(
    structure: Any,
    ellipsoid: Ellipsoid,
    controller: Any,
    omega: Any,
    *,
    settings: MIMOBracketSettings | None = None,
) -> MIMORobustStability:
    """The μ upper bound of the characteristic matrix A + BC over U, per frequency.

    μ(ω) < 1 at a frequency certifies det(A + BC)(e^{jω}, θ) ≠ 0 for every θ ∈ U
    (the multiplier LMI of :mod:`~casadi_oed.robustness.mimo_lft` with the ball
    scaled by 1/μ; the least certified μ by a level iteration on μ², each step's
    multipliers giving the next μ by a generalised eigenvalue, 3–5 LMIs per
    frequency where a bisection needs 15–20); with a nominally stable loop,
    μ < 1 at every frequency is sufficient for robust stability (checked on the
    grid).

    Parameters
    ----------
    structure, ellipsoid, controller, omega, settings
        As for :func:`mimo_worst_case`.

    Returns
    -------
    MIMORobustStability
    """
    settings = MIMOBracketSettings() if settings is None else settings
    if not isinstance(settings, MIMOBracketSettings):
        raise InputTypeError(
            f"settings must be a MIMOBracketSettings, got {type(settings).__name__}"
        )
    omega, controller = _checked(structure, ellipsoid, controller, omega)
    parts, rows = _fraction(structure, ellipsoid, controller, omega, "sensitivity")
    covariance = np.linalg.inv(ellipsoid.information)
    d_w = row_whitened(parts[2], covariance, ellipsoid.chi2, rows)
    sorted_rows = np.sort(rows)
    resolution = 2.0**-settings.bisection_steps
    with one_blas_thread():
        phis = [lmi_blocks(None, None, d_w[:, f], None, sorted_rows)[2] for f in range(omega.size)]
        mu = _mu_levels(phis, resolution, settings.solver == "dense")
    return MIMORobustStability(omega, mu)


_MU_MARGIN = 1e-9  # λ_max of the normalised multipliers' combination must be below −margin


def _mu_level(phis: list[np.ndarray], resolution: float, dense: bool) -> float:
    """:func:`_mu_levels` at one frequency."""
    return _mu_levels([phis], resolution, dense)[0]


def _mu_levels(phis: list[list[np.ndarray]], resolution: float, dense: bool) -> np.ndarray:
    """Least certified μ per frequency by the level (Dinkelbach) iteration on t = μ², from t = 1.

    At t_k the LMI min s s.t. Σ_s Φ_sᴴ(x_s diag(1, −t_k I) + i S_s)Φ_s ⪯ s I,
    Σ x_s = 1 is solved; its multipliers certify every t above
    t_{k+1} = the least t with P − t Q ⪯ −margin·I (P, Q their combinations of
    diag(1, 0) and diag(0, I): a generalised eigenvalue), and t_{k+1} < t_k
    whenever s* < 0. Every t_k after the first is certified exactly as a
    bisection point is (:func:`_mu_check`); the iteration stops when a step
    gains less than ``resolution`` relative in μ. Multipliers certifying no
    finite t (t_k far below μ²'s bound) restart from 4 t_k, as the bisection's
    doubling does. The frequencies still iterating are solved as one batch
    (``dense``) or one by one by Clarabel.
    """
    pairs = [lmi_terms(one, scale=0.0) for one in phis]
    n_scales = pairs[0][1]
    base = np.array([pair[0] for pair in pairs])
    growth = (
        base[:, :n_scales] - np.array([lmi_terms(one, scale=1.0)[0] for one in phis])[:, :n_scales]
    )
    size, n = len(phis), base.shape[2]
    level, best = np.ones(size), np.full(size, np.inf)
    best_weights: list[np.ndarray | None] = [None] * size
    active = np.arange(size)
    for _ in range(60):
        if active.size == 0:
            break
        terms = base[active].copy()
        terms[:, :n_scales] -= level[active, None, None, None] * growth[active]
        solved = _mu_solves(terms, n_scales, n, dense)
        keep = []
        for f, (_, weights) in zip(active, solved, strict=True):
            candidate, weights = _mu_candidate(base[f], growth[f], weights, n_scales)
            if not np.isfinite(candidate):
                if np.isfinite(best[f]):
                    continue
                level[f] *= 4.0
                if level[f] <= 1e12:
                    keep.append(f)
                continue
            gained = candidate < best[f] * (1.0 - resolution) ** 2
            if candidate < best[f]:
                best[f], best_weights[f] = candidate, weights
            if gained and best[f] >= 1e-12:
                level[f] = best[f]
                keep.append(f)
        active = np.array(keep, dtype=int)
    return np.array(
        [_mu_check(base[f], growth[f], best_weights[f], n_scales, best[f]) for f in range(size)]
    )


def _mu_solves(terms, n_scales, n, dense):
    """(level, multipliers) of the normalised LMI per member; (inf, None) if unsolved."""
    zeros = np.zeros((terms.shape[0], n, n), complex)
    eyes = np.broadcast_to(np.eye(n), zeros.shape)
    if dense:
        return solve_lmi_batch(zeros, eyes, terms, n_scales, normalise=True)
    solved = []
    for term in terms:
        try:
            solved.append(
                solve_lmi_multipliers(
                    zeros[0], eyes[0], term, n_scales, normalise=True, dense=False
                )
            )
        except SolverError:
            # no certificate found is the safe answer: μ is then bounded from above only.
            solved.append((np.inf, None))
    return solved


def _mu_candidate(base, growth, weights, n_scales):
    """The least t certified by multipliers (normalised to Σ x_s = 1), +inf if none."""
    if weights is None or weights[:n_scales].sum() <= 0.0:
        return np.inf, None
    weights = weights / weights[:n_scales].sum()
    combination = np.einsum("c,cij->ij", weights, base)
    spread = np.einsum("s,sij->ij", weights[:n_scales], growth)
    margin = _MU_MARGIN * np.eye(base.shape[1])
    return certified_level(combination + 2.0 * margin, spread, 0.0 * spread), weights


def _mu_check(base, growth, weights, n_scales, level):
    """√t once the certificate holds at t exactly as the bisection checked it; +inf if not."""
    if weights is None or not np.isfinite(level):
        return float(np.inf)
    for _ in range(5):
        terms = base.copy()
        terms[:n_scales] -= level * growth
        combination = np.einsum("c,cij->ij", weights, terms)
        if np.linalg.eigvalsh(0.5 * (combination + combination.conj().T)).max() < -_MU_MARGIN:
            return float(np.sqrt(level))
        level = level * (1.0 + 1e-9) + 1e-300
    return float(np.inf)


def _mu_bisection(phis: list[np.ndarray], steps: int, dense: bool = True) -> float:
    """Least μ with the certificate (rounded up to the bisection bracket).

    The reference for :func:`_mu_level` (the tests compare the two): one LMI per
    bisection point, about 15–20 per frequency against 3–5.
    """
    n = phis[0].shape[1]
    zero = np.zeros((n, n), complex)
    high = 1.0
    if _certified(phis, high, zero, dense):
        low = 0.5
        while _certified(phis, low, zero, dense):
            high, low = low, 0.5 * low
            if low < 1e-6:
                return high
    else:
        low, high = high, 2.0 * high
        while not _certified(phis, high, zero, dense):
            low, high = high, 2.0 * high
            if high > 1e6:
                return float(np.inf)
    for _ in range(steps):
        middle = 0.5 * (low + high)
        if _certified(phis, middle, zero, dense):
            high = middle
        else:
            low = middle
    return high


def _certified(phis: list[np.ndarray], mu: float, zero: np.ndarray, dense: bool) -> bool:
    """Σ_s Φ_sᴴ(x_s diag(1, −μ² I) + i S_s)Φ_s ⪯ s I with Σ x_s = 1 has s* < 0."""
    terms, n_scales = lmi_terms(phis, scale=mu**2)
    try:
        value = solve_lmi(zero, np.eye(zero.shape[0]), terms, n_scales, normalise=True, dense=dense)
    except SolverError:
        # no certificate found is the safe answer: μ is then bounded from above only.
        return False
    # value is λ_max of the multipliers' combination (certified by an eigenvalue
    # computation), so a negative value with a margin above round-off is a proof.
    return value < -1e-9
