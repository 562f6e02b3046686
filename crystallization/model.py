"""The K₂SO₄ batch cooling crystallisers of the reference cases C6 and C6b as ODE models.

**C6** (reference case C6; the model of Bombois (2013) §9.5 / C.54): a seeded
batch with a seeded (s) and a nucleated (n) population described by their
moments μ0..μ3 and the solute concentration C (g per g solvent),

    dμ0,s/dt = 0,   dμj,s/dt = j G μ(j−1),s,   dμ0,n/dt = B,   dμj,n/dt = j G μ(j−1),n,
    dC/dt = −3 ρc kv G (μ2,s + μ2,n),
    S = (C − Cs(T))/Cs(T),  G = kg exp(−Eg/(R T)) S^g,  B = kb exp(−Eb/(R T)) S^b (μ3,s + μ3,n),

time in seconds, T the reactor temperature in K (the input). The documented
run — linear cooling 323.15 → 303.15 K over 1800 s — keeps S between about
0.037 and 0.025 and grows the seed mean size L10 = μ1,s/μ0,s from about 275 to
about 527 µm (reference case C6).

**C6b** (reference case C6b; De Moraes et al., Ind. Eng. Chem. Res.
62(24):9515, 2023): one population with size-dependent growth, time in
minutes, T in °C, C in g/cm³; outputs the mean length Ln = μ1/μ0 and the
spread CV = (μ2 μ0/μ1² − 1)^½. Known answer: four holds of 7.5 min at
[28.08, 34.88, 32.65, 21.80] °C end at Ln = 15.117 µm, CV = 1.0131,
C = 0.12021 g/cm³. The growth constant kg and the growth-law coefficients a, b
enter only as kg·a and kg·b, so the information is singular along
log kg − log a − log b unless one of them is fixed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.checks import as_count, as_float_array, as_number, check_keys
from casadi_oed.errors import InputError, InputTypeError
from casadi_oed.nonlinear import (
    IntegratorSettings,
    ODEModel,
    ODEOptions,
    PiecewiseConstant,
    PiecewiseLinear,
)

__all__ = [
    "C6B_NOMINAL",
    "C6_NOMINAL",
    "c6_linear_cooling",
    "c6_model",
    "c6b_hold_profile",
    "c6b_model",
    "check_c6_kinetics",
    "metastable_limit",
    "solubility",
]

#: C6 kinetics (reference case C6): kb in (s·µm³)⁻¹, Eb/R and Eg/R in K, kg in µm/s.
C6_NOMINAL: dict[str, float] = {
    "kb": 285.0,
    "Eb/R": 7517.0,
    "b": 1.45,
    "kg": 1.44e8,
    "Eg/R": 4859.0,
    "g": 1.5,
}
#: Crystal density ρc (g/µm³) and volume shape factor kv of C6.
C6_CRYSTAL_DENSITY = 2.66e-12
C6_SHAPE_FACTOR = 1.5
#: C6 initial state: C0 (g/g), seed moments μ0..μ3, nucleated μ0,n(0).
C6_INITIAL_CONCENTRATION = 0.1743
C6_SEED_MOMENTS = (66.66, 1.83e4, 5.05e6, 1.93e9)
C6_INITIAL_NUCLEI = 0.867
C6_DURATION = 1800.0
C6_TEMPERATURES = (323.15, 303.15)

#: C6b kinetics (reference case C6b; De Moraes et al. 2023).
C6B_NOMINAL: dict[str, float] = {
    "ka": 0.923714966,
    "kb": -6754.878558,
    "kc": 0.92229965554,
    "kd": 1.341205945,
    "kg": 48.07514464,
    "k1": -4921.261419,
    "k2": 1.871281405,
    "a": 0.50523693,
    "b": 7.271241375,
}
C6B_SHAPE = 7.510905767
C6B_DENSITY = 2.658
C6B_INITIAL_STATE = (1478.01, 22995.8, 1.80086e6, 2.48516e8, 0.15862)
C6B_DURATION = 30.0


#: Absolute zero in °C: no temperature of these models lies below it.
ABSOLUTE_ZERO_CELSIUS = -273.15
#: The C6 activation energies Eb/R, Eg/R (K) may be zero; the other kinetics must be > 0.
_ACTIVATION_ENERGIES = ("Eb/R", "Eg/R")


def check_c6_kinetics(values: Any, name: str) -> dict[str, float]:
    """C6 kinetic values by name: known names (did-you-mean), positive, activation energies >= 0.

    A misspelt name would otherwise leave the nominal value in place silently.
    """
    values = check_keys(values, name, C6_NOMINAL)
    checked = {}
    for key, value in values.items():
        zero_allowed = key in _ACTIVATION_ENERGIES
        checked[key] = as_number(value, f"{name}[{key!r}]", lower=0, lower_open=not zero_allowed)
    return checked


def _check_celsius(celsius: Any) -> None:
    """Refuse text and temperatures below absolute zero; CasADi symbols pass unchecked."""
    if isinstance(celsius, ca.SX | ca.MX | ca.DM):
        return
    if isinstance(celsius, str | bytes):
        raise InputTypeError(f"celsius must be a temperature in °C, got text {celsius!r}")
    values = as_float_array(celsius, "celsius", ndim=None)
    if np.any(values < ABSOLUTE_ZERO_CELSIUS):
        raise InputError(
            f"celsius must be >= {ABSOLUTE_ZERO_CELSIUS} (absolute zero), got {np.min(values):g}"
        )


def solubility(celsius: Any) -> Any:
    """Cs(T) of C6, g/g solvent, T in °C (reference case C6)."""
    _check_celsius(celsius)
    celsius = np.asarray(celsius, dtype=float) if isinstance(celsius, list | tuple) else celsius
    return 6.29e-2 + 2.46e-3 * celsius - 7.14e-6 * celsius**2


def metastable_limit(celsius: Any) -> Any:
    """Metastable limit Cm(T) of C6, g/g solvent, T in °C (reference case C6)."""
    _check_celsius(celsius)
    celsius = np.asarray(celsius, dtype=float) if isinstance(celsius, list | tuple) else celsius
    return 7.76e-2 + 2.46e-3 * celsius - 8.10e-6 * celsius**2


def _power_of_positive(base: Any, exponent: Any) -> Any:
    # Outside the supersaturated region there is no growth or nucleation; the
    # guard also keeps a negative base from producing NaN in S^g. The floor
    # 1e-12 (not 1e-300) keeps the second derivative g(g−1)S^(g−2) of the
    # discarded branch finite: an SX if_else evaluates both branches, and
    # inf · 0 would make an NLP's Hessian NaN wherever S ≤ 0 (e.g. an MPC
    # that heats the solution). Below S = 1e-12 the rates are < 1e-17 anyway.
    return ca.if_else(base > 0, ca.fmax(base, 1e-12) ** exponent, 0)


def _c6_rhs(x: Any, u: Any, p: Any) -> list[Any]:
    seed, nuclei, concentration = x[0:4], x[4:8], x[8]
    temperature = u[0]
    kb, eb, b, kg, eg, g = (p[i] for i in range(6))
    cs = solubility(temperature - 273.15)
    supersaturation = (concentration - cs) / cs
    growth = kg * ca.exp(-eg / temperature) * _power_of_positive(supersaturation, g)
    birth = (
        kb
        * ca.exp(-eb / temperature)
        * _power_of_positive(supersaturation, b)
        * (seed[3] + nuclei[3])
    )
    d_seed = [0, growth * seed[0], 2 * growth * seed[1], 3 * growth * seed[2]]
    d_nuclei = [birth, growth * nuclei[0], 2 * growth * nuclei[1], 3 * growth * nuclei[2]]
    d_concentration = -3 * C6_CRYSTAL_DENSITY * C6_SHAPE_FACTOR * growth * (seed[2] + nuclei[2])
    return [*d_seed, *d_nuclei, d_concentration]


def _c6_output(x: Any, u: Any, p: Any) -> list[Any]:
    celsius = u[0] - 273.15
    cs = solubility(celsius)
    nucleated = x[7] / (x[3] + x[7])
    return [x[8], x[1] / x[0], (x[8] - cs) / cs, metastable_limit(celsius) - x[8], nucleated]


def c6_model(
    log_parameters: Sequence[str] | None = None,
    fixed: Sequence[str] = (),
    nominal: dict[str, float] | None = None,
    settings: IntegratorSettings | None = None,
) -> ODEModel:
    """The C6 crystalliser (reference case C6) as an :class:`ODEModel`.

    States μ0..μ3 of the seeds and the nuclei and C; input T (K, bounded to the
    batch's 303.15–323.15 K); outputs C (g/g), the seed mean size L10 = μ1,s/μ0,s
    (µm), the supersaturation S, the distance to the metastable limit Cm(T) − C
    (g/g) and the nucleated volume fraction μ3,n/(μ3,s + μ3,n).

    Parameters
    ----------
    log_parameters : sequence of str, optional
        Estimated as logarithms; all six kinetic parameters by default.
    fixed : sequence of str
        Kinetic parameters held at their nominal value.
    nominal : dict, optional
        Kinetic values replacing those of :data:`C6_NOMINAL` (e.g. a "true" plant).
    settings : IntegratorSettings, optional
    """
    values = dict(C6_NOMINAL)
    values.update(check_c6_kinetics({} if nominal is None else nominal, "nominal"))
    initial = [*C6_SEED_MOMENTS, C6_INITIAL_NUCLEI, 0.0, 0.0, 0.0, C6_INITIAL_CONCENTRATION]
    scale = [*C6_SEED_MOMENTS, 100.0, 1e4, 1e6, 1e8, 0.1]
    return ODEModel(
        _c6_rhs,
        _c6_output,
        initial,
        states=["mu0_s", "mu1_s", "mu2_s", "mu3_s", "mu0_n", "mu1_n", "mu2_n", "mu3_n", "C"],
        inputs=["T"],
        parameters=list(C6_NOMINAL),
        outputs=["C", "L10", "S", "metastable_margin", "nucleated_fraction"],
        nominal=values,
        log_parameters=list(C6_NOMINAL) if log_parameters is None else log_parameters,
        fixed=fixed,
        settings=settings,
        options=ODEOptions(
            state_scale=scale,
            input_bounds=(min(C6_TEMPERATURES), max(C6_TEMPERATURES)),
            name="c6_crystalliser",
        ),
    )


def c6_linear_cooling(n_intervals: int = 30) -> PiecewiseLinear:
    """The nominal C6 recipe: T linear from 323.15 to 303.15 K over 1800 s."""
    n_intervals = as_count(n_intervals, "n_intervals", 1)
    times = np.linspace(0.0, C6_DURATION, n_intervals + 1)
    return PiecewiseLinear(times, np.linspace(*C6_TEMPERATURES, n_intervals + 1))


def _c6b_rhs(x: Any, u: Any, p: Any) -> list[Any]:
    mu0, mu1, mu2, mu3, concentration = (x[i] for i in range(5))
    kelvin = u[0] + 273.15
    ka, kb, kc, kd, kg, k1, k2, a, b = (p[i] for i in range(9))
    supersaturation = ca.fabs(1000 * concentration - _c6b_equilibrium(u[0]))
    birth = ka * ca.exp(kb / kelvin) * supersaturation**kc * mu3**kd
    growth = kg * ca.exp(k1 / kelvin) * supersaturation**k2
    return [
        birth,
        growth * (a * mu0 + b * mu1 * 1e-4) * 1e4,
        2 * growth * (a * mu1 * 1e-4 + b * mu2 * 1e-8) * 1e8,
        3 * growth * (a * mu2 * 1e-8 + b * mu3 * 1e-12) * 1e12,
        -0.5 * C6B_DENSITY * C6B_SHAPE * growth * (a * mu2 * 1e-8 + b * mu3 * 1e-12),
    ]


def _c6b_equilibrium(celsius: Any) -> Any:
    kelvin = celsius + 273.15
    return -686.2686 + 3.579165 * kelvin - 0.00292874 * kelvin**2


def _c6b_output(x: Any, u: Any, p: Any) -> list[Any]:
    mu0, mu1, mu2 = x[0], x[1], x[2]
    supersaturation = 1000 * x[4] - _c6b_equilibrium(u[0])
    return [mu1 / mu0, ca.sqrt(mu2 * mu0 / mu1**2 - 1), x[4], supersaturation]


def c6b_model(
    log_parameters: Sequence[str] | None = None,
    fixed: Sequence[str] = (),
    nominal: dict[str, float] | None = None,
    settings: IntegratorSettings | None = None,
) -> ODEModel:
    """The C6b crystalliser (reference case C6b) as an :class:`ODEModel`.

    States μ0..μ3 and C (g/cm³); input T (°C, bounded to [10, 40]); time in
    minutes; outputs Ln = μ1/μ0 (µm), CV, C and the supersaturation
    S = 1000 C − C_eq(T) (g/L; the kinetics use |S|, so keep S > 0 in designs).

    Parameters
    ----------
    log_parameters : sequence of str, optional
        Estimated as logarithms; by default the positive ones (ka, kc, kd, kg,
        k2, a, b), kb and k1 (negative) stay plain.
    fixed : sequence of str
        Parameters held at their nominal value (e.g. ``("kg",)`` to remove the
        kg·a, kg·b collinearity).
    nominal : dict, optional
        Values replacing those of :data:`C6B_NOMINAL`.
    settings : IntegratorSettings, optional
    """
    values = dict(C6B_NOMINAL)
    # kb and k1 are negative (activation terms): any finite number, but a known name.
    checked = check_keys({} if nominal is None else nominal, "nominal", C6B_NOMINAL)
    values.update({k: as_number(v, f"nominal[{k!r}]") for k, v in checked.items()})
    if log_parameters is None:
        log_parameters = [n for n, v in C6B_NOMINAL.items() if v > 0]
    return ODEModel(
        _c6b_rhs,
        _c6b_output,
        list(C6B_INITIAL_STATE),
        states=["mu0", "mu1", "mu2", "mu3", "C"],
        inputs=["T"],
        parameters=list(C6B_NOMINAL),
        outputs=["Ln", "CV", "C", "S"],
        nominal=values,
        log_parameters=log_parameters,
        fixed=fixed,
        settings=settings,
        options=ODEOptions(
            state_scale=list(C6B_INITIAL_STATE), input_bounds=(10.0, 40.0), name="c6b_crystalliser"
        ),
    )


def c6b_hold_profile(
    temperatures: Sequence[float] = (28.08, 34.88, 32.65, 21.80),
) -> PiecewiseConstant:
    """Equal holds over the 30 min batch (default: the known-answer run of C6b)."""
    temperatures = as_float_array(temperatures, "temperatures")
    if temperatures.size == 0:
        raise InputError("temperatures must hold at least one hold temperature (°C), got none")
    if np.any(temperatures < ABSOLUTE_ZERO_CELSIUS):
        raise InputError(
            f"temperatures (°C) must be >= {ABSOLUTE_ZERO_CELSIUS} (absolute zero), got "
            f"{temperatures.min():g}"
        )
    times = np.linspace(0.0, C6B_DURATION, temperatures.size + 1)
    return PiecewiseConstant(times, temperatures)
