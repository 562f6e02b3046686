"""Design criteria of nonlinear experiments as small strategy objects (Bombois (2013) §7.1, §9.3).

Each criterion knows its reported value at an information M = P_θ⁻¹ (data
plus prior) and its NLP form in CasADi:

==================  ===========================  ====================================
criterion           reported value               NLP
==================  ===========================  ====================================
:class:`DOptimal`   log10 det M (maximised)      −log det D⁻¹MD⁻¹ by an explicit Cholesky
:class:`AOptimal`   tr M⁻¹ (minimised)           tr M⁻¹ / (its value at the start)
:class:`EOptimal`   λ_min(M) (maximised)         max t, M/c − t I = L Lᵀ
:class:`ModifiedE`  λ_max/λ_min (minimised)      min τ, s M/c − I = L₁L₁ᵀ, τ I − s M/c = L₂L₂ᵀ
:class:`PseudoA`    tr M (maximised)             −tr M / (its value at the start)
:class:`LeastCost`  the cost (minimised)         min cost, D⁻¹(M − R)D⁻¹ = L Lᵀ, [M⁻¹]_ii ≤ v_i
==================  ===========================  ====================================

D = diag(M_start)^½ and c = tr(M_start)/k scale the matrices to order one; the
Cholesky slacks L (diag ≥ 0) turn the matrix inequalities into equalities
(Vandenberghe and Boyd's SDP forms of E and modified E). D, A and pseudo-A are
smooth functions of M and can be averaged over parameter samples (robust
design); the slack forms cannot. :meth:`DesignCriterion.loss` is the value in
minimisation form, used to rank local optima.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..checks import as_number
from ..errors import InputError, InputTypeError
from .arguments import as_instance
from .design import _cholesky_slack
from .requirements import RequiredInformation

__all__ = [
    "AOptimal",
    "DOptimal",
    "DesignCriterion",
    "EOptimal",
    "Formulation",
    "LeastCost",
    "ModifiedE",
    "PseudoA",
    "as_criterion",
]

Constraint = tuple[str, ca.MX, np.ndarray, np.ndarray]


@dataclass
class Formulation:
    """A criterion's part of the NLP: objective, slack variables and constraints.

    ``initial(M)`` gives the slack variables' start at a start's information M.
    """

    objective: ca.MX
    variables: ca.MX
    lower: np.ndarray
    upper: np.ndarray
    constraints: list[Constraint]
    initial: Callable[[np.ndarray], np.ndarray]


def _no_slack(objective: ca.MX) -> Formulation:
    empty = np.zeros(0)
    return Formulation(objective, ca.MX.sym("none", 0), empty, empty, [], lambda _: empty)


def factor_start(matrix: np.ndarray) -> np.ndarray:
    """Lower triangle of the Cholesky factor of ``matrix``, shifted to be positive definite."""
    k = matrix.shape[0]
    shifted = 0.5 * (matrix + matrix.T)
    smallest = np.linalg.eigvalsh(shifted).min()
    shifted = shifted + max(0.0, 1e-3 - smallest) * np.eye(k)
    return np.linalg.cholesky(shifted)[np.tril_indices(k)]


def log_det(matrix: ca.MX) -> ca.MX:
    """log det of a symmetric positive definite MX matrix by an explicit Cholesky (NaN if not)."""
    k = matrix.shape[0]
    factor: dict[tuple[int, int], ca.MX] = {}
    total = 0
    for j in range(k):
        pivot = matrix[j, j] - sum((factor[j, m] ** 2 for m in range(j)), ca.MX(0))
        total = total + ca.log(pivot)
        root = ca.sqrt(pivot)
        for i in range(j + 1, k):
            inner = sum((factor[i, m] * factor[j, m] for m in range(j)), ca.MX(0))
            factor[i, j] = (matrix[i, j] - inner) / root
        factor[j, j] = root
    return total


def _eigenvalues(information: np.ndarray) -> np.ndarray:
    return np.linalg.eigvalsh(0.5 * (information + information.T))


def _whitening(start: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """W = V Λ^-½ with WᵀM₀W = I, G = λ_min·WᵀW = λ_min Λ⁻¹, and λ_min of M₀.

    M − t I ⪰ 0 ⇔ Wᵀ(M − t I)W ⪰ 0 (a congruence): in these coordinates the
    start is the identity whatever the conditioning of M₀ (1e6 for the reactor).
    """
    values, vectors = np.linalg.eigh(0.5 * (start + start.T))
    values = np.maximum(values, 1e-300)
    return vectors / np.sqrt(values), np.diag(values[0] / values), float(values[0])


class DesignCriterion(ABC):
    """A design criterion: its value at an information and its NLP form."""

    #: Short name (``"D"``, ``"A"``, ``"E"``, ``"ME"``, ``"pseudo-A"``, ``"least costly"``).
    name: str = ""
    #: Whether the criterion is maximised (else minimised).
    maximise: bool = True
    #: Whether it is a smooth function of M that may be averaged over θ samples.
    smooth: bool = True

    @abstractmethod
    def value(self, information: np.ndarray) -> float:
        """The criterion at the information M (data plus prior), as reported."""

    def loss(self, information: np.ndarray) -> float:
        """The criterion in minimisation form (−value if maximised)."""
        value = self.value(information)
        return -value if self.maximise else value

    @abstractmethod
    def formulate(self, information: ca.MX, start: np.ndarray, cost: ca.MX | None) -> Formulation:
        """The NLP objective and constraints, M a CasADi expression, ``start`` its start value."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class DOptimal(DesignCriterion):
    """Maximise det M; reported as log10 det M (Pyomo.DoE's convention)."""

    name = "D"

    def value(self, information: np.ndarray) -> float:
        """log10 det M (−inf if singular)."""
        sign, log = np.linalg.slogdet(0.5 * (information + information.T))
        return float(log / np.log(10.0)) if sign > 0 else -np.inf

    def formulate(self, information: ca.MX, start: np.ndarray, cost: ca.MX | None) -> Formulation:
        """−log det D⁻¹MD⁻¹ (D from the start's diagonal)."""
        scale = np.sqrt(np.diag(start))
        return _no_slack(-log_det(information / ca.DM(np.outer(scale, scale))))


