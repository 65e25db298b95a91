"""The in-memory recording every reader returns, and the handling of its missing samples.

A :class:`Recording` holds ``times`` (N,) in s and, per sensor name, an (N, D) array of
positions in metres in the recording's own frame (D = 3 for EMA, 2 for x-ray microbeam and
point tables), NaN where the sample is missing. A sample of a sensor is missing when any of
its coordinates is NaN: the readers turn the formats' own codes (XRMB's 1000000, empty
cells, a DeepLabCut likelihood below the threshold, a Carstens rms above the map's limit)
into NaN, so that nothing downstream can take a missing sample for a position at zero.

:func:`handle_missing` then either leaves the gaps (``skip``: a frame without the sensor
does not carry it) or fills by linear interpolation each gap whose duration, from the last
valid sample before it to the first valid sample after it, is at most ``max_gap_s``
(``interpolate``); longer gaps and gaps at either end of the recording stay missing. Its
report counts, per sensor, the missing samples, the interpolated ones and those left.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

MISSING_MODES = ("skip", "interpolate")
"""The choices of ``--missing``."""

DEFAULT_MAX_GAP_S = 0.05
"""Longest gap filled by ``interpolate`` unless the map says otherwise [s]: 50 ms, about
one phone's transition; a longer gap would invent a movement."""


@dataclass(frozen=True)
class Recording:
    """One recorded trial, positions in metres in the recording's frame.

    Attributes
    ----------
    times : ndarray, shape (N,)
        Sample times [s], increasing.
    sensors : dict of str to ndarray, shape (N, D)
        Positions [m] per sensor name (the map's names), D = 2 or 3; NaN = missing.
    source : str
        The file read.
    rate_hz : float
        Sampling rate [Hz] (the header's, the map's, or 1 / median sample interval).
    format : str
        The reader: ``pos``, ``tsv``, ``xrmb`` or ``points``.
    """

    times: np.ndarray
    sensors: dict[str, np.ndarray]
    source: str
    rate_hz: float
    format: str
    notes: dict = field(default_factory=dict)

    @property
    def dim(self) -> int:
        """Coordinates per sample: 2 or 3."""
        return next(iter(self.sensors.values())).shape[1]

    def __len__(self) -> int:
        return len(self.times)

    def missing(self, name: str) -> np.ndarray:
        """(N,) bool: the samples of sensor ``name`` that are missing."""
        return np.isnan(self.sensors[name]).any(axis=1)

    def missing_counts(self) -> dict[str, int]:
        """Missing samples per sensor."""
        return {name: int(self.missing(name).sum()) for name in self.sensors}

    def with_sensors(self, sensors: dict[str, np.ndarray], **notes) -> "Recording":
        """A copy with other sensor arrays (same times), ``notes`` added to its notes."""
        return replace(self, sensors=sensors, notes={**self.notes, **notes})


def rate_from_times(times: np.ndarray) -> float:
    """1 / median sample interval [Hz] of increasing ``times`` (s), NaN for one sample."""
    return float(1.0 / np.median(np.diff(times))) if len(times) > 1 else float("nan")


def _gaps(missing: np.ndarray) -> list[tuple[int, int]]:
    """Runs ``[start, stop)`` of True in the (N,) bool array."""
    edges = np.diff(np.concatenate([[0], missing.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def handle_missing(recording: Recording, mode: str, max_gap_s: float = DEFAULT_MAX_GAP_S
                   ) -> tuple[Recording, dict[str, dict[str, int]]]:
    """Skip or interpolate the missing samples of every sensor.

    Parameters
    ----------
    recording : Recording
    mode : {'skip', 'interpolate'}
        ``skip`` leaves every missing sample missing; ``interpolate`` fills, coordinate by
        coordinate, linearly in time, each gap bounded by valid samples on both sides whose
        duration ``times[stop] - times[start - 1]`` is at most ``max_gap_s``.
    max_gap_s : float
        Longest gap filled [s].

    Returns
    -------
    recording : Recording
        With the gaps filled (``skip``: the same arrays).
    report : dict
        Per sensor ``{"missing": n, "interpolated": k, "left_missing": n - k}``.
    """
    if mode not in MISSING_MODES:
        raise ValueError(f"missing: expected one of {MISSING_MODES}, got {mode!r}")
    t = recording.times
    sensors, report = {}, {}
    for name, xy in recording.sensors.items():
        gone = np.isnan(xy).any(axis=1)
        filled = xy.copy()
        filled[gone] = np.nan
        done = 0
        if mode == "interpolate":
            ok = ~gone
            for start, stop in _gaps(gone):
                if start == 0 or stop == len(t) or t[stop] - t[start - 1] > max_gap_s:
                    continue
                for c in range(xy.shape[1]):
                    filled[start:stop, c] = np.interp(t[start:stop], t[ok], xy[ok, c])
                done += stop - start
        sensors[name] = filled
        report[name] = {"missing": int(gone.sum()), "interpolated": int(done),
                        "left_missing": int(gone.sum()) - int(done)}
    return recording.with_sensors(sensors, missing_mode=mode), report
