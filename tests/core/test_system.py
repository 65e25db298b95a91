"""The coupled equations of motion (A5)-(A7) against mechanics that hold for any geometry."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vocaltract.physics import bones, contact, inertia, kinematics, linearisation, motion
from vocaltract.physics.model import Model


@pytest.fixture(scope="module")
def model():
    return Model.from_config()


@pytest.fixture(scope="module")
def free_model():
    """Muscles play no part below; damping off so that energy is conserved."""
    return Model.from_config(overrides={"tongue": {"rayleigh_beta_s": 0.0}})


def poses(model, count=5, seed=1):
    """Random configurations around rest: jaw, hyoid and tongue displaced."""
    rng = np.random.default_rng(seed)
    k = model.kernel
    for _ in range(count):
        q = model.rest_configuration()
        q[:k.ij] += rng.normal(scale=1e-3, size=k.ij)
        q[k.ij:k.ij + 2] += rng.uniform([-3e-3, -0.3], [6e-3, 0.1])
        q[k.ih:k.ih + 3] += rng.uniform([-3e-3, -3e-3, -0.3], [3e-3, 3e-3, 0.3])
        q[k.il] += rng.uniform(-5e-3, 5e-3)
        yield q


def test_mass_matrix_symmetric_positive_definite(model):
    for q in poses(model):
        m = inertia.mass_matrix(model.kernel, q)
        assert np.allclose(m, m.T, rtol=0, atol=1e-15)
        assert np.linalg.eigvalsh(m).min() > 0
        # M(Q) a computed without assembling M agrees with the assembled matrix
        a = np.linspace(-1, 1, model.ndof)
        assert np.allclose(motion.mass_times(model.kernel, q, a), m @ a, rtol=1e-12,
                           atol=1e-15)


def test_jaw_inertia_is_eq_a1(model):
    """The jaw block of M(Q), less the tongue's share, is the matrix (A1)."""
    k, g = model.kernel, model.geometry
    for q in poses(model):
        m = inertia.mass_matrix(k, q)
        tongue_only = m - inertia.mass_matrix(k._replace(m_jaw=0.0, i_jaw_com=0.0), q)
        a1 = bones.jaw_mass_matrix(q[k.ij:k.ij + 2], np.asarray(g.jaw_com) - g.jaw_condyle,
                                   model.params["jaw"]["mass_kg"],
                                   model.params["jaw"]["inertia_about_condyle_kg_m2"],
                                   g.jaw_theta, g.jaw_a1, g.jaw_a2)
        assert np.allclose(tongue_only[k.ij:k.ij + 2, k.ij:k.ij + 2], a1, rtol=1e-12)


def test_attached_nodes_follow_their_bone(model):
    """Jaw nodes move rigidly on the articular surface; hyoid nodes rigidly with the hyoid."""
    k, g = model.kernel, model.geometry
    x_rest = np.asarray(g.nodes)
    for q in poses(model):
        x = model.node_positions_q(q)
        x0, alpha = q[k.ij:k.ij + 2]
        th = g.jaw_theta
        e = np.array([np.cos(th), np.sin(th)])
        n = np.array([-np.sin(th), np.cos(th)])
        condyle = g.jaw_condyle + x0 * e + (g.jaw_a1 * x0 ** 3 + g.jaw_a2 * x0 ** 2) * n
        rot = np.array([[np.cos(alpha), -np.sin(alpha)], [np.sin(alpha), np.cos(alpha)]])
        want = condyle + (x_rest[g.jaw_nodes] - g.jaw_condyle) @ rot.T
        assert np.allclose(x[g.jaw_nodes], want, atol=1e-15)
        ah = q[k.ih + 2]
        rot = np.array([[np.cos(ah), -np.sin(ah)], [np.sin(ah), np.cos(ah)]])
        want = q[k.ih:k.ih + 2] + (x_rest[g.hyoid_nodes] - g.hyoid_com) @ rot.T
        assert np.allclose(x[g.hyoid_nodes], want, atol=1e-15)
        # distances between nodes of one bone are those at rest
        for nodes in (g.jaw_nodes, g.hyoid_nodes):
            d = np.linalg.norm(x[nodes][:, None] - x[nodes][None], axis=-1)
            d0 = np.linalg.norm(x_rest[nodes][:, None] - x_rest[nodes][None], axis=-1)
            assert np.allclose(d, d0, atol=1e-14)


