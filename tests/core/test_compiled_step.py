"""The compiled model object and the pieces of the fast step, each against an independent
form of what it computes: the named tuple it wraps, a full scan of the wall, numpy's
formulas, numpy's inverse, the secant condition, the linearity of eq. (A7)'s terms."""

import pickle

import numpy as np
import pytest
from numba import njit

from vocaltract.physics import contact, envelope, integrate, motion, muscles
from vocaltract.physics.compiled import compiled
from vocaltract.physics.integrate import Newton
from vocaltract.physics.model import Model


@pytest.fixture(scope="module")
def model():
    return Model.from_config()


@njit(cache=True)
def _read(record):
    return record.ndof, record.x0[0]


def test_the_compiled_kernel_shares_the_named_tuples_arrays(model):
    """Compiled code and Python read the same arrays and numbers; an array changed in place
    is seen by both; a pickled kernel and a replaced field give working objects."""
    k = model.kernel
    ndof, x00 = _read(k)
    assert ndof == k.ndof == k.view.ndof and x00 == k.view.x0[0]
    saved = k.x0[0]
    try:
        k.view.x0[0] = saved + 1.0
        assert _read(k)[1] == saved + 1.0
    finally:
        k.view.x0[0] = saved
    again = pickle.loads(pickle.dumps(k))
    assert _read(again) == _read(k) and np.array_equal(again.x0, k.x0)
    lighter = k._replace(m_jaw=0.5 * k.m_jaw)
    assert lighter.m_jaw == 0.5 * k.m_jaw and k.m_jaw == k.view.m_jaw
    assert lighter.x0 is k.x0                                    # the others shared


def test_the_wall_grid_gives_the_full_scans_contact(model):
    """:func:`contact.kernel_contact` (candidate segments and free cells of the grid) equals
    :func:`contact.node_contact` (every segment) exactly, at random points around the
    tongue, behind the wall and beyond the grid."""
    k = model.kernel
    x = model.node_positions(model.rest_state())
    rng = np.random.default_rng(7)
    lo, hi = x.min(axis=0) - 0.04, x.max(axis=0) + 0.04
    points = lo + (hi - lo) * rng.random((6000, 2))
    points[:50] = k.grid_origin - 0.01 * rng.random((50, 2))    # outside the grid
    touching = 0
    for px, py in points:
        full = contact.node_contact(px, py, k.seg_a, k.seg_b, k.seg_n, k.k_contact,
                                    k.contact_width, k.contact_cutoff)
        assert contact.kernel_contact(k, px, py) == full
        touching += full[0] != 0.0 or full[1] != 0.0
    assert 500 < touching < 5500                  # both cases are well represented
    assert 0 < k.grid_free.sum() < k.grid_free.size


@njit(cache=True)
def _rounded_plus(x, width):
    z = x / width
    return width * (np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z))))


def test_softplus_shortcuts_are_exact():
    """:func:`muscles.smooth_plus` equals ``w (max(z, 0) + log1p(exp(-|z|)))`` to within an
    ulp (an exp of the math library's vector or scalar form), also where it skips the
    transcendental calls (|z| > 36)."""
    width = 5e-5
    x = width * np.concatenate([np.linspace(-80.0, 80.0, 4001), [-36.0, 36.0, 0.0]])
    got = muscles.smooth_plus(x, width)
    assert np.allclose(got, _rounded_plus(x, width), rtol=4e-16, atol=0.0)
    z = x / width
    assert np.allclose(got, width * (np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))),
                       rtol=4e-16, atol=0.0)


