"""The coupled equations of motion (paper Appendix, eqs. A5-A7), compiled.

Global configuration ``Q = [x_t, q_j, q_h, y_l]`` (Appendix): the free tongue node
coordinates ``x_t`` (2 per free node, in node order), the jaw ``q_j = [x0, alpha_j]``, the
hyoid ``q_h = [x_Gh, y_Gh, alpha_h]`` and the larynx height ``y_l``; attached tongue nodes
follow their bone, ``x = [x_t, x_j(q_j), x_h(q_h)]``. With ``J = dx/dQ`` (A6),

    M(Q) = diag(0, M_j(q_j), M_h, m_l) + J^T M_t J                         (A5)
    M(Q) Qddot + C(Q, Qdot) Qdot = G(Q) - J_l(Q)^T f_m + J^T f_c            (A7)

where ``C Qdot = J^T M_t (Jdot Qdot) + m_j J_G^T (J_G-dot q_j-dot)`` (the Christoffel
form of A7 for a kinetic energy made of point masses and rigid bodies), ``G = -dV/dQ``
holds gravity, tongue elasticity and its Rayleigh damping (and, in an ablation only, a spring
holding the hyoid at its rest pose: ``hyoid.hold_stiffness_*``, not in the paper, whose hyoid
is free; see :func:`hyoid_hold_forces`), ``J_l = dl/dQ`` maps fibre
tensions ``f_m`` (pulling, so they enter with a minus sign) and ``f_c`` are the palate
contact forces. ``f_m`` is the muscle of :mod:`vocaltract.physics.muscles` plus, in parallel, the
fibre viscosity ``b ldot`` (``b = eta c rho``, ``muscle.viscosity_time_s``): not in the paper,
the smallest damping that keeps the delayed reflex loop of eq. (1) from self-exciting (see
:mod:`vocaltract.physics.muscles` and ``config/model.yaml``). The jaw is one rigid body with mass
``m_j`` at its centre of mass and ``I_G = I_j - m_j |r_G|^2`` about it, which reproduces (A1)
exactly.

Everything here is pure numba on a :class:`Kernel` of arrays built once by
:func:`build_kernel`; no Python objects on the hot path.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from vocaltract.physics import bones, contact, muscles
from vocaltract.physics.bones import HYOID, JAW, TONGUE
from vocaltract.errors import ConfigError

Kernel = namedtuple("Kernel", [
    # sizes and DOF indices
    "n_nodes", "n_free", "ndof", "n_fibres", "ij", "ih", "il",
    # tongue nodes: attachment code, DOF of x (free nodes), offset r (attached nodes)
    "node_body", "node_dof", "node_r",
    # FE matrices, dense and in compressed sparse rows on their common pattern
    "x0", "stiffness", "mass", "gravity_load", "fe_rest_load", "beta", "fe_ptr", "fe_col",
    "fe_k", "fe_m",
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
])


def build_kernel(geometry, params, fe) -> Kernel:
    """Pack geometry, parameters and FE matrices into the compiled kernel's arrays.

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
    wall, seg_n = extended_wall(np.asarray(geometry.palate, float),
                                np.asarray(geometry.palate_normals, float),
                                float(params["contact"]["wall_extension_m"]))
    return Kernel(
        n_nodes=n_nodes, n_free=n_free, ndof=2 * n_free + 6, n_fibres=len(geometry.fibres),
        ij=ij, ih=ih, il=il,
        node_body=node_body, node_dof=node_dof, node_r=node_r,
        x0=nodes.ravel().copy(), stiffness=fe.stiffness, mass=fe.mass,
        gravity_load=fe.gravity_load, fe_rest_load=fe.gravity_load + fe.stiffness @ nodes.ravel(),
        beta=float(params["tongue"]["rayleigh_beta_s"]),
        fe_ptr=fe_ptr, fe_col=fe_col, fe_k=fe_k, fe_m=fe_m,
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
        contact_cutoff=float(params["contact"]["cutoff_m"]),
    )


def sparse_rows(stiffness: np.ndarray, mass: np.ndarray):
    """``K_t`` and ``M_t`` (2N, 2N) in compressed sparse rows on their common pattern.

    Returns ``ptr`` (2N + 1,), ``col`` (nnz,) and the values of ``K_t`` and ``M_t`` (nnz,):
    row ``r`` holds columns ``col[ptr[r]:ptr[r + 1]]``. A Q4 node couples to its <= 8
    neighbours only, so ``nnz <= 18 * 2N`` whatever the mesh size.
    """
    rows, cols = np.nonzero((stiffness != 0.0) | (mass != 0.0))
    ptr = np.searchsorted(rows, np.arange(stiffness.shape[0] + 1)).astype(np.int64)
    return ptr, cols.astype(np.int64), stiffness[rows, cols].copy(), mass[rows, cols].copy()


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


