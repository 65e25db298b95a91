"""The model's compiled data: the :class:`Kernel` of arrays that every compiled function reads.

Global configuration ``Q = [x_t, q_j, q_h, y_l]`` (paper Appendix), ``ndof = 2 n_free + 6``:
the free tongue node coordinates ``x_t`` (2 per free node, in node order; DOF ``0..ij-1``),
the jaw ``q_j = [x0, alpha_j]`` (DOF ``ij, ij + 1``), the hyoid ``q_h = [x_Gh, y_Gh, alpha_h]``
(DOF ``ih..ih + 2``) and the larynx height ``y_l`` (DOF ``il``); attached tongue nodes follow
their bone (:mod:`vocaltract.physics.kinematics`).

:func:`build_kernel` packs the geometry, the parameters (``config/model.yaml``) and the FE
matrices once into a :class:`Kernel` of arrays and floats (SI units), so that the compiled
physics (:mod:`~vocaltract.physics.kinematics`, :mod:`~vocaltract.physics.inertia`,
:mod:`~vocaltract.physics.motion`, :mod:`~vocaltract.physics.linearisation`) runs with no
Python objects on the hot path. The compiled functions receive it as one compiled object
(:func:`vocaltract.physics.compiled.compiled`: a structref over the same arrays), whose
dispatch costs one pointer instead of one typing per field.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from vocaltract.errors import ConfigError
from vocaltract.physics import bones, contact
from vocaltract.physics.compiled import Record, compiled
from vocaltract.physics.bones import HYOID, JAW, TONGUE


#: Up to this many FE rows (2 per node) the tongue's forces are dense products: on the
#: 2-core test machine (`vocaltract bench sim --profile`, part "FE"; products alone, 2026-12-21)
#: 1.2-1.5 us dense against 3.5-4.1 us sparse at 96 rows (6 x 8), 27 against 15-16 us at
#: 384 (12 x 16): the dense rows' SIMD pays while the matrix has fewer than ~9 times its
#: nonzeros
DENSE_FE_MAX_ROWS = 160

Kernel = namedtuple("Kernel", [
    # sizes and DOF indices
    "n_nodes", "n_free", "ndof", "n_fibres", "ij", "ih", "il",
    # tongue nodes: attachment code, DOF of x (free nodes), offset r (attached nodes)
    "node_body", "node_dof", "node_r",
    # FE matrices, dense, in compressed sparse rows on their common pattern and in 2 x 2
    # node blocks (node_blocks); which form the residual's products use (fe_dense: the
    # dense one, for few nodes; else the blocks)
    "x0", "stiffness", "mass", "gravity_load", "fe_rest_load", "beta", "fe_ptr", "fe_col",
    "fe_k", "fe_m", "fe_bptr", "fe_bcol", "fe_bk", "fe_bm", "fe_dense",
    # jaw: rest condyle, occlusal frame, articular surface, COM offset, mass, I about COM
    "c0", "e_occ", "n_occ", "a1", "a2", "r_com", "m_jaw", "i_jaw_com",
    # hyoid and larynx
    "g0", "m_hyoid", "i_hyoid", "x_larynx", "m_larynx", "gravity",
    # the hyoid held (an ablation): spring stiffnesses (3,) on q_h - [G0, 0], N/m, N/m, N m/rad
    "hyoid_hold",
    # fibres as chains of points (fibre i: points fib_ptr[i]:fib_ptr[i + 1]); one more point
    # after the last fibre, the jaw's centre of mass, shares their kinematics pass
    "fib_ptr", "pt_body", "pt_node", "pt_r", "node_pts", "node_pt_body",
    # muscle parameters per fibre
    "rho", "f_max", "k_p", "passive_width", "l_rest", "fv", "c", "mu", "tau", "b_visc",
    # palate segments
    "seg_a", "seg_b", "seg_n", "k_contact", "contact_width", "contact_cutoff", "contact_nodes",
    # the palate's candidate grid (contact.wall_grid): origin, cell size, cells along x and
    # y, each cell's segments in compressed rows, cells free of contact; all segments
    # (outside the grid)
    "grid_origin", "grid_cell", "grid_shape", "grid_ptr", "grid_seg", "grid_free", "grid_all",
])


def build_kernel(geometry, params, fe) -> Record:
    """Pack geometry, parameters and FE matrices into the compiled kernel's arrays: the
    :class:`Kernel`'s fields as one compiled object.

    Parameters
    ----------
    geometry : vocaltract.physics.geometry.Geometry
    params : dict
        Parsed ``config/model.yaml``.
    fe : vocaltract.physics.fem.TongueFE
    """
    nodes = np.asarray(geometry.nodes, float)
    n_nodes = len(nodes)
    node_body = np.zeros(n_nodes, np.int64)
    node_body[np.asarray(geometry.jaw_nodes, int)] = JAW
    node_body[np.asarray(geometry.hyoid_nodes, int)] = HYOID
    free = np.flatnonzero(node_body == TONGUE)
    node_dof = -np.ones(n_nodes, np.int64)
    node_dof[free] = 2 * np.arange(len(free))
    n_free = len(free)
    ij, ih = 2 * n_free, 2 * n_free + 2
    il = 2 * n_free + 5
    c0 = np.asarray(geometry.jaw_condyle, float)
    g0 = np.asarray(geometry.hyoid_com, float)
    node_r = np.zeros((n_nodes, 2))
    node_r[node_body == JAW] = nodes[node_body == JAW] - c0
    node_r[node_body == HYOID] = nodes[node_body == HYOID] - g0

    theta = float(geometry.jaw_theta)
    r_com = np.asarray(geometry.jaw_com, float) - c0
    m_jaw = float(params["jaw"]["mass_kg"])
    i_com = float(params["jaw"]["inertia_about_condyle_kg_m2"]) - m_jaw * r_com @ r_com
    if i_com <= 0.0:
        raise ConfigError(
            f"jaw centre of mass is {1e2 * np.linalg.norm(r_com):.2f} cm from the condyle: "
            f"with m = {m_jaw} kg the inertia about the condyle, "
            f"{params['jaw']['inertia_about_condyle_kg_m2']} kg m^2, leaves a negative "
            "inertia about the centre of mass")

    pts_body, pts_node, pts_r, ptr = [], [], [], [0]
    for fibre in geometry.fibres:
        for att in fibre.points:
            code = bones.BODY_CODES[att.body]
            pts_body.append(code)
            if code == TONGUE:
                pts_node.append(int(att.node))
                pts_r.append((0.0, 0.0))
            else:
                p = np.asarray(att.point, float)
                pts_node.append(-1)
                ref = {JAW: c0, HYOID: g0}.get(code, np.zeros(2))
                pts_r.append(tuple(p - ref))
        ptr.append(len(pts_body))
    pts_body.append(JAW)                  # after the fibres: the jaw's centre of mass
    pts_node.append(-1)
    pts_r.append(tuple(r_com))

    mp = params["muscle"]
    fvp = mp["force_velocity"]
    fv = np.array([[fvp["fast" if fast else "slow"][k] for k in ("f1", "f2", "f3", "f4", "f5")]
                   for fast in geometry.fibre_fast])
    fe_ptr, fe_col, fe_k, fe_m = sparse_rows(fe.stiffness, fe.mass)
    fe_bptr, fe_bcol, fe_bk, fe_bm = node_blocks(fe.stiffness, fe.mass)
    wall, seg_n = extended_wall(np.asarray(geometry.palate, float),
                                np.asarray(geometry.palate_normals, float),
                                float(params["contact"]["wall_extension_m"]))
    cutoff = float(params["contact"]["cutoff_m"])
    grid_origin, grid_shape, grid_ptr, grid_seg, grid_free = contact.wall_grid(
        wall[:-1], wall[1:], seg_n, cutoff)
    return compiled(Kernel(
        n_nodes=n_nodes, n_free=n_free, ndof=2 * n_free + 6, n_fibres=len(geometry.fibres),
        ij=ij, ih=ih, il=il,
        node_body=node_body, node_dof=node_dof, node_r=node_r,
        x0=nodes.ravel().copy(), stiffness=fe.stiffness, mass=fe.mass,
        gravity_load=fe.gravity_load, fe_rest_load=fe.gravity_load + fe.stiffness @ nodes.ravel(),
        beta=float(params["tongue"]["rayleigh_beta_s"]),
        fe_ptr=fe_ptr, fe_col=fe_col, fe_k=fe_k, fe_m=fe_m,
        fe_bptr=fe_bptr, fe_bcol=fe_bcol, fe_bk=fe_bk, fe_bm=fe_bm,
        fe_dense=2 * n_nodes <= DENSE_FE_MAX_ROWS,
        c0=c0, e_occ=np.array([np.cos(theta), np.sin(theta)]),
        n_occ=np.array([-np.sin(theta), np.cos(theta)]),
        a1=float(geometry.jaw_a1), a2=float(geometry.jaw_a2), r_com=r_com, m_jaw=m_jaw,
        i_jaw_com=i_com,
        g0=g0, m_hyoid=float(params["hyoid"]["mass_kg"]),
        i_hyoid=float(params["hyoid"]["inertia_about_com_kg_m2"]),
        # hold_stiffness_*: a spring pulling q_h to its rest pose that only an ablation sets
        # (not in config/model.yaml: 0, the paper's free hyoid)
        hyoid_hold=np.array([float(params["hyoid"].get("hold_stiffness_n_per_m", 0.0))] * 2
                            + [float(params["hyoid"].get("hold_stiffness_n_m_per_rad", 0.0))]),
        x_larynx=float(geometry.larynx[0]), m_larynx=float(params["larynx"]["mass_kg"]),
        gravity=float(params["gravity_m_per_s2"]),
        fib_ptr=np.asarray(ptr, np.int64), pt_body=np.asarray(pts_body, np.int64),
        pt_node=np.asarray(pts_node, np.int64), pt_r=np.asarray(pts_r, float).reshape(-1, 2),
        node_pts=np.arange(n_nodes, dtype=np.int64),
        node_pt_body=np.full(n_nodes, TONGUE, np.int64),
        rho=np.asarray(geometry.fibre_rho, float), f_max=np.asarray(geometry.fibre_f_max, float),
        # passive_tension_scale: a factor on Table I's K_p that only an ablation sets (0:
        # passive tension off; not in config/model.yaml, where the paper's K_p stands)
        k_p=float(mp.get("passive_tension_scale", 1.0))
        * np.asarray(geometry.fibre_k_p, float),
        passive_width=float(mp["passive_rounding_m"]),
        l_rest=np.asarray(geometry.fibre_rest_length, float), fv=fv,
        c=float(mp["c_per_m"]), mu=float(mp["mu_s"]), tau=float(mp["force_filter_tau_s"]),
        b_visc=float(mp["viscosity_time_s"]) * float(mp["c_per_m"])
        * np.asarray(geometry.fibre_rho, float),
        seg_a=wall[:-1].copy(), seg_b=wall[1:].copy(), seg_n=seg_n,
        k_contact=float(params["contact"]["stiffness_n_per_m"]),
        contact_width=float(params["contact"]["rounding_m"]),
        contact_nodes=boundary_nodes(geometry.rows, geometry.cols),
        contact_cutoff=cutoff,
        grid_origin=grid_origin, grid_cell=contact.GRID_CELL_M, grid_shape=grid_shape,
        grid_ptr=grid_ptr, grid_seg=grid_seg, grid_free=grid_free,
        grid_all=np.arange(len(seg_n), dtype=np.int64),
    ))


def sparse_rows(stiffness: np.ndarray, mass: np.ndarray):
    """``K_t`` and ``M_t`` (2N, 2N) in compressed sparse rows on their common pattern.

    Returns ``ptr`` (2N + 1,), ``col`` (nnz,) and the values of ``K_t`` and ``M_t`` (nnz,):
    row ``r`` holds columns ``col[ptr[r]:ptr[r + 1]]``. A Q4 node couples to its <= 8
    neighbours only, so ``nnz <= 18 * 2N`` whatever the mesh size.
    """
    rows, cols = np.nonzero((stiffness != 0.0) | (mass != 0.0))
    ptr = np.searchsorted(rows, np.arange(stiffness.shape[0] + 1)).astype(np.int64)
    return ptr, cols.astype(np.int64), stiffness[rows, cols].copy(), mass[rows, cols].copy()


def node_blocks(stiffness: np.ndarray, mass: np.ndarray):
    """``K_t`` and ``M_t`` (2N, 2N) as 2 x 2 blocks of node pairs that couple: ``ptr``
    (N + 1,), ``col`` (blocks,) and the blocks of ``K_t`` and ``M_t`` (blocks, 2, 2); node
    ``i``'s blocks are ``ptr[i]:ptr[i + 1]``, block ``e`` couples node ``i`` to node
    ``col[e]``. A product then loads one index per four entries, and the two coordinates'
    partial sums run side by side."""
    n = stiffness.shape[0] // 2
    coupled = ((stiffness != 0.0) | (mass != 0.0)).reshape(n, 2, n, 2).any(axis=(1, 3))
    rows, cols = np.nonzero(coupled)
    ptr = np.searchsorted(rows, np.arange(n + 1)).astype(np.int64)

    def blocks(a):
        return np.ascontiguousarray(a.reshape(n, 2, n, 2).transpose(0, 2, 1, 3)[rows, cols])
    return ptr, cols.astype(np.int64), blocks(stiffness), blocks(mass)


def boundary_nodes(rows: int, cols: int) -> np.ndarray:
    """Indices of the mesh's boundary nodes (row-major), the only ones that can touch the
    wall first: an interior node cannot cross the wall before the boundary around it."""
    grid = np.arange(rows * cols).reshape(rows, cols)
    edge = np.zeros((rows, cols), bool)
    edge[[0, -1], :] = True
    edge[:, [0, -1]] = True
    return grid[edge].astype(np.int64)


def extended_wall(wall: np.ndarray, normals: np.ndarray, length: float):
    """The contact wall: the traced outline (n, 2) extended at both ends by ``length`` (m).

    The traced palate/pharynx outline stops at the lowest pharynx line and at the upper
    incisor; a node sliding past an end would see its contact force vanish abruptly. The
    wall is continued straight down from the lowest pharynx point (the posterior pharyngeal
    wall runs down along the cervical spine) and along the last segment in front of the
    incisor (the incisor's lingual face). Returns the vertices (n + 2, 2) and the segment
    normals (n + 1, 2), oriented like their neighbours (into the vocal tract).
    """
    down = wall[0] + np.array([0.0, -length])
    front_dir = (wall[-1] - wall[-2]) / np.linalg.norm(wall[-1] - wall[-2])
    ahead = wall[-1] + length * front_dir

    def normal(a, b, like):
        d = (b - a) / np.linalg.norm(b - a)
        n = np.array([-d[1], d[0]])
        return n if n @ like > 0 else -n
    vertices = np.vstack([down, wall, ahead])
    seg_n = np.vstack([normal(down, wall[0], normals[0]), normals,
                       normal(wall[-1], ahead, normals[-1])])
    return vertices, seg_n


def rest_configuration(kern: Kernel, geometry) -> np.ndarray:
    """``Q`` (ndof,) of the rest geometry: free nodes at rest, bones at their rest poses."""
    q = np.zeros(kern.ndof)
    free = kern.node_body == TONGUE
    q[:kern.ij] = np.asarray(geometry.nodes, float)[free].ravel()
    q[kern.ih:kern.ih + 2] = kern.g0
    q[kern.il] = float(geometry.larynx[1])
    return q
