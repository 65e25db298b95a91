"""Fit the corpus frame by frame and derive the command basis (paper Sec. II A).

``vocaltract fit-corpus`` runs :class:`vocaltract.inversion.fit.Fitter` on every frame of the
corpus
(:func:`vocaltract.inversion.corpus.default_corpus`). Each sentence is a chain fitted in time
order,
every frame warm-started from the previous frame's successful fit; each chain is one Dask
task (:mod:`vocaltract.cluster`: ``--jobs`` local worker processes, or the workers of
``--scheduler``; one model and fitter per worker process, :func:`worker_state`). The output
file (``data/fits/corpus_{cost}.npz``) has one row per corpus frame and a ``done`` mask; it
is rewritten as chains finish (every :data:`CHECKPOINT_FRAMES` frames or
:data:`CHECKPOINT_S` seconds) and at the end, and a rerun skips the frames already done (the
same cost, corpus and model and fit parameters are required:
:func:`vocaltract.inversion.provenance.config_hash`, which comments and sections the fit
does not read leave alone; ``--restart`` starts afresh); an interrupted run refits the
chains that were in flight. Every frame gets an answer: a frame
with no configuration meeting the observation is stored with the fitter's nearest
equilibrium (status ``approximate``). ``--retry-failed`` then gives every unsuccessful frame
up to three more starts (:data:`RETRY_PASSES`, or those named): each run of them in a
sentence that a successful frame follows is fitted again backwards in time, warm-started
from that frame; then each run still unsuccessful that a successful frame precedes, forwards
from it; then each frame still unsuccessful alone from rest (a retry is stored only when it
succeeds). Arrays (n = 519 rows):

- ``done``, ``success`` (bool), ``status`` (str,
  :data:`vocaltract.inversion.observation.STATUSES`), ``message`` (str), ``sentence`` (int),
  ``time_s``;
- ``lam`` (n, 36) m, ``q`` (n, ndof) (m, rad), ``landmarks`` (n, 4, 2) m (``landmark_names``
  MN, TT, TB, TD of the fitted configuration);
- ``node_distance_max`` (m, the largest distance of an upper node from the contour),
  ``contour_rms_m``, ``max_contour_dist_m``, ``equilibrium_residual_n`` (N),
  ``relative_residual`` (1), ``cost`` (the fitter's objective value), ``iterations``,
  ``solve_time_s`` (s); ``force`` (n, 36) N, ``arc_fraction`` (n, 8), ``plausible``;
- ``fibre_names``, ``bone_dofs``, ``bone_index`` (index of the first bone DOF in Q);
- ``provenance``: a JSON string (corpus seed and generator version, SHA-256 of the model
  and fit parameters, :func:`~vocaltract.inversion.provenance.config_hash`, git commit,
  date, cost, the frame range asked for).

Files written before issue 16 (no ``status``, ``node_contour_max_m`` for
``node_distance_max``) are read as if they had them (:meth:`FitsTable.load`).

``vocaltract fit-audit`` (:mod:`vocaltract.inversion.audit`) examines the frames that fail
and ``vocaltract derive-commands`` (:mod:`vocaltract.inversion.derive`) derives the command
basis from such a file.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import functools
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from vocaltract.cluster import report_progress, run_tasks, worker_count
from vocaltract.errors import ConfigError, VocalTractError
from vocaltract.inversion.provenance import (CONFIG_FILES, CONFIG_HASH_OF, config_hash,
                                             fits_config_hash, git_commit, utc_now)
from vocaltract.paths import DATA_DIR, display_path

COSTS = ("cocontraction", "force")
DEFAULT_FITS = {c: DATA_DIR / "fits" / f"corpus_{c}.npz" for c in COSTS}
CHECKPOINT_FRAMES = 20
CHECKPOINT_S = 60.0
#: The passes of ``--retry-failed``, in their default order (see the module docstring).
RETRY_PASSES = ("backward", "forward", "cold")
LANDMARKS = ("MN", "TT", "TB", "TD")
_SCALARS = ("contour_rms_m", "max_contour_dist_m", "equilibrium_residual_n",
            "relative_residual", "cost", "iterations", "solve_time_s", "node_distance_max")


def parse_frames(spec: str | None, n: int) -> range:
    """``A:B`` (Python slice semantics, either side optional) -> range of frame indices."""
    if spec is None:
        return range(n)
    try:
        a, b = spec.split(":")
        start = int(a) if a.strip() else 0
        stop = int(b) if b.strip() else n
    except ValueError:
        raise ConfigError(f"--frames: expected A:B (e.g. 0:100), got {spec!r}") from None
    rng = range(n)[start:stop]
    if len(rng) == 0:
        raise ConfigError(f"--frames {spec!r} selects no frame of the {n}-frame corpus")
    return rng


# ---------------------------------------------------------------------- the fits file
class FitsTable:
    """The per-frame table of ``fit-corpus`` (see the module docstring), in memory."""

    def __init__(self, arrays: dict, provenance: dict):
        self.a = arrays
        self.provenance = provenance

    @classmethod
    def empty(cls, n: int, ndof: int, fibre_names, bone_dofs, bone_index: int, n_upper: int,
              sentence: np.ndarray, times: np.ndarray, provenance: dict) -> "FitsTable":
        nf = len(fibre_names)
        a = {"done": np.zeros(n, bool), "success": np.zeros(n, bool),
             "plausible": np.zeros(n, bool), "force": np.full((n, nf), np.nan),
             "arc_fraction": np.full((n, n_upper), np.nan),
             "message": np.array([""] * n, dtype="<U300"),
             "status": np.array([""] * n, dtype="<U12"),
             "sentence": np.asarray(sentence, int), "time_s": np.asarray(times, float),
             "lam": np.full((n, nf), np.nan), "q": np.full((n, ndof), np.nan),
             "landmarks": np.full((n, len(LANDMARKS), 2), np.nan),
             "landmark_names": np.array(LANDMARKS), "fibre_names": np.array(fibre_names),
             "bone_dofs": np.array(bone_dofs), "bone_index": np.array(bone_index)}
        for k in _SCALARS:
            a[k] = np.full(n, np.nan)
        return cls(a, provenance)

    @classmethod
    def load(cls, path: str | Path) -> "FitsTable":
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
            provenance = json.loads(str(arrays.pop("provenance")))
        except (OSError, KeyError, ValueError) as exc:
            raise ConfigError(f"cannot read corpus fits {path}: {exc} (run `vocaltract "
                              f"fit-corpus`)") from exc
        needed = {"done", "success", "lam", "q", "fibre_names", "bone_dofs", "bone_index"}
        if not needed <= set(arrays):
            raise ConfigError(f"corpus fits {path} lacks {sorted(needed - set(arrays))}")
        # files of before issue 16: the node distance had another name, and no status
        if "node_distance_max" not in arrays and "node_contour_max_m" in arrays:
            arrays["node_distance_max"] = arrays.pop("node_contour_max_m")
        if "status" not in arrays:
            arrays["status"] = np.where(~arrays["done"], "",
                                        np.where(arrays["success"], "optimal", "failed"))
        return cls(arrays, provenance)

    def save(self, path: str | Path) -> Path:
        """Atomic write (temporary file, then rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.stem + ".tmp.npz")
        np.savez_compressed(tmp, provenance=np.array(json.dumps(self.provenance)), **self.a)
        os.replace(tmp, path)
        return path

    def store(self, i: int, row: dict) -> None:
        for k, v in row.items():
            self.a[k][i] = v
        self.a["done"][i] = True

    def summary(self) -> dict:
        """Success rate and statistics of the successful frames (SI units)."""
        a = self.a
        done, ok = a["done"], a["done"] & a["success"]
        out = {"frames": int(done.size), "done": int(done.sum()), "success": int(ok.sum()),
               "success_rate": float(ok.sum() / max(done.sum(), 1))}

        for k in ("node_distance_max", "contour_rms_m", "max_contour_dist_m",
                  "equilibrium_residual_n", "relative_residual"):
            out[k] = distribution_stats(a[k][ok])
        status = [str(v) for v in a["status"][done]]
        out["status"] = {v: status.count(v) for v in sorted(set(status))}
        approx = done & (a["status"] == "approximate")
        out["approximate_node_distance_max"] = distribution_stats(
            a["node_distance_max"][approx])
        out["solve_time_s"] = distribution_stats(a["solve_time_s"][done])
        out["solve_time_total_s"] = float(np.nansum(a["solve_time_s"][done]))
        failures = {}
        for msg in a["message"][done & ~a["success"]]:
            key = str(msg)[:80]
            failures[key] = failures.get(key, 0) + 1
        out["failure_messages"] = failures
        return out