def newton_pattern(kern: Kernel) -> list[np.ndarray]:
    """The structural couplings of :func:`newton_matrix`: sets of DOF (ndof,) that couple
    pairwise. Tongue FE (the DOF of every pair of nodes sharing an element), each fibre
    (the DOF its points move with: ``J_l^T J_l`` and the segments' geometric stiffness),
    the bones' inertia; contact acts within a node's DOF."""
    zero = np.zeros(kern.ndof)
    _, _, _, _, ndofs, nnd = node_points(kern, zero, zero)
    _, _, _, _, pdofs, pnd = fibre_points(kern, zero, zero)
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


# --------------------------------------------------------------------------- kinematics


@njit(cache=True)
def add_jt(gen, jac, dofs, nd, fx, fy):
    """``gen[dofs] += J^T f`` for one point force ``(fx, fy)``."""
    for k in range(nd):
        gen[dofs[k]] += jac[0, k] * fx + jac[1, k] * fy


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
            add_jt(jl[i], jac[k + 1], dofs[k + 1], nd[k + 1], dx / seg, dy / seg)
            add_jt(jl[i], jac[k], dofs[k], nd[k], -dx / seg, -dy / seg)
    return jl


# --------------------------------------------------------------------------- dynamics


@njit(cache=True)
def apply_tensions(kern, p, jac, dofs, nd, tension, gen):
    """Add ``-J_l^T f`` (generalised forces of fibre tensions ``f`` >= 0, N) to ``gen``."""
    for i in range(kern.n_fibres):
        f = tension[i]
        for k in range(kern.fib_ptr[i], kern.fib_ptr[i + 1] - 1):
            dx, dy = p[k + 1, 0] - p[k, 0], p[k + 1, 1] - p[k, 1]
            seg = np.sqrt(dx * dx + dy * dy)
            ux, uy = f * dx / seg, f * dy / seg
            add_jt(gen, jac[k], dofs[k], nd[k], ux, uy)            # pulls k towards k + 1
            add_jt(gen, jac[k + 1], dofs[k + 1], nd[k + 1], -ux, -uy)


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


@njit(cache=True)
def nodal_accelerations(kern, jac, dofs, nd, accel):
    """``J accel`` (2N,): the node accelerations of a generalised acceleration (ndof,)."""
    xa = np.empty(2 * kern.n_nodes)
    for i in range(kern.n_nodes):
        ax = 0.0
        ay = 0.0
        for k in range(nd[i]):
            ax += jac[i, 0, k] * accel[dofs[i, k]]
            ay += jac[i, 1, k] * accel[dofs[i, k]]
        xa[2 * i] = ax
        xa[2 * i + 1] = ay
    return xa


@njit(cache=True)
def tongue_forces(kern, xf, vf, bf, xa):
    """Tongue nodal forces and inertia from node positions, velocities, ``Jdot Qdot`` and
    accelerations ``xa`` (2N,) each: ``f_g - K_t (x - x0 + beta v) - M_t (Jdot Qdot)``
    (N, 2), i.e. weight, elasticity and Rayleigh damping (Appendix, V_t) and the
    velocity-dependent term (nonzero on attached nodes only), and ``M_t xa`` (2N,); one
    pass over the sparse rows of K_t and M_t, ``f_g + K_t x0`` precomputed."""
    fn = np.empty((kern.n_nodes, 2))
    ma_nodes = np.empty(2 * kern.n_nodes)
    beta = kern.beta
    for r in range(2 * kern.n_nodes):
        f = kern.fe_rest_load[r]
        acc = 0.0
        for e in range(kern.fe_ptr[r], kern.fe_ptr[r + 1]):
            col = kern.fe_col[e]
            mass = kern.fe_m[e]
            f -= kern.fe_k[e] * (xf[col] + beta * vf[col]) + mass * bf[col]
            acc += mass * xa[col]
        fn[r >> 1, r & 1] = f
        ma_nodes[r] = acc
    return fn, ma_nodes


@njit(cache=True)
def contact_nodal(kern, x, fc):
    """Palate contact forces (N) of the nodes that can touch (``contact_nodes``) into
    ``fc`` (N, 2), from the node positions ``x`` (N, 2)."""
    for i in kern.contact_nodes:
        fx, fy, _, _, _, _ = contact.node_contact(
            x[i, 0], x[i, 1], kern.seg_a, kern.seg_b, kern.seg_n, kern.k_contact,
            kern.contact_width, kern.contact_cutoff)
        fc[i, 0] = fx
        fc[i, 1] = fy


