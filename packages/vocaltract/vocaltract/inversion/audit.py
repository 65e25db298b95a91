"""Why frames fail: ``vocaltract fit-audit`` searches every unsuccessful frame of a corpus fits
file for a configuration that meets its observation (the fitter's nearest program from the
neighbours' fits and from rest) and names what is left where none is found."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from vocaltract.cluster import run_tasks
from vocaltract.errors import VocalTractError
from vocaltract.inversion.fit_corpus import (COSTS, DEFAULT_FITS, FitsTable, _refuse,
                                             _result_from_row, _warm_row, _warm_start_frame,
                                             add_report_arguments, emit_report, worker_state)
from vocaltract.inversion.provenance import config_hash, git_commit, utc_now


def _successful_neighbour(a: dict, i: int, step: int) -> int | None:
    """The nearest successful frame of ``i``'s sentence in direction ``step`` (+-1)."""
    j = i + step
    while 0 <= j < a["done"].size and a["sentence"][j] == a["sentence"][i]:
        if _warm_start_frame(a, j, i):
            return j
        j += step
    return None


def _audit_frame(task) -> dict:
    """:meth:`Fitter.nearest` of frame ``i`` from each start (a stored row's frame index,
    or None for the cold start), stopping at the first whose nearest point meets the node
    tolerance."""
    from vocaltract.inversion.observation import Observation

    cost, (i, starts, rows, tol) = task
    w = worker_state(cost)
    obs = Observation.from_corpus_frame(w["corpus"].frame(i, w["table"]))
    out = {"frame": int(i), "starts": []}
    for start, row in zip(starts, rows):
        warm = _result_from_row(row) if row is not None else None
        t0 = time.perf_counter()
        found = w["fitter"].nearest(obs, warm=warm)
        found.update(start=start, time_s=time.perf_counter() - t0)
        out["starts"].append(found)
        if found["equilibrium"] and found["node_distance_max"] <= tol:
            break
    best = min((s for s in out["starts"] if s["equilibrium"]),
               key=lambda s: s["node_distance_max"], default=None)
    out["min_node_distance_m"] = None if best is None else best["node_distance_max"]
    out["best"] = best
    return out


def audit_failures(cost: str = "cocontraction", fits: str | Path | None = None,
                   jobs: int | None = None, progress: bool = True,
                   scheduler: str | None = None) -> dict:
    """Search every unsuccessful frame of a fits file for a configuration that meets its
    observation: the fitter's nearest program (:meth:`vocaltract.inversion.fit.Fitter.nearest`,
    static equilibrium with bounded forces, upper nodes as close to the contour as they get)
    from the stored fits of the nearest successful frames before and after it in its
    sentence and from the cold start. A frame where the nearest point meets the node
    tolerance failed for the optimiser's sake; for one where it does not from any start,
    the report names the upper node that stays farthest from the contour, the fibres at
    their maximal force and the fibre segments at their minimum length there (the search
    is local, so this is evidence, not proof, that no such configuration exists)."""
    from vocaltract.inversion.fit_parameters import load_fit_parameters

    table = FitsTable.load(fits or DEFAULT_FITS[cost])
    a = table.a
    tol = float(load_fit_parameters()["contour"]["node_tolerance_m"])
    tasks = []
    for i in np.flatnonzero(a["done"] & ~a["success"]):
        starts = [j for j in (_successful_neighbour(a, i, -1), _successful_neighbour(a, i, 1))
                  if j is not None]
        tasks.append((int(i), [int(j) for j in starts] + [None],
                      [_warm_row(a, j) for j in starts] + [None], tol))
    frames = run_tasks(_audit_frame, [(cost, t) for t in tasks], jobs=jobs,
                       scheduler=scheduler, desc=f"fit-audit ({cost})", unit="frame",
                       progress=progress)
    none = [r for r in frames if r["min_node_distance_m"] is None or
            r["min_node_distance_m"] > tol]
    worst, at_max, short = {}, {}, {}
    for r in none:
        b = r["best"]
        if b is None:
            continue
        worst[b["worst_node"]] = worst.get(b["worst_node"], 0) + 1
        for n in b["at_f_max"]:
            at_max[n] = at_max.get(n, 0) + 1
        for n in b["short_segments"]:
            short[n] = short.get(n, 0) + 1
    d = np.array([r["min_node_distance_m"] for r in none if r["min_node_distance_m"]
                  is not None])

    def ranked(counts):
        return dict(sorted(counts.items(), key=lambda kv: -kv[1]))
    return {"cost": cost, "frames": int(a["done"].size), "failed": len(frames),
            "configuration_found": len(frames) - len(none),
            "no_configuration_found": len(none), "node_tolerance_m": tol,
            "no_equilibrium": sum(r["best"] is None for r in none),
            "node_distance_m": None if d.size == 0 else
            {"median": float(np.median(d)), "min": float(d.min()), "max": float(d.max())},
            "worst_node": ranked(worst), "at_f_max": ranked(at_max),
            "short_segments": ranked(short),
            "date": utc_now(), "git_commit": git_commit(), "config_sha256": config_hash(),
            "fits_config_sha256": table.provenance.get("config_sha256"), "per_frame": frames}


