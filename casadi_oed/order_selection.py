"""ARX order and delay selection (what MATLAB's ``arxstruc``/``selstruc``/``delayest`` give).

Every candidate ARX(na, nb, nk), A y = B u + e, is fitted by linear least
squares on the *same* samples (those after the longest lag of the whole
search), so that the losses compare. Criteria, with V the mean squared
residual, d = na + nb and N the number of samples used:

- AIC = N ln V + 2d (+ N (ln 2π + 1), as :attr:`casadi_oed.Estimate.aic`);
- MDL (BIC) = N ln V + d ln N;
- FPE = V (1 + d/N)/(1 − d/N);
- ``"validation"``: the one-step prediction loss on separate validation data.

AIC and FPE are not consistent: they pick a larger-than-true order with a
probability that does not vanish as N grows (≈ 16 % for one spare parameter,
P(χ²₁ > 2)); MDL is consistent and is the default here.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .checks import as_count
from .errors import DimensionError, InputError, InputTypeError, NotInformativeError
from .experiment import Dataset
from .structures import ARX

__all__ = ["CRITERIA", "OrderCandidate", "OrderSearch", "arx_order_search", "estimate_delay"]

CRITERIA = ("mdl", "aic", "fpe", "validation")


@dataclass(frozen=True)
class OrderCandidate:
    """One fitted ARX(na, nb, nk) and its criteria."""

    na: int
    nb: int
    nk: int
    loss: float
    aic: float
    mdl: float
    fpe: float
    validation_loss: float | None
    theta: tuple[float, ...]

    @property
    def structure(self) -> ARX:
        """The candidate as a structure (to refine with :func:`casadi_oed.identify`)."""
        return ARX(na=self.na, nb=self.nb, nk=self.nk)


@dataclass(frozen=True)
class OrderSearch:
    """All candidates of an ARX order search, and the chosen one."""

    candidates: tuple[OrderCandidate, ...]
    criterion: str
    n_samples: int

    @property
    def best(self) -> OrderCandidate:
        """The candidate minimising :attr:`criterion` (the smaller order on ties)."""
        key = "validation_loss" if self.criterion == "validation" else self.criterion
        return min(self.candidates, key=lambda c: (getattr(c, key), c.na + c.nb, c.nk))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready table of every candidate and the choice."""
        best = self.best
        return {
            "criterion": self.criterion,
            "n_samples": self.n_samples,
            "best": {"na": best.na, "nb": best.nb, "nk": best.nk},
            "candidates": [asdict(c) for c in self.candidates],
        }

    def plot(self, ax: Any = None) -> Any:
        """The criterion against the number of parameters d (``selstruc``'s figure)."""
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots(figsize=(6, 4), layout="constrained")
        key = "validation_loss" if self.criterion == "validation" else self.criterion
        d = np.array([c.na + c.nb for c in self.candidates])
        values = np.array([getattr(c, key) for c in self.candidates])
        ax.plot(d, values, "o", color="0.5", ms=4, label="candidates")
        best = self.best
        ax.plot(best.na + best.nb, getattr(best, key), "o", color="C3", ms=8,
                label=f"best: na={best.na}, nb={best.nb}, nk={best.nk}")  # fmt: skip
        ax.set_xlabel("number of parameters d = na + nb")
        ax.set_ylabel({"validation_loss": "validation loss V"}.get(key, key.upper()))
        ax.legend(fontsize="small")
        ax.grid(True, alpha=0.3)
        return ax


def _orders(values: Iterable[int], name: str, minimum: int) -> list[int]:
    if isinstance(values, str | bytes) or not hasattr(values, "__iter__"):
        raise InputTypeError(f"{name} must be integers (a range or a list), got {values!r}")
    items = list(values)
    if any(isinstance(v, bool | np.bool_) or not isinstance(v, int | np.integer) for v in items):
        raise InputTypeError(f"{name} must be integers, got {values!r}")
    out = sorted({int(v) for v in items})
    if not out or out[0] < minimum:
        raise InputError(f"{name} must be a non-empty set of integers >= {minimum}, got {values!r}")
    return out


def _regressors(data: Dataset, na: int, nb: int, nk: int, start: int) -> np.ndarray:
    n = data.n_samples
    rows = np.arange(start, n)
    columns = [-data.y[rows - i] for i in range(1, na + 1)]
    columns += [data.u[rows - nk - j] for j in range(nb)]
    return np.column_stack(columns)


