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

Step 3, the cocontraction direction, is :mod:`vocaltract.inversion.cocontraction`; the whole
procedure, fitted lambdas -> command basis,
:func:`vocaltract.inversion.command_basis.derive_basis`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from vocaltract.errors import VocalTractError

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
