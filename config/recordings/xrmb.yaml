# Sensor map of the Wisconsin x-ray microbeam database (XRMB) .txy files:
#   vocaltract import xrmb FILE.txy --palate SPEAKER_pal.dat --out DIR
# Format of a map: vocaltract.io.recordings.sensor_map. Source of the layout: Westbury, J. R.
# (1994), X-ray microbeam speech production database user's handbook, version 1.0,
# University of Wisconsin: eight pellets in a fixed order, micrometres, the time in ms,
# 1000000 for an untracked pellet; the head frame is already corrected and midsagittal,
# its origin the maxillary incisor tip (so the upper incisor is at [0, 0]), x along the
# maxillary occlusal plane, anterior positive, y superior.
description: Wisconsin XRMB pellets (UL LL T1-T4 MNI MNM)
format: xrmb
unit: um
time_unit: ms
missing_code: 1000000
sensors:
  UL: {role: lip}          # upper lip
  LL: {role: lip}          # lower lip
  T1: {role: tongue}       # tongue pellets, tip (T1) to dorsum (T4)
  T2: {role: tongue}
  T3: {role: tongue}
  T4: {role: tongue}
  MNI: {role: incisor}     # mandibular incisor: the model's MN
  MNM: {role: mandible}    # mandibular molar
head_frame:
  axes: [x, y]
upper_incisor: [0, 0]
