"""Per-frame static inversion: lambdas and configuration from an observed frame (Sec. II A).

For one observed frame (upper tongue contour, optionally the lower incisor MN, the larynx
height and the jaw and hyoid poses) find the 36 thresholds ``lambda`` (m) and the
configuration ``Q`` that minimise the cost subject to the paper's constraints, "the
requirements that the system be in mechanical equilibrium, and that the nodes on the upper
side of the tongue mesh lay on the empirically observed tongue contour" (Sec. II A):

(a) static equilibrium: every generalised force of eq. (A7) with ``Qdot = Qddot = 0``
    (tongue elasticity and weight, bones' weight, palate contact, fibre tensions) balances;
(b) the 8 upper-surface nodes lie on the observed contour: node ``k`` sits at arc length
    ``s_k`` of the contour polyline with its corners rounded (a smooth curve within a
    fraction of a millimetre of the polyline, :class:`vocaltract.inversion.fit_nlp.ContourCurve`),
    in
    order, each within its window of ``config/fit.yaml`` (``contour``); the tip slides along
    the contour like the other nodes;
(c) observed bony DOF are met (MN -> the jaw's two DOF through :meth:`Fitter.jaw_from_incisor`,
    larynx height, jaw pose, hyoid pose); unobserved ones are free within the plausible
    ranges of ``config/fit.yaml``, and an unobserved hyoid's height follows an observed
    larynx's within the ``hyoid_larynx`` tolerance (:func:`hyoid_height_range`);

while minimising either cost:

- ``cocontraction`` (eq. 3): ``sum_i (l_i(Q) - lambda_i)^2`` (m^2);
- ``force``: ``sum_i (f_i / CSA_i)^2`` (N^2/m^4) with ``f_i`` the static fibre tension (N)
  and ``CSA_i`` its share of the muscle's cross-section (Table I). The jaw, hyoid and larynx
  muscles have no CSA in Table I; for them ``f_i / f_max_i`` is used, multiplied by the
  median specific tension ``sigma = f_max / CSA`` of the muscles that have one so that both
  kinds of term are stresses, i.e. their CSA is taken as ``f_max_i / sigma``.

Formulation. At rest the fibre length is constant, so eq. (1) gives the activation
``A = [l - lambda]^+`` and eq. (2) the static active force ``a = min(rho (exp(c A) - 1),
f_max)``, and the equilibrium is linear in ``a``:

    F(Q, a) = G(Q) + J^T f_c(Q) - J_l(Q)^T (fv(0) a + K_p [l(Q) - l_rest]^+) = 0   (A7)

(``[.]^+`` of the passive tension rounded, :func:`vocaltract.physics.muscles.passive_force`)

So the unknowns are ``Q``, ``a`` in ``[0, f_max]`` (36) and the node arc lengths ``s``
(8); ``lambda`` follows as ``l(Q) - ln(1 + a / rho) / c``. A fibre with ``a = 0`` gets
``lambda = l`` (any ``lambda >= l`` gives no force; ``l`` is the one of least
cocontraction). The cocontraction cost is then ``sum (ln(1 + a/rho) / c)^2``.

Solver: IPOPT (through casadi) on the full-space program of :mod:`vocaltract.inversion.fit_nlp`,
with
sparse exact first derivatives and the exact Hessian of the Lagrangian; a warm start reuses
the previous frame's solution and multipliers (:meth:`Fitter.fit`). When no configuration
meets the equalities, the *nearest* one is returned: the static equilibrium with bounded
forces that minimises the upper nodes' squared distance to the contour curve
(``status = "approximate"``, ``success = False``); if that nearest point turns out to meet
the node tolerance, the exact program is solved again from it.

Success is the paper's criterion (:meth:`Fitter.assess`): the relative equilibrium residual
(recomputed from the fitted ``lambda`` through :meth:`Model.static_forces`) is at most
``equilibrium.relative_tolerance``, every static fibre force lies in ``[0, f_max]``, the
observed bones are met, and every upper-surface node lies within
``contour.node_tolerance_m`` of the observed contour polyline. (An observed bony pose
outside the plausible ranges is reported, ``plausible = False``, but is not a failure: the
observation is met; unobserved bones are bounded to those ranges.) Statuses
(:data:`STATUSES`): ``optimal`` (criterion met, the solver converged to a local minimum of
the cost), ``feasible`` (criterion met, the solver stopped before proving optimality),
``approximate`` (the nearest equilibrium; the node tolerance is not met), ``failed`` (not
even an equilibrium with bounded forces was found; the best point is returned).

Fit quality reported (definitions):

- ``node_distance_max``: the largest distance (m) of an upper node from the observed contour
  polyline (the success criterion's figure);
- ``contour_rms_m`` / ``max_contour_dist_m``: RMS and maximum distance (m) from the observed
  contour points of the covered part (arc length between the first and last node) to the
  fitted upper-surface polyline (the element edges between the upper nodes, so they include
  the chord sag of the 8 straight edges): shape figures, not success conditions;
- ``equilibrium_residual_n``: ``max_i |F_i|`` at the solution, recomputed from the fitted
  ``lambda`` through :meth:`Model.static_forces` (N; rotation rows N m);
- ``relative_residual``: that divided by the largest absolute entry of the three terms
  (passive elastic + gravity, contact, muscle tensions).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numba import njit

from vocaltract.physics import contact, kinematics, linearisation, maeda, motion
from vocaltract.errors import ConfigError, VocalTractError
from vocaltract.physics.model import BONE_DOFS
from vocaltract.paths import CONFIG_DIR, read_yaml

DEFAULT_FIT_PATH = CONFIG_DIR / "fit.yaml"
COSTS = ("cocontraction", "force")
#: Outcomes of a fit (module docstring); the first two are successes.
STATUSES = ("optimal", "feasible", "approximate", "failed")
#: An observed bony DOF counts as met within this (m or rad): the solver fixes it exactly.
BONE_MET_TOL = 1e-9
#: An observed incisor counts as met within this distance of the fitted MN (m).
INCISOR_MET_TOL_M = 1e-6


class FitInputError(VocalTractError):
    """A malformed observation; the message says what is wrong."""


def load_fit_parameters(path: Path | str | None = None) -> dict:
    """Parse ``config/fit.yaml`` (or ``path``)."""
    return read_yaml(path if path is not None else DEFAULT_FIT_PATH, "fit parameters")


def hyoid_height_range(params: dict, rest: dict, larynx_height: float) -> tuple[float, float]:
    """Hyoid-centre heights (m) that ``config/fit.yaml``'s ``hyoid_larynx`` relation allows
    with the larynx at ``larynx_height`` (m): ``y_h - y_h,rest = slope (y_l - y_l,rest) +-
    tolerance`` (the hyoid follows the larynx, see there), ``rest`` the rest bony DOF by
    name (``hyoid_y``, ``larynx_height``, m). The whole real line when the relation is
    absent (null)."""
    rel = params.get("hyoid_larynx")
    if rel is None:
        return -np.inf, np.inf
    centre = rest["hyoid_y"] + float(rel["slope"]) * (larynx_height - rest["larynx_height"])
    tol = float(rel["tolerance_m"])
    return centre - tol, centre + tol


# --------------------------------------------------------------------------- observations


def _segments_intersect(p: np.ndarray) -> tuple[int, int] | None:
    """First pair of non-adjacent segments of polyline ``p`` (P, 2) that cross, else None."""
    a, b = p[:-1], p[1:]
    n = len(a)
    for i in range(n - 2):
        j = np.arange(i + 2, n)
        d1, d2 = b[i] - a[i], b[j] - a[j]
        den = d1[0] * d2[:, 1] - d1[1] * d2[:, 0]
        r = a[j] - a[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (r[:, 0] * d2[:, 1] - r[:, 1] * d2[:, 0]) / den
            u = (r[:, 0] * d1[1] - r[:, 1] * d1[0]) / den
        hit = (den != 0) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
        if hit.any():
            return i, int(j[np.argmax(hit)])
    return None


def _finite(value, name: str, shape=None) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise FitInputError(f"{name} must be numeric, got {value!r}") from exc
    if shape is not None and arr.shape != shape:
        raise FitInputError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise FitInputError(f"{name} contains NaN or inf: {arr.tolist()}")
    return arr


@dataclass(frozen=True)
class Observation:
    """One observed frame, model frame, SI units.

    Attributes
    ----------
    contour : ndarray (P, 2)
        Upper tongue contour (m), back (root) to front (tip), P >= 5.
    incisor : ndarray (2,) or None
        Lower incisor tip MN, absolute (m).
    larynx_height : float or None
        Absolute y of the larynx point (m).
    jaw : (float, float) or None
        Jaw pose: protrusion = condyle abscissa ``jaw_x0`` (m), rotation (rad).
    hyoid : (float, float, float) or None
        Hyoid centre of mass x, y (m) and angle from rest (rad).
    """

    contour: np.ndarray
    incisor: np.ndarray | None = None
    larynx_height: float | None = None
    jaw: tuple[float, float] | None = None
    hyoid: tuple[float, float, float] | None = None

    @classmethod
    def from_dict(cls, d: dict) -> "Observation":
        """The fit-frame JSON format of issue 4 (``cost`` is ignored here)."""
        if not isinstance(d, dict):
            raise FitInputError(f"a frame must be a JSON object, got {type(d).__name__}")
        if "contour" not in d:
            raise FitInputError("frame has no 'contour'")
        contour = _finite(d["contour"], "contour")
        if contour.ndim != 2 or contour.shape[1] != 2:
            raise FitInputError(f"contour must be a list of [x, y] pairs, got shape "
                                f"{contour.shape}")
        incisor = None if d.get("incisor") is None else _finite(d["incisor"], "incisor", (2,))
        lar = d.get("larynx_height")
        lar = None if lar is None else float(_finite(lar, "larynx_height", ()))
        jaw = d.get("jaw")
        if jaw is not None:
            try:
                jaw = (jaw["protrusion"], jaw["rotation"])
            except (KeyError, TypeError) as exc:
                raise FitInputError(f"jaw must be {{'protrusion': m, 'rotation': rad}}, got "
                                    f"{jaw!r}") from exc
            jaw = tuple(float(v) for v in _finite(jaw, "jaw", (2,)))
        hyoid = d.get("hyoid")
        if hyoid is not None:
            try:
                hyoid = (hyoid["x"], hyoid["y"], hyoid["angle"])
            except (KeyError, TypeError) as exc:
                raise FitInputError(f"hyoid must be {{'x': m, 'y': m, 'angle': rad}}, got "
                                    f"{hyoid!r}") from exc
            hyoid = tuple(float(v) for v in _finite(hyoid, "hyoid", (3,)))
        return cls(contour=contour, incisor=incisor, larynx_height=lar, jaw=jaw, hyoid=hyoid)

    @classmethod
    def from_corpus_frame(cls, frame) -> "Observation":
        """Contour, MN (protrusion included) and larynx height of a ``CorpusFrame``."""
        return cls(contour=np.asarray(frame.contour, float).copy(),
                   incisor=np.asarray(frame.mn, float).copy(),
                   larynx_height=float(frame.larynx[1]))

    def validate(self, model, params: dict | None = None) -> None:
        """Raise :class:`FitInputError` if the observation cannot be fitted by ``model``.

        Checks: finite numbers; contour (P, 2) with P >= ``min_points``; no repeated
        consecutive points; ordered back to front (the front end is anterior of the root
        end); not self-intersecting; every point inside the vocal tract (at most
        ``max_wall_penetration_m`` behind the palate/pharynx wall and at most
        ``max_wall_distance_m`` from it); an observed jaw pose consistent with an observed
        incisor.
        """
        val = (params or load_fit_parameters())["validation"]
        c = _finite(self.contour, "contour")
        if c.ndim != 2 or c.shape[1] != 2:
            raise FitInputError(f"contour must have shape (P, 2), got {c.shape}")
        if len(c) < int(val["min_points"]):
            raise FitInputError(f"contour has {len(c)} points; at least "
                                f"{val['min_points']} are needed")
        seg = np.linalg.norm(np.diff(c, axis=0), axis=1)
        if np.any(seg < 1e-6):
            k = int(np.argmax(seg < 1e-6))
            raise FitInputError(f"contour points {k} and {k + 1} coincide")
        if c[-1, 0] <= c[0, 0]:
            raise FitInputError("contour is not ordered back (root) to front (tip): its last "
                                f"point x = {c[-1, 0]:.4f} m is not anterior of its first "
                                f"x = {c[0, 0]:.4f} m")
        hit = _segments_intersect(c)
        if hit is not None:
            raise FitInputError(f"contour is self-intersecting (segments {hit[0]} and "
                                f"{hit[1]}): unordered points?")
        k = model.kernel
        for i, p in enumerate(c):
            _, dist, _ = contact.closest_point(p, k.seg_a, k.seg_b, k.seg_n)
            if dist < -val["max_wall_penetration_m"]:
                raise FitInputError(f"contour point {i} ({p[0]:.4f}, {p[1]:.4f}) m lies "
                                    f"{-1e3 * dist:.1f} mm behind the palate/pharynx wall: "
                                    "outside the oral cavity")
            if dist > val["max_wall_distance_m"]:
                raise FitInputError(f"contour point {i} ({p[0]:.4f}, {p[1]:.4f}) m is "
                                    f"{1e3 * dist:.1f} mm from the vocal-tract wall: outside "
                                    "the oral cavity")
        if self.incisor is not None:
            _finite(self.incisor, "incisor", (2,))
        if self.larynx_height is not None:
            _finite(self.larynx_height, "larynx_height", ())
        if self.jaw is not None:
            _finite(self.jaw, "jaw", (2,))
        if self.hyoid is not None:
            _finite(self.hyoid, "hyoid", (3,))
        if self.jaw is not None and self.incisor is not None:
            q = model.rest_configuration()
            q[k.ij:k.ij + 2] = self.jaw
            mn = model.landmarks_q(q)["MN"]
            gap = float(np.linalg.norm(mn - self.incisor))
            if gap > val["incisor_jaw_consistency_m"]:
                raise FitInputError(f"the observed jaw pose puts MN {1e3 * gap:.2f} mm from "
                                    "the observed incisor")


# --------------------------------------------------------------------------- results


@dataclass
class FitResult:
    """Outcome of :meth:`Fitter.fit` (see the module docstring for the definitions).

    ``lam`` (36,) m in model fibre order; ``q`` (ndof,) the fitted configuration;
    ``force`` (36,) N the static active forces ``a``; ``arc_fraction`` (8,) the upper
    nodes' positions along the contour (fraction of its arc length); ``status`` one of
    :data:`STATUSES`; ``node_distance_max`` (m) the largest distance of an upper node from
    the contour polyline; ``bones`` the bony DOF by name (m, rad) and ``plausible`` whether
    they lie within the ranges of ``config/fit.yaml`` (``implausible`` names those that do
    not).
    """

    success: bool
    message: str
    lam: np.ndarray
    q: np.ndarray
    contour_rms_m: float
    max_contour_dist_m: float
    equilibrium_residual_n: float
    relative_residual: float
    cost_name: str
    cost: float
    iterations: int
    solve_time_s: float
    force: np.ndarray = field(default_factory=lambda: np.zeros(0))
    arc_fraction: np.ndarray = field(default_factory=lambda: np.zeros(0))
    status: str = "failed"
    node_distance_max: float = float("nan")
    bones: dict = field(default_factory=dict)
    plausible: bool = False
    implausible: tuple = ()
    #: The solver's final point and multipliers (the warm start of the next frame).
    solver_state: object = None

    def to_dict(self, model) -> dict:
        """The fit-frame ``--json`` output (plus diagnostics)."""
        lm = model.landmarks_q(self.q)
        x = model.node_positions_q(self.q)
        return {
            "success": bool(self.success), "status": self.status, "message": self.message,
            "node_distance_max": float(self.node_distance_max),
            "contour_rms_m": float(self.contour_rms_m),
            "max_contour_dist_m": float(self.max_contour_dist_m),
            "equilibrium_residual_n": float(self.equilibrium_residual_n),
            "relative_residual": float(self.relative_residual),
            "cost": float(self.cost), "cost_name": self.cost_name,
            "iterations": int(self.iterations), "solve_time_s": float(self.solve_time_s),
            "lambda": {n: float(v) for n, v in zip(model.fibre_names, self.lam)},
            "state": {
                "bones": {n: float(self.bones.get(n, np.nan)) for n in BONE_DOFS},
                "landmarks": {n: [float(v[0]), float(v[1])] for n, v in lm.items()},
                "upper_surface": x[model.geometry.upper_surface].tolist(),
                "node_arc_fraction": [float(v) for v in self.arc_fraction],
                "q": [float(v) for v in self.q],
            },
            "force_n": {n: float(v) for n, v in zip(model.fibre_names, self.force)},
            "plausible": bool(self.plausible), "implausible": list(self.implausible),
        }


def polyline_distances(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (m) of each point (P, 2) to the polyline (K, 2), (P,)."""
    a, b = polyline[:-1], polyline[1:]
    d = b - a
    t = np.clip(((points[:, None, :] - a) * d).sum(-1) / (d * d).sum(-1), 0.0, 1.0)
    foot = a + t[..., None] * d
    return np.linalg.norm(points[:, None, :] - foot, axis=-1).min(axis=1)


