"""Informative experiments: P_θ⁻¹ ≻ 0, minimal multisines, costless identification (Bombois (2013)
§11.2).

The per-sample information (6.6) is M = (1/σ_e²)(1/2π)∫ F_r F_rᴴ Φ_r dω +
(1/2π)∫ F_v F_vᴴ dω with F_r α = S ΔG/H0, F_v α = ΔH/H0 − C_id S ΔG (ΔG = Λ_G α,
ΔH = Λ_H α). So αᵀMα = 0 exactly when (i) ΔH ≡ C_id S H0 ΔG as rational
functions (no noise information) and (ii) ΔG(e^{jω}) = 0 wherever S Φ_r > 0
(J.12). A multisine line at ω ∈ (0, π) imposes two real conditions (ΔG = 0 at
e^{±jω}); a line at ω = 0 or π only one (all responses are real there: a
constant or alternating signal has rank-one information); a line at a pole of
C_id on the unit circle (S = 0, e.g. an integrator at ω = 0) none.

**Theory**, derived in the framework of J.12 (Gevers, Bazanella, Bombois,
Miskovic, IEEE TAC 2009; classical cases: Ljung 1999 §13.4, Söderström & Stoica
1989). Polynomials in q = z⁻¹; C_id = X/Y coprime, degrees n_x, n_y (X = 0: open
loop). The directions satisfying (i) form a space on which ΔG = m(q) R(q), R
without zeros on the circle, m ∈ q^{nk}·(degree < ν). With s interior and s₀
edge lines, rank M = k − max(0, ν − 2s − s₀): r must be *sufficiently rich of
order ν* and the smallest multisine has ⌈ν/2⌉ sinusoids, where ν is

=====================  ===========  ========================================
structure              open loop    closed loop, C_id = X/Y ≠ 0
=====================  ===========  ========================================
ARX (na, nb), ARMAX    nb + ℓ       max(0, min(na − nk + 1 − n_x, nb − n_y))
FIR, OE, BJ            nb + nf      0
=====================  ===========  ========================================

* ARX/ARMAX (G = B/A, H = C/A). Open loop, (i) is δC A = C δA: with ℓ common
  roots of A and C (ℓ = 0 generically and for ARX) (δA, δC) = (A₁, C₁)m, deg m ≤ ℓ
  (J.12: nb plus the common roots). Closed loop, (i) is δC P_c = C(δA Y + δB X),
  P_c = AY + BX: C coprime with P_c forces δC = 0, δA = −X m, δB = Y m, m spanned
  by q^{nk}..q^{nk+ν−1}, ΔG = m P_c/A². Costless (r = 0) ⇔ n_x ≥ na − nk + 1 or
  n_y ≥ nb; for nk = 1 the classical max(n_x − na, n_y − nb) ≥ 0.
* OE/BJ/FIR (G = B/F, H = C/D). Open loop, (i) gives δC = δD = 0 and
  ΔG = (F δB − B δF)/F², onto q^{nk}·(degree < nb + nf) for B, F coprime.
  Closed loop, (i) is F P_c (D δC − C δD) = C D X (B δF − F δB), P_c = FY + BX,
  which for coprime factors forces every δ to 0: *any* C_id ≠ 0 gives P⁻¹ ≻ 0
  with r = 0 (H is known or identified from the noise; C_id carries it into u).

Assumed (generic θ0): the pairs named above coprime (roots within 1e-4, relative,
are common), the last coefficients of B, C, D, F nonzero; common roots of X and Y
are cancelled. If that fails, for other structures (na > 0 with nd or nf) and in
the stealth setting :func:`minimum_sinusoids` uses the rank (NonGenericWarning).

P⁻¹ ≻ 0 is *local* identifiability; by J.17 it makes the data informative
(ε(t, θ) = e(t) ⇒ θ = θ0) in open loop, not always in closed loop: BJ(1,1,1,1),
proportional C_id, r = 0 has P⁻¹ ≻ 0, but swapping the roots of C and F (and
adjusting b) gives another θ with ε = e.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.polynomial.polynomial import polyadd, polydiv

from .checks import as_float_array
from .errors import InputError, InputTypeError, NotInformativeError
from .experiment import Experiment
from .identification import describe_direction, uninformative_directions
from .information import check_experiment, excitation_responses, information_matrix
from .polynomials import tf_to_polynomials
from .spectra import MultisineSpectrum, Spectrum
from .structures import PolynomialStructure

__all__ = [
    "DEFAULT_TOLERANCE",
    "InformativityResult",
    "NonGenericWarning",
    "costless_identification_possible",
    "excitation_points",
    "informative_without_excitation",
    "is_informative",
    "minimum_sinusoids",
    "multisine_information",
    "predicted_rank",
    "required_richness",
]

DEFAULT_TOLERANCE = 1e-10
"""Relative eigenvalue of the unit-diagonal scaled (6.6) below which a direction is lost
(as in :func:`~casadi_oed.identify`): exact null directions come out at ~1e-16 (rounding;
quadrature rtol 1e-12); costless closed-loop information can be as weak as ~1e-8."""

_ROOT_TOLERANCE = 1e-4


class NonGenericWarning(RuntimeWarning):
    """The closed-form theory does not apply; the rank of (6.6) was used instead."""


@dataclass(frozen=True, eq=False)
class InformativityResult:
    """Is P_θ⁻¹ ≻ 0? Truthy when it is.

    Attributes
    ----------
    informative : bool
        Every direction identifiable at ``tolerance`` (relative eigenvalue threshold).
    rank, n_params : int
        Numerical rank of (6.6) and k.
    directions : numpy.ndarray, shape (k, k − rank)
        Unit vectors spanning the unidentifiable directions (θ order a, b, c, d, f).
    smallest_relative_eigenvalue : float
        λ_min/λ_max of (6.6) scaled to unit diagonal (invariant to parameter units).
    information : numpy.ndarray, shape (k, k)
        The per-sample information (6.6), N = 1, named by ``parameter_names``.
    """

    informative: bool
    rank: int
    n_params: int
    directions: np.ndarray
    smallest_relative_eigenvalue: float
    information: np.ndarray
    parameter_names: list[str] = field(default_factory=list)
    tolerance: float = DEFAULT_TOLERANCE

    def __bool__(self) -> bool:
        return self.informative

    def describe(self) -> str:
        """One line: rank, conditioning, then the unidentifiable directions."""
        text = f"rank {self.rank}/{self.n_params}, λmin/λmax (scaled) "
        text += f"{self.smallest_relative_eigenvalue:.2g}"
        lost = "; ".join(describe_direction(v, self.parameter_names) for v in self.directions.T)
        return f"informative: {text}" if self.informative else f"not informative: {text}; {lost}"

    __str__ = describe


def _check_tolerance(tolerance: float) -> float:
    if isinstance(tolerance, bool) or not isinstance(tolerance, int | float):
        raise InputTypeError(f"tolerance must be a number in (0, 1), got {tolerance!r}")
    if not 0 < tolerance < 1:
        raise InputError(f"tolerance must be in (0, 1), got {tolerance!r}")
    return float(tolerance)


def _multisine(spectrum: Any) -> MultisineSpectrum:
    if isinstance(spectrum, Spectrum) and not isinstance(spectrum, MultisineSpectrum):
        raise InputTypeError(
            f"spectrum must be a MultisineSpectrum or line frequencies, got "
            f"{type(spectrum).__name__} (pass a density as a callable Phi_r(omega))"
        )
    return spectrum if isinstance(spectrum, MultisineSpectrum) else MultisineSpectrum(spectrum)


def multisine_information(
    experiment: Experiment,
    spectrum: Any,
    powers: Any = None,
    *,
    rtol: float = 1e-12,
) -> np.ndarray:
    """(6.6) of N samples under a multisine, its line spectrum evaluated exactly.

    A line of power p_i at ω_i ∈ (0, π) adds N p_i/σ_e² Re[F_r F_rᴴ](ω_i) (the
    Dirac pair at ±ω_i), at 0 or π N p_i/σ_e² F_r F_rᴴ(ω_i); the noise part is
    the quadrature of :func:`~casadi_oed.information.information_matrix` with
    Φ_r = 0 (a density on a grid cannot represent lines). ``experiment`` gives
    the structure, θ0, σ_e², C_id, the setting and N (``n_samples=None``: one
    sample, the per-sample information); ``spectrum`` is a MultisineSpectrum or
    its frequencies (distinct, in [0, π] rad/sample), ``powers`` the variances
    p_i ≥ 0 of the sinusoids (default 1 each). Returns a (k, k) array.
    """
    experiment = check_experiment(experiment)
    n_samples = experiment.n_samples or 1
    omega = _multisine(spectrum).frequencies
    powers = np.ones(omega.size) if powers is None else np.atleast_1d(powers)
    powers = as_float_array(powers, "powers", None)
    if powers.shape != omega.shape or np.any(powers < 0):
        raise InputError(f"powers must be {omega.size} line variances >= 0, got {powers}")
    noise = information_matrix(experiment.with_samples(n_samples), 0.0, rtol=rtol)
    rows = excitation_responses(
        experiment.structure, experiment.theta, experiment.controller_id, omega, experiment.setting
    )["excitation"]
    excitation = np.einsum("w,wi,wj->ij", powers, rows, rows.conj()).real
    return noise + n_samples * excitation / experiment.noise_variance


def _result(
    structure: PolynomialStructure, information: np.ndarray, tolerance: float
) -> InformativityResult:
    information = 0.5 * (information + information.T)
    directions = uninformative_directions(information, tolerance)
    scale = np.sqrt(np.clip(np.diag(information), 1e-300, None))  # unit diagonal
    values = np.linalg.eigvalsh(information / np.outer(scale, scale))
    relative = float(max(values[0], 0.0) / values[-1]) if values[-1] > 0 else 0.0
    return InformativityResult(
        informative=directions.shape[1] == 0,
        rank=structure.n_params - directions.shape[1],
        n_params=structure.n_params,
        directions=directions,
        smallest_relative_eigenvalue=relative,
        information=information,
        parameter_names=structure.parameter_names,
        tolerance=tolerance,
    )


def is_informative(
    experiment: Experiment,
    spectrum: Any,
    *,
    powers: Any = None,
    tolerance: float = DEFAULT_TOLERANCE,
    rtol: float = 1e-12,
) -> InformativityResult:
    """Does the experiment give P_θ⁻¹ ≻ 0? The numerical rank of (6.6), N = 1.

    Parameters
    ----------
    experiment : Experiment
        The model structure, θ0, σ_e² > 0, C_id and the setting (as in
        :func:`~casadi_oed.information.information_matrix`); its N is not used.
    spectrum : float, callable or MultisineSpectrum
        A number is white noise of that variance (0: r = 0), a callable a density
        Φ_r(ω); a MultisineSpectrum goes through :func:`multisine_information`.
    powers : array_like, optional
        Variances of the sinusoids (default 1 each); only with a MultisineSpectrum.
    tolerance, rtol : float
        Relative eigenvalue threshold (:data:`DEFAULT_TOLERANCE`), quadrature accuracy.

    Returns
    -------
    InformativityResult
    """
    experiment = check_experiment(experiment).with_samples(1)
    if spectrum is None:
        raise InputError(
            "spectrum is required: a number (white, 0 for r = 0), a callable "
            "density or a MultisineSpectrum"
        )
    tolerance = _check_tolerance(tolerance)
    if isinstance(spectrum, Spectrum):
        information = multisine_information(experiment, spectrum, powers, rtol=rtol)
    elif powers is not None:
        raise InputError(f"powers needs a MultisineSpectrum, got {type(spectrum).__name__}")
    else:
        information = information_matrix(experiment, spectrum, rtol=rtol)
    return _result(experiment.structure, information, tolerance)


def informative_without_excitation(
    experiment: Experiment, *, tolerance: float = DEFAULT_TOLERANCE
) -> InformativityResult:
    """P_θ⁻¹ ≻ 0 in closed loop with r = 0, costless identification (Bombois (2013) §11.2)?

    The noise alone, fed back through the experiment's C_id, must excite every
    direction; the theoretical condition is :func:`costless_identification_possible`.
    """
    experiment = check_experiment(experiment)
    if experiment.controller_id is None:
        raise InputError(
            "experiment.controller_id must be given (r = 0 needs a closed loop), got None"
        )
    return is_informative(experiment, 0.0, tolerance=tolerance)


# -- theory ------------------------------------------------------------------------------


def _roots(polynomial: np.ndarray) -> np.ndarray:
    """z-plane roots of a z⁻¹ polynomial without its delay (leading) and trailing zeros."""
    nonzero = np.flatnonzero(polynomial != 0.0)
    trimmed = polynomial[nonzero[0] : nonzero[-1] + 1] if nonzero.size else polynomial[:0]
    return np.roots(trimmed) if trimmed.size > 1 else np.zeros(0, dtype=complex)


def _common_roots(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Roots shared by two z⁻¹ polynomials (matched one to one, relative gap < 1e-4)."""
    free, shared = list(_roots(y)), []
    for root in _roots(x):
        gaps = [abs(root - other) / max(1.0, abs(root), abs(other)) for other in free]
        if gaps and min(gaps) < _ROOT_TOLERANCE:
            shared.append(root)
            free.pop(int(np.argmin(gaps)))
    return np.array(shared)


