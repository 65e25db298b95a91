"""The coupled equations of motion (paper Appendix, eqs. A5-A7), compiled.

Global configuration ``Q = [x_t, q_j, q_h, y_l]`` (Appendix): the free tongue node
coordinates ``x_t`` (2 per free node, in node order), the jaw ``q_j = [x0, alpha_j]``, the
hyoid ``q_h = [x_Gh, y_Gh, alpha_h]`` and the larynx height ``y_l``; attached tongue nodes
follow their bone, ``x = [x_t, x_j(q_j), x_h(q_h)]``. With ``J = dx/dQ`` (A6),

    M(Q) = diag(0, M_j(q_j), M_h, m_l) + J^T M_t J                         (A5)
    M(Q) Qddot + C(Q, Qdot) Qdot = G(Q) - J_l(Q)^T f_m + J^T f_c            (A7)

where ``C Qdot = J^T M_t (Jdot Qdot) + m_j J_G^T (J_G-dot q_j-dot)`` (the Christoffel
form of A7 for a kinetic energy made of point masses and rigid bodies), ``G = -dV/dQ``
holds gravity, tongue elasticity and its Rayleigh damping, ``J_l = dl/dQ`` maps fibre
tensions ``f_m`` (pulling, so they enter with a minus sign) and ``f_c`` are the palate
contact forces. The jaw is one rigid body with mass ``m_j`` at its centre of mass and
``I_G = I_j - m_j |r_G|^2`` about it, which reproduces (A1) exactly.

Everything here is pure numba on a :class:`Kernel` of arrays built once by
:func:`build_kernel`; no Python objects on the hot path.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from . import bones, contact, muscles
from .bones import FIXED, HYOID, JAW, LARYNX, TONGUE
from .errors import ConfigError

Kernel = namedtuple("Kernel", [
    # sizes and DOF indices
    "n_nodes", "n_free", "ndof", "n_fibres", "ij", "ih", "il",
    # tongue nodes: attachment code, DOF of x (free nodes), offset r (attached nodes)
    "node_body", "node_dof", "node_r", "attached",
    # FE matrices
    "x0", "stiffness", "mass", "gravity_load", "beta",
    # jaw: rest condyle, occlusal frame, articular surface, COM offset, mass, I about COM
    "c0", "e_occ", "n_occ", "a1", "a2", "r_com", "m_jaw", "i_jaw_com",
    # hyoid and larynx
    "g0", "m_hyoid", "i_hyoid", "x_larynx", "m_larynx", "gravity",
    # fibres as chains of points
    "fib_ptr", "pt_body", "pt_node", "pt_r",
    # muscle parameters per fibre
    "rho", "f_max", "k_p", "l_rest", "fv", "c", "mu", "tau",
    # palate segments
    "seg_a", "seg_b", "seg_n", "k_contact", "contact_width", "contact_cutoff",
])


def build_kernel(geometry, params, fe) -> Kernel:
    """Pack geometry, parameters and FE matrices into the compiled kernel's arrays.

    Parameters
    ----------
    geometry : vocaltract.geometry.Geometry
    params : dict
        Parsed ``config/model.yaml``.
    fe : vocaltract.fem.TongueFE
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

    mp = params["muscle"]
    fvp = mp["force_velocity"]
    fv = np.array([[fvp["fast" if fast else "slow"][k] for k in ("f1", "f2", "f3", "f4", "f5")]
                   for fast in geometry.fibre_fast])
    wall, seg_n = extended_wall(np.asarray(geometry.palate, float),
                                np.asarray(geometry.palate_normals, float),
                                float(params["contact"]["wall_extension_m"]))
    return Kernel(
        n_nodes=n_nodes, n_free=n_free, ndof=2 * n_free + 6, n_fibres=len(geometry.fibres),
        ij=ij, ih=ih, il=il,
        node_body=node_body, node_dof=node_dof, node_r=node_r,
        attached=np.flatnonzero(node_body != TONGUE).astype(np.int64),
        x0=nodes.ravel().copy(), stiffness=fe.stiffness, mass=fe.mass,
        gravity_load=fe.gravity_load, beta=float(params["tongue"]["rayleigh_beta_s"]),
        c0=c0, e_occ=np.array([np.cos(theta), np.sin(theta)]),
        n_occ=np.array([-np.sin(theta), np.cos(theta)]),
        a1=float(geometry.jaw_a1), a2=float(geometry.jaw_a2), r_com=r_com, m_jaw=m_jaw,
        i_jaw_com=i_com,
        g0=g0, m_hyoid=float(params["hyoid"]["mass_kg"]),
        i_hyoid=float(params["hyoid"]["inertia_about_com_kg_m2"]),
        x_larynx=float(geometry.larynx[0]), m_larynx=float(params["larynx"]["mass_kg"]),
        gravity=float(params["gravity_m_per_s2"]),
        fib_ptr=np.asarray(ptr, np.int64), pt_body=np.asarray(pts_body, np.int64),
        pt_node=np.asarray(pts_node, np.int64), pt_r=np.asarray(pts_r, float).reshape(-1, 2),
        rho=np.asarray(geometry.fibre_rho, float), f_max=np.asarray(geometry.fibre_f_max, float),
        k_p=np.asarray(geometry.fibre_k_p, float),
        l_rest=np.asarray(geometry.fibre_rest_length, float), fv=fv,
        c=float(mp["c_per_m"]), mu=float(mp["mu_s"]), tau=float(mp["force_filter_tau_s"]),
        seg_a=wall[:-1].copy(), seg_b=wall[1:].copy(), seg_n=seg_n,
        k_contact=float(params["contact"]["stiffness_n_per_m"]),
        contact_width=float(params["contact"]["rounding_m"]),
        contact_cutoff=float(params["contact"]["cutoff_m"]),
    )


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


