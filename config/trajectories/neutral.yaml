# Every command neutral, no cocontraction (1 s): the commander's default trajectory.
description: Neutral (mean) posture, no cocontraction.
cocontraction: 0.0
segments:
  - kind: hold
    duration_s: 1.0
