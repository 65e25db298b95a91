"""The linearised generalised forces of eq. (A7): ``w_m M + w_d D + w_k K`` and its pattern.

``D`` and ``K`` are the damping and stiffness of the generalised forces of
:mod:`vocaltract.physics.motion`; with ``w = (1, gamma, gamma^2)`` the sum is the Newton
matrix of the BDF residual (:mod:`vocaltract.physics.integrate`), with ``w = (0, 0, 1)``
the stiffness of the static equilibrium (the inversion). :func:`newton_pattern` gives its
structural couplings, from which :mod:`vocaltract.physics.envelope` sizes the factor.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vocaltract.physics import contact, inertia, kinematics, muscles
from vocaltract.physics.kernel import Kernel


def newton_pattern(kern: Kernel) -> list[np.ndarray]:
    """The structural couplings of :func:`newton_matrix`: sets of DOF (ndof,) that couple
    pairwise. Tongue FE (the DOF of every pair of nodes sharing an element), each fibre
    (the DOF its points move with: ``J_l^T J_l`` and the segments' geometric stiffness),
    the bones' inertia; contact acts within a node's DOF."""
    zero = np.zeros(kern.ndof)
    _, _, _, _, ndofs, nnd = kinematics.node_points(kern, zero, zero)
    _, _, _, _, pdofs, pnd = kinematics.fibre_points(kern, zero, zero)
    node_dofs = [ndofs[i, :nnd[i]] for i in range(kern.n_nodes)]
    rows = np.repeat(np.arange(2 * kern.n_nodes), np.diff(kern.fe_ptr))
    pairs = np.unique(np.stack([rows // 2, kern.fe_col // 2], axis=1), axis=0)
    cliques = [np.concatenate([node_dofs[a], node_dofs[b]]) for a, b in pairs]
    for i in range(kern.n_fibres):
        pts = range(kern.fib_ptr[i], kern.fib_ptr[i + 1])
        cliques.append(np.concatenate([pdofs[k, :pnd[k]] for k in pts]))
    cliques += [np.arange(kern.ij, kern.ij + 2), np.arange(kern.ih, kern.ih + 3),
                np.array([kern.il])]
    return cliques


def column_order(kern: Kernel, cols: int) -> np.ndarray:
    """The unknowns ``Q`` renumbered mesh column by mesh column (new position -> DOF): the
    free nodes' coordinates ordered by the node's column ``node % cols``, then its row,
    the bones' DOF last. On a mesh with fewer rows than columns, couplings then reach
    ~2 rows instead of ~2 columns back, a narrower envelope (:mod:`envelope`)."""
    free = np.flatnonzero(kern.node_dof >= 0)
    free = free[np.lexsort((free // cols, free % cols))]
    dofs = kern.node_dof[free]
    return np.concatenate([np.stack([dofs, dofs + 1], axis=1).ravel(),
                           np.arange(kern.ij, kern.ndof)]).astype(np.int64)


@njit(cache=True)
def _scatter_rank(s, jac_rows, dofs, nd, weight):
    """``s += weight * J^T J`` for a (r, nd) block of Jacobian rows on DOF ``dofs``."""
    for a in range(nd):
        for b in range(nd):
            acc = 0.0
            for r in range(jac_rows.shape[0]):
                acc += jac_rows[r, a] * jac_rows[r, b]
            s[dofs[a], dofs[b]] += weight * acc


@njit(cache=True)
def renumbered(dofs, pos):
    """``pos[dofs]`` for an integer array of DOF indices (any shape)."""
    out = np.empty_like(dofs)
    for i in range(dofs.size):
        out.flat[i] = pos[dofs.flat[i]]
    return out


@njit(cache=True)
def newton_matrix(kern, q, qd, force_state, gamma, pos):
    """Approximate Jacobian ``dR/dV`` of the BDF residual: ``M + gamma D + gamma^2 K``,
    DOF ``a`` in row and column ``pos[a]`` (``np.arange(ndof)``: the natural numbering; an
    envelope's numbering, :func:`vocaltract.physics.envelope.envelope`, assembles the
    renumbered matrix directly).

    ``D`` and ``K`` are the damping and stiffness of the generalised forces: tongue FE
    (``J^T (beta K_t) J``, ``J^T K_t J``), fibre tensions (``J_l^T (df/dldot) J_l``,
    ``J_l^T (df/dl) J_l`` and the geometric stiffness ``f (I - u u^T) / L`` of every segment),
    palate contact (``phi'(delta) n n^T``) and the hyoid's holding spring (``diag(k)`` on
    ``q_h``, exact). Terms of second order in the bones' rotations and the derivative of
    ``M(Q)`` are left out: Newton's iteration converges with this matrix (and rank-one
    updates of it), it only needs to be close.
    """
    return linearised_matrix(kern, q, qd, force_state, 1.0, gamma, gamma * gamma, True, pos)


@njit(cache=True)
def linearised_matrix(kern, q, qd, force_state, w_m, w_d, w_k, with_contact, pos):
    """``w_m M + w_d D + w_k K`` (ndof, ndof), the terms of :func:`newton_matrix` (which
    says what is left out), DOF ``a`` at row and column ``pos[a]``; ``w_m`` is 0 or 1,
    palate contact only ``with_contact``.

    The terms left out belong to the bones' columns (the rotation of their point
    Jacobians) and to the contact of a node whose nearest wall point is a vertex of the
    wall: without contact, ``K`` and ``D`` are exact on the free tongue nodes' columns.
    """
    n, m = kern.ndof, kern.n_fibres
    x, v, _, jac, dofs, nd = kinematics.node_points(kern, q, qd)
    dofs = renumbered(dofs, pos)
    s = inertia.project_nodes(kern, w_m, w_d * kern.beta + w_k, jac, dofs, nd)
    if w_m != 0.0:
        inertia.add_bone_inertia(kern, q, s, pos)
    for c in range(3):
        s[pos[kern.ih + c], pos[kern.ih + c]] += w_k * kern.hyoid_hold[c]
    # palate contact
    row = np.zeros((1, 3))
    if with_contact:
        for i in kern.contact_nodes:
            _, _, _, slope, gx, gy = contact.kernel_contact(kern, x[i, 0], x[i, 1])
            if slope > 0.0:
                for k in range(nd[i]):
                    row[0, k] = gx * jac[i, 0, k] + gy * jac[i, 1, k]
                _scatter_rank(s, row, dofs[i], nd[i], w_k * slope)
    # fibres
    pp, pv, _, pj, pd, pn = kinematics.fibre_points(kern, q, qd)
    pd = renumbered(pd, pos)                   # jl below is indexed by position too
    length, rate = kinematics.segment_sums(kern, pp, pv)
    vel = rate / kern.l_rest
    fv = kern.fv
    arg = fv[:, 0] + fv[:, 1] * np.arctan(fv[:, 2] + fv[:, 3] * vel) + fv[:, 4] * vel
    z = arg / muscles.FV_ROUNDING
    sigm = 1.0 / (1.0 + np.exp(-z))
    dfv = sigm * (fv[:, 1] * fv[:, 3] / (1.0 + (fv[:, 2] + fv[:, 3] * vel) ** 2) + fv[:, 4])
    force = np.maximum(force_state, 0.0)
    tension = muscles.fibre_tension(force_state, length, rate, kern.l_rest, kern.fv, kern.k_p,
                                    kern.passive_width)
    jl = np.zeros(n)
    nz = np.zeros(n, np.int64)
    local = np.zeros((2, 6))
    ldofs = np.zeros(6, np.int64)
    wrow = np.zeros((1, 6))
    for i in range(m):
        jl[:] = 0.0
        for k in range(kern.fib_ptr[i], kern.fib_ptr[i + 1] - 1):
            dx, dy = pp[k + 1, 0] - pp[k, 0], pp[k + 1, 1] - pp[k, 1]
            seg = np.sqrt(dx * dx + dy * dy)
            ux, uy = dx / seg, dy / seg
            kinematics.add_jt(jl, pj, pd, pn, k + 1, ux, uy)
            kinematics.add_jt(jl, pj, pd, pn, k, -ux, -uy)
            # geometric stiffness f (I - u u^T) / L on the relative displacement
            if tension[i] > 0.0:
                cnt = 0
                for side in range(2):
                    kk = k + side
                    sign = 1.0 if side == 1 else -1.0
                    for a in range(pn[kk]):
                        local[0, cnt] = sign * pj[kk, 0, a]
                        local[1, cnt] = sign * pj[kk, 1, a]
                        ldofs[cnt] = pd[kk, a]
                        cnt += 1
                # project on the segment's normal: (I - u u^T) = w w^T with w = (-uy, ux)
                for a in range(cnt):
                    wrow[0, a] = -uy * local[0, a] + ux * local[1, a]
                _scatter_rank(s, wrow[:, :cnt], ldofs, cnt, w_k * tension[i] / seg)
        dl = muscles.passive_stiffness(length[i], kern.l_rest[i], kern.k_p[i],
                                       kern.passive_width)
        weight = w_d * (force[i] * dfv[i] / kern.l_rest[i] + kern.b_visc[i]) + w_k * dl
        # weight J_l^T J_l of this fibre, on the few DOF its points move with
        cnt = 0
        for a in range(n):
            if jl[a] != 0.0:
                nz[cnt] = a
                cnt += 1
        for a in range(cnt):
            wa = weight * jl[nz[a]]
            for b in range(cnt):
                s[nz[a], nz[b]] += wa * jl[nz[b]]
    return s
