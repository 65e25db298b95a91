"""The two-step factor analysis (paper Sec. II A) on synthetic lambdas of known structure.

The synthetic corpus is built as mean + known regression on three predictors + three known
principal components (with scores independent of the predictors) + small isotropic noise,
so the directions, score SDs and variance fractions the analysis must recover are known
from the construction, not from the code under test.
"""

import numpy as np
import pytest

from vocaltract.inversion.cocontraction import cocontraction_direction
from vocaltract.inversion.factors import (FactorAnalysisError, identify_tongue_commands,
                                          two_step_factor_analysis)

N, M = 4000, 36


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@pytest.fixture(scope="module")
def synthetic():
    rng = np.random.default_rng(1998)
    mean = rng.uniform(0.02, 0.08, M)
    # correlated predictors (jaw opening rad, protrusion m, larynx m)
    x_sd = np.array([0.05, 1e-3, 3e-3])
    corr = np.array([[1.0, 0.3, -0.2], [0.3, 1.0, 0.1], [-0.2, 0.1, 1.0]])
    X = rng.multivariate_normal(np.zeros(3), corr * np.outer(x_sd, x_sd), N) + [0.1, 0.0, -0.05]
    B = rng.normal(size=(3, M))
    B *= (np.array([4e-3, 3e-3, 2e-3]) / x_sd / np.linalg.norm(B, axis=1))[:, None]
    # tongue PCs: orthonormal, deliberately NOT orthogonal to the regression directions
    U, _ = np.linalg.qr(rng.normal(size=(M, 3)))
    U = U.T
    pc_sd = np.array([6e-3, 4e-3, 2.5e-3])
    scores = rng.normal(size=(N, 3)) * pc_sd
    noise_sd = 2e-4
    L = mean + (X - X.mean(0)) @ B + scores @ U + rng.normal(scale=noise_sd, size=(N, M))
    return dict(L=L, X=X, B=B, U=U, pc_sd=pc_sd, x_sd=x_sd, corr=corr, noise_sd=noise_sd,
                mean=mean, scores=scores)


def test_regression_directions_and_sds(synthetic):
    s = synthetic
    fa = two_step_factor_analysis(s["L"], s["X"])
    for k in range(3):
        cos = _unit(s["B"][k]) @ fa.regression_directions[k]
        # sampling error of B from the tongue scores: angle ~ 0.1 rad at N = 4000
        assert cos > 0.99, (k, cos)           # sign too: + = the predictor increasing
    # SD_k = |B_k| std(x_k): 4, 3, 2 mm by construction
    np.testing.assert_allclose(fa.regression_sd, [4e-3, 3e-3, 2e-3], rtol=0.05)
    np.testing.assert_allclose(np.linalg.norm(fa.regression_directions, axis=1), 1.0)


def test_residual_pcs_recovered_in_variance_order(synthetic):
    s = synthetic
    fa = two_step_factor_analysis(s["L"], s["X"])
    for j in range(3):
        assert abs(fa.pc_directions[j] @ s["U"][j]) > 0.995, j
    np.testing.assert_allclose(fa.pc_sd, s["pc_sd"], rtol=0.05)


def test_variance_fractions_match_construction(synthetic):
    s = synthetic
    fa = two_step_factor_analysis(s["L"], s["X"])
    cov_x = s["corr"] * np.outer(s["x_sd"], s["x_sd"])
    reg_var = np.trace(s["B"].T @ cov_x @ s["B"])
    tongue_var = np.sum(s["pc_sd"] ** 2)
    total = reg_var + tongue_var + M * s["noise_sd"] ** 2
    f = fa.variance_fraction
    assert f["jaw_larynx"] == pytest.approx(reg_var / total, rel=0.05)
    # the three PCs also soak up the noise along their directions
    assert f["tongue"] == pytest.approx((tongue_var + 3 * s["noise_sd"] ** 2) / total, rel=0.05)
    assert f["together"] == pytest.approx(f["jaw_larynx"] + f["tongue"])
    assert f["together"] < 1.0
    np.testing.assert_allclose(fa.mean, s["L"].mean(0))


def test_regression_and_pca_blocks_are_uncorrelated(synthetic):
    """The residual that the PCA sees carries no linear trace of the predictors."""
    s = synthetic
    fa = two_step_factor_analysis(s["L"], s["X"])
    resid = (s["L"] - fa.mean) - (s["X"] - fa.predictor_mean) @ fa.coef
    cross = (s["X"] - s["X"].mean(0)).T @ resid
    assert np.max(np.abs(cross)) < 1e-9 * np.max(np.abs(s["X"])) * np.max(np.abs(resid)) * N


def test_degenerate_inputs_are_refused():
    rng = np.random.default_rng(0)
    L = rng.normal(size=(50, M))
    X = rng.normal(size=(50, 3))
    with pytest.raises(FactorAnalysisError, match="no variance"):
        two_step_factor_analysis(L, np.column_stack([X[:, :2], np.ones(50)]))
    with pytest.raises(FactorAnalysisError, match="collinear"):
        two_step_factor_analysis(L, np.column_stack([X[:, :2], X[:, 0] + 2 * X[:, 1]]))
    with pytest.raises(FactorAnalysisError, match="too few"):
        two_step_factor_analysis(L[:5], X[:5])
    bad = L.copy()
    bad[3, 4] = np.nan
    with pytest.raises(FactorAnalysisError, match="finite"):
        two_step_factor_analysis(bad, X)
    with pytest.raises(FactorAnalysisError, match="share n"):
        two_step_factor_analysis(L, X[:40])