def _check_excited(data: Dataset) -> None:
    """u = 0 identifies no B and y = 0 no model: refuse before ranking noise."""
    if not np.any(data.y):
        raise InputError("data.y is identically zero: there is nothing to model")
    if not np.any(data.u):
        raise NotInformativeError(
            "data.u is identically zero: no B(z) (and no delay) can be estimated, every "
            "candidate would be ranked on the noise alone; excite the input",
            directions=np.ones((1, 1)),
            parameter_names=["b1"],
        )


def arx_order_search(
    data: Dataset,
    na: Iterable[int] = range(1, 6),
    nb: Iterable[int] = range(1, 6),
    nk: Iterable[int] = (1,),
    *,
    criterion: str = "mdl",
    validation: Dataset | None = None,
) -> OrderSearch:
    """Fit every ARX(na, nb, nk) of the grid and rank them by ``criterion``.

    Parameters
    ----------
    data : Dataset
        Estimation data (open or closed loop; ARX least squares is consistent in
        both when the true system is ARX).
    na, nb, nk : iterables of int
        Candidate orders (na ≥ 0, nb ≥ 1, nk ≥ 0).
    criterion : {"mdl", "aic", "fpe", "validation"}
    validation : Dataset, optional
        Required for ``criterion="validation"``; when given, every candidate's
        one-step prediction loss on it is reported.

    Returns
    -------
    OrderSearch

    Raises
    ------
    NotInformativeError
        If ``data.u`` is identically zero: no B (and no delay) is identifiable and
        the ranking would order the noise.
    InputError
        If ``data.y`` is identically zero, or an order or criterion is not allowed.

    Notes
    -----
    A fitted A with a root on (or outside) the unit circle is *not* refused here:
    an integrating plant is a legitimate ARX model, and linear least squares
    stays consistent for it. The stationarity test is where stationarity is
    assumed, in :func:`casadi_oed.diagnosis.fit_ar` (monitoring).
    """
    if not isinstance(data, Dataset):
        raise InputTypeError(f"data must be a Dataset, got {type(data).__name__}")
    data.require_single_channel("select_order")
    if criterion not in CRITERIA:
        raise InputError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
    if criterion == "validation" and validation is None:
        raise InputError("criterion='validation' needs validation data (validation=Dataset)")
    if validation is not None and not isinstance(validation, Dataset):
        raise InputTypeError(f"validation must be a Dataset, got {type(validation).__name__}")
    _check_excited(data)
    na_values = _orders(na, "na", 0)
    nb_values = _orders(nb, "nb", 1)
    nk_values = _orders(nk, "nk", 0)
    start = max(max(na_values), max(nb_values) + max(nk_values) - 1, 1)
    n = data.n_samples - start
    if n <= 2 * (max(na_values) + max(nb_values)):
        raise DimensionError(
            f"data has N={data.n_samples} samples, too few for orders up to "
            f"na={max(na_values)}, nb={max(nb_values)}, nk={max(nk_values)}"
        )
    target = data.y[start:]
    candidates = []
    for a in na_values:
        for b in nb_values:
            for k in nk_values:
                phi = _regressors(data, a, b, k, start)
                theta, *_ = np.linalg.lstsq(phi, target, rcond=None)
                loss = float(np.mean((target - phi @ theta) ** 2))
                loss = max(loss, 1e-300)
                d = a + b
                validation_loss = None
                if validation is not None:
                    v_start = max(a, b + k - 1, 1)
                    v_phi = _regressors(validation, a, b, k, v_start)
                    residual = validation.y[v_start:] - v_phi @ theta
                    validation_loss = float(np.mean(residual**2))
                candidates.append(
                    OrderCandidate(
                        a,
                        b,
                        k,
                        loss,
                        float(n * np.log(loss) + 2 * d + n * (np.log(2 * np.pi) + 1)),
                        float(n * np.log(loss) + d * np.log(n)),
                        float(loss * (1 + d / n) / (1 - d / n)),
                        validation_loss,
                        tuple(float(v) for v in theta),
                    )
                )
    return OrderSearch(tuple(candidates), criterion, n)


def estimate_delay(data: Dataset, *, na: int = 2, nb: int = 2, max_delay: int = 10) -> int:
    """The input delay nk (samples) whose ARX(na, nb, nk) fits best (``delayest``).

    All delays 0..``max_delay`` are fitted on the same samples; the smallest
    loss wins (the number of parameters is the same for every nk). Data with
    u = 0 have no delay to find: :class:`~casadi_oed.errors.NotInformativeError`.
    """
    max_delay = as_count(max_delay, "max_delay", 0)
    search = arx_order_search(data, [na], [nb], range(max_delay + 1), criterion="aic")
    return search.best.nk
