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
    fraction of a millimetre of the polyline,
    :class:`vocaltract.inversion.contour_curve.ContourCurve`), in order, each within its
    window of ``config/fit.yaml`` (``contour``); the tip slides along the contour like the
    other nodes;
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

Solver: IPOPT (through casadi, :mod:`vocaltract.inversion.nlp_solver`) on the full-space
program of :mod:`vocaltract.inversion.fit_nlp`, with sparse exact first derivatives and the
exact Hessian of the Lagrangian; a warm start reuses the previous frame's solution and
multipliers (:meth:`Fitter.fit`). When no configuration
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
(:data:`vocaltract.inversion.observation.STATUSES`): ``optimal`` (criterion met, the solver
converged to a local minimum of the cost), ``feasible`` (criterion met, the solver stopped
before proving optimality), ``approximate`` (the nearest equilibrium; the node tolerance is
not met), ``failed`` (not even an equilibrium with bounded forces was found; the best point
is returned).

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
from dataclasses import replace

import numpy as np

from vocaltract.errors import ConfigError
from vocaltract.inversion.fit_nlp import MM, FrameNLP
from vocaltract.inversion.fit_parameters import load_fit_parameters
from vocaltract.inversion.nlp_solver import Solver
from vocaltract.inversion.observation import (FitInputError, FitResult, Observation,
                                              polyline_distances, surface_coordinates)
from vocaltract.physics import kinematics, maeda, motion
from vocaltract.physics.model import BONE_DOFS