def test_tongue_pcs_named_by_their_landmark():
    # PC0 mostly moves TT down, PC1 mostly TB forward, PC2 mostly TD up; every PC moves all
    # three a little (columns: TD y, TT y, TB x)
    effects = np.array([[0.5, -4.0, 1.0],
                        [1.0, 0.8, 3.0],
                        [2.5, 1.0, -1.2]]) * 1e-3
    pc_of, signs = identify_tongue_commands(effects)
    assert pc_of == (2, 0, 1)       # dorsum <- PC2, tip <- PC0, body <- PC1
    np.testing.assert_array_equal(signs, [1.0, -1.0, 1.0])
    with pytest.raises(FactorAnalysisError):
        identify_tongue_commands(np.ones((2, 3)))


# ---------------------------------------------------------------------- cocontraction
A_SAT = 0.016                     # m: ln(1 + f_max / rho) / c with rho = f_max / 5, c = 112 /m


def _coupled_activations(rng, coupling=0.3):
    """A synthetic static activation Jacobian: -I (lowering lambda_i activates fibre i) plus a
    random coupling through the posture."""
    return -np.eye(M) + coupling * rng.normal(size=(M, M)) / np.sqrt(M)


def _linearised(R, a0, v):
    """Activation gains g = R v over 0 -> 100 % (the direction scaled to where its first fibre
    reaches A_SAT) and that scale."""
    g = R @ v
    scale = np.min((A_SAT - a0)[g > 0] / g[g > 0])
    return scale * g, scale


def test_cocontraction_in_the_residual_space_raises_every_force():
    """The paper's cocontraction: orthogonal to the commands, every fibre's activation (so its
    force) rises from neutral to 100 %, and every fibre, slack ones included, is active at
    25 %. Checked on the linear model directly."""
    rng = np.random.default_rng(3)
    A = _unit(rng.normal(size=(6, M)))
    R = _coupled_activations(rng)
    a0 = rng.uniform(-2e-3, 4e-3, M)                    # some fibres slack by up to 2 mm
    res = cocontraction_direction(A, R, a0, np.full(M, A_SAT))
    v = res.direction
    assert res.in_residual_space and res.binding == ()
    assert np.linalg.norm(v) == pytest.approx(1.0)
    assert np.max(np.abs(A @ v)) < 1e-9 and res.max_overlap < 1e-9
    g, _ = _linearised(R, a0, v)
    assert np.all(g > 0)
    assert np.all(a0 + 0.25 * g > 0), (a0 + 0.25 * g).min()


def test_least_motion_cocontraction_moves_no_more_than_the_largest_margin_one():
    """With a landmark Jacobian G the direction stays in the residual space and raises every
    force, and its linearised landmark motion at 100 % is no larger than that of the
    largest-margin direction (a feasible point of the least-motion programme)."""
    rng = np.random.default_rng(11)
    A = _unit(rng.normal(size=(6, M)))
    R = _coupled_activations(rng)
    a0 = rng.uniform(-1e-3, 3e-3, M)
    G = rng.normal(size=(10, M)) * np.linspace(0.05, 1.0, M)
    widest = cocontraction_direction(A, R, a0, np.full(M, A_SAT)).direction
    least = cocontraction_direction(A, R, a0, np.full(M, A_SAT), G)
    assert least.in_residual_space and np.max(np.abs(A @ least.direction)) < 1e-9
    g, _ = _linearised(R, a0, least.direction)
    assert np.all(g > 0) and np.all(a0 + 0.25 * g > 0)

    def motion(v):
        return np.max(np.abs(G @ v)) * _linearised(R, a0, v)[1]
    assert motion(least.direction) <= motion(widest) * (1 + 1e-6)
    assert motion(least.direction) < 0.9 * motion(widest)     # and G is uneven enough to gain
    assert least.motion_m == pytest.approx(motion(least.direction), rel=1e-6)


def test_cocontraction_outside_the_residual_space_names_the_binding_fibre():
    """A command with no negative entry, a = e_0 + 0.01 (1 - e_0), and activations that only
    rise when lambda falls (R = -I): any v orthogonal to a that lowers lambda_1..35 raises
    lambda_0 (Gordan), so fibre 0 alone binds; the nearest direction still raises every
    force."""
    a = np.full(M, 0.01)
    a[0] = 1.0
    R = -np.eye(M)
    a0 = np.full(M, 1e-3)
    res = cocontraction_direction(a[None, :], R, a0, np.full(M, A_SAT),
                                  fibre_names=[f"F{i}" for i in range(M)])
    assert not res.in_residual_space and res.best_margin_m <= 0
    assert res.binding == (0,) and "(binding: F0)" in res.method
    g, _ = _linearised(R, a0, res.direction)
    assert np.all(g > 0) and np.all(a0 + 0.25 * g > 0)
    assert 0 < res.max_overlap < 1


def test_cocontraction_impossible_is_an_error():
    """A fibre whose static activation does not depend on lambda (a zero row of R) cannot be
    made to pull harder by any direction."""
    rng = np.random.default_rng(5)
    R = _coupled_activations(rng)
    R[5] = 0.0
    with pytest.raises(FactorAnalysisError, match="cocontraction"):
        cocontraction_direction(_unit(rng.normal(size=(6, M))), R, np.full(M, 1e-3),
                                np.full(M, A_SAT))
