# Parameters of `vocaltract experiments` (packages/vocaltract/vocaltract/experiments/):
# the paper's analyses of Sanguineti, Laboissiere & Ostry (1998), Sec. II and Figs. 5-10.
# Units: SI unless the key says otherwise (sd: standard deviations of a command's factor
# scores; fraction: 0..1; deg). `quick:` entries replace the full ones under --quick (the
# variant the tests run); they are smaller, not different in kind.

# Command basis and fitted corpora (written by `vocaltract derive-commands` / fit-corpus).
# null = the default files data/commands/command_basis_{cost}.yaml and
# data/fits/corpus_{cost}.npz.
inputs:
  basis_cocontraction: null
  basis_force: null
  corpus_cocontraction: null
  corpus_force: null

# Fig. 5 (Sec. II A): each command at -4, 0, +4 SD from the mean lambda ("These outer
# tracings are the extreme positions for each command"), static equilibrium, no
# cocontraction.
commands:
  amplitude_sd: 4.0
  cocontraction: 0.0

# Fig. 6 (Sec. II B): PCA of each muscle's macro-fibre lambdas over the fitted corpus.
fibres:
  variance_threshold: 0.75     # "75% or more of the variance" (Fig. 6, solid lines)
  # Muscles of Fig. 6 and the paper's number of components reaching the threshold (text
  # of Sec. II B); OP is "the jaw opener muscles (anterior digastric and geniohyoid)".
  published_components: {GG: 2, SG: 1, HG: 1, MH: 2, VE: 2, IL: 2, SL: 3, OP: 1}
  max_frames: null             # null = every frame of the corpus
  quick:
    max_frames: 60

# Fig. 7 (Sec. II C): each command applied as a static step from many initial
# configurations. The paper does not say how its initial configurations were chosen
# ("a wide range of initial vocal tract configurations"); ours are command vectors with the
# six commands drawn independently and uniformly in [-range, +range] SD (seeded), no
# cocontraction; the step is +step SD of one command, the other commands unchanged.
additivity:
  n_initial: 20
  initial_range_sd: 2.0
  step_sd: 2.0
  seed: 19980301
  cocontraction: 0.0           # of the initial configurations and the steps (fraction)
  # SD of the direction of the associated node's displacement, deg (Sec. II C).
  published_direction_sd_deg: {jaw_protrusion: 3.0, jaw_rotation: 0.8, tongue_dorsum: 6.5,
                               tongue_tip: 1.9, tongue_body: 3.8}
  # The node associated with each command ("MN for jaw commands, TD for tongue dorsum, TT
  # for tongue tip, TB for tongue body"); larynx height has none (excluded by the paper).
  associated_node: {jaw_protrusion: MN, jaw_rotation: MN, tongue_dorsum: TD,
                    tongue_tip: TT, tongue_body: TB}
  quick:
    n_initial: 3