COSTS = ("cocontraction", "force")
#: An observed bony DOF counts as met within this (m or rad): the solver fixes it exactly.
BONE_MET_TOL = 1e-9
#: An observed incisor counts as met within this distance of the fitted MN (m).
INCISOR_MET_TOL_M = 1e-6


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

    # ------------------------------------------------------------------ the program
    def _program(self, points: int = 0):
        """The frame program (:class:`vocaltract.inversion.fit_nlp.FrameNLP`) of the
        contour (``points`` 0) or of ``points`` observed points, built once each."""
        if getattr(self, "_nlps", None) is None:
            self._nlps, self._solvers = {}, {}
        if points not in self._nlps:
            self._nlps[points] = FrameNLP(self, points)
        return self._nlps[points]

    def _solver(self, nlp, warm: bool):
        """The casadi solver of the variant for the program ``nlp`` (cold or warm-start
        options), built once."""
        key = (nlp.n_points, warm)
        if key not in self._solvers:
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
            self._solvers[key] = Solver(nlp, v["name"], opts)
        return self._solvers[key]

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

    def _frame(self, obs: Observation, cost: str, warm: FitResult | None = None) -> dict:
        """Bounds of the program for ``obs`` (scaled units), the observed bony DOF and the
        contour (or points), after loading the frame into its program. Observed points:
        their material coordinates are held at ``warm``'s when it has them for the same
        names (a session's points, found once), else free on the upper surface."""
        if obs.points is not None:
            return self._points_frame(obs, cost, warm)
        nlp = self._program()
        nlp.set_frame(obs.contour, cost)
        frame = self._bounds(nlp, obs)
        lo, hi = frame["lbx"], frame["ubx"]
        c = self.params["contour"]
        length = nlp.length
        s_lo, s_hi = np.zeros(nlp.ns), np.full(nlp.ns, length)
        s_lo[0], s_hi[0] = np.array(c["first_node_fraction"], float) * length
        s_lo[-1], s_hi[-1] = np.array(c["last_node_fraction"], float) * length
        lo[nlp.ss], hi[nlp.ss] = s_lo / MM, s_hi / MM
        gap = self.rest_gap * float(c["min_gap_fraction_of_rest"]) * length / self.rest_length
        frame["lbg"][nlp.r_ord], frame["ubg"][nlp.r_ord] = gap / MM, np.inf
        frame.update(cost=cost, contour=nlp.contour, sigma=nlp.sigma, length=length)
        return frame

    def _points_frame(self, obs: Observation, cost: str, warm: FitResult | None) -> dict:
        """:meth:`_frame` of an observation of points."""
        names = tuple(obs.points)
        nlp = self._program(len(names))
        nlp.set_points(np.array([obs.points[n] for n in names]), cost)
        frame = self._bounds(nlp, obs)
        last = nlp.up.size // 2 - 1
        held = warm is not None and tuple(warm.point_names) == names and \
            np.all(np.isfinite(warm.point_arc))
        if held:
            u0 = np.asarray(warm.point_arc, float)
            frame["lbx"][nlp.ss] = frame["ubx"][nlp.ss] = u0
        else:                 # a cold start (:meth:`_start`): the feet on the rest surface
            u0 = surface_coordinates(self.model.node_positions_q(self.q_rest)[self.upper],
                                     nlp.observed)
            frame["lbx"][nlp.ss], frame["ubx"][nlp.ss] = 0.0, float(last)
        frame.update(cost=cost, contour=None, names=names, u0=u0, held=held)
        return frame

    def _bounds(self, nlp, obs: Observation) -> dict:
        """The bounds of ``nlp``'s variables and rows that do not depend on the kind of
        observation (bones, forces, segments), scaled; the observed bony DOF."""
        k = self.model.kernel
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
        lo, hi = lo / nlp.unit, hi / nlp.unit
        lbg, ubg = np.zeros(nlp.ng), np.zeros(nlp.ng)
        lbg[nlp.r_seg] = (float(self.params["contour"]["min_segment_length_m"]) / MM) ** 2
        ubg[nlp.r_seg] = np.inf
        return {"lbx": lo, "ubx": hi, "lbg": lbg, "ubg": ubg, "fixed": fixed, "obs": obs,
                "nlp": nlp}

    def _start(self, frame: dict, warm: FitResult | None):
        """Start point (scaled) and multipliers: the previous frame's solution (``warm``;
        its multipliers when it has the solver's own state, from a fit of the same mode),
        else the rest configuration with every force at 2 % of f_max and the rest node
        fractions."""
        nlp = frame["nlp"]
        k = self.model.kernel
        lam = None
        points = frame["contour"] is None
        same = tuple(warm.point_names) == frame["names"] if points and warm is not None \
            else warm is not None and len(warm.arc_fraction) == nlp.ns
        if same and warm.q is not None and np.shape(warm.q) == (k.ndof,) and \
                np.all(np.isfinite(warm.q)) and \
                warm.status in ("optimal", "feasible", "approximate"):
            a0 = warm.force if np.size(warm.force) == k.n_fibres else \
                self.forces_from_lambda(warm.q, warm.lam)
            s0 = frame["u0"] if points else np.asarray(warm.arc_fraction) * frame["length"]
            x0 = nlp.pack(warm.q, a0, s0)
            st = warm.solver_state
            if isinstance(st, dict) and st.get("solver") == self.solver_name and \
                    st.get("mode") == "exact" and st["lam_g"].size == nlp.ng:
                lam = (st["lam_x"], st["lam_g"])
        else:
            s0 = frame["u0"] if points else self.rest_fraction * frame["length"]
            x0 = nlp.pack(self.q_rest, 0.02 * k.f_max, s0)
        return np.clip(x0, frame["lbx"], frame["ubx"]), lam

    def _solve(self, frame: dict, mode: str, x0: np.ndarray, lam) -> dict:
        """One solve of the program in ``mode`` ("exact" | "nearest") from ``x0`` (with
        multipliers ``lam`` = (lam_x, lam_g): the warm-start options)."""
        nlp = frame["nlp"]
        lbg, ubg = frame["lbg"].copy(), frame["ubg"].copy()
        if mode == "exact":
            p = np.array([1.0, 0.0])
        else:
            lbg[nlp.r_sp], ubg[nlp.r_sp] = -np.inf, np.inf
            p = np.array([float(self.params["solver"]["nearest_cost_weight"]), 1.0])
        solver = self._solver(nlp, lam is not None)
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
        frame = self._frame(obs, cost, warm)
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
        if obs.points is not None:
            raise FitInputError("fit-audit takes contours; this observation has points")
        frame = self._frame(obs, self.cost)
        x0, _ = self._start(frame, warm)
        sol = self._solve(frame, "nearest", x0, None)
        res = self.assess(frame, sol)
        nlp = frame["nlp"]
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
        nlp = frame["nlp"]
        k = self.model.kernel
        q, a_raw, s = nlp.unpack(sol["x"])
        a = np.clip(a_raw, 0.0, k.f_max)
        lam = self.lambda_from_forces(q, a)
        res, rel = self.residual_terms(q, lam)
        length, _ = kinematics.fibre_kinematics(k, q, np.zeros(k.ndof))
        contour = frame["contour"]
        if contour is None:          # observed points: each from its material point X(u)
            node = np.linalg.norm(nlp.point_positions(q, s)[0] - nlp.observed, axis=1)
            dist = node
        else:
            sigma = frame["sigma"]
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
            what = "upper node" if contour is not None else \
                f"point {frame['names'][int(np.argmax(node))]}"
            problems.append(f"{what} {1e3 * node.max():.3f} mm from the "
                            f"{'contour' if contour is not None else 'model point'} "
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
            arc_fraction=s / frame["length"] if contour is not None else np.zeros(0),
            status=status, node_distance_max=float(node.max()), bones=bones,
            plausible=not bad, implausible=bad, solver_state=state,
            **({} if contour is not None else
               {"point_names": frame["names"], "point_arc": s, "point_distances_m": node}))
