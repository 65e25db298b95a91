"""The hyoid held (an ablation, not the paper): a spring ``0.5 sum k_i (q_h - [G0, 0])_i^2`` on
the three hyoid DOF, against what a spring must do whatever the rest of the model is."""

import numpy as np
import pytest

from vocaltract.physics import inertia, linearisation, motion
from vocaltract.physics.model import Model
from test_system import poses

#: Stiffnesses of the order of the ablation's: N/m (x_Gh, y_Gh) and N m/rad (alpha_h).
K_LIN, K_ROT = 1e5, 20.0


def held(k_lin=K_LIN, k_rot=K_ROT, **more):
    return Model.from_config(overrides={
        "hyoid": {"hold_stiffness_n_per_m": k_lin, "hold_stiffness_n_m_per_rad": k_rot},
        **more})


@pytest.fixture(scope="module")
def free():
    return Model.from_config()


@pytest.fixture(scope="module")
def hold():
    return held()


def spring_energy(q, ih, g0):
    """The added potential (J), written here from its definition."""
    dq = np.array([q[ih] - g0[0], q[ih + 1] - g0[1], q[ih + 2]])
    return 0.5 * (K_LIN * dq[0] ** 2 + K_LIN * dq[1] ** 2 + K_ROT * dq[2] ** 2)


def states(model, count=4, seed=7):
    """Configurations around rest (test_system.poses: the hyoid displaced and rotated), with
    random velocities and filtered muscle forces."""
    rng = np.random.default_rng(seed)
    k = model.kernel
    for q in poses(model, count, seed):
        yield q, rng.normal(scale=0.02, size=k.ndof), rng.uniform(0.0, 3.0, k.n_fibres)


def test_zero_stiffness_changes_nothing(free):
    """Stiffness 0 given explicitly is the configured (free) model, bit for bit: forces, the
    Newton matrix, the energy and the BDF residual's trajectory."""
    zero = held(0.0, 0.0)
    kf, kz = free.kernel, zero.kernel
    natural = np.arange(kf.ndof)
    assert np.all(kf.hyoid_hold == 0.0)
    for q, qd, f in states(free):
        for with_muscles in (False, True):
            a = motion.forces(kf, q, qd, f, with_muscles, True)
            b = motion.forces(kz, q, qd, f, with_muscles, True)
            for x, y in zip(a, b):
                assert np.array_equal(x, y)
        assert np.array_equal(linearisation.newton_matrix(kf, q, qd, f, 1e-3, natural),
                              linearisation.newton_matrix(kz, q, qd, f, 1e-3, natural))
        assert motion.energy(kf, q, qd) == motion.energy(kz, q, qd)
    lam = np.tile(0.95 * free.rest_lengths(), (50, 1))
    ya = free.simulate(lam, 0.05, record_every=10).q
    yb = zero.simulate(lam, 0.05, record_every=10).q
    assert np.array_equal(ya, yb)


def test_spring_force_is_minus_the_gradient_of_its_energy(free, hold):
    """``gen(k) - gen(0)`` is ``-dV/dQ`` of the spring energy by central differences (zero
    off the hyoid); the kernel's energy grows by that V; the Newton matrix's stiffness by
    ``d(-gen)/dQ``, i.e. ``diag(k)`` on q_h."""
    kf, kh = free.kernel, hold.kernel
    h = kh.ih
    natural = np.arange(kf.ndof)
    eps = np.array([1e-6, 1e-6, 1e-5])
    for q, qd, f in states(free):
        extra = (motion.forces(kh, q, qd, f, True, True)[0]
                 - motion.forces(kf, q, qd, f, True, True)[0])
        grad = np.zeros(kh.ndof)
        for c in range(3):
            qp, qm = q.copy(), q.copy()
            qp[h + c] += eps[c]
            qm[h + c] -= eps[c]
            grad[h + c] = (spring_energy(qp, h, kh.g0) - spring_energy(qm, h, kh.g0)) / (
                2 * eps[c])
        assert np.allclose(extra, -grad, rtol=1e-6, atol=1e-9)
        assert np.all(extra[:h] == 0.0) and np.all(extra[h + 3:] == 0.0)
        assert np.isclose(motion.energy(kh, q, qd) - motion.energy(kf, q, qd),
                          spring_energy(q, h, kh.g0), rtol=1e-9, atol=1e-12)
        dk = (linearisation.linearised_matrix(kh, q, qd, f, 0.0, 0.0, 1.0, True, natural)
              - linearisation.linearised_matrix(kf, q, qd, f, 0.0, 0.0, 1.0, True, natural))
        jac = np.zeros((3, 3))
        for c in range(3):
            qp = q.copy()
            qp[h + c] += eps[c]
            jac[:, c] = -(motion.forces(kh, qp, qd, f, True, True)[0][h:h + 3]
                          - motion.forces(kf, qp, qd, f, True, True)[0][h:h + 3]
                          - extra[h:h + 3]) / eps[c]
        assert np.allclose(dk[h:h + 3, h:h + 3], jac, rtol=1e-6, atol=1e-6)
        dk[h:h + 3, h:h + 3] = 0.0
        assert np.all(dk == 0.0)


