"""``vocaltract fit-sequence DIR``: the lambdas of a whole recording of observed points
(issue 27, part 3).

DIR is a folder written by ``vocaltract import`` (:mod:`vocaltract.io.recordings.importer`):
``sequence.json`` and one ``frames/NNNNNN.json`` per frame (``points``: the tongue sensors
in the model frame, m; ``incisor``: the lower incisor MN or null; ``larynx_height``).
Each frame is an :class:`~vocaltract.inversion.observation.Observation` of points, fitted by
the paper's criterion adapted to points (:mod:`vocaltract.inversion.fit`: static
equilibrium, forces in [0, f_max], the observed bones met, every observed point within
``contour.node_tolerance_m`` of its model point), the redundancy resolved by the cost
(``--cost``).

The session's coils: a coil glued on the tongue is a material point of its surface. The
first frame that fits from rest (with the coils free on the upper surface) finds each
coil's material coordinate ``u`` (:attr:`FitResult.point_arc`); every other frame holds
them. The frames are then fitted in chains of ``--chain-frames`` consecutive frames (one
task each, on Dask workers with ``--jobs``/``--scheduler`` as ``fit-corpus``), each frame
warm from the previous success of its chain, the first from the calibration frame's fit.

Written to ``--out`` (default ``DIR/fit``):

- ``fits.npz``: ``time_s`` (N,), ``trial`` (N,), ``success`` (N,), ``status`` (N,),
  ``lambda_m`` (N, 36), ``q`` (N, ndof), ``force_n`` (N, 36), ``point_distances_m``
  (N, m), ``solve_time_s`` (N,), ``iterations`` (N,), ``fibre_names``, ``point_names``,
  ``point_arc`` (m,) and ``calibration_frame``;
- ``bag/``: a rosbag2 MCAP bag of the successful frames, stamped with the recording's time
  (trials one after the other): ``/lambda`` (vocaltract_msgs/Lambda; replayed, e.g. with
  ``ros2 bag play`` or ``vocaltract_ros bag_play``, it drives the simulator's raw-lambda
  input) and the fitted static states as ``/articulator_state`` and ``/mesh_state``
  (:mod:`vocaltract.io.bag.messages`; ``vocaltract acoustics synth`` voices them);
- ``summary.json``: the ``--json`` object: ``frames``, ``success_rate``,
  ``point_distance_m`` (median / p95 / max over the successful frames' points, m),
  ``time_per_frame_s`` (median / p95 / max of the solve times, s), ``wall_time_s``,
  ``calibration`` (frame, point names and ``u``), ``statuses``, ``out``.
"""

from __future__ import annotations

import functools
import json
import sys
import time
from pathlib import Path

import numpy as np

from vocaltract.cluster import run_tasks, worker_count
from vocaltract.errors import VocalTractError
from vocaltract.inversion.fit_corpus import COSTS, add_cluster_arguments, distribution_stats
from vocaltract.inversion.observation import FitInputError, Observation

#: Frames per task (consecutive, warm-started in order on one worker).
CHAIN_FRAMES = 250
#: Frames tried in turn for the calibration before giving up.
CALIBRATION_TRIES = 20


class SequenceError(VocalTractError):
    """The folder is not a readable import of a recording."""


