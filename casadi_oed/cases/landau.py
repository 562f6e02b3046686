"""Everything about the Landau flexible transmission (case C1), in one place.

The plant data of ``docs/cases.rst`` (:func:`landau`, :class:`LandauCase`), the
plant as a :class:`~casadi_oed.Plant` with the noise level the project chose
(:func:`landau_plant`, :data:`LANDAU_NOISE_VARIANCE`), and the identification
controller C_id designed and documented for it (:func:`landau_controller`,
tuned by :func:`casadi_oed.control_design.tune_pid`).

The noise variance is not part of case C1; we take σ_e² = 0.1: with N = 2000 and
unit white excitation the relative standard deviations of the parameters are
0.7–7 %, so the uncertainty band is visible on the Bode plot yet the model is good.

Conventions (docs/conventions.rst): polynomials in z⁻¹ ascending, ``b`` after the ``nk``
delays, θ = [a1..a4, b0, b1] (ARX order [a; b]), the loop u = r − C_id y.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from ..control_design import INTEGRATOR, PID_POLE_RADIUS, tune_pid
from ..experiment import Plant
from ..loops import LoopMargins, loop_margins
from ..polynomials import transfer_function
from ..structures import ARX

__all__ = [
    "LANDAU_CONTROLLER_DENOMINATOR",
    "LANDAU_CONTROLLER_NUMERATOR",
    "LANDAU_CONTROLLER_POLE_RADIUS",
    "LANDAU_NOISE_VARIANCE",
    "LANDAU_SAMPLING_TIME",
    "LandauCase",
    "landau",
    "landau_controller",
    "landau_controller_margins",
    "landau_plant",
    "tune_landau_controller",
]


@dataclass(frozen=True)
class LandauCase:
    """Case C1: the Landau flexible transmission (default benchmark plant).

    ARX plant y = B0/A0 u + 1/A0 e sampled at Ts = 0.05 s (20 Hz).

    Attributes
    ----------
    name : str
        The case name, ``"C1"``.
    structure : str
        The model structure, ``"ARX"`` (noise model 1/A0).
    a : tuple of float
        A0 in z⁻¹ ascending, monic.
    b : tuple of float
        B0 after its ``nk`` delays.
    nk : int
        Input delay of B0 in samples.
    sampling_time : float
        Ts in seconds.
    pole_moduli : tuple of float
        docs/cases.rst's |p| of the two resonant pole pairs (3 digits).
    pole_frequencies : tuple of float
        Their arguments in rad/sample (4 decimals), in the order of ``pole_moduli``.
    static_gain : float
        B0(1)/A0(1) (4 decimals).
    """

    name: str
    structure: str
    a: tuple[float, ...]
    b: tuple[float, ...]
    nk: int
    sampling_time: float
    pole_moduli: tuple[float, ...]
    pole_frequencies: tuple[float, ...]
    static_gain: float

    @property
    def theta0(self) -> np.ndarray:
        """True parameter vector [a1..a4, b0, b1] (ARX order [a; b])."""
        return np.array(self.a[1:] + self.b, dtype=float)

    def transfer_function(self) -> control.TransferFunction:
        """G0 = B0/A0 as a ``control.TransferFunction`` (``dt=True``)."""
        return transfer_function(self.b, self.a, self.nk)


def landau() -> LandauCase:
    """Case C1, the Landau flexible transmission, with the numbers of docs/cases.rst.

    Returns
    -------
    LandauCase
        A0 = 1 − 1.99185 z⁻¹ + 2.20265 z⁻² − 1.84083 z⁻³ + 0.89413 z⁻⁴,
        B0 = z⁻³(0.10276 + 0.18123 z⁻¹), Ts = 0.05 s; resonant poles
        |p| = 0.986 at 0.3936 rad/sample and 0.959 at 1.4817 rad/sample;
        static gain 1.0753 (source: ``docs/cases.rst``, case C1).
    """
    return LandauCase(
        name="C1",
        structure="ARX",
        a=(1.0, -1.99185, 2.20265, -1.84083, 0.89413),
        b=(0.10276, 0.18123),
        nk=3,
        sampling_time=LANDAU_SAMPLING_TIME,
        pole_moduli=(0.986, 0.959),
        pole_frequencies=(0.3936, 1.4817),
        static_gain=1.0753,
    )


LANDAU_NOISE_VARIANCE = 0.1


LANDAU_SAMPLING_TIME = 0.05


def landau_plant(noise_variance: float = LANDAU_NOISE_VARIANCE) -> Plant:
    """The Landau flexible transmission (case C1) as an ARX(4, 2, 3) :class:`Plant`."""
    case = landau()
    return Plant(ARX(na=4, nb=2, nk=case.nk), case.theta0, noise_variance)


# ---------------------------------------------------------------------------
# The identification controller of the Landau benchmark (case C1)
# ---------------------------------------------------------------------------

#: Design requirement: every closed-loop pole in |z| <= this radius.
LANDAU_CONTROLLER_POLE_RADIUS = PID_POLE_RADIUS
#: R(z⁻¹) = r0 + r1 z⁻¹ + r2 z⁻² of C_id = R/(1 − z⁻¹), rounded from
#: :func:`tune_landau_controller` (0.719068, −1.534865, 0.873104).
LANDAU_CONTROLLER_NUMERATOR: tuple[float, ...] = (0.719, -1.535, 0.873)
#: S(z⁻¹) = 1 − z⁻¹: the integrator, and nothing else.
LANDAU_CONTROLLER_DENOMINATOR: tuple[float, ...] = INTEGRATOR


def tune_landau_controller(
    pole_radius: float = LANDAU_CONTROLLER_POLE_RADIUS, *, n_grid: int = 2048
) -> np.ndarray:
    """Re-run the numerical tuning that produced :func:`landau_controller`.

    :func:`tune_pid` on the case C1 plant; it takes ~0.2 s.

    Returns
    -------
    numpy.ndarray
        The unrounded (r0, r1, r2).
    """
    case = landau()
    return tune_pid(case.a, case.b, case.nk, pole_radius, n_grid=n_grid)


def landau_controller() -> control.TransferFunction:
    """Identification controller C_id for the Landau flexible transmission (C1).

    C_id(z⁻¹) = (0.719 − 1.535 z⁻¹ + 0.873 z⁻²)/(1 − z⁻¹), a discrete PID
    (in z: (0.719 z² − 1.535 z + 0.873)/(z² − z); integral gain
    R(1) = 0.057).

    Why this controller
    -------------------
    - A pure integral controller k/(1 − z⁻¹) is stable only for
      0 < k < 0.0259 and never moves the slowest closed-loop pole inside
      |z| ≈ 0.991: it leaves the 0.986 resonance *less* damped than in open
      loop (this is docs/cases.rst's "barely stabilises"; see the tests).
    - Adding two zeros (a PID) is enough to damp both resonant modes. The
      gains maximise the modulus margin subject to every closed-loop pole in
      |z| ≤ 0.9 (:func:`tune_landau_controller`; the pole constraint is the
      performance requirement, without it the best modulus margin is the
      trivial k → 0). R has a complex zero pair at |z| = 1.10, ±0.25
      rad/sample, which adds phase lead below the first resonance. Order-3 and
      order-4 controllers tuned the same way (multistart searches) gained less
      than 0.02 of modulus margin, so the simplest structure is kept.
    - The coefficients are rounded to 3 decimals; the margins below are for the
      rounded controller (:func:`landau_controller_margins` recomputes them).

    Achieved (rounded controller, Ts = 0.05 s)
    ------------------------------------------
    - modulus margin 0.714 (‖S‖∞ = 1.40 = 2.93 dB, at 0.733 rad/sample),
      spec ≥ 0.5;
    - gain margin 3.56 (11.0 dB, at 0.217 rad/sample), spec ≥ 2; no lower
      gain margin (stable for every gain factor in (0, 3.56));
    - phase margin 72.0° (at the first gain crossover 0.061 rad/sample; |L|
      crosses 1 five times because of the resonances);
    - delay margin 1.42 samples = 0.071 s (at the crossover 1.535 rad/sample,
      near the second resonance), above the benchmark's usual 0.04 s;
    - closed-loop pole moduli 0.9007 (real, the integrator's), 0.8998 (pair,
      first mode at 0.384 rad/sample: damping ratio 0.036 in open loop →
      0.27), 0.8704 (pair, second mode at 1.493 rad/sample: 0.028 → 0.093),
      0.2864;
    - controller poles z = 1 and z = 0 (stable apart from the integrator);
    - bandwidth (|T| = −3 dB) 0.096 rad/sample (0.30 Hz): slow on purpose,
      an identification controller should keep the loop safe and leave the
      excitation to r.

    Returns
    -------
    control.TransferFunction
        C_id with ``dt=True``, for the loop u = r − C_id y.
    """
    return transfer_function(LANDAU_CONTROLLER_NUMERATOR, LANDAU_CONTROLLER_DENOMINATOR)


def landau_controller_margins(n_grid: int = 8192) -> LoopMargins:
    """Compute the margins of :func:`landau_controller` on the C1 plant.

    Parameters
    ----------
    n_grid : int, optional
        Grid size on [0, π] for :func:`loop_margins`.

    Returns
    -------
    LoopMargins
        Computed now (nothing is hard-coded), with Ts = 0.05 s.
    """
    case = landau()
    return loop_margins(
        case.a,
        case.b,
        case.nk,
        landau_controller(),
        sampling_time=case.sampling_time,
        n_grid=n_grid,
    )