def test_held_hyoid_conserves_energy():
    """Free motion with the spring (no muscles, no damping) conserves the kernel's total
    energy, spring included, with an accurate explicit integrator of the model's own ODE."""
    from scipy.integrate import solve_ivp
    model = held(2e3, 0.5, tongue={"rayleigh_beta_s": 0.0})
    k, n = model.kernel, model.ndof

    def f(t, y):
        gen, _ = motion.passive_forces(k, y[:n], y[n:], True)
        return np.concatenate([y[n:], np.linalg.solve(inertia.mass_matrix(k, y[:n]), gen)])

    y0 = np.concatenate([model.rest_configuration(), np.zeros(n)])
    y0[n + k.ih] = 0.05          # hyoid velocity, m/s
    y0[n + k.ih + 2] = 2.0       # hyoid rotation rate, rad/s
    sol = solve_ivp(f, (0.0, 0.2), y0, method="DOP853", rtol=1e-9, atol=1e-12)
    energies = np.array([motion.energy(k, y[:n], y[n:]) for y in sol.y.T])
    spring = 0.5 * np.sum(k.hyoid_hold * (sol.y[k.ih:k.ih + 3].T - np.r_[k.g0, 0.0]) ** 2,
                          axis=1)
    kinetic0 = 0.5 * y0[n:] @ motion.mass_times(k, y0[:n], y0[n:])
    assert spring.max() > 0.05 * kinetic0          # the spring takes part
    assert np.ptp(energies) < 0.01 * kinetic0


def test_static_equilibrium_keeps_the_hyoid_within_load_over_k(free):
    """Every fibre shortened to 90 % of its rest length: the free hyoid moves by mm; held,
    its displacement is the load of everything else over k (the free model's hyoid forces at
    the held equilibrium), and it shrinks as 1/k once k dominates the tissue's stiffness."""
    lam = 0.9 * free.rest_lengths()
    moved = {}
    for k_lin in (0.0, K_LIN, 2 * K_LIN):
        model = held(k_lin, K_ROT * k_lin / K_LIN)
        q = model.equilibrium(lam).y[:model.ndof]
        k = model.kernel
        dq = q[k.ih:k.ih + 3] - np.r_[k.g0, 0.0]
        moved[k_lin] = dq
        if k_lin:
            load = free.static_forces(q, lam)[k.ih:k.ih + 3]
            assert np.allclose(k.hyoid_hold * dq, load, rtol=1e-6, atol=1e-8)
            assert np.all(np.abs(dq) <= np.abs(load) / k.hyoid_hold * (1 + 1e-9))
    free_mm = 1e3 * np.hypot(*moved[0.0][:2])
    held_mm = 1e3 * np.hypot(*moved[K_LIN][:2])
    assert free_mm > 1.0 and held_mm < 0.1 * free_mm
    ratio = np.hypot(*moved[2 * K_LIN][:2]) / np.hypot(*moved[K_LIN][:2])
    assert 0.45 < ratio < 0.6
