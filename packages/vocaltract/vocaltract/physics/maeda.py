"""Maeda's linear articulatory model for speaker PB: the statistical table and its frames.

Maeda (1990) describes midsagittal vocal-tract shapes of the Strasbourg speaker PB
(Bothorel et al. 1986, the films the paper's model was fitted to) on a semi-polar grid of
31 measurement lines. Each measured variable is a distance (TEK units) from a line's inner
point along its direction; a tongue, wall or larynx variable is

    value = mean + sd * (A[:, 0] * jaw + A[:, 1] * p1 + A[:, 2] * p2 + ...),

with the articulatory parameters in standard-deviation units. This module reads the table
(the project's JSON conversion of Maeda's ``pb1_spec.dat``, ``data/maeda_pb/``; see its
README.md) and turns Maeda parameters into points of the model frame.

Frames. The table's frame is in TEK screen units (188.679245 per cm) with x growing
*posteriorly* and y upwards. The model frame is SI: metres, x anterior, y up, origin at the
grid centre O = (IX0, IY0)::

    x_model = -(x_tek - IX0) / scale / 100,    y_model = (y_tek - IY0) / scale / 100.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from vocaltract.errors import ConfigError
from vocaltract.paths import DATA_DIR

DEFAULT_TABLE_PATH = DATA_DIR / "maeda_pb" / "pb1_spec.json"
"""The project's conversion of ``pb1_spec.dat`` (``vocaltract maeda-convert``; provenance,
checksum and licence in ``data/maeda_pb/README.md``)."""

TONGUE_FIRST_LINE = 6
"""Grid line (0-based) of the first tongue-contour and wall variable; they run to line 30."""

N_CONTOUR = 25
"""Number of tongue-contour (and wall) variables: grid lines 6..30."""


@dataclass(frozen=True)
class StatBlock:
    """One statistical block of the table (LIP, TNG, LRX or WAL).

    Attributes
    ----------
    labels : tuple of str
        Variable labels, length n_vars.
    factor_labels : tuple of str
        Factor labels, length n_factors.
    mean, sd : ndarray, shape (n_vars,)
        Means and standard deviations of the measured variables (TEK units).
    loadings : ndarray, shape (n_vars, n_factors)
        Factor patterns A.
    score_coefficients : ndarray, shape (n_vars, n_factors)
        Factor score coefficients B (project measured variables onto the factors).
    """

    labels: tuple[str, ...]
    factor_labels: tuple[str, ...]
    mean: np.ndarray
    sd: np.ndarray
    loadings: np.ndarray
    score_coefficients: np.ndarray


@dataclass(frozen=True)
class MaedaTable:
    """The parsed PB table with its semi-polar grid.

    Attributes
    ----------
    m1, m2, m3 : int
        Numbers of pharyngeal, polar and palatal grid lines (14, 11, 6).
    dl : float
        Spacing of the parallel grid lines (cm).
    omega, theta : float
        Direction of the pharyngeal lines and the polar step (deg, table frame).
    origin_tek : ndarray, shape (2,)
        Grid centre O = (IX0, IY0) (TEK units, table frame).
    scale : float
        TEK units per cm (188.679245).
    line_origin_tek : ndarray, shape (31, 2)
        Inner point of each grid line (TEK units, table frame).
    line_direction_tek : ndarray, shape (31, 2)
        Unit direction of each grid line (table frame).
    area_alpha, area_beta : ndarray, shape (31,)
        Maeda's sagittal-to-area coefficients of each grid line: a section of midsagittal
        width d (cm) has the cross-section ``alpha d^beta`` (cm^2).
    lip, tng, lrx, wal : StatBlock
        The four statistical blocks. ``tng`` has 26 variables (JW, then lines 6..30),
        ``wal`` 25 (lines 6..30), ``lrx`` 5 (JW, X1, Y1, X2, Y2), ``lip`` 4 (JW, PR, HT, WD).
    incisor_tek : ndarray, shape (2,)
        Mean upper incisor reference (absolute TEK coordinates; the file's
        "upper lip position").
    """

    m1: int
    m2: int
    m3: int
    dl: float
    omega: float
    theta: float
    origin_tek: np.ndarray
    scale: float
    line_origin_tek: np.ndarray
    line_direction_tek: np.ndarray
    area_alpha: np.ndarray
    area_beta: np.ndarray
    lip: StatBlock
    tng: StatBlock
    lrx: StatBlock
    wal: StatBlock
    incisor_tek: np.ndarray

    def tek_point_to_model(self, points: np.ndarray) -> np.ndarray:
        """Absolute table coordinates (TEK units, ..., 2) to the model frame (m, ..., 2)."""
        rel = (np.asarray(points, dtype=float) - self.origin_tek) / self.scale / 100.0
        return np.stack([-rel[..., 0], rel[..., 1]], axis=-1)

    def tek_length_to_m(self, length: np.ndarray | float) -> np.ndarray | float:
        """A length in TEK units to metres."""
        return np.asarray(length, dtype=float) / self.scale / 100.0

    def grid_points(self, distances: np.ndarray,
                    first_line: int = TONGUE_FIRST_LINE) -> np.ndarray:
        """Points at ``distances`` (TEK units) along consecutive grid lines, model frame (m).

        Parameters
        ----------
        distances : ndarray, shape (n,)
            Distance along each line from its inner point (TEK units).
        first_line : int
            Grid line (0-based) of ``distances[0]``.

        Returns
        -------
        ndarray, shape (n, 2)
            Points in the model frame (m).
        """
        d = np.asarray(distances, dtype=float)
        sl = slice(first_line, first_line + d.size)
        tek = self.line_origin_tek[sl] + d[:, None] * self.line_direction_tek[sl]
        return self.tek_point_to_model(tek)


@dataclass(frozen=True)
class MaedaFrame:
    """Articulator positions produced by Maeda's model for one parameter set.

    Attributes
    ----------
    contour : ndarray, shape (25, 2)
        Upper tongue contour on grid lines 6..30, back (lower pharynx) to front (tip), m.
    larynx : ndarray, shape (2,)
        Mean of the front and rear larynx edge points (m).
    mn : ndarray, shape (2,)
        Lower incisor tip MN = incisor reference - (0, JW) (m).
    jaw_opening : float
        JW, vertical incisor opening (m).
    """

    contour: np.ndarray
    larynx: np.ndarray
    mn: np.ndarray
    jaw_opening: float


def _array(values) -> np.ndarray:
    """A read-only float array (the loaded table is cached and shared)."""
    out = np.array(values, dtype=float)
    out.setflags(write=False)
    return out


def _stat_block(d: dict, name: str) -> StatBlock:
    try:
        block = StatBlock(tuple(d["labels"]), tuple(d["factor_labels"]), _array(d["mean"]),
                          _array(d["sd"]), _array(d["loadings"]),
                          _array(d["score_coefficients"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"Maeda table block {name}: missing or malformed entry ({exc})") \
            from exc
    n, k = len(block.labels), len(block.factor_labels)
    if (block.mean.shape != (n,) or block.sd.shape != (n,) or block.loadings.shape != (n, k)
            or block.score_coefficients.shape != (n, k)):
        raise ConfigError(f"Maeda table block {name}: inconsistent sizes for {n} variables "
                          f"and {k} factors")
    return block


def _grid(m1: int, m2: int, m3: int, dl_tek: float, omega: float, theta: float,
          origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inner points and unit directions of the 31 semi-polar grid lines (table frame, TEK)."""
    def unit(deg: float) -> np.ndarray:
        return np.array([np.cos(np.radians(deg)), np.sin(np.radians(deg))])

    starts, dirs = [], []
    for i in range(m1):  # pharynx: parallel lines, line m1-1 starts at O
        starts.append(origin + dl_tek * (m1 - 1 - i) * unit(omega - 90.0))
        dirs.append(unit(omega))
    for i in range(m1, m1 + m2):  # velum: polar lines about O
        starts.append(origin.copy())
        dirs.append(unit(omega + theta * (i + 1 - m1)))
    last = omega + theta * m2  # G, the last polar angle (112.5 deg)
    for i in range(m1 + m2, m1 + m2 + m3):  # palate and teeth: parallel lines
        starts.append(origin + dl_tek * (i + 1 - m1 - m2) * unit(last + 90.0))
        dirs.append(unit(last))
    return np.array(starts), np.array(dirs)


