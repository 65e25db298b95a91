"""Shared pieces of the experiments: configuration, context, static postures, tracings.

Every experiment reproduces one analysis of Sanguineti, Laboissiere & Ostry (1998), Sec. II.
Inputs are the model (:class:`vocaltract.physics.model.Model`), the command basis of Sec. II A
(:class:`vocaltract.control.commands.CommandBasis`: ``lambda = lambda_bar + sum_k a_k SD_k v_k +
kappa full_cocontraction_m v_c``, m) and, for some, the fitted corpus; parameters come from
``config/experiments.yaml`` (:func:`load_config`). Each ``run(ctx)`` returns a JSON-able dict
with ``figures`` (paths), ``results`` (numbers, SI units or the unit in the key) and
``comparisons``: rows ``{quantity, paper, ours, difference, unit, note}`` for the report.
"""

from __future__ import annotations

import copy
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from vocaltract.control.commands import ALL_COMMANDS, COMMANDS, CommandBasis
from vocaltract.errors import ConfigError
from vocaltract.paths import CONFIG_DIR

DEFAULT_CONFIG_PATH = CONFIG_DIR / "experiments.yaml"
LANDMARKS = ("MN", "TT", "TB", "TD")
"""Mandibular incisor and the tongue tip, blade and dorsum nodes (Sec. II C)."""


def load_config(path: str | Path | None = None, quick: bool = False) -> dict:
    """``config/experiments.yaml`` (or ``path``); with ``quick`` each section's ``quick``
    entries replace the full ones. The ``quick`` sub-dicts are removed either way."""
    path = Path(path) if path is not None else DEFAULT_CONFIG_PATH
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read experiment parameters {path}: {exc}") from exc
    out = {}
    for section, values in doc.items():
        values = copy.deepcopy(values)
        if isinstance(values, dict):
            q = values.pop("quick", None) or {}
            if quick:
                values.update(q)
        out[section] = values
    return out


@dataclass
class Context:
    """What an experiment needs.

    ``model`` the PB model, ``basis`` the command basis of the cocontraction cost (eq. 3),
    ``config`` the parsed ``experiments.yaml`` (quick already applied), ``out`` the output
    folder, ``quick`` the reduced variant, ``progress`` show tqdm bars on stderr, ``extra``
    inputs some experiments need (``corpus_lambdas`` (F, 36) m, ``basis_force``, ``bag``),
    ``jobs`` and ``scheduler`` where trial sweeps run (:mod:`vocaltract.cluster`; default
    here, one job: in this process; the command line's default is a local cluster).
    """

    model: object
    basis: CommandBasis | None
    config: dict
    out: Path
    quick: bool = False
    progress: bool = True
    extra: dict = field(default_factory=dict)
    jobs: int | None = 1
    scheduler: str | None = None


def progress(iterable, ctx: Context, desc: str, total: int | None = None):
    """tqdm over ``iterable`` on stderr (plain iteration when progress is off)."""
    if not ctx.progress:
        return iterable
    from tqdm import tqdm
    return tqdm(iterable, desc=desc, total=total, file=sys.stderr, leave=False)


def amplitudes(command: str | None = None, value: float = 0.0,
               cocontraction: float = 0.0) -> np.ndarray:
    """Amplitude vector (7,): one command at ``value`` SD (others 0) and cocontraction."""
    a = np.zeros(len(ALL_COMMANDS))
    if command is not None:
        a[COMMANDS.index(command)] = value
    a[-1] = cocontraction
    return a


def static_posture(model, basis: CommandBasis, amps: np.ndarray, q0=None):
    """Static equilibrium :class:`~vocaltract.physics.model.State` of ``basis.to_lambda(amps)``,
    started from ``q0`` (ndof,) (default rest). The basis must be in the model's fibre order."""
    return model.equilibrium(basis.to_lambda(np.asarray(amps, float), model.lambda_range()),
                             q0=q0)


def posture_by_continuation(model, basis: CommandBasis, amps: np.ndarray, q0,
                            steps: int = 4):
    """:func:`static_posture` of ``amps`` reached in ``steps`` equal increments from the
    neutral posture ``q0`` (each solve warm-started from the previous one), for the large
    amplitudes (4 SD) where a direct solve from ``q0`` may not converge."""
    amps = np.asarray(amps, float)
    state, q = None, q0
    for k in range(1, steps + 1):
        state = static_posture(model, basis, amps * k / steps, q0=q)
        q = q_of(model, state)
    return state


