"""One OpenBLAS thread for the small dense solves of the identification.

The identification of :mod:`inkjet.identification` makes hundreds of small
dense factorisations (SVDs of 1875 × 12 Jacobians in the trust-region start,
least squares of the ARX start). With the OpenBLAS that numpy and scipy ship,
each of them is split over every core; on a machine whose cores are busy the
threads spin waiting for each other and a 1875 × 12 SVD costs ≈ 0.1 s of CPU
instead of ≈ 1 ms (measured on 2 shared cores). One thread gives the same
numbers: the LAPACK routines are the same, only their scheduling differs.

:func:`one_blas_thread` sets one thread in every OpenBLAS that numpy and scipy
loaded and restores the previous counts on exit. Where no such library is found
(another BLAS, another platform) it changes nothing.
"""

from __future__ import annotations

import ctypes
import glob
import os
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import scipy

__all__ = ["one_blas_thread"]

# (setter, getter) names of the OpenBLAS builds of numpy (64-bit integers) and scipy.
_SYMBOLS = (
    ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
    ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
    ("openblas_set_num_threads", "openblas_get_num_threads"),
)


def _controls() -> list[tuple[object, object]]:
    """(setter, getter) of every OpenBLAS found next to numpy and scipy."""
    controls = []
    for package in (np, scipy):
        folder = os.path.join(
            os.path.dirname(package.__file__), os.pardir, f"{package.__name__}.libs"
        )
        for path in sorted(glob.glob(os.path.join(folder, "*openblas*.so*"))):
            try:
                library = ctypes.CDLL(path)
            except OSError:
                continue
            for setter, getter in _SYMBOLS:
                if hasattr(library, setter) and hasattr(library, getter):
                    controls.append((getattr(library, setter), getattr(library, getter)))
                    break
    return controls


_CONTROLS: list[tuple[object, object]] | None = None


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with one OpenBLAS thread, then restore the previous counts."""
    global _CONTROLS
    if _CONTROLS is None:
        _CONTROLS = _controls()
    previous = [int(getter()) for _, getter in _CONTROLS]
    for setter, _ in _CONTROLS:
        setter(1)
    try:
        yield
    finally:
        for (setter, _), count in zip(_CONTROLS, previous, strict=True):
            setter(count)