# --------------------------------------------------------------------------- compiled parts


@njit(cache=True)
def _equilibrium_and_jacobian(kern, q, a, steps):
    """``F(Q, a)`` (ndof,) of eq. (A7) at rest and ``dF/dQ`` (ndof, ndof).

    :func:`linearisation.linearised_matrix` (``-K`` of the tongue FE and the fibres) is exact but
    for the terms it leaves out: the palate contact of a node whose nearest wall point is a
    vertex, and the rotation of the bones' point Jacobians, ``sum_p f_p . d2 p / dq2``,
    which is nonzero only on three diagonal entries (jaw ``x0`` through the curved condyle
    path, jaw rotation, hyoid angle: a point's second derivative in one of these has no
    component along another bony DOF). So: the contact of every boundary node is a forward
    difference of its own contact force (2 x 2, mapped through the node's point Jacobian),
    and the three diagonal entries come from one forward difference of ``F`` along the three
    DOF together (``steps`` (ndof,), m or rad), less their exact off-diagonal couplings.
    """
    zero = np.zeros(kern.ndof)
    base, _, _ = motion.forces(kern, q, zero, a, True, True)
    jac = -linearisation.linearised_matrix(kern, q, zero, a, 0.0, 0.0, 1.0, False)
    x, _, _, pj, pd, pn = kinematics.node_points(kern, q, zero)
    h = steps[0]                                   # a length step (a tongue coordinate)
    stiff = np.zeros((2, 2))
    for i in kern.contact_nodes:
        fx, fy, _, _, _, _ = contact.node_contact(
            x[i, 0], x[i, 1], kern.seg_a, kern.seg_b, kern.seg_n, kern.k_contact,
            kern.contact_width, kern.contact_cutoff)
        for c in range(2):
            px, py = x[i, 0] + (h if c == 0 else 0.0), x[i, 1] + (h if c == 1 else 0.0)
            gx, gy, _, _, _, _ = contact.node_contact(
                px, py, kern.seg_a, kern.seg_b, kern.seg_n, kern.k_contact,
                kern.contact_width, kern.contact_cutoff)
            stiff[0, c] = (gx - fx) / h
            stiff[1, c] = (gy - fy) / h
        if stiff[0, 0] == 0.0 and stiff[0, 1] == 0.0 and stiff[1, 0] == 0.0 and \
                stiff[1, 1] == 0.0:
            continue                               # out of contact
        for u in range(pn[i]):
            for v in range(pn[i]):
                acc = 0.0
                for c in range(2):
                    for e in range(2):
                        acc += pj[i, c, u] * stiff[c, e] * pj[i, e, v]
                jac[pd[i, u], pd[i, v]] += acc
    rot = np.array([kern.ij, kern.ij + 1, kern.ih + 2])
    qq = q.copy()
    for r in rot:
        qq[r] += steps[r]
    g, _, _ = motion.forces(kern, qq, zero, a, True, True)
    for r in rot:
        known = 0.0
        for s in rot:
            if s != r:
                known += steps[s] * jac[r, s]
        jac[r, r] = (g[r] - base[r] - known) / steps[r]
    return base, jac


