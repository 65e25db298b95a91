"""Per-frame inversion (vocaltract.inversion.fit): each test checks a property the problem
statement predicts, recomputed here without the fitter's own code paths where possible."""

import numpy as np
import pytest
import yaml

from vocaltract.physics import contact, kinematics, maeda

from vocaltract.inversion import corpus
from vocaltract.inversion.equilibrium import equilibrium, equilibrium_and_jacobian
from vocaltract.inversion.fit import Fitter
from vocaltract.inversion.observation import FitInputError, FitResult, Observation
from vocaltract.physics.model import BONE_DOFS, Model
from vocaltract.physics.muscles import force_velocity
from vocaltract.paths import CONFIG_DIR

NODE_TOL = yaml.safe_load((CONFIG_DIR / "fit.yaml").read_text())["contour"]["node_tolerance_m"]


@pytest.fixture(scope="module")
def model():
    return Model.from_config()


@pytest.fixture(scope="module")
def fitter(model):
    return Fitter(model)


@pytest.fixture(scope="module")
def frames():
    c = corpus.default_corpus()
    return [c.frame(i) for i in (113, 114, 115)]


@pytest.fixture(scope="module")
def fits(fitter, frames):
    """Cold fit of the first frame, warm fits of the next two."""
    out, warm = [], None
    for f in frames:
        r = fitter.fit(Observation.from_corpus_frame(f), warm=warm)
        out.append(r)
        warm = r
    return out


def _seg_dist(p, poly):
    """Distance of point p to polyline poly, by brute force over its segments."""
    best = np.inf
    for a, b in zip(poly[:-1], poly[1:]):
        t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
        best = min(best, np.linalg.norm(p - (a + t * (b - a))))
    return best


def _largest_weight(model):
    """Gravity on the larynx mass: one generalised force term, so the largest term is at
    least this large (N)."""
    k = model.kernel
    return k.m_larynx * k.gravity


def test_fits_succeed(fits):
    for r in fits:
        assert r.success and r.status == "optimal", r.message


def test_equilibrium_recomputed(model, fits):
    """Static forces of the fitted lambdas at the fitted Q (Model.static_forces: eq. 1-2
    with l constant) vanish to 1e-6 of a term that is certainly present."""
    for r in fits:
        resid = np.max(np.abs(model.static_forces(r.q, r.lam)))
        assert resid <= 1e-6 * _largest_weight(model), resid
        assert resid == pytest.approx(r.equilibrium_residual_n, rel=1e-6, abs=1e-12)


def test_forces_follow_eq2_and_costs(model, fits, fitter, frames):
    """The reported forces are eq. (2) of the reported lambdas at the fitted lengths, within
    [0, f_max]; the cocontraction cost is eq. (3) and the force cost is sum (f / CSA)^2
    with the static tensions and the cross-sections of Table I (f_max / sigma for the
    muscles without one), all recomputed here."""
    k = model.kernel
    for r in fits:
        length, _ = kinematics.fibre_kinematics(k, r.q, np.zeros(model.ndof))
        act = np.maximum(length - r.lam, 0.0)
        expect = np.minimum(k.rho * (np.exp(k.c * act) - 1.0), k.f_max)
        np.testing.assert_allclose(expect, r.force, atol=1e-9 * k.f_max.max())
        assert np.all(r.force >= 0) and np.all(r.force <= k.f_max)
        assert np.all(r.lam <= length + 1e-12)
        assert r.cost == pytest.approx(float(np.sum((length - r.lam) ** 2)), rel=1e-9)
    force_fitter = Fitter(model, cost="force")
    r = force_fitter.fit(Observation.from_corpus_frame(frames[0]), warm=fits[0])
    assert r.success, r.message
    length, _ = kinematics.fibre_kinematics(k, r.q, np.zeros(model.ndof))
    fv0 = force_velocity(np.zeros(k.n_fibres), k.l_rest, k.fv)     # fv at zero velocity
    w = model.params["muscle"]["passive_rounding_m"]       # K_p [l - l_rest]^+, rounded
    tension = fv0 * r.force + k.k_p * w * np.logaddexp(0.0, (length - k.l_rest) / w)
    csa = np.asarray(model.geometry.fibre_csa, float)
    has = np.isfinite(csa)
    sigma = np.median(k.f_max[has] / csa[has])
    area = np.where(has, csa, k.f_max / sigma)
    assert r.cost == pytest.approx(float(np.sum((tension / area) ** 2)), rel=1e-9)
    assert r.cost_name == "force"