def table_from_dict(d: dict) -> MaedaTable:
    """Build a :class:`MaedaTable` from the converted table's dict (see
    :func:`vocaltract.io.maeda_convert.parse_spec` for its keys)."""
    try:
        grid = d["grid"]
        m1, m2, m3 = int(grid["m1"]), int(grid["m2"]), int(grid["m3"])
        dl, omega, theta = float(grid["dl_cm"]), float(grid["omega_deg"]), \
            float(grid["theta_deg"])
        origin = _array(grid["origin_tek"])
        scale = float(d["scale_tek_per_cm"])
        incisor = _array(d["incisor_reference_tek"])
        alpha = _array(d["area_coefficients"]["alpha"])
        beta = _array(d["area_coefficients"]["beta"])
        blocks = d["blocks"]
        lip, tng, lrx, wal = (_stat_block(blocks[n], n) for n in ("LIP", "TNG", "LRX", "WAL"))
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"Maeda table: missing or malformed entry ({exc})") from exc
    starts, dirs = _grid(m1, m2, m3, dl * scale, omega, theta, origin)
    for arr in (starts, dirs):
        arr.setflags(write=False)
    if alpha.shape != (m1 + m2 + m3,) or beta.shape != alpha.shape:
        raise ConfigError(f"Maeda table: area_coefficients need one alpha and one beta per grid "
                          f"line ({m1 + m2 + m3}), got {alpha.size} and {beta.size}")
    return MaedaTable(m1, m2, m3, dl, omega, theta, origin, scale, starts, dirs, alpha, beta, lip,
                      tng, lrx, wal, incisor)


