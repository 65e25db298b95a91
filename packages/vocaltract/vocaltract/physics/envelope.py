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

#: Floating-point freedoms of the factor and solve loops: reassociation (so that their dot
#: products run with several partial sums, in SIMD lanes, instead of one chain of dependent
#: additions) and fused multiply-add. Never the assumption of finite values: the factor's
#: test of its pivots stays exact.
REDUCTIONS = {"reassoc", "contract"}


def envelope(pattern_rows, size: int, order=None):
    """``first`` (size,) and ``ptr`` (size + 1,) of the envelope of a symmetric pattern,
    in the numbering ``order`` (size,): position ``i`` holds unknown ``order[i]`` (default:
    the natural order).

    ``pattern_rows`` yields sets of DOF that couple pairwise (cliques): a FE entry's two
    nodes, a fibre's DOF, a bone's DOF.
    """
    position = np.arange(size, dtype=np.int64)
    if order is not None:
        position[np.asarray(order, np.int64)] = np.arange(size)
    first = np.arange(size, dtype=np.int64)
    for dofs in pattern_rows:
        dofs = position[np.asarray(dofs, np.int64)]
        if dofs.size:
            low = dofs.min()
            first[dofs] = np.minimum(first[dofs], low)
    ptr = np.zeros(size + 1, np.int64)
    ptr[1:] = np.cumsum(np.arange(size) - first)
    return first, ptr


def smallest(pattern_rows, size: int, orders):
    """The order among ``orders`` (each (size,), new position -> unknown) whose envelope
    (:func:`envelope`) holds the fewest entries."""
    pattern_rows = list(pattern_rows)
    return min(orders, key=lambda order: envelope(pattern_rows, size, order)[1][-1])


@njit(cache=True, fastmath=REDUCTIONS)
def dot(a, b):
    """``a . b`` of two vectors of one length, in a loop that LLVM vectorises (whole
    arrays or slices, indexed from 0: an offset index stops the vectoriser), and no BLAS
    call, whose threads would compete with the nodes' for the machine's cores."""
    acc = 0.0
    for k in range(a.size):
        acc += a[k] * b[k]
    return acc


@njit(cache=True, fastmath=REDUCTIONS)
def factor(s, first, ptr, low, diag):
    """``L`` (into ``low``) and ``d`` (into ``diag``) of ``s = L diag(d) L^T``, in place.

    ``s`` (n, n) dense symmetric in the envelope's numbering (assembled so:
    :func:`vocaltract.physics.linearisation.newton_matrix`), only its envelope is read.
    Returns False (and NaN in ``diag``) if a pivot is not positive or not finite: ``s`` is
    then not positive definite.
    """
    n = first.size
    u = np.empty(n)                            # u[j] = L[i, j] d[j] of the current row
    for i in range(n):
        fi = first[i]
        base_i = ptr[i] - fi                   # low[base_i + j] = L[i, j]
        row = s[i]
        for j in range(fi, i):
            lo = max(fi, first[j])
            base_j = ptr[j] - first[j]
            acc = row[j] - dot(u[lo:j], low[base_j + lo:base_j + j])
            u[j] = acc
            low[base_i + j] = acc / diag[j]
        acc = row[i] - dot(u[fi:i], low[ptr[i]:ptr[i + 1]])
        if not (acc > 0.0 and np.isfinite(acc)):
            diag[:] = np.nan
            return False
        diag[i] = acc
    return True


@njit(cache=True, fastmath=REDUCTIONS)
def solve(order, first, ptr, low, diag, b):
    """``x`` (n,) with ``S x = b`` in the natural numbering, for the factor of
    :func:`factor` of ``s = P S P^T`` (``P`` the renumbering ``order``)."""
    n = b.size
    x = b[order]
    for i in range(n):                         # L z = b
        x[i] -= dot(low[ptr[i]:ptr[i + 1]], x[first[i]:i])
    for i in range(n):
        x[i] /= diag[i]
    for i in range(n - 1, -1, -1):             # L^T x = z
        row = low[ptr[i]:ptr[i + 1]]
        part = x[first[i]:i]
        xi = x[i]
        for k in range(row.size):
            part[k] -= row[k] * xi
    out = np.empty(n)
    out[order] = x
    return out


@njit(cache=True)
def inverse(s, out):
    """``s^-1`` (n, n) into ``out`` for a dense symmetric positive definite ``s``: its
    LDL^T factor (:func:`factor` on the full lower triangle) and one solve per column.
    Returns False (``out`` untouched) if ``s`` is not positive definite."""
    n = s.shape[0]
    order = np.arange(n)
    first = np.zeros(n, np.int64)
    ptr = np.zeros(n + 1, np.int64)
    ptr[1:] = np.cumsum(np.arange(n))
    low, diag = np.zeros(ptr[-1]), np.zeros(n)
    if not factor(s, first, ptr, low, diag):
        return False
    unit = np.zeros(n)
    for j in range(n):
        unit[j] = 1.0
        out[:, j] = solve(order, first, ptr, low, diag, unit)
        unit[j] = 0.0
    return True
