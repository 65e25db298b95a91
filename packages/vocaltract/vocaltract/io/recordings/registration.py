"""Registration of a speaker's midsagittal head frame to the model's (speaker PB's) frame.

The transform is a similarity, a rigid 2-D motion and one scale factor::

    m = s R(theta) p + t        p: head-frame point (m), m: model-frame point (m)

found from the session's palate trace (K points, head frame) and the upper incisor (head
frame), matched to PB's palate and upper incisor in the model (:func:`model_palate`: Maeda's
mean outer wall on the polar and palatal grid lines 14..30, the oral part of the vocal tract
from the velum forward, then the mean upper-incisor reference; ``data/maeda_pb/``). The
parameters ``(theta, tx, ty, log s)`` minimise, by ``scipy.optimize.least_squares``,

    sum_k d(m_k, palate)^2 + w^2 |s R u + t - U|^2

where d is the distance of a transformed trace point to PB's palate polyline (point to curve:
the trace may be shorter than the model's palate, and its points need not correspond to the
model's), u and U the two upper incisors and ``w = sqrt(K)`` (:data:`INCISOR_WEIGHT` scales
it): the incisor counts as much as the whole trace, an anchor that fixes the slide along
the palate that point-to-curve distances leave loose. The fit starts from the incisors
superimposed at scale 1 and each rotation of :data:`START_ANGLES_DEG`, and keeps the best.
The residuals reported: the RMS and maximum of d (m) and the incisor distance (m).

The registration file (YAML, ``registration.yaml`` of ``vocaltract import``, reusable with
``--registration FILE``)::

    format_version: 1
    transform: {rotation_rad: .., translation_m: [tx, ty], scale: ..,
                equation: "model = scale * R(rotation_rad) @ p + translation_m"}
    head_frame: {matrix: [[..], [..]], origin_m: [..], source: ..}   # recording -> p
    head_correction: {references: [..], reference_pose_m: {NAME: [x, y, z]}, ...} | null
    source: {palate: FILE, palate_points: K, upper_incisor_m: [x, y] | null,
             upper_incisor_from: .., model_palate: ..}
    residuals: {palate_rms_m: .., palate_max_m: .., incisor_m: .. | null}
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy.optimize import least_squares

from vocaltract.errors import RecordingError
from vocaltract.inversion.fit import polyline_distances
from vocaltract.io.recordings.text_table import numeric_block, read_text, split_rows
from vocaltract.physics import maeda

FORMAT_VERSION = 1
"""Version of the registration file written here."""

FIRST_PALATE_LINE = 14
"""First grid line of the model palate: Maeda's polar lines start at 14 (lines 6..13 are the
pharyngeal lines, the back wall of the pharynx, which a palate trace does not reach)."""

INCISOR_WEIGHT = 1.0
"""Factor on the incisor anchor's weight ``sqrt(K)``."""

START_ANGLES_DEG = tuple(range(-45, 46, 15))
"""Starting rotations of the fit [deg]: a head frame may be tilted against PB's."""

X_SCALE = (0.1, 0.01, 0.01, 0.1)
"""Typical sizes of (theta [rad], tx [m], ty [m], log s) for the solver's steps."""

TOLERANCE = 1e-12
"""``ftol``, ``xtol`` and ``gtol`` of ``least_squares``: an exact palate is met to well
below a micrometre (the defaults, 1e-8, stop some micrometres away)."""


def model_palate() -> tuple[np.ndarray, np.ndarray]:
    """PB's palate polyline (n, 2) from the velum to the upper incisor and the upper
    incisor (2,), model frame (m)."""
    wall = maeda.wall_outline()[FIRST_PALATE_LINE - 6:]          # rows are grid lines 6..30
    incisor = maeda.incisor_reference()
    return np.vstack([wall, incisor]), incisor


@dataclass(frozen=True)
class Similarity:
    """``m = scale * R(rotation_rad) @ p + translation_m`` (2-D, m)."""

    rotation_rad: float
    translation_m: np.ndarray
    scale: float

    def _r(self) -> np.ndarray:
        c, s = np.cos(self.rotation_rad), np.sin(self.rotation_rad)
        return np.array([[c, -s], [s, c]])

    def apply(self, points: np.ndarray) -> np.ndarray:
        """(..., 2) head-frame points -> model frame (m)."""
        return self.scale * np.asarray(points, float) @ self._r().T + self.translation_m

    def invert(self, points: np.ndarray) -> np.ndarray:
        """(..., 2) model-frame points -> head frame (m)."""
        return (np.asarray(points, float) - self.translation_m) @ self._r() / self.scale

    @classmethod
    def from_vector(cls, v) -> "Similarity":
        """From ``(theta, tx, ty, log s)``."""
        return cls(float(v[0]), np.array([v[1], v[2]], float), float(np.exp(v[3])))


