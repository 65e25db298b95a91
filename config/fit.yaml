# Per-frame static inversion (vocaltract.inversion.fit, paper Sec. II A). SI units.
# Every number here is a modelling or solver choice of this project (the paper gives none);
# the reason is written next to it.

contour:
  # Success criterion (issue 16, the paper's "nodes on the upper side of the tongue mesh lay
  # on the empirically observed tongue contour"): every upper-surface node within this
  # distance of the observed contour polyline [m].
  node_tolerance_m: 0.0005
  # The solver puts the nodes on the contour polyline with its corners rounded by quadratic
  # Bezier arcs of this half-length [m] (at most 0.4 of the shorter adjacent segment): a
  # smooth curve, as the solver needs, that stays within 0.25 r sin(turn) of the polyline
  # (< 0.13 mm for turns up to 30 deg, 0.22 mm at 60 deg). A cubic spline through the
  # points was tried first: it departs from the polyline by up to 1.04 mm between points
  # (median over the corpus frames 0.49 mm, 251 of 519 frames > 0.5 mm), and 10 of the 37
  # frames left approximate in a first corpus pass had every node on the spline but one
  # more than 0.5 mm from the polyline.
  corner_radius_m: 0.001
  # Windows of the first (root) and last (tip) upper nodes along the contour, as fractions
  # of its arc length [-]. The paper constrains only that the nodes lie on the contour, so
  # both slide freely, in order, like the nodes between (issue 16; until then the tip was
  # pinned to the contour's front end and the root kept to its first quarter). Measured on
  # the corpus (cocontraction cost, successful frames, fit-corpus of issue 16): the tip
  # sits at 0.869-1.000 of the contour (1st percentile 0.891, median 1.000) and the root at
  # 0.000-0.302 (99th percentile 0.264, median 0.124), so no window is needed to keep them
  # at their ends of the tongue.
  first_node_fraction: [0.0, 1.0]
  last_node_fraction: [0.0, 1.0]
  # Neighbouring upper nodes are at least this fraction of the rest spacing apart along the
  # contour [-]: 0, i.e. only in order (the paper imposes no spacing). Measured: without a
  # minimum the closest neighbours of any successful corpus fit are 0.030 of the contour
  # length apart (about 3.5 mm; median spacing 0.13): the tongue's elasticity keeps them
  # apart.
  min_gap_fraction_of_rest: 0.0
  # Every fibre segment with a free tongue node at an end stays at least this long [m]
  # (52 segments; the shortest is 5.05 mm at rest). Not in the paper; needed because a fibre
  # at a fixed force can pull a free node straight onto the neighbouring point of its path,
  # where the fibre's direction and so the equilibrium equations are singular, and the
  # linear tongue FE does not stop it (the MH4 collapse of issue 4's stop 12). Measured:
  # without it, on corpus frame 105 the nearest program ended with HG1 (10.8 N) holding
  # node 4 0.065 mm from its hyoid point, the equilibrium violated by 3-9 N after 300
  # iterations with every nearest-mode weight tried; with it that frame fits (and frames
  # 105-108, none of which had fitted since issue 4, do). The bound is active in 133 of the
  # 494 successful corpus fits (cocontraction cost): the solutions press fibres onto the
  # tongue's floor nodes, a pathology of the model (linear FE) that this bound limits.
  # 0.5 mm was tried: 492 successes (one frame failed) against 494; 4 frames fit only with
  # 0.5 mm and 6 only with 1 mm (the warm-started chains take other paths).
  min_segment_length_m: 0.001

equilibrium:
  # Success requires max |generalised force| <= this fraction of the largest generalised
  # force term (passive elastic + gravity, contact, muscles) at the solution [-]
  # (issue 4 and 16: 1e-6).
  relative_tolerance: 1.0e-6
  # Forward finite-difference steps of dF/dQ where it is not analytic (the bones' columns
  # and each tongue node's palate contact; linear in the forces a): translation [m],
  # rotation [rad]. Truncation ~ step * dK/dQ, round-off ~ 1e-16 * F / step: both < 1e-7 N.
  fd_step_m: 1.0e-8
  fd_step_rad: 1.0e-7
  # Step of the directional difference that gives the equilibrium rows' part of the
  # Hessian of the Lagrangian (vocaltract.inversion.fit_nlp): dF/dQ is differenced along the
  # multipliers scaled to this largest displacement [m or rad]. Measured against central
  # differences of the Lagrangian's gradient at a displaced pose (tests/core/test_fit.py):
  # relative error 4e-7 on the tongue block, 2-3e-4 on the bones' (their dF/dQ columns are
  # themselves forward differences), well inside what Newton's method needs.
  hessian_step_m: 1.0e-6

