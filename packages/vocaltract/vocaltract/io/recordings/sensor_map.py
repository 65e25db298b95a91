"""The sensor map: what each sensor of a recording is, its units and its head frame (YAML).

``vocaltract import FORMAT FILE... --map FILE.yaml`` reads it (XRMB has a default,
``config/recordings/xrmb.yaml``). Every entry but ``sensors`` is optional::

    unit: mm                # positions: m, cm, mm or um, or metres per unit (pixels: 1.0e-4)
    time_unit: s            # a time column: s, ms or us
    rate_hz: 250            # where the file gives no rate (headerless AG500 .pos, a point
                            # table without a time column)
    channels: 12            # headerless AG500 .pos: channels per sample
    missing_code: 1000000   # a coordinate value that means "missing" (besides NaN / empty)
    rms_max: 30             # .pos: a sample whose rms exceeds it is missing
    likelihood_threshold: 0.9   # point tables: a point of lower likelihood is missing
    max_gap_s: 0.05         # --missing interpolate fills gaps up to this long [s]
    sensors:                # name in the model's files: role, and where the file has it
      TT: {role: tongue, source: "TT"}     # source: column prefix (tsv, points), pellet (xrmb),
      TB: {role: tongue, source: 2}        # channel number 1, 2, ... (pos); default: the name
      JAW: {role: incisor}
      NAS: {role: reference}
    head_correction:        # 3-D EMA: rigid head movement removed, sample by sample
      references: [NAS, LMA, RMA]          # >= 3 sensors on the skull, not collinear
      sample: 0             # reference pose: this sample of the first file (default 0)
    head_frame:             # recording -> midsagittal plane (x anterior, y superior): one of
      axes: [x, z]          #   signed axes of the recording, e.g. [-y, z] (default [x, y] in 2-D)
      front: [x, y, z]      #   or three points of the occlusal plane (recording units, after
      back: [x, y, z]       #   head correction): front and back on the midline, left to the
      left: [x, y, z]       #   speaker's left; origin at front
      bite_plate: {file: bite.tsv, front: BPF, back: BPB, left: BPL}   # or their mean
                            #   positions in a bite-plate trial read with this map
    upper_incisor: [0, 0]   # upper incisor in the head frame (recording units), where no
                            # sensor has the role upper_incisor (XRMB: the origin)

Roles: ``tongue`` (tongue-surface points, the fitted ones), ``incisor`` (lower incisor /
mandible point, the fit's MN), ``upper_incisor`` (registration anchor), ``larynx`` (its
height is observed), ``lip``, ``mandible``, ``reference`` and ``other`` (kept in the
sequence, not fitted). A relative ``bite_plate.file`` is found beside the map.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from vocaltract.errors import RecordingError

ROLES = ("tongue", "incisor", "upper_incisor", "larynx", "lip", "mandible", "reference",
         "other")
"""The roles a sensor may have."""

UNITS_M = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6}
"""Metres per unit of the named length units."""

TIME_UNITS_S = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
"""Seconds per unit of the named time units."""


@dataclass(frozen=True)
class Sensor:
    """One mapped sensor: its ``role`` (one of :data:`ROLES`) and ``source`` (column prefix,
    pellet name, or 1-based channel number)."""

    role: str
    source: str | int


@dataclass(frozen=True)
class SensorMap:
    """A parsed sensor map (the module docstring gives the YAML); lengths still in the
    recording's units except ``metres_per_unit``."""

    path: str
    sensors: dict[str, Sensor]
    metres_per_unit: float = 1e-3
    seconds_per_time_unit: float = 1.0
    rate_hz: float | None = None
    channels: int | None = None
    missing_code: float | None = None
    rms_max: float | None = None
    likelihood_threshold: float | None = None
    max_gap_s: float | None = None
    references: tuple[str, ...] = ()
    reference_sample: int = 0
    head_frame: dict = field(default_factory=dict)
    upper_incisor: tuple[float, float] | None = None

    def names(self, *roles: str) -> list[str]:
        """Sensor names with one of ``roles`` (all sensors if none given), in map order."""
        return [n for n, s in self.sensors.items() if not roles or s.role in roles]

    def resolve(self, relative: str) -> Path:
        """A path of the map, relative to the map's folder."""
        p = Path(relative).expanduser()
        return p if p.is_absolute() else Path(self.path).parent / p


