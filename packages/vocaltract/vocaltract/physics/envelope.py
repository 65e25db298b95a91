"""Envelope (variable-band, "skyline") LDL^T factorisation of the symmetric Newton matrix.

The Newton matrix ``S = M + gamma D + gamma^2 K`` (:func:`linearisation.newton_matrix`) is
symmetric positive definite and sparse: a free tongue node couples to its <= 8 mesh
neighbours, a fibre to the <= 10 DOF its points move with, and the bones' 6 DOF (last in
``Q``) to their attached nodes and fibres. In the natural DOF order (row-major nodes, bones
last) row ``i`` of the lower triangle has its nonzeros in columns ``first[i]..i``, the
envelope; ``S = L diag(d) L^T`` fills in only inside it (George & Liu 1981, ch. 4), so the
factor is stored row by row in ``low`` (row ``i`` at ``ptr[i]:ptr[i + 1]``, columns
``first[i]..i - 1``). For a ``rows x cols`` mesh the envelope is ~ ``2 cols`` wide: factor
``O(n cols^2)``, solve ``O(n cols)`` instead of ``O(n^3)`` and ``O(n^2)`` dense.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def envelope(pattern_rows, size: int):
    """``first`` (size,) and ``ptr`` (size + 1,) of the envelope of a symmetric pattern.

    ``pattern_rows`` yields sets of DOF that couple pairwise (cliques): a FE entry's two
    nodes, a fibre's DOF, a bone's DOF.
    """
    first = np.arange(size, dtype=np.int64)
    for dofs in pattern_rows:
        dofs = np.asarray(dofs, np.int64)
        if dofs.size:
            low = dofs.min()
            first[dofs] = np.minimum(first[dofs], low)
    ptr = np.zeros(size + 1, np.int64)
    ptr[1:] = np.cumsum(np.arange(size) - first)
    return first, ptr


@njit(cache=True)
def factor(s, first, ptr, low, diag):
    """``L`` (into ``low``) and ``d`` (into ``diag``) of ``s = L diag(d) L^T``, in place.

    ``s`` (n, n) dense symmetric, only its envelope is read. Returns False (and NaN in
    ``diag``) if a pivot is not positive or not finite: ``s`` is then not positive definite.
    """
    n = first.size
    for i in range(n):
        fi = first[i]
        base_i = ptr[i] - fi                   # low[base_i + j] = L[i, j]
        for j in range(fi, i):
            fj = first[j]
            base_j = ptr[j] - fj
            acc = s[i, j]
            for k in range(max(fi, fj), j):
                acc -= low[base_i + k] * diag[k] * low[base_j + k]
            low[base_i + j] = acc / diag[j]
        acc = s[i, i]
        for k in range(fi, i):
            lik = low[base_i + k]
            acc -= lik * lik * diag[k]
        if not (acc > 0.0 and np.isfinite(acc)):
            diag[:] = np.nan
            return False
        diag[i] = acc
    return True


@njit(cache=True)
def solve(first, ptr, low, diag, b):
    """``x`` (n,) with ``L diag(d) L^T x = b`` for the factor of :func:`factor`."""
    n = b.size
    x = b.copy()
    for i in range(n):                         # L z = b
        base = ptr[i] - first[i]
        acc = x[i]
        for k in range(first[i], i):
            acc -= low[base + k] * x[k]
        x[i] = acc
    for i in range(n):
        x[i] /= diag[i]
    for i in range(n - 1, -1, -1):             # L^T x = z
        base = ptr[i] - first[i]
        xi = x[i]
        for k in range(first[i], i):
            x[k] -= low[base + k] * xi
    return x
