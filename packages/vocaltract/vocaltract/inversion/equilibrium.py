"""The static equilibrium of the per-frame inversion, compiled (paper Sec. II A, eq. A7 at
rest): the generalised forces ``F(Q, a) = G(Q) + J^T f_c(Q) - J_l(Q)^T (fv(0) a + K_p
[l(Q) - l_rest]^+)`` (ndof,) N (rotation rows N m) of the configuration ``Q`` (ndof,) and
the static active fibre forces ``a`` (36,) N, evaluated by the simulator's own compiled
forces (:func:`vocaltract.physics.motion.forces`: the model's equations are written once),
and their Jacobian ``dF/dQ`` (ndof, ndof).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vocaltract.physics import contact, kinematics, linearisation, motion


@njit(cache=True)
def equilibrium_and_jacobian(kern, q, a, steps):
    """``F(Q, a)`` (ndof,) of eq. (A7) at rest and ``dF/dQ`` (ndof, ndof).

    :func:`linearisation.linearised_matrix` (``-K`` of the tongue FE and the fibres) is exact but
    for the terms it leaves out: the palate contact of a node whose nearest wall point is a
    vertex, and the rotation of the bones' point Jacobians, ``sum_p f_p . d2 p / dq2``,
    which is nonzero only on three diagonal entries (jaw ``x0`` through the curved condyle
    path, jaw rotation, hyoid angle: a point's second derivative in one of these has no
    component along another bony DOF). So: the contact of every boundary node is a forward
    difference of its own contact force (2 x 2, mapped through the node's point Jacobian),
    and the three diagonal entries come from one forward difference of ``F`` along the three
    DOF together (``steps`` (ndof,), m or rad), less their exact off-diagonal couplings.
    """
    zero = np.zeros(kern.ndof)
    base, _, _ = motion.forces(kern, q, zero, a, True, True)
    jac = -linearisation.linearised_matrix(kern, q, zero, a, 0.0, 0.0, 1.0, False,
                                          np.arange(kern.ndof))
    x, _, _, pj, pd, pn = kinematics.node_points(kern, q, zero)
    h = steps[0]                                   # a length step (a tongue coordinate)
    stiff = np.zeros((2, 2))
    for i in kern.contact_nodes:
        fx, fy, _, _, _, _ = contact.kernel_contact(kern, x[i, 0], x[i, 1])
        for c in range(2):
            px, py = x[i, 0] + (h if c == 0 else 0.0), x[i, 1] + (h if c == 1 else 0.0)
            gx, gy, _, _, _, _ = contact.kernel_contact(kern, px, py)
            stiff[0, c] = (gx - fx) / h
            stiff[1, c] = (gy - fy) / h
        if stiff[0, 0] == 0.0 and stiff[0, 1] == 0.0 and stiff[1, 0] == 0.0 and \
                stiff[1, 1] == 0.0:
            continue                               # out of contact
        for u in range(pn[i]):
            for v in range(pn[i]):
                acc = 0.0
                for c in range(2):
                    for e in range(2):
                        acc += pj[i, c, u] * stiff[c, e] * pj[i, e, v]
                jac[pd[i, u], pd[i, v]] += acc
    rot = np.array([kern.ij, kern.ij + 1, kern.ih + 2])
    qq = q.copy()
    for r in rot:
        qq[r] += steps[r]
    g, _, _ = motion.forces(kern, qq, zero, a, True, True)
    for r in rot:
        known = 0.0
        for s in rot:
            if s != r:
                known += steps[s] * jac[r, s]
        jac[r, r] = (g[r] - base[r] - known) / steps[r]
    return base, jac


@njit(cache=True)
def equilibrium(kern, q, a):
    """``F(Q, a)`` (ndof,) of eq. (A7) at rest (``Qdot = Qddot = 0``): N, rotation rows
    N m."""
    g, _, _ = motion.forces(kern, q, np.zeros(kern.ndof), a, True, True)
    return g
