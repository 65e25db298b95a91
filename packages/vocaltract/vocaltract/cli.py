"""The ``vocaltract`` command line: geometry, simulate, bench, acoustics, ...

With ``--json`` a command prints exactly one JSON object on stdout; progress and logs go
to stderr.
"""

from __future__ import annotations

import os

# The model is single-threaded by design (one core per simulation); keep BLAS from
# spreading its small matrix-vector products over threads. Must precede numpy's import.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import importlib  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402


def _print_json(obj) -> None:
    json.dump(obj, sys.stdout)
    sys.stdout.write("\n")


def cmd_geometry(args) -> int:
    from vocaltract.physics.geometry import load_geometry
    from vocaltract.io.plotting import geometry_summary, plot_geometry

    geometry = load_geometry(args.rows, args.cols)
    if args.plot:
        plot_geometry(geometry, args.plot)
        print(f"wrote {args.plot}", file=sys.stderr)
    summary = geometry_summary(geometry)
    if args.json:
        _print_json(summary)
    elif not args.plot:
        print(f"mesh {summary['rows']} x {summary['cols']}, tongue mass "
              f"{summary['tongue_mass']:.4f} kg, {len(summary['fibres'])} fibres")
        for name, xy in summary["landmarks"].items():
            print(f"  {name}: ({1e2 * xy[0]:+.2f}, {1e2 * xy[1]:+.2f}) cm")
        for fibre in summary["fibres"]:
            print(f"  {fibre['name']:5s} {fibre['muscle']:3s} rest length "
                  f"{1e3 * fibre['rest_length']:6.1f} mm")
    return 0


def _lambda_input(model, spec: str):
    """Parse ``--lambda``: 'rest-OFFSET_MM' or a .npy file (steps, n_fibres) of metres."""
    if spec.endswith(".npy"):
        return np.load(spec)
    if spec.startswith("rest"):
        offset = float(spec[4:] or 0.0) * 1e-3
        lam = model.rest_lengths() + offset
        return lambda t: lam
    raise SystemExit(f"--lambda: expected 'rest-2' (rest lengths minus 2 mm) or a .npy "
                     f"file, got {spec!r}")


def cmd_simulate(args) -> int:
    from vocaltract.physics.model import Model
    from vocaltract.io.plotting import plot_landmarks

    model = Model.from_config(args.rows, args.cols)
    if args.cyclic:
        from vocaltract.analysis.bench import cyclic_input
        lam = cyclic_input(model)
    else:
        lam = _lambda_input(model, args.lambda_spec)
    traj = model.simulate(lam, args.duration, record_every=args.record_every)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    np.savez(out / "trajectory.npz", t=traj.t, y=traj.y, nodes=traj.nodes,
             **{f"landmark_{k}": v for k, v in traj.landmarks.items()},
             fibre_names=np.array(model.fibre_names))
    plot_landmarks(traj.t, traj.landmarks, out / "landmarks.png")
    result = {"duration_s": args.duration, "steps": int(round(args.duration / model.dt)),
              "arrays": str(out / "trajectory.npz"), "plot": str(out / "landmarks.png"),
              "final_landmarks_m": {k: v[-1].tolist() for k, v in traj.landmarks.items()}}
    if args.json:
        _print_json(result)
    else:
        for k, v in result.items():
            print(f"{k}: {v}")
    return 0


def cmd_bench(args) -> int:
    if args.what == "fit":
        from vocaltract.inversion.fit_cli import (BENCH_FRAMES, BENCH_SENTENCE, BENCH_START,
                                                  print_fit_bench, run_fit_bench)
        result = run_fit_bench(
            frames=args.frames or BENCH_FRAMES,
            start=BENCH_START if args.start is None else args.start, cost=args.cost,
            sentence=BENCH_SENTENCE if args.sentence is None else args.sentence,
            solvers=args.solvers.split(",") if args.solvers else None,
            sentence_frames=args.sentence_frames)
        _print_json(result) if args.json else print_fit_bench(result)
        return 0
    if args.what == "acoustics":
        from vocaltract.analysis.bench import bench_acoustics, print_acoustics_bench
        result = bench_acoustics(calls=args.calls, audio_s=args.duration)
        _print_json(result) if args.json else print_acoustics_bench(result)
        return 0
    if args.what != "sim":
        raise SystemExit(f"unknown benchmark {args.what!r}; available: sim, fit, acoustics")
    from vocaltract.analysis.bench import print_sim_bench, run_sim_bench

    if args.baseline:                  # an unknown REF fails before the benchmark runs
        from vocaltract.analysis.baseline import resolve
        resolve(args.baseline)
    result = run_sim_bench(duration=args.duration, scaling_duration=args.scaling_duration,
                           meshes=args.meshes, profile=args.profile)
    if args.baseline:
        from vocaltract.analysis.baseline import compare, print_comparison
        durations = {0: args.duration}
        result["baseline"] = compare(
            args.baseline, [(r, c, durations.get(k, args.scaling_duration))
                            for k, (r, c) in enumerate(args.meshes)],
            rounds=args.baseline_rounds)
    if args.save:
        result["command"] = " ".join(["vocaltract", *args.argv])
        Path(args.save).parent.mkdir(parents=True, exist_ok=True)
        Path(args.save).write_text(json.dumps(result, indent=1) + "\n")
    if args.json:
        _print_json(result)
    else:
        print_sim_bench(result)
        if args.baseline:
            print_comparison(result["baseline"])
    return 0