def load_sequence(folder: str | Path) -> list[dict]:
    """The frames of an import folder in the order of its ``sequence.json``: each frame's
    JSON object, with ``time_s`` and ``trial`` from the sequence."""
    folder = Path(folder)
    try:
        seq = json.loads((folder / "sequence.json").read_text())
        listed = seq["frames"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SequenceError(f"{folder}: not a folder of `vocaltract import` "
                            f"(sequence.json: {exc})") from exc
    if not listed:
        raise SequenceError(f"{folder}/sequence.json lists no frames")
    frames = []
    for entry in listed:
        path = folder / entry["file"]
        try:
            d = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise SequenceError(f"{path}: {exc}") from exc
        d["time_s"], d["trial"] = float(entry["time_s"]), int(entry.get("trial", 0))
        frames.append(d)
    return frames


@functools.lru_cache(maxsize=2)
def _worker(cost: str):
    """The model and a ``cost`` fitter, built once per process."""
    from vocaltract.inversion.fit import Fitter
    from vocaltract.physics.model import Model

    model = Model.from_config()
    return model, Fitter(model, cost=cost)


def _fit(fitter, d: dict, warm):
    """(FitResult or None, row) of one frame's dict."""
    try:
        res = fitter.fit(Observation.from_dict(d), warm=warm)
    except FitInputError as exc:        # a malformed frame is a failed row, the rest go on
        return None, {"success": False, "status": "failed", "message": f"malformed: {exc}"}
    return res, {"success": bool(res.success), "status": res.status,
                 "message": res.message[:300], "lam": res.lam, "q": res.q,
                 "force": res.force, "point_distances_m": res.point_distances_m,
                 "solve_time_s": res.solve_time_s, "iterations": res.iterations}


def _fit_chain(task) -> list[dict]:
    """Fit the chain's frames in order, warm from ``warm`` then from each success."""
    from vocaltract.cluster import report_progress

    cost, frames, warm = task
    _, fitter = _worker(cost)
    rows = []
    for d in frames:
        res, row = _fit(fitter, d, warm)
        rows.append(row)
        report_progress(1)
        if res is not None and res.success:
            warm = res
    return rows


def calibrate(fitter, frames: list[dict]):
    """(index, FitResult) of the first of the first :data:`CALIBRATION_TRIES` frames that
    fits from rest: its coils' material coordinates are the session's."""
    for i, d in enumerate(frames[:CALIBRATION_TRIES]):
        res, _ = _fit(fitter, d, None)
        if res is not None and res.success:
            return i, res
    raise SequenceError(f"none of the first {CALIBRATION_TRIES} frames fits from rest: "
                        "no calibration of the coils' positions on the tongue")


def fit_sequence(folder, cost: str = "cocontraction", out=None, jobs: int | None = None,
                 scheduler: str | None = None, chain_frames: int = CHAIN_FRAMES,
                 progress: bool = True) -> dict:
    """Fit every frame of the import ``folder`` (module docstring); returns the summary."""
    t0 = time.monotonic()
    folder = Path(folder)
    out = Path(out) if out else folder / "fit"
    frames = load_sequence(folder)
    model, fitter = _worker(cost)
    first, cal = calibrate(fitter, frames)
    chains = [frames[a:a + chain_frames] for a in range(0, len(frames), chain_frames)]
    where = scheduler or f"{worker_count(jobs, len(chains))} process(es)"
    print(f"fit-sequence: {len(frames)} frames in {len(chains)} chains, cost {cost}, "
          f"coils {dict(zip(cal.point_names, np.round(cal.point_arc, 3).tolist()))} "
          f"(frame {first}), {where} -> {out}", file=sys.stderr)
    parts = run_tasks(_fit_chain, [(cost, c, cal) for c in chains], jobs=jobs,
                      scheduler=scheduler, desc=f"fit-sequence ({cost})", unit="frame",
                      total=len(frames), progress=progress)
    rows = [r for part in parts for r in part]
    arrays = _arrays(model, frames, rows, cal, first)
    out.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out / "fits.npz", **arrays)
    write_fit_bag(out / "bag", model, arrays)
    ok = arrays["success"]
    statuses = [str(s) for s in arrays["status"]]
    summary = {
        "frames": len(frames), "success_rate": float(ok.mean()),
        "point_distance_m": distribution_stats(arrays["point_distances_m"][ok].ravel()),
        "time_per_frame_s": distribution_stats(arrays["solve_time_s"][ok]),
        "wall_time_s": time.monotonic() - t0, "cost": cost, "jobs": where,
        "calibration": {"frame": first, "point_names": list(cal.point_names),
                        "point_arc": [float(u) for u in cal.point_arc]},
        "statuses": {s: statuses.count(s) for s in sorted(set(statuses))}, "out": str(out)}
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary


def _arrays(model, frames, rows, cal, first) -> dict:
    n, m, k = len(rows), len(cal.point_names), model.kernel

    def column(key, shape):
        a = np.full((n, *shape), np.nan)
        for i, r in enumerate(rows):
            if key in r:
                a[i] = r[key]
        return a
    return {"time_s": np.array([d["time_s"] for d in frames]),
            "trial": np.array([d["trial"] for d in frames]),
            "success": np.array([r["success"] for r in rows], bool),
            "status": np.array([r["status"] for r in rows]),
            "lambda_m": column("lam", (k.n_fibres,)), "q": column("q", (k.ndof,)),
            "force_n": column("force", (k.n_fibres,)),
            "point_distances_m": column("point_distances_m", (m,)),
            "solve_time_s": column("solve_time_s", ()),
            "iterations": column("iterations", ()),
            "fibre_names": np.array(model.fibre_names), "point_names": np.array(cal.point_names),
            "point_arc": np.asarray(cal.point_arc, float), "calibration_frame": first}


def write_fit_bag(path: Path, model, arrays: dict) -> None:
    """The bag of the module docstring (successful frames)."""
    from vocaltract.io.bag.messages import (STATE_TYPES, bag_times, lambda_message,
                                            state_messages, write_bag)

    times = bag_times(arrays["time_s"], arrays["trial"])
    names = [str(n) for n in arrays["fibre_names"]]

    def messages():
        for i in np.flatnonzero(arrays["success"]):
            t = float(times[i])
            yield t, "/lambda", "Lambda", lambda_message(names, arrays["lambda_m"][i], t)
            for topic, msg in state_messages(model, arrays["q"][i], t).items():
                yield t, "/" + topic, STATE_TYPES[topic], msg
    write_bag(path, messages())


def _format(s: dict) -> str:
    d, t = s["point_distance_m"], s["time_per_frame_s"]
    lines = [f"frames {s['frames']}, success {100 * s['success_rate']:.1f} % "
             f"({', '.join(f'{k} {v}' for k, v in s['statuses'].items())})",
             "point distance: " + ("-" if d is None else
                                   f"median {1e3 * d['median']:.3g} mm, p95 "
                                   f"{1e3 * d['p95']:.3g} mm, max {1e3 * d['max']:.3g} mm"),
             "time per frame: " + ("-" if t is None else
                                   f"median {1e3 * t['median']:.1f} ms, max "
                                   f"{1e3 * t['max']:.1f} ms"),
             f"coils (frame {s['calibration']['frame']}): " + ", ".join(
                 f"{n} u = {u:.3f}" for n, u in zip(s["calibration"]["point_names"],
                                                   s["calibration"]["point_arc"])),
             f"wall time {s['wall_time_s']:.1f} s; wrote {s['out']}"]
    return "\n".join(lines)


def cmd_fit_sequence(args) -> int:
    try:
        s = fit_sequence(args.folder, args.cost, args.out, args.jobs, args.scheduler,
                         args.chain_frames, progress=not args.no_progress)
    except VocalTractError as exc:
        print(f"fit-sequence: {exc}", file=sys.stderr)
        return 2
    if args.json:
        json.dump(s, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(_format(s))
    return 0


def register(sub) -> None:
    """Add ``fit-sequence`` to the ``vocaltract`` CLI."""
    p = sub.add_parser("fit-sequence", help="fit lambda to every frame of an imported "
                                            "recording (vocaltract import)")
    p.add_argument("folder", help="the folder of `vocaltract import --out`")
    p.add_argument("--cost", choices=COSTS, default="cocontraction")
    p.add_argument("--out", help="output folder (default FOLDER/fit)")
    add_cluster_arguments(p)
    p.add_argument("--chain-frames", type=int, default=CHAIN_FRAMES,
                   help=f"frames per task (default {CHAIN_FRAMES})")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=cmd_fit_sequence)
