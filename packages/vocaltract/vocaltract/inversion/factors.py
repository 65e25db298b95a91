"""The two-step factor analysis of the fitted lambdas (paper Sec. II A) -> the command basis.

Input: the lambdas ``L`` (n, 36) m of the successfully fitted corpus frames and, from the
fitted configurations, the three bony predictors ``X`` (n, 3): jaw opening ``-alpha_j``
(rad; ``alpha_j`` is the ``jaw_rotation`` DOF, counter-clockwise positive, so opening is
``alpha_j < 0``), jaw protrusion ``x0`` (m, the condyle abscissa along the articular
surface, ``jaw_x0``) and larynx height ``y_l`` (m, ``larynx_height``).

Step 1, regression (jaw and larynx commands). With centred data ``Lc = L - mean(L)`` and
``Xc = X - mean(X)``, least squares gives ``B`` (3, 36) (m of lambda per predictor unit)
with ``Lc ~ Xc B``. Command ``k`` (jaw rotation, jaw protrusion, larynx height) is::

    direction  v_k = B_k / |B_k|                         (unit, 36)
    score      s_k = |B_k| (x_k - mean x_k)              (m of lambda along v_k)
    SD_k       = std(s_k) = |B_k| std(x_k)               (m)

so the regression's prediction is exactly ``mean(L) + sum_k s_k v_k`` and one SD of a
command is the lambda change the regression associates with one SD of its bony DOF. (The
three ``v_k`` need not be orthogonal; this definition, not a projection on ``v_k``, keeps
each command tied to its own DOF.) Its variance share is ``|Xc B|_F^2 / |Lc|_F^2`` (the
total variance is the trace of the lambda covariance, as in the paper's "variance in the
set of muscle lambdas").

Step 2, PCA of the residual ``R = Lc - Xc B`` (the part of lambda uncorrelated with the jaw
and larynx DOF): ``R = U S V^T``; the first three principal directions are the tongue
commands, with scores ``R v_j`` and ``SD_j = S_j / sqrt(n - 1)``; their share is
``sum_j S_j^2 / |Lc|_F^2``. As ``R`` is orthogonal to the columns of ``Xc``, the two shares
add up to the "together" figure (paper: 15.8 % + 40.5 % ~ 57 %).

Naming the tongue PCs (:func:`identify_tongue_commands`): each of the three PCs is applied
at -1 and +1 SD from the mean lambda (static equilibria) and the displacement of each
landmark coordinate the paper names the command for is measured: tongue dorsum =
vertical TD (arching/flattening), tongue tip = vertical TT (raising/lowering), tongue body =
horizontal TB (front/back). ``share[j, c]`` is PC j's part of the total motion of command
c's coordinate over the three PCs; the assignment is the permutation maximising the product
of the shares. Signs: + = TD up, TT up, TB forward; jaw rotation + = opening, protrusion +
= forward, larynx + = up.

Step 3, cocontraction (:func:`cocontraction_direction`, :func:`_cocontraction`): the paper
looks "in the space of the residual factors (the factors not already included in the set of
jaw, tongue, and larynx commands)" for "a direction of lambda change which resulted in an
increase in force in each of the modeled muscles", and notes that it stiffens "without
movement". Here the residual space is the orthogonal complement of the six command
directions, and the condition is on every fibre's static force, linearised at the mean
posture (the posture following lambda: the activations' Jacobian :func:`static_jacobians`):
every activation rises along the direction, every fibre is active at 25 %, none is past
f_max and none shorter than half its rest length at 100 % (LPs, scipy HiGHS), with the least
linearised movement (the largest displacement of a tongue node or a bone point, bones
weighted by ``BONE_MOTION_WEIGHT``) among the directions that keep half the largest margin;
where the nonlinear model disagrees (a force falls between two levels, or the equilibrium is
lost), the programme is solved again with the activations linearised there too. When no
direction of the residual space meets the conditions, the fibres that bind are reported and
the direction is the nearest one that meets them. :func:`cocontraction_path` walks it with
static equilibria; ``full_cocontraction_m`` is the distance from the mean lambda at which
the first fibre's static force reaches its ``f_max`` (the paper's 100 %; Sec. II D), and
:func:`cocontraction_levels` gives the forces at 25, 50 and 100 % for the check that each
one rose (``derive-commands``).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from vocaltract.control.commands import ALL_COMMANDS, COMMANDS, CommandBasis
from vocaltract.errors import DivergenceError, VocalTractError

#: The regression commands and the predictor each is built on.
REGRESSION_COMMANDS = ("jaw_rotation", "jaw_protrusion", "larynx_height")
#: Predictor of each regression command: (BONE_DOF name, sign): jaw opening is -alpha_j.
PREDICTORS = {"jaw_rotation": ("jaw_rotation", -1.0), "jaw_protrusion": ("jaw_x0", 1.0),
              "larynx_height": ("larynx_height", 1.0)}
#: The tongue commands and the landmark coordinate (landmark, axis 0 = x / 1 = y) that names
#: each (paper Sec. II A, Fig. 5): dorsum arching, tip raising, body front/back.
TONGUE_COMMANDS = ("tongue_dorsum", "tongue_tip", "tongue_body")
TONGUE_COORDINATE = {"tongue_dorsum": ("TD", 1), "tongue_tip": ("TT", 1),
                     "tongue_body": ("TB", 0)}
#: Amplitude (SD) at which the tongue PCs are applied to name them: small enough that
#: every equilibrium exists (at 2 SD the first PC of the fitted corpus has none on one side;
#: with the series mylohyoid and the superior longitudinalis under the dorsum (issue 15) the
#: committed fits' first PC has none beyond -0.78 SD: the hyoid rotates down by 0.1 rad and
#: loses its rotational equilibrium when GG3 falls slack).
IDENTIFY_AMPLITUDE_SD = 0.5
#: The paper's variance fractions (Sec. II A).
PAPER_VARIANCE = {"jaw_larynx": 0.158, "tongue": 0.405, "together": 0.57}


class FactorAnalysisError(VocalTractError):
    """The factor analysis cannot be carried out on the given data."""


class CocontractionPathError(FactorAnalysisError):
    """The static equilibrium is lost along the cocontraction direction before a fibre
    reaches f_max; ``reached_m`` (m) and ``q`` (ndof,) are the last equilibrium found."""

    def __init__(self, message: str, reached_m: float, q: np.ndarray):
        super().__init__(message)
        self.reached_m, self.q = reached_m, q


@dataclass
class FactorAnalysis:
    """Result of the two-step factor analysis (pure linear algebra, no model).

    ``mean`` (36,) m; ``predictor_mean``/``predictor_sd`` (3,) (rad, m, m);
    ``coef`` (3, 36) regression coefficients B (m per predictor unit);
    ``regression_directions`` (3, 36) unit; ``regression_sd`` (3,) m;
    ``pc_directions`` (3, 36) unit, first three residual PCs in PCA order (unnamed, sign as
    returned by the SVD); ``pc_sd`` (3,) m; ``residual_sv`` all singular values of the
    residual; ``residual_basis`` (r, 36) all residual principal directions;
    ``variance_fraction``: jaw_larynx, tongue, together and per command (regression block
    per command is ``SD_k^2 / total`` and can overlap when predictors correlate).
    """

    mean: np.ndarray
    predictor_mean: np.ndarray
    predictor_sd: np.ndarray
    coef: np.ndarray
    regression_directions: np.ndarray
    regression_sd: np.ndarray
    pc_directions: np.ndarray
    pc_sd: np.ndarray
    residual_sv: np.ndarray
    residual_basis: np.ndarray
    n_samples: int
    total_variance: float
    variance_fraction: dict = field(default_factory=dict)


def two_step_factor_analysis(lambdas: np.ndarray, predictors: np.ndarray,
                             n_tongue: int = 3) -> FactorAnalysis:
    """Regression of ``lambdas`` (n, m) on ``predictors`` (n, 3), then PCA of the residual.

    See the module docstring for the definitions (paper Sec. II A). Raises
    :class:`FactorAnalysisError` for too few samples, non-finite data or a degenerate
    predictor (zero variance or collinear).
    """
    L = np.asarray(lambdas, float)
    X = np.asarray(predictors, float)
    if L.ndim != 2 or X.ndim != 2 or L.shape[0] != X.shape[0]:
        raise FactorAnalysisError(f"lambdas (n, m) and predictors (n, p) must share n; got "
                                  f"{L.shape} and {X.shape}")
    n, m = L.shape
    p = X.shape[1]
    if n < p + n_tongue + 2:
        raise FactorAnalysisError(f"{n} samples are too few for {p} regressors and "
                                  f"{n_tongue} principal components")
    if not (np.all(np.isfinite(L)) and np.all(np.isfinite(X))):
        raise FactorAnalysisError("lambdas and predictors must be finite")
    mean, xmean = L.mean(axis=0), X.mean(axis=0)
    Lc, Xc = L - mean, X - xmean
    xsd = Xc.std(axis=0, ddof=1)
    if np.any(xsd <= 0):
        raise FactorAnalysisError(f"a predictor has no variance (SDs {xsd})")
    # scale the predictors for conditioning; B is returned in predictor units
    Z = Xc / xsd
    if np.linalg.matrix_rank(Z, tol=1e-8 * np.sqrt(n)) < p:
        raise FactorAnalysisError("the predictors are collinear: the regression directions "
                                  "are not identifiable")
    bz, *_ = np.linalg.lstsq(Z, Lc, rcond=None)
    coef = bz / xsd[:, None]
    norms = np.linalg.norm(coef, axis=1)
    if np.any(norms == 0):
        raise FactorAnalysisError("a predictor has no effect on lambda")
    reg_dirs = coef / norms[:, None]
    reg_sd = norms * xsd
    fitted = Xc @ coef
    resid = Lc - fitted
    _, sv, vt = np.linalg.svd(resid, full_matrices=False)
    pcs = vt[:n_tongue]
    pc_sd = sv[:n_tongue] / np.sqrt(n - 1)
    total = float(np.sum(Lc ** 2))
    if total <= 0:
        raise FactorAnalysisError("lambda has no variance")
    frac = {"jaw_larynx": float(np.sum(fitted ** 2) / total),
            "tongue": float(np.sum(sv[:n_tongue] ** 2) / total)}
    frac["together"] = frac["jaw_larynx"] + frac["tongue"]
    return FactorAnalysis(mean=mean, predictor_mean=xmean, predictor_sd=xsd, coef=coef,
                          regression_directions=reg_dirs, regression_sd=reg_sd,
                          pc_directions=pcs, pc_sd=pc_sd, residual_sv=sv, residual_basis=vt,
                          n_samples=n, total_variance=total / (n - 1), variance_fraction=frac)


def identify_tongue_commands(effects: np.ndarray) -> tuple[tuple[int, ...], np.ndarray]:
    """Name the tongue PCs from their effects.

    ``effects`` (3, 3): ``effects[j, c]`` is the signed displacement (m) of the coordinate
    that names tongue command ``c`` (:data:`TONGUE_COMMANDS` order: TD y, TT y, TB x) when
    PC ``j`` goes from -1 to +1 SD. Returns ``(pc_of_command, sign)``: for each command the
    index of its PC and the sign (+1/-1) making the named coordinate increase. The rule:
    ``share[j, c] = |effects[j, c]| / sum_j' |effects[j', c]|``, and the permutation
    maximising ``prod_c share[pc(c), c]``.
    """
    e = np.asarray(effects, float)
    if e.shape != (3, 3) or not np.all(np.isfinite(e)):
        raise FactorAnalysisError(f"effects must be a finite (3, 3) array, got {e.shape}")
    mag = np.abs(e)
    share = mag / np.maximum(mag.sum(axis=0, keepdims=True), 1e-300)
    best, best_score = None, -np.inf
    for perm in itertools.permutations(range(3)):
        score = float(np.sum(np.log(np.maximum([share[perm[c], c] for c in range(3)],
                                                1e-300))))
        if score > best_score:
            best, best_score = perm, score
    signs = np.array([1.0 if e[best[c], c] >= 0 else -1.0 for c in range(3)])
    return tuple(int(j) for j in best), signs


def _complement_basis(commands: np.ndarray) -> np.ndarray:
    """Orthonormal basis (m, m - rank) of the orthogonal complement of the rows."""
    A = np.asarray(commands, float)
    u, s, _ = np.linalg.svd(A.T, full_matrices=True)
    rank = int(np.sum(s > 1e-10 * max(s.max(), 1e-300)))
    return u[:, rank:]


#: The cocontraction levels (fractions of 100 %) at which every fibre's static force must have
#: risen: the paper's 25 % (Sec. II D), 50 % and 100 %.
COCONTRACTION_CHECK_LEVELS = (0.25, 0.5, 1.0)
#: Fraction of the largest feasible activation margin that the least-motion direction keeps
#: (:func:`cocontraction_direction`): half, so that the nonlinear model still raises every
#: force where the linearisation is off by less than the margin.
MARGIN_KEPT = 0.5
#: Largest |lambda change| (m) of a direction at 100 %, a bound that keeps the LPs bounded.
_MAX_STEP_M = 0.05
#: The LPs' length unit (m): mm, so that margins of 0.1-10 mm sit well above HiGHS'
#: tolerances.
_MM_M = 1e-3


@dataclass
class CocontractionDirection:
    """Result of :func:`cocontraction_direction` (linearised at the neutral posture).

    ``direction`` (m,) unit; ``method`` a sentence; ``in_residual_space`` whether it is
    orthogonal to the commands; ``max_overlap`` its largest |cosine| with a command;
    ``margin_m`` the activation margin it keeps (m) and ``best_margin_m`` the largest one in
    the residual space (<= 0 when no direction there raises every force); ``binding`` the
    fibres (indices) whose constraints cannot all be met in the residual space (empty when
    they can); ``motion_m`` its largest linearised (weighted) point displacement at 100 % (m; NaN
    without a motion Jacobian).
    """

    direction: np.ndarray
    method: str
    in_residual_space: bool
    max_overlap: float
    margin_m: float
    best_margin_m: float
    binding: tuple
    motion_m: float


def _linprog(cost, a_ub, b_ub, n_free: int, a_eq=None, b_eq=None):
    """scipy's HiGHS LP with the first ``n_free`` variables free and the rest >= 0."""
    bounds = [(None, None)] * n_free + [(0, None)] * (len(cost) - n_free)
    return optimize.linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=bounds,
                            method="highs")