@lru_cache(maxsize=4)
def _load_cached(path: str) -> MaedaTable:
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read Maeda's PB table at {path}: {exc}") from exc
    return table_from_dict(doc)


def load_table(path: str | Path | None = None) -> MaedaTable:
    """Load Maeda's PB table (the project's JSON conversion of ``pb1_spec.dat``).

    Parameters
    ----------
    path : str or Path, optional
        The converted table; default :data:`DEFAULT_TABLE_PATH`.

    Returns
    -------
    MaedaTable
        Grid, scale and the LIP, TNG, LRX and WAL blocks (cached per path).
    """
    return _load_cached(str(Path(path) if path is not None else DEFAULT_TABLE_PATH))


def _table(table: MaedaTable | None) -> MaedaTable:
    return load_table() if table is None else table


def jaw_opening(jaw: float, table: MaedaTable | None = None) -> float:
    """JW = mean + sd * jaw, the vertical incisor opening (m); ``jaw`` in SD units."""
    tng = _table(table).tng
    return float(_table(table).tek_length_to_m(tng.mean[0] + tng.sd[0] * jaw))


def incisor_reference(table: MaedaTable | None = None) -> np.ndarray:
    """Mean upper incisor reference point, model frame (m), shape (2,)."""
    t = _table(table)
    return t.tek_point_to_model(t.incisor_tek)


def wall_distances(table: MaedaTable | None = None) -> np.ndarray:
    """Mean outer-wall distances on grid lines 6..30 (TEK units), shape (25,)."""
    return _table(table).wal.mean


def wall_outline(table: MaedaTable | None = None) -> np.ndarray:
    """Mean outer wall (pharynx, velum, palate, alveolar ridge), lines 6..30, m, shape (25, 2)."""
    t = _table(table)
    return t.grid_points(t.wal.mean)


def _larynx_point(values: np.ndarray, t: MaedaTable) -> np.ndarray:
    """Mean of the front (X1, Y1) and rear (X2, Y2) edges, relative to O (TEK) -> m."""
    edges = t.origin_tek + np.array([[values[1], values[2]], [values[3], values[4]]])
    return t.tek_point_to_model(edges).mean(axis=0)


def mean_larynx(table: MaedaTable | None = None) -> np.ndarray:
    """Mean larynx point (mean of the two mean edge points), model frame (m), shape (2,)."""
    t = _table(table)
    return _larynx_point(t.lrx.mean, t)


def mean_contour(table: MaedaTable | None = None) -> np.ndarray:
    """Mean upper tongue contour on lines 6..30, back to front, model frame (m), shape (25, 2)."""
    t = _table(table)
    return t.grid_points(np.minimum(t.tng.mean[1:], t.wal.mean))