def christoffel_terms(model, q, qd, h=1e-6):
    """dM/dQ by central differences; returns C(Q, Qdot) (Christoffel) and Mdot."""
    k, n = model.kernel, model.ndof
    dm = np.empty((n, n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        dm[:, :, i] = (inertia.mass_matrix(k, q + e) - inertia.mass_matrix(k, q - e)) / (2 * h)
    c = 0.5 * (np.einsum("ijk,k->ij", dm, qd) + np.einsum("ikj,k->ij", dm, qd)
               - np.einsum("jki,k->ij", dm, qd))
    return c, np.einsum("ijk,k->ij", dm, qd)


def test_velocity_terms_are_christoffel(free_model):
    """C(Q, Qdot) Qdot of the kernel equals the Christoffel form built from M(Q) alone,
    and Mdot - 2C is skew-symmetric."""
    k = free_model.kernel
    rng = np.random.default_rng(3)
    for q in poses(free_model, count=2):
        qd = rng.normal(scale=0.05, size=free_model.ndof)
        qd[k.ij + 1] = 3.0
        qd[k.ih + 2] = -4.0
        c, mdot = christoffel_terms(free_model, q, qd)
        g0, _ = motion.passive_forces(k, q, np.zeros_like(qd), False)
        g1, _ = motion.passive_forces(k, q, qd, False)
        kernel_cqd = g0 - g1
        assert np.allclose(kernel_cqd, c @ qd, rtol=1e-6, atol=1e-7 * np.abs(c @ qd).max())
        skew = mdot - 2 * c
        assert np.abs(skew + skew.T).max() < 1e-6 * np.abs(skew).max()


def test_energy_is_conserved_without_muscles_and_damping(free_model):
    """Free motion (gravity, elasticity, contact; no muscles, no damping) conserves the
    total energy, checked with an accurate explicit integrator of the model's own ODE."""
    k, n = free_model.kernel, free_model.ndof

    def f(t, y):
        gen, _ = motion.passive_forces(k, y[:n], y[n:], True)
        return np.concatenate([y[n:], np.linalg.solve(inertia.mass_matrix(k, y[:n]), gen)])

    y0 = np.concatenate([free_model.rest_configuration(), np.zeros(n)])
    y0[n + k.ij + 1] = 0.5       # jaw rotation rate, rad/s
    y0[n + k.ih] = 0.05          # hyoid velocity, m/s
    y0[n + 1:n + k.ij:2] += 0.1  # tongue nodes upwards, m/s
    sol = solve_ivp(f, (0.0, 0.3), y0, method="DOP853", rtol=1e-9, atol=1e-12)
    energies = np.array([motion.energy(k, y[:n], y[n:]) for y in sol.y.T])
    kinetic0 = 0.5 * y0[n:] @ motion.mass_times(k, y0[:n], y0[n:])
    moved = np.ptp(sol.y[:n], axis=1).max()
    assert moved > 1e-3                           # it really moved
    assert np.ptp(energies) < 0.01 * kinetic0     # < 1 % of the energy in motion


def test_contact_force_is_normal_and_stops_penetration(model):
    k = model.kernel
    # nodes placed behind every wall segment's midpoint: force along the segment normal
    mid = 0.5 * (k.seg_a + k.seg_b)
    inside = mid[1:-1] - 1e-3 * k.seg_n[1:-1]
    out = np.zeros_like(inside)
    contact.contact_forces(inside, k.seg_a, k.seg_b, k.seg_n, k.k_contact, k.contact_width,
                           k.contact_cutoff, out)
    tangents = (k.seg_b - k.seg_a)[1:-1]
    tangents /= np.linalg.norm(tangents, axis=1)[:, None]
    assert np.all(np.einsum("ij,ij->i", out, k.seg_n[1:-1]) > 0)
    assert np.abs(np.einsum("ij,ij->i", out, tangents)).max() < 1e-12
    # a node in front of the wall feels nothing
    out[:] = 1.0
    contact.contact_forces(mid[1:-1] + 1e-3 * k.seg_n[1:-1], k.seg_a, k.seg_b, k.seg_n,
                           k.k_contact, k.contact_width, k.contact_cutoff, out)
    assert np.all(out == 0.0)


def test_tongue_thrown_upwards_stops_at_the_palate():
    """Energy bound: a tongue thrown at the palate penetrates at most sqrt(2 T0 / k) + w,
    with T0 its kinetic energy; contact forces have no tangential part. (Silent muscles and
    no fibre tissue viscosity, so that nothing but the tongue's own damping brakes it.)"""
    model = Model.from_config(overrides={"muscle": {"viscosity_time_s": 0.0}})
    k, n = model.kernel, model.ndof
    lam = model.rest_lengths() + 0.05            # muscles silent
    qd = np.zeros(n)
    qd[1:k.ij:2] = 1.5                           # every free node upwards at 1.5 m/s
    state = model.state_from(model.rest_configuration(), qd)
    t0 = 0.5 * qd @ motion.mass_times(k, state.y[:n], qd)
    bound = np.sqrt(2 * t0 / k.k_contact) + k.contact_width
    deepest, touched = 0.0, False
    for _ in range(60):
        state = model.step(state, lam)
        x = model.node_positions(state)
        fc = model.contact_forces(state)
        for i in np.flatnonzero(np.linalg.norm(fc, axis=1) > 0):
            c, s, _ = contact.closest_point(x[i], k.seg_a, k.seg_b, k.seg_n)
            touched = True
            deepest = max(deepest, -s)
            direction = (c - x[i]) / np.linalg.norm(c - x[i])
            assert abs(fc[i, 0] * direction[1] - fc[i, 1] * direction[0]) < 1e-9
    assert touched
    assert deepest < bound


def test_fibre_jacobian_and_rates_match_finite_differences(model):
    """J_l = dl/dQ and ldot = J_l Qdot, against central differences of the lengths."""
    k = model.kernel
    rng = np.random.default_rng(5)
    for q in poses(model, count=2):
        jl = kinematics.fibre_jacobian(k, q)
        h = 1e-7
        fd = np.empty_like(jl)
        for i in range(model.ndof):
            e = np.zeros(model.ndof)
            e[i] = h
            lp, _ = kinematics.fibre_kinematics(k, q + e, np.zeros_like(q))
            lm, _ = kinematics.fibre_kinematics(k, q - e, np.zeros_like(q))
            fd[:, i] = (lp - lm) / (2 * h)
        assert np.allclose(jl, fd, atol=1e-6)
        qd = rng.normal(size=model.ndof)
        _, rate = kinematics.fibre_kinematics(k, q, qd)
        assert np.allclose(rate, jl @ qd, atol=1e-12)


def test_muscle_model_shapes():
    """Eq. (2) saturates at f_max; fv ~ 1 isometric, < 1 shortening, > 1 lengthening,
    and the slow curve falls faster with shortening speed than the fast one."""
    from vocaltract.physics import muscles

    rho, c, f_max = np.array([10.0]), 112.0, np.array([50.0])
    assert muscles.active_force(np.array([0.0]), rho, c, f_max)[0] == 0.0
    assert muscles.active_force(np.array([0.005]), rho, c, f_max)[0] == pytest.approx(
        10.0 * (np.exp(0.56) - 1.0))
    assert muscles.active_force(np.array([1.0]), rho, c, f_max)[0] == 50.0
    params = Model.from_config().params["muscle"]["force_velocity"]
    fv = {name: np.array([[p[k] for k in ("f1", "f2", "f3", "f4", "f5")]])
          for name, p in params.items()}
    one = np.ones(1)
    for name in fv:
        assert muscles.force_velocity(0.0 * one, one, fv[name])[0] == pytest.approx(1.0,
                                                                                    abs=0.01)
        assert muscles.force_velocity(-0.5 * one, one, fv[name])[0] < 0.9
        assert muscles.force_velocity(0.5 * one, one, fv[name])[0] > 1.05
        assert muscles.force_velocity(-100.0 * one, one, fv[name])[0] >= 0.0
    assert (muscles.force_velocity(-1.0 * one, one, fv["slow"])[0]
            < muscles.force_velocity(-1.0 * one, one, fv["fast"])[0])


@pytest.mark.parametrize("order", ["natural", "columns"])
def test_envelope_factor_solves_the_newton_matrix(order):
    """The envelope LDL^T factor of the Newton matrix (12 x 16 mesh, a moving, loaded
    state), in the natural order and column by column, solves it as numpy's dense solver
    does: the envelope of :func:`linearisation.newton_pattern` holds every nonzero of the
    renumbered matrix; the column order's envelope is the smaller (12 rows < 16 columns)."""
    from vocaltract.physics import envelope
    m = Model.from_config(12, 16)
    k = m.kernel
    rng = np.random.default_rng(3)
    q = m.rest_configuration() + 1e-4 * rng.standard_normal(k.ndof)
    qd = 1e-2 * rng.standard_normal(k.ndof)
    natural = np.arange(k.ndof)
    s = linearisation.newton_matrix(k, q, qd, np.full(k.n_fibres, 2.0), 2e-3 / 3, natural)
    perm = natural if order == "natural" else linearisation.column_order(k, 16)
    assert np.array_equal(np.sort(perm), natural)          # a renumbering of every DOF
    pos = np.empty_like(perm)
    pos[perm] = natural
    renumbered = linearisation.newton_matrix(k, q, qd, np.full(k.n_fibres, 2.0), 2e-3 / 3, pos)
    assert np.allclose(renumbered, s[np.ix_(perm, perm)], rtol=0.0, atol=1e-12 * np.abs(s).max())
    pattern = linearisation.newton_pattern(k)
    first, ptr = envelope.envelope(pattern, k.ndof, perm)
    rows, cols = np.nonzero(np.tril(renumbered))
    assert np.all(cols >= first[rows])                    # nothing outside the envelope
    low, diag = np.zeros(ptr[-1]), np.zeros(k.ndof)
    assert envelope.factor(renumbered, first, ptr, low, diag)
    b = rng.standard_normal(k.ndof)
    x = envelope.solve(perm, first, ptr, low, diag, b)
    assert np.allclose(x, np.linalg.solve(s, b), rtol=1e-9, atol=1e-12 * np.abs(x).max())
    assert ptr[-1] < 0.2 * k.ndof ** 2                     # and it is sparse
    if order == "columns":
        assert ptr[-1] < envelope.envelope(pattern, k.ndof)[1][-1]
        assert envelope.smallest(pattern, k.ndof, [natural, perm]) is perm


def test_envelope_and_dense_newton_matrices_give_the_same_motion():
    """The Newton matrix form changes the iteration, not the solution: 0.3 s of the
    benchmark input on the 12 x 16 mesh with the dense inverse and with the envelope
    factor agree to a few Newton tolerances (1e-8 m)."""
    from vocaltract.analysis import bench
    runs = []
    for threshold in (0, 10 ** 9):
        m = Model.from_config(12, 16, overrides={
            "integrator": {"newton_envelope_min_dof": threshold}})
        assert m.envelope == (threshold == 0)
        runs.append(m.simulate(bench.cyclic_input(m), 0.3, record_every=10).nodes)
    assert np.abs(runs[0] - runs[1]).max() < 1e-7


def test_observables_are_the_parts_of_the_dynamics(model):
    """motion.observables (the simulator's one call per published state) against the
    generalised-force path (contact forces of ``dynamics``), the kinematics and eq. (1)."""
    k, n = model.kernel, model.ndof
    rng = np.random.default_rng(4)
    for q in poses(model, count=3, seed=5):
        q[:k.ij] += 15e-3 * (np.arange(k.ij) % 2)      # nodes pushed up into the palate
        qd = rng.normal(scale=0.05, size=n)
        force_state = rng.uniform(0.0, 2.0, size=k.n_fibres)
        lam = model.rest_lengths() - rng.uniform(0.0, 4e-3, size=k.n_fibres)
        l_del = model.rest_lengths() * rng.uniform(0.9, 1.1, size=k.n_fibres)
        ld_del = rng.normal(scale=0.01, size=k.n_fibres)
        offset = np.asarray(model.geometry.jaw_mn, float) - k.c0
        x, v, fc, mn, length, rate, act, tension = motion.observables(
            k, q, qd, force_state, l_del, ld_del, lam, True, offset)
        _, fc_dynamics = motion.passive_forces(k, q, qd, True)
        assert np.abs(fc_dynamics).max() > 0.0
        np.testing.assert_array_equal(fc, fc_dynamics)
        x_ref, v_ref, _ = kinematics.node_states(k, q, qd)
        np.testing.assert_array_equal(x, x_ref)
        np.testing.assert_array_equal(v, v_ref)
        np.testing.assert_array_equal(mn, model.landmarks_q(q)["MN"])
        np.testing.assert_array_equal((length, rate), kinematics.fibre_kinematics(k, q, qd))
        # eq. (1): A = [l(t - d) - lambda + mu ldot(t - d)]^+
        np.testing.assert_allclose(act, np.maximum(l_del - lam + k.mu * ld_del, 0.0),
                                   rtol=0, atol=1e-15)
        assert np.all(tension >= 0.0)