def cocontraction_direction(commands: np.ndarray, activation_jacobian: np.ndarray,
                            activation0: np.ndarray, saturation: np.ndarray,
                            motion_jacobian: np.ndarray | None = None,
                            first_level: float = COCONTRACTION_CHECK_LEVELS[0],
                            fibre_names=None, along=(), length_room=None
                            ) -> CocontractionDirection:
    """The cocontraction direction of Sec. II A, linearised at the neutral posture.

    The paper: "a direction of lambda change [in the space of the residual factors] which
    resulted in an increase in force in each of the modeled muscles", at a level where "at
    least one of the muscles has reached its maximum force" for 100 %. With ``R`` (m, m) =
    ``d(l(Q(lambda)) - lambda) / d lambda`` at the neutral equilibrium (the static activation
    of eq. 1, the posture following lambda), ``a0`` (m,) the activations there (m; negative:
    the fibre is slack by that much) and ``a_sat`` (m,) the activation at which eq. (2)
    reaches f_max, ``ln(1 + f_max / rho) / c``, a change ``v`` of lambda from neutral to
    100 % gains the activations ``g = R v`` and must satisfy, with a margin ``t`` (m)::

        g_i >= t                  every fibre's activation, hence force, rises;
        a0_i + first g_i >= t     every fibre is active at the first level (25 %);
        a0_i + g_i <= a_sat_i     none is past f_max at 100 % (linearised);
        (R + I) v >= -room        no fibre shortens by more than ``length_room`` (m,);
        R_p v >= t                for each ``R_p`` in ``along``: the activations also rise
                                  at those postures (the relinearisations of derive_basis).

    Step 1 (LP, scipy HiGHS): the largest margin ``t*`` in the residual space (``v`` in the
    orthogonal complement of the ``commands`` (k, m), ``|v_i| <= 0.05 m``). Where ``t* > 0``
    and ``motion_jacobian`` G (p, m) (m/m) is given, step 2 takes, among the changes there
    that keep ``t >= MARGIN_KEPT t*`` and saturate a first fibre exactly at 100 %
    (``a0_j + g_j = a_sat_j``, one LP per fibre j), the one of least linearised movement
    at 100 %, ``max_k |(G v)_k|`` (the paper's "without movement"). Where ``t* <= 0``
    no direction of the residual space raises every force: the fibres whose constraints must
    be relaxed there (an LP with one slack per fibre, least total slack at half the margin of
    the unrestricted problem) are ``binding``, and the direction is the nearest to the
    residual space that keeps that margin: the least change along any command at 100 %,
    ``max_k |a_k . v|`` (unit rows ``a_k``; a first fibre saturating at 100 %, one LP per
    fibre). ``fibre_names`` (m,) name the binding fibres in the method's sentence. Returns a
    :class:`CocontractionDirection`; raises :class:`FactorAnalysisError` when no direction at
    all raises every force.
    """
    A = np.asarray(commands, float)
    R = np.asarray(activation_jacobian, float)
    a0 = np.asarray(activation0, float) / _MM_M               # the LPs work in mm
    a_sat = np.asarray(saturation, float) / _MM_M
    m = A.shape[1]
    if R.shape != (m, m) or a0.shape != (m,) or a_sat.shape != (m,):
        raise FactorAnalysisError(f"activation Jacobian {R.shape}, activations {a0.shape} and "
                                  f"saturations {a_sat.shape} must match {m} fibres")
    eye, one, zero = np.eye(m), np.ones((m, 1)), np.zeros((m, 1))
    # rows in (v, t): -g + t <= 0; -first g + t <= a0; g <= a_sat - a0; +-v <= max step;
    # -R_p v + t <= 0 at the postures along the path
    along = [np.asarray(Rp, float) for Rp in along]
    room = np.full(m, np.inf) if length_room is None else \
        np.asarray(length_room, float) / _MM_M
    a_v = np.vstack([-R, -first_level * R, R, eye, -eye, -(R + eye)] + [-Rp for Rp in along])
    a_t = np.vstack([one, one, zero, zero, zero, zero] + [one] * len(along))
    b = np.concatenate([np.zeros(m), a0, a_sat - a0, np.full(2 * m, _MAX_STEP_M / _MM_M),
                        np.minimum(room, 1e6)] + [np.zeros(m)] * len(along))

    def best_margin(basis):
        """Largest t over v = basis y: (y, t) of the LP, or None."""
        k = basis.shape[1]
        res = _linprog(np.r_[np.zeros(k), -1.0], np.hstack([a_v @ basis, a_t]), b, k + 1)
        return (res.x[:k], float(res.x[k])) if res.success else (None, -np.inf)

    N = _complement_basis(A)                                    # (m, r)
    r = N.shape[1]
    y, best = best_margin(N)
    G = None if motion_jacobian is None else np.asarray(motion_jacobian, float)
    binding: tuple = ()
    if best > 0:
        v = N @ y
        margin = best
        method = ("in the residual space (orthogonal to the six commands): largest margin "
                  f"{best:.2f} mm of activation (LP)")
        if G is not None:
            # variables (y, tau): the rows at t = MARGIN_KEPT best, |G N y| <= tau, fibre j
            # saturating at 100 %; least tau
            p = G.shape[0]
            t = MARGIN_KEPT * best
            rows = np.vstack([np.hstack([a_v @ N, np.zeros((len(b), 1))]),
                              np.hstack([G @ N, -np.ones((p, 1))]),
                              np.hstack([-G @ N, -np.ones((p, 1))])])
            rhs = np.concatenate([b - a_t[:, 0] * t, np.zeros(2 * p)])
            found = None
            for j in range(m):
                res = _linprog(np.r_[np.zeros(r), 1.0], rows, rhs, r,
                               a_eq=np.r_[R[j] @ N, 0.0][None, :],
                               b_eq=np.array([a_sat[j] - a0[j]]))
                if res.success and (found is None or res.fun < found.fun):
                    found = res
            if found is not None:
                v, margin = N @ found.x[:r], t
                method += (f"; of those keeping {100 * MARGIN_KEPT:.0f} % of it, the least "
                           "linearised movement at 100 % (largest point displacement, LP)")
    else:
        _, t_full = best_margin(np.eye(m))
        if t_full <= 0:
            raise FactorAnalysisError("no direction of lambda change raises every fibre's "
                                      "static force at the neutral posture: cocontraction is "
                                      "undefined for this basis")
        margin = MARGIN_KEPT * t_full
        # binding fibres: least total slack (one per fibre, on its rise and 25 % rows) in
        # the residual space at this margin; variables (y, slack)
        slack = np.vstack([eye, eye, np.zeros((4 * m, m))] + [eye] * len(along))
        res = _linprog(np.r_[np.zeros(r), np.ones(m)], np.hstack([a_v @ N, -slack]),
                       b - a_t[:, 0] * margin, r)
        binding = tuple(int(i) for i in np.flatnonzero(res.x[r:] > 1e-6)) \
            if res.success else tuple(range(m))
        # nearest direction: the least lambda change along any command at 100 %,
        # max_k |a_k . v| (mm), with a first fibre saturating exactly at 100 % (one LP per
        # fibre j); variables (v, omega)
        An = A / np.linalg.norm(A, axis=1, keepdims=True)
        kc = An.shape[0]
        rows = np.vstack([np.hstack([a_v, np.zeros((len(b), 1))]),
                          np.hstack([An, -np.ones((kc, 1))]),
                          np.hstack([-An, -np.ones((kc, 1))])])
        rhs = np.concatenate([b - a_t[:, 0] * margin, np.zeros(2 * kc)])
        found = None
        for j in range(m):
            res = _linprog(np.r_[np.zeros(m), 1.0], rows, rhs, m,
                           a_eq=np.r_[R[j], 0.0][None, :], b_eq=np.array([a_sat[j] - a0[j]]))
            if res.success and (found is None or res.fun < found.fun):
                found = res
        if found is None:
            raise FactorAnalysisError("the nearest cocontraction direction was not found")
        v = found.x[:m]
        names = ", ".join(str(i) if fibre_names is None else fibre_names[i] for i in binding)
        method = (f"no direction of the residual space raises every force (binding: "
                  f"{names}); the nearest one that does, keeping {100 * MARGIN_KEPT:.0f} % of "
                  f"the unrestricted margin {t_full:.2f} mm (LP)")
    # the linearised 100 % of v: where its first fibre saturates
    g = R @ v
    scale = float(np.min((a_sat - a0)[g > 0] / g[g > 0])) if np.any(g > 0) else np.nan
    motion = float("nan") if G is None else float(np.max(np.abs(G @ v)) * scale) * _MM_M
    v = v / np.linalg.norm(v)
    An = A / np.linalg.norm(A, axis=1, keepdims=True)
    return CocontractionDirection(v, method, best > 0, float(np.max(np.abs(An @ v))),
                                  float(margin) * _MM_M, best * _MM_M, binding, motion)


