"""Least costly experiment design for a multivariable loop, by alternation (Bombois (2013) J.09).

The MIMO counterpart of chapter 7: find the cheapest matrix spectrum Φ_r of the
excitation of a closed loop (u = r − C y, the loop also used for identification)
such that the controller C is validated over the identified ellipsoid U, i.e.

    sup_{θ∈U} σ_max(T(e^{jω}, θ)) ≤ γ(ω) on the design grid,   U = {θ : (θ − θ̂)ᵀ P⁻¹ (θ − θ̂) ≤ χ²}.

The worst case is bounded by the separation-of-graphs LMI of
:mod:`~casadi_oed.robustness.mimo_lft` (Δ = I ⊗ θ), here written with the whole
ellipsoid: with x the whitened offset (θ = θ̂ + T x for a fixed T), ξ = x ⊗ v and
R̃ = Tᵀ P⁻¹ T / χ² (affine in Φ_r by (6.6)), one multiplier per output row s

    x_s (|v_s|² − ξ_sᴴ R̃ ξ_s) + [v_s; ξ_s]ᴴ i S_s [v_s; ξ_s] ≥ 0,   x_s ≥ 0, S_s real antisymmetric,

enters the LMI (‡) as Φ_sᴴ(x_s diag(1, −R̃) + i S_s)Φ_s. The product x_s R̃ makes
the design **bilinear** in the spectrum and the multipliers, so it is solved by
alternation (Bombois (2013) §7.4 and J.09):

A. at the current spectrum, the analysis: per frequency, the multipliers of the
   least γ (one small SDP each);
B. with the x_s of A fixed, the least costly spectrum: one SDP in the matrix MA
   spectrum (Φ_r ⪰ 0 on the whole circle by the trace parametrisation
   R_τ = Σ_b Q_{b+τ,b}, Q ⪰ 0) and the S_s, minimising the power tr R_0.

The spectrum of B at iteration i is feasible for B at iteration i + 1 (A's
multipliers certify it), so the cost sequence is non-increasing. Stopping rules:
the relative decrease of the cost falls below ``rtol``, or ``max_iterations``
alternations are done; a failed SDP raises :class:`~casadi_oed.errors.SolverError`.
The constraint is imposed with γ(1 − ``margin``) so that the a-posteriori bracket
(:func:`~casadi_oed.robustness.mimo_worst_case`) is below γ on the design grid.
"""

from __future__ import annotations

import warnings
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..checks import as_count, as_float_array, check_fields, count, known_fields
from ..errors import DimensionError, InputError, InputTypeError, SolverError
from ..multichannel_signals import MatrixMASpectrum
from ..multivariable import MIMOARX, multivariable_information
from ..robustness.mimo_lft import MIMO_TRANSFERS, affine_arx, centred, transfer_fraction
from ..uncertainty import chi2_quantile
from .solvers import ACCEPTED

__all__ = ["MIMODesign", "MIMODesignSettings", "MIMORequirement", "mimo_least_costly_design"]


@dataclass(frozen=True)
class MIMORequirement:
    """sup_D σ_max(T) ≤ γ(ω) on a grid, for the controller C of the loop.

    Parameters
    ----------
    controller : callable
        ω ↦ C(e^{jω}) of shape (F, m, p) for ω in [−π, π], in the loop
        u = r − C y (the loop of the identification experiment and the one
        validated).
    omega : array_like, shape (F,)
        The design grid in (0, π] rad/sample.
    gamma : float or array_like, shape (F,)
        The bound on σ_max(T) per frequency (> 0).
    transfer : {"sensitivity", "complementary_sensitivity", "four_block"}
    """

    controller: Any
    omega: Any
    gamma: Any
    transfer: str = "sensitivity"

    def __post_init__(self) -> None:
        if not callable(self.controller):
            raise InputTypeError(
                f"controller must be a callable ω ↦ C(e^(jω)) (F, m, p), got "
                f"{type(self.controller).__name__}"
            )
        omega = as_float_array(np.atleast_1d(self.omega), "omega", ndim=1)
        if np.any(omega <= 0) or np.any(omega > np.pi):
            raise InputError(f"omega must lie in (0, π] rad/sample, got {omega}")
        if isinstance(self.gamma, bool | str):
            raise InputTypeError(f"gamma must be a positive number or array, got {self.gamma!r}")
        gamma = np.broadcast_to(as_float_array(self.gamma, "gamma", ndim=None), omega.shape)
        if np.any(gamma <= 0):
            raise InputError(f"gamma must be positive, got {self.gamma!r}")
        allowed = tuple(t for t in MIMO_TRANSFERS if t != "relative_error")
        if self.transfer not in allowed:
            raise InputError(f"transfer must be one of {', '.join(allowed)}, got {self.transfer!r}")
        object.__setattr__(self, "omega", omega)
        object.__setattr__(self, "gamma", gamma.astype(float).copy())


