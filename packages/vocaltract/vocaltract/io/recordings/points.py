"""Tables of named 2-D points per frame (ultrasound trackers' exports), ``.csv`` / ``.tsv``.

Two layouts, told apart by the first cell:

- **plain**: one header line, then one frame per line; columns ``<name>_x`` and ``<name>_y``
  per point (also ``<name> X`` ..., as :data:`vocaltract.io.recordings.tsv.COLUMN`), an
  optional ``<name>_likelihood``, and either a time column (its name contains ``time``, in
  the map's ``time_unit``) or a ``frame`` column (frame numbers), or neither (row order);
- **DeepLabCut** (``scorer`` in the first cell): the header lines ``scorer``, optionally
  ``individuals``, ``bodyparts`` and ``coords`` (``x``, ``y``, ``likelihood`` per body part),
  then one frame per line, its first cell the frame number. A point is named by its body
  part (``<individual>_<bodypart>`` when there are individuals).

Without a time column the time is frame number / ``rate_hz`` (the map must give the rate).
A point whose likelihood is below the map's ``likelihood_threshold``
(:data:`DEFAULT_LIKELIHOOD` if the map has none) is missing, as are empty and NaN cells.
Positions are in the map's ``unit`` (a number of metres per pixel for image coordinates);
image coordinates grow downwards, so such a map's ``head_frame`` says ``axes: [x, -y]``. The
map's ``source`` of a sensor is the point's name in the file.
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
from vocaltract.io.recordings.tsv import coordinate_columns, time_column

DEFAULT_LIKELIHOOD = 0.6
"""Likelihood below which a tracked point is missing: DeepLabCut's default ``pcutoff``
(its project ``config.yaml``)."""

DLC_ROWS = ("scorer", "individuals", "bodyparts", "coords")
"""First cells of DeepLabCut's header lines."""


def _deeplabcut_header(path, rows: list[list[str]]) -> tuple[list[str], int]:
    """(flat column names ``frame``, ``<part>_<coord>`` ..., number of header lines)."""
    head = {}
    n = 0
    while n < len(rows) and rows[n] and rows[n][0].lower() in DLC_ROWS:
        head[rows[n][0].lower()] = rows[n]
        n += 1
    if "bodyparts" not in head or "coords" not in head:
        raise RecordingError(path, "a DeepLabCut table needs 'bodyparts' and 'coords' header "
                             "lines", field="header")
    names = ["frame"]
    for j in range(1, len(head["coords"])):
        parts = [head[k][j] for k in ("individuals", "bodyparts", "coords")
                 if k in head and j < len(head[k])]
        names.append("_".join(parts))
    return names, n


def read_points(path: str | Path, sensor_map: SensorMap) -> Recording:
    """Read one point table; (N, 2) positions in metres per sensor of ``sensor_map``."""
    text = read_text(path)
    rows = split_rows(text, sniff_delimiter(text.split("\n", 1)[0]))
    if not rows:
        raise RecordingError(path, "no header line")
    if rows[0][0].lower() == "scorer":
        header, n_head = _deeplabcut_header(path, rows)
    else:
        header, n_head = rows[0], 1
    body = rows[n_head:]
    if not body:
        raise RecordingError(path, "no frames")
    cols = {name: coordinate_columns(path, header, str(s.source), "xy", f"sensors.{name}")
            for name, s in sensor_map.sensors.items()}
    like = {}
    for name, s in sensor_map.sensors.items():
        pattern = re.compile(rf"^{re.escape(str(s.source))}[ _.]*likelihood$", re.IGNORECASE)
        like[name] = next((i for i, h in enumerate(header) if pattern.match(h)), None)
    t_col = time_column(header)
    f_col = None if t_col is not None else next(
        (i for i, h in enumerate(header) if h.lower() == "frame"), None)
    clock = [c for c in (t_col, f_col) if c is not None]
    used = clock + [c for cs in cols.values() for c in cs] + [c for c in like.values()
                                                             if c is not None]
    block = numeric_block(path, body, header, n_head, sensor_map.missing_code, used)
    if t_col is not None:
        times = block[:, 0] * sensor_map.seconds_per_time_unit
    elif sensor_map.rate_hz is None:
        raise RecordingError(path, f"no time column: the map {sensor_map.path} must give "
                             "'rate_hz'", field="time")
    else:
        frames = block[:, 0] if f_col is not None else np.arange(len(body), dtype=float)
        times = frames / sensor_map.rate_hz
    check_times(path, times, header[clock[0]] if clock else "row order")
    threshold = (DEFAULT_LIKELIHOOD if sensor_map.likelihood_threshold is None
                 else sensor_map.likelihood_threshold)
    sensors, dropped = {}, {}
    for name, cs in cols.items():
        xy = block[:, [used.index(c) for c in cs]] * sensor_map.metres_per_unit
        if like[name] is not None:
            low = ~(block[:, used.index(like[name])] >= threshold)
            xy[low] = np.nan
            dropped[name] = int(low.sum())
        sensors[name] = xy
    return Recording(times=times, sensors=sensors, source=str(path),
                     rate_hz=sensor_map.rate_hz or rate_from_times(times), format="points",
                     notes={"below_likelihood": dropped, "likelihood_threshold": threshold})