# --------------------------------------------------------------------------- kinematics


@njit(cache=True)
def body_point(kern, body, node, r, q, qd):
    """Position, velocity, Jacobian (2, 3), its DOF indices (3,), count and ``Jdot qdot``.

    ``body`` is a :mod:`bones` code; tongue points are given by ``node`` and resolve to
    their attachment (free node, jaw or hyoid).
    """
    jac = np.zeros((2, 3))
    dofs = np.zeros(3, np.int64)
    if body == TONGUE:
        body = kern.node_body[node]
        r = kern.node_r[node]
        if body == TONGUE:
            d = kern.node_dof[node]
            jac[0, 0] = 1.0
            jac[1, 1] = 1.0
            dofs[0] = d
            dofs[1] = d + 1
            return (q[d:d + 2].copy(), qd[d:d + 2].copy(), jac, dofs, 2, np.zeros(2))
    if body == JAW:
        j = kern.ij
        p, v, jj, bias = bones.jaw_point(q[j:j + 2], qd[j:j + 2], r, kern.c0, kern.e_occ,
                                         kern.n_occ, kern.a1, kern.a2)
        jac[:, :2] = jj
        dofs[0] = j
        dofs[1] = j + 1
        return p, v, jac, dofs, 2, bias
    if body == HYOID:
        h = kern.ih
        p, v, jh, bias = bones.hyoid_point(q[h:h + 3], qd[h:h + 3], r, kern.g0)
        jac[:, :] = jh
        dofs[0] = h
        dofs[1] = h + 1
        dofs[2] = h + 2
        return p, v, jac, dofs, 3, bias
    if body == LARYNX:
        jac[1, 0] = 1.0
        dofs[0] = kern.il
        return (np.array([kern.x_larynx, q[kern.il]]), np.array([0.0, qd[kern.il]]), jac,
                dofs, 1, np.zeros(2))
    return r.copy(), np.zeros(2), jac, dofs, 0, np.zeros(2)   # FIXED: skull, sternum


@njit(cache=True)
def add_jt(gen, jac, dofs, nd, f):
    """``gen[dofs] += J^T f`` for a point force ``f`` (2,)."""
    for k in range(nd):
        gen[dofs[k]] += jac[0, k] * f[0] + jac[1, k] * f[1]


@njit(cache=True)
def node_states(kern, q, qd):
    """Node positions (N, 2), velocities (N, 2) and ``Jdot Qdot`` accelerations (N, 2)."""
    n = kern.n_nodes
    x = np.empty((n, 2))
    v = np.empty((n, 2))
    b = np.zeros((n, 2))
    dummy = np.zeros(2)
    for i in range(n):
        p, vel, _, _, _, bias = body_point(kern, TONGUE, i, dummy, q, qd)
        x[i] = p
        v[i] = vel
        b[i] = bias
    return x, v, b


@njit(cache=True)
def fibre_kinematics(kern, q, qd):
    """Fibre lengths ``l`` (m) and lengthening rates ``ldot`` (m/s), (n_fibres,) each."""
    m = kern.n_fibres
    length = np.zeros(m)
    rate = np.zeros(m)
    for i in range(m):
        p_prev = np.zeros(2)
        v_prev = np.zeros(2)
        for k in range(kern.fib_ptr[i], kern.fib_ptr[i + 1]):
            p, v, _, _, _, _ = body_point(kern, kern.pt_body[k], kern.pt_node[k],
                                          kern.pt_r[k], q, qd)
            if k > kern.fib_ptr[i]:
                d = p - p_prev
                seg = np.sqrt(d[0] ** 2 + d[1] ** 2)
                length[i] += seg
                rate[i] += (d[0] * (v[0] - v_prev[0]) + d[1] * (v[1] - v_prev[1])) / seg
            p_prev = p
            v_prev = v
    return length, rate