# Figs. 8-10 (Sec. II D): the test set config/trajectories/sec2d_<command>_<f>hz_<a>sd.yaml
# (0.5 s neutral, 5 s of the cyclic signal, 0.5 s neutral) at two cocontraction levels.
dynamics:
  frequencies_hz: [1.0, 3.0, 5.0]
  amplitudes_sd: [2.0, 3.0]
  cocontractions: [0.0, 0.25]        # "0%, i.e., no cocontraction, and 25%"
  commands: [jaw_rotation, jaw_protrusion, larynx_height, tongue_dorsum, tongue_tip,
             tongue_body]
  # Analysis window [s of trajectory time]: after 1 s of the signal (the start-up transient)
  # to its end: 4 s, a whole number of periods at 1, 3 and 5 Hz.
  window_s: [1.5, 5.5]
  # Fundamental fit (vocaltract.analysis.spectral.fundamental): linear trend (slow settling) and
  # the odd harmonics of the triangle wave up to the 5th in the model, so that neither
  # biases the fundamental.
  trend: true
  n_harmonics: 5
  # In-core records every k-th step of dt (1 ms): 5 = 200 Hz, the simulator's publish rate.
  record_every: 5
  # A coordinate whose fundamental is smaller than this is "not moved" by the command: its
  # lag is reported but not used in the qualitative checks [m].
  min_amplitude_m: 1.0e-4
  # Left out of the lag comparisons (dynamics.unwrap_results): a coordinate whose static
  # effect |x(+A) - x(-A)| / 2 is below min_amplitude_m (its sign is within the noise), or
  # whose lag at the lowest frequency, if that is at most this [Hz], exceeds 90 deg in
  # magnitude (reversed: its slow response goes against its static one). At 1 Hz a
  # low-pass path of the model's time constants (tens of ms) lags by far less than 90 deg.
  reversal_frequency_hz: 1.0
  # Bag vs in-core: largest accepted differences of phase lag [deg] and relative amplitude.
  # The bag run's input is the trajectory sampled on the commander's 10 ms grid and applied
  # from each sample's stamp (ros below), the in-core run's the 1 ms sampled signal; lags
  # are measured against the command the simulator applied (muscle_state lambda projected
  # on the basis) with each run's hold taken into account. What is left is the hold's
  # shape: the responses to a 10 ms and a 1 ms staircase of the (clipped) triangle differ in
  # their harmonics. Measured 2026-12-13: 0.0007 deg and 0.1 % on the --quick trials; over
  # all 72 trials at most 2.6 deg (larynx height, 5 Hz, 3 SD) and 2.2 %.
  bag_tolerance_deg: 3.0
  bag_tolerance_amplitude: 0.05
  # Replay check: the lambda the simulator applied (muscle_state, per 5 ms chunk) integrated
  # again in core from the same start must give the bag's motion; differences are only the
  # integrator's Newton tolerances (config/model.yaml) and the shared model's history.
  replay_tolerance_deg: 0.05
  replay_tolerance_amplitude: 0.001
  # Fig. 10: the trial shown.
  fig10: {command: jaw_rotation, frequency_hz: 3.0, amplitude_sd: 3.0}
  # The ROS run (vocaltract_ros run_dynamics_experiment): the commander holds the initial
  # (neutral) values at the trial's cocontraction for settle_s of simulation time before
  # the trajectory starts (start_delay_s); the simulator starts from the neutral static
  # equilibrium; recording stops margin_s after the trajectory's end. real_time_factor:
  # 1.0 (real time), not 0 (free-run): free-running, the composed nodes starve the
  # commander and the recorder on a 2-core machine (measured: 84 commands instead of 325
  # in 3.25 s of simulation, i.e. a 30-60 ms hold instead of 10 ms, and the last 0.1-1.1 s
  # of the state topics not yet recorded when the bag was finished).
  # commander_rate_hz: the commander's sample grid [Hz]; commander_lead_s: how far ahead of
  # the simulation clock it publishes, stamped [s] (simulator command_timing:=stamp): a
  # tick delayed by load up to that long still delivers every sample before it is due.
  # 100 Hz, not the 200 Hz of the state topics: the executor shared with the recorder then
  # drains the first tick's burst (lead x rate samples) within the settling time (at 200 Hz
  # and 0.5 s it never caught up and every sample was applied late).
  ros:
    commander_rate_hz: 100.0
    commander_lead_s: 0.25
    # the simulator's command_wait_s [s, wall]: a chunk whose sample has not arrived waits
    # for it (lock-step with a commander that load delays beyond its lead).
    command_wait_s: 2.0
    settle_s: 1.0
    real_time_factor: 1.0
    margin_s: 0.5
  # Fig. 9's lags against the fibre viscosity muscle.viscosity_time_s of config/model.yaml
  # (`vocaltract experiments dynamics --damping-sweep`, docs/results/lags_vs_damping.png):
  # the trials above of these commands at each value [s]: 0 (the paper's muscle; every
  # posture self-excites, so its lags are those of the fundamental under a limit cycle),
  # 20-30 ms (around the smallest value at which the trials' postures are stable), the
  # chosen value, the former 50 ms. The linear stability of stability_postures
  # (vocaltract.analysis.stability specs: the range of the trials) marks each value, and the lag
  # added by each value is reported against the smallest one at which they are all stable.
  damping_sweep:
    viscosity_time_s: [0.0, 0.02, 0.025, 0.03, 0.035, 0.05]
    commands: [jaw_rotation, tongue_body]
    stability_postures: [neutral, neutral@25, jaw_rotation-3, jaw_rotation+3, tongue_body-3,
                         tongue_body+3, jaw_rotation-3@25, jaw_rotation+3@25, tongue_body-3@25,
                         tongue_body+3@25]
  # Fig. 10's lags split along the path (vocaltract.analysis.experiments.lagsplit): the
  # activation's lag behind the command (the reflex loop), the force filter's, the
  # force-velocity and passive tension's, and the jaw's rotation behind the muscles' torque
  # on it (the mechanics), for this command and amplitude at each level [fraction] and the
  # frequencies above, with the jaw's linearised muscle stiffness and damping.
  lag_split: {command: jaw_rotation, amplitude_sd: 3.0, cocontractions: [0.0, 0.25, 0.5]}
  quick:
    frequencies_hz: [5.0]
    amplitudes_sd: [2.0]
    cocontractions: [0.0, 0.25]
    commands: [jaw_rotation, tongue_body]
    lag_split: {command: jaw_rotation, amplitude_sd: 2.0, cocontractions: [0.0, 0.25]}
    damping_sweep:
      viscosity_time_s: [0.0, 0.035]
      commands: [jaw_rotation]
      stability_postures: [neutral]
    # quick: the trial is cut to 3 s of signal (0.5 s neutral + 3 s); window 1.5-3.5 s
    # (10 periods at 5 Hz, after 1 s of start-up as the full analysis)
    duration_s: 3.5
    window_s: [1.5, 3.5]