def read_trace(path: str | Path, metres_per_unit: float, missing_code: float | None = None
               ) -> np.ndarray:
    """A palate trace: x y (or x y z) per line in the recording's units -> (K, D) m.

    Lines that are not numbers at their start (a header) are skipped before the first
    numeric line; rows with a missing value (NaN, the ``missing_code``) are dropped.
    """
    rows = split_rows(read_text(path).replace(",", " "))
    start = 0
    while start < len(rows):
        try:
            float(rows[start][0])
            break
        except ValueError:
            start += 1
    rows = rows[start:]
    if len(rows) < 3:
        raise RecordingError(path, f"a palate trace needs at least 3 points, got {len(rows)}")
    dim = len(rows[0])
    if dim not in (2, 3):
        raise RecordingError(path, f"expected 2 (x y) or 3 (x y z) columns, got {dim}",
                             start, "x")
    xy = numeric_block(path, rows, ["x", "y", "z"][:dim], start, missing_code)
    xy = xy[~np.isnan(xy).any(axis=1)]
    if len(xy) < 3:
        raise RecordingError(path, "fewer than 3 palate points are present")
    return xy * metres_per_unit


def fit_similarity(palate: np.ndarray, upper_incisor: np.ndarray | None
             ) -> tuple[Similarity, dict]:
    """The similarity taking the head-frame ``palate`` (K, 2) and ``upper_incisor`` (2,) or
    None (m) onto PB's; (transform, residuals) as the module docstring says."""
    target, target_incisor = model_palate()
    palate = np.asarray(palate, float)
    w = INCISOR_WEIGHT * np.sqrt(len(palate))

    def residuals(v):
        sim = Similarity.from_vector(v)
        r = polyline_distances(sim.apply(palate), target)
        if upper_incisor is None:
            return r
        return np.concatenate([r, w * (sim.apply(upper_incisor) - target_incisor)])

    anchor = palate[np.argmax(palate[:, 0])] if upper_incisor is None else upper_incisor
    best = None
    for angle in np.radians(START_ANGLES_DEG):
        c, s = np.cos(angle), np.sin(angle)
        t0 = target_incisor - np.array([[c, -s], [s, c]]) @ anchor
        fit = least_squares(residuals, [angle, t0[0], t0[1], 0.0], x_scale=X_SCALE,
                            ftol=TOLERANCE, xtol=TOLERANCE, gtol=TOLERANCE)
        if best is None or fit.cost < best.cost:
            best = fit
    sim = Similarity.from_vector(best.x)
    d = polyline_distances(sim.apply(palate), target)
    incisor = (None if upper_incisor is None
               else float(np.linalg.norm(sim.apply(upper_incisor) - target_incisor)))
    return sim, {"palate_rms_m": float(np.sqrt(np.mean(d ** 2))),
                 "palate_max_m": float(d.max()), "incisor_m": incisor}


def registration_document(sim: Similarity, head_frame: dict, head_correction: dict | None,
                          source: dict, residuals: dict) -> dict:
    """The registration file's content (module docstring)."""
    return {"format_version": FORMAT_VERSION,
            "transform": {"rotation_rad": sim.rotation_rad,
                          "translation_m": [float(v) for v in sim.translation_m],
                          "scale": sim.scale,
                          "equation": "model = scale * R(rotation_rad) @ p + translation_m"},
            "head_frame": head_frame, "head_correction": head_correction,
            "source": source, "residuals": residuals}


def write_registration(path: str | Path, document: dict) -> None:
    Path(path).write_text(yaml.safe_dump(document, sort_keys=False))


def read_registration(path: str | Path) -> tuple[Similarity, dict]:
    """(transform, whole document) of a registration file."""
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise RecordingError(path, f"cannot read the registration: {exc}".splitlines()[0]) \
            from exc
    if not isinstance(doc, dict) or doc.get("format_version") != FORMAT_VERSION:
        raise RecordingError(path, f"not a registration file of format_version "
                             f"{FORMAT_VERSION}", field="format_version")
    tr = doc.get("transform") or {}
    try:
        v = [float(tr["rotation_rad"]), *map(float, tr["translation_m"]),
             float(np.log(float(tr["scale"])))]
    except (KeyError, TypeError, ValueError) as exc:
        raise RecordingError(path, f"expected rotation_rad, translation_m [tx, ty] and a "
                             f"positive scale ({exc})", field="transform") from None
    if len(v) != 4 or not np.all(np.isfinite(v)):
        raise RecordingError(path, f"expected rotation_rad, translation_m [tx, ty] and a "
                             f"positive scale, got {tr!r}", field="transform")
    return Similarity.from_vector(v), doc
