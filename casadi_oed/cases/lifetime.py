"""The project's own benchmark cases for monitoring, diagnosis and re-identification
(Bombois (2013), chapter 8).

Bombois (2013)'s diagnosis examples are not public, so casadi-oed declares its own, on
the Landau loop of case C1 and on a second, first-order plant. Every number is
chosen here and documented; none comes from Bombois (2013).

D1 — Landau loop (C1 plant, C1 controller ``landau_controller()``), Box–Jenkins
     model G = B/F (F = A0 of C1, B = B0, nk = 3), disturbance H = 1/(1 + d1 z⁻¹)
     with d1 = −0.7 and σ_e² = 0.1 at commissioning (C1's ARX noise 1/A0 would tie
     H to G, which the two-scenario initialisation of footnote 7 cannot separate).
     D_adm: four-block measure (6.11) with weights W_l = (0.24, 0.24), W_r = (1, 1):
     J(G_com, C_com) = 0.880.
     * plant change (H1 true): the first resonance moves from 0.3936 to 0.365
       rad/sample at the same pole radius (a heavier load): J = 1.06; the PID
       that ``pid_for_model`` designs on the changed plant restores J < 1;
     * disturbance change (H0 true): B ×1.2 (J = 0.941, still admissible, near the
       boundary), d1 = −0.9, σ_e² = 0.2.
D2 — first-order plant G = 0.36 z⁻¹/(1 − 0.7 z⁻¹) (the plant of C2), H =
     1/(1 − 0.5 z⁻¹), σ_e² = 0.1, controller ``tune_pid`` on G (pole radius 0.8),
     BJ(1, 0, 1, 1, 1). D_adm: four-block weights W_l = (w, w) with w chosen in
     :func:`lifetime_case_d2` so that J(G_com, C_com) = 0.88.
     * plant change: pole 0.7 → 0.8 with the same static gain ×1.25;
     * disturbance change: gain ×1.1 (inside), d1 = −0.85, σ_e² = 0.25.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control_design import tune_pid
from ..experiment import Plant
from ..measures import FourBlock
from ..polynomials import transfer_function
from ..structures import BJ
from .landau import landau, landau_controller

__all__ = ["DiagnosisCase", "lifetime_case_d1", "lifetime_case_d2"]


@dataclass(frozen=True)
class DiagnosisCase:
    """A loop at commissioning and two changes of the true system (Bombois (2013) §8.1).

    Attributes
    ----------
    name : str
    structure : BJ
    theta_com : numpy.ndarray
        θ_com (taken equal to the commissioning truth).
    noise_variance : float
        σ_e² at commissioning.
    controller : control.TransferFunction
        C(θ_com).
    measure : FourBlock
        The measure defining D_adm (threshold 1).
    plant_change : Plant
        A true system outside D_adm (H1 true).
    disturbance_change : Plant
        A true system inside D_adm with a changed disturbance (H0 true).
    """

    name: str
    structure: BJ
    theta_com: np.ndarray
    noise_variance: float
    controller: Any
    measure: FourBlock
    plant_change: Plant
    disturbance_change: Plant

    @property
    def commissioning(self) -> Plant:
        """The true system at commissioning."""
        return Plant(self.structure, self.theta_com, self.noise_variance)


def _bj_theta(b: Any, d1: float, f: Any) -> np.ndarray:
    return np.concatenate([np.asarray(b, float), [d1], np.asarray(f, float)[1:]])


def _moved_resonance(a: np.ndarray, old: float, new: float) -> np.ndarray:
    """A with its pole pair at angle ``old`` moved to angle ``new`` (same modulus)."""
    roots = np.roots(a)
    moved = [
        abs(z) * np.exp(1j * np.sign(np.angle(z)) * new)
        if abs(abs(np.angle(z)) - old) < 0.01
        else z
        for z in roots
    ]
    return np.real(np.poly(moved))


def lifetime_case_d1() -> DiagnosisCase:
    """Case D1: the Landau loop with an AR(1) disturbance (see the module docstring)."""
    c1 = landau()
    structure = BJ(nb=2, nc=0, nd=1, nf=4, nk=c1.nk)
    b, f = np.array(c1.b), np.array(c1.a)
    theta_com = _bj_theta(b, -0.7, f)
    return DiagnosisCase(
        name="D1",
        structure=structure,
        theta_com=theta_com,
        noise_variance=0.1,
        controller=landau_controller(),
        measure=FourBlock(left=(0.24, 0.24), right=(1.0, 1.0)),
        plant_change=Plant(structure, _bj_theta(b, -0.7, _moved_resonance(f, 0.3936, 0.365)), 0.1),
        disturbance_change=Plant(structure, _bj_theta(1.2 * b, -0.9, f), 0.2),
    )


#: Case D2's four-block weight, W_l = (w, w): J(G_com, C_com) = 0.88 (see the tests).
D2_WEIGHT = 0.49


def lifetime_case_d2() -> DiagnosisCase:
    """Case D2: a first-order plant with an AR(1) disturbance (see the module docstring)."""
    structure = BJ(nb=1, nc=0, nd=1, nf=1, nk=1)
    b, f = np.array([0.36]), np.array([1.0, -0.7])
    gains = tune_pid(f, b, 1, 0.8)
    controller = transfer_function(np.round(gains, 6), (1.0, -1.0))
    changed_f = np.array([1.0, -0.8])
    changed_b = 1.25 * b * (1 - 0.8) / (1 - 0.7)
    return DiagnosisCase(
        name="D2",
        structure=structure,
        theta_com=_bj_theta(b, -0.5, f),
        noise_variance=0.1,
        controller=controller,
        measure=FourBlock(left=(D2_WEIGHT, D2_WEIGHT), right=(1.0, 1.0)),
        plant_change=Plant(structure, _bj_theta(changed_b, -0.5, changed_f), 0.1),
        disturbance_change=Plant(structure, _bj_theta(1.1 * b, -0.85, f), 0.25),
    )