def system_points(model, q: np.ndarray) -> np.ndarray:
    """Points whose displacement is the movement of the system (P, 2) m at ``q``: every
    tongue node, the incisor MN, the hyoid's body front and greater-horn tip (its outline,
    so that its rotation counts as the displacement it causes) and the larynx point."""
    from vocaltract.physics import bones
    from vocaltract.physics.model import BONE_DOFS
    k, g = model.kernel, model.geometry
    hyoid = bones.points_state(k, np.full(2, bones.HYOID, np.int64), np.zeros(2, np.int64),
                               np.asarray(g.hyoid_outline, float) - k.g0, q,
                               np.zeros(model.ndof))[0]
    larynx = [float(g.larynx[0]), q[k.ij + BONE_DOFS.index("larynx_height")]]
    return np.vstack([model.node_positions_q(q), model.landmarks_q(q)["MN"], hyoid, larynx])


def static_jacobians(model, lam: np.ndarray, q: np.ndarray, h: float = 1e-4):
    """Central differences at the equilibrium ``q`` of ``lam`` (36,) m, the posture following
    lambda: ``(G, R)`` with ``G`` (2 P, 36) the displacement of :func:`system_points` (x, y
    of each) per lambda change (m per m) and ``R`` (36, 36) the static activations'
    ``d(l(Q) - lambda)/d(lambda)`` (eq. 1 at rest, before the clip at zero)."""
    from vocaltract.physics.kinematics import fibre_kinematics

    def values(lam_):
        qq, _, _ = static_posture(model, lam_, q)
        length, _ = fibre_kinematics(model.kernel, qq, np.zeros_like(qq))
        return system_points(model, qq).ravel(), length - lam_

    g_cols, r_cols = [], []
    for i in range(len(lam)):
        e = np.zeros(len(lam))
        e[i] = h
        (gp, rp), (gm, rm) = values(lam + e), values(lam - e)
        g_cols.append((gp - gm) / (2 * h))
        r_cols.append((rp - rm) / (2 * h))
    return np.array(g_cols).T, np.array(r_cols).T


