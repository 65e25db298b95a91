"""The mass matrix of eq. (A5): ``M(Q) = diag(0, M_j(q_j), M_h, m_l) + J^T M_t J``.

``J = dx/dQ`` (A6, :mod:`vocaltract.physics.kinematics`) and ``M_t`` the tongue's consistent
FE mass (:mod:`vocaltract.physics.fem`). The jaw is one rigid body with mass ``m_j`` at its
centre of mass and ``I_G = I_j - m_j |r_G|^2`` about it, which reproduces (A1) exactly; the
hyoid (A2) has mass ``m_h`` and inertia ``I_h`` about its centre of mass, the larynx mass
``m_l`` moves vertically. ``M(Q) a`` without the matrix comes with the forces' pass
(:func:`vocaltract.physics.motion.mass_times`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vocaltract.physics import kinematics


@njit(cache=True)
def project_nodes(kern, w_m, w_k, jac, dofs, nd):
    """``J^T (w_m M_t + w_k K_t) J`` (ndof, ndof) with the node Jacobians ``J``.

    Runs over the sparse rows of the FE matrices and the <= 3 DOF of each node, so the
    cost is ~ nnz * 9 multiply-adds instead of dense products.
    """
    s = np.zeros((kern.ndof, kern.ndof))
    for r in range(2 * kern.n_nodes):
        i, c = r // 2, r % 2
        for e in range(kern.fe_ptr[r], kern.fe_ptr[r + 1]):
            col = kern.fe_col[e]
            j, cj = col // 2, col % 2
            a = w_m * kern.fe_m[e] + w_k * kern.fe_k[e]
            for k in range(nd[i]):
                wk = jac[i, c, k] * a
                if wk == 0.0:
                    continue
                for l in range(nd[j]):
                    s[dofs[i, k], dofs[j, l]] += wk * jac[j, cj, l]
    return s


@njit(cache=True)
def add_bone_inertia(kern, q, m, pos):
    """Add the bones' own inertia to ``m`` (ndof, ndof), DOF ``a`` at row and column
    ``pos[a]``: the jaw's (A1) as its centre of mass ``m_j J_G^T J_G`` plus ``I_G``, the
    hyoid's (A2) and the larynx mass."""
    j = kern.ij
    _, _, _, jg = kinematics.jaw_com(kern, q, np.zeros(kern.ndof))
    for a in range(2):
        for b in range(2):
            m[pos[j + a], pos[j + b]] += kern.m_jaw * (jg[0, a] * jg[0, b] + jg[1, a] * jg[1, b])
    m[pos[j + 1], pos[j + 1]] += kern.i_jaw_com
    h = kern.ih
    m[pos[h], pos[h]] += kern.m_hyoid
    m[pos[h + 1], pos[h + 1]] += kern.m_hyoid
    m[pos[h + 2], pos[h + 2]] += kern.i_hyoid
    m[pos[kern.il], pos[kern.il]] += kern.m_larynx


@njit(cache=True)
def mass_matrix(kern, q):
    """``M(Q)`` (ndof, ndof) of eq. (A5): ``J^T M_t J`` plus the bones' inertia."""
    n = kern.ndof
    _, _, _, jac, dofs, nd = kinematics.node_points(kern, q, np.zeros(n))
    m = project_nodes(kern, 1.0, 0.0, jac, dofs, nd)
    add_bone_inertia(kern, q, m, np.arange(n))
    return m
