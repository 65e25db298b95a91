"""A synthetic x-ray microbeam session made from the model itself (issue 27, part 4), whose
truth is known: ``vocaltract synth-recording OUT``.

A trajectory of commands (default ``config/trajectories/vowels.yaml``) is simulated from rest
(:meth:`Model.simulate`, the lambdas of the command basis, the dynamic model with its reflex
delay); every ``1 / rate_hz`` s the positions of four pellets glued on the tongue (material
points of the upper surface at the coordinates :data:`PELLET_U`, node index units from the
root: T1 near the tip to T4 on the dorsum, as XRMB's) and of the lower incisor MN are
sampled. They are put into a head frame by the inverse of a similarity ``m = s R p + t``
(:data:`TRUE_ROTATION_RAD`, :data:`TRUE_SCALE`, ``t`` putting XRMB's origin, the upper
incisor, on PB's), noised (Gaussian, ``noise_m`` per coordinate) and written as XRMB
``.txy`` (micrometres, time in ms; the lips and the molar, which the model does not have,
as missing, 1000000) with the session's palate trace (PB's palate, :func:`model_palate`,
resampled every 2 mm, through the same transform and noise).

OUT receives ``session.txy``, ``session_pal.dat`` and ``truth.npz``: ``time_s`` (N,),
``lambda_m`` (N, 36) the simulated lambdas, ``q`` (N, ndof) the simulated configurations,
``pellets_m`` (N, 4, 2) model frame without noise, ``pellet_u`` (4,), the transform
(``rotation_rad``, ``translation_m``, ``scale``) and ``noise_m``.

``--check`` then runs what a user runs on a real session, ``vocaltract import xrmb`` (into
``OUT/import``) and ``vocaltract fit-sequence`` (into ``OUT/import/fit``), and prints the
comparison with the truth (:func:`compare`): the registration's rotation, scale and
translation errors, the pellets' fitted positions against the noiseless ones (m), the coils'
material coordinates found against :data:`PELLET_U`, and the fitted lambdas against the
simulated ones (m; the simulation is dynamic, the inversion static, so they differ by the
dynamics as well as by the inversion's redundancy).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from vocaltract.inversion.observation import material_points
from vocaltract.io.recordings.registration import Similarity, model_palate
from vocaltract.io.recordings.xrmb import MISSING_CODE, PELLETS

#: Material coordinates of the tongue pellets on the upper surface (root = 0, tip = 7).
PELLET_U = {"T1": 6.4, "T2": 4.6, "T3": 3.1, "T4": 1.3}
#: The head frame's tilt against the model's and its scale (model m per head-frame m).
TRUE_ROTATION_RAD = np.radians(12.0)
TRUE_SCALE = 1.08
#: Spacing of the palate trace's points (m).
PALATE_STEP_M = 0.002


def surface_points(model, q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Material points (m, 2) m of coordinates ``u`` (m,) on the upper surface of ``q``
    (:func:`vocaltract.inversion.observation.material_points`)."""
    return material_points(model.node_positions_q(q)[model.geometry.upper_surface], u)[0]


def simulate_pellets(model, basis, trajectory, frames: int, rate_hz: float) -> dict:
    """``time_s`` (N,), ``lambda_m`` (N, 36), ``q`` (N, ndof), ``pellets_m`` (N, 4, 2)
    (model frame, :data:`PELLET_U` order) and ``mn_m`` (N, 2) of ``frames`` samples at
    ``rate_hz`` of the simulated trajectory."""
    every = int(round(1.0 / (rate_hz * model.dt)))
    steps = frames * every
    times = model.dt * np.arange(1, steps + 1)
    lam = basis.to_lambda(trajectory.sample_array(times), model.lambda_range())
    run = model.simulate(lam, steps * model.dt, record_every=every)
    q = run.q
    u = np.array(list(PELLET_U.values()))
    return {"time_s": run.t, "lambda_m": lam[every - 1::every][:len(q)], "q": q,
            "pellets_m": np.array([surface_points(model, qi, u) for qi in q]),
            "mn_m": np.array([model.landmarks_q(qi)["MN"] for qi in q])}


def write_txy(path: Path, time_s: np.ndarray, pellets: dict) -> None:
    """An XRMB ``.txy`` file: time (ms), then x y (um) of :data:`PELLETS`; a pellet absent
    from ``pellets`` (name -> (N, 2) m) is missing in every sample."""
    cols = [1e3 * np.asarray(time_s)]
    for name in PELLETS:
        xy = pellets.get(name)
        xy = np.full((len(time_s), 2), MISSING_CODE) if xy is None else 1e6 * np.asarray(xy)
        cols += [xy[:, 0], xy[:, 1]]
    np.savetxt(path, np.column_stack(cols), fmt="%.3f")