# ---------------------------------------------------------------------- model-based steps
def static_posture(model, lam: np.ndarray, q0: np.ndarray | None = None):
    """Static equilibrium (``Model.equilibrium``) -> (q (ndof,), landmarks dict, force (36,) N).

    ``force`` is each fibre's tension at equilibrium (eq. 2 static active force plus the
    passive term), from ``Model.muscle_state``.
    """
    state = model.equilibrium(lam, q0=q0)
    q = state.y[:model.ndof].copy()
    force = model.muscle_state(state, lam)["force"]
    return q, model.landmarks_q(q), np.asarray(force, float)


def tongue_effects(model, mean: np.ndarray, pcs: np.ndarray, sds: np.ndarray,
                   q_mean: np.ndarray, amplitude: float = IDENTIFY_AMPLITUDE_SD) -> np.ndarray:
    """``effects[j, c]`` (m): displacement of command c's named coordinate (TD y, TT y, TB x)
    between -amplitude and +amplitude SD of PC j from the mean lambda (static equilibria,
    reached from ``q_mean``, the mean posture, through the half amplitude)."""
    eff = np.zeros((len(pcs), len(TONGUE_COMMANDS)))

    def landmarks(step):
        q_half, _, _ = static_posture(model, mean + 0.5 * step, q_mean)
        return static_posture(model, mean + step, q_half)[1]

    for j, (v, sd) in enumerate(zip(pcs, sds)):
        lm_plus, lm_minus = landmarks(amplitude * sd * v), landmarks(-amplitude * sd * v)
        for c, name in enumerate(TONGUE_COMMANDS):
            mark, axis = TONGUE_COORDINATE[name]
            eff[j, c] = lm_plus[mark][axis] - lm_minus[mark][axis]
    return eff