@njit(cache=True)
def observables(kern, q, qd, force_state, l_del, ld_del, lam, use_delay, offset):
    """What a state shows, in one compiled call (one dispatch instead of one per part):
    node positions and velocities (N, 2) m, m/s; the palate contact force on each node
    (N, 2) N; the jaw point ``offset`` (2,) m from the condyle (:func:`jaw_point`); per
    fibre (n_fibres,) the length l (m), lengthening rate (m/s), the activation A of eq. (1)
    (m) from the delayed ``l_del``, ``ld_del`` (``use_delay``; else from the current l,
    ldot) and the tension (N) from the filtered active force ``force_state``
    (:func:`vocaltract.physics.muscles.fibre_tension`)."""
    x, v, _ = node_states(kern, q, qd)
    fc = np.zeros_like(x)
    contact_nodal(kern, x, fc)
    length, rate = fibre_kinematics(kern, q, qd)
    if use_delay:
        act = muscles.activation(l_del, ld_del, lam, kern.mu)
    else:
        act = muscles.activation(length, rate, lam, kern.mu)
    tension = muscles.fibre_tension(force_state, length, rate, kern.l_rest, kern.fv,
                                    kern.k_p, kern.passive_width)
    return x, v, fc, jaw_point(kern, q, offset), length, rate, act, tension


@njit(cache=True)
def dynamics(kern, q, qd, force_state, accel, with_muscles, with_contact):
    """Everything of eq. (A7) at ``(Q, Qdot)`` in one pass.

    Returns ``gen`` (ndof,): all generalised forces (gravity, tongue elasticity and damping,
    contact, fibre tensions from the filtered forces ``force_state`` and the fibre viscosity
    ``b_visc ldot``) minus the
    velocity-dependent term ``C(Q, Qdot) Qdot``; ``M(Q) accel`` (ndof,) for a given
    ``accel`` (ndof,); the fibre lengths and rates (n_fibres,); the nodal contact forces
    (N, 2).
    """
    x, v, b, jac, dofs, nd = node_points(kern, q, qd)
    n_nodes = kern.n_nodes
    fn, ma_nodes = tongue_forces(kern, x.ravel(), v.ravel(), b.ravel(),
                                 nodal_accelerations(kern, jac, dofs, nd, accel))
    fc = np.zeros((n_nodes, 2))
    if with_contact:
        contact_nodal(kern, x, fc)
    gen = np.zeros(kern.ndof)
    ma = np.zeros(kern.ndof)
    for i in range(n_nodes):
        add_jt(gen, jac[i], dofs[i], nd[i], fn[i, 0] + fc[i, 0], fn[i, 1] + fc[i, 1])
        add_jt(ma, jac[i], dofs[i], nd[i], ma_nodes[2 * i], ma_nodes[2 * i + 1])
    # jaw: weight at the centre of mass, m_j J_G^T (Jdot qdot), inertia (A1)
    j = kern.ij
    pp, pv, pb, pj, pd, pn = fibre_points(kern, q, qd)
    bg, jg = pb[-1], pj[-1]
    fjx = -kern.m_jaw * bg[0]
    fjy = -kern.m_jaw * (kern.gravity + bg[1])
    agx = jg[0, 0] * accel[j] + jg[0, 1] * accel[j + 1]
    agy = jg[1, 0] * accel[j] + jg[1, 1] * accel[j + 1]
    for c in range(2):
        gen[j + c] += jg[0, c] * fjx + jg[1, c] * fjy
        ma[j + c] += kern.m_jaw * (jg[0, c] * agx + jg[1, c] * agy)
    ma[j + 1] += kern.i_jaw_com * accel[j + 1]
    h = kern.ih
    gen[h + 1] -= kern.m_hyoid * kern.gravity
    hyoid_hold_forces(kern, q, gen)
    gen[kern.il] -= kern.m_larynx * kern.gravity
    ma[h] += kern.m_hyoid * accel[h]
    ma[h + 1] += kern.m_hyoid * accel[h + 1]
    ma[h + 2] += kern.i_hyoid * accel[h + 2]
    ma[kern.il] += kern.m_larynx * accel[kern.il]
    # muscles
    length, rate = segment_sums(kern, pp, pv)
    if with_muscles:
        tension = muscles.fibre_tension(force_state, length, rate, kern.l_rest, kern.fv,
                                        kern.k_p, kern.passive_width) + kern.b_visc * rate
        apply_tensions(kern, pp, pj, pd, pn, tension, gen)
    return gen, ma, length, rate, fc