# Bony poses accepted as anatomically plausible; unobserved bony DOF are bounded to these
# ranges during the fit and every result is checked against them. Adult speaker PB
# (female), model frame, relative to the rest pose (Q of the rest geometry):
#   jaw_x0: condyle translation along the articular eminence: 0 at rest (occlusion),
#     forward up to ~ 15 mm at full opening; 5 mm of retrusion because the corpus adds
#     +-3 mm (3 SD) of horizontal incisor protrusion, retrusion included (Ostry & Munhall 1994 report
#     speech jaw translations of a few mm; mouth opening of adults brings the condyle to the
#     eminence, 10-20 mm).
#   jaw_rotation: 0 at occlusion, opening negative: speech openings stay below ~ 15 deg,
#     maximal opening ~ 30 deg; 5 deg of overclosure is a margin for tracing noise.
#   hyoid (issue 15, item 4): the paper observed the hyoid in every frame; the Maeda stand-in
#     corpus has none, so the hyoid is unobserved. Published speech data bound it:
#     - VocalTractLab's speaker JD3 (P. Birkholz; file JD3.speaker of
#       github.com/TUD-STKS/VocalTractLabBackend-dev, commit ffd7983), whose vowel and
#       consonant shapes are fitted to MRI of one adult speaker: the hyoid's horizontal
#       parameter HX spans 0.00-1.00 cm over its shapes (/2/, /a/-raw 0.0 ... /i/, /u/ 1.0)
#       and its vertical one HY -6.00 ... -3.90 cm (/u/, /Y/ ... /E:/); the larynx hangs from
#       the hyoid (HY moves both), i.e. the hyoid's height follows the larynx's;
#     - MRI of sustained /a/, /i/ at three F0 levels, 2 male speakers (book chapter
#       doi:10.4324/9780203782989-23, Taylor & Francis, ISBN 9781134953547; abstract): "tight
#       hyoid-larynx linkage", the tongue root and hyoid more advanced in /i/ than in /a/;
#     - videofluorography of reading (Hiiemae et al. 2002, Arch. Oral Biol. 47:11-27,
#       doi:10.1016/S0003-9969(01)00092-9, 10 adults): the hyoid moves continuously in speech,
#       irregularly and not linked to the jaw.
#     So: hyoid_dx within +-5 mm (JD3's 10 mm span of HX, centred on the rest pose, PB's mean
#     configuration), hyoid_dy kept within +-15 mm (JD3's 21 mm span of HY includes the
#     larynx lowering that the corpus observes as larynx height) and bound through
#     hyoid_larynx below; hyoid_angle: none of these sources gives a hyoid rotation (JD3 has
#     no rotation parameter), kept at +-20 deg (the paper, Fig. 5: the larynx command has
#     "little effect on hyoid orientation").
#     Before (2026-12-13): +-15 mm in x and y and no relation; the fitted corpus then put the
#     hyoid 8.5 mm above its rest height (median; p95 14.9 mm, at the bound) while the larynx
#     stayed at +0.5 mm (correlation -0.16), and 5.0 mm forward (p95 11.9 mm).
#   larynx_height: +-20 mm covers speech larynx movements (Maeda's larynx parameter spans
#     about +-8 mm at +-3 SD).
plausible:
  jaw_x0_m: [-0.005, 0.015]
  jaw_rotation_rad: [-0.52, 0.09]
  hyoid_dx_m: [-0.005, 0.005]
  hyoid_dy_m: [-0.015, 0.015]
  hyoid_angle_rad: [-0.35, 0.35]
  larynx_dy_m: [-0.02, 0.02]

# The hyoid follows the larynx vertically (sources above): an unobserved hyoid's height,
# relative to rest, is slope x the larynx height's (relative to rest) +- tolerance_m, when
# the larynx is observed (always, in the corpus; vocaltract.inversion.fit.hyoid_height_range: the
# fitter bounds the hyoid's height to it, and such a result is checked against it). With an
# unobserved larynx the relation is not applied. slope 1: the larynx hangs from the hyoid
# (JD3). Measured (cold fits of corpus frames 5, 31, ..., 499, every 26th, the model of
# issue 15): 15 of 20 succeed with the previous bounds (+-15 mm, no relation), 12 of 20
# with these. tolerance_m [choice]: none of the sources gives one ("tight" linkage, a
# rigid one in JD3); 3 mm lets the model's thyrohyoid (14.4 mm from the hyoid to the larynx
# point at rest) shorten or lengthen by about a fifth. null disables the relation.
hyoid_larynx:
  slope: 1.0
  tolerance_m: 0.003

