"""``vocaltract fit-frame`` and the ``bench fit`` benchmark (issues 4 and 16).

``vocaltract fit-frame FRAME.json [--json]`` fits one frame given as a JSON object:
``{"contour": [[x, y], ...] (m, model frame, back to front), "incisor": [x, y] | null,
"larynx_height": y | null, "jaw": {"protrusion": m, "rotation": rad} | null,
"hyoid": {"x": m, "y": m, "angle": rad} | null, "cost": "cocontraction" | "force"}``
and prints ``{"success", "status", "message", "node_distance_max", "contour_rms_m",
"max_contour_dist_m", "equilibrium_residual_n", "cost", "solve_time_s", "lambda": {fibre:
m}, "state": {...}}`` (plus diagnostics, see
:meth:`vocaltract.inversion.observation.FitResult.to_dict`). Exit status 0 on success, 1
when the fit does not meet the criterion (status ``approximate`` or ``failed``: the answer
is still printed), 2 on malformed input.

``bench fit`` (:func:`run_fit_bench`): ``frames`` consecutive corpus frames from ``start``
(default: the 50 frames 100..149 of the default corpus, inside sentence speech), each fitted
cold (from rest) and warm (from the previous frame's fit), by every solver variant of
``benchmark.solvers`` in ``config/fit.yaml`` (and the production variant ``solver.default``
if the list leaves it out), in one run on the same frames; then the production solver warm
over a whole sentence. A variant that raises is reported as failed (``{"failed":
message}``) and the benchmark goes on with the others. Reported per variant: wall and CPU
time per frame (median, 90th percentile), iterations, success by the paper's criterion
(:meth:`vocaltract.inversion.fit.Fitter.assess`, the same for all), status counts, the cost
against the production solver's on the frames both fitted and every ratio of time to the
production solver's; for the production solver the share of the time spent in the model's
functions (casadi's per-function timers) and in the solver itself. At the top level of the
result: ``warm`` and ``cold`` (``median_s``, ``p90_s``: the production variant's wall time
per frame over the window) and ``success_rate`` (its warm fits'). Baselines of the model
functions timed in the same run: one evaluation of the static forces ``F(Q, a)`` (eq. A7),
of the fitter's ``dF/dQ`` and of a full forward-difference ``dF/dQ``.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

BENCH_START = 100
BENCH_FRAMES = 50
#: The corpus sentence of the whole-sentence warm run (frames 263..315 of the default corpus).
BENCH_SENTENCE = 5
#: Frame period of a live 50 Hz stream (s): the budget of one warm fit.
LIVE_PERIOD_S = 0.02


def _print_json(obj) -> None:
    json.dump(obj, sys.stdout)
    sys.stdout.write("\n")


def cmd_fit_frame(args) -> int:
    from vocaltract.inversion.fit import Fitter
    from vocaltract.inversion.observation import FitInputError, Observation
    from vocaltract.physics.model import Model

    def fail(message: str) -> int:
        if args.json:
            _print_json({"success": False, "status": "malformed", "message": message})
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
        print(f"{result.status}: {result.message}")
        print(f"largest node distance {1e3 * result.node_distance_max:.3f} mm; "
              f"contour RMS {1e3 * result.contour_rms_m:.3f} mm, max "
              f"{1e3 * result.max_contour_dist_m:.3f} mm; equilibrium residual "
              f"{result.equilibrium_residual_n:.2e} N (relative {result.relative_residual:.1e});"
              f" {result.cost_name} cost {result.cost:.4g}; {result.iterations} iterations, "
              f"{1e3 * result.solve_time_s:.1f} ms")
        for name, value in out["state"]["bones"].items():
            print(f"  {name:14s} {value:+.5f}")
        for name, lam in out["lambda"].items():
            print(f"  lambda {name:5s} {1e3 * lam:7.2f} mm   force {out['force_n'][name]:8.3f} N")
    return 0 if result.success else 1


def _timed_fits(fitter, obs: list, warm: bool) -> dict:
    """Fit ``obs`` in order, each from rest or (``warm``) from the previous successful
    result (by the fitter's own judgement, with its own solver state); wall and CPU
    seconds, results."""
    wall, cpu, results = [], [], []
    prev = None
    for o in obs:
        t0, c0 = time.perf_counter(), time.process_time()
        r = fitter.fit(o, warm=prev if warm else None)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        prev = r if r.success else prev       # the fitter's own result and success: its
        results.append(r)                     # warm start as in use
    return {"wall": np.array(wall), "cpu": np.array(cpu), "results": results}


def _stats(x) -> dict:
    x = np.asarray(x, float)
    return {"median": float(np.median(x)), "p90": float(np.percentile(x, 90)),
            "max": float(np.max(x))}


def _summary(runs: dict) -> dict:
    out = {}
    for kind, run in runs.items():
        res = run["results"]
        statuses = [r.status for r in res]
        out[kind] = {"wall_s": _stats(run["wall"]), "cpu_s": _stats(run["cpu"]),
                     "iterations": _stats([r.iterations for r in res]),
                     "success_rate": float(np.mean([r.success for r in res])),
                     "status": {v: statuses.count(v) for v in sorted(set(statuses))},
                     "node_distance_max_m": _stats([r.node_distance_max for r in res]),
                     "contour_rms_m": _stats([r.contour_rms_m for r in res])}
    return out


def run_fit_bench(frames: int = BENCH_FRAMES, start: int = BENCH_START,
                  cost: str = "cocontraction", sentence: int = BENCH_SENTENCE,
                  solvers: list | None = None, log=sys.stderr,
                  sentence_frames: int | None = None) -> dict:
    """Time cold and warm fits of ``frames`` consecutive corpus frames from ``start`` by
    each solver variant, then the production solver warm over corpus sentence ``sentence``
    (its first ``sentence_frames``; default all) (module docstring)."""
    from vocaltract.inversion.corpus import default_corpus
    from vocaltract.inversion.fit import Fitter
    from vocaltract.inversion.fit_parameters import load_fit_parameters
    from vocaltract.inversion.observation import Observation
    from vocaltract.physics.model import Model

    model = Model.from_config()
    params = load_fit_parameters()
    names = list(solvers or params["benchmark"]["solvers"])
    production = params["solver"]["default"]
    if production not in names:
        names.insert(0, production)
    corpus = default_corpus()
    window = list(range(start, start + frames))
    obs = [Observation.from_corpus_frame(corpus.frame(i)) for i in window]
    judge = Fitter(model, cost=cost)
    judge.fit(obs[0])                                   # compiles the model functions
    kernels = _time_force_kernels(judge, judge.fit(obs[0]))
    out = {"frames": f"default corpus frames {start}..{start + frames - 1} (consecutive, "
                     "50 Hz)", "n_frames": frames, "cost": cost, "production": production,
           "kernels": kernels, "solvers": {}}
    fits = {}
    for name in names:
        print(f"[bench fit] {name}: cold and warm over {frames} frames", file=log)
        try:
            fitter = Fitter(model, cost=cost, solver=name)
            fitter.fit(obs[0])                          # builds the solver
            runs = {kind: _timed_fits(fitter, obs, kind == "warm")
                    for kind in ("cold", "warm")}
            out["solvers"][name] = _summary(runs)
            if name == production:
                out["solvers"][name]["profile"] = _profile(fitter, obs)
        except Exception as exc:                        # reported; the others still run
            out["solvers"][name] = {"failed": f"{type(exc).__name__}: {exc}"}
            print(f"[bench fit] {name} failed: {out['solvers'][name]['failed']}", file=log)
            continue
        fits[name] = runs
    ref = fits.get(production)
    for name, runs in fits.items():
        if ref is None:
            break
        entry = out["solvers"][name]
        mine, theirs = runs["warm"]["results"], ref["warm"]["results"]
        both = [i for i in range(frames) if mine[i].success and theirs[i].success]
        entry["warm_cost_over_production"] = \
            _stats([mine[i].cost / theirs[i].cost for i in both]) if both else None
        for kind in ("cold", "warm"):
            for clock in ("wall", "cpu"):
                entry[kind][f"{clock}_median_over_production"] = \
                    entry[kind][f"{clock}_s"]["median"] / \
                    out["solvers"][production][kind][f"{clock}_s"]["median"]
    for kind in ("warm", "cold"):
        wall = None if ref is None else out["solvers"][production][kind]["wall_s"]
        out[kind] = None if wall is None else {"median_s": wall["median"],
                                               "p90_s": wall["p90"]}
    out["success_rate"] = 0.0 if ref is None else \
        out["solvers"][production]["warm"]["success_rate"]
    idx = [int(i) for i in np.flatnonzero(corpus.sentence == sentence)][:sentence_frames]
    print(f"[bench fit] {production}: warm over sentence {sentence} ({len(idx)} frames)",
          file=log)
    sobs = [Observation.from_corpus_frame(corpus.frame(i)) for i in idx]
    run = _timed_fits(Fitter(model, cost=cost), sobs, True)
    out["sentence"] = {"sentence": sentence, "frames": f"{idx[0]}..{idx[-1]}",
                       **_summary({"warm": run})["warm"]}
    if ref is not None:
        w = out["warm"]["median_s"]
        out["warm_median_over_live_period"] = w / LIVE_PERIOD_S
        out["warm_median_in_force_evaluations"] = w / kernels["force_s"]
    out["failures"] = [] if ref is None else [
        {"frame": window[i], "status": r.status, "message": r.message}
        for i, r in enumerate(ref["warm"]["results"]) if not r.success]
    return out


def _profile(fitter, obs: list) -> dict:
    """Where the production solver's warm time goes over ``obs``: casadi's timers of the
    model functions (objective, constraints, their derivatives, the Hessian) against the
    whole solve, per iteration."""
    for s in fitter._solvers.values():
        s.reset_totals()
    prev = None
    t0 = time.perf_counter()
    for o in obs:
        prev = fitter.fit(o, warm=prev)
    wall = time.perf_counter() - t0
    tot = {}
    for s in fitter._solvers.values():
        for key, v in s.totals.items():
            tot[key] = tot.get(key, 0.0) + v
    it = max(tot.pop("iterations", 0.0), 1.0)
    solve = tot.pop("t_wall_total", 0.0)
    funcs = {k[len("t_wall_"):]: v for k, v in tot.items() if k.startswith("t_wall_nlp")}
    f_sum = sum(funcs.values())
    return {"frames": len(obs), "iterations": it, "wall_s": wall, "solve_s": solve,
            "functions_s": funcs, "per_iteration_ms": {
                "total": 1e3 * solve / it, "model_functions": 1e3 * f_sum / it,
                "solver_and_casadi": 1e3 * (solve - f_sum) / it},
            "outside_solver_s": wall - solve}


def _time_force_kernels(fitter, fit, repeats: int = 200) -> dict:
    """Median times (s) of ``F(Q, a)``, of the fitter's ``dF/dQ`` and of a full
    forward-difference ``dF/dQ`` at a fitted configuration."""
    from vocaltract.inversion.equilibrium import equilibrium, equilibrium_and_jacobian

    k = fitter.model.kernel
    q, a = fit.q, fit.force
    steps = fitter.fd_steps

    def full_differences():
        base = equilibrium(k, q, a)
        for c in range(k.ndof):
            qq = q.copy()
            qq[c] += steps[c]
            _ = (equilibrium(k, qq, a) - base) / steps[c]

    def median_time(fn, n):
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        return float(np.median(times))
    force = median_time(lambda: equilibrium(k, q, a), repeats)
    jac = median_time(lambda: equilibrium_and_jacobian(k, q, a, steps), repeats)
    full = median_time(full_differences, max(repeats // 10, 5))
    return {"force_s": force, "jacobian_s": jac, "full_difference_jacobian_s": full,
            "full_difference_over_jacobian": full / jac}


def print_fit_bench(result: dict) -> None:
    print(f"bench fit: {result['frames']}, cost {result['cost']}; production solver "
          f"{result['production']}")
    print(f"  {'solver':14s} {'start':5s} {'wall median':>11s} {'p90':>9s} {'cpu median':>10s}"
          f" {'x prod.':>10s} {'iter':>5s} {'success':>8s}  status")
    for name, s in result["solvers"].items():
        if "failed" in s:
            print(f"  {name:14s} failed: {s['failed']}")
            continue
        for kind in ("cold", "warm"):
            k = s[kind]
            ratio = k.get("wall_median_over_production")
            print(f"  {name:14s} {kind:5s} {1e3 * k['wall_s']['median']:9.1f}ms "
                  f"{1e3 * k['wall_s']['p90']:7.1f}ms {1e3 * k['cpu_s']['median']:8.1f}ms "
                  f"{'' if ratio is None else f'{ratio:10.3f}':>10s} "
                  f"{k['iterations']['median']:5.0f} {100 * k['success_rate']:7.1f}%  "
                  f"{k['status']}")
        c = s.get("warm_cost_over_production")
        if c:
            print(f"  {'':14s} warm cost / production's: median {c['median']:.4f}, max "
                  f"{c['max']:.4f}")
    st = result["sentence"]
    print(f"  sentence {st['sentence']} (frames {st['frames']}), {result['production']} warm: "
          f"median {1e3 * st['wall_s']['median']:.1f} ms, p90 {1e3 * st['wall_s']['p90']:.1f} "
          f"ms (cpu median {1e3 * st['cpu_s']['median']:.1f} ms); success "
          f"{100 * st['success_rate']:.1f} %; {st['status']}")
    p = result["solvers"][result["production"]].get("profile")
    if p:
        pi = p["per_iteration_ms"]
        print(f"  profile ({result['production']}, warm, {p['frames']} frames, "
              f"{p['iterations']:.0f} iterations): {pi['total']:.2f} ms per iteration = "
              f"{pi['model_functions']:.2f} ms model functions + {pi['solver_and_casadi']:.2f} "
              f"ms IPOPT and casadi; {p['outside_solver_s']:.3f} s outside the solver "
              "(checks, assessment)")
        print("    functions: " + ", ".join(f"{k} {1e3 * v:.1f} ms"
                                          for k, v in p["functions_s"].items()))
    b = result["kernels"]
    print(f"  model functions (same run): F(Q, a) {1e6 * b['force_s']:.1f} us; dF/dQ "
          f"{1e3 * b['jacobian_s']:.3f} ms, full forward differences "
          f"{1e3 * b['full_difference_jacobian_s']:.3f} ms (x"
          f"{b['full_difference_over_jacobian']:.1f})")
    if result["warm"] is not None:
        print(f"  {result['production']} warm median = "
              f"{result['warm_median_in_force_evaluations']:.0f} evaluations of F, "
              f"{result['warm_median_over_live_period']:.2f} x the 20 ms of a 50 Hz frame")
    for f in result["failures"]:
        print(f"  frame {f['frame']}: {f['status']}: {f['message']}")


def register(subparsers) -> None:
    p = subparsers.add_parser("fit-frame", help="fit lambdas and configuration to one frame")
    p.add_argument("frame", metavar="FRAME.json", help="observed frame (see module doc)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.set_defaults(func=cmd_fit_frame)