def cocontraction_path(model, mean: np.ndarray, direction: np.ndarray, q_mean: np.ndarray,
                       step_m: float = 2e-3, max_m: float = 0.3, tol_m: float = 1e-5):
    """Walk from the mean lambda along ``direction`` with static equilibria (continuation).

    Returns ``(full_m, distances (k,), forces (k, 36) N, max_landmark_motion (k,) m)``:
    ``full_m`` is the distance (m) at which the first fibre's static active force reaches
    ``f_max`` (bisection to ``tol_m``), and the path samples up to it. Raises
    :class:`FactorAnalysisError` if no fibre reaches f_max within ``max_m``, and
    :class:`CocontractionPathError` if the equilibrium is lost on the way.
    """
    kern = model.kernel
    from vocaltract.physics.kinematics import fibre_kinematics

    def saturation(s, q0):
        """max_i unsaturated eq. (2) force / f_max at distance s, and the equilibrium."""
        lam = mean + s * direction
        q, lm, force = static_posture(model, lam, q0)
        length, _ = fibre_kinematics(kern, q, np.zeros_like(q))
        act = np.maximum(length - lam, 0.0)
        raw = kern.rho * np.expm1(np.minimum(kern.c * act, 700.0))
        return float(np.max(raw / kern.f_max)), q, lm, force

    ratio0, q, lm0, f0 = saturation(0.0, q_mean)
    dists, forces, motion = [0.0], [f0], [0.0]
    s_lo, q_lo = 0.0, q
    if ratio0 >= 1.0:
        raise FactorAnalysisError("a fibre is already at f_max at the mean lambda")
    s = 0.0
    while True:
        s = s_lo + step_m
        if s > max_m:
            raise FactorAnalysisError(f"no fibre reaches f_max within {max_m} m along the "
                                      f"cocontraction direction")
        try:
            ratio, q, lm, f = saturation(s, q_lo)
        except DivergenceError as exc:
            raise CocontractionPathError(
                f"static equilibrium lost {1e3 * s:.1f} mm along the cocontraction direction "
                f"before any fibre reached f_max: {exc}", s_lo, q_lo) from exc
        if ratio >= 1.0:
            break
        s_lo, q_lo = s, q
        dists.append(s)
        forces.append(f)
        motion.append(max(float(np.linalg.norm(lm[k] - lm0[k])) for k in lm0))
    s_hi = s
    while s_hi - s_lo > tol_m:
        mid = 0.5 * (s_lo + s_hi)
        ratio, q, _, _ = saturation(mid, q_lo)
        if ratio >= 1.0:
            s_hi = mid
        else:
            s_lo, q_lo = mid, q
    return s_lo, np.array(dists), np.array(forces), np.array(motion)


