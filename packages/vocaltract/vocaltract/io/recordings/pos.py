"""Carstens AG50x articulograph position files, ``.pos``.

Layout (Carstens Medizinelektronik, AG500/AG501 manuals): little-endian float32, sample after
sample; in each sample, channel after channel, the :data:`VALUES` of a channel: x, y, z
position [mm], the two orientation angles phi, theta [deg], the rms of the position fit and
one extra value: 7 x 4 = 28 bytes per channel and sample. A channel the system lost is NaN.

- AG501 files (and AG500 files written by its later software) begin with a text header: the
  line ``AG50xDATA_V003`` (or another version), a line holding the header's length in bytes
  (the binary data begin at that offset from the start of the file), then ``key=value``
  lines, of which ``NumberOfChannels`` and ``SamplingFrequencyHz`` are read;
- headerless AG500 files are the binary data alone: the channel count and the rate come from
  the map (``channels``, ``rate_hz``; AG500: 12 channels at 200 Hz).

The map's ``source`` of a sensor is its channel number, 1-based (the numbering of Carstens'
software). Positions are kept (in metres, the map's ``unit``, mm by default); angles, rms and
extra are not, but a sample whose rms exceeds the map's ``rms_max`` is missing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vocaltract.errors import RecordingError
from vocaltract.io.recordings.recording import Recording
from vocaltract.io.recordings.sensor_map import SensorMap

VALUES = ("x", "y", "z", "phi", "theta", "rms", "extra")
"""The float32 values of one channel in one sample."""

MAGIC = b"AG50xDATA_V"
"""How a file with a header begins."""


def _header(path, raw: bytes) -> tuple[int, dict[str, str]]:
    """(data offset in bytes, header entries) of a file with a text header."""
    lines = raw[:4096].split(b"\n")
    try:
        offset = int(lines[1].strip())
    except (IndexError, ValueError):
        raise RecordingError(path, "the second header line must be the header length in "
                             "bytes", field="header length") from None
    if not 0 < offset <= len(raw):
        raise RecordingError(path, f"header length {offset} outside the file ({len(raw)} "
                             f"bytes)", field="header length")
    entries = {}
    for line in raw[:offset].split(b"\n")[2:]:
        key, sep, value = line.decode("ascii", "replace").partition("=")
        if sep:
            entries[key.strip()] = value.strip()
    return offset, entries


def read_pos(path: str | Path, sensor_map: SensorMap) -> Recording:
    """Read one ``.pos`` file; (N, 3) positions in metres per sensor of ``sensor_map``."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise RecordingError(path, f"cannot read the file: {exc}") from exc
    if raw.startswith(MAGIC):
        offset, entries = _header(path, raw)
        try:
            channels = int(entries["NumberOfChannels"])
            rate = float(entries["SamplingFrequencyHz"])
        except (KeyError, ValueError) as exc:
            raise RecordingError(path, "the header needs NumberOfChannels=N and "
                                 "SamplingFrequencyHz=F", field=f"header {exc}") from None
        version = raw.split(b"\n", 1)[0].decode("ascii", "replace").strip()
    else:
        if sensor_map.channels is None or sensor_map.rate_hz is None:
            raise RecordingError(path, f"no AG50x header: the map {sensor_map.path} must give "
                                 "'channels' and 'rate_hz' (headerless AG500 layout)")
        offset, channels, rate, version = 0, sensor_map.channels, sensor_map.rate_hz, "AG500"
    per_sample = channels * len(VALUES)
    data = raw[offset:]
    n_values = len(data) // 4
    if len(data) % 4 or n_values % per_sample:
        sample, rest = divmod(n_values, per_sample)
        channel, value = divmod(rest, len(VALUES))
        raise RecordingError(path, f"truncated: {len(data)} bytes of data are not whole "
                             f"samples of {channels} channels x {len(VALUES)} float32",
                             sample, f"channel {channel + 1} {VALUES[value]}")
    if n_values == 0:
        raise RecordingError(path, "no samples")
    block = np.frombuffer(data, dtype="<f4").astype(float).reshape(-1, channels, len(VALUES))
    sensors = {}
    for name, sensor in sensor_map.sensors.items():
        ch = sensor.source
        if isinstance(ch, bool) or not isinstance(ch, int) or not 1 <= ch <= channels:
            raise RecordingError(sensor_map.path, f"expected a channel number 1..{channels}, "
                                 f"got {ch!r}", field=f"sensors.{name}.source")
        xyz = block[:, ch - 1, :3] * sensor_map.metres_per_unit
        if sensor_map.rms_max is not None:
            xyz[block[:, ch - 1, 5] > sensor_map.rms_max] = np.nan
        sensors[name] = xyz
    times = np.arange(len(block)) / rate
    return Recording(times=times, sensors=sensors, source=str(path), rate_hz=rate,
                     format="pos", notes={"pos_version": version, "channels": channels})
