# French-like vowel sequence /a i u e o/ then jaw cycles on /a/ (10.0 s): the demo.
# Postures are in command space [SD units] with the sign convention of README.md (positive
# jaw_rotation = opening, positive tongue_body = forward, positive tongue_dorsum = arched/high,
# positive tongue_tip = raised, positive larynx_height = raised, positive jaw_protrusion =
# forward). They are plausible choices, not fits to the x-ray corpus.
description: >-
  Vowel sequence /a/ /i/ /u/ /e/ /o/ (1.2 s each, 0.3 s cosine transitions), then six
  jaw opening-closing cycles (3 Hz, 1.5 SD) about /a/, then back to neutral.
cocontraction: 0.0
segments:
  - kind: hold                   # neutral (mean) posture
    duration_s: 0.5
  - kind: targets
    transition: cosine
    targets:
      - name: a                  # jaw open, tongue low and back
        duration_s: 1.2
        transition_s: 0.3
        commands: &a {jaw_rotation: 2.0, tongue_body: -1.5, tongue_dorsum: -1.5,
                      tongue_tip: -0.5, larynx_height: -0.3}
      - name: i                  # jaw closed, tongue body forward, dorsum high
        duration_s: 1.2
        transition_s: 0.3
        commands: {jaw_rotation: -1.0, tongue_body: 2.0, tongue_dorsum: 2.0,
                   tongue_tip: 0.5, larynx_height: 0.5}
      - name: u                  # jaw nearly closed, body back, dorsum high, larynx low
        duration_s: 1.2
        transition_s: 0.3
        commands: {jaw_rotation: -0.5, tongue_body: -2.0, tongue_dorsum: 2.0,
                   tongue_tip: -1.0, larynx_height: -1.0}
      - name: e                  # half-closed front vowel
        duration_s: 1.2
        transition_s: 0.3
        commands: {jaw_rotation: 0.0, tongue_body: 1.5, tongue_dorsum: 1.0,
                   tongue_tip: 0.3, larynx_height: 0.3}
      - name: o                  # half-closed back vowel
        duration_s: 1.2
        transition_s: 0.3
        commands: {jaw_rotation: 0.5, tongue_body: -1.5, tongue_dorsum: 0.8,
                   tongue_tip: -0.5, larynx_height: -0.8}
  - kind: ramp                   # back to /a/
    duration_s: 0.3
    commands: *a
  - kind: cyclic                 # /a a a .../: jaw cycles about the /a/ posture
    duration_s: 2.0
    commands:
      jaw_rotation: {frequency_hz: 3.0, amplitude_sd: 1.5, phase_deg: 0.0}
  - kind: ramp                   # to neutral
    duration_s: 0.7
    commands: {}
  - kind: hold
    duration_s: 0.5
