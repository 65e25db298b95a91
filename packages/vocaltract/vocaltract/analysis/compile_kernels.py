"""Compile the kernels the nodes run into numba's on-disk cache (``vocaltract compile``).

A cold cache costs :data:`vocaltract.numba_cache.COMPILE_TIME` of compilation on first use;
done here once, in one process, the simulator, the fitter and the acoustics (and the child
processes a bringup starts) all find their machine code on disk and start in seconds, and
no two processes compile the same kernel at once. Each part is called the way its node
calls it, with the same argument types (numba compiles one machine code per type
signature): the fixed-step integrator from the rest state (the simulator's warm-up), the
observables of a state, the static inversion of one Maeda frame (the fitter), the area
function, formants and synthesis of the rest tract (the acoustics' warm-up); then, for
``bench sim`` and the tests, the reference solver's right-hand side and Jacobian
(:mod:`vocaltract.physics.first_order`) and the mechanical energy. ``./run`` runs it in its
bootstrap; :mod:`vocaltract.numba_cache` says where the cache is.
"""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager

import numpy as np

from vocaltract.numba_cache import describe_location

#: Integrator steps of the warm-up run (the simulator's WARMUP_STEPS).
STEPS = 2
#: Samples synthesised (the acoustics node's WARMUP_SAMPLES).
SAMPLES = 64


@contextmanager
def _part(name: str, seconds: dict, log):
    """Time the block as part ``name`` of ``seconds`` and say how long it took."""
    start = time.perf_counter()
    yield
    seconds[name] = time.perf_counter() - start
    print(f"[compile] {name}: {seconds[name]:.1f} s", file=log)


def compile_kernels(model, log=sys.stderr) -> dict:
    """Run every compiled kernel of ``model`` (:class:`vocaltract.physics.model.Model`), of a
    fitter on it and of the acoustics once (the type signatures do not depend on the mesh
    size). Returns the seconds each part took (loads from disk on a warm cache)."""
    from vocaltract.acoustics.synth import Synthesiser
    from vocaltract.acoustics.tract import Tract
    from vocaltract.acoustics.tube import formants
    from vocaltract.control.trajectory import voice_defaults
    from vocaltract.inversion.fit import Fitter, Observation
    from vocaltract.physics import first_order, maeda, motion
    seconds = {}
    lam = model.rest_lengths()
    with _part("model", seconds, log):
        state, _ = model.advance(model.rest_state(), np.tile(lam, (STEPS, 1)))
        model.observables(state, lam)
    with _part("fitter", seconds, log):
        frame = maeda.frame_from_parameters()
        fitter = Fitter(model)
        first = fitter.fit(Observation(contour=frame.contour, incisor=frame.mn,
                                       larynx_height=float(frame.larynx[1])))
        fitter.fit(Observation(contour=frame.contour, incisor=frame.mn), warm=first)
    with _part("acoustics", seconds, log):
        geometry = model.geometry
        area = Tract.from_config(geometry).area_function(geometry.nodes, geometry.jaw_mn,
                                                         float(geometry.larynx[1]))
        formants(area.lengths_m, area.areas_m2)
        Synthesiser().render(area.lengths_m, area.areas_m2, SAMPLES, *voice_defaults()[:2])
    with _part("reference solver and energy", seconds, log):
        y, zeros = state.y, np.zeros(model.kernel.n_fibres)
        first_order.rhs_jacobian(model.kernel, y, lam, zeros, zeros, True, np.ones(y.size))
        motion.energy(model.kernel, y[:model.ndof], y[model.ndof:2 * model.ndof])
    return seconds


def cmd_compile(args) -> int:
    from vocaltract.physics.model import Model
    start = time.perf_counter()
    compile_kernels(Model.from_config(args.rows, args.cols))
    print(f"[compile] all: {time.perf_counter() - start:.1f} s; cached in "
          f"{describe_location()}", file=sys.stderr)
    return 0


def register(subparsers) -> None:
    """Add ``vocaltract compile`` to the command's subparsers."""
    p = subparsers.add_parser("compile", help="compile the model's kernels into numba's "
                                              "on-disk cache (once per install or change)")
    p.add_argument("--rows", type=int, default=6)
    p.add_argument("--cols", type=int, default=8)
    p.set_defaults(func=cmd_compile)