@njit(cache=True)
def hyoid_displacement(kern, q):
    """``q_h - [G0, 0]`` (3,): the hyoid's displacement (m, m, rad) from its rest pose."""
    h = kern.ih
    return np.array([q[h] - kern.g0[0], q[h + 1] - kern.g0[1], q[h + 2]])


@njit(cache=True)
def hyoid_hold_forces(kern, q, gen):
    """Add the holding spring's ``-k (q_h - [G0, 0])`` to the hyoid's entries of ``gen``
    (ndof,): ``-dV/dq_h`` of ``V = 0.5 sum k_i dq_i^2`` (``hyoid_hold``; 0 leaves the hyoid
    free, as in the paper)."""
    dq = hyoid_displacement(kern, q)
    for c in range(3):
        gen[kern.ih + c] -= kern.hyoid_hold[c] * dq[c]


@njit(cache=True)
def mass_times(kern, q, a):
    """``M(Q) a`` of eq. (A5) for a generalised acceleration or velocity ``a`` (ndof,)."""
    _, ma, _, _, _ = dynamics(kern, q, np.zeros(kern.ndof), np.zeros(kern.n_fibres), a,
                              False, False)
    return ma


@njit(cache=True)
def mass_matrix(kern, q):
    """``M(Q)`` (ndof, ndof) of eq. (A5): ``J^T M_t J`` plus the bones' inertia."""
    n = kern.ndof
    _, _, _, jac, dofs, nd = node_points(kern, q, np.zeros(n))
    m = project_nodes(kern, 1.0, 0.0, jac, dofs, nd)
    add_bone_inertia(kern, q, m)
    return m


@njit(cache=True)
def add_bone_inertia(kern, q, m):
    """Add the bones' own inertia to ``m`` (ndof, ndof): the jaw's (A1) as its centre of
    mass ``m_j J_G^T J_G`` plus ``I_G``, the hyoid's (A2) and the larynx mass."""
    j = kern.ij
    _, _, _, jg = jaw_com(kern, q, np.zeros(kern.ndof))
    for a in range(2):
        for b in range(2):
            m[j + a, j + b] += kern.m_jaw * (jg[0, a] * jg[0, b] + jg[1, a] * jg[1, b])
    m[j + 1, j + 1] += kern.i_jaw_com
    h = kern.ih
    m[h, h] += kern.m_hyoid
    m[h + 1, h + 1] += kern.m_hyoid
    m[h + 2, h + 2] += kern.i_hyoid
    m[kern.il, kern.il] += kern.m_larynx


@njit(cache=True)
def passive_forces(kern, q, qd, with_contact):
    """Generalised forces without muscles (ndof,) and the nodal contact forces (N, 2), N."""
    gen, _, _, _, fc = dynamics(kern, q, qd, np.zeros(kern.n_fibres), np.zeros(kern.ndof),
                                False, with_contact)
    return gen, fc


@njit(cache=True)
def forces(kern, q, qd, force_state, with_muscles, with_contact):
    """All generalised forces (ndof,) except inertia, plus ``l`` and ``ldot`` (n_fibres,)."""
    gen, _, length, rate, _ = dynamics(kern, q, qd, force_state, np.zeros(kern.ndof),
                                       with_muscles, with_contact)
    return gen, length, rate


@njit(cache=True)
def muscle_drive(kern, lam, l_del, ld_del):
    """Active force ``M`` (N) of eqs. (1)-(2) from (delayed) lengths and rates."""
    act = muscles.activation(l_del, ld_del, lam, kern.mu)
    return muscles.active_force(act, kern.rho, kern.c, kern.f_max)


@njit(cache=True)
def energy(kern, q, qd):
    """Total mechanical energy (J) without muscles: kinetic + elastic + gravity + contact
    + the hyoid's holding spring ``0.5 sum k_i dq_i^2`` (:func:`hyoid_hold_forces`)."""
    kinetic = 0.5 * qd @ mass_times(kern, q, qd)
    x, _, _ = node_states(kern, q, qd)
    u = x.ravel() - kern.x0
    elastic = 0.5 * u @ (kern.stiffness @ u)
    grav = -(kern.gravity_load @ x.ravel())
    pg, _, _, _ = jaw_com(kern, q, qd)
    grav += kern.gravity * (kern.m_jaw * pg[1] + kern.m_hyoid * q[kern.ih + 1]
                            + kern.m_larynx * q[kern.il])
    dq = hyoid_displacement(kern, q)
    hold = 0.5 * np.sum(kern.hyoid_hold * dq * dq)
    fb = np.zeros((kern.contact_nodes.size, 2))
    cont = contact.contact_forces(x[kern.contact_nodes], kern.seg_a, kern.seg_b, kern.seg_n,
                                  kern.k_contact, kern.contact_width, kern.contact_cutoff, fb)
    return kinetic + elastic + grav + cont + hold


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
    gen, length, rate = forces(kern, q, qd, f, True, True)
    if use_delay:
        drive = muscle_drive(kern, lam, l_del, ld_del)
    else:
        drive = muscle_drive(kern, lam, length, rate)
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
    low = np.linalg.cholesky(mass_matrix(kern, y[:kern.ndof]))
    return rhs_factored(kern, y, lam, l_del, ld_del, use_delay, low)