def frame_from_parameters(jaw: float = 0.0, tongue_body: float = 0.0, dorsum: float = 0.0,
                          tip: float = 0.0, larynx: float = 0.0,
                          table: MaedaTable | None = None) -> MaedaFrame:
    """Evaluate Maeda's model for one set of articulatory parameters.

    Parameters
    ----------
    jaw, tongue_body, dorsum, tip, larynx : float
        Maeda's parameters in standard-deviation units (usual range +-3): jaw, tongue-body
        position, tongue-body shape (dorsum), tongue-tip position, larynx height.
    table : MaedaTable, optional
        Parsed table; default :func:`load_table` ().

    Returns
    -------
    MaedaFrame
        Tongue distances ``mean + sd * A[:, :4] @ (jaw, body, dorsum, tip)`` on lines 6..30,
        clipped at the mean wall distance of the same line, as points (m, model frame);
        larynx point from LRX with loadings on (JW, larynx height); lower incisor tip
        MN = incisor reference - (0, JW) with JW = mean + sd * jaw.
    """
    t = _table(table)
    tongue = t.tng.mean[1:] + t.tng.sd[1:] * (t.tng.loadings[1:, :4]
                                              @ np.array([jaw, tongue_body, dorsum, tip]))
    contour = t.grid_points(np.minimum(tongue, t.wal.mean))
    lrx = t.lrx.mean + t.lrx.sd * (t.lrx.loadings[:, :2] @ np.array([jaw, larynx]))
    jw = jaw_opening(jaw, t)
    mn = incisor_reference(t) - np.array([0.0, jw])
    return MaedaFrame(contour=contour, larynx=_larynx_point(lrx, t), mn=mn, jaw_opening=jw)


def frame_from_factors(jaw: float, tongue, larynx, table: MaedaTable | None = None
                       ) -> MaedaFrame:
    """Evaluate Maeda's tables with every factor of the TNG and LRX blocks.

    Parameters
    ----------
    jaw : float
        The jaw factor JW (SD units), shared by both blocks.
    tongue : array_like, shape (k,), k <= 6
        Scores of the TNG block's tongue factors P1..Pk (SD units); P1..P3 are Maeda's
        tongue body, dorsum and tip, P4..P6 the residual factors his model leaves out.
    larynx : array_like, shape (l,), l <= 4
        Scores of the LRX block's own factors Y1, P1..P(l-1) (SD units); Y1 is Maeda's
        larynx height.
    table : MaedaTable, optional
        Parsed table; default :func:`load_table` ().

    Returns
    -------
    MaedaFrame
        Tongue distances ``mean + sd * A[:, :1+k] @ (jaw, tongue)`` on lines 6..30 (clipped
        at the mean wall distance of the line), larynx point from
        ``mean + sd * A_lrx[:, :1+l] @ (jaw, larynx)``, MN and JW as in
        :func:`frame_from_parameters` (to which it reduces for ``tongue = (body, dorsum,
        tip)``, ``larynx = (height,)``).
    """
    t = _table(table)
    tongue = np.atleast_1d(np.asarray(tongue, dtype=float))
    larynx = np.atleast_1d(np.asarray(larynx, dtype=float))
    nt, nl = t.tng.loadings.shape[1] - 1, t.lrx.loadings.shape[1] - 1
    if tongue.ndim != 1 or tongue.size > nt or larynx.ndim != 1 or larynx.size > nl:
        raise ValueError(f"frame_from_factors: at most {nt} tongue and {nl} larynx factor "
                         f"scores, got shapes {tongue.shape} and {larynx.shape}")
    scores = np.concatenate([[jaw], tongue])
    distances = t.tng.mean[1:] + t.tng.sd[1:] * (t.tng.loadings[1:, :scores.size] @ scores)
    contour = t.grid_points(np.minimum(distances, t.wal.mean))
    lscores = np.concatenate([[jaw], larynx])
    lrx = t.lrx.mean + t.lrx.sd * (t.lrx.loadings[:, :lscores.size] @ lscores)
    jw = jaw_opening(jaw, t)
    mn = incisor_reference(t) - np.array([0.0, jw])
    return MaedaFrame(contour=contour, larynx=_larynx_point(lrx, t), mn=mn, jaw_opening=jw)
