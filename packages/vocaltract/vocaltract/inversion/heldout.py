"""Held-out check of the inversion (issue 4): do frames the fitter has never seen fit as
well as the corpus frames?

``vocaltract fit-heldout`` (:func:`run_heldout`) draws ``n`` random Maeda parameter vectors
(:func:`vocaltract.inversion.corpus.heldout_parameters`, ``distribution`` "gaussian" by default:
Maeda's own distribution, standard normal per parameter, independent, truncated at
:data:`vocaltract.inversion.corpus.CLIP_LIMIT_SD` like the corpus) with a jaw protrusion of the
corpus' SD (normal, :data:`vocaltract.inversion.corpus.PROTRUSION_SD_M`, truncated at 3 SD), turns
each
into an observation through Maeda's model (contour, MN with the protrusion, larynx height),
and draws ``n`` frames of the default corpus without replacement, from the same seed. Every
frame of both samples is fitted **cold** (from rest, :meth:`vocaltract.inversion.fit.Fitter.fit`
with
its nearest-point restart) by the same fitter: a held-out frame has no neighbour to start
from, and the corpus frames are fitted the same way so that the two samples differ only in
where their frames come from.

Reported per sample: successes with a Wilson 95 % interval, contour RMS and maximum
distance (median, 95th percentile, max; successful fits, m), the largest relative
equilibrium residual and the solve time; and Fisher's exact test (two-sided) of equal
success probabilities and Mann-Whitney U tests (two-sided) of equal contour RMS and
maximum-distance distributions. ``--out`` writes the report with every frame's result (JSON),
``--plot`` the distributions of both samples (PNG).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from vocaltract.errors import ConfigError

#: Default sample size per sample (frames).
DEFAULT_N = 40
#: Default seed of the draws.
DEFAULT_SEED = 2026
#: Truncation of the held-out jaw protrusion (multiples of its SD).
PROTRUSION_LIMIT_SD = 3.0


def draw_samples(n: int = DEFAULT_N, seed: int = DEFAULT_SEED,
                 distribution: str = "gaussian") -> tuple[list[dict], list[int]]:
    """The held-out frames (``n`` dicts ``{"parameters": (5,) SD, "protrusion_m"}``) and
    ``n`` distinct corpus frame indices, from one generator seeded with ``seed``."""
    from vocaltract.inversion.corpus import (CLIP_LIMIT_SD, PROTRUSION_SD_M, default_corpus,
                                             heldout_parameters)

    if n < 1:
        raise ConfigError(f"fit-heldout: n must be >= 1, got {n}")
    rng = np.random.default_rng(seed)
    try:
        params = heldout_parameters(n, distribution=distribution, limit=CLIP_LIMIT_SD, rng=rng)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc
    prot = rng.standard_normal(n)
    while np.any(np.abs(prot) > PROTRUSION_LIMIT_SD):
        bad = np.abs(prot) > PROTRUSION_LIMIT_SD
        prot[bad] = rng.standard_normal(int(bad.sum()))
    n_corpus = default_corpus().n_frames
    if n > n_corpus:
        raise ConfigError(f"fit-heldout: n = {n} exceeds the corpus' {n_corpus} frames")
    frames = sorted(int(i) for i in rng.choice(n_corpus, size=n, replace=False))
    held = [{"parameters": p.tolist(), "protrusion_m": float(PROTRUSION_SD_M * x)}
            for p, x in zip(params, prot)]
    return held, frames


def _observation(task, w: dict):
    from vocaltract.physics import maeda
    from vocaltract.inversion.corpus import CorpusFrame
    from vocaltract.inversion.observation import Observation

    kind, key, held = task
    if kind == "corpus":
        frame = w["corpus"].frame(key, w["table"])
    else:
        p = np.asarray(held["parameters"], float)
        frame = CorpusFrame(index=-1, time=float("nan"), sentence=-1, parameters=p,
                            protrusion=held["protrusion_m"],
                            maeda=maeda.frame_from_parameters(*p, table=w["table"]))
    return Observation.from_corpus_frame(frame)


def _fit_task(task) -> dict:
    """Cold fit of one frame of either sample with the ``cost`` fitter; the row of the
    report."""
    from vocaltract.inversion.fit_corpus import worker_state

    cost, (kind, key, held) = task
    w = worker_state(cost)
    row = {"sample": kind, "key": key if kind == "corpus" else held}
    t0 = time.perf_counter()
    try:
        r = w["fitter"].fit(_observation((kind, key, held), w))
    except Exception as exc:               # noqa: BLE001 -- recorded as a failed row
        row.update(success=False, status="failed",
                   message=f"{type(exc).__name__}: {exc}"[:300], time_s=time.perf_counter() - t0)
        return row
    row.update(success=bool(r.success), status=r.status, message=r.message,
               time_s=time.perf_counter() - t0, node_distance_max=float(r.node_distance_max),
               contour_rms_m=float(r.contour_rms_m),
               max_contour_dist_m=float(r.max_contour_dist_m),
               relative_residual=float(r.relative_residual))
    return row


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (95 % for the default z)."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(centre - half), float(centre + half)


def _summary(rows: list[dict]) -> dict:
    from vocaltract.inversion.fit_corpus import distribution_stats

    ok = [r for r in rows if r["success"]]

    def stats(key):
        return distribution_stats([r[key] for r in ok])
    lo, hi = wilson_interval(len(ok), len(rows))
    t = np.array([r["time_s"] for r in rows])
    status = [r.get("status", "") for r in rows]
    return {"frames": len(rows), "success": len(ok), "success_rate": len(ok) / len(rows),
            "success_rate_95ci": [lo, hi], "status": {v: status.count(v) for v in set(status)},
            "node_distance_max_m": stats("node_distance_max"),
            "contour_rms_m": stats("contour_rms_m"),
            "max_contour_dist_m": stats("max_contour_dist_m"),
            "relative_residual_max": max((r["relative_residual"] for r in ok), default=None),
            "solve_time_s": {"median": float(np.median(t)), "max": float(t.max())}}


def _mann_whitney(by: dict, key: str, test) -> float | None:
    """Two-sided Mann-Whitney U p-value of ``key`` between the samples' successful fits."""
    x, y = ([r[key] for r in by[s] if r["success"]] for s in ("heldout", "corpus"))
    return float(test(x, y, alternative="two-sided").pvalue) if x and y else None