@njit(cache=True)
def rhs_jacobian(kern, y, lam, l_del, ld_del, use_delay, scale):
    """Forward-difference Jacobian ``d ydot / dy`` (len(y), len(y)) of :func:`rhs`.

    The difference step of component k is ``1.5e-8 max(|y_k|, scale_k)``. Only the ``Q``
    columns change ``M(Q)``: the other columns reuse its Cholesky factor.
    """
    n = kern.ndof
    size = y.size
    low = np.linalg.cholesky(mass_matrix(kern, y[:n]))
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
def _scatter_rank(s, jac_rows, dofs, nd, weight):
    """``s += weight * J^T J`` for a (r, nd) block of Jacobian rows on DOF ``dofs``."""
    for a in range(nd):
        for b in range(nd):
            acc = 0.0
            for r in range(jac_rows.shape[0]):
                acc += jac_rows[r, a] * jac_rows[r, b]
            s[dofs[a], dofs[b]] += weight * acc


@njit(cache=True)
def newton_matrix(kern, q, qd, force_state, gamma):
    """Approximate Jacobian ``dR/dV`` of the BDF residual: ``M + gamma D + gamma^2 K``.

    ``D`` and ``K`` are the damping and stiffness of the generalised forces: tongue FE
    (``J^T (beta K_t) J``, ``J^T K_t J``), fibre tensions (``J_l^T (df/dldot) J_l``,
    ``J_l^T (df/dl) J_l`` and the geometric stiffness ``f (I - u u^T) / L`` of every segment),
    palate contact (``phi'(delta) n n^T``) and the hyoid's holding spring (``diag(k)`` on
    ``q_h``, exact). Terms of second order in the bones' rotations and the derivative of
    ``M(Q)`` are left out: Newton's iteration converges with this matrix (and rank-one
    updates of it), it only needs to be close.
    """
    return linearised_matrix(kern, q, qd, force_state, 1.0, gamma, gamma * gamma, True)


@njit(cache=True)
def linearised_matrix(kern, q, qd, force_state, w_m, w_d, w_k, with_contact):
    """``w_m M + w_d D + w_k K`` (ndof, ndof), the terms of :func:`newton_matrix` (which
    says what is left out); ``w_m`` is 0 or 1, palate contact only ``with_contact``.

    The terms left out belong to the bones' columns (the rotation of their point
    Jacobians) and to the contact of a node whose nearest wall point is a vertex of the
    wall: without contact, ``K`` and ``D`` are exact on the free tongue nodes' columns.
    """
    n, m = kern.ndof, kern.n_fibres
    x, v, _, jac, dofs, nd = node_points(kern, q, qd)
    s = project_nodes(kern, w_m, w_d * kern.beta + w_k, jac, dofs, nd)
    if w_m != 0.0:
        add_bone_inertia(kern, q, s)
    for c in range(3):
        s[kern.ih + c, kern.ih + c] += w_k * kern.hyoid_hold[c]
    # palate contact
    row = np.zeros((1, 3))
    if with_contact:
        for i in kern.contact_nodes:
            _, _, _, slope, gx, gy = contact.node_contact(
                x[i, 0], x[i, 1], kern.seg_a, kern.seg_b, kern.seg_n, kern.k_contact,
                kern.contact_width, kern.contact_cutoff)
            if slope > 0.0:
                for k in range(nd[i]):
                    row[0, k] = gx * jac[i, 0, k] + gy * jac[i, 1, k]
                _scatter_rank(s, row, dofs[i], nd[i], w_k * slope)
    # fibres
    pp, pv, _, pj, pd, pn = fibre_points(kern, q, qd)
    length, rate = segment_sums(kern, pp, pv)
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
            add_jt(jl, pj[k + 1], pd[k + 1], pn[k + 1], ux, uy)
            add_jt(jl, pj[k], pd[k], pn[k], -ux, -uy)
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
