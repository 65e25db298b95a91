"""NDI Wave and generic EMA tables, ``.tsv`` (or comma-separated).

Layout: one header line, then one sample per line. The first column whose name starts with
``time`` (any case, e.g. ``Time``, ``time_s``, ``Wav Time``: the one containing ``time``)
is the time, in the map's ``time_unit`` (s by default); then x, y, z per sensor, the
columns named ``<sensor> X`` / ``<sensor> Y`` / ``<sensor> Z`` or ``<sensor>_x`` ...
(:data:`COLUMN`: a separator of spaces, ``_``, ``.`` or none, an optional ``Pos``, the axis
letter in any case, an optional unit in brackets, e.g. ``TT Pos X [mm]``). Other columns
(quaternions, status) are ignored. The map's ``source`` of a sensor is its column prefix.
An empty cell or ``NaN`` is a missing sample; positions in the map's ``unit`` (mm by
default).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from vocaltract.errors import RecordingError
from vocaltract.io.recordings.recording import Recording, rate_from_times
from vocaltract.io.recordings.sensor_map import SensorMap
from vocaltract.io.recordings.text_table import (check_times, numeric_block, read_text,
                                                 sniff_delimiter, split_rows)

COLUMN = r"^{prefix}[ _.]*(?:pos[ _.]*)?({axes})\s*(?:\[[^\]]*\]|\([^)]*\))?$"
"""Pattern of a coordinate column of sensor ``prefix`` (case-insensitive)."""


def coordinate_columns(path, header: list[str], prefix: str, axes: str, field: str
                       ) -> list[int]:
    """Indices of the columns of ``prefix``'s coordinates ``axes`` ('xyz' or 'xy'), in
    that order; :class:`RecordingError` naming ``field`` if one is absent."""
    pattern = re.compile(COLUMN.format(prefix=re.escape(prefix), axes="|".join(axes)),
                         re.IGNORECASE)
    found = {}
    for i, name in enumerate(header):
        m = pattern.match(name.strip())
        if m:
            found.setdefault(m.group(1).lower(), i)
    absent = [a for a in axes if a not in found]
    if absent:
        raise RecordingError(path, f"no column for {prefix!r} {', '.join(absent)} (columns: "
                             f"{', '.join(header)})", field=field)
    return [found[a] for a in axes]


def time_column(header: list[str]) -> int | None:
    """Index of the first column whose name contains ``time`` (any case), else None."""
    return next((i for i, name in enumerate(header) if "time" in name.lower()), None)


def read_tsv(path: str | Path, sensor_map: SensorMap) -> Recording:
    """Read one EMA table; (N, 3) positions in metres per sensor of ``sensor_map``."""
    text = read_text(path)
    first = text.split("\n", 1)[0]
    rows = split_rows(text, sniff_delimiter(first))
    if len(rows) < 2:
        raise RecordingError(path, "expected a header line and at least one sample")
    header, body = rows[0], rows[1:]
    t_col = time_column(header)
    if t_col is None:
        raise RecordingError(path, f"no time column (a column name containing 'time'; "
                             f"columns: {', '.join(header)})", field="time")
    cols = {name: coordinate_columns(path, header, str(s.source), "xyz", f"sensors.{name}")
            for name, s in sensor_map.sensors.items()}
    used = [t_col] + [c for cs in cols.values() for c in cs]
    block = numeric_block(path, body, header, missing_code=sensor_map.missing_code,
                          columns=used)
    times = block[:, 0] * sensor_map.seconds_per_time_unit
    check_times(path, times, header[t_col])
    sensors = {name: block[:, [used.index(c) for c in cs]] * sensor_map.metres_per_unit
               for name, cs in cols.items()}
    return Recording(times=times, sensors=sensors, source=str(path),
                     rate_hz=sensor_map.rate_hz or rate_from_times(times), format="tsv")