def test_nodes_on_contour_in_order(model, frames, fits):
    """The paper's constraint as the criterion states it: every upper node within the node
    tolerance of the observed contour polyline (brute force here), in order along it."""
    upper = model.geometry.upper_surface
    for f, r in zip(frames, fits):
        x = model.node_positions_q(r.q)[upper]
        c = f.contour
        d = np.array([_seg_dist(p, c) for p in x])
        assert d.max() <= NODE_TOL, d
        assert r.node_distance_max == pytest.approx(d.max(), rel=1e-9)
        seg = np.linalg.norm(np.diff(c, axis=0), axis=1)
        arc = np.concatenate([[0], np.cumsum(seg)])
        proj = [arc[np.argmin(np.linalg.norm(c - p, axis=1))] for p in x]
        assert np.all(np.diff(proj) >= 0)
        assert np.all(np.diff(r.arc_fraction) >= 0)


def test_contour_metrics_recomputed(model, frames, fits):
    upper = model.geometry.upper_surface
    for f, r in zip(frames, fits):
        x = model.node_positions_q(r.q)[upper]
        c = f.contour
        arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))])
        s0, s1 = r.arc_fraction[0] * arc[-1], r.arc_fraction[-1] * arc[-1]
        covered = c[(arc >= s0 - 1e-12) & (arc <= s1 + 1e-12)]
        d = np.array([_seg_dist(p, x) for p in covered])
        assert r.contour_rms_m == pytest.approx(np.sqrt(np.mean(d ** 2)), rel=1e-9)
        assert r.max_contour_dist_m == pytest.approx(d.max(), rel=1e-9)


def test_observed_bones_met(model, frames, fits):
    k = model.kernel
    for f, r in zip(frames, fits):
        assert np.linalg.norm(model.landmarks_q(r.q)["MN"] - f.mn) < 1e-9
        assert r.q[k.il] == pytest.approx(f.larynx[1], abs=1e-12)


def test_bones_plausible(model, fits):
    """Bony DOF within the ranges stated in config/fit.yaml."""
    pl = yaml.safe_load((CONFIG_DIR / "fit.yaml").read_text())["plausible"]
    rest = model.rest_configuration()
    k = model.kernel
    for r in fits:
        b = {n: r.q[k.ij + i] for i, n in enumerate(BONE_DOFS)}
        d = {n: b[n] - rest[k.ij + i] for i, n in enumerate(BONE_DOFS)}
        assert pl["jaw_x0_m"][0] <= b["jaw_x0"] <= pl["jaw_x0_m"][1]
        assert pl["jaw_rotation_rad"][0] <= b["jaw_rotation"] <= pl["jaw_rotation_rad"][1]
        assert pl["hyoid_dx_m"][0] - 1e-9 <= d["hyoid_x"] <= pl["hyoid_dx_m"][1] + 1e-9
        assert pl["hyoid_dy_m"][0] - 1e-9 <= d["hyoid_y"] <= pl["hyoid_dy_m"][1] + 1e-9
        assert pl["hyoid_angle_rad"][0] - 1e-9 <= d["hyoid_angle"] <= \
            pl["hyoid_angle_rad"][1] + 1e-9
        # the unobserved hyoid follows the observed larynx (config/fit.yaml hyoid_larynx)
        rel = yaml.safe_load((CONFIG_DIR / "fit.yaml").read_text())["hyoid_larynx"]
        assert abs(d["hyoid_y"] - rel["slope"] * d["larynx_height"]) <= \
            rel["tolerance_m"] + 1e-9


