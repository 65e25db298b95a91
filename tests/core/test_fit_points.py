"""Inversion of observed tongue-surface points (issue 27, part 3): each test checks a property
that the problem predicts, recomputed here from the model (node positions, static forces),
not from the fitter's own figures."""

import numpy as np
import pytest
import yaml

from vocaltract.inversion import corpus
from vocaltract.inversion.fit import Fitter
from vocaltract.inversion.observation import FitInputError, Observation
from vocaltract.paths import CONFIG_DIR
from vocaltract.physics.model import Model

NODE_TOL = yaml.safe_load((CONFIG_DIR / "fit.yaml").read_text())["contour"]["node_tolerance_m"]
#: Material coordinates (node index units, root = 0) of four coils glued on the tongue.
U_TRUE = np.array([1.3, 3.1, 4.6, 6.4])
NAMES = ("T4", "T3", "T2", "T1")


@pytest.fixture(scope="module")
def model():
    return Model.from_config()


@pytest.fixture(scope="module")
def fitter(model):
    return Fitter(model)


def _surface_point(model, q, u):
    """The material point of coordinate u on the upper surface of configuration q, by
    linear interpolation between the upper nodes (the FE's edges)."""
    x = model.node_positions_q(q)[model.geometry.upper_surface]
    k = min(int(np.floor(u)), len(x) - 2)
    w = u - k
    return (1 - w) * x[k] + w * x[k + 1]


@pytest.fixture(scope="module")
def recording(model, fitter):
    """Three consecutive corpus frames fitted from their contours, and the points that four
    glued coils at U_TRUE give in those fitted configurations (a recording whose answer
    exists: the contour fit's state puts every coil exactly there)."""
    c = corpus.default_corpus()
    out, warm = [], None
    for i in (113, 114, 115):
        frame = c.frame(i)
        r = fitter.fit(Observation.from_corpus_frame(frame), warm=warm)
        assert r.success
        warm = r
        pts = {n: _surface_point(model, r.q, u) for n, u in zip(NAMES, U_TRUE)}
        out.append(Observation(contour=None, points=pts, incisor=np.asarray(frame.mn, float),
                               larynx_height=float(frame.larynx[1])))
    return out


@pytest.fixture(scope="module")
def point_fits(fitter, recording):
    out, warm = [], None
    for obs in recording:
        r = fitter.fit(obs, warm=warm)
        out.append(r)
        warm = r if r.success else warm
    return out


def test_points_are_met_in_equilibrium(model, recording, point_fits):
    """Every frame meets the adapted criterion, recomputed here: each coil within the
    tolerance of its material point of the fitted surface, the static equilibrium of the
    fitted lambdas (Model.static_forces) small against the gravity on the larynx, the
    forces in [0, f_max], the observed incisor met."""
    k = model.kernel
    for obs, r in zip(recording, point_fits):
        assert r.success, r.message
        for n, u in zip(r.point_names, r.point_arc):
            assert np.linalg.norm(_surface_point(model, r.q, u) - obs.points[n]) <= NODE_TOL
        f = model.static_forces(r.q, r.lam)
        assert np.max(np.abs(f)) <= 1e-3 * k.m_larynx * k.gravity
        assert np.all(r.force >= 0) and np.all(r.force <= k.f_max)
        assert np.linalg.norm(model.landmarks_q(r.q)["MN"] - obs.incisor) <= 1e-5


def test_coils_are_material_points_held_for_the_session(point_fits):
    """The first (cold) fit finds the coils' material coordinates on the upper surface;
    the warm fits that follow hold them: a glued coil does not slide on the tongue."""
    first = point_fits[0].point_arc
    assert point_fits[0].point_names == NAMES
    assert np.all((first >= 0) & (first <= 7)) and np.all(np.diff(first) > 0)
    for r in point_fits[1:]:
        assert np.array_equal(r.point_arc, first)


def test_points_program_derivatives_match_central_differences(model, fitter, recording):
    """The points program's constraint Jacobian and the Hessian of its Lagrangian (the
    point rows' bilinear terms in u and the edge nodes) against central differences, at a
    displaced pose with random multipliers, in the exact and the nearest mode."""
    rng = np.random.default_rng(3)
    frame = fitter._frame(recording[0], "cocontraction")
    nlp = frame["nlp"]
    k = model.kernel
    q = model.rest_configuration()
    q[:k.ij] += rng.normal(scale=1e-3, size=k.ij)
    a = rng.uniform(0.0, 0.3, k.n_fibres) * k.f_max
    x = nlp.pack(q, a, U_TRUE + 0.05)               # inside edges: X(u) is smooth there
    for p in (np.array([1.0, 0.0]), np.array([1e-3, 1.0])):
        lam_g = rng.normal(size=nlp.ng)

        def dense(values, sparse):
            out = np.zeros(sparse.shape)
            out[sparse.rows, sparse.cols] = values
            return out

        def lag_grad(xx):
            return 1.3 * nlp.gradient(xx, p) + \
                dense(nlp.constraint_jacobian(xx)[1], nlp.jac_sparse).T @ lam_g
        jac = dense(nlp.constraint_jacobian(x)[1], nlp.jac_sparse)
        hes = dense(nlp.hessian(x, p, 1.3, lam_g), nlp.hess_sparse)
        hes = hes + np.triu(hes, 1).T
        n = x.size
        ref_j, ref_h = np.empty_like(jac), np.empty((n, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = 1e-6
            ref_j[:, j] = (nlp.constraints(x + e) - nlp.constraints(x - e)) / 2e-6
            ref_h[:, j] = (lag_grad(x + e) - lag_grad(x - e)) / 2e-6
        assert np.abs(jac - ref_j).max() <= 1e-5 * np.abs(ref_j).max()
        rows = nlp.r_sp
        assert np.abs(jac[rows] - ref_j[rows]).max() <= 1e-6 * np.abs(ref_j[rows]).max()
        ref_h = 0.5 * (ref_h + ref_h.T)
        assert np.abs(hes - ref_h).max() <= 2e-3 * np.abs(ref_h).max()


@pytest.mark.parametrize("frame, needle", [
    ({"contour": [[0.0, 0.0]] * 5, "points": {"T1": [0.0, 0.0]}}, "one of them"),
    ({"incisor": [0.0, 0.0]}, "one of them"),
    ({"points": {}}, "non-empty"),
    ({"points": {"T1": [0.0, float("nan")]}}, "NaN"),
    ({"points": {"T1": [0.0, 0.0, 0.0]}}, "shape"),
])
def test_malformed_point_frames(frame, needle):
    with pytest.raises(FitInputError, match=needle):
        Observation.from_dict(frame)


def test_point_outside_the_tract_is_refused(model, fitter, recording):
    far = dict(recording[0].points, T1=np.array([0.5, 0.5]))
    with pytest.raises(FitInputError, match="point T1"):
        fitter.fit(Observation(contour=None, points=far))