@njit(cache=True)
def fibre_jacobian(kern, q):
    """``J_l = dl/dQ`` (n_fibres, ndof), 1 or m/rad."""
    jl = np.zeros((kern.n_fibres, kern.ndof))
    zero = np.zeros(kern.ndof)
    for i in range(kern.n_fibres):
        start, stop = kern.fib_ptr[i], kern.fib_ptr[i + 1]
        for k in range(start, stop - 1):
            pa, _, ja, da, na, _ = body_point(kern, kern.pt_body[k], kern.pt_node[k],
                                              kern.pt_r[k], q, zero)
            pb, _, jb, db, nb, _ = body_point(kern, kern.pt_body[k + 1], kern.pt_node[k + 1],
                                              kern.pt_r[k + 1], q, zero)
            u = (pb - pa) / np.sqrt(((pb - pa) ** 2).sum())
            add_jt(jl[i], jb, db, nb, u)
            add_jt(jl[i], ja, da, na, -u)
    return jl


# --------------------------------------------------------------------------- dynamics


@njit(cache=True)
def apply_tensions(kern, q, qd, tension, gen):
    """Add ``-J_l^T f`` (the generalised forces of fibre tensions ``f`` >= 0) to ``gen``."""
    for i in range(kern.n_fibres):
        start, stop = kern.fib_ptr[i], kern.fib_ptr[i + 1]
        for k in range(start, stop - 1):
            pa, _, ja, da, na, _ = body_point(kern, kern.pt_body[k], kern.pt_node[k],
                                              kern.pt_r[k], q, qd)
            pb, _, jb, db, nb, _ = body_point(kern, kern.pt_body[k + 1], kern.pt_node[k + 1],
                                              kern.pt_r[k + 1], q, qd)
            u = (pb - pa) / np.sqrt(((pb - pa) ** 2).sum())
            add_jt(gen, ja, da, na, tension[i] * u)      # pulls a towards b
            add_jt(gen, jb, db, nb, -tension[i] * u)     # and b towards a


@njit(cache=True)
def passive_forces(kern, q, qd, with_contact):
    """Generalised forces of gravity, tongue elasticity/damping and contact, minus ``C Qdot``.

    Returns ``gen`` (ndof,) and the nodal contact forces (N, 2), N.
    """
    x, v, b = node_states(kern, q, qd)
    disp = x.ravel() - kern.x0 + kern.beta * v.ravel()
    fn = -(kern.stiffness @ disp) + kern.gravity_load
    # velocity-dependent term of the tongue: J^T M_t (Jdot Qdot), nonzero on attached nodes
    for a in kern.attached:
        for c in range(2):
            fn -= kern.mass[:, 2 * a + c] * b[a, c]
    fc = np.zeros((kern.n_nodes, 2))
    if with_contact:
        contact.contact_forces(x, kern.seg_a, kern.seg_b, kern.seg_n, kern.k_contact,
                               kern.contact_width, kern.contact_cutoff, fc)
    fn = fn.reshape(-1, 2) + fc
    gen = np.zeros(kern.ndof)
    dummy = np.zeros(2)
    for i in range(kern.n_nodes):
        _, _, jac, dofs, nd, _ = body_point(kern, TONGUE, i, dummy, q, qd)
        add_jt(gen, jac, dofs, nd, fn[i])
    # jaw: weight at the centre of mass and its velocity-dependent term m_j J_G^T (Jdot qdot)
    j = kern.ij
    _, _, jg, bg = bones.jaw_point(q[j:j + 2], qd[j:j + 2], kern.r_com, kern.c0, kern.e_occ,
                                   kern.n_occ, kern.a1, kern.a2)
    fj = np.array([0.0, -kern.m_jaw * kern.gravity]) - kern.m_jaw * bg
    gen[j] += jg[0, 0] * fj[0] + jg[1, 0] * fj[1]
    gen[j + 1] += jg[0, 1] * fj[0] + jg[1, 1] * fj[1]
    gen[kern.ih + 1] -= kern.m_hyoid * kern.gravity
    gen[kern.il] -= kern.m_larynx * kern.gravity
    return gen, fc