def test_hyoid_height_follows_the_larynx(model, fitter, frames):
    """The relation of config/fit.yaml: with the larynx observed Y above its rest height,
    an unobserved hyoid's height may only be rest + slope Y +- tolerance; the fitter's bound
    on it is that interval (within the plausible box) and a result outside it is flagged."""
    from vocaltract.inversion.fit import hyoid_height_range
    k = model.kernel
    rest = model.rest_configuration()
    params = {"hyoid_larynx": {"slope": 1.0, "tolerance_m": 0.002}}
    rest_bones = {"hyoid_y": 0.01, "larynx_height": -0.02}
    assert hyoid_height_range(params, rest_bones, -0.015) == pytest.approx((0.013, 0.017))
    assert hyoid_height_range({"hyoid_larynx": None}, rest_bones, 0.0) == (-np.inf, np.inf)
    rel = fitter.params["hyoid_larynx"]
    raised = 0.004
    obs = Observation(contour=frames[0].contour, incisor=frames[0].mn,
                      larynx_height=rest[k.il] + raised)
    frame = fitter._frame(obs, "cocontraction")
    unit = fitter._program().unit[k.ih + 1]
    lo, hi = frame["lbx"][k.ih + 1] * unit, frame["ubx"][k.ih + 1] * unit
    centre = rest[k.ih + 1] + rel["slope"] * raised
    assert (lo, hi) == pytest.approx((centre - rel["tolerance_m"],
                                      centre + rel["tolerance_m"]), abs=1e-12)
    q = rest.copy()
    q[k.il] = rest[k.il] + raised
    assert "hyoid_larynx" in fitter.check_plausible(q, hyoid_follows_larynx=True)[1]
    q[k.ih + 1] = centre
    assert "hyoid_larynx" not in fitter.check_plausible(q, hyoid_follows_larynx=True)[1]


def test_jaw_and_hyoid_observations(model, fitter, frames, fits):
    """Given jaw and hyoid poses (taken here from a previous fit) are met exactly."""
    k = model.kernel
    prev = fits[0]
    jaw = (prev.q[k.ij], prev.q[k.ij + 1])
    hyoid = tuple(prev.q[k.ih:k.ih + 3] + np.array([0.0, 0.001, 0.0]))
    obs = Observation(contour=frames[0].contour, jaw=jaw, hyoid=hyoid,
                      larynx_height=frames[0].larynx[1])
    r = fitter.fit(obs, warm=prev)
    assert r.success, r.message
    np.testing.assert_allclose(r.q[k.ij:k.ij + 2], jaw, atol=1e-12)
    np.testing.assert_allclose(r.q[k.ih:k.ih + 3], hyoid, atol=1e-12)
    assert np.max(np.abs(model.static_forces(r.q, r.lam))) <= 1e-6 * _largest_weight(model)


def test_heldout_frame(model, fitter, fits):
    """A contour from Maeda parameters outside the corpus fits by the paper's criterion."""
    p = corpus.heldout_parameters(1, seed=4)[0]
    fr = maeda.frame_from_parameters(*p)
    obs = Observation(contour=fr.contour, incisor=fr.mn, larynx_height=fr.larynx[1])
    r = fitter.fit(obs, warm=fits[0])
    assert r.success, r.message
    assert np.max(np.abs(model.static_forces(r.q, r.lam))) <= 1e-6 * _largest_weight(model)
    x = model.node_positions_q(r.q)[model.geometry.upper_surface]
    assert max(_seg_dist(p, fr.contour) for p in x) <= NODE_TOL


def test_resimulation_settles(model, fits):
    """Holding the fitted lambdas from rest, the forward dynamics settle on the fitted
    configuration (the inversion and the forward model agree)."""
    r = fits[0]
    traj = model.simulate(lambda t: r.lam, duration=1.5, record_every=100)
    x_end = traj.nodes[-1]
    x_fit = model.node_positions_q(r.q)
    err = np.max(np.linalg.norm(x_end - x_fit, axis=1))
    assert err < 5e-4, f"max node distance {1e3 * err:.3f} mm"


@pytest.mark.parametrize("mutate, needle", [
    (lambda c: np.where(np.arange(c.size).reshape(c.shape) == 7, np.nan, c), "NaN"),
    (lambda c: c[:4], "at least 5"),
    (lambda c: c[::-1], "not ordered"),
    (lambda c: c[[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 16, 13, 14, 15, 12, 17, 18, 19, 20, 21,
                  22, 23, 24]], "self-intersecting"),
    (lambda c: c + np.array([0.0, 0.05]), "oral cavity"),
])
def test_bad_contours(model, fitter, frames, mutate, needle):
    obs = Observation(contour=mutate(frames[0].contour.copy()), incisor=frames[0].mn)
    with pytest.raises(FitInputError, match=needle):
        fitter.fit(obs)


def test_bad_cost_and_dict(model, fitter, frames):
    with pytest.raises(FitInputError, match="unknown cost"):
        fitter.fit(Observation(contour=frames[0].contour), cost="energy")
    with pytest.raises(FitInputError, match="contour"):
        Observation.from_dict({"incisor": [0, 0]})
    with pytest.raises(FitInputError, match="jaw"):
        Observation.from_dict({"contour": frames[0].contour.tolist(), "jaw": {"x": 1}})
    obs = Observation.from_dict({"contour": frames[0].contour.tolist(),
                                 "incisor": frames[0].mn.tolist(), "larynx_height": None,
                                 "jaw": None, "hyoid": None, "cost": "force"})
    assert obs.larynx_height is None and obs.incisor.shape == (2,)


