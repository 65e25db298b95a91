"""vocaltract: the dynamic biomechanical model of Sanguineti, Laboissiere & Ostry (JASA 1998).

Pure numpy/scipy (numba for hot paths); no ROS anywhere in this package. Its parts, each a
subpackage whose docstring says what it holds and may import, run one way:

    physics  <-  control  <-  inversion  <-  analysis, io

(``tests/core/test_layout.py`` checks it). Below them all, the infrastructure: ``errors``
(the exception root), ``paths`` (configuration and data folders), ``cluster`` (Dask tasks),
``figures`` (matplotlib set-up), ``numba_cache`` (where the compiled kernels are cached, set
here at import); ``cli`` is the ``vocaltract`` command.
``vocaltract.model.Model`` (:mod:`vocaltract.physics.model`) is the model's entry point.
"""

from vocaltract import numba_cache as _numba_cache

__version__ = "0.1.0"

# Before any kernel is defined: an install caches its compiled kernels in the user's cache.
_numba_cache.configure()
