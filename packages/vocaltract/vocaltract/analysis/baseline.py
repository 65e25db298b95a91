"""The step against an older commit's core, in the same run (``vocaltract bench sim
--baseline REF``).

This machine's speed drifts by 2x within an hour, so a speed figure means something only
beside a baseline measured at the same time. REF's ``packages/vocaltract``, ``config/``,
``data/`` and ``msgs/`` are extracted (``git archive``) into a temporary folder; then, in
alternating rounds, a child Python process times ``Model.advance`` on each mesh with REF's
core first on its path, and another with this checkout's: the benchmark's input
(:mod:`vocaltract.analysis.bench`: tonic lambda 3 mm below rest, jaw opener and closer
swinging 4 mm in antiphase at 3 Hz), from rest, the best of 3 runs per process, wall clock
and process CPU time per step (the CPU time counts every thread: a BLAS pool spinning beside
the step counts). REF's first round compiles its kernels into the temporary folder. The
ratio per mesh is this checkout's best over REF's best.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

from vocaltract.errors import ConfigError
from vocaltract.paths import checkout_root

#: The timing, run in a child process. It uses only what every core since the paper's
#: system was built has: ``Model.from_config(rows, cols)``, ``rest_lengths``,
#: ``fibre_muscles``, ``dt``, ``rest_state`` and ``advance``.
_TIMING = r"""
import json, sys, time
import numpy as np
from vocaltract.physics.model import Model
out = {}
for rows, cols, duration in json.loads(sys.argv[1]):
    m = Model.from_config(rows, cols)
    muscles = np.array(m.fibre_muscles)
    sign = np.where(muscles == "OP", -1.0, np.where(muscles == "CL", 1.0, 0.0))
    steps = int(round(duration / m.dt))
    t = m.dt * np.arange(1, steps + 1)
    lams = m.rest_lengths() - 0.003 + sign * 0.004 * np.sin(2 * np.pi * 3.0 * t)[:, None]
    m.advance(m.rest_state(), lams[:5])
    wall = cpu = float("inf")
    for _ in range(3):
        w, c = time.perf_counter(), time.process_time()
        m.advance(m.rest_state(), lams, record_every=1)
        wall = min(wall, (time.perf_counter() - w) / steps)
        cpu = min(cpu, (time.process_time() - c) / steps)
    out[f"{rows}x{cols}"] = {"us_per_step": 1e6 * wall, "cpu_us_per_step": 1e6 * cpu}
print(json.dumps(out))
"""


def _git(*args, text=True):
    root = checkout_root()
    if root is None:
        raise ConfigError("--baseline needs the core of a git checkout (the data folder is "
                          "not inside one)")
    return subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True,
                          text=text).stdout


def resolve(ref: str) -> str:
    """REF's commit id; :class:`ConfigError` outside a git checkout or for an unknown REF."""
    try:
        return _git("rev-parse", "--verify", "--quiet", f"{ref}^{{commit}}").strip()
    except subprocess.CalledProcessError as exc:
        raise ConfigError(f"--baseline {ref}: not a commit of this checkout") from exc


def extract(ref: str, into: Path) -> str:
    """Write REF's core, configuration, data and messages under ``into``; returns REF's
    commit id (:func:`resolve`)."""
    sha = resolve(ref)
    archive = _git("archive", "--format=tar", sha, "packages/vocaltract", "config", "data",
                   "msgs", text=False)
    archive_path = into / "core.tar"
    archive_path.write_bytes(archive)
    with tarfile.open(archive_path) as tar:
        tar.extractall(into, filter="tar")
    return sha


def time_core(core: Path | None, meshes, log=sys.stderr) -> dict:
    """Per mesh ``"RxC"``: ``us_per_step`` and ``cpu_us_per_step`` of the core at ``core``
    (a ``packages/vocaltract`` folder; None: this one), timed in a child process."""
    env = dict(os.environ)
    if core is not None:
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(core), env.get("PYTHONPATH")) if p)
        env.pop("VOCALTRACT_CONFIG_DIR", None)
        env.pop("VOCALTRACT_DATA_DIR", None)
    run = subprocess.run([sys.executable, "-c", _TIMING,
                          json.dumps([list(m) for m in meshes])],
                         env=env, capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(f"timing {'baseline' if core else 'this'} core failed:\n"
                           + run.stderr[-2000:])
    return json.loads(run.stdout.strip().splitlines()[-1])


def compare(ref: str, meshes=((6, 8, 1.0), (12, 16, 0.2), (24, 32, 0.2)), rounds: int = 2,
            log=sys.stderr) -> dict:
    """Time REF's core and this one alternately for ``rounds`` rounds on ``meshes``
    ((rows, cols, seconds simulated) each); returns per mesh the best of each and their
    ratios (this / REF), with REF's commit id."""
    with tempfile.TemporaryDirectory(prefix="vocaltract-baseline-") as tmp:
        sha = extract(ref, Path(tmp))
        core = Path(tmp) / "packages" / "vocaltract"
        runs = {"baseline": [], "this": []}
        for k in range(rounds):
            print(f"[bench] baseline round {k + 1}/{rounds}: {ref} ({sha[:10]})"
                  + (" (compiles its kernels first)" if k == 0 else "") + " ...", file=log)
            runs["baseline"].append(time_core(core, meshes, log))
            print(f"[bench] baseline round {k + 1}/{rounds}: this checkout ...", file=log)
            runs["this"].append(time_core(None, meshes, log))
    table = {}
    for rows, cols, duration in meshes:
        mesh = f"{rows}x{cols}"
        row = {"duration_s": duration}
        for who, results in runs.items():
            for key in ("us_per_step", "cpu_us_per_step"):
                row[f"{who}_{key}"] = min(r[mesh][key] for r in results)
        row["ratio_wall"] = row["this_us_per_step"] / row["baseline_us_per_step"]
        row["ratio_cpu"] = row["this_cpu_us_per_step"] / row["baseline_cpu_us_per_step"]
        table[mesh] = row
    return {"ref": ref, "commit": sha, "rounds": rounds, "meshes": table}


def print_comparison(result: dict) -> None:
    """The human-readable form of :func:`compare`'s result."""
    print(f"same-run baseline {result['ref']} ({result['commit'][:10]}), best of "
          f"{result['rounds']} alternating rounds, us per step (wall / CPU):")
    print(f"{'mesh':>7s} {'baseline':>17s} {'this':>17s} {'ratio':>13s}")
    for mesh, row in result["meshes"].items():
        print(f"{mesh:>7s} {row['baseline_us_per_step']:>8.1f} / "
              f"{row['baseline_cpu_us_per_step']:<6.1f} {row['this_us_per_step']:>8.1f} / "
              f"{row['this_cpu_us_per_step']:<6.1f} {row['ratio_wall']:>5.2f} / "
              f"{row['ratio_cpu']:<5.2f}")