def plot_audit(report: dict, fits: str | Path | None, path: str | Path) -> Path:
    """Per-frame figure of a :func:`audit_failures` report: the smallest largest node
    distance found (mm) of every unsuccessful frame against its frame index, the node
    tolerance, and the successful frames as ticks; sentences shaded alternately."""
    from vocaltract.figures import plt, save_figure

    a = FitsTable.load(fits or DEFAULT_FITS[report["cost"]]).a
    tol = 1e3 * report["node_tolerance_m"]
    fig, ax = plt.subplots(figsize=(10, 3.6))
    for k in np.unique(a["sentence"])[::2]:
        idx = np.flatnonzero(a["sentence"] == k)
        ax.axvspan(idx[0] - 0.5, idx[-1] + 0.5, color="0.93", lw=0)
    f = [r for r in report["per_frame"] if r["min_node_distance_m"] is not None]
    x = np.array([r["frame"] for r in f], int)
    v = np.array([1e3 * r["min_node_distance_m"] for r in f])
    none = v > tol
    ax.plot(x[none], v[none], "o", ms=3.5, color="tab:red",
            label=f"no configuration found ({none.sum()})")
    ax.plot(x[~none], v[~none], "o", ms=3.5, color="tab:blue",
            label=f"configuration found, fit failed ({(~none).sum()})")
    ok = np.flatnonzero(a["done"] & a["success"])
    ax.plot(ok, np.zeros(ok.size), "|", color="tab:green", ms=6,
            label=f"successful fit ({ok.size})")
    ax.axhline(tol, color="k", lw=0.8, ls="--", label=f"node tolerance {tol:g} mm")
    ax.set_xlabel("corpus frame (sentences shaded alternately)")
    ax.set_ylabel("largest node distance at the\nnearest equilibrium (mm)")
    ax.set_title(f"fit-audit ({report['cost']} cost): nearest equilibrium of the "
                 "unsuccessful frames")
    ax.set_xlim(-1, a["done"].size)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    return save_figure(fig, path)


def _format_audit(r: dict) -> str:
    lines = [f"fit-audit ({r['cost']}): {r['failed']} unsuccessful of {r['frames']} frames; "
             f"a configuration meeting the observation was found for "
             f"{r['configuration_found']}, none for {r['no_configuration_found']} (from the "
             "neighbours' fits and cold)"]
    if r["node_distance_m"]:
        v = r["node_distance_m"]
        lines.append(f"  largest node distance at the nearest equilibrium there: median "
                     f"{1e3 * v['median']:.3g} mm, range {1e3 * v['min']:.3g}-"
                     f"{1e3 * v['max']:.3g} mm")
        for key, label in (("worst_node", "farthest node"), ("at_f_max", "fibres at f_max"),
                           ("short_segments", "segments at their minimum length")):
            if r[key]:
                lines.append(f"  {label}: " + ", ".join(f"{k} x{n}" for k, n in r[key].items()))
    for f in r["per_frame"]:
        b = f["best"]
        if f["min_node_distance_m"] is None:
            lines.append(f"  frame {f['frame']}: no equilibrium found")
        elif f["min_node_distance_m"] > r["node_tolerance_m"]:
            lines.append(f"  frame {f['frame']}: {b['worst_node']} "
                         f"{1e3 * f['min_node_distance_m']:.2f} mm off; f_max: "
                         f"{', '.join(b['at_f_max']) or '-'}; short: "
                         f"{', '.join(b['short_segments']) or '-'}")
    return "\n".join(lines)


def cmd_fit_audit(args) -> int:
    try:
        report = audit_failures(args.cost, args.fits, args.jobs, not args.no_progress,
                                args.scheduler)
    except VocalTractError as exc:
        return _refuse(exc)
    return emit_report(report, args, lambda path: plot_audit(report, args.fits, path),
                       _format_audit)


def register(sub) -> None:
    """Add ``fit-audit`` to the ``vocaltract`` CLI."""
    p = sub.add_parser("fit-audit",
                       help="search the unsuccessful frames of the corpus fits for a "
                            "configuration that meets their observation")
    p.add_argument("--cost", choices=COSTS, default="cocontraction")
    p.add_argument("--fits", help="fits file (default data/fits/corpus_{cost}.npz)")
    add_report_arguments(p, "the nearest node distance per frame")
    p.set_defaults(func=cmd_fit_audit)
