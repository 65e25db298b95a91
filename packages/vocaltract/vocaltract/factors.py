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

Step 3, cocontraction (:func:`cocontraction_direction`): the paper looks "in the space of the
residual factors" for a lambda change that raises every muscle's force, and notes that it
stiffens "without movement". Here it is the direction, in the orthogonal complement of the
six command directions, along which every lambda decreases (each fibre's activation
``l - lambda`` grows) with the least linearised motion of MN, TT, TB, TD and the hyoid (a
convex QP on the finite-difference landmark Jacobian at the mean posture); if the QP fails,
minus the all-ones vector projected onto that complement (or, if that has a non-negative
component, the linear programme maximising the smallest lambda decrease). When no direction
of that complement lowers every lambda (some combination of the commands has no negative
entry), the direction that does and is closest to the complement, if its largest |cosine|
with a command is at most ``MAX_COCONTRACTION_OVERLAP``.
:func:`cocontraction_path` checks with static equilibria that every fibre's force rises
along it, and ``full_cocontraction_m`` is the distance from the mean lambda at which the
first fibre's static force reaches its ``f_max`` (the paper's 100 %; Sec. II D).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from .commands import ALL_COMMANDS, COMMANDS, CommandBasis
from .errors import VocalTractError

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
#: every equilibrium exists (at 2 SD the first PC of the fitted corpus has none on one side).
IDENTIFY_AMPLITUDE_SD = 1.0
#: The paper's variance fractions (Sec. II A).
PAPER_VARIANCE = {"jaw_larynx": 0.158, "tongue": 0.405, "together": 0.57}


class FactorAnalysisError(VocalTractError):
    """The factor analysis cannot be carried out on the given data."""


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


#: Largest |cosine| between the cocontraction direction and a command accepted when no
#: direction orthogonal to the commands lowers every lambda (:func:`_least_overlap_direction`):
#: a guard against a "cocontraction" that is mostly a command (the basis of the fitted corpus,
#: 2026-12-13, needs 0.34 and moves the landmarks less at 100 % than the orthogonal LP
#: direction of the force-cost basis does).
MAX_COCONTRACTION_OVERLAP = 0.4


def _least_overlap_direction(commands: np.ndarray) -> tuple[np.ndarray, str]:
    """When no direction orthogonal to the commands (k, m) lowers every lambda: the unit
    direction that does, closest to their orthogonal complement, ``min |A v|^2 + 1e-6
    |v|^2 s.t. v_i <= -1`` (bounded linear least squares with the rows ``A`` normalised);
    raises :class:`FactorAnalysisError` if its largest |cosine| with a command exceeds
    :data:`MAX_COCONTRACTION_OVERLAP`."""
    A = np.asarray(commands, float)
    A = A / np.linalg.norm(A, axis=1, keepdims=True)
    m = A.shape[1]
    lhs = np.vstack([A, 1e-3 * np.eye(m)])
    res = optimize.lsq_linear(lhs, np.zeros(lhs.shape[0]), bounds=(-np.inf, -1.0))
    v = res.x / np.linalg.norm(res.x)
    overlap = float(np.max(np.abs(A @ v)))
    if not res.success or overlap > MAX_COCONTRACTION_OVERLAP:
        raise FactorAnalysisError(
            f"no direction orthogonal to the six commands lowers every lambda, and the one "
            f"closest to orthogonal still has |cos| = {overlap:.2f} > "
            f"{MAX_COCONTRACTION_OVERLAP} with a command: cocontraction is undefined for "
            f"this basis")
    return v, ("no direction orthogonal to the six commands lowers every lambda: the one "
               f"closest to orthogonal (bounded least squares), largest |cos| with a "
               f"command {overlap:.3f}")


def cocontraction_direction(commands: np.ndarray,
                            motion_jacobian: np.ndarray | None = None) -> tuple[np.ndarray, str]:
    """Unit direction (m,) orthogonal to the rows of ``commands`` (k, m) along which every
    lambda decreases; returns it and a description of the method used.

    Without ``motion_jacobian``: ``-P 1 / |P 1|`` (``P`` the projector on the complement of
    the commands), or, if some of its components are >= 0, the solution of the linear
    programme ``max t  s.t. (N z)_i <= -t, |N z|_inf <= 1`` over the complement's basis N.
    With ``motion_jacobian`` G (p, m) (landmark displacement per lambda change, m/m): the
    direction of least linearised motion, ``min |G v|^2 + eps |v|^2  s.t. v = N z,
    v_i <= -1`` (a convex QP, SLSQP), normalised; ``eps`` = 1e-6 of the mean diagonal of
    G^T G keeps it bounded. If no direction orthogonal to the commands lowers every lambda,
    the one closest to orthogonal that does (:func:`_least_overlap_direction`, without the
    least-motion step), or :class:`FactorAnalysisError` if even that one is far from
    orthogonal.
    """
    A = np.asarray(commands, float)
    m = A.shape[1]
    basis = _complement_basis(A)                     # (m, r)
    r = basis.shape[1]
    v = -basis @ (basis.T @ np.ones(m))
    first = None
    if np.linalg.norm(v) > 1e-9:
        v = v / np.linalg.norm(v)
        if np.all(v < 0):
            first = v
    if first is None:
        cost = np.zeros(r + 1)
        cost[-1] = -1.0
        a_ub = np.vstack([np.hstack([basis, np.ones((m, 1))]),       # N z + t <= 0
                          np.hstack([basis, np.zeros((m, 1))]),      # N z <= 1
                          np.hstack([-basis, np.zeros((m, 1))])])    # -N z <= 1
        b_ub = np.concatenate([np.zeros(m), np.ones(m), np.ones(m)])
        res = optimize.linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=[(None, None)] * (r + 1),
                               method="highs")
        if not res.success or res.x[-1] <= 1e-9:
            return _least_overlap_direction(A)
        v = basis @ res.x[:r]
        first = v / np.linalg.norm(v)
        method = ("direction orthogonal to the six commands maximising the smallest lambda "
                  "decrease (linear programme)")
    else:
        method = "minus the all-ones vector projected off the six commands"
    if motion_jacobian is None:
        return first, method
    G = np.asarray(motion_jacobian, float) @ basis               # (p, r)
    H = G.T @ G
    H = H + 1e-6 * max(np.trace(H) / r, 1e-300) * np.eye(r)
    z0 = basis.T @ (first / -np.max(first))                     # feasible: N z0 <= -1
    res = optimize.minimize(lambda z: (z @ H @ z, 2.0 * H @ z), z0, jac=True,
                            method="SLSQP",
                            constraints=[{"type": "ineq", "fun": lambda z: -basis @ z - 1.0,
                                          "jac": lambda z: -basis}],
                            options={"maxiter": 500, "ftol": 1e-14})
    v = basis @ res.x
    if not (res.success and np.all(v < 0)) or res.x @ H @ res.x > z0 @ H @ z0:
        return first, method + " (the least-motion QP failed: " + str(res.message) + ")"
    return v / np.linalg.norm(v), ("direction orthogonal to the six commands lowering every "
                                   "lambda with the least linearised landmark motion (QP)")