@known_fields
@dataclass(frozen=True)
class MIMODesignSettings:
    """Settings of :func:`mimo_least_costly_design`.

    Parameters
    ----------
    n_lags : int
        M: the matrix MA spectrum has R_0, ..., R_{M−1} (≥ 1).
    alpha : float
        Probability level of U (χ² quantile with k degrees of freedom).
    max_iterations : int
        Alternations A + B at most (≥ 1).
    rtol : float
        Stop when the cost decreases by less than ``rtol`` relative.
    margin : float
        The constraint is γ(1 − margin) (a relative back-off, in [0, 0.5)).
    quadrature : int
        Points of the uniform grid on [−π, π) for the information integral.
    """

    n_lags: int = 3
    alpha: float = 0.95
    max_iterations: int = 8
    rtol: float = 1e-3
    margin: float = 1e-3
    quadrature: int = 256

    def __post_init__(self) -> None:
        check_fields(
            self, {"n_lags": count(1), "max_iterations": count(1), "quadrature": count(16)}
        )
        for name, allowed in (("alpha", "(0, 1)"), ("rtol", "(0, 1)"), ("margin", "[0, 0.5)")):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InputTypeError(f"{name} must be a number in {allowed}, got {value!r}")
            inside = 0 <= value < 0.5 if name == "margin" else 0 < value < 1
            if not inside:
                raise InputError(f"{name} must lie in {allowed}, got {value!r}")


@dataclass(frozen=True)
class MIMODesign:
    """The least costly matrix spectrum and the alternation's record.

    Attributes
    ----------
    spectrum : MatrixMASpectrum
        Φ_r, R_0 … R_{M−1}.
    information : numpy.ndarray, shape (k, k)
        P_θ⁻¹ of the N-sample experiment at θ̂ (the affine model (6.6)).
    costs : numpy.ndarray
        tr R_0 (the power of r) after the initial scaling, then after each B step.
    stop : str
        Why the alternation stopped.
    chi2 : float
        χ²_α(k) of U (``Ellipsoid(theta, information, chi2)`` is the designed U).
    gram : numpy.ndarray, shape (Mm, Mm)
        Q ⪰ 0 with R_τ = Σ_b Q_{b+τ,b} (Φ_r = L Q Lᴴ): the certificate of Φ_r ⪰ 0
        on the circle and the filter of :meth:`realize`.
    solver : dict
        ``"solves"``: how many SDPs the white start and the alternation solved;
        ``"statuses"``: how many ended with each "solver: status" (an
        "optimal_inaccurate" is accepted, as in :func:`least_costly_design`, and
        counted here rather than warned about).
    """

    spectrum: MatrixMASpectrum
    information: np.ndarray
    costs: np.ndarray
    stop: str
    chi2: float
    gram: np.ndarray
    solver: dict[str, Any] = field(default_factory=dict)

    @property
    def cost(self) -> float:
        """The final power tr R_0 of the excitation."""
        return float(self.costs[-1])

    def realize(self, n_samples: int, rng: np.random.Generator | int | None = None) -> np.ndarray:
        """A Gaussian realisation r (N, m) of Φ_r, from the design's Gram matrix Q.

        With Q = V Vᵀ and V_b its block rows (m × Mm), r(t) = Σ_b V_b w(t − b), w
        unit white noise of dimension Mm, has the spectrum Σ_ab Q_ab e^{−jω(a−b)} = Φ_r
        exactly, also when Φ_r is singular on the circle (as a least costly Φ_r may be).
        """
        n = as_count(n_samples, "n_samples", 1)
        generator = np.random.default_rng(rng)
        values, vectors = np.linalg.eigh(0.5 * (self.gram + self.gram.T))
        factor = vectors * np.sqrt(np.clip(values, 0.0, None))
        m = self.spectrum.n_inputs
        lags = self.gram.shape[0] // m
        noise = generator.standard_normal((n + lags - 1, self.gram.shape[0]))
        signal = np.zeros((n, m))
        for lag in range(lags):
            signal += noise[lags - 1 - lag : lags - 1 - lag + n] @ factor[lag * m : (lag + 1) * m].T
        return signal


