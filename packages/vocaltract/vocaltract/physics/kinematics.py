"""Kinematics of the whole configuration: point positions, their Jacobians ``J = dx/dQ``
(paper Appendix, A6) and the fibre lengths (Sec. I D).

Attached tongue nodes follow their bone, ``x = [x_t, x_j(q_j), x_h(q_h)]``; every point (a
tongue node, a fibre point, the jaw's centre of mass) gets its position, velocity ``J Qdot``,
velocity-product acceleration ``Jdot Qdot`` and Jacobian on its <= 3 DOF from
:func:`vocaltract.physics.bones.points_state`. A macro-fibre is a chain of points: its length
``l = sum_k |p_k+1 - p_k|`` (m), its lengthening rate ``ldot`` (m/s) and ``J_l = dl/dQ``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vocaltract.physics import bones
from vocaltract.physics.bones import JAW


@njit(cache=True)
def add_jt(gen, jac, dofs, nd, p, fx, fy):
    """``gen[dofs] += J^T f`` for one point force ``(fx, fy)`` on point ``p`` of
    :func:`bones.points_state`'s ``jac``, ``dofs``, ``nd`` (indexed whole, not through
    per-point views: a view in a hot loop costs reference counting)."""
    for k in range(nd[p]):
        gen[dofs[p, k]] += jac[p, 0, k] * fx + jac[p, 1, k] * fy


@njit(cache=True)
def node_points(kern, q, qd):
    """:func:`bones.points_state` of every tongue node (row-major)."""
    return bones.points_state(kern, kern.node_pt_body, kern.node_pts, kern.node_r, q, qd)


@njit(cache=True)
def node_states(kern, q, qd):
    """Node positions (N, 2), velocities (N, 2) and ``Jdot Qdot`` accelerations (N, 2)."""
    p, v, b, _, _, _ = node_points(kern, q, qd)
    return p, v, b


@njit(cache=True)
def fibre_points(kern, q, qd):
    """:func:`bones.points_state` of every fibre point and, last, the jaw's centre of mass."""
    return bones.points_state(kern, kern.pt_body, kern.pt_node, kern.pt_r, q, qd)


@njit(cache=True)
def segment_sums(kern, p, v):
    """Fibre lengths ``l`` (m) and rates ``ldot`` (m/s) from point positions and velocities."""
    m = kern.n_fibres
    length = np.zeros(m)
    rate = np.zeros(m)
    for i in range(m):
        for k in range(kern.fib_ptr[i], kern.fib_ptr[i + 1] - 1):
            dx, dy = p[k + 1, 0] - p[k, 0], p[k + 1, 1] - p[k, 1]
            seg = np.sqrt(dx * dx + dy * dy)
            length[i] += seg
            rate[i] += (dx * (v[k + 1, 0] - v[k, 0]) + dy * (v[k + 1, 1] - v[k, 1])) / seg
    return length, rate


@njit(cache=True)
def fibre_kinematics(kern, q, qd):
    """Fibre lengths ``l`` (m) and lengthening rates ``ldot`` (m/s), (n_fibres,) each."""
    p, v, _, _, _, _ = fibre_points(kern, q, qd)
    return segment_sums(kern, p, v)


@njit(cache=True)
def fibre_jacobian(kern, q):
    """``J_l = dl/dQ`` (n_fibres, ndof), 1 or m/rad."""
    p, _, _, jac, dofs, nd = fibre_points(kern, q, np.zeros(kern.ndof))
    jl = np.zeros((kern.n_fibres, kern.ndof))
    for i in range(kern.n_fibres):
        for k in range(kern.fib_ptr[i], kern.fib_ptr[i + 1] - 1):
            dx, dy = p[k + 1, 0] - p[k, 0], p[k + 1, 1] - p[k, 1]
            seg = np.sqrt(dx * dx + dy * dy)
            add_jt(jl[i], jac, dofs, nd, k + 1, dx / seg, dy / seg)
            add_jt(jl[i], jac, dofs, nd, k, -dx / seg, -dy / seg)
    return jl


@njit(cache=True)
def jaw_com(kern, q, qd):
    """Jaw centre-of-mass position (2,), velocity, ``Jdot qdot`` and Jacobian (2, 2)."""
    p, v, b, jac, _, _ = bones.points_state(kern, np.array([JAW]), np.zeros(1, np.int64),
                                      kern.r_com.reshape(1, 2), q, qd)
    return p[0], v[0], b[0], jac[0, :, :2]


@njit(cache=True)
def jaw_point(kern, q, offset):
    """Position (2,) m of the jaw point whose rest offset from the rest condyle is ``offset``."""
    p, _, _, _, _, _ = bones.points_state(kern, np.array([JAW]), np.zeros(1, np.int64),
                                          offset.reshape(1, 2), q, np.zeros(kern.ndof))
    return p[0].copy()