# Sec. II A, second cost function: commands derived from the corpus fitted with the
# squared-force cost compared with those of the cocontraction cost, eq. (3).
costs:
  amplitude_sd: 4.0                    # motion directions from -4 to +4 SD (as Fig. 5)
  nodes: [TT, TB, TD]
  published_lambda_angle_deg: {min: 14.0, max: 42.0, mean: 29.5}
  published_motion_angle_mean_deg: 18.0

# Ablations (vocaltract.analysis.experiments.ablations): each variant removes or changes one
# element and re-runs the experiments it names; a claim that fails as configured and holds
# in a variant is caused by that element. Claims: each additivity SD (Fig. 7) within
# additivity_factor x the paper's (the target of issue 17), and the Sec. II D checks.
# model: overrides of config/model.yaml (merged at every depth); config: overrides of this
# file; basis: force = the force-cost basis (the same corpus, the other fit criterion).
# kind: what the variant changes: an element of the model, of our protocol (what the paper
# does not state: Fig. 7's sampling and step, the cocontraction level), or the corpus side.
ablations:
  additivity_factor: 2.0
  variants:
    - {name: baseline, kind: model, what: the model and protocol as configured,
       experiments: [additivity, dynamics]}
    - {name: no palate contact, kind: model, what: "contact.stiffness_n_per_m 0 (the tongue passes
         through the palate and pharynx walls)", model: {contact: {stiffness_n_per_m: 0.0}},
       experiments: [additivity, dynamics]}
    - {name: no passive tension, kind: model, what: "muscle.passive_tension_scale 0 (a factor on Table I's K_p of
         MH, OP, RE; physics.kernel.build_kernel): passive tension off", model: {muscle: {passive_tension_scale: 0.0}},
       experiments: [additivity, dynamics]}
    - {name: no gravity, kind: model, what: gravity_m_per_s2 0, model: {gravity_m_per_s2: 0.0},
       experiments: [additivity, dynamics]}
    # The hyoid held: the corpus has no hyoid (config/fit.yaml bounds it), so its freedom is
    # unobserved. A spring on q_h = [x_Gh, y_Gh, alpha_h] to its rest pose (physics.motion,
    # hyoid_hold_forces; not in the paper). Stiffness chosen by measurement: at the static
    # equilibria of Fig. 7 (20 starts, each with its +2 SD steps) and of each command at +-3 SD
    # (0 and 25 % cocontraction; 154 found free, 155 held), the free hyoid moves up to 11.5 mm /
    # 27.2 deg, held up to 0.43 mm / 0.24 deg (median 0.07 mm / 0.05 deg); in the trial
    # sec2d_jaw_rotation_5hz_3sd_cc25 up to 0.05 mm / 0.08 deg (free: 2.25 mm / 7.9 deg), and
    # MN, TT, TD agree with dt / 4 within 0.004 mm (free: 0.005 mm).
    - {name: hyoid held, kind: model, what: "hyoid.hold_stiffness_n_per_m 1e5 and
         hold_stiffness_n_m_per_rad 20 (a spring holds the hyoid at its rest pose: the unobserved
         hyoid's freedom removed)", model: {hyoid: {hold_stiffness_n_per_m: 100000.0,
         hold_stiffness_n_m_per_rad: 20.0}}, experiments: [additivity, dynamics]}
    - {name: fewer slack fibres, kind: protocol, what: "25 % cocontraction in every posture of Fig. 7
         (more fibres above threshold, fewer switching between slack and active)",
       config: {additivity: {cocontraction: 0.25}}, experiments: [additivity]}
    - {name: small step, kind: protocol, what: "Fig. 7 step 0.5 SD instead of 2 SD (local linearity)",
       config: {additivity: {step_sd: 0.5}}, experiments: [additivity]}
    - {name: narrow range, kind: protocol, what: "Fig. 7 initial configurations within +-1 SD instead of
         +-2 SD", config: {additivity: {initial_range_sd: 1.0}}, experiments: [additivity]}
    - {name: force-cost basis, kind: corpus, what: "the command basis of the force cost (corpus fitted
         with the other criterion)", basis: force, experiments: [additivity, dynamics]}
    - {name: no force-velocity, kind: model, what: "muscle.force_velocity factor 1 at every velocity
         (f1 1, f2..f5 0)", model: {muscle: {force_velocity: {
         fast: {f1: 1.0, f2: 0.0, f3: 0.0, f4: 0.0, f5: 0.0},
         slow: {f1: 1.0, f2: 0.0, f3: 0.0, f4: 0.0, f5: 0.0}}}}, experiments: [dynamics]}
    - {name: no fibre viscosity, kind: model, what: "muscle.viscosity_time_s 0 (the paper's muscle; every
         posture self-excites, lags are those of a limit cycle's fundamental)",
       model: {muscle: {viscosity_time_s: 0.0}}, experiments: [dynamics]}
    - {name: cocontraction 50 %, kind: protocol, what: "Sec. II D at 0 and 50 % cocontraction instead of 0
         and 25 %", config: {dynamics: {cocontractions: [0.0, 0.5]}}, experiments: [dynamics]}
  # names of the variants the reduced variant (--quick) runs
  only: null
  quick:
    only: [baseline, no palate contact]

# Bootstrap over the corpus's sentences (vocaltract.analysis.experiments.bootstrap): bases
# derived from n_bases resamples (sentences drawn with replacement), seeded; the model-side
# figures of each with their 95 % percentile intervals.
# dynamics_commands: the Sec. II D trials run on each basis (jaw rotation: the Fig. 9 top
# and Fig. 10 checks, 12 trials; the tongue commands: their horizontal-vertical checks,
# Fig. 9 bottom, 12 trials each).
bootstrap:
  n_bases: 20
  seed: 28
  dynamics_commands: [jaw_rotation, tongue_body, tongue_dorsum, tongue_tip]
  quick:
    n_bases: 2