validation:
  # Input checks of an observation (FitInputError): minimum number of contour points [-],
  # maximum penetration of a contour point behind the palate/pharynx wall [m] (Maeda's
  # contours are clipped at the wall, so 0; 3 mm allows tracing noise) and maximum
  # distance from the wall [m] (the corpus' largest is 31 mm; 60 mm is well outside the
  # oral cavity).
  min_points: 5
  max_wall_penetration_m: 0.003
  max_wall_distance_m: 0.06
  # An observed incisor and an observed jaw pose must agree to this distance [m].
  incisor_jaw_consistency_m: 0.001

solver:
  # The production solver (fit-frame, fit-corpus, fit-audit, fit-heldout, the fitter node).
  default: ipopt_exact
  # Nearest mode (no configuration meets the equalities): the cost is the upper nodes'
  # squared distance to the contour (mm^2) plus this weight times the muscle cost (in its
  # optimiser unit, ~1 at typical fits) so that the forces are unique [-]: small, so that
  # the distance dominates. Measured on four approximate frames (148, 149, 294, 381): the
  # largest node distance is the same within 0.01 mm for 1e-4, 1e-3 and 1e-2 but on one
  # frame where 1e-3 lands in another local minimum (1.74 against 1.29 mm).
  nearest_cost_weight: 1.0e-3
  # Solver variants: `name` (casadi nlpsol plugin), `options` for every solve, `warm` added
  # when starting from the previous frame's solution and multipliers. IPOPT's option names.
  variants:
    # Production: IPOPT (MUMPS) with the exact Hessian. tol 1e-8 on the scaled KKT error;
    # constraints to 1e-9 N (the criterion's 1e-6 relative is ~1e-6 N on the corpus);
    # max_iter 300: successful corpus solves take 13 iterations (median; p90 43), so a
    # frame that needs more goes on to the nearest program. Warm start (measured on frames
    # 112-139 against the defaults): the previous solution with its multipliers, barrier
    # parameter started at 1e-6 with the adaptive update, and the start pushed at most 1e-9
    # into the bounds: 6 iterations median against 24 from the previous x alone with the
    # cold options (IPOPT's default mu_init 0.1).
    ipopt_exact:
      name: ipopt
      options:
        tol: 1.0e-8
        constr_viol_tol: 1.0e-9
        max_iter: 300
      warm:
        warm_start_init_point: "yes"
        mu_init: 1.0e-6
        mu_strategy: adaptive
        warm_start_bound_push: 1.0e-9
        warm_start_bound_frac: 1.0e-9
        warm_start_slack_bound_push: 1.0e-9
        warm_start_slack_bound_frac: 1.0e-9
        warm_start_mult_bound_push: 1.0e-9
    # For bench fit: the same with IPOPT's limited-memory (L-BFGS) Hessian, and casadi's SQP
    # with qpOASES and the exact Hessian regularised to convexity. Iteration limits are
    # lower so that the benchmark finishes (neither converges within them on most frames).
    ipopt_lbfgs:
      name: ipopt
      options:
        hessian_approximation: limited-memory
        tol: 1.0e-8
        constr_viol_tol: 1.0e-9
        max_iter: 200
      warm:
        warm_start_init_point: "yes"
        mu_init: 1.0e-6
        mu_strategy: adaptive
        warm_start_bound_push: 1.0e-9
        warm_start_bound_frac: 1.0e-9
        warm_start_slack_bound_push: 1.0e-9
        warm_start_slack_bound_frac: 1.0e-9
        warm_start_mult_bound_push: 1.0e-9
    sqp_qpoases:
      name: sqpmethod
      options:
        qpsol: qpoases
        qpsol_options: {printLevel: none, error_on_fail: false}
        convexify_strategy: regularize
        max_iter: 50
        tol_pr: 1.0e-9
        tol_du: 1.0e-6
        error_on_fail: false

benchmark:
  # `vocaltract bench fit`: the solver variants timed in one run (with the production one).
  solvers: [ipopt_exact, ipopt_lbfgs, sqp_qpoases]
