"""Plane-strain linear finite elements of the tongue (paper Sec. I A and Appendix).

The tongue is a linear, isotropic, elastic continuum in plane strain (Appendix eqs. A3-A4),
discretised with bilinear 4-node quadrilaterals (Q4) integrated with 2 x 2 Gauss points
(standard FE technique, Schwarz 1984). After discretisation

    T_t = 1/2 xdot^T M_t xdot,     V_t = 1/2 (x - x0)^T K_t (x - x0) - f_g^T x,

with constant consistent mass ``M_t``, stiffness ``K_t`` and gravity load ``f_g``
(Appendix, text after eq. A4). Degrees of freedom are ordered node by node:
``[x_0, y_0, x_1, y_1, ...]`` (metres).

Linear FE under rotation: the small-strain measure (A3) is not invariant under finite rigid
rotations. A rigid rotation by ``phi`` gives the uniform strain
``eps_xx = eps_yy = cos(phi) - 1, gamma_xy = 0``, hence a uniform hydrostatic stress and
elastic energy ``A * w * E (1 - cos phi)^2 / ((1 + nu)(1 - 2 nu))`` (second order in phi).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_GAUSS = np.array([-1.0, 1.0]) / np.sqrt(3.0)
# Corner signs of the reference square, CCW: (-1,-1), (1,-1), (1,1), (-1,1).
_XI = np.array([-1.0, 1.0, 1.0, -1.0])
_ETA = np.array([-1.0, -1.0, 1.0, 1.0])


@dataclass(frozen=True)
class TongueFE:
    """Constant FE matrices of the tongue.

    Attributes
    ----------
    stiffness : (2N, 2N) float, N/m
        ``K_t``.
    mass : (2N, 2N) float, kg
        Consistent mass ``M_t``.
    gravity_load : (2N,) float, N
        ``f_g``: nodal weight distribution (``-g`` along y).
    area : float, m^2
        Mesh area.
    """

    stiffness: np.ndarray
    mass: np.ndarray
    gravity_load: np.ndarray
    area: float


def elasticity_matrix(youngs_modulus: float, poisson_ratio: float) -> np.ndarray:
    """Plane-strain Hooke matrix of eq. (A4), (3, 3), Pa."""
    e, nu = youngs_modulus, poisson_ratio
    scale = e / ((1.0 + nu) * (1.0 - 2.0 * nu))
    return scale * np.array([[1.0 - nu, nu, 0.0],
                             [nu, 1.0 - nu, 0.0],
                             [0.0, 0.0, (1.0 - 2.0 * nu) / 2.0]])


def _shape(xi: float, eta: float) -> tuple[np.ndarray, np.ndarray]:
    """Q4 shape functions (4,) and their reference derivatives (2, 4)."""
    n = 0.25 * (1.0 + _XI * xi) * (1.0 + _ETA * eta)
    dn = 0.25 * np.vstack([_XI * (1.0 + _ETA * eta), _ETA * (1.0 + _XI * xi)])
    return n, dn


def element_matrices(corners: np.ndarray, d_matrix: np.ndarray, width: float,
                     density: float, gravity: float):
    """Stiffness (8, 8), consistent mass (8, 8), gravity load (8,) and area of one Q4.

    Parameters
    ----------
    corners : (4, 2) float, m
        Corner positions, counter-clockwise.
    d_matrix : (3, 3) float, Pa
        Plane-strain elasticity matrix (eq. A4).
    width : float, m
        Plane-strain (transverse) thickness.
    density : float, kg/m^3
    gravity : float, m/s^2
    """
    k = np.zeros((8, 8))
    m = np.zeros((8, 8))
    f = np.zeros(8)
    area = 0.0
    for xi in _GAUSS:
        for eta in _GAUSS:
            n, dn = _shape(xi, eta)
            jac = dn @ corners                      # (2, 2): d(x, y)/d(xi, eta)
            det = np.linalg.det(jac)
            if det <= 0.0:
                raise ValueError(f"inverted or degenerate element: det J = {det:.3e} m^2")
            dxy = np.linalg.solve(jac, dn)          # (2, 4): dN/dx, dN/dy
            b = np.zeros((3, 8))                    # strain-displacement matrix, eq. (A3)
            b[0, 0::2] = dxy[0]
            b[1, 1::2] = dxy[1]
            b[2, 0::2] = dxy[1]
            b[2, 1::2] = dxy[0]
            nn = np.zeros((2, 8))
            nn[0, 0::2] = n
            nn[1, 1::2] = n
            k += width * det * (b.T @ d_matrix @ b)
            m += density * width * det * (nn.T @ nn)
            f += density * width * det * gravity * (-nn[1])
            area += det
    return k, m, f, area


def assemble(nodes: np.ndarray, elements: np.ndarray, youngs_modulus: float,
             poisson_ratio: float, width: float, density: float, gravity: float) -> TongueFE:
    """Assemble ``K_t``, ``M_t`` and ``f_g`` over the mesh (done once).

    Parameters
    ----------
    nodes : (N, 2) float, m
        Rest (undeformed) node positions ``x0``.
    elements : (E, 4) int
        Counter-clockwise corner node indices of each quadrilateral.
    youngs_modulus : float, Pa
    poisson_ratio : float
    width : float, m
    density : float, kg/m^3
    gravity : float, m/s^2
    """
    n_dof = 2 * len(nodes)
    d_matrix = elasticity_matrix(youngs_modulus, poisson_ratio)
    k_t = np.zeros((n_dof, n_dof))
    m_t = np.zeros((n_dof, n_dof))
    f_g = np.zeros(n_dof)
    area = 0.0
    for quad in elements:
        ke, me, fe, ae = element_matrices(nodes[quad], d_matrix, width, density, gravity)
        dofs = np.stack([2 * quad, 2 * quad + 1], axis=1).ravel()
        k_t[np.ix_(dofs, dofs)] += ke
        m_t[np.ix_(dofs, dofs)] += me
        f_g[dofs] += fe
        area += ae
    return TongueFE(stiffness=k_t, mass=m_t, gravity_load=f_g, area=area)
