"""Real recordings in: readers of EMA, x-ray microbeam and point-table files, the head frame,
and the registration to the model frame (issue 27, parts 1 and 2).

One module per idea:

- :mod:`.recording`: :class:`Recording`, the type every reader returns (times (N,) s, per
  sensor an (N, 3) or (N, 2) array in metres in the recording's frame, NaN = missing), and
  the handling of missing samples (``skip`` or ``interpolate`` short gaps);
- :mod:`.sensor_map`: the sensor map YAML (names, roles, units, head frame), documented
  there;
- readers, one per format: :mod:`.pos` (Carstens AG50x), :mod:`.tsv` (NDI Wave / generic
  EMA), :mod:`.xrmb` (Wisconsin XRMB ``.txy``), :mod:`.points` (point tables, DeepLabCut),
  sharing :mod:`.text_table`;
- :mod:`.head`: head-movement correction (Kabsch) and the midsagittal / occlusal plane;
- :mod:`.registration`: the similarity to PB's palate and upper incisor, the transform file;
- :mod:`.importer`: ``vocaltract import``, which writes the frames, the registration and the
  sequence file.

Fitting the imported points (issue 27, part 3) is not here yet.
"""

from vocaltract.io.recordings.recording import Recording, handle_missing  # noqa: F401
from vocaltract.io.recordings.sensor_map import SensorMap, load_sensor_map  # noqa: F401