class AOptimal(DesignCriterion):
    """Minimise tr M⁻¹, the sum of the Cramér–Rao variances."""

    name = "A"
    maximise = False

    def value(self, information: np.ndarray) -> float:
        """tr M⁻¹ (inf if singular)."""
        try:
            return float(np.trace(np.linalg.inv(information)))
        except np.linalg.LinAlgError:
            return np.inf

    def formulate(self, information: ca.MX, start: np.ndarray, cost: ca.MX | None) -> Formulation:
        """tr M⁻¹ in units of its start value, through the Jacobi-scaled matrix."""
        scale = np.sqrt(np.diag(start))
        scaled = information / ca.DM(np.outer(scale, scale))
        inverse = ca.solve(scaled, ca.DM.eye(start.shape[0]))
        trace = ca.dot(ca.diag(inverse), ca.DM(1.0 / scale**2))
        return _no_slack(trace / self.value(start))


class PseudoA(DesignCriterion):
    """Maximise tr M (Pyomo.DoE's "pseudo trace"): cheap, but blind to correlations."""

    name = "pseudo-A"

    def value(self, information: np.ndarray) -> float:
        """tr M."""
        return float(np.trace(information))

    def formulate(self, information: ca.MX, start: np.ndarray, cost: ca.MX | None) -> Formulation:
        """−tr M in units of its start value."""
        return _no_slack(-ca.trace(information) / self.value(start))


class EOptimal(DesignCriterion):
    """Maximise λ_min(M), the information in the least informed direction."""

    name = "E"
    smooth = False

    def value(self, information: np.ndarray) -> float:
        """λ_min(M)."""
        return float(_eigenvalues(information)[0])

    def formulate(self, information: ca.MX, start: np.ndarray, cost: ca.MX | None) -> Formulation:
        """max t subject to Wᵀ(M − t I)W = L Lᵀ, W = V Λ^-½ of the start (WᵀM₀W = I)."""
        k = start.shape[0]
        congruence, gram, smallest = _whitening(start)
        level = ca.MX.sym("lambda_min")  # in units of the start's λ_min
        whitened = ca.DM(congruence).T @ information @ ca.DM(congruence)
        slack, equations, _, bounds = _cholesky_slack(
            whitened - level * ca.DM(gram), np.zeros((k, k)), np.eye(k), "E"
        )

        def initial(matrix: np.ndarray) -> np.ndarray:
            moved = congruence.T @ matrix @ congruence
            half = 0.5 * _eigenvalues(matrix)[0] / smallest
            return np.concatenate([[half], factor_start(moved - half * gram)])

        return Formulation(
            -level,
            ca.vertcat(level, slack),
            np.concatenate([[-np.inf], bounds[0]]),
            np.concatenate([[np.inf], bounds[1]]),
            [equations],
            initial,
        )