def bony_predictors(model, q: np.ndarray) -> np.ndarray:
    """The three regression predictors (n, 3) from fitted configurations ``q`` (n, ndof):
    jaw opening -alpha_j (rad), protrusion x0 (m), larynx height y_l (m)."""
    from vocaltract.physics.model import BONE_DOFS
    q = np.atleast_2d(np.asarray(q, float))
    ij = model.kernel.ij
    cols = []
    for name in REGRESSION_COMMANDS:
        dof, sign = PREDICTORS[name]
        cols.append(sign * q[:, ij + BONE_DOFS.index(dof)])
    return np.stack(cols, axis=1)


def cocontraction_levels(model, mean: np.ndarray, direction: np.ndarray, full_m: float,
                         q_mean: np.ndarray, levels=COCONTRACTION_CHECK_LEVELS) -> np.ndarray:
    """Static fibre tensions (len(levels) + 1, 36) N at the neutral posture and at each
    cocontraction level (fraction of ``full_m``, increasing), each equilibrium continued from
    the previous one."""
    q, _, f = static_posture(model, mean, q_mean)
    out = [f]
    for level in levels:
        q, _, f = static_posture(model, mean + level * full_m * direction, q)
        out.append(f)
    return np.array(out)


@dataclass
class DerivedBasis:
    """The basis plus the diagnostics ``derive-commands`` reports: the cocontraction
    direction's derivation (:class:`CocontractionDirection`), the walk to its 100 % level
    (:func:`cocontraction_path`) and the tensions at neutral and at
    :data:`COCONTRACTION_CHECK_LEVELS` (:func:`cocontraction_levels`)."""

    basis: CommandBasis
    analysis: FactorAnalysis
    pc_of_command: tuple[int, ...]
    tongue_effects: np.ndarray
    cocontraction: CocontractionDirection
    cocontraction_forces: np.ndarray
    cocontraction_distances: np.ndarray
    cocontraction_motion: np.ndarray
    level_forces: np.ndarray


