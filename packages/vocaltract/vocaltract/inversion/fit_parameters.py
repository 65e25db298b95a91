"""The parameters of the per-frame static inversion: ``config/fit.yaml`` (contour windows
and tolerances, equilibrium tolerance and difference steps, plausible bony ranges, the
validation of observations, the solver variants and the ``bench fit`` list)."""

from __future__ import annotations

from pathlib import Path

from vocaltract.paths import CONFIG_DIR, read_yaml

DEFAULT_FIT_PATH = CONFIG_DIR / "fit.yaml"


def load_fit_parameters(path: Path | str | None = None) -> dict:
    """Parse ``config/fit.yaml`` (or ``path``)."""
    return read_yaml(path if path is not None else DEFAULT_FIT_PATH, "fit parameters")
