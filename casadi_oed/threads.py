"""One BLAS thread for blocks of many small dense operations.

The per-frequency LMIs of the MIMO bracket and the printhead's identification
make thousands of BLAS/LAPACK calls on small matrices (order ~16, or 1875 × 12
SVDs). Split over every core, their threads spin waiting for each other on a
machine whose cores are busy, and each call costs many times its single-thread
time (measured on 2 shared cores: a 1875 × 12 SVD ≈ 0.1 s of CPU instead of
≈ 1 ms). One thread gives the same numbers to rounding: the routines are the
same, only their scheduling differs. The thread counts are set and restored
through threadpoolctl, for every BLAS the process has loaded.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from threadpoolctl import threadpool_limits

__all__ = ["one_blas_thread"]


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with one BLAS thread, then restore the previous counts (also
    after an exception)."""
    with threadpool_limits(limits=1, user_api="blas"):
        yield
