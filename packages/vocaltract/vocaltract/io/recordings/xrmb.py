"""Wisconsin x-ray microbeam (XRMB) pellet files, ``.txy``.

Layout (Westbury 1994, *X-ray microbeam speech production database user's handbook*): one
sample per line, 17 whitespace-separated numbers: the time, then x and y of the eight
pellets in the fixed order :data:`PELLETS` (upper lip, lower lip, four tongue pellets from
tip to dorsum, mandibular incisor, mandibular molar), in micrometres in the database's head
frame (origin at the maxillary incisor tip, x along the maxillary occlusal plane, y
perpendicular to it: already head-corrected and midsagittal). A pellet that was not tracked
in a sample has the value 1000000 (:data:`MISSING_CODE`) in x and y. The time column is in
milliseconds in the distributed files (``time_unit: ms`` of the default map,
``config/recordings/xrmb.yaml``; a map may say otherwise).

The session's palate trace (``*_pal.dat``: x y per line, micrometres, same frame) is read by
:func:`vocaltract.io.recordings.registration.read_trace`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vocaltract.errors import RecordingError
from vocaltract.io.recordings.recording import Recording, rate_from_times
from vocaltract.io.recordings.sensor_map import SensorMap
from vocaltract.io.recordings.text_table import (check_times, numeric_block, read_text,
                                                 split_rows)

PELLETS = ("UL", "LL", "T1", "T2", "T3", "T4", "MNI", "MNM")
"""The pellets, in the file's column order."""

MISSING_CODE = 1000000.0
"""XRMB's value of an untracked pellet coordinate [um]."""

FIELDS = ["time"] + [f"{p} {c}" for p in PELLETS for c in ("x", "y")]
"""The 17 columns."""


def read_txy(path: str | Path, sensor_map: SensorMap) -> Recording:
    """Read one ``.txy`` file; positions in metres, the sensors and names of ``sensor_map``
    (each ``source`` one of :data:`PELLETS`)."""
    rows = split_rows(read_text(path))
    if not rows:
        raise RecordingError(path, "no samples")
    code = MISSING_CODE if sensor_map.missing_code is None else sensor_map.missing_code
    block = numeric_block(path, rows, FIELDS, missing_code=code)
    times = block[:, 0] * sensor_map.seconds_per_time_unit
    check_times(path, times)
    sensors = {}
    for name, sensor in sensor_map.sensors.items():
        if sensor.source not in PELLETS:
            raise RecordingError(sensor_map.path, f"not an XRMB pellet ({', '.join(PELLETS)})",
                                 field=f"sensors.{name}.source")
        k = 1 + 2 * PELLETS.index(sensor.source)
        sensors[name] = block[:, k:k + 2] * sensor_map.metres_per_unit
    return Recording(times=times, sensors=sensors, source=str(path),
                     rate_hz=sensor_map.rate_hz or rate_from_times(times), format="xrmb")

