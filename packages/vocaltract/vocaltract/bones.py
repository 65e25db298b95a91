"""Kinematics of the bony structures: jaw, hyoid bone and larynx (paper Sec. I B, Appendix).

Generalised coordinates of the bones (a slice of the global ``Q``, Appendix):

- jaw ``q_j = [x0, alpha_j]``: ``x0`` (m) is the condyle abscissa along the articular
  surface, ``alpha_j`` (rad) the jaw rotation from its rest orientation (counter-clockwise
  positive in the model frame, x anterior and y up: jaw opening is ``alpha_j < 0``).
  The articular surface is ``t = a1 s^3 + a2 s^2`` (Sec. I B) in a skull-fixed frame whose
  origin is the rest condyle ``c0`` and whose s axis is the occlusal plane direction
  ``e = (cos theta, sin theta)``; ``n = (-sin theta, cos theta)``. Hence the condyle is at
  ``c(x0) = c0 + x0 e + (a1 x0^3 + a2 x0^2) n`` and a jaw-fixed point with rest position
  ``c0 + r`` is at ``c(x0) + R(alpha_j) r``. The kinetic energy of this parametrisation is
  the matrix (A1): ``m_j |c'|^2 = m_j (1 + y'(x0)^2)``, coupling ``m_j c' . R(alpha_j +
  pi/2) r_G`` and ``I_j`` about the condyle.
- hyoid ``q_h = [x_Gh, y_Gh, alpha_h]``: centre of mass (m) and rotation from rest (rad);
  a hyoid-fixed point with rest position ``G0 + r`` is at ``x_Gh + R(alpha_h) r`` (A2).
- larynx ``y_l`` (m): a point mass moving vertically only; its x is constant.

Every point function returns the point position, its velocity, its Jacobian with respect to
the body's coordinates (2, k) and the velocity-product acceleration ``Jdot qdot`` (2,),
which gives the velocity-dependent term ``C(Q, Qdot) Qdot`` of eq. (A7).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Body codes used in the compiled kernel.
TONGUE, JAW, HYOID, LARYNX, FIXED = 0, 1, 2, 3, 4
BODY_CODES = {"tongue": TONGUE, "jaw": JAW, "hyoid": HYOID, "larynx": LARYNX,
              "skull": FIXED, "sternum": FIXED}


@njit(cache=True)
def condyle(x0, c0, e, n, a1, a2):
    """Condyle centre on the articular surface and its first two x0-derivatives, m."""
    t = a1 * x0 ** 3 + a2 * x0 ** 2
    dt = 3.0 * a1 * x0 ** 2 + 2.0 * a2 * x0
    ddt = 6.0 * a1 * x0 + 2.0 * a2
    c = c0 + x0 * e + t * n
    dc = e + dt * n
    ddc = ddt * n
    return c, dc, ddc


@njit(cache=True)
def rotate(alpha, r):
    """``R(alpha) r`` for a (2,) vector."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array([ca * r[0] - sa * r[1], sa * r[0] + ca * r[1]])


@njit(cache=True)
def jaw_point(q, qd, r, c0, e, n, a1, a2):
    """Jaw-fixed point with rest offset ``r`` from the rest condyle.

    Returns position (2,), velocity (2,), Jacobian d p / d[x0, alpha_j] (2, 2) and
    ``Jdot qdot`` (2,).
    """
    c, dc, ddc = condyle(q[0], c0, e, n, a1, a2)
    rr = rotate(q[1], r)
    perp = np.array([-rr[1], rr[0]])
    jac = np.empty((2, 2))
    jac[:, 0] = dc
    jac[:, 1] = perp
    p = c + rr
    v = dc * qd[0] + perp * qd[1]
    bias = ddc * qd[0] ** 2 - rr * qd[1] ** 2
    return p, v, jac, bias


@njit(cache=True)
def hyoid_point(q, qd, r, g0):
    """Hyoid-fixed point with rest offset ``r`` from the rest centre of mass ``g0``.

    Returns position (2,), velocity (2,), Jacobian d p / d[x, y, alpha_h] (2, 3) and
    ``Jdot qdot`` (2,).
    """
    rr = rotate(q[2], r)
    perp = np.array([-rr[1], rr[0]])
    jac = np.zeros((2, 3))
    jac[0, 0] = 1.0
    jac[1, 1] = 1.0
    jac[:, 2] = perp
    p = np.array([q[0], q[1]]) + rr
    v = np.array([qd[0], qd[1]]) + perp * qd[2]
    bias = -rr * qd[2] ** 2
    return p, v, jac, bias


def jaw_mass_matrix(q: np.ndarray, r_com: np.ndarray, mass: float, inertia_condyle: float,
                    c0, e, n, a1, a2) -> np.ndarray:
    """Jaw inertia matrix, eq. (A1), (2, 2) in [kg, kg m, kg m^2].

    ``M_j = [[m |c'|^2, m c' . R(alpha + pi/2) r_G], [., I_j]]`` with ``c' = e + y'(x0) n``,
    so that ``|c'|^2 = 1 + y'(x0)^2``; ``I_j`` is about the condyle. Used by the tests as an
    independent statement of (A1); the kernel builds the same matrix from point masses.
    """
    _, dc, _ = condyle(q[0], np.zeros(2), e, n, a1, a2)
    rr = rotate(q[1], r_com)
    perp = np.array([-rr[1], rr[0]])
    return np.array([[mass * dc @ dc, mass * dc @ perp],
                     [mass * dc @ perp, inertia_condyle]])
