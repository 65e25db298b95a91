"""``vocaltract fit-frame`` and the ``bench fit`` benchmark (issue 4, items 3 and 5).

``vocaltract fit-frame FRAME.json [--json]`` fits one frame given as a JSON object:
``{"contour": [[x, y], ...] (m, model frame, back to front), "incisor": [x, y] | null,
"larynx_height": y | null, "jaw": {"protrusion": m, "rotation": rad} | null,
"hyoid": {"x": m, "y": m, "angle": rad} | null, "cost": "cocontraction" | "force"}``
and prints ``{"success", "message", "contour_rms_m", "max_contour_dist_m",
"equilibrium_residual_n", "cost", "solve_time_s", "lambda": {fibre: m}, "state": {...}}``
(plus diagnostics, see :meth:`vocaltract.fit.FitResult.to_dict`). Exit status 0 on success,
1 on a failed optimisation, 2 on malformed input.

``bench fit`` (:func:`run_fit_bench`): ``frames`` consecutive corpus frames from
``start`` (default: the 50 frames 100..149 of the default corpus, inside sentence speech),
each fitted cold (from rest) and warm (from the previous frame's fit); reports per-frame
time median and 90th percentile for both, success rate and contour RMS/max. Baselines timed
in the same run, at the first frame's fit: one evaluation of the static forces ``F(Q, a)``
(eq. A7) and of the fitter's ``dF/dQ``, against a full forward-difference ``dF/dQ`` (ndof + 1
evaluations of ``F``); the warm median is also given in force evaluations and against the
20 ms that a live 50 Hz stream allows.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

BENCH_START = 100
BENCH_FRAMES = 50
#: Frame period of a live 50 Hz stream (s): the budget of one warm fit.
LIVE_PERIOD_S = 0.02


def _print_json(obj) -> None:
    json.dump(obj, sys.stdout)
    sys.stdout.write("\n")


def cmd_fit_frame(args) -> int:
    from .fit import FitInputError, Fitter, Observation
    from .model import Model

    def fail(message: str) -> int:
        if args.json:
            _print_json({"success": False, "message": message})
        else:
            print(f"fit-frame: {message}", file=sys.stderr)
        return 2

    try:
        with open(args.frame) as fh:
            frame = json.load(fh)
    except (OSError, json.JSONDecodeError) as exc:
        return fail(f"cannot read {args.frame}: {exc}")
    model = Model.from_config()
    try:
        obs = Observation.from_dict(frame)
        cost = frame.get("cost") or "cocontraction"
        result = Fitter(model, cost=cost).fit(obs)
    except FitInputError as exc:
        return fail(str(exc))
    out = result.to_dict(model)
    if args.json:
        _print_json(out)
    else:
        status = "ok" if result.success else "FAILED"
        print(f"{status}: {result.message}")
        print(f"contour RMS {1e3 * result.contour_rms_m:.3f} mm, max "
              f"{1e3 * result.max_contour_dist_m:.3f} mm; equilibrium residual "
              f"{result.equilibrium_residual_n:.2e} N (relative {result.relative_residual:.1e});"
              f" {result.cost_name} cost {result.cost:.4g}; {result.iterations} iterations, "
              f"{1e3 * result.solve_time_s:.1f} ms")
        for name, value in out["state"]["bones"].items():
            print(f"  {name:14s} {value:+.5f}")
        for name, lam in out["lambda"].items():
            print(f"  lambda {name:5s} {1e3 * lam:7.2f} mm   force {out['force_n'][name]:8.3f} N")
    return 0 if result.success else 1


def run_fit_bench(frames: int = BENCH_FRAMES, start: int = BENCH_START,
                  cost: str = "cocontraction", log=sys.stderr) -> dict:
    """Time cold and warm fits of ``frames`` consecutive corpus frames from ``start``."""
    from tqdm import tqdm

    from .corpus import default_corpus
    from .fit import Fitter, Observation
    from .model import Model

    model = Model.from_config()
    fitter = Fitter(model, cost=cost)
    corpus = default_corpus()
    obs = [Observation.from_corpus_frame(corpus.frame(i))
           for i in range(start, start + frames)]
    baseline = _time_force_kernels(fitter, fitter.fit(obs[0]))   # also compiles
    cold, warm_t, results = [], [], []
    prev = None
    for o in tqdm(obs, desc="bench fit", file=log):
        t0 = time.perf_counter()
        fitter.fit(o)
        cold.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        r = fitter.fit(o, warm=prev)
        warm_t.append(time.perf_counter() - t0)
        results.append(r)
        prev = r
    ok = [r for r in results if r.success]
    rms = np.array([r.contour_rms_m for r in ok])
    mx = np.array([r.max_contour_dist_m for r in ok])

    def stats(x):
        return {"median_s": float(np.median(x)), "p90_s": float(np.percentile(x, 90))}
    return {
        "frames": f"default corpus frames {start}..{start + frames - 1} (consecutive, 50 Hz)",
        "n_frames": frames, "cost": cost, "cold": stats(cold), "warm": stats(warm_t),
        "success_rate": len(ok) / frames,
        "contour_rms_m": {"median": float(np.median(rms)) if ok else None,
                          "max": float(np.max(rms)) if ok else None},
        "max_contour_dist_m": {"median": float(np.median(mx)) if ok else None,
                               "max": float(np.max(mx)) if ok else None},
        "relative_residual_max": float(max(r.relative_residual for r in results)),
        "baseline": baseline,
        "warm_median_in_force_evaluations": float(np.median(warm_t)) / baseline["force_s"],
        "warm_median_over_live_period": float(np.median(warm_t)) / LIVE_PERIOD_S,
        "failures": [{"frame": start + i, "message": r.message}
                     for i, r in enumerate(results) if not r.success],
    }


def _time_force_kernels(fitter, fit, repeats: int = 200) -> dict:
    """Median times (s) of ``F(Q, a)``, of the fitter's ``dF/dQ`` and of a full
    forward-difference ``dF/dQ`` at a fitted configuration."""
    from .fit import _equilibrium, _equilibrium_and_jacobian

    k = fitter.model.kernel
    q, a = fit.q, fit.force
    steps = fitter.fd_steps

    def full_differences():
        base = _equilibrium(k, q, a)
        for c in range(k.ndof):
            qq = q.copy()
            qq[c] += steps[c]
            _ = (_equilibrium(k, qq, a) - base) / steps[c]

    def median_time(fn, n):
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        return float(np.median(times))
    force = median_time(lambda: _equilibrium(k, q, a), repeats)
    jac = median_time(lambda: _equilibrium_and_jacobian(k, q, a, steps), repeats)
    full = median_time(full_differences, max(repeats // 10, 5))
    return {"force_s": force, "jacobian_s": jac, "full_difference_jacobian_s": full,
            "full_difference_over_jacobian": full / jac}


def print_fit_bench(result: dict) -> None:
    print(f"bench fit: {result['frames']}, cost {result['cost']}")
    for kind in ("cold", "warm"):
        s = result[kind]
        print(f"  {kind:4s} start: median {1e3 * s['median_s']:.1f} ms, p90 "
              f"{1e3 * s['p90_s']:.1f} ms per frame")
    print(f"  success {100 * result['success_rate']:.1f} %; contour RMS median "
          f"{_mm(result['contour_rms_m']['median'])}, max {_mm(result['contour_rms_m']['max'])}"
          f"; max distance median {_mm(result['max_contour_dist_m']['median'])}, max "
          f"{_mm(result['max_contour_dist_m']['max'])}; largest relative residual "
          f"{result['relative_residual_max']:.1e}")
    b = result["baseline"]
    print(f"  baseline (same run): F(Q, a) {1e6 * b['force_s']:.1f} us; dF/dQ "
          f"{1e3 * b['jacobian_s']:.3f} ms, full forward differences "
          f"{1e3 * b['full_difference_jacobian_s']:.3f} ms (x"
          f"{b['full_difference_over_jacobian']:.1f}); warm median = "
          f"{result['warm_median_in_force_evaluations']:.0f} evaluations of F, "
          f"{result['warm_median_over_live_period']:.2f} x the 20 ms of a 50 Hz frame")
    for f in result["failures"]:
        print(f"  frame {f['frame']}: {f['message']}")


def _mm(value) -> str:
    return "n/a" if value is None else f"{1e3 * value:.3f} mm"


def register(subparsers) -> None:
    p = subparsers.add_parser("fit-frame", help="fit lambdas and configuration to one frame")
    p.add_argument("frame", metavar="FRAME.json", help="observed frame (see module doc)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.set_defaults(func=cmd_fit_frame)