#: Weight of the bones' points (MN, the hyoid's outline, the larynx) against the tongue
#: nodes in the least-motion step of the cocontraction direction (:func:`_cocontraction`).
#: Measured on the committed fits (2026-12-13) re-derived with the model of issue 15: with
#: weight 1 the least-motion direction turns the hyoid by 0.15-0.3 rad at 100 % (its horn tip
#: then moves less than the most-moving tongue node, which the largest-displacement measure
#: alone sees) and the equilibrium is lost 42 mm along it (the hyoid's rotation folds); with
#: 3 it turns by 0.15 rad or less and 100 % is reached with every force rising.
BONE_MOTION_WEIGHT = 3.0
#: Most linear programmes of :func:`_cocontraction` (each adds the activation Jacobians of
#: the postures where the nonlinear check failed).
COCONTRACTION_ITERATIONS = 4


def _cocontraction(model, mean: np.ndarray, q_mean: np.ndarray, commands: np.ndarray, say):
    """The cocontraction direction of ``commands`` (6, 36) at the mean posture, checked on
    the nonlinear model: :func:`cocontraction_direction` on the activation and motion
    Jacobians at ``q_mean`` (bone points weighted by :data:`BONE_MOTION_WEIGHT`; fibres not
    shorter than ``LAMBDA_SATURATED_RATIO`` of their rest length at 100 %), then the walk to
    100 % and the forces at :data:`COCONTRACTION_CHECK_LEVELS`. Where a force does not rise
    between two levels, or the equilibrium is lost on the way, the activation Jacobian there
    joins the "rising" constraints and the programme is solved again (at most
    :data:`COCONTRACTION_ITERATIONS` times). Returns the direction's
    :class:`CocontractionDirection`, ``full_m``, the walk's distances, forces and landmark
    motion, and the level forces; raises :class:`FactorAnalysisError` when no iteration
    passes."""
    from vocaltract.physics.model import LAMBDA_SATURATED_RATIO
    from vocaltract.physics.kinematics import fibre_kinematics
    k = model.kernel
    G, R = static_jacobians(model, mean, q_mean)
    n = 2 * k.n_nodes
    G[n:] *= BONE_MOTION_WEIGHT
    length, _ = fibre_kinematics(k, q_mean, np.zeros_like(q_mean))
    a_sat = np.log1p(k.f_max / k.rho) / k.c
    room = length - LAMBDA_SATURATED_RATIO * k.l_rest
    along, problems = [], []
    for attempt in range(COCONTRACTION_ITERATIONS):
        coco = cocontraction_direction(commands, R, length - mean, a_sat, G,
                                       fibre_names=model.fibre_names, along=along,
                                       length_room=room)
        v = coco.direction
        try:
            full, dists, forces, motion = cocontraction_path(model, mean, v, q_mean)
        except CocontractionPathError as exc:
            problems.append(str(exc).split(":")[0])
            say(f"  {problems[-1]}; linearising there")
            along.append(static_jacobians(model, mean + exc.reached_m * v, exc.q)[1])
            continue
        level_forces = cocontraction_levels(model, mean, v, full, q_mean)
        falls = [lv for lv, row in zip(COCONTRACTION_CHECK_LEVELS, np.diff(level_forces, axis=0))
                 if not np.all(row > 0)]
        if not falls:
            if problems:
                coco.method += (f"; {attempt + 1} programmes (linearised again where "
                                f"{'; '.join(problems)})")
            return coco, full, dists, forces, motion, level_forces
        problems.append("a force fell up to " + ", ".join(f"{100 * lv:g} %" for lv in falls))
        say(f"  {problems[-1]}; linearising there")
        for lv in falls:
            lam = mean + lv * full * v
            q_lv, _, _ = static_posture(model, lam, q_mean)
            along.append(static_jacobians(model, lam, q_lv)[1])
    raise FactorAnalysisError("no cocontraction direction passed the nonlinear check in "
                              f"{COCONTRACTION_ITERATIONS} programmes: " + "; ".join(problems))


