"""The first-order form of eq. (A7) and the muscle filter, for reference solvers.

State ``y = [Q, V, F, F']`` (ndof, ndof, n_fibres, n_fibres): ``Qdot = V``,
``Vdot = M(Q)^-1 (G - C V - J_l^T f_m + J^T f_c)`` (A5, A7; ``M`` is symmetric positive
definite: Cholesky) and the force filter ``tau^2 F'' + 2 tau F' + F = M`` of the muscles
(:mod:`vocaltract.physics.muscles`), driven by eq. (1)-(2) from the current or the delayed
fibre lengths. The fixed-step integrator (:mod:`vocaltract.physics.integrate`) does not use
it; scipy's BDF does (:mod:`vocaltract.analysis.reference`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vocaltract.physics import inertia, motion, muscles


@njit(cache=True)
def cholesky_solve(low, b):
    """``x`` (n,) with ``L L^T x = b`` for a lower-triangular Cholesky factor ``L`` (n, n)."""
    n = b.size
    x = b.copy()
    for i in range(n):                            # L z = b
        acc = x[i]
        for k in range(i):
            acc -= low[i, k] * x[k]
        x[i] = acc / low[i, i]
    for i in range(n - 1, -1, -1):                # L^T x = z
        x[i] /= low[i, i]
        for k in range(i):
            x[k] -= low[i, k] * x[i]
    return x


@njit(cache=True)
def rhs_factored(kern, y, lam, l_del, ld_del, use_delay, mass_factor):
    """:func:`rhs` with the Cholesky factor ``L`` (ndof, ndof) of ``M(Q) = L L^T`` given."""
    n, m = kern.ndof, kern.n_fibres
    q, qd = y[:n], y[n:2 * n]
    f, fd = y[2 * n:2 * n + m], y[2 * n + m:]
    gen, length, rate = motion.forces(kern, q, qd, f, True, True)
    if use_delay:
        drive = motion.muscle_drive(kern, lam, l_del, ld_del)
    else:
        drive = motion.muscle_drive(kern, lam, length, rate)
    out = np.empty_like(y)
    out[:n] = qd
    out[n:2 * n] = cholesky_solve(mass_factor, gen)
    out[2 * n:2 * n + m] = fd
    out[2 * n + m:] = muscles.force_filter_rhs(f, fd, drive, kern.tau)
    return out


@njit(cache=True)
def rhs(kern, y, lam, l_del, ld_del, use_delay):
    """First-order form ``ydot`` of (A7) and the muscle filter, for reference solvers.

    ``y = [Q, V, F, F']``; ``Vdot = M(Q)^-1 (forces)`` (M is symmetric positive definite:
    Cholesky). With ``use_delay`` the muscle drive of eq. (1) uses the given delayed
    lengths/rates, otherwise the current ones.
    """
    low = np.linalg.cholesky(inertia.mass_matrix(kern, y[:kern.ndof]))
    return rhs_factored(kern, y, lam, l_del, ld_del, use_delay, low)


@njit(cache=True)
def rhs_jacobian(kern, y, lam, l_del, ld_del, use_delay, scale):
    """Forward-difference Jacobian ``d ydot / dy`` (len(y), len(y)) of :func:`rhs`.

    The difference step of component k is ``1.5e-8 max(|y_k|, scale_k)``. Only the ``Q``
    columns change ``M(Q)``: the other columns reuse its Cholesky factor.
    """
    n = kern.ndof
    size = y.size
    low = np.linalg.cholesky(inertia.mass_matrix(kern, y[:n]))
    f0 = rhs_factored(kern, y, lam, l_del, ld_del, use_delay, low)
    jac = np.empty((size, size))
    yp = y.copy()
    for k in range(size):
        step = 1.5e-8 * max(abs(y[k]), scale[k])
        yp[k] = y[k] + step
        if k < n:
            col = rhs(kern, yp, lam, l_del, ld_del, use_delay)
        else:
            col = rhs_factored(kern, yp, lam, l_del, ld_del, use_delay, low)
        jac[:, k] = (col - f0) / step
        yp[k] = y[k]
    return jac
