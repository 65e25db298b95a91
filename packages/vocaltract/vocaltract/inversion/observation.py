"""One observed frame of the per-frame static inversion and the result of its fit (paper
Sec. II A; :mod:`vocaltract.inversion.fit`): :class:`Observation` (the observed contour or
tongue-surface points, incisor, larynx height and bony poses, model frame, SI units, and its
validation),
:class:`FitResult` (lambdas, configuration, status and the fit-quality figures the
fitter's module docstring defines) and :func:`polyline_distances`, the distance that the
success criterion and the shape figures measure.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vocaltract.errors import VocalTractError
from vocaltract.inversion.fit_parameters import load_fit_parameters
from vocaltract.physics import contact
from vocaltract.physics.model import BONE_DOFS

#: Outcomes of a fit (:mod:`vocaltract.inversion.fit`); the first two are successes.
STATUSES = ("optimal", "feasible", "approximate", "failed")


class FitInputError(VocalTractError):
    """A malformed observation; the message says what is wrong."""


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
    contour : ndarray (P, 2) or None
        Upper tongue contour (m), back (root) to front (tip), P >= 5; None when ``points``
        are observed instead.
    incisor : ndarray (2,) or None
        Lower incisor tip MN, absolute (m).
    larynx_height : float or None
        Absolute y of the larynx point (m).
    jaw : (float, float) or None
        Jaw pose: protrusion = condyle abscissa ``jaw_x0`` (m), rotation (rad).
    hyoid : (float, float, float) or None
        Hyoid centre of mass x, y (m) and angle from rest (rad).
    points : dict of str -> ndarray (2,), or None
        Observed tongue-surface points (m) by name (EMA coils, x-ray microbeam pellets,
        tracked ultrasound points): each is a material point of the upper surface
        (:meth:`vocaltract.inversion.fit_nlp.FrameNLP.point_positions`).
    """

    contour: np.ndarray | None
    incisor: np.ndarray | None = None
    larynx_height: float | None = None
    jaw: tuple[float, float] | None = None
    hyoid: tuple[float, float, float] | None = None
    points: dict | None = None

    @classmethod
    def from_dict(cls, d: dict) -> "Observation":
        """The fit-frame JSON format of issue 4 (``cost`` is ignored here), or a frame of
        points: ``"points": {name: [x, y]}`` instead of ``"contour"``."""
        if not isinstance(d, dict):
            raise FitInputError(f"a frame must be a JSON object, got {type(d).__name__}")
        points, contour = d.get("points"), d.get("contour")
        if (points is None) == (contour is None):
            raise FitInputError("a frame has a 'contour' or 'points' (one of them)")
        if points is not None:
            if not isinstance(points, dict) or not points:
                raise FitInputError(f"points must be a non-empty object {{name: [x, y]}}, got "
                                    f"{points!r}")
            points = {str(n): _finite(v, f"point {n}", (2,)) for n, v in points.items()}
        else:
            contour = _finite(contour, "contour")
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
        return cls(contour=contour, incisor=incisor, larynx_height=lar, jaw=jaw, hyoid=hyoid,
                   points=points)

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
        k = model.kernel
        if self.points is not None:
            if self.contour is not None:
                raise FitInputError("an observation has a contour or points, not both")
            if not self.points:
                raise FitInputError("no observed points")
            for name, p in self.points.items():
                _inside(k, _finite(p, f"point {name}", (2,)), f"point {name}", val)
            self._validate_bones(model, val)
            return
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
        for i, p in enumerate(c):
            _inside(k, p, f"contour point {i}", val)
        self._validate_bones(model, val)

    def _validate_bones(self, model, val: dict) -> None:
        k = model.kernel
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


def _inside(kern, p: np.ndarray, what: str, val: dict) -> None:
    """Raise :class:`FitInputError` unless ``p`` (2,) m is inside the vocal tract: at most
    ``max_wall_penetration_m`` behind the palate/pharynx wall, at most
    ``max_wall_distance_m`` from it."""
    _, dist, _ = contact.closest_point(p, kern.seg_a, kern.seg_b, kern.seg_n)
    if dist < -val["max_wall_penetration_m"]:
        raise FitInputError(f"{what} ({p[0]:.4f}, {p[1]:.4f}) m lies {-1e3 * dist:.1f} mm "
                            "behind the palate/pharynx wall: outside the oral cavity")
    if dist > val["max_wall_distance_m"]:
        raise FitInputError(f"{what} ({p[0]:.4f}, {p[1]:.4f}) m is {1e3 * dist:.1f} mm from "
                            "the vocal-tract wall: outside the oral cavity")


def material_points(surface: np.ndarray, u: np.ndarray):
    """The material points ``X(u)`` (m, 2) of coordinates ``u`` (m,) on the upper surface
    ``surface`` (K, 2) (its nodes, root to tip; the FE's edges between them): ``X(u) = (1 - w)
    X_k + w X_(k+1)``, ``k = floor(u)`` (the last edge for ``u`` at the tip), ``w = u - k``;
    with ``k`` (m,), ``w`` (m,) and the edges ``X_(k+1) - X_k`` (m, 2), i.e. ``dX/du``."""
    k = np.clip(np.floor(u).astype(np.int64), 0, len(surface) - 2)
    w = u - k
    edge = surface[k + 1] - surface[k]
    return surface[k] + w[:, None] * edge, k, w, edge


def surface_coordinates(polyline: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Material coordinates ``u`` (m,) of the feet of ``points`` (m, 2) on ``polyline``
    (K, 2): ``u = k + t`` for the nearest point ``(1 - t) p_k + t p_(k+1)`` of edge ``k``
    (the inverse of :func:`material_points`)."""
    a, b = polyline[:-1], polyline[1:]
    d = b - a
    t = np.clip(((points[:, None, :] - a) * d).sum(-1) / (d * d).sum(-1), 0.0, 1.0)
    dist = np.linalg.norm(points[:, None, :] - (a + t[..., None] * d), axis=-1)
    k = np.argmin(dist, axis=1)
    return k + t[np.arange(len(points)), k]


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
    #: Observed points: their names, material coordinates ``u`` on the upper surface (node
    #: index units, held for the session once found) and distances (m) from their model
    #: points.
    point_names: tuple = ()
    point_arc: np.ndarray = field(default_factory=lambda: np.zeros(0))
    point_distances_m: np.ndarray = field(default_factory=lambda: np.zeros(0))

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
            **({"points": {n: {"u": float(u), "distance_m": float(e)} for n, u, e in zip(
                self.point_names, self.point_arc, self.point_distances_m)}}
               if self.point_names else {}),
        }


def polyline_distances(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (m) of each point (P, 2) to the polyline (K, 2), (P,)."""
    a, b = polyline[:-1], polyline[1:]
    d = b - a
    t = np.clip(((points[:, None, :] - a) * d).sum(-1) / (d * d).sum(-1), 0.0, 1.0)
    foot = a + t[..., None] * d
    return np.linalg.norm(points[:, None, :] - foot, axis=-1).min(axis=1)