def q_of(model, state) -> np.ndarray:
    return np.asarray(state.y[:model.ndof], float)


def jaw_frame(model, q: np.ndarray) -> tuple[np.ndarray, float]:
    """The jaw's rigid pose: position (2,) m of the jaw point at the rest condyle and the jaw
    angle (rad), both from the kinematics of two jaw-fixed points (Sec. I B)."""
    from vocaltract.physics.kinematics import jaw_point
    k = model.kernel
    p0 = jaw_point(k, np.asarray(q, float), np.zeros(2))
    p1 = jaw_point(k, np.asarray(q, float), np.array([0.01, 0.0]))
    d = p1 - p0
    return p0, float(np.arctan2(d[1], d[0]))


def relative_to_jaw(points: np.ndarray, pose: tuple, pose_ref: tuple) -> np.ndarray:
    """Points (..., 2) m moved by the inverse of the jaw's motion from ``pose_ref`` to
    ``pose`` (:func:`jaw_frame`): the "active" tongue motion of Sec. II D, i.e. the position
    in the jaw's frame drawn at the reference jaw pose. A jaw-fixed point is constant."""
    (o, a), (o0, a0) = pose, pose_ref
    da = a0 - a
    c, s = np.cos(da), np.sin(da)
    rel = np.asarray(points, float) - o
    rot = np.stack([c * rel[..., 0] - s * rel[..., 1], s * rel[..., 0] + c * rel[..., 1]], -1)
    return rot + o0


def tracing(model, state) -> dict:
    """Outlines of one posture (m): ``tongue`` (closed mesh boundary, (P, 2)), ``surface``
    (upper surface nodes, tip last), ``jaw`` (mandible sketch), ``hyoid`` (2, 2), ``larynx``
    (2,), ``landmarks`` {MN, TT, TB, TD: (2,)} and ``hyoid_com`` (2,)."""
    from vocaltract.physics import bones
    g, k = model.geometry, model.kernel
    q = q_of(model, state)
    x = model.node_positions_q(q)
    grid = np.arange(g.rows * g.cols).reshape(g.rows, g.cols)
    ring = np.concatenate([grid[0, :], grid[1:, -1], grid[-1, -2::-1], grid[-2:0:-1, 0]])
    tongue = x[np.append(ring, ring[0])]

    def body_points(code, pts, ref):
        pts = np.asarray(pts, float)
        p = bones.points_state(k, np.full(len(pts), code, np.int64),
                               np.zeros(len(pts), np.int64), pts - ref, q,
                               np.zeros(model.ndof))[0]
        return np.array(p)
    jaw = body_points(bones.JAW, np.vstack([g.jaw_outline, g.jaw_outline[:1]]), k.c0)
    hyoid = body_points(bones.HYOID, g.hyoid_outline, k.g0)
    b = model.bones(state)
    lm = model.landmarks_q(q)
    return {"tongue": tongue, "surface": x[np.asarray(g.upper_surface, int)], "jaw": jaw,
            "hyoid": hyoid, "hyoid_com": np.array([b["hyoid_x"], b["hyoid_y"]]),
            "larynx": np.array([float(g.larynx[0]), b["larynx_height"]]),
            "landmarks": {n: np.asarray(lm[n], float) for n in LANDMARKS}}


def save_figure(fig, path, title: str | None = None) -> None:
    """:func:`vocaltract.io.plotting.save_figure` (imported here on first use: matplotlib stays
    out of the experiments' import)."""
    from vocaltract.figures import save_figure as save
    save(fig, path, title)


def angle_between(u: np.ndarray, v: np.ndarray) -> float:
    """Angle (deg, 0..180) between two vectors of any dimension."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    c = float(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def comparison(quantity: str, paper, ours, unit: str = "", note: str = "") -> dict:
    """A report row; ``difference = ours - paper`` when both are numbers."""
    diff = None
    if isinstance(paper, (int, float)) and isinstance(ours, (int, float)) \
            and np.isfinite(ours):
        diff = float(ours) - float(paper)
    return {"quantity": quantity, "paper": paper, "ours": ours, "difference": diff,
            "unit": unit, "note": note}


def to_jsonable(obj):
    """Nested numpy -> plain Python (floats, lists); NaN -> None."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        return None if not np.isfinite(obj) else float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj
