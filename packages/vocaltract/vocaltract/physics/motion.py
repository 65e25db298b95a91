"""The coupled equations of motion (paper Appendix, eq. A7), compiled.

With ``M(Q)`` of eq. (A5) (:mod:`vocaltract.physics.inertia`) and ``J = dx/dQ`` (A6,
:mod:`vocaltract.physics.kinematics`),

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
:mod:`vocaltract.physics.muscles` and ``config/model.yaml``).

Everything here is pure numba on a :class:`vocaltract.physics.kernel.Kernel`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vocaltract.physics import contact, kinematics, muscles
from vocaltract.physics.envelope import REDUCTIONS, dot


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


@njit(cache=True, fastmath=REDUCTIONS)
def tongue_forces(kern, xf, vf, bf, xa, c_m, c_g):
    """``c_m M_t xa + c_g (f_g - K_t (x - x0 + beta v) - M_t (Jdot Qdot))`` (N, 2): the
    tongue's inertia of the node accelerations ``xa`` and its nodal forces (weight,
    elasticity and Rayleigh damping of the Appendix's V_t, and the velocity-dependent term,
    nonzero on attached nodes only), weighted, from node positions, velocities and
    ``Jdot Qdot`` (2N,) each. Written ``c_g (f_g + K_t x0) - c_g K_t (x + beta v) +
    M_t (c_m xa - c_g Jdot Qdot)``: one pass over K_t and M_t, in 2 x 2 node blocks or, on
    a small mesh (``fe_dense``), dense rows, with ``f_g + K_t x0`` precomputed."""
    size = 2 * kern.n_nodes
    w = np.empty(size)
    z = np.empty(size)
    for r in range(size):
        w[r] = xf[r] + kern.beta * vf[r]
        z[r] = c_m * xa[r] - c_g * bf[r]
    out = np.empty((kern.n_nodes, 2))
    if kern.fe_dense:                      # small mesh: dense rows run in SIMD lanes
        for r in range(size):
            out[r >> 1, r & 1] = (c_g * (kern.fe_rest_load[r] - dot(kern.stiffness[r], w))
                                  + dot(kern.mass[r], z))
        return out
    bk, bm = kern.fe_bk, kern.fe_bm
    for i in range(kern.n_nodes):          # 2 x 2 blocks: node i's rows, node j's columns
        fk0 = fk1 = fm0 = fm1 = 0.0
        for e in range(kern.fe_bptr[i], kern.fe_bptr[i + 1]):
            j = 2 * kern.fe_bcol[e]
            w0, w1, z0, z1 = w[j], w[j + 1], z[j], z[j + 1]
            fk0 += bk[e, 0, 0] * w0 + bk[e, 0, 1] * w1
            fk1 += bk[e, 1, 0] * w0 + bk[e, 1, 1] * w1
            fm0 += bm[e, 0, 0] * z0 + bm[e, 0, 1] * z1
            fm1 += bm[e, 1, 0] * z0 + bm[e, 1, 1] * z1
        out[i, 0] = c_g * (kern.fe_rest_load[2 * i] - fk0) + fm0
        out[i, 1] = c_g * (kern.fe_rest_load[2 * i + 1] - fk1) + fm1
    return out


@njit(cache=True)
def contact_nodal(kern, x, fc):
    """Palate contact forces (N) of the nodes that can touch (``contact_nodes``) into
    ``fc`` (N, 2), from the node positions ``x`` (N, 2)."""
    for i in kern.contact_nodes:
        fx, fy, _, _, _, _ = contact.kernel_contact(kern, x[i, 0], x[i, 1])
        fc[i, 0] = fx
        fc[i, 1] = fy


@njit(cache=True)
def apply_tensions(kern, p, jac, dofs, nd, tension, gen):
    """Add ``-J_l^T f`` (generalised forces of fibre tensions ``f`` >= 0, N) to ``gen``."""
    for i in range(kern.n_fibres):
        f = tension[i]
        for k in range(kern.fib_ptr[i], kern.fib_ptr[i + 1] - 1):
            dx, dy = p[k + 1, 0] - p[k, 0], p[k + 1, 1] - p[k, 1]
            seg = np.sqrt(dx * dx + dy * dy)
            ux, uy = f * dx / seg, f * dy / seg
            kinematics.add_jt(gen, jac, dofs, nd, k, ux, uy)        # pulls k towards k + 1
            kinematics.add_jt(gen, jac, dofs, nd, k + 1, -ux, -uy)


@njit(cache=True)
def hyoid_displacement(kern, q):
    """``q_h - [G0, 0]`` (3,): the hyoid's displacement (m, m, rad) from its rest pose."""
    h = kern.ih
    return np.array([q[h] - kern.g0[0], q[h + 1] - kern.g0[1], q[h + 2]])