def _information_basis(structure, theta, noise_covariance, n_samples, controller, settings):
    """I_e (k, k) and B (M, m, m, k, k): P⁻¹ = I_e + Σ_τij R_τ[i, j] B[τ, i, j] (6.6)."""
    m = structure.n_inputs
    omega = -np.pi + 2 * np.pi * np.arange(settings.quadrature) / settings.quadrature
    plant, noise = structure.freqresp(theta, omega)
    plant_gradient, _ = structure.gradients(theta, omega)
    gain = np.asarray(controller(omega), dtype=complex)
    sensitivity = np.linalg.inv(np.eye(m) + gain @ plant)
    whitening = np.linalg.inv(np.linalg.cholesky(np.asarray(noise_covariance, dtype=float)))
    factor = whitening @ np.linalg.inv(noise) @ plant_gradient @ sensitivity  # (k, F, p, m)
    cross = np.einsum("kfai,lfaj->fklij", factor, factor.conj())
    basis = np.empty((settings.n_lags, m, m, *cross.shape[1:3]))
    for lag in range(settings.n_lags):
        phase = np.exp(-1j * omega * lag)[:, None, None, None, None]
        value = cross * phase
        if lag > 0:
            value = value + np.swapaxes(cross, 3, 4) * phase.conj()
        basis[lag] = np.moveaxis(value.mean(axis=0).real, (2, 3), (0, 1)) * n_samples
    zero = np.zeros((m, m))
    noise_part = multivariable_information(
        structure, theta, noise_covariance, n_samples, zero, controller=controller
    )
    return noise_part, basis


def _lmi_data(structure, theta, requirement, root):
    """Per frequency: perf (n_i, n), sel (n_i, n), Φ_s ((k + 1), n) of the LMI with ξ = x ⊗ v."""
    omega = requirement.omega
    a, b = affine_arx(structure, omega)
    a, b = centred(a, theta), centred(b, theta)
    response = np.asarray(requirement.controller(omega), dtype=complex)
    e0, left, d, r = transfer_fraction(requirement.transfer, a, b, response)
    # whitened directions: θ = θ̂ + T x.
    d_x = np.tensordot(root.T, d[1:], axes=(1, 0))
    r_x = np.tensordot(root.T, r[1:], axes=(1, 0))
    k, q, n_i = root.shape[1], d.shape[2], e0.shape[2]
    blocks = []
    for f in range(omega.size):
        loop_xi = np.concatenate([d_x[:, f, s, :].conj().T for s in range(q)], axis=1)
        perf_xi = np.concatenate([r_x[:, f, s, :].conj().T for s in range(q)], axis=1)
        constraint = np.hstack([-left[f].conj().T, d[0, f].conj().T, loop_xi])
        _, _, vh = np.linalg.svd(constraint)
        basis = vh[q:].conj().T
        perf = np.hstack([e0[f].conj().T, r[0, f].conj().T, perf_xi]) @ basis
        phis = [basis[[n_i + s, *(n_i + q + s * k + np.arange(k))]] for s in range(q)]
        blocks.append((perf, basis[:n_i], phis))
    return blocks


def _lmi(block, gamma2, scales, skews, scaled_information):
    """The Hermitian matrix of (‡) as a cvxpy expression (must be ⪯ 0)."""
    import cvxpy as cp

    perf, sel, phis = block
    expr = perf.conj().T @ perf - gamma2 * (sel.conj().T @ sel)
    for s, phi in enumerate(phis):
        k = phi.shape[0] - 1
        multiplier = cp.bmat(
            [
                [np.ones((1, 1)) * 1.0, np.zeros((1, k))],
                [np.zeros((k, 1)), -scaled_information],
            ]
        )
        expr = expr + phi.conj().T @ (scales[s] * multiplier) @ phi
        expr = expr + phi.conj().T @ (1j * (skews[s] - skews[s].T)) @ phi
    return 0.5 * (expr + expr.H)