@njit(cache=True)
def _equilibrium(kern, q, a):
    g, _, _ = motion.forces(kern, q, np.zeros(kern.ndof), a, True, True)
    return g


# --------------------------------------------------------------------------- the fitter


class Fitter:
    """Per-frame inversion of ``model`` (see the module docstring).

    Parameters
    ----------
    model : vocaltract.physics.model.Model
    cost : {"cocontraction", "force"}
        Default cost of :meth:`fit`.
    params : dict, optional
        Parsed ``config/fit.yaml`` (default: that file).
    solver : str, optional
        A solver variant of ``solver.variants`` in ``config/fit.yaml`` (default:
        ``solver.default``, the production solver; the others are for ``bench fit``).
    """

    def __init__(self, model, cost: str = "cocontraction", params: dict | None = None,
                 solver: str | None = None):
        if cost not in COSTS:
            raise FitInputError(f"unknown cost {cost!r}; expected one of {COSTS}")
        self.model, self.cost = model, cost
        self.params = params if params is not None else load_fit_parameters()
        sp = self.params["solver"]
        self.solver_name = solver or sp["default"]
        if self.solver_name not in sp["variants"]:
            raise ConfigError(f"unknown solver variant {self.solver_name!r}; config/fit.yaml "
                              f"has {sorted(sp['variants'])}")
        k = model.kernel
        self.upper = np.asarray(model.geometry.upper_surface, np.int64)
        if np.any(k.node_body[self.upper] != 0):
            raise ConfigError("the fitter needs every upper-surface node to be free")
        self.angle_dofs = np.array([k.ij + BONE_DOFS.index(n)
                                    for n in ("jaw_rotation", "hyoid_angle")])
        e = self.params["equilibrium"]
        #: forward-difference steps of dF/dQ per DOF (ndof,), m or rad
        self.fd_steps = np.where(np.isin(np.arange(k.ndof), self.angle_dofs),
                                 e["fd_step_rad"], e["fd_step_m"])
        self.q_rest = model.rest_configuration()
        x_up = model.node_positions_q(self.q_rest)[self.upper]
        gaps = np.linalg.norm(np.diff(x_up, axis=0), axis=1)
        mean = maeda.mean_contour()
        sig = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(mean, axis=0), axis=1))])
        self.rest_gap, self.rest_length = float(gaps.min()), float(sig[-1])
        # rest arc fractions of the upper nodes on the mean contour (cold start)
        first = np.argmin(np.linalg.norm(mean - x_up[0], axis=1))
        s0 = sig[first]
        self.rest_fraction = (s0 + np.concatenate([[0.0], np.cumsum(gaps)])
                              * (sig[-1] - s0) / gaps.sum()) / sig[-1]
        from vocaltract.physics.muscles import force_velocity
        self.fv0 = force_velocity(np.zeros(k.n_fibres), k.l_rest, k.fv)   # ~1.003
        csa = np.asarray(model.geometry.fibre_csa, float)
        has = np.isfinite(csa)
        sigma = float(np.median(k.f_max[has] / csa[has]))
        self.force_weight = np.where(has, csa, k.f_max / sigma)             # m^2
        # optimiser units of the costs: (10 mm)^2 and sigma^2 (cost ~ 1 at typical fits;
        # an optimiser stalls with the cost a thousand times larger than the constraints)
        self.cost_unit = {"cocontraction": 1e-4, "force": sigma ** 2}
        pl = self.params["plausible"]
        rest = {n: float(self.q_rest[k.ij + i]) for i, n in enumerate(BONE_DOFS)}
        #: the rest bony DOF by name (m, rad)
        self.rest_bones = rest
        self.bone_bounds = {
            "jaw_x0": tuple(pl["jaw_x0_m"]), "jaw_rotation": tuple(pl["jaw_rotation_rad"]),
            "hyoid_x": tuple(rest["hyoid_x"] + np.array(pl["hyoid_dx_m"])),
            "hyoid_y": tuple(rest["hyoid_y"] + np.array(pl["hyoid_dy_m"])),
            "hyoid_angle": tuple(rest["hyoid_angle"] + np.array(pl["hyoid_angle_rad"])),
            "larynx_height": tuple(rest["larynx_height"] + np.array(pl["larynx_dy_m"])),
        }

    # ------------------------------------------------------------------ helpers
    def forces_from_lambda(self, q: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """Static active force ``a`` (36,) N of eq. (2) for ``lam`` at ``q``."""
        k = self.model.kernel
        length, _ = kinematics.fibre_kinematics(k, q, np.zeros(k.ndof))
        return motion.muscle_drive(k, np.asarray(lam, float), length, np.zeros_like(length))

    def lambda_from_forces(self, q: np.ndarray, a: np.ndarray) -> np.ndarray:
        """``lambda = l(Q) - ln(1 + a / rho) / c`` (m): the inverse of eq. (2) at rest."""
        k = self.model.kernel
        length, _ = kinematics.fibre_kinematics(k, q, np.zeros(k.ndof))
        return length - np.log1p(np.clip(a, 0.0, k.f_max) / k.rho) / k.c

    def residual_terms(self, q: np.ndarray, lam: np.ndarray) -> tuple[float, float]:
        """Max |generalised force| (N) and its ratio to the largest term, recomputed from
        ``lam`` through :meth:`Model.static_forces`."""
        k = self.model.kernel
        zero = np.zeros(k.ndof)
        total = self.model.static_forces(q, lam)
        passive, _ = motion.passive_forces(k, q, zero, False)
        with_contact, _ = motion.passive_forces(k, q, zero, True)
        terms = np.abs(np.concatenate([passive, with_contact - passive,
                                       total - with_contact]))
        res = float(np.max(np.abs(total)))
        return res, res / float(np.max(terms))

    def check_plausible(self, q: np.ndarray, hyoid_follows_larynx: bool = False
                        ) -> tuple[dict, tuple]:
        """Bony DOF by name and the names outside the plausible ranges (1e-9 slack); with
        ``hyoid_follows_larynx`` (an unobserved hyoid, an observed larynx) also
        ``hyoid_larynx`` when the hyoid's height breaks its relation to the larynx's
        (:func:`hyoid_height_range`)."""
        k = self.model.kernel
        bones = {n: float(q[k.ij + i]) for i, n in enumerate(BONE_DOFS)}
        bad = tuple(n for n, (lo, hi) in self.bone_bounds.items()
                    if not lo - 1e-9 <= bones[n] <= hi + 1e-9)
        if hyoid_follows_larynx:
            lo, hi = hyoid_height_range(self.params, self.rest_bones, bones["larynx_height"])
            if not lo - 1e-9 <= bones["hyoid_y"] <= hi + 1e-9:
                bad += ("hyoid_larynx",)
        return bones, bad

    def _hyoid_follows(self, frame: dict) -> bool:
        """Whether the ``hyoid_larynx`` relation binds in ``frame``: its hyoid unobserved, its
        larynx observed."""
        k = self.model.kernel
        return k.il in frame["fixed"] and k.ih + 1 not in frame["fixed"]

    def jaw_from_incisor(self, incisor: np.ndarray) -> tuple[float, float]:
        """Jaw DOF ``(x0 [m], alpha_j [rad])`` that put MN on ``incisor`` (2,) m: Newton's
        method on the two equations (the jaw has two DOF, Sec. I B). Raises
        :class:`FitInputError` if no pose reaches it."""
        k = self.model.kernel
        q = self.q_rest.copy()
        target = np.asarray(incisor, float)
        for _ in range(30):
            mn = self.model.landmarks_q(q)["MN"]
            err = mn - target
            if np.max(np.abs(err)) < 1e-12:
                return float(q[k.ij]), float(q[k.ij + 1])
            jac = np.zeros((2, 2))
            for c, h in enumerate((1e-7, 1e-6)):
                qq = q.copy()
                qq[k.ij + c] += h
                jac[:, c] = (self.model.landmarks_q(qq)["MN"] - mn) / h
            q[k.ij:k.ij + 2] -= np.linalg.solve(jac, err)
        raise FitInputError(f"no jaw pose puts the incisor at {target.tolist()} m")

    # ------------------------------------------------------------------ fit

    # ------------------------------------------------------------------ the program
    def _program(self):
        """The frame program (:class:`vocaltract.inversion.fit_nlp.FrameNLP`), built once."""
        if getattr(self, "_nlp", None) is None:
            from vocaltract.inversion.fit_nlp import FrameNLP
            self._nlp = FrameNLP(self)
            self._solvers = {}
        return self._nlp

    def _solver(self, warm: bool):
        """The casadi solver of the variant (cold or warm-start options), built once."""
        from vocaltract.inversion.fit_nlp import Solver
        nlp = self._program()
        if warm not in self._solvers:
            v = self.params["solver"]["variants"][self.solver_name]
            opts = dict(v.get("options") or {})
            if warm:
                opts.update(v.get("warm") or {})
            if v["name"] == "ipopt":
                opts = {f"ipopt.{key}": val for key, val in opts.items()}
                opts["ipopt.print_level"] = 0
                opts["ipopt.sb"] = "yes"
            else:
                opts.update(print_iteration=False, print_header=False, print_status=False)
            self._solvers[warm] = Solver(nlp, v["name"], opts)
        return self._solvers[warm]

    def observed_bones(self, obs: Observation) -> dict[int, float]:
        """The bony DOF an observation fixes, ``{index in Q: value}`` (m, rad): the jaw's two
        from its pose or, through :meth:`jaw_from_incisor`, from MN; the hyoid's three; the
        larynx height."""
        k = self.model.kernel
        fixed = {}
        if obs.jaw is not None:
            fixed[k.ij], fixed[k.ij + 1] = obs.jaw
        elif obs.incisor is not None:
            fixed[k.ij], fixed[k.ij + 1] = self.jaw_from_incisor(obs.incisor)
        if obs.hyoid is not None:
            for i in range(3):
                fixed[k.ih + i] = obs.hyoid[i]
        if obs.larynx_height is not None:
            fixed[k.il] = obs.larynx_height
        return fixed

    def _frame(self, obs: Observation, cost: str) -> dict:
        """Bounds of the program for ``obs`` (scaled units), the observed bony DOF and the
        contour, after loading the frame into the program."""
        k = self.model.kernel
        nlp = self._program()
        nlp.set_frame(obs.contour, cost)
        fixed = self.observed_bones(obs)
        lo, hi = np.full(nlp.nx, -np.inf), np.full(nlp.nx, np.inf)
        for n, (a, b) in self.bone_bounds.items():
            i = k.ij + BONE_DOFS.index(n)
            lo[i], hi[i] = a, b
        for i, v in fixed.items():
            lo[i] = hi[i] = v
        if self._hyoid_follows({"fixed": fixed}):      # the hyoid follows the larynx
            y = k.ij + BONE_DOFS.index("hyoid_y")
            rlo, rhi = hyoid_height_range(self.params, self.rest_bones, fixed[k.il])
            lo[y], hi[y] = max(lo[y], rlo), min(hi[y], rhi)
            if lo[y] > hi[y]:
                raise FitInputError(f"the observed larynx height {fixed[k.il]:.4f} m leaves no "
                                    "hyoid height within the plausible range (config/fit.yaml "
                                    "hyoid_larynx, plausible.hyoid_dy_m)")
        lo[nlp.sa], hi[nlp.sa] = 0.0, k.f_max
        c = self.params["contour"]
        length = nlp.length
        s_lo, s_hi = np.zeros(nlp.ns), np.full(nlp.ns, length)
        s_lo[0], s_hi[0] = np.array(c["first_node_fraction"], float) * length
        s_lo[-1], s_hi[-1] = np.array(c["last_node_fraction"], float) * length
        lo[nlp.ss], hi[nlp.ss] = s_lo, s_hi
        lo, hi = lo / nlp.unit, hi / nlp.unit
        gap = self.rest_gap * float(c["min_gap_fraction_of_rest"]) * length / self.rest_length
        lbg, ubg = np.zeros(nlp.ng), np.zeros(nlp.ng)
        lbg[nlp.r_ord], ubg[nlp.r_ord] = gap / nlp.unit[-1], np.inf
        lbg[nlp.r_seg] = (float(c["min_segment_length_m"]) / nlp.unit[-1]) ** 2
        ubg[nlp.r_seg] = np.inf
        return {"lbx": lo, "ubx": hi, "lbg": lbg, "ubg": ubg, "fixed": fixed, "obs": obs,
                "cost": cost, "contour": nlp.contour, "sigma": nlp.sigma, "length": length}

    def _start(self, frame: dict, warm: FitResult | None):
        """Start point (scaled) and multipliers: the previous frame's solution (``warm``;
        its multipliers when it has the solver's own state, from a fit of the same mode),
        else the rest configuration with every force at 2 % of f_max and the rest node
        fractions."""
        nlp = self._program()
        k = self.model.kernel
        lam = None
        if warm is not None and warm.q is not None and np.shape(warm.q) == (k.ndof,) and \
                np.all(np.isfinite(warm.q)) and len(warm.arc_fraction) == nlp.ns and \
                warm.status in ("optimal", "feasible", "approximate"):
            a0 = warm.force if np.size(warm.force) == k.n_fibres else \
                self.forces_from_lambda(warm.q, warm.lam)
            x0 = nlp.pack(warm.q, a0, np.asarray(warm.arc_fraction) * frame["length"])
            st = warm.solver_state
            if isinstance(st, dict) and st.get("solver") == self.solver_name and \
                    st.get("mode") == "exact" and st["lam_g"].size == nlp.ng:
                lam = (st["lam_x"], st["lam_g"])
        else:
            x0 = nlp.pack(self.q_rest, 0.02 * k.f_max, self.rest_fraction * frame["length"])
        return np.clip(x0, frame["lbx"], frame["ubx"]), lam

    def _solve(self, frame: dict, mode: str, x0: np.ndarray, lam) -> dict:
        """One solve of the program in ``mode`` ("exact" | "nearest") from ``x0`` (with
        multipliers ``lam`` = (lam_x, lam_g): the warm-start options)."""
        nlp = self._program()
        lbg, ubg = frame["lbg"].copy(), frame["ubg"].copy()
        if mode == "exact":
            p = np.array([1.0, 0.0])
        else:
            lbg[nlp.r_sp], ubg[nlp.r_sp] = -np.inf, np.inf
            p = np.array([float(self.params["solver"]["nearest_cost_weight"]), 1.0])
        solver = self._solver(lam is not None)
        kw = {} if lam is None else {"lam_x0": lam[0], "lam_g0": lam[1]}
        sol = solver.solve(x0, frame["lbx"], frame["ubx"], lbg, ubg, p, **kw)
        sol["mode"] = mode
        return sol

    def fit(self, obs: Observation, warm: FitResult | None = None,
            cost: str | None = None, continuation: bool = True) -> FitResult:
        """Fit one frame; never raises for an optimisation failure (``success=False``).

        Raises :class:`FitInputError` for a malformed observation or an unknown cost.
        ``warm``: the previous frame's result (configuration, forces, node fractions and,
        when it has them, the solver's multipliers).

        The exact program is solved first. If its result does not meet the criterion, the
        nearest program (module docstring) is solved from the same start; if its nearest
        point meets the node tolerance, the exact program is solved again from there (a
        restart from a point that meets every equality), else the nearest point is the
        answer (status ``approximate``; ``failed`` if it is not even an equilibrium). A
        ``failed`` frame, with ``continuation``, is fitted with the other cost from the same
        start and then with this one from that solution (its multipliers dropped): the
        other program's optimum is a point that meets every equality (measured: corpus frame
        72 of the cocontraction cost, where IPOPT cycles for 3000 iterations from the
        previous frame and from rest, but not from the force cost's solution).
        """
        cost = self.cost if cost is None else cost
        if cost not in COSTS:
            raise FitInputError(f"unknown cost {cost!r}; expected one of {COSTS}")
        obs.validate(self.model, self.params)
        start = time.perf_counter()
        frame = self._frame(obs, cost)
        x0, lam = self._start(frame, warm)
        sol = self._solve(frame, "exact", x0, lam)
        res = self.assess(frame, sol)
        iterations = sol["iterations"]
        if not res.success:
            near = self._solve(frame, "nearest", x0, None)
            iterations += near["iterations"]
            approx = self.assess(frame, near)
            if approx.success:
                again = self._solve(frame, "exact", near["x"], None)
                iterations += again["iterations"]
                res = self.assess(frame, again)
                if res.success:
                    res.message += " (after a restart from the nearest point)"
                else:              # the nearest point meets the criterion, not the cost's
                    res = approx   # optimum: a feasible answer
                    res.status = "feasible"
                    res.message = ("meets the criterion at the nearest point; the cost's "
                                   f"minimisation from there failed ({again['status']})")
            else:
                res = approx
        if res.status == "failed" and continuation:
            other = next(c for c in COSTS if c != cost)
            via = self.fit(obs, warm, cost=other, continuation=False)
            iterations += via.iterations
            if via.success:
                again = self.fit(obs, replace(via, solver_state=None), cost=cost,
                                 continuation=False)
                iterations += again.iterations
                if again.success:
                    res = again
                    res.message += f" (continued from the {other} cost's solution)"
        res.iterations = iterations
        res.solve_time_s = time.perf_counter() - start
        return res

    def nearest(self, obs: Observation, warm: FitResult | None = None) -> dict:
        """The nearest program alone (module docstring) from ``warm`` or the cold start,
        for ``vocaltract fit-audit``: ``node_distance_max`` (m) and ``node_distances`` (8,)
        of the upper nodes from the contour, ``worst_node`` ("node k of 8", root = 1),
        ``equilibrium`` (the point is a static equilibrium with bounded forces meeting the
        observed bones), ``relative_residual``, the fibres at their maximal force
        (``at_f_max``) and those with a segment at its minimum length
        (``short_segments``), and the solver's status."""
        obs.validate(self.model, self.params)
        frame = self._frame(obs, self.cost)
        x0, _ = self._start(frame, warm)
        sol = self._solve(frame, "nearest", x0, None)
        res = self.assess(frame, sol)
        nlp = self._program()
        k = self.model.kernel
        d = polyline_distances(self.model.node_positions_q(res.q)[self.upper],
                               frame["contour"])
        seg = nlp._segments({"q": res.q}) * nlp.unit[-1] ** 2
        lim = float(self.params["contour"]["min_segment_length_m"]) ** 2
        fib = np.searchsorted(k.fib_ptr, nlp.seg_a, side="right") - 1
        short = sorted({self.model.fibre_names[f] for f in fib[seg <= lim * (1 + 1e-6)]})
        return {"node_distance_max": float(d.max()), "node_distances": d.tolist(),
                "worst_node": f"node {int(np.argmax(d)) + 1} of {d.size}",
                "equilibrium": res.status in ("optimal", "feasible", "approximate"),
                "relative_residual": float(res.relative_residual),
                "at_f_max": [n for n, v in zip(self.model.fibre_names, res.force)
                             if v >= (1 - 1e-6) * k.f_max[self.model.fibre_names.index(n)]],
                "short_segments": short, "solver_status": sol["status"]}

    def assess(self, frame: dict, sol: dict) -> FitResult:
        """The :class:`FitResult` of a solver's point ``sol`` (``x``, and ``mode``,
        ``success`` and ``status`` of the solver) for ``frame`` (of :meth:`_frame`), judged
        by the paper's criterion (module docstring); every figure is recomputed from the
        fitted ``lambda``, ``Q`` and the observation."""
        nlp = self._program()
        k = self.model.kernel
        q, a_raw, s = nlp.unpack(sol["x"])
        a = np.clip(a_raw, 0.0, k.f_max)
        lam = self.lambda_from_forces(q, a)
        res, rel = self.residual_terms(q, lam)
        length, _ = kinematics.fibre_kinematics(k, q, np.zeros(k.ndof))
        contour, sigma = frame["contour"], frame["sigma"]
        x_up = self.model.node_positions_q(q)[self.upper]
        node = polyline_distances(x_up, contour)
        covered = (sigma >= s[0] - 1e-12) & (sigma <= s[-1] + 1e-12)
        dist = polyline_distances(contour[covered], x_up) if covered.sum() else node
        bones, bad = self.check_plausible(q, hyoid_follows_larynx=self._hyoid_follows(frame))
        p = self.params
        tol = float(p["equilibrium"]["relative_tolerance"])
        node_tol = float(p["contour"]["node_tolerance_m"])
        problems = []
        if not rel <= tol:
            problems.append(f"relative equilibrium residual {rel:.2e} > {tol:.0e}")
        drive = self.forces_from_lambda(q, lam)
        if np.any(a_raw < -1e-9 * k.f_max) or np.any(a_raw > (1 + 1e-9) * k.f_max) or \
                np.max(np.abs(drive - a)) > 1e-9 * float(k.f_max.max()):
            problems.append("fibre forces outside [0, f_max]")
        missed = [BONE_DOFS[i - k.ij] for i, v in frame["fixed"].items()
                  if abs(q[i] - v) > BONE_MET_TOL]
        obs = frame["obs"]
        if obs.incisor is not None and obs.jaw is None and np.linalg.norm(
                self.model.landmarks_q(q)["MN"] - obs.incisor) > INCISOR_MET_TOL_M:
            missed.append("incisor")
        if missed:
            problems.append(f"observed bones not met: {', '.join(missed)}")
        if not float(node.max()) <= node_tol:
            problems.append(f"upper node {1e3 * node.max():.3f} mm from the contour "
                            f"(> {1e3 * node_tol:.1f} mm)")
        success = not problems
        equilibrium = rel <= tol and not missed
        if success:
            status = "optimal" if sol["success"] else "feasible"
            message = "converged" if sol["success"] else \
                f"meets the criterion; solver stopped: {sol['status']}"
        elif sol["mode"] == "nearest" and equilibrium:
            status = "approximate"
            message = ("no configuration meets the observation; nearest equilibrium: "
                       + "; ".join(problems))
        else:
            status = "failed"
            message = "; ".join(problems) + f" (solver: {sol['status']})"
        if bad:          # only an observed bone can be: the others are bounded to the ranges
            message += f" (observed bony pose outside the plausible ranges: {', '.join(bad)})"
        r = nlp._cost_residuals({"a": a, "q": q, "l": length})[0]
        cost = float(r @ r) * self.cost_unit[frame["cost"]]
        state = {"solver": self.solver_name, "mode": sol["mode"], "x": sol["x"],
                 "lam_x": sol.get("lam_x"), "lam_g": sol.get("lam_g")}
        return FitResult(
            success=success, message=message, lam=lam, q=q,
            contour_rms_m=float(np.sqrt(np.mean(dist ** 2))),
            max_contour_dist_m=float(np.max(dist)), equilibrium_residual_n=res,
            relative_residual=rel, cost_name=frame["cost"], cost=cost,
            iterations=int(sol.get("iterations", 0)), solve_time_s=0.0, force=a,
            arc_fraction=s / frame["length"], status=status,
            node_distance_max=float(node.max()), bones=bones, plausible=not bad,
            implausible=bad, solver_state=state)