@njit(cache=True)
def hyoid_hold_forces(kern, q, gen, weight):
    """Add ``weight`` times the holding spring's ``-k (q_h - [G0, 0])`` to the hyoid's
    entries of ``gen`` (ndof,): ``-dV/dq_h`` of ``V = 0.5 sum k_i dq_i^2`` (``hyoid_hold``;
    0 leaves the hyoid free, as in the paper)."""
    dq = hyoid_displacement(kern, q)
    for c in range(3):
        gen[kern.ih + c] -= weight * kern.hyoid_hold[c] * dq[c]


@njit(cache=True)
def dynamics(kern, q, qd, force_state, accel, c_m, c_g, with_muscles, with_contact):
    """Everything of eq. (A7) at ``(Q, Qdot)`` in one pass, weighted:
    ``c_m M(Q) accel + c_g gen`` (ndof,) for a given ``accel`` (ndof,), where ``gen`` holds
    all generalised forces (gravity, tongue elasticity and damping, contact, fibre tensions
    from the filtered forces ``force_state`` and the fibre viscosity ``b_visc ldot``) minus
    the velocity-dependent term ``C(Q, Qdot) Qdot`` (the BDF residual takes ``c_m = 1``,
    ``c_g = -gamma``); also the fibre lengths and rates (n_fibres,) and the nodal contact
    forces (N, 2).
    """
    x, v, b, jac, dofs, nd = kinematics.node_points(kern, q, qd)
    n_nodes = kern.n_nodes
    fn = tongue_forces(kern, x.ravel(), v.ravel(), b.ravel(),
                       nodal_accelerations(kern, jac, dofs, nd, accel), c_m, c_g)
    fc = np.zeros((n_nodes, 2))
    if with_contact:
        contact_nodal(kern, x, fc)
    out = np.zeros(kern.ndof)
    for i in range(n_nodes):
        kinematics.add_jt(out, jac, dofs, nd, i, fn[i, 0] + c_g * fc[i, 0],
                          fn[i, 1] + c_g * fc[i, 1])
    # jaw: weight at the centre of mass, m_j J_G^T (Jdot qdot), inertia (A1)
    j = kern.ij
    pp, pv, pb, pj, pd, pn = kinematics.fibre_points(kern, q, qd)
    bg, jg = pb[-1], pj[-1]
    fjx = -kern.m_jaw * bg[0]
    fjy = -kern.m_jaw * (kern.gravity + bg[1])
    agx = jg[0, 0] * accel[j] + jg[0, 1] * accel[j + 1]
    agy = jg[1, 0] * accel[j] + jg[1, 1] * accel[j + 1]
    for c in range(2):
        out[j + c] += (c_g * (jg[0, c] * fjx + jg[1, c] * fjy)
                       + c_m * kern.m_jaw * (jg[0, c] * agx + jg[1, c] * agy))
    out[j + 1] += c_m * kern.i_jaw_com * accel[j + 1]
    h = kern.ih
    out[h + 1] -= c_g * kern.m_hyoid * kern.gravity
    hyoid_hold_forces(kern, q, out, c_g)
    out[kern.il] -= c_g * kern.m_larynx * kern.gravity
    out[h] += c_m * kern.m_hyoid * accel[h]
    out[h + 1] += c_m * kern.m_hyoid * accel[h + 1]
    out[h + 2] += c_m * kern.i_hyoid * accel[h + 2]
    out[kern.il] += c_m * kern.m_larynx * accel[kern.il]
    # muscles
    length, rate = kinematics.segment_sums(kern, pp, pv)
    if with_muscles:
        tension = muscles.fibre_tension(force_state, length, rate, kern.l_rest, kern.fv,
                                        kern.k_p, kern.passive_width)
        for i in range(kern.n_fibres):
            tension[i] = c_g * (tension[i] + kern.b_visc[i] * rate[i])
        apply_tensions(kern, pp, pj, pd, pn, tension, out)
    return out, length, rate, fc