def run_heldout(n: int = DEFAULT_N, seed: int = DEFAULT_SEED, cost: str = "cocontraction",
                distribution: str = "gaussian", jobs: int | None = None,
                progress: bool = True, scheduler: str | None = None) -> dict:
    """Fit both samples (see the module docstring) on ``jobs`` local Dask workers or the
    cluster of ``scheduler`` (:mod:`vocaltract.cluster`); returns the report."""
    from scipy.stats import fisher_exact, mannwhitneyu

    from vocaltract.cluster import run_tasks, worker_count
    from vocaltract.inversion.fit import COSTS
    from vocaltract.inversion.provenance import config_hash, git_commit, utc_now

    if cost not in COSTS:
        raise ConfigError(f"unknown cost {cost!r}; expected one of {COSTS}")
    commit = git_commit()                   # of the code that runs, before any edits
    held, frames = draw_samples(n, seed, distribution)
    tasks = [("heldout", i, h) for i, h in enumerate(held)] + \
            [("corpus", i, None) for i in frames]
    t0 = time.monotonic()
    rows = run_tasks(_fit_task, [(cost, t) for t in tasks], jobs=jobs, scheduler=scheduler,
                     desc=f"fit-heldout ({cost})", unit="frame", progress=progress)
    by = {s: [r for r in rows if r["sample"] == s] for s in ("heldout", "corpus")}
    summary = {s: _summary(v) for s, v in by.items()}
    table = [[summary[s]["success"], summary[s]["frames"] - summary[s]["success"]]
             for s in ("heldout", "corpus")]
    return {"cost": cost, "n": n, "seed": seed, "distribution": distribution,
            "start": "cold (rest), nearest-point restart included, both samples",
            "heldout": summary["heldout"], "corpus": summary["corpus"],
            "fisher_exact_p": float(fisher_exact(table)[1]),
            "mann_whitney_p": {key: _mann_whitney(by, key, mannwhitneyu)
                               for key in ("contour_rms_m", "max_contour_dist_m")},
            "wall_time_s": time.monotonic() - t0,
            "jobs": scheduler or worker_count(jobs, len(tasks)), "date": utc_now(),
            "git_commit": commit, "config_sha256": config_hash(), "per_frame": rows}