def distribution_stats(x) -> dict | None:
    """Median, 95th percentile and maximum of the finite values of ``x``; None if none."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return None
    return {"median": float(np.median(x)), "p95": float(np.percentile(x, 95)),
            "max": float(np.max(x))}


# ---------------------------------------------------------------------- workers
@functools.lru_cache(maxsize=2)
def worker_state(cost: str, corpus: str | None = None) -> dict:
    """The model, a ``cost`` fitter, the corpus (the default one, or the file ``corpus``)
    and Maeda's table, built once per process (a Dask worker, or this one with one job) and
    kept for its tasks."""
    from vocaltract.physics import maeda
    from vocaltract.inversion.corpus import default_corpus, load_corpus
    from vocaltract.inversion.fit import Fitter
    from vocaltract.physics.model import Model

    model = Model.from_config()
    return {"model": model, "fitter": Fitter(model, cost=cost),
            "corpus": default_corpus() if corpus is None else load_corpus(corpus),
            "table": maeda.load_table()}


def _result_from_row(row: dict):
    """A FitResult rebuilt from a stored row, to warm-start a resumed chain (None if the
    FitResult constructor does not take the stored fields)."""
    from vocaltract.inversion.observation import FitResult
    try:
        names = {f.name for f in dataclasses.fields(FitResult)}
        kw = {k: v for k, v in row.items() if k in names}
        for f in dataclasses.fields(FitResult):
            if f.name not in kw and f.default is dataclasses.MISSING and \
                    f.default_factory is dataclasses.MISSING:
                kw[f.name] = None
        return FitResult(**kw)
    except (TypeError, ValueError):
        return None


def _row(model, res) -> dict:
    q = np.asarray(res.q, float)
    lm = model.landmarks_q(q) if np.all(np.isfinite(q)) else None
    row = {"success": bool(res.success), "status": str(res.status),
           "message": str(res.message)[:300],
           "lam": np.asarray(res.lam, float), "q": q, "plausible": bool(res.plausible),
           "force": np.asarray(res.force, float),
           "arc_fraction": np.asarray(res.arc_fraction, float),
           "landmarks": (np.array([lm[k] for k in LANDMARKS]) if lm is not None
                         else np.full((len(LANDMARKS), 2), np.nan))}
    for k in _SCALARS:
        v = getattr(res, k, np.nan)
        row[k] = float(v) if v is not None else np.nan
    return row


def _fit_chain(task) -> list[tuple[int, dict]]:
    """Fit frames ``indices`` in order with the ``cost`` fitter; warm from ``warm_row``
    (dict) or cold (``retry``: a retry pass, whose rows are stored only when they succeed).
    Returns the (index, row) of every frame; reports each frame done
    (:func:`cluster.report_progress`)."""
    from vocaltract.inversion.observation import Observation

    cost, (indices, warm_row, retry), *corpus = task      # corpus: an optional file
    w = worker_state(cost, *corpus)
    model, fitter = w["model"], w["fitter"]
    warm = _result_from_row(warm_row) if warm_row is not None else None
    rows = []
    for i in indices:
        frame = w["corpus"].frame(i, w["table"])
        try:
            obs = Observation.from_corpus_frame(frame)
            res = fitter.fit(obs, warm=warm)
            row = _row(model, res)
        except Exception as exc:                # noqa: BLE001 -- recorded, not hidden:
            # a frame the fitter refuses (FitInputError) or a numerical breakdown is a
            # failed row with the exception in its message; the other frames go on
            row = {"success": False, "status": "failed",
                   "message": f"{type(exc).__name__}: {exc}"[:300]}
            res = None
        rows.append((int(i), row))
        report_progress(1)
        if res is not None and res.success:
            warm = res                  # a failed frame is skipped: the next starts from
    return rows                         # the last success of the sentence


def _warm_row(a: dict, p: int) -> dict:
    """The stored row of frame ``p`` as a warm start of :func:`_fit_chain`."""
    warm = {k: a[k][p] for k in ("success", "status", "message", "lam", "q", "force",
                                 "arc_fraction") + _SCALARS}
    warm["message"] = str(warm["message"])
    warm["status"] = str(warm["status"])
    warm["success"] = bool(warm["success"])
    return warm


def _warm_start_frame(a: dict, j: int, i: int) -> bool:
    """Whether frame ``j`` can warm-start frame ``i``: it exists, was fitted successfully
    and belongs to the same sentence."""
    return 0 <= j < a["done"].size and bool(a["done"][j] and a["success"][j]) and \
        a["sentence"][j] == a["sentence"][i]


def plan_retries(table: FitsTable, frames: range, direction: str = "backward"
                 ) -> list[tuple[list[int], dict | None, bool]]:
    """Chains of :func:`_fit_chain` (with its retry flag) for the failed frames within
    ``frames``: ``direction`` "backward" | "forward", the runs of failed frames of one
    sentence followed (preceded) by a successful frame of the same sentence, each ordered
    away from that frame and warm from its stored row; "cold", each failed frame alone from
    rest."""
    if direction not in RETRY_PASSES:
        raise ConfigError(f"unknown retry pass {direction!r}; expected one of {RETRY_PASSES}")
    a = table.a
    failed = [i for i in frames if a["done"][i] and not a["success"][i]]
    if direction == "cold":
        return [([i], None, True) for i in failed]
    backward = direction == "backward"
    out, run = [], []
    for i in failed + [None]:
        if run and (i is None or i != run[-1] + 1 or a["sentence"][i] != a["sentence"][run[0]]):
            nb = run[-1] + 1 if backward else run[0] - 1
            if _warm_start_frame(a, nb, run[0]):
                out.append((run[::-1] if backward else run, _warm_row(a, nb), True))
            run = []
        if i is not None:
            run.append(i)
    out.sort(key=lambda t: -len(t[0]))
    return out


def plan_chains(table: FitsTable, frames: range
                ) -> list[tuple[list[int], dict | None, bool]]:
    """Contiguous runs of not-yet-done frames of one sentence, each with the stored row of
    the frame just before it (same sentence, done, successful) to warm-start from."""
    a = table.a
    todo = [i for i in frames if not a["done"][i]]
    chains, current = [], []
    for i in todo:
        if current and (i != current[-1] + 1 or a["sentence"][i] != a["sentence"][current[-1]]):
            chains.append(current)
            current = []
        current.append(i)
    if current:
        chains.append(current)
    out = []
    for c in chains:
        p = c[0] - 1
        warm = None
        if _warm_start_frame(a, p, c[0]):
            warm = _warm_row(a, p)
        out.append((c, warm, False))
    out.sort(key=lambda t: -len(t[0]))       # longest first: better load balance
    return out


def fit_corpus(cost: str = "cocontraction", out: str | Path | None = None,
               jobs: int | None = None, frames: str | None = None, restart: bool = False,
               progress: bool = True, retry_failed: tuple[str, ...] = (),
               scheduler: str | None = None, corpus_path: str | Path | None = None
               ) -> FitsTable:
    """Fit the corpus frames (see the module docstring), then run the ``retry_failed``
    passes (of :data:`RETRY_PASSES`) in that order; returns the table (also saved). The
    chains run on ``jobs`` local Dask workers or on the cluster of ``scheduler``
    (:mod:`vocaltract.cluster`). ``corpus_path``: a corpus file
    (:func:`vocaltract.inversion.corpus.load_corpus`) instead of the default corpus."""
    from vocaltract.inversion.corpus import default_corpus, load_corpus
    from vocaltract.physics.model import BONE_DOFS, Model

    if cost not in COSTS:
        raise ConfigError(f"unknown cost {cost!r}; expected one of {COSTS}")
    unknown = [r for r in retry_failed if r not in RETRY_PASSES]
    if unknown:
        raise ConfigError(f"unknown retry pass(es) {unknown}; expected some of {RETRY_PASSES}")
    out = Path(out) if out else DEFAULT_FITS[cost]
    corpus = default_corpus() if corpus_path is None else load_corpus(corpus_path)
    n = corpus.n_frames
    rng = parse_frames(frames, n)
    model = Model.from_config()
    from vocaltract.inversion.fit import Fitter
    Fitter(model, cost=cost)      # a bad fit configuration fails here, not on every worker
    chash = config_hash()
    table = None
    if out.exists() and not restart:
        table = FitsTable.load(out)
        p = table.provenance
        mismatch = [k for k, v in (("cost", cost), ("corpus_seed", corpus.seed),
                                   ("corpus_generator_version", corpus.generator_version))
                    if p.get(k) != v]
        if fits_config_hash(p) != chash:
            mismatch.insert(1, "config_sha256 (the parameters of "
                            f"{', '.join(CONFIG_FILES)})")
        if mismatch or table.a["done"].size != n:
            what = ", ".join(mismatch) or "frame count"
            raise ConfigError(f"{out} was fitted with other settings ({what} differ); pass "
                              f"--restart to refit from scratch or --out another file")
        table.provenance.setdefault("frame_ranges", []).append(f"{rng.start}:{rng.stop}")
    if table is None:
        prov = {"description": "per-frame lambda inversion of the corpus (vocaltract "
                               "fit-corpus; Sanguineti et al. 1998 Sec. II A)",
                "cost": cost, "corpus": "vocaltract.inversion.corpus.default_corpus() (synthetic "
                "PB-like stand-in for the Strasbourg films)" if corpus_path is None else
                f"{display_path(Path(corpus_path))} ({corpus.generator})",
                "corpus_seed": corpus.seed,
                "corpus_generator_version": corpus.generator_version,
                "corpus_sha256_parameters": hashlib.sha256(
                    np.ascontiguousarray(corpus.parameters).tobytes()).hexdigest(),
                "config_sha256": chash, "config_sha256_of": CONFIG_HASH_OF,
                "config_files": list(CONFIG_FILES),
                "git_commit": git_commit(), "date": utc_now(),
                "python": platform.python_version(), "numpy": np.__version__,
                "frame_ranges": [f"{rng.start}:{rng.stop}"],
                "warm_start": "last successful frame of the same sentence, else cold; "
                              "with --retry-failed, unsuccessful frames again backwards "
                              "from the next successful frame, then forwards from the "
                              "previous one, then cold"}
        table = FitsTable.empty(n, model.ndof, model.fibre_names, BONE_DOFS, model.kernel.ij,
                                len(model.geometry.upper_surface), corpus.sentence,
                                corpus.times, prov)
    for retry in (None, *retry_failed):
        chains = plan_chains(table, rng) if retry is None else plan_retries(table, rng, retry)
        _run_chains(table, chains, cost, out, jobs, scheduler, progress, retry,
                    None if corpus_path is None else str(corpus_path))
    return table


def _run_chains(table: FitsTable, chains: list, cost: str, out: Path, jobs: int | None,
                scheduler: str | None, progress: bool, retry: str | None,
                corpus: str | None = None) -> None:
    """Fit ``chains`` (of :func:`plan_chains` or, ``retry`` one of :data:`RETRY_PASSES`, of
    :func:`plan_retries`) into ``table``, each chain one task of :func:`cluster.run_tasks`,
    saving it to ``out`` as chains finish (every :data:`CHECKPOINT_FRAMES` frames or
    :data:`CHECKPOINT_S` seconds) and at the end. A retried frame is stored only when it
    succeeds."""
    todo = sum(len(c) for c, _, _ in chains)
    kind = f"retry_failed_{retry}" if retry else "last_run"
    what = f"failed frames to retry ({retry})" if retry else "frames"
    if todo == 0:
        print(f"fit-corpus: no {what} to fit in {out}", file=sys.stderr)
        return
    where = scheduler or f"{worker_count(jobs, len(chains))} process(es)"
    table.provenance[kind] = {"date": utc_now(), "jobs": where, "frames": todo,
                              "git_commit": git_commit()}
    print(f"fit-corpus: {todo} {what} in {len(chains)} sentence chains, cost {cost}, "
          f"{where} -> {out}", file=sys.stderr)
    last_save, since_save, rescued = time.monotonic(), 0, 0
    t0 = time.monotonic()

    def take(_, rows):
        nonlocal last_save, since_save, rescued
        for i, row in rows:
            if not retry or row.get("success"):
                table.store(i, row)
                rescued += retry is not None
        since_save += len(rows)
        if since_save >= CHECKPOINT_FRAMES or time.monotonic() - last_save > CHECKPOINT_S:
            table.save(out)
            last_save, since_save = time.monotonic(), 0

    try:
        run_tasks(_fit_chain, [(cost, chain) if corpus is None else (cost, chain, corpus)
                               for chain in chains], jobs=jobs,
                  scheduler=scheduler, desc=f"fit-corpus ({cost}"
                  f"{', retry ' + retry if retry else ''})", unit="frame", total=todo,
                  progress=progress, on_result=take)
    finally:
        table.provenance[kind]["wall_time_s"] = time.monotonic() - t0
        if retry:
            table.provenance[kind]["rescued"] = rescued
        table.save(out)


def _format_summary(s: dict) -> str:
    def mm(d, scale=1e3, unit="mm"):
        return ("-" if d is None else
                f"median {scale * d['median']:.3g} {unit}, p95 {scale * d['p95']:.3g} {unit}, "
                f"max {scale * d['max']:.3g} {unit}")
    lines = [f"frames done {s['done']}/{s['frames']}, success {s['success']} "
             f"({100 * s['success_rate']:.1f} %)",
             f"contour RMS: {mm(s['contour_rms_m'])}",
             f"max contour distance: {mm(s['max_contour_dist_m'])}",
             f"equilibrium residual: {mm(s['equilibrium_residual_n'], 1.0, 'N')}",
             f"relative residual: {mm(s['relative_residual'], 1.0, '')}",
             f"solve time per frame: {mm(s['solve_time_s'], 1.0, 's')}; total "
             f"{s['solve_time_total_s']:.1f} s CPU"]
    for msg, count in s["failure_messages"].items():
        lines.append(f"  failed x{count}: {msg}")
    return "\n".join(lines)


def _refuse(exc: Exception) -> int:
    print(f"error: {exc}", file=sys.stderr)
    return 2


def cmd_fit_corpus(args) -> int:
    t0 = time.monotonic()
    try:
        passes = tuple(p for p in (args.retry_failed or "").split(",") if p)
        table = fit_corpus(args.cost, args.out, args.jobs, args.frames, args.restart,
                           progress=not args.no_progress, retry_failed=passes,
                           scheduler=args.scheduler, corpus_path=args.corpus)
    except VocalTractError as exc:
        return _refuse(exc)
    s = table.summary()
    s["wall_time_s"] = time.monotonic() - t0
    s["out"] = str(Path(args.out) if args.out else DEFAULT_FITS[args.cost])
    if args.json:
        json.dump(s, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(_format_summary(s))
        print(f"wall time {s['wall_time_s']:.1f} s; wrote {s['out']}")
    return 0


def add_cluster_arguments(p) -> None:
    """``--jobs`` and ``--scheduler``: where :func:`cluster.run_tasks` runs the tasks."""
    p.add_argument("--jobs", type=int, default=None,
                   help="local Dask worker processes (default: all cores; 1 = in this "
                        "process)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run the tasks on this Dask scheduler's workers instead (an "
                        "existing cluster, e.g. dask-jobqueue's)")


def add_report_arguments(p, plotted: str) -> None:
    """The options of a report command that :func:`emit_report` and
    :func:`cluster.run_tasks` serve: ``--jobs``, ``--scheduler``, ``--out``, ``--plot`` (of
    ``plotted``), ``--no-progress``, ``--json``."""
    add_cluster_arguments(p)
    p.add_argument("--out", help="also write the report (per frame) to this JSON file")
    p.add_argument("--plot", help=f"also plot {plotted} to this PNG")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")


def emit_report(report: dict, args, plot, text) -> int:
    """The end of a report command: ``--out`` (JSON file), ``--plot`` (``plot(path)``),
    then ``--json`` (one JSON object on stdout) or ``text(report)`` and the files
    written."""
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(report, indent=1) + "\n")
    if args.plot:
        plot(args.plot)
    if args.json:
        json.dump(report, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(text(report))
        for f in (args.out, args.plot):
            if f:
                print(f"wrote {f}")
    return 0


def register(sub) -> None:
    """Add ``fit-corpus`` to the ``vocaltract`` CLI."""
    p = sub.add_parser("fit-corpus", help="fit lambda to every corpus frame (resumable)")
    p.add_argument("--cost", choices=COSTS, default="cocontraction")
    p.add_argument("--out", help="output .npz (default data/fits/corpus_{cost}.npz)")
    p.add_argument("--corpus", help="corpus file (.npz with its .json sidecar; default the "
                                    "shipped data/corpus/pb_like_corpus.npz)")
    add_cluster_arguments(p)
    p.add_argument("--frames", metavar="A:B", help="contiguous range of frames (slice)")
    p.add_argument("--restart", action="store_true",
                   help="ignore an existing output file and refit from scratch")
    p.add_argument("--retry-failed", nargs="?", const=",".join(RETRY_PASSES),
                   metavar="PASSES",
                   help="then refit the unsuccessful frames (a frame still unsuccessful "
                        "keeps its first result): "
                        "'backward' each run of them warm from the successful frame after "
                        "it, 'forward' from the one before it, 'cold' each alone from rest; "
                        "comma-separated, run in the order given (default: all three, in this "
                        "order)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=cmd_fit_corpus)