def _solve(problem: Any, what: str, log: list[str]) -> None:
    """Clarabel first; SCS (tight) only when Clarabel fails numerically; a failure raises.
    The accepted "solver: status" is appended to ``log``."""
    import cvxpy as cp

    status = "failed"
    for solver, options in (("CLARABEL", {}), ("SCS", {"eps": 1e-9, "max_iters": 50_000})):
        try:
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", "Solution may be inaccurate", UserWarning)
                problem.solve(solver=solver, **options)
        except cp.error.SolverError:
            continue
        status = str(problem.status)
        if status in ACCEPTED:
            log.append(f"{solver}: {status}")
            return
    raise SolverError(f"{what} was not solved: status {status}", "cvxpy/Clarabel+SCS", status)


def _analysis(blocks, scaled_information, log):
    """Step A: per frequency, the least γ² and its x_s (scaled_information fixed)."""
    import cvxpy as cp

    levels, scales = [], []
    for block in blocks:
        q, k = len(block[2]), block[2][0].shape[0] - 1
        t = cp.Variable()
        x = cp.Variable(q, nonneg=True)
        skews = [cp.Variable((k + 1, k + 1)) for _ in range(q)]
        problem = cp.Problem(cp.Minimize(t), [_lmi(block, t, x, skews, scaled_information) << 0])
        _solve(problem, "the MIMO analysis LMI (step A)", log)
        levels.append(float(t.value))
        scales.append(np.maximum(x.value, 0.0))
    return np.array(levels), scales


def _ma_covariances(gram: Any, n_lags: int, m: int) -> list[Any]:
    """R_τ = Σ_b Q_{b+τ, b} (Φ_r = L Q Lᴴ ⪰ 0 on the circle, L = [I, e^{−jω} I, …])."""
    return [
        sum(
            gram[(b + lag) * m : (b + lag + 1) * m, b * m : (b + 1) * m]
            for b in range(n_lags - lag)
        )
        for lag in range(n_lags)
    ]


def _least_costly_step(blocks, gamma2, scales, model, settings, log):
    """Step B: min tr R_0 over Q ⪰ 0 and the S_s, with the x_s fixed."""
    import cvxpy as cp

    noise_part, basis, transform, power = model
    m = basis.shape[1]
    gram = cp.Variable((settings.n_lags * m, settings.n_lags * m), PSD=True)
    lags = _ma_covariances(gram, settings.n_lags, m)
    information = noise_part + sum(
        power * lags[lag][i, j] * basis[lag, i, j]
        for lag in range(settings.n_lags)
        for i in range(m)
        for j in range(m)
    )
    scaled = transform.T @ information @ transform
    scaled = 0.5 * (scaled + scaled.T)
    constraints = []
    for block, level, x in zip(blocks, gamma2, scales, strict=True):
        k = block[2][0].shape[0] - 1
        skews = [cp.Variable((k + 1, k + 1)) for _ in x]
        constraints.append(_lmi(block, level, x, skews, scaled) << 0)
    problem = cp.Problem(cp.Minimize(cp.trace(lags[0])), constraints)
    _solve(problem, "the MIMO least costly step (step B)", log)
    return np.array([power * np.asarray(lag.value) for lag in lags]), power * gram.value


def _white_start(blocks, gamma2, scaled, m, n_lags, log):
    """The least power of two of white excitation σ² I that step A certifies, and its x_s."""
    from ..errors import InfeasibleDesignError

    covariances = np.zeros((n_lags, m, m))
    covariances[0] = np.eye(m)
    for _ in range(40):
        levels, scales = _analysis(blocks, scaled(covariances)[0], log)
        if np.all(levels <= gamma2):
            gram = np.zeros((n_lags * m, n_lags * m))
            gram[:m, :m] = covariances[0]
            return (covariances, gram), scales
        covariances = 2.0 * covariances
    raise InfeasibleDesignError(
        "no white excitation up to 2^40 times the unit power validates the controller"
    )


def _alternate(blocks, gamma2, start, model, settings, log):
    """Steps B and A in turn from a certified start: (covariances, costs, stop rule)."""
    noise_part, basis, transform, _ = model
    (covariances, gram), scales = start
    costs = [float(np.trace(covariances[0]))]
    stop = f"max_iterations ({settings.max_iterations}) reached"
    for _ in range(settings.max_iterations):
        candidate, candidate_gram = _least_costly_step(blocks, gamma2, scales, model, settings, log)
        cost = float(np.trace(candidate[0]))
        if cost > costs[-1]:
            # cannot happen in exact arithmetic (the previous spectrum is feasible).
            stop = "no decrease (numerical): the previous spectrum is kept"
            break
        covariances, gram = candidate, candidate_gram
        costs.append(cost)
        information = noise_part + np.einsum("tij,tijkl->kl", covariances, basis)
        _, scales = _analysis(blocks, transform.T @ information @ transform, log)
        if costs[-2] - cost <= settings.rtol * costs[-2]:
            stop = f"relative decrease below rtol ({settings.rtol:g})"
            break
    return (covariances, gram), np.array(costs), stop


def _checked(structure, theta, noise_covariance, requirement, settings):
    if not isinstance(structure, MIMOARX):
        raise InputTypeError(f"structure must be a MIMOARX, got {type(structure).__name__}")
    if not isinstance(requirement, MIMORequirement):
        raise InputTypeError(
            f"requirement must be a MIMORequirement, got {type(requirement).__name__}"
        )
    if not isinstance(settings, MIMODesignSettings):
        raise InputTypeError(
            f"settings must be a MIMODesignSettings, got {type(settings).__name__}"
        )
    theta = structure.check_theta(theta)
    m, p = structure.n_inputs, structure.n_outputs
    shape = (requirement.omega.size, m, p)
    response = np.asarray(requirement.controller(requirement.omega))
    if response.shape != shape:
        raise DimensionError(
            f"requirement.controller(omega) must have shape {shape} (F, m, p), got {response.shape}"
        )
    noise = np.asarray(noise_covariance, dtype=float)
    if noise.shape != (p, p):
        raise DimensionError(f"noise_covariance must be {p} x {p}, got shape {noise.shape}")
    return theta, noise


def mimo_least_costly_design(
    structure: MIMOARX,
    theta: Any,
    noise_covariance: Any,
    n_samples: int,
    requirement: MIMORequirement,
    settings: MIMODesignSettings | None = None,
) -> MIMODesign:
    """The least costly matrix MA spectrum validating a MIMO controller over U (alternation).

    Parameters
    ----------
    structure : MIMOARX
    theta : array_like, shape (k,)
        θ_init (the centre of the design's U; θ0 in a simulation study).
    noise_covariance : array_like, shape (p, p)
        Λ.
    n_samples : int
        N.
    requirement : MIMORequirement
    settings : MIMODesignSettings, optional

    Returns
    -------
    MIMODesign

    Raises
    ------
    InputError, InputTypeError, DimensionError
        Bad inputs (named).
    InfeasibleDesignError
        If no white excitation up to 2⁴⁰ times the unit power validates C.
    SolverError
        If an SDP fails.
    """
    settings = MIMODesignSettings() if settings is None else settings
    theta, noise = _checked(structure, theta, noise_covariance, requirement, settings)
    n_samples = as_count(n_samples, "n_samples", 1)
    chi2 = float(chi2_quantile(settings.alpha, structure.n_params))
    noise_part, basis = _information_basis(
        structure, theta, noise, n_samples, requirement.controller, settings
    )
    m = structure.n_inputs
    white = sum(basis[0, i, i] for i in range(m))
    # scale: T Tᵀ = χ² P for the unit white design, so that R̃ = O(1).
    transform = np.linalg.cholesky(chi2 * np.linalg.inv(noise_part + white)) / np.sqrt(chi2)
    blocks = _lmi_data(structure, theta, requirement, transform * np.sqrt(chi2))
    gamma2 = (requirement.gamma * (1.0 - settings.margin)) ** 2

    def scaled(covariances):
        information = noise_part + np.einsum("tij,tijkl->kl", covariances, basis)
        return transform.T @ information @ transform, information

    log: list[str] = []
    start = _white_start(blocks, gamma2, scaled, m, settings.n_lags, log)
    model = (noise_part, basis, transform, 1.0)
    (covariances, gram), costs, stop = _alternate(blocks, gamma2, start, model, settings, log)
    covariances[0] = 0.5 * (covariances[0] + covariances[0].T)
    spectrum = MatrixMASpectrum(covariances)
    solver = {"solves": len(log), "statuses": dict(Counter(log))}
    return MIMODesign(spectrum, scaled(covariances)[1], costs, stop, chi2, gram, solver)
