"""Small matrix products summed in an order fixed by numpy's code, not by the BLAS kernel.

numpy's ``@`` hands even a 4x4 product to OpenBLAS, whose kernels (Haswell, SkylakeX, Zen, ...)
sum in different orders; in a closed loop that last bit grows into another frame and another
settling time. A product taken as an elementwise multiply followed by numpy's own reduction
(pairwise along a row, plain adds across rows) rounds the same way on every CPU, and for the
controllers' sizes (a horizon of at most 200) it costs microseconds. Accuracy is that of any
summation: within a few ulps of the BLAS result. The inputs are taken C-contiguous, so the
order of the sums does not depend on how an array happens to be laid out either.
"""

from __future__ import annotations

import numpy as np

__all__ = ["matmul", "matvec"]


def matvec(m: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``m @ x`` for ``m`` of shape (..., k) and ``x`` of shape (k,)."""
    return np.multiply(np.ascontiguousarray(m), x).sum(axis=-1)


def matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` for 2-D ``a`` (n, k) and ``b`` (k, m)."""
    return np.multiply(np.ascontiguousarray(a)[:, None, :],
                       np.ascontiguousarray(b.T)[None, :, :]).sum(axis=-1)
