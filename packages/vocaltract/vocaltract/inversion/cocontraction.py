"""The cocontraction command (paper Sec. II A), step 3 of the factor analysis of
:mod:`vocaltract.inversion.factors` (:func:`cocontraction_direction`,
:func:`checked_cocontraction`): the paper looks "in the space of the residual factors (the
factors not already included in the set of jaw, tongue, and larynx commands)" for "a
direction of lambda change which resulted in an increase in force in each of the modeled
muscles", and notes that it stiffens "without movement". Here the residual space is the
orthogonal complement of the six command directions, and the condition is on every fibre's
static force, linearised at the mean posture (the posture following lambda: the
activations' Jacobian :func:`static_jacobians`):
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

from dataclasses import dataclass

import numpy as np
from scipy import optimize

from vocaltract.errors import DivergenceError
from vocaltract.inversion.factors import FactorAnalysisError, static_posture


class CocontractionPathError(FactorAnalysisError):
    """The static equilibrium is lost along the cocontraction direction before a fibre
    reaches f_max; ``reached_m`` (m) and ``q`` (ndof,) are the last equilibrium found."""

    def __init__(self, message: str, reached_m: float, q: np.ndarray):
        super().__init__(message)
        self.reached_m, self.q = reached_m, q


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


#: Weight of the bones' points (MN, the hyoid's outline, the larynx) against the tongue
#: nodes in the least-motion step of the cocontraction direction (:func:`checked_cocontraction`).
#: Measured on the committed fits (2026-12-13) re-derived with the model of issue 15: with
#: weight 1 the least-motion direction turns the hyoid by 0.15-0.3 rad at 100 % (its horn tip
#: then moves less than the most-moving tongue node, which the largest-displacement measure
#: alone sees) and the equilibrium is lost 42 mm along it (the hyoid's rotation folds); with
#: 3 it turns by 0.15 rad or less and 100 % is reached with every force rising.
BONE_MOTION_WEIGHT = 3.0
#: Most linear programmes of :func:`checked_cocontraction` (each adds the activation Jacobians of
#: the postures where the nonlinear check failed).
COCONTRACTION_ITERATIONS = 4


def checked_cocontraction(model, mean: np.ndarray, q_mean: np.ndarray, commands: np.ndarray,
                          say):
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