def _number(path, value, entry, positive=False):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise RecordingError(path, f"expected a number, got {value!r}", field=entry) from None
    if not np.isfinite(v) or (positive and v <= 0):
        raise RecordingError(path, f"expected a {'positive ' if positive else ''}finite number,"
                             f" got {value!r}", field=entry)
    return v


def _unit(path, value, table, entry):
    if isinstance(value, str):
        if value not in table:
            raise RecordingError(path, f"unknown unit {value!r}; expected one of "
                                 f"{', '.join(table)} or a number", field=entry)
        return table[value]
    return _number(path, value, entry, positive=True)


def parse_sensor_map(data, path: str | Path) -> SensorMap:
    """A :class:`SensorMap` from the parsed YAML ``data`` of file ``path``."""
    if not isinstance(data, dict):
        raise RecordingError(path, "a sensor map must be a mapping with a 'sensors' entry")
    known = {"unit", "time_unit", "rate_hz", "channels", "missing_code", "rms_max",
             "likelihood_threshold", "max_gap_s", "sensors", "head_correction", "head_frame",
             "upper_incisor", "format", "description"}
    for key in data:
        if key not in known:
            raise RecordingError(path, f"unknown entry; expected one of {sorted(known)}",
                                 field=str(key))
    raw = data.get("sensors")
    if not isinstance(raw, dict) or not raw:
        raise RecordingError(path, "expected a mapping of sensor names to {role, source}",
                             field="sensors")
    sensors = {}
    for name, spec in raw.items():
        spec = {"role": spec} if isinstance(spec, str) else spec
        if not isinstance(spec, dict) or spec.get("role") not in ROLES:
            raise RecordingError(path, f"expected role one of {', '.join(ROLES)}, got "
                                 f"{spec!r}", field=f"sensors.{name}.role")
        sensors[str(name)] = Sensor(spec["role"], spec.get("source", str(name)))
    opt = {}
    for key in ("rate_hz", "rms_max", "likelihood_threshold", "max_gap_s", "missing_code"):
        if data.get(key) is not None:
            opt[key] = _number(path, data[key], key, positive=key != "missing_code")
    if data.get("channels") is not None:
        opt["channels"] = int(_number(path, data["channels"], "channels", positive=True))
    head = data.get("head_correction") or {}
    refs = tuple(str(r) for r in head.get("references", ()))
    for r in refs:
        if r not in sensors:
            raise RecordingError(path, "not a sensor of the map",
                                 field=f"head_correction.references.{r}")
    if refs and len(refs) < 3:
        raise RecordingError(path, f"a rigid head needs at least 3 reference sensors, got "
                             f"{len(refs)}", field="head_correction.references")
    frame = data.get("head_frame") or {}
    if not isinstance(frame, dict):
        raise RecordingError(path, "expected a mapping (axes, or front/back/left, or "
                             "bite_plate)", field="head_frame")
    ui = data.get("upper_incisor")
    if ui is not None:
        if not isinstance(ui, (list, tuple)) or len(ui) != 2:
            raise RecordingError(path, f"expected [x, y], got {ui!r}", field="upper_incisor")
        ui = tuple(_number(path, v, "upper_incisor") for v in ui)
    return SensorMap(
        path=str(path), sensors=sensors,
        metres_per_unit=_unit(path, data.get("unit", "mm"), UNITS_M, "unit"),
        seconds_per_time_unit=_unit(path, data.get("time_unit", "s"), TIME_UNITS_S,
                                    "time_unit"),
        references=refs, reference_sample=int(head.get("sample", 0)), head_frame=frame,
        upper_incisor=ui, **opt)


def load_sensor_map(path: str | Path) -> SensorMap:
    """Read and check the sensor map YAML at ``path``."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise RecordingError(path, f"cannot read the sensor map: {exc}".splitlines()[0]) \
            from exc
    return parse_sensor_map(data, path)