@njit(cache=True)
def mass_times(kern, q, a):
    """``M(Q) a`` of eq. (A5) for a generalised acceleration or velocity ``a`` (ndof,)."""
    ma, _, _, _ = dynamics(kern, q, np.zeros(kern.ndof), np.zeros(kern.n_fibres), a, 1.0,
                           0.0, False, False)
    return ma


@njit(cache=True)
def passive_forces(kern, q, qd, with_contact):
    """Generalised forces without muscles (ndof,) and the nodal contact forces (N, 2), N."""
    gen, _, _, fc = dynamics(kern, q, qd, np.zeros(kern.n_fibres), np.zeros(kern.ndof),
                             0.0, 1.0, False, with_contact)
    return gen, fc


@njit(cache=True)
def forces(kern, q, qd, force_state, with_muscles, with_contact):
    """All generalised forces (ndof,) except inertia, plus ``l`` and ``ldot`` (n_fibres,)."""
    gen, length, rate, _ = dynamics(kern, q, qd, force_state, np.zeros(kern.ndof), 0.0,
                                    1.0, with_muscles, with_contact)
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
    x, _, _ = kinematics.node_states(kern, q, qd)
    u = x.ravel() - kern.x0
    elastic = 0.5 * u @ (kern.stiffness @ u)
    grav = -(kern.gravity_load @ x.ravel())
    pg, _, _, _ = kinematics.jaw_com(kern, q, qd)
    grav += kern.gravity * (kern.m_jaw * pg[1] + kern.m_hyoid * q[kern.ih + 1]
                            + kern.m_larynx * q[kern.il])
    dq = hyoid_displacement(kern, q)
    hold = 0.5 * np.sum(kern.hyoid_hold * dq * dq)
    fb = np.zeros((kern.contact_nodes.size, 2))
    cont = contact.contact_forces(x[kern.contact_nodes], kern.seg_a, kern.seg_b, kern.seg_n,
                                  kern.k_contact, kern.contact_width, kern.contact_cutoff, fb)
    return kinetic + elastic + grav + cont + hold


@njit(cache=True)
def observables(kern, q, qd, force_state, l_del, ld_del, lam, use_delay, offset):
    """What a state shows, in one compiled call (one dispatch instead of one per part):
    node positions and velocities (N, 2) m, m/s; the palate contact force on each node
    (N, 2) N; the jaw point ``offset`` (2,) m from the condyle (:func:`kinematics.jaw_point`); per
    fibre (n_fibres,) the length l (m), lengthening rate (m/s), the activation A of eq. (1)
    (m) from the delayed ``l_del``, ``ld_del`` (``use_delay``; else from the current l,
    ldot) and the tension (N) from the filtered active force ``force_state``
    (:func:`vocaltract.physics.muscles.fibre_tension`)."""
    x, v, _ = kinematics.node_states(kern, q, qd)
    fc = np.zeros_like(x)
    contact_nodal(kern, x, fc)
    length, rate = kinematics.fibre_kinematics(kern, q, qd)
    if use_delay:
        act = muscles.activation(l_del, ld_del, lam, kern.mu)
    else:
        act = muscles.activation(length, rate, lam, kern.mu)
    tension = muscles.fibre_tension(force_state, length, rate, kern.l_rest, kern.fv,
                                    kern.k_p, kern.passive_width)
    return x, v, fc, kinematics.jaw_point(kern, q, offset), length, rate, act, tension