def _meshes(text: str) -> tuple[tuple[int, int], ...]:
    """``--meshes``: '6x8,12x16' -> ((6, 8), (12, 16)); at least two (the scaling fit)."""
    try:
        meshes = tuple(tuple(int(v) for v in m.split("x")) for m in text.split(","))
    except ValueError:
        meshes = ()
    if len(meshes) < 2 or any(len(m) != 2 or min(m) < 2 for m in meshes):
        raise argparse.ArgumentTypeError(f"expected at least two meshes ROWSxCOLS,ROWSxCOLS "
                                         f"(e.g. 6x8,12x16), got {text!r}")
    return meshes


#: Modules of this package that implement further subcommands: each has
#: ``register(subparsers)`` adding its parsers (heavy imports stay inside the handlers).
SUBCOMMAND_MODULES: tuple[str, ...] = (
    "inversion.fit_corpus", "inversion.audit", "inversion.derive", "inversion.heldout",
    "inversion.fit_cli", "analysis.experiments",
    "analysis.stability", "analysis.compile_kernels", "io.maeda_convert", "io.docs",
    "io.recordings.importer", "io.recordings.fit_sequence", "io.recordings.synthetic")
#: Modules that add subcommands of ``vocaltract acoustics`` the same way.
ACOUSTICS_MODULES: tuple[str, ...] = ("acoustics.area_csv", "acoustics.vowels",
                                      "io.bag_synth")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vocaltract", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("geometry", help="rest geometry of speaker PB")
    p.add_argument("--json", action="store_true", help="print the geometry as one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="draw mesh, fibres, palate, bones")
    p.add_argument("--rows", type=int, default=6)
    p.add_argument("--cols", type=int, default=8)
    p.set_defaults(func=cmd_geometry)

    p = sub.add_parser("simulate", help="run a lambda trajectory from rest")
    p.add_argument("--duration", type=float, default=1.0, help="simulated time [s]")
    p.add_argument("--lambda", dest="lambda_spec", default="rest-3",
                   help="'rest-N': rest lengths minus N mm, held; or FILE.npy (steps, 36) [m]")
    p.add_argument("--cyclic", action="store_true",
                   help="use the benchmark's cyclic jaw opener/closer input instead")
    p.add_argument("--record-every", type=int, default=1, help="record every k-th step")
    p.add_argument("--rows", type=int, default=6)
    p.add_argument("--cols", type=int, default=8)
    p.add_argument("--out", default="runs/simulate", help="output folder")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("bench", help="benchmarks")
    p.add_argument("what", choices=["sim", "fit", "acoustics"])
    p.add_argument("--duration", type=float, default=2.0,
                   help="sim: simulated time [s]; acoustics: audio synthesised [s]")
    p.add_argument("--cost", choices=["cocontraction", "force"], default="cocontraction",
                   help="fit: the cost minimised")
    p.add_argument("--start", type=int, default=None, help="fit: first corpus frame (100)")
    p.add_argument("--frames", type=int, default=None, help="fit: consecutive frames (50)")
    p.add_argument("--sentence", type=int, default=None,
                   help="fit: corpus sentence of the whole-sentence run (5)")
    p.add_argument("--sentence-frames", type=int, default=None,
                   help="fit: only the first N frames of that sentence (default all)")
    p.add_argument("--solvers", default=None,
                   help="fit: comma-separated solver variants of config/fit.yaml "
                        "(default: benchmark.solvers)")
    p.add_argument("--calls", type=int, default=1000,
                   help="acoustics: timed calls per vowel and part")
    p.add_argument("--profile", action="store_true",
                   help="sim: cost per part of a step (us) at each mesh size, and the fixed "
                        "cost of a Model.advance call (the Python around the compiled loop)")
    p.add_argument("--meshes", default="6x8,12x16,24x32", type=_meshes,
                   help="sim: meshes ROWSxCOLS,... of the scaling table (at least two; "
                        "default 6x8,12x16,24x32)")
    p.add_argument("--scaling-duration", type=float, default=0.2,
                   help="sim: simulated time per mesh and Newton form of the scaling table "
                        "[s] (default 0.2)")
    p.add_argument("--baseline", metavar="REF", default=None,
                   help="sim: also time the step of git REF's core (a commit, branch or tag "
                        "of this checkout) and of this one in alternating child processes, "
                        "same input, and print the ratios per mesh (the first mesh for "
                        "--duration, the others for --scaling-duration)")
    p.add_argument("--save", metavar="FILE.json", default=None,
                   help="sim: also write the result with this command line to FILE (the "
                        "README's speed table: docs/results/bench_sim.json)")
    p.add_argument("--baseline-rounds", type=int, default=2,
                   help="sim: alternating rounds of --baseline (default 2; best of each)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("acoustics", help="acoustics of the vocal tract (formants, sound)")
    acoustics = p.add_subparsers(dest="acoustics_command", required=True)
    for module in ACOUSTICS_MODULES:
        importlib.import_module(f".{module}", __package__).register(acoustics)

    for module in SUBCOMMAND_MODULES:
        importlib.import_module(f".{module}", __package__).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; a :class:`~vocaltract.errors.VocalTractError` (a missing or
    malformed file, an unknown REF, ...) is one line on stderr, ``vocaltract: error:
    CAUSE``, and exit status 1."""
    from vocaltract.errors import VocalTractError

    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    args.argv = argv                   # the command line, for results that record it
    try:
        return args.func(args)
    except VocalTractError as exc:
        print(f"vocaltract: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