@njit(cache=True)
def mass_times(kern, q, a):
    """``M(Q) a`` of eq. (A5) for a generalised acceleration or velocity ``a`` (ndof,)."""
    x_a = np.empty(2 * kern.n_nodes)
    jacs = np.zeros((kern.n_nodes, 2, 3))
    dofs = np.zeros((kern.n_nodes, 3), np.int64)
    nds = np.zeros(kern.n_nodes, np.int64)
    dummy = np.zeros(2)
    for i in range(kern.n_nodes):
        _, vel, jac, dd, nd, _ = body_point(kern, TONGUE, i, dummy, q, a)
        x_a[2 * i:2 * i + 2] = vel
        jacs[i] = jac
        dofs[i] = dd
        nds[i] = nd
    f = kern.mass @ x_a
    out = np.zeros(kern.ndof)
    for i in range(kern.n_nodes):
        add_jt(out, jacs[i], dofs[i], nds[i], f[2 * i:2 * i + 2])
    j = kern.ij
    _, vg, jg, _ = bones.jaw_point(q[j:j + 2], a[j:j + 2], kern.r_com, kern.c0, kern.e_occ,
                                   kern.n_occ, kern.a1, kern.a2)
    out[j] += kern.m_jaw * (jg[0, 0] * vg[0] + jg[1, 0] * vg[1])
    out[j + 1] += kern.m_jaw * (jg[0, 1] * vg[0] + jg[1, 1] * vg[1]) + kern.i_jaw_com * a[j + 1]
    h = kern.ih
    out[h] += kern.m_hyoid * a[h]
    out[h + 1] += kern.m_hyoid * a[h + 1]
    out[h + 2] += kern.i_hyoid * a[h + 2]
    out[kern.il] += kern.m_larynx * a[kern.il]
    return out


@njit(cache=True)
def mass_matrix(kern, q):
    """``M(Q)`` (ndof, ndof) assembled column by column from :func:`mass_times`."""
    n = kern.ndof
    m = np.empty((n, n))
    e = np.zeros(n)
    for k in range(n):
        e[k] = 1.0
        m[:, k] = mass_times(kern, q, e)
        e[k] = 0.0
    return m


@njit(cache=True)
def muscle_drive(kern, lam, l_del, ld_del):
    """Active force ``M`` (N) of eqs. (1)-(2) from (delayed) lengths and rates."""
    act = muscles.activation(l_del, ld_del, lam, kern.mu)
    return muscles.active_force(act, kern.rho, kern.c, kern.f_max)


@njit(cache=True)
def forces(kern, q, qd, force_state, with_muscles, with_contact):
    """All generalised forces (ndof,) except inertia, plus ``l`` and ``ldot`` (n_fibres,)."""
    gen, _ = passive_forces(kern, q, qd, with_contact)
    length, rate = fibre_kinematics(kern, q, qd)
    if with_muscles:
        tension = muscles.fibre_tension(force_state, length, rate, kern.l_rest, kern.fv,
                                        kern.k_p)
        apply_tensions(kern, q, qd, tension, gen)
    return gen, length, rate


@njit(cache=True)
def energy(kern, q, qd):
    """Total mechanical energy (J) without muscles: kinetic + elastic + gravity + contact."""
    kinetic = 0.5 * qd @ mass_times(kern, q, qd)
    x, _, _ = node_states(kern, q, qd)
    u = x.ravel() - kern.x0
    elastic = 0.5 * u @ (kern.stiffness @ u)
    grav = -(kern.gravity_load @ x.ravel())
    j = kern.ij
    pg, _, _, _ = bones.jaw_point(q[j:j + 2], qd[j:j + 2], kern.r_com, kern.c0, kern.e_occ,
                                  kern.n_occ, kern.a1, kern.a2)
    grav += kern.gravity * (kern.m_jaw * pg[1] + kern.m_hyoid * q[kern.ih + 1]
                            + kern.m_larynx * q[kern.il])
    fc = np.zeros((kern.n_nodes, 2))
    cont = contact.contact_forces(x, kern.seg_a, kern.seg_b, kern.seg_n, kern.k_contact,
                                  kern.contact_width, kern.contact_cutoff, fc)
    return kinetic + elastic + grav + cont


@njit(cache=True)
def rhs(kern, y, lam, l_del, ld_del, use_delay):
    """First-order form ``ydot`` of (A7) and the muscle filter, for reference solvers.

    ``y = [Q, V, F, F']``; ``Vdot = M(Q)^-1 (forces)``. With ``use_delay`` the muscle drive
    of eq. (1) uses the given delayed lengths/rates, otherwise the current ones.
    """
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
    out[n:2 * n] = np.linalg.solve(mass_matrix(kern, q), gen)
    out[2 * n:2 * n + m] = fd
    out[2 * n + m:] = muscles.force_filter_rhs(f, fd, drive, kern.tau)
    return out
