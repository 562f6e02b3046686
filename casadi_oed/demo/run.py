"""The types the demo steps share: the run (:class:`DemoRun`) and a step (:class:`DemoStep`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..experiment import Dataset, Plant
from ..identification import Estimate

__all__ = ["DemoRun", "DemoStep"]


@dataclass
class DemoRun:
    """What the steps of one demo run share.

    Attributes
    ----------
    output : Path
        Folder of the figures, files and ``report.json``.
    seed : int
        Seed of :attr:`rng`; every random draw of the run comes from it, in step
        order, so a run is reproducible.
    n_samples : int
        Length N of the Landau identification experiment.
    rng : numpy.random.Generator
    plant, data, estimate : optional
        The Landau plant, its closed-loop experiment and the identified model
        (set by the ``experiment`` and ``identification`` steps).
    controller : control.TransferFunction, optional
        C(θ̂) of the fixed design rule (set by the ``validation`` step).
    reports : dict
        The reports of the steps run so far, by name.
    quick : bool
        Reduced sizes for a fast check of the whole chain (``casadi-oed demo
        --quick``, keyword only): a step that has a long experiment runs a
        shorter one on which its criteria still hold, and says so in its
        summary; the Landau chain's own sizes do not change. Default False.
    """

    output: Path
    seed: int
    n_samples: int
    rng: np.random.Generator
    plant: Plant | None = None
    data: Dataset | None = None
    estimate: Estimate | None = None
    controller: Any = None
    reports: dict[str, dict[str, Any]] = field(default_factory=dict)
    quick: bool = field(default=False, kw_only=True)

    def step_rng(self, name: str) -> np.random.Generator:
        """A generator of its own for step ``name``, from the run's seed and the name.

        Steps of other packages draw from it, so their numbers do not depend on
        which steps ran before them (the Landau chain shares :attr:`rng`).
        """
        key = int.from_bytes(name.encode(), "little") % (2**63)
        return np.random.default_rng(np.random.SeedSequence([self.seed, key]))

    def require(self, attribute: str, step: str) -> Any:
        """The value of ``attribute``, or an error naming the step that sets it."""
        value = getattr(self, attribute)
        if value is None:
            raise InputError(f"this demo step needs {attribute!r}; run the {step!r} step first")
        return value


@dataclass(frozen=True)
class DemoStep:
    """One step of ``casadi-oed demo``.

    Parameters
    ----------
    name : str
        What ``--steps`` calls it.
    run : callable
        ``run(demo_run) -> dict``: writes its figures into ``demo_run.output`` and
        returns its JSON-ready report, with a one-line ``"summary"`` that states
        every criterion checked, each pass or fail, and ``"files"``, the names of
        the files it wrote into ``demo_run.output``.
    description : str
        One line for ``casadi-oed demo --list``.
    requires : tuple of str
        Steps that must run before (added automatically when missing).
    order : int
        Position in a full run (smaller first).
    """

    name: str
    run: Callable[[DemoRun], dict[str, Any]]
    description: str
    requires: tuple[str, ...] = ()
    order: int = 100