def derive_basis(model, lambdas: np.ndarray, q: np.ndarray, q_guess: np.ndarray | None = None,
                 provenance: dict | None = None, progress=None) -> DerivedBasis:
    """Run the whole Sec. II A procedure on fitted ``lambdas`` (n, 36) m and configurations
    ``q`` (n, ndof) (successful frames only) and return the command basis.

    ``q_guess`` (ndof,) starts the mean-posture equilibrium (default: mean of ``q``);
    ``progress`` is an optional callable(str) for status lines.
    """
    say = progress or (lambda _msg: None)
    fa = two_step_factor_analysis(lambdas, bony_predictors(model, q))
    q0 = np.mean(q, axis=0) if q_guess is None else q_guess
    say("mean posture (static equilibrium at the mean lambda)")
    q_mean, _, _ = static_posture(model, fa.mean, q0)
    say(f"naming the tongue principal components (+-{IDENTIFY_AMPLITUDE_SD:g} SD equilibria)")
    eff = tongue_effects(model, fa.mean, fa.pc_directions, fa.pc_sd, q_mean)
    pc_of, signs = identify_tongue_commands(eff)
    tongue_dirs = np.array([signs[c] * fa.pc_directions[pc_of[c]] for c in range(3)])
    tongue_sd = np.array([fa.pc_sd[pc_of[c]] for c in range(3)])
    six = np.vstack([fa.regression_directions, tongue_dirs])
    sd = np.concatenate([fa.regression_sd, tongue_sd])
    say("cocontraction direction (linearised at the mean posture) and its 100 % level")
    coco, full, dists, forces, motion, level_forces = _cocontraction(model, fa.mean, q_mean,
                                                                     six, say)
    v_c = coco.direction
    frac = dict(fa.variance_fraction)
    for name, s in zip(COMMANDS, sd):
        frac[name] = float(s ** 2 / fa.total_variance)
    prov = dict(provenance or {})
    prov.update({
        "method": "two-step factor analysis (Sanguineti et al. 1998, Sec. II A), "
                  "vocaltract.inversion.factors: regression of lambda on jaw opening "
                  "(-alpha_j, rad), "
                  "jaw protrusion (x0, m) and larynx height (m) -> direction = normalised "
                  "coefficient vector, score = |B_k| (x_k - mean), SD = |B_k| std(x_k); PCA of "
                  "the residual -> first 3 PCs named by their +-1 SD effect on TD y, TT y, "
                  "TB x; cocontraction: a direction raising every fibre's static force from "
                  "the mean posture (activations linearised there), " + coco.method +
                  "; full_cocontraction_m = distance at which the first fibre's static force "
                  "reaches f_max",
        "signs": "jaw_rotation + = opening; jaw_protrusion + = forward; larynx_height + = up;"
                 " tongue_dorsum + = TD up; tongue_tip + = TT up; tongue_body + = TB forward",
        "n_frames": int(fa.n_samples),
        "tongue_pc_of_command": {c: int(pc_of[i]) for i, c in enumerate(TONGUE_COMMANDS)},
        "paper_variance_fraction": dict(PAPER_VARIANCE),
    })
    directions = np.vstack([six, v_c])
    assert directions.shape[0] == len(ALL_COMMANDS)
    basis = CommandBasis(tuple(model.fibre_names), fa.mean, directions, sd, float(full),
                         frac, prov)
    return DerivedBasis(basis, fa, pc_of, eff, coco, forces, dists, motion, level_forces)