class ModifiedE(DesignCriterion):
    """Minimise the condition number λ_max/λ_min of M (modified E)."""

    name = "ME"
    maximise = False
    smooth = False

    def value(self, information: np.ndarray) -> float:
        """λ_max/λ_min (inf if singular)."""
        values = _eigenvalues(information)
        return float(values[-1] / values[0]) if values[0] > 0 else np.inf

    def formulate(self, information: ca.MX, start: np.ndarray, cost: ca.MX | None) -> Formulation:
        """min τ subject to I ⪯ s M ⪯ τ I, whitened by the start's W (two Cholesky slacks)."""
        k = start.shape[0]
        congruence, gram, _ = _whitening(start)
        unit = max(float(ModifiedE.value(self, start)), 1.0)
        s, tau = ca.MX.sym("s"), ca.MX.sym("tau")  # s in units of 1/λ_min of the start
        whitened = ca.DM(congruence).T @ information @ ca.DM(congruence)
        low, low_eq, _, low_bounds = _cholesky_slack(
            s * whitened - ca.DM(gram), np.zeros((k, k)), np.eye(k), "ME lower"
        )
        high, high_eq, _, high_bounds = _cholesky_slack(
            tau * unit * ca.DM(gram) - s * whitened, np.zeros((k, k)), np.eye(k), "ME upper"
        )

        def initial(matrix: np.ndarray) -> np.ndarray:
            moved = congruence.T @ matrix @ congruence
            values = np.linalg.eigvalsh(np.linalg.solve(gram, moved))
            s0 = 1.0 / (0.9 * max(values[0], 1e-300))
            tau0 = 1.1 * s0 * values[-1] / unit
            return np.concatenate(
                [
                    [s0, tau0],
                    factor_start(s0 * moved - gram),
                    factor_start(tau0 * unit * gram - s0 * moved),
                ]
            )

        return Formulation(
            tau,
            ca.vertcat(s, tau, low, high),
            np.concatenate([[0.0, 0.0], low_bounds[0], high_bounds[0]]),
            np.concatenate([[np.inf, np.inf], low_bounds[1], high_bounds[1]]),
            [low_eq, high_eq],
            initial,
        )


class LeastCost(DesignCriterion):
    """Minimise the cost subject to a required information (Bombois (2013), (7.4)–(7.7)).

    Parameters
    ----------
    required : RequiredInformation
        M ⪰ R and/or [M⁻¹]_ii ≤ v_i.
    safety : float
        Relative back-off of the requirement in the NLP (R·(1 + safety)).
    """

    name = "least costly"
    maximise = False
    smooth = False

    def __init__(self, required: RequiredInformation, safety: float = 1e-4) -> None:
        self.required = as_instance(required, "required", RequiredInformation)
        self.safety = as_number(safety, "safety", lower=0, upper=1, upper_open=True)

    def value(self, information: np.ndarray) -> float:
        """The requirement's margin (≥ 0 iff met); the cost is reported by the design."""
        return float(self.required.margin(information))

    def formulate(self, information: ca.MX, start: np.ndarray, cost: ca.MX | None) -> Formulation:
        """min cost subject to D⁻¹(M − R)D⁻¹ = L Lᵀ and the variance bounds."""
        if cost is None:
            raise InputError("the least costly design needs a cost (cost=ExperimentCost(...))")
        k = start.shape[0]
        if self.required.size() != k:
            raise InputError(
                f"the required information is for {self.required.size()} parameters, the "
                f"model has {k}"
            )
        scale = np.sqrt(np.diag(start))
        outer = np.outer(scale, scale)
        scaled = information / ca.DM(outer)
        variables, lower, upper, constraints = [], [], [], []
        target = None
        if self.required.matrix is not None:
            target = (1 + self.safety) * self.required.matrix / outer
            slack, equations, _, bounds = _cholesky_slack(scaled, target, np.eye(k), "required")
            variables.append(slack)
            lower.append(bounds[0])
            upper.append(bounds[1])
            constraints.append(equations)
        if self.required.variances is not None:
            finite = np.flatnonzero(np.isfinite(self.required.variances))
            inverse = ca.solve(scaled, ca.DM.eye(k))
            variances = ca.vertcat(*[inverse[i, i] / scale[i] ** 2 for i in finite])
            bound = (1 - self.safety) * self.required.variances[finite]
            constraints.append(
                ("parameter variance bounds", variances, np.full(finite.size, -np.inf), bound)
            )

        def initial(matrix: np.ndarray) -> np.ndarray:
            if target is None:
                return np.zeros(0)
            return factor_start(matrix / outer - target)

        return Formulation(
            cost,
            ca.vertcat(*variables) if variables else ca.MX.sym("none", 0),
            np.concatenate(lower) if lower else np.zeros(0),
            np.concatenate(upper) if upper else np.zeros(0),
            constraints,
            initial,
        )

    def __repr__(self) -> str:
        return f"LeastCost({self.required!r})"


_NAMES = {"D": DOptimal, "A": AOptimal, "E": EOptimal, "ME": ModifiedE, "pseudo-A": PseudoA}


def as_criterion(criterion: Any) -> DesignCriterion:
    """A :class:`DesignCriterion` from itself or from a name ``"D"``, ``"A"``, ``"E"``, ``"ME"``,
    ``"pseudo-A"``."""
    if isinstance(criterion, DesignCriterion):
        return criterion
    if isinstance(criterion, str):
        if criterion not in _NAMES:
            raise InputError(
                f"criterion must be one of {sorted(_NAMES)} or a DesignCriterion "
                f"(LeastCost(required) for the least costly form), got {criterion!r}"
            )
        return _NAMES[criterion]()
    raise InputTypeError(
        f"criterion must be a name {sorted(_NAMES)} or a DesignCriterion, got "
        f"{type(criterion).__name__}"
    )