def _surface_observation(model, q):
    """An observation that configuration ``q`` meets exactly: the contour is its upper
    surface (the 8 nodes and the midpoint of every edge between them), the incisor its MN,
    the larynx height its larynx DOF."""
    x = model.node_positions_q(q)[model.geometry.upper_surface]
    pts = np.empty((2 * len(x) - 1, 2))
    pts[0::2], pts[1::2] = x, 0.5 * (x[:-1] + x[1:])
    k = model.kernel
    return Observation(contour=pts, incisor=model.landmarks_q(q)["MN"],
                       larynx_height=float(q[k.il]))


@pytest.fixture(scope="module")
def known(model):
    """A static equilibrium found without the fitter: Model.equilibrium (MINPACK hybr) of a
    tonic lambda 4 mm below every rest length, with its lambda."""
    lam = model.rest_lengths() - 0.004
    q = model.equilibrium(lam).y[:model.ndof]
    return q, lam


def test_known_equilibrium_is_fitted(model, fitter, known):
    """An observation built from a known equilibrium's own upper nodes admits a
    configuration meeting it (that equilibrium), so the fit must succeed; started from that
    equilibrium (nodes on the contour's vertices, distance 0) it must end no higher in cost
    than the known point, and with every node on the contour."""
    q, lam = known
    obs = _surface_observation(model, q)
    cold = fitter.fit(obs)
    assert cold.success, cold.message
    assert cold.node_distance_max <= NODE_TOL
    a = fitter.forces_from_lambda(q, lam)
    start = FitResult(success=True, message="", lam=lam, q=q, contour_rms_m=0.0,
                      max_contour_dist_m=0.0, equilibrium_residual_n=0.0,
                      relative_residual=0.0, cost_name="cocontraction", cost=0.0,
                      iterations=0, solve_time_s=0.0, force=a,
                      arc_fraction=_vertex_fractions(obs),
                      status="optimal")
    r = fitter.fit(obs, warm=start)
    assert r.success, r.message
    known_cost = float(np.sum(np.log1p(a / model.kernel.rho) ** 2)) / model.kernel.c ** 2
    assert r.cost <= known_cost * (1 + 1e-6)
    assert r.node_distance_max <= NODE_TOL
    assert np.max(np.abs(model.static_forces(r.q, r.lam))) <= 1e-6 * _largest_weight(model)


def _vertex_fractions(obs):
    """Arc fractions (chord length) of the even contour points: the upper nodes of
    :func:`_surface_observation`."""
    c = obs.contour
    arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))])
    return arc[0::2] / arc[-1]


def test_nearest_answer_on_an_impossible_observation(fits):
    """With the fibres that act on the tongue made powerless (f_max scaled by 1e-6; the
    bones keep their own muscles, so equilibria exist) the tongue hangs passively and
    cannot take the shape of a fitted contour: the fit must return the nearest equilibrium
    with bounded forces, status "approximate", success false and its largest node distance
    (recomputed here); and it is nearer than another equilibrium of the same model, found
    without the fitter."""
    weak = Model.from_config()
    k = weak.kernel
    tongue = np.array([np.any(k.pt_body[k.fib_ptr[i]:k.fib_ptr[i + 1]] == 0)
                       for i in range(k.n_fibres)])
    assert 0 < tongue.sum() < k.n_fibres
    k.f_max[tongue] *= 1e-6
    f = Fitter(weak)
    obs = _surface_observation(weak, fits[1].q)
    r = f.fit(obs)
    assert not r.success and r.status == "approximate", r.message
    assert np.all(r.force >= 0) and np.all(r.force <= k.f_max)
    assert np.max(np.abs(weak.static_forces(r.q, r.lam))) <= 1e-6 * _largest_weight(weak)
    x = weak.node_positions_q(r.q)[weak.geometry.upper_surface]
    d = np.array([_seg_dist(p, obs.contour) for p in x])
    assert d.max() > NODE_TOL
    assert r.node_distance_max == pytest.approx(d.max(), rel=1e-9)
    other = weak.equilibrium(weak.rest_lengths() - 0.004).y[:weak.ndof]
    xo = weak.node_positions_q(other)[weak.geometry.upper_surface]
    d_other = np.array([_seg_dist(p, obs.contour) for p in xo])
    assert np.sum(d ** 2) < np.sum(d_other ** 2)


