# Cocontraction 0 -> 1 -> 0 with every command neutral (10 s): stiffness without motion.
description: >-
  Commands neutral; cocontraction held at 0 for 0.5 s, ramped to 1 (100 %) over 4 s, held
  for 1 s, ramped back to 0 over 4 s, held for 0.5 s.
segments:
  - kind: hold
    duration_s: 10.0
cocontraction:
  initial: 0.0
  segments:
    - {kind: hold, duration_s: 0.5}
    - {kind: ramp, duration_s: 4.0, value: 1.0}
    - {kind: hold, duration_s: 1.0}
    - {kind: ramp, duration_s: 4.0, value: 0.0}
    - {kind: hold, duration_s: 0.5}