def resampled(polyline: np.ndarray, step: float) -> np.ndarray:
    """Points every ``step`` (m) of arc length along ``polyline`` (K, 2), ends included."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(polyline, axis=0), axis=1))])
    at = np.linspace(0.0, s[-1], int(np.ceil(s[-1] / step)) + 1)
    return np.column_stack([np.interp(at, s, polyline[:, 0]), np.interp(at, s, polyline[:, 1])])


def synth_recording(out, frames: int = 500, rate_hz: float = 100.0, noise_m: float = 1e-4,
                    seed: int = 0, trajectory: str = "vowels") -> dict:
    """Write the session of the module docstring into ``out``; returns its truth."""
    from vocaltract.control.commands import load_basis
    from vocaltract.control.trajectory import load_trajectory
    from vocaltract.physics.model import Model

    model = Model.from_config()
    run = simulate_pellets(model, load_basis(), load_trajectory(trajectory), frames, rate_hz)
    palate, incisor = model_palate()
    sim = Similarity(float(TRUE_ROTATION_RAD), np.asarray(incisor, float), TRUE_SCALE)
    rng = np.random.default_rng(seed)

    def head(points):
        p = sim.invert(points)
        return p + rng.normal(scale=noise_m, size=p.shape)
    pellets = {n: head(run["pellets_m"][:, j]) for j, n in enumerate(PELLET_U)}
    pellets["MNI"] = head(run["mn_m"])
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_txy(out / "session.txy", run["time_s"], pellets)
    np.savetxt(out / "session_pal.dat", 1e6 * head(resampled(palate, PALATE_STEP_M)),
               fmt="%.3f")
    truth = {**run, "pellet_u": np.array(list(PELLET_U.values())),
             "pellet_names": np.array(list(PELLET_U)), "rotation_rad": sim.rotation_rad,
             "translation_m": sim.translation_m, "scale": sim.scale, "noise_m": noise_m}
    np.savez_compressed(out / "truth.npz", **truth)
    return truth


def compare(truth: dict, import_dir: Path, fit: dict) -> dict:
    """The fitted session against its truth (module docstring), as one JSON object."""
    import yaml

    from vocaltract.inversion.fit_corpus import distribution_stats
    from vocaltract.physics.model import Model

    model = Model.from_config()
    reg = yaml.safe_load((import_dir / "registration.yaml").read_text())["transform"]
    a = np.load(import_dir / "fit" / "fits.npz")
    ok = a["success"]
    names = [str(n) for n in a["point_names"]]
    order = [names.index(n) for n in PELLET_U]
    u = a["point_arc"][order]
    found = np.array([surface_points(model, q, u) for q in a["q"][ok]])
    err = np.linalg.norm(found - truth["pellets_m"][ok], axis=-1)
    return {
        "frames": int(ok.size), "success_rate": float(ok.mean()),
        "registration": {
            "rotation_error_rad": float(reg["rotation_rad"] - truth["rotation_rad"]),
            "scale_error": float(reg["scale"] / truth["scale"] - 1.0),
            "translation_error_m": float(np.linalg.norm(np.array(reg["translation_m"])
                                                        - truth["translation_m"]))},
        "pellet_error_m": distribution_stats(err.ravel()),
        "coil_u": {n: {"found": float(v), "true": float(PELLET_U[n])}
                   for n, v in zip(PELLET_U, u)},
        "lambda_error_m": distribution_stats(np.abs(a["lambda_m"][ok]
                                                    - truth["lambda_m"][ok]).ravel()),
        "time_per_frame_s": fit["time_per_frame_s"], "wall_time_s": fit["wall_time_s"],
        "point_distance_m": fit["point_distance_m"]}


def cmd_synth_recording(args) -> int:
    t = synth_recording(args.out, args.frames, args.rate_hz, 1e-3 * args.noise_mm, args.seed,
                        args.trajectory)
    out = {"out": args.out, "frames": int(len(t["time_s"])), "rotation_rad": t["rotation_rad"],
           "scale": t["scale"], "translation_m": t["translation_m"].tolist()}
    if args.check:
        from vocaltract.io.recordings.fit_sequence import fit_sequence
        from vocaltract.io.recordings.importer import import_recordings

        folder = Path(args.out)
        import_recordings("xrmb", [folder / "session.txy"], folder / "import",
                          palate=folder / "session_pal.dat")
        fit = fit_sequence(folder / "import", jobs=args.jobs, progress=False)
        out["check"] = compare(t, folder / "import", fit)
        out["command"] = " ".join(["vocaltract synth-recording", *sys.argv[2:]])
    if args.save:
        Path(args.save).parent.mkdir(parents=True, exist_ok=True)
        Path(args.save).write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out), file=sys.stdout)
    return 0


def register(sub) -> None:
    """Add ``synth-recording`` to the ``vocaltract`` CLI."""
    p = sub.add_parser("synth-recording", help="write a synthetic XRMB session simulated by "
                                               "the model (known lambdas and transform)")
    p.add_argument("out", help="output folder")
    p.add_argument("--frames", type=int, default=500, help="samples (default 500)")
    p.add_argument("--rate-hz", type=float, default=100.0, help="sampling rate [Hz]")
    p.add_argument("--noise-mm", type=float, default=0.1,
                   help="Gaussian noise per coordinate [mm] (default 0.1)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--trajectory", default="vowels",
                   help="trajectory name or file (default vowels)")
    p.add_argument("--check", action="store_true",
                   help="then import it, fit it (fit-sequence) and compare with the truth")
    p.add_argument("--save", metavar="FILE.json",
                   help="also write the printed object to this file (the README's table: "
                        "docs/results/recording_check.json)")
    p.add_argument("--jobs", type=int, default=None,
                   help="with --check: fit-sequence's local Dask workers (default: all "
                        "cores; 1 = in this process)")
    p.set_defaults(func=cmd_synth_recording)