def test_first_order_optimality_by_finite_differences(model, fitter, frames, fits):
    """KKT conditions of a returned optimum, checked with derivatives of the program's
    functions taken here by central differences (not the fitter's Jacobian or Hessian) and
    the solver's constraint multipliers: the Lagrangian's gradient ``grad f + J^T lam_g``
    vanishes in every variable off its bounds, is >= 0 at a lower bound and <= 0 at an
    upper one (moving into the box cannot lower the cost to first order); and there is no
    first-order descent along the tangent of the active constraints."""
    r = fits[1]
    frame = fitter._frame(Observation.from_corpus_frame(frames[1]), "cocontraction")
    nlp = fitter._program()
    st = r.solver_state
    x, lam_g = st["x"], st["lam_g"]
    p = np.array([1.0, 0.0])
    h = 1e-6
    n = x.size
    grad = np.empty(n)
    jac = np.empty((nlp.ng, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        grad[j] = (nlp.objective(x + e, p) - nlp.objective(x - e, p)) / (2 * h)
        jac[:, j] = (nlp.constraints(x + e) - nlp.constraints(x - e)) / (2 * h)
    lag = grad + jac.T @ lam_g
    tol = 1e-5 * max(np.max(np.abs(grad)), 1.0)
    variable = frame["lbx"] < frame["ubx"]          # observed bones are fixed, not variables
    lower = variable & (x <= frame["lbx"] + 1e-6)
    upper = variable & (x >= frame["ubx"] - 1e-6)
    inside = variable & ~lower & ~upper
    assert np.max(np.abs(lag[inside])) <= tol, np.max(np.abs(lag[inside]))
    assert np.all(lag[lower] >= -tol) and np.all(lag[upper] <= tol)
    assert lower.sum() > 0                          # some fibres are slack: a real test
    # tangent directions of the equalities and active inequalities, variables off bounds
    g = nlp.constraints(x)
    active = (np.abs(g - frame["lbg"]) < 1e-7) | (np.abs(g - frame["ubg"]) < 1e-7)
    a = jac[np.ix_(active, inside)]
    _, sv, vt = np.linalg.svd(a)
    rank = int(np.sum(sv > 1e-9 * sv[0]))
    tangent = vt[rank:].T
    assert tangent.shape[1] > 0
    slope = grad[inside] @ tangent
    assert np.max(np.abs(slope)) <= 1e-4 * np.linalg.norm(grad), np.max(np.abs(slope))


def _displaced(model, rng):
    """A pose with every DOF displaced (bones off their rest pose, where the passive
    bone-to-bone fibres sit exactly at their rest length) and random forces."""
    k = model.kernel
    q = model.rest_configuration()
    q[:k.ij] += rng.normal(scale=1e-3, size=k.ij)
    q[k.ij:k.ij + 2] += rng.uniform([1e-3, -0.15], [4e-3, -0.05])
    q[k.ih:k.ih + 3] += rng.uniform([-3e-3, -3e-3, -0.1], [3e-3, 3e-3, 0.1])
    q[k.il] += rng.uniform(-4e-3, 4e-3)
    return q, rng.uniform(0.0, 0.3, k.n_fibres) * k.f_max


@pytest.mark.parametrize("cost", ["cocontraction", "force"])
def test_program_derivatives_match_central_differences(model, frames, cost):
    """The program's constraint Jacobian and the Hessian of its Lagrangian (the equilibrium
    rows' part from one directional difference of dF/dQ along the multipliers, valid
    because the static forces are conservative) against central differences of the
    constraints and of the Lagrangian's gradient, at displaced poses with random
    multipliers, in both the exact and the nearest mode."""
    f = Fitter(model, cost=cost)
    f._frame(Observation.from_corpus_frame(frames[0]), cost)
    nlp = f._program()
    rng = np.random.default_rng(7)
    for p in (np.array([1.0, 0.0]), np.array([1e-3, 1.0])):
        q, a = _displaced(model, rng)
        s = np.sort(rng.uniform(0.1, 0.9, nlp.ns)) * nlp.length
        x = nlp.pack(q, a, s)
        lam_g = rng.normal(size=nlp.ng)
        lam_f = 1.3
        n = x.size

        def dense(values, sparse):
            out = np.zeros(sparse.shape)
            out[sparse.rows, sparse.cols] = values
            return out

        def lag_grad(xx):
            jac = dense(nlp.constraint_jacobian(xx)[1], nlp.jac_sparse)
            return lam_f * nlp.gradient(xx, p) + jac.T @ lam_g
        jac = dense(nlp.constraint_jacobian(x)[1], nlp.jac_sparse)
        hes = dense(nlp.hessian(x, p, lam_f, lam_g), nlp.hess_sparse)
        hes = hes + np.triu(hes, 1).T
        ref_j, ref_h = np.empty_like(jac), np.empty((n, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = 1e-6
            ref_j[:, j] = (nlp.constraints(x + e) - nlp.constraints(x - e)) / 2e-6
            ref_h[:, j] = (lag_grad(x + e) - lag_grad(x - e)) / 2e-6
            ref_g = (nlp.objective(x + e, p) - nlp.objective(x - e, p)) / 2e-6
            assert nlp.gradient(x, p)[j] == pytest.approx(ref_g, rel=1e-5, abs=1e-6)
        assert np.abs(jac - ref_j).max() <= 1e-5 * np.abs(ref_j).max()
        ref_h = 0.5 * (ref_h + ref_h.T)
        assert np.abs(hes - ref_h).max() <= 2e-3 * np.abs(ref_h).max(), \
            np.abs(hes - ref_h).max() / np.abs(ref_h).max()


def test_static_jacobian_matches_central_differences(model, fitter):
    """The fitter's dF/dQ (analytic on the tongue nodes' columns, forward differences on
    the bones' and in the contact) against central differences of the forces F(Q, a) of
    eq. (A7) at rest, on displaced poses with random forces, stretched fibres and a node
    pressed 1 mm into the palate (well past the penalty's rounding, so that the central
    differences do not straddle its onset)."""
    k = model.kernel
    rng = np.random.default_rng(3)
    angle = np.isin(np.arange(k.ndof), fitter.angle_dofs)
    steps = np.where(angle, 1e-7, 1e-8)
    node = fitter.upper[4]
    for _ in range(3):
        q = model.rest_configuration()
        q[:k.ij] += rng.normal(scale=1e-3, size=k.ij)
        q[k.ij:k.ij + 2] += rng.uniform([-2e-3, -0.2], [5e-3, 0.05])
        q[k.ih:k.ih + 3] += rng.uniform([-3e-3, -3e-3, -0.2], [3e-3, 3e-3, 0.2])
        q[k.il] += rng.uniform(-5e-3, 5e-3)
        d = k.node_dof[node]
        c, s, _ = contact.closest_point(q[d:d + 2], k.seg_a, k.seg_b, k.seg_n)
        q[d:d + 2] = c - 1e-3 * np.sign(s) * (q[d:d + 2] - c) / abs(s)
        a = rng.uniform(0.0, 0.3, k.n_fibres) * k.f_max
        assert np.abs(model.contact_forces(model.state_from(q))[node]).max() > 1.0
        length, _ = kinematics.fibre_kinematics(k, q, np.zeros_like(q))
        assert np.any(length > k.l_rest)            # the passive stiffness takes part
        _, jac = equilibrium_and_jacobian(k, q, a, steps)
        ref = np.empty_like(jac)
        for col in range(k.ndof):
            h = 1e-6 if angle[col] else 1e-7
            e = np.zeros(k.ndof)
            e[col] = h
            ref[:, col] = (equilibrium(k, q + e, a) - equilibrium(k, q - e, a)) / (2 * h)
        assert np.abs(jac - ref).max() <= 1e-5 * np.abs(ref).max()


def test_fit_frame_cli(tmp_path, capsys, frames):
    """``vocaltract fit-frame --json`` prints the success, status and largest node distance
    of a fit (exit 0); a malformed frame is refused with status "malformed" (exit 2)."""
    import json

    from vocaltract.cli import main
    f = frames[0]
    good = tmp_path / "frame.json"
    good.write_text(json.dumps({"contour": f.contour.tolist(), "incisor": f.mn.tolist(),
                                "larynx_height": float(f.larynx[1])}))
    assert main(["fit-frame", str(good), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["success"] and out["status"] in ("optimal", "feasible")
    assert 0.0 <= out["node_distance_max"] <= NODE_TOL
    assert set(out["lambda"]) == set(Model.from_config().fibre_names)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"contour": f.contour[:3].tolist()}))
    assert main(["fit-frame", str(bad), "--json"]) == 2
    out = json.loads(capsys.readouterr().out)
    assert not out["success"] and out["status"] == "malformed" and "at least 5" in out["message"]