def plot_heldout(report: dict, path: str | Path) -> Path:
    """Empirical distributions (successful fits) of contour RMS and maximum distance of
    both samples, success rates in the legend."""
    from vocaltract.figures import plt, save_figure

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for ax, key, label in zip(axes, ("contour_rms_m", "max_contour_dist_m"),
                              ("contour RMS (mm)", "max contour distance (mm)")):
        for sample, colour in (("heldout", "tab:red"), ("corpus", "tab:blue")):
            x = np.sort([1e3 * r[key] for r in report["per_frame"]
                         if r["sample"] == sample and r["success"]])
            s = report[sample]
            ax.step(np.r_[x[:1], x], np.arange(x.size + 1) / s["frames"], where="post",
                    color=colour, label=f"{sample}: {s['success']}/{s['frames']} fit")
        ax.set_ylim(0.0, 1.0)
        ax.set_xlabel(label)
        ax.set_ylabel("fraction of the sample")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower right", fontsize=8)
    fig.suptitle(f"fit-heldout ({report['cost']} cost, cold fits, seed {report['seed']}; "
                 f"Fisher p = {report['fisher_exact_p']:.2f})", fontsize=10)
    return save_figure(fig, path)


def _format(r: dict) -> str:
    def mm(d):
        return "n/a" if d is None else f"{1e3 * d['median']:.2f} / {1e3 * d['p95']:.2f} / " \
                                       f"{1e3 * d['max']:.2f} mm"
    lines = [f"fit-heldout ({r['cost']} cost, {r['n']} + {r['n']} frames, seed {r['seed']}, "
             f"{r['distribution']}; {r['start']})",
             f"{'':34s}{'held out':>26s}{'corpus':>26s}"]
    h, c = r["heldout"], r["corpus"]
    for name, f in (("success (95 % CI)", lambda s: f"{s['success']}/{s['frames']} "
                     f"({100 * s['success_rate_95ci'][0]:.0f}-"
                     f"{100 * s['success_rate_95ci'][1]:.0f} %)"),
                    ("contour RMS med / p95 / max", lambda s: mm(s["contour_rms_m"])),
                    ("max distance med / p95 / max", lambda s: mm(s["max_contour_dist_m"])),
                    ("solve time median", lambda s: f"{s['solve_time_s']['median']:.2f} s")):
        lines.append(f"  {name:32s}{f(h):>26s}{f(c):>26s}")
    lines.append(f"  equal success rates: Fisher's exact p = {r['fisher_exact_p']:.3f}")
    mw = r["mann_whitney_p"]
    if mw["contour_rms_m"] is not None:
        lines.append(f"  equal distributions (Mann-Whitney U, successful fits): contour RMS "
                     f"p = {mw['contour_rms_m']:.3f}, max distance p = "
                     f"{mw['max_contour_dist_m']:.3f}")
    return "\n".join(lines)


def cmd_fit_heldout(args) -> int:
    from vocaltract.errors import VocalTractError
    from vocaltract.inversion.fit_corpus import _refuse, emit_report

    try:
        report = run_heldout(args.n, args.seed, args.cost, args.distribution, args.jobs,
                             not args.no_progress, args.scheduler)
    except VocalTractError as exc:
        return _refuse(exc)
    return emit_report(report, args, lambda path: plot_heldout(report, path), _format)


def register(sub) -> None:
    """Add ``fit-heldout`` to the ``vocaltract`` CLI."""
    from vocaltract.inversion.fit import COSTS
    from vocaltract.inversion.fit_corpus import add_report_arguments

    p = sub.add_parser("fit-heldout", help="cold fits of random held-out Maeda frames "
                                           "against as many corpus frames")
    p.add_argument("--n", type=int, default=DEFAULT_N, help="frames per sample")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED)
    p.add_argument("--cost", choices=COSTS, default="cocontraction")
    p.add_argument("--distribution", choices=("gaussian", "uniform"), default="gaussian",
                   help="of the held-out Maeda parameters (SD units, within +-3)")
    add_report_arguments(p, "both samples' distributions")
    p.set_defaults(func=cmd_fit_heldout)