def _reduced_controller(controller_id: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """(X, Y) of C_id, common roots cancelled, trailing zeros dropped; None if X ≡ 0."""
    if controller_id is None:
        return None
    x, y = (np.trim_zeros(v, "b") for v in tf_to_polynomials(controller_id, "controller"))
    if x.size == 0:
        return None
    common = _common_roots(x, y)
    if common.size:  # Π(1 − ρ q) over the common roots ρ, ascending in q = z⁻¹
        factor = np.atleast_1d(np.poly(common).real)
        x, y = polydiv(x, factor)[0], polydiv(y, factor)[0]
    return np.trim_zeros(x, "b"), np.trim_zeros(y, "b")


def _family(structure: PolynomialStructure) -> str | None:
    """The structure's family: output-error (FIR, OE, BJ), equation-error (ARX, ARMAX)."""
    if structure.na == 0:
        return "output-error"
    return "equation-error" if structure.nd == structure.nf == 0 else None


def _richness_at(structure: PolynomialStructure, theta: Any, loop: Any) -> int:
    """ℓ of the open-loop ARMAX case; raises InputError if θ0 is not generic."""
    p = structure.polynomials(theta)
    a, b, c, d, f = (p[x] for x in "abcdf")
    x, y = loop if loop is not None else (np.zeros(1), np.ones(1))
    characteristic = polyadd(np.convolve(np.convolve(a, f), y), np.convolve(b, x))
    pairs, common, equation_error = [], np.zeros(0), _family(structure) == "equation-error"
    if equation_error and loop is None:  # J.12: common roots of A and C add to ν
        common = _common_roots(a, c)
        factor = np.atleast_1d(np.poly(common).real)
        pairs.append(("B and the common factor of A and C", b, factor))
    elif equation_error:
        pairs.append(("C and A Y + B X", c, characteristic))
    else:
        pairs += [("B and F", b, f), ("C and D", c, d)]
        if loop is not None and structure.nc + structure.nd:
            pairs += [(f"{n} and F", q, f) for n, q in (("C", c), ("D", d), ("X", x))]
            pairs += [(f"{n} and F Y + B X", q, characteristic) for n, q in (("C", c), ("D", d))]
    failed = [f"{name} share a root" for name, one, two in pairs if _common_roots(one, two).size]
    for letter in "c" if equation_error else "bcdf":
        poly = p[letter]
        if getattr(structure, f"n{letter}") and abs(poly[-1]) <= 1e-8 * np.abs(poly).max():
            failed.append(f"the last coefficient of {letter.upper()} is zero")
    if failed:
        raise InputError(
            f"theta is not generic for the closed form: {'; '.join(failed)}; "
            "use minimum_sinusoids(..., method='rank')"
        )
    return common.size


def required_richness(
    structure: PolynomialStructure,
    theta: Any = None,
    controller_id: Any = None,
    setting: str = "closed",
) -> int:
    """Order ν of sufficient richness r needs for P_θ⁻¹ ≻ 0 (J.12; table in the module doc).

    ν = 0 is costless identification. Any r sufficiently rich of order ν (e.g.
    ⌈ν/2⌉ sinusoids at distinct ω in (0, π)) gives P⁻¹ ≻ 0, no r of lower order.

    Parameters
    ----------
    structure : PolynomialStructure
        ARX, ARMAX, OE, BJ, FIR (any structure with na = 0, or with nd = nf = 0).
    theta : array_like, optional
        θ0, where genericity is checked (and ℓ counted); ``None`` assumes it.
    controller_id : control.TransferFunction, (num, den) or float, optional
        C_id = X/Y; ``None`` or 0 is the open loop.
    setting : {"closed", "open"}

    Raises
    ------
    InputError
        No closed form for this structure or setting, or θ0 not generic (says why).
    """
    if not isinstance(structure, PolynomialStructure):
        raise InputTypeError(
            f"structure must be a PolynomialStructure, got {type(structure).__name__}"
        )
    if setting not in ("closed", "open"):
        raise InputError(f"setting must be 'closed' or 'open' for the theory, got {setting!r}")
    if setting == "open" and controller_id is not None:
        raise InputError("setting='open' takes no controller; pass controller_id=None")
    family = _family(structure)
    if family is None:
        raise InputError(
            f"no closed form for {structure!r} (na > 0 together with nd or nf); "
            "use minimum_sinusoids(..., method='rank')"
        )
    loop = _reduced_controller(controller_id)
    shared = 0 if theta is None else _richness_at(structure, theta, loop)
    if loop is None:
        return structure.nb + (structure.nf if family == "output-error" else shared)
    if family == "output-error":
        return 0
    nx, ny = loop[0].size - 1, loop[1].size - 1
    return max(0, min(structure.na - structure.nk + 1 - nx, structure.nb - ny))


def costless_identification_possible(
    structure: PolynomialStructure, controller_id: Any, theta: Any = None
) -> bool:
    """J.12's condition that C_id = X/Y alone (r = 0) gives P_θ⁻¹ ≻ 0: ν = 0, i.e.

    ARX/ARMAX: n_x ≥ na − nk + 1 or n_y ≥ nb; OE/BJ/FIR: C_id ≠ 0.
    """
    if controller_id is None:
        raise InputError("controller_id must be given (r = 0 needs a closed loop), got None")
    return required_richness(structure, theta, controller_id) == 0


def excitation_points(frequencies: Any, controller_id: Any = None) -> int:
    """Order of richness of a multisine: the real conditions it imposes on ΔG.

    2 per line in (0, π), 1 per line at 0 or π, 0 per line at a pole of C_id on
    the unit circle (S = 0 there: r does not reach the plant).
    """
    omega = _multisine(frequencies).frequencies
    weights = np.where((omega == 0.0) | (omega == np.pi), 1, 2)
    if controller_id is not None:
        _, y = tf_to_polynomials(controller_id, "controller")
        at_pole = np.abs(np.polyval(y[::-1], np.exp(-1j * omega))) <= 1e-10 * np.abs(y).sum()
        weights = np.where(at_pole, 0, weights)
    return int(weights.sum())


def predicted_rank(
    structure: PolynomialStructure,
    theta: Any,
    frequencies: Any,
    controller_id: Any = None,
    setting: str = "closed",
) -> int:
    """Rank of (6.6) under a multisine by the theory: k − max(0, ν − n_points).

    ν from :func:`required_richness`, n_points from :func:`excitation_points`;
    empty ``frequencies`` is r = 0. Raises InputError where the theory does not apply.
    """
    richness = required_richness(structure, theta, controller_id, setting)
    omega = np.atleast_1d(as_float_array(frequencies, "frequencies", ndim=None)).ravel()
    points = excitation_points(omega, controller_id) if omega.size else 0
    return structure.n_params - max(0, richness - points)


def minimum_sinusoids(
    experiment: Experiment,
    *,
    method: str = "theory",
    rng: np.random.Generator | int | None = 0,
    tolerance: float = DEFAULT_TOLERANCE,
) -> int:
    """Smallest number of sinusoids (generic frequencies in (0, π)) giving P_θ⁻¹ ≻ 0.

    ``method="theory"`` (default): ⌈ν/2⌉, ν = :func:`required_richness` (table in
    the module doc; e.g. ⌈(nb + nf)/2⌉ for OE/BJ in open loop, 0 in closed loop).
    Where the closed form does not apply (stealth setting, other structures,
    non-generic θ0) the rank is used, with a NonGenericWarning. ``experiment``
    gives the structure, θ0, C_id and the setting (its σ_e² and N do not change
    the rank).

    ``method="rank"``: sinusoids of power σ_e² at random generic frequencies
    (``rng``) are added one at a time until (6.6), lines exact, has full rank
    at ``tolerance``; 0 when r = 0 suffices.

    Raises
    ------
    NotInformativeError
        (rank) If k + 1 sinusoids still leave directions unidentified (e.g. noise
        parameters in the stealth setting without controller_id).
    """
    experiment = check_experiment(experiment)
    structure, theta = experiment.structure, experiment.theta
    controller_id, setting = experiment.controller_id, experiment.setting
    if method not in ("theory", "rank"):
        raise InputError(f"method must be 'theory' or 'rank', got {method!r}")
    tolerance = _check_tolerance(tolerance)
    if method == "theory":
        try:
            return math.ceil(required_richness(structure, theta, controller_id, setting) / 2)
        except InputError as error:
            warnings.warn(
                f"closed-form theory not applicable ({error}); counting with the rank of (6.6)",
                NonGenericWarning,
                stacklevel=2,
            )
    generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    k = structure.n_params
    information = information_matrix(experiment.with_samples(1), 0.0, rtol=1e-12)
    # One generic frequency inside each of k + 1 equal bands of (0, π), in random order.
    bands = np.arange(k + 1) + generator.uniform(0.2, 0.8, k + 1)
    omega = generator.permutation(np.pi * bands / (k + 1))
    rows = excitation_responses(structure, theta, controller_id, omega, setting)["excitation"]
    for count in range(k + 2):
        result = _result(structure, information, tolerance)
        if result.informative:
            return count
        if count <= k:
            information = information + np.outer(rows[count], rows[count].conj()).real
    raise NotInformativeError(
        f"no multisine makes P^-1 > 0 for {structure!r} in setting {setting!r}: {result}",
        directions=result.directions,
        parameter_names=structure.parameter_names,
    )