def test_fibre_tension_is_its_parts(model):
    """The one-pass tension equals force x fv + passive tension computed with numpy from
    the formulas of :mod:`muscles` (Sec. I C)."""
    k = model.kernel
    rng = np.random.default_rng(2)
    m = k.n_fibres
    force = rng.uniform(-1.0, 5.0, m)
    length = k.l_rest * rng.uniform(0.8, 1.2, m)
    rate = rng.uniform(-0.2, 0.2, m)
    fv = k.fv
    v = rate / k.l_rest

    def plus(x, w):
        return w * (np.maximum(x / w, 0.0) + np.log1p(np.exp(-np.abs(x / w))))
    factor = plus(fv[:, 0] + fv[:, 1] * np.arctan(fv[:, 2] + fv[:, 3] * v) + fv[:, 4] * v,
                  muscles.FV_ROUNDING)
    expected = np.maximum(force, 0.0) * factor + k.k_p * plus(length - k.l_rest,
                                                               k.passive_width)
    got = muscles.fibre_tension(force, length, rate, k.l_rest, fv, k.k_p, k.passive_width)
    assert np.allclose(got, expected, rtol=1e-14, atol=1e-14)


def test_weighted_dynamics_is_linear_in_its_two_terms(model):
    """``dynamics(c_m, c_g) = c_m M(Q) a + c_g gen``: its two terms from the dense mass
    matrix of eq. (A5) and the forces alone, at a moving, loaded state with contact."""
    from vocaltract.physics import inertia
    k = model.kernel
    rng = np.random.default_rng(5)
    q = model.rest_configuration() + 1e-3 * rng.standard_normal(k.ndof)
    qd = 1e-2 * rng.standard_normal(k.ndof)
    a = rng.standard_normal(k.ndof)
    force = rng.uniform(0.0, 3.0, k.n_fibres)
    gen, _, _ = motion.forces(k, q, qd, force, True, True)
    mass = inertia.mass_matrix(k, q)
    # the velocity terms of gen do not depend on a: M a is the difference of two calls
    both, _, _, _ = motion.dynamics(k, q, qd, force, a, 0.7, -0.3, True, True)
    zero, _, _, _ = motion.dynamics(k, q, qd, force, np.zeros(k.ndof), 0.7, -0.3, True, True)
    assert np.allclose(both - zero, 0.7 * mass @ a, rtol=1e-9, atol=1e-9 * np.abs(mass @ a).max())
    assert np.allclose(zero, -0.3 * gen, rtol=1e-9, atol=1e-12 * np.abs(gen).max())


def test_dense_inverse_of_the_envelope_code_is_numpys():
    """:func:`envelope.inverse` of a symmetric positive definite matrix is numpy's; an
    indefinite one is refused."""
    rng = np.random.default_rng(4)
    a = rng.standard_normal((40, 40))
    s = a @ a.T + 40.0 * np.eye(40)
    out = np.zeros_like(s)
    assert envelope.inverse(s, out)
    assert np.allclose(out, np.linalg.inv(s), rtol=1e-10, atol=1e-13)
    assert not envelope.inverse(s - 100.0 * np.eye(40), out)


@pytest.mark.parametrize("form", ["dense", "envelope"])
def test_broyden_update_meets_the_secant_condition(form):
    """After :func:`integrate.broyden_update` the kept inverse maps the residual change to
    the step: ``H dres = du`` (both Newton matrix forms)."""
    rng = np.random.default_rng(9)
    n = 12
    a = rng.standard_normal((n, n))
    s = a @ a.T + n * np.eye(n)
    if form == "dense":
        nw = integrate.newton_state(n)
        nw.jinv[:, :] = np.linalg.inv(s)
    else:
        pattern = [np.arange(n)]
        nw = integrate.newton_state(n, pattern, 4)
        assert envelope.factor(s, nw.first, nw.ptr, nw.low, nw.diag)
    res_prev = rng.standard_normal(n)
    du = -integrate.apply_inverse(nw, res_prev, False)
    res = rng.standard_normal(n)
    z = integrate.apply_inverse(nw, res, False)
    z_new = integrate.broyden_update(nw, du, z, res, res - res_prev)
    assert np.allclose(integrate.apply_inverse(nw, res - res_prev, False), du,
                       rtol=1e-10, atol=1e-12)
    assert np.allclose(z_new, integrate.apply_inverse(nw, res, False), rtol=1e-10,
                       atol=1e-12)


def test_newton_record_fields_are_the_named_tuples():
    nw = integrate.newton_state(5)
    assert list(Newton._fields) == list(nw.view._fields)
    assert compiled(nw.view).jinv is nw.jinv
