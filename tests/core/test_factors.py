"""The two-step factor analysis (paper Sec. II A) on synthetic lambdas of known structure.

The synthetic corpus is built as mean + known regression on three predictors + three known
principal components (with scores independent of the predictors) + small isotropic noise,
so the directions, score SDs and variance fractions the analysis must recover are known
from the construction, not from the code under test.
"""

import numpy as np
import pytest

from vocaltract.factors import (FactorAnalysisError, cocontraction_direction,
                                identify_tongue_commands, two_step_factor_analysis)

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


def test_cocontraction_direction_lowers_every_lambda_off_the_commands():
    rng = np.random.default_rng(3)
    A = _unit(rng.normal(size=(6, M)))
    v, method = cocontraction_direction(A)
    assert "all-ones" in method
    assert np.linalg.norm(v) == pytest.approx(1.0)
    assert np.max(np.abs(A @ v)) < 1e-12
    assert np.all(v < 0)


def test_cocontraction_falls_back_to_the_linear_programme():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(6, M))
    A[0] += rng.uniform(0, 2) * np.linspace(0, 2, M)   # projected -1 gets a positive part
    qa, _ = np.linalg.qr(A.T)
    first = -(np.eye(M) - qa @ qa.T) @ np.ones(M)
    assert np.max(first) > 0                           # so the first choice is not valid
    v, method = cocontraction_direction(A)
    assert "linear programme" in method
    assert np.max(np.abs(A @ v)) < 1e-10
    assert np.all(v < 0)


def test_cocontraction_closest_to_orthogonal_when_orthogonal_is_impossible():
    """A command with no negative entry leaves no orthogonal direction that lowers every
    lambda (Gordan). The least-overlap direction with v_i <= -1 then sits on the bounds:
    -1 / sqrt(M), with |cos| = sum(a) / (|a| sqrt(M))."""
    a = np.full(M, 0.01)
    a[0] = 1.0
    v, method = cocontraction_direction(a[None, :])
    assert "closest to orthogonal" in method
    np.testing.assert_allclose(v, -np.ones(M) / np.sqrt(M), atol=1e-6)
    overlap = a.sum() / (np.linalg.norm(a) * np.sqrt(M))
    assert f"{overlap:.3f}" in method


def test_cocontraction_impossible_is_an_error():
    # a command that sums the first half of the lambdas: no direction orthogonal to it
    # can lower all of them
    A = np.zeros((1, M))
    A[0, :M // 2] = 1.0
    with pytest.raises(FactorAnalysisError, match="cocontraction"):
        cocontraction_direction(A)


def test_least_motion_cocontraction_beats_the_uniform_direction():
    """With a landmark Jacobian G, the QP's direction is still orthogonal to the commands and
    lowers every lambda, and (scaled so its smallest decrease is 1) moves the landmarks no
    more than the uniform direction scaled the same way: the optimum is no worse than a
    feasible point."""
    rng = np.random.default_rng(11)
    A = _unit(rng.normal(size=(6, M)))
    G = rng.normal(size=(10, M)) * np.linspace(0.1, 2.0, M)
    uniform, _ = cocontraction_direction(A)
    v, method = cocontraction_direction(A, G)
    assert "least" in method and "QP" in method
    assert np.max(np.abs(A @ v)) < 1e-9
    assert np.all(v < 0)

    def motion(d):
        return np.linalg.norm(G @ (d / -np.max(d)))
    assert motion(v) <= motion(uniform) * (1 + 1e-3)
    assert motion(v) < 0.9 * motion(uniform)     # and G is uneven enough to gain
