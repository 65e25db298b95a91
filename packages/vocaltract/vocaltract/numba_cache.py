"""numba's on-disk cache of the compiled kernels: where it is, and a notice when it is cold.

Every compiled function of the package is ``@njit(cache=True)``: numba keeps its machine code
on disk, keyed by the function's source (a content hash) and the path of its source file, so
each place the package lives in compiles once (:data:`COMPILE_TIME` for what the simulator,
the fitter and the acoustics run; ``vocaltract compile`` does it all at once).

- In a source tree (``vocaltract/_data`` a link to the repository's ``data/``: a clone, an
  editable install) the cache is numba's default, the ``__pycache__`` folders beside the
  sources; ``./run`` fills it in its bootstrap, once per change of the sources.
- Installed (a wheel, ``pip install packages/vocaltract``) it is
  ``$XDG_CACHE_HOME/vocaltract/numba`` (``~/.cache/vocaltract/numba`` by default): user
  writable, outside site-packages. :func:`configure` sets ``NUMBA_CACHE_DIR`` to it (inherited
  by child processes) at the import of :mod:`vocaltract`, before any kernel is defined.
- ``NUMBA_CACHE_DIR``, when set by the caller, wins over both.

The first compilation of a vocaltract kernel in a process prints one line on stderr
(:func:`init`, run by numba before it compiles anything: the package's ``numba_extensions``
entry point), saying what is compiled, about how long it takes and where it is cached.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

#: The package's own folder.
PACKAGE_DIR = Path(__file__).resolve().parent
#: What compiling every kernel of ``vocaltract compile`` takes on a cold cache: 189 s of wall
#: time (111 s of CPU) on the 2-core development machine under a load of 4-7 (the bootstrap's
#: figure; the integrator's kernels alone 121 s).
COMPILE_TIME = "2-3 minutes"


def is_source_tree(package_dir: Path = PACKAGE_DIR) -> bool:
    """Whether the package runs from its source tree (a clone or an editable install), not
    from an install: in the tree, ``_data`` is a symbolic link to the repository's ``data/``;
    a wheel carries a copy."""
    return (package_dir / "_data").is_symlink()


def user_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/vocaltract/numba``, ``~/.cache/vocaltract/numba`` by default."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "vocaltract" / "numba"


def cache_dir() -> Path | None:
    """numba's cache folder for the package: ``NUMBA_CACHE_DIR`` when set, else the user's
    cache (:func:`user_cache_dir`) for an install, else None (``__pycache__`` beside the
    sources)."""
    chosen = os.environ.get("NUMBA_CACHE_DIR")
    if chosen:
        return Path(chosen)
    return None if is_source_tree() else user_cache_dir()


def configure() -> None:
    """Point numba's cache at :func:`cache_dir` for an install (``NUMBA_CACHE_DIR``, and
    numba's configuration if numba is already imported); a source tree keeps numba's
    default."""
    where = cache_dir()
    if where is None or os.environ.get("NUMBA_CACHE_DIR"):
        return
    os.environ["NUMBA_CACHE_DIR"] = str(where)
    config = sys.modules.get("numba.core.config")
    if config is not None:
        config.CACHE_DIR = str(where)


def describe_location() -> str:
    """Where the kernels are cached, for messages."""
    where = cache_dir()
    return str(where) if where else f"the __pycache__ folders under {PACKAGE_DIR}"


def init() -> None:
    """numba's ``numba_extensions`` hook: listen for compilations and announce the first
    one of a vocaltract kernel in this process (a cold cache)."""
    from numba.core import event

    class ColdCacheNotice(event.Listener):
        """Prints the notice at the start of the first vocaltract compilation."""

        told = False

        def on_start(self, ev):
            dispatcher = ev.data["dispatcher"]
            if self.told or not (dispatcher.py_func.__module__ or "").startswith("vocaltract"):
                return
            self.told = True
            print(f"vocaltract: compiling the model kernels once (about {COMPILE_TIME}); "
                  f"cached in {describe_location()}", file=sys.stderr, flush=True)

        def on_end(self, ev):
            pass

    event.register("numba:compile", ColdCacheNotice())