def landmark_jacobian(model, lam: np.ndarray, q: np.ndarray, h: float = 1e-4) -> np.ndarray:
    """Central-difference ``d(landmarks)/d(lambda)`` (10, 36) at the equilibrium ``q`` of
    ``lam``: rows MN, TT, TB, TD (x, y) and the hyoid centre (x, y), in m per m."""
    from .model import BONE_DOFS
    ih = model.kernel.ij + BONE_DOFS.index("hyoid_x")

    def points(lam_):
        qq, lm, _ = static_posture(model, lam_, q)
        return np.concatenate([lm["MN"], lm["TT"], lm["TB"], lm["TD"], qq[ih:ih + 2]])

    cols = []
    for i in range(len(lam)):
        e = np.zeros(len(lam))
        e[i] = h
        cols.append((points(lam + e) - points(lam - e)) / (2 * h))
    return np.array(cols).T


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
    started from ``q_mean``, the mean posture)."""
    eff = np.zeros((len(pcs), len(TONGUE_COMMANDS)))
    for j, (v, sd) in enumerate(zip(pcs, sds)):
        _, lm_plus, _ = static_posture(model, mean + amplitude * sd * v, q_mean)
        _, lm_minus, _ = static_posture(model, mean - amplitude * sd * v, q_mean)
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
    :class:`FactorAnalysisError` if no fibre reaches f_max within ``max_m``.
    """
    kern = model.kernel
    from .system import fibre_kinematics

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
        ratio, q, lm, f = saturation(s, q_lo)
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
    from .model import BONE_DOFS
    q = np.atleast_2d(np.asarray(q, float))
    ij = model.kernel.ij
    cols = []
    for name in REGRESSION_COMMANDS:
        dof, sign = PREDICTORS[name]
        cols.append(sign * q[:, ij + BONE_DOFS.index(dof)])
    return np.stack(cols, axis=1)


@dataclass
class DerivedBasis:
    """The basis plus the diagnostics ``derive-commands`` reports."""

    basis: CommandBasis
    analysis: FactorAnalysis
    pc_of_command: tuple[int, ...]
    tongue_effects: np.ndarray
    cocontraction_method: str
    cocontraction_forces: np.ndarray
    cocontraction_distances: np.ndarray
    cocontraction_motion: np.ndarray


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
    say("naming the tongue principal components (+-1 SD equilibria)")
    eff = tongue_effects(model, fa.mean, fa.pc_directions, fa.pc_sd, q_mean)
    pc_of, signs = identify_tongue_commands(eff)
    tongue_dirs = np.array([signs[c] * fa.pc_directions[pc_of[c]] for c in range(3)])
    tongue_sd = np.array([fa.pc_sd[pc_of[c]] for c in range(3)])
    six = np.vstack([fa.regression_directions, tongue_dirs])
    sd = np.concatenate([fa.regression_sd, tongue_sd])
    say("cocontraction direction and its 100 % level")
    v_c, method = cocontraction_direction(six, landmark_jacobian(model, fa.mean, q_mean))
    full, dists, forces, motion = cocontraction_path(model, fa.mean, v_c, q_mean)
    frac = dict(fa.variance_fraction)
    for name, s in zip(COMMANDS, sd):
        frac[name] = float(s ** 2 / fa.total_variance)
    prov = dict(provenance or {})
    prov.update({
        "method": "two-step factor analysis (Sanguineti et al. 1998, Sec. II A), "
                  "vocaltract.factors: regression of lambda on jaw opening (-alpha_j, rad), "
                  "jaw protrusion (x0, m) and larynx height (m) -> direction = normalised "
                  "coefficient vector, score = |B_k| (x_k - mean), SD = |B_k| std(x_k); PCA of "
                  "the residual -> first 3 PCs named by their +-1 SD effect on TD y, TT y, "
                  "TB x; cocontraction: " + method + "; full_cocontraction_m = distance at "
                  "which the first fibre's static force reaches f_max",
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
    return DerivedBasis(basis, fa, pc_of, eff, method, forces, dists, motion)
