"""Compile every kernel the nodes run into numba's on-disk cache, in one process.

The core's kernels (:func:`vocaltract.analysis.compile_kernels.compile_kernels`: the
integrator, the fitter, the acoustics), then the simulator's message writers
(:mod:`vocaltract_ros.simulator.messages`) called as the simulator's warm-up calls them. On a
warm cache it only loads. ``./run`` runs it in its bootstrap, once per change of the sources,
so that a bringup's processes (the simulator, the fitter, the acoustics child) start warm and
never compile the same kernels at once.
"""

import sys
import time

import numpy as np
from vocaltract.analysis.compile_kernels import compile_kernels, STEPS
from vocaltract.numba_cache import describe_location
from vocaltract.physics.model import Model

from .simulator.messages import MarkerBuilder, StateMessages, StatePublisher


def main(args=None):
    """Compile (or load) the kernels; prints the seconds each part took on stderr."""
    start = time.perf_counter()
    model = Model.from_config()
    compile_kernels(model)
    begun = time.perf_counter()
    lam = model.rest_lengths()
    state, _ = model.advance(model.rest_state(), np.tile(lam, (STEPS, 1)))
    messages = StateMessages(model, state)
    messages.decoded(state, lam, 0)
    StatePublisher.warm_up(messages, state, lam)
    MarkerBuilder(model)(state, lam, 0)
    now = time.perf_counter()
    print(f'[compile] simulator messages: {now - begun:.1f} s', file=sys.stderr)
    print(f'[compile] all: {now - start:.1f} s; cached in {describe_location()}',
          file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
