# Physical and numerical parameters of the model (SI units).
# Each entry: value, and where it comes from. "paper" = Sanguineti, Laboissiere & Ostry,
# JASA 103(3):1615-1627, 1998. Muscle Table I values are in config/muscles.yaml and
# the speaker-PB geometry in data/pb_geometry.yaml.

gravity_m_per_s2: 9.81            # standard gravity, directed along -y of the model frame

tongue:
  youngs_modulus_pa: 6200.0       # paper Sec. I A (passive muscle tissue, Duck 1990)
  poisson_ratio: 0.49             # paper Sec. I A (Hashimoto & Suga 1986)
  density_kg_per_m3: 1040.0       # paper Sec. I A (Duck 1990)
  mass_kg: 0.1                    # paper Sec. I A; fixes the plane-strain width
  # Q4 volumetric integration (vocaltract.physics.fem): "full" (2 x 2 Gauss) or "mean_dilatation"
  # (B-bar). "full" locks at nu = 0.49: on Lame's thick cylinder (tests/core/test_fem.py) a
  # 4 x 8 mesh gives 86 % of the exact displacement (mean_dilatation 99 %), and the tongue's
  # lowest FE modes (attached nodes held, no muscles) are 7.3, 15.9, 20.5 Hz instead of 6.4,
  # 13.2, 15.3 Hz. Kept "full": the fitted corpus and the command bases were derived with it
  # (mean_dilatation changes the statics, hence needs a refit), and the softer element is less
  # stable, not more (see muscle.viscosity_time_s).
  volumetric_integration: full
  # Tongue mass matrix: "consistent" (Appendix, T_t) or "lumped" (row sums); lumping changes
  # the growth rates of the least stable modes by at most 1.4 /s (vocaltract stability).
  mass_matrix: consistent
  # Viscosity of the "viscoelastic continuum" (Sec. I A) is not given in the paper.
  # Choice: stiffness-proportional Rayleigh damping D = beta*K (no mass-proportional part,
  # so rigid motion with the jaw is undamped). beta = 2 ms gives a damping ratio
  # zeta = beta*omega/2 of 0.05 at the lowest FE mode of the tongue (7.3 Hz with the attached
  # nodes held and no muscles; then 15.9, 20.5, 28.7 Hz), 0.2 at 36 Hz and > 1 above 160 Hz
  # (1000 rad/s). It cannot replace the fibre viscosity of `muscle` (see there): even 0.4 s
  # leaves every posture unstable.
  rayleigh_beta_s: 0.002

contact:
  # Palate/pharynx contact (Sec. I A): elastic penalty along the wall normal, frictionless.
  # Stiffness per tongue node; not given in the paper. 5 kN/m keeps penetration at ~1 mm
  # for the ~5 N per node that the tongue muscles can press against the palate.
  stiffness_n_per_m: 5000.0
  rounding_m: 0.0002              # depth over which the penalty force rounds in (C1 onset)
  cutoff_m: 0.02                  # nodes farther than this behind a wall segment are ignored
  wall_extension_m: 0.05          # the traced wall is continued this far past both ends

jaw:
  mass_kg: 1.0                    # paper Sec. I B (Laboissiere et al. 1996)
  inertia_about_condyle_kg_m2: 0.0042   # paper Sec. I B

hyoid:
  mass_kg: 0.1                    # paper Sec. I B
  inertia_about_com_kg_m2: 2.8e-5 # paper Sec. I B (U-shape, 3 cm long, radius 1.5 cm)

larynx:
  mass_kg: 0.1                    # paper Sec. I B (point mass, vertical motion only)

muscle:
  reflex_delay_s: 0.015           # paper eq. (1), d
  mu_s: 0.07                      # paper eq. (1), velocity sensitivity of the threshold
  c_per_m: 112.0                  # eq. (2) form parameter: 0.112 /mm (Payan-Perrier lineage;
                                  # Laboissiere et al. 1996; not given in the paper)
  force_filter_tau_s: 0.015       # paper Sec. I C: critically damped 2nd order, 15 ms
  # Tissue viscosity along each macro-fibre, in parallel with the muscle: b = eta c rho (N s/m),
  # i.e. eta (s) times the fibre's reflex stiffness at threshold, rho c (eq. 2 at A = 0+); it
  # resists lengthening and shortening alike. Not in the paper, whose only damping is the
  # reflex (mu) and force-velocity. Why it is needed: a fibre's reflex (eqs. 1-2 with the
  # delay d and the critically damped filter tau) answers a length change dl with the force
  # rho c exp(c A) H(s) dl, H(s) = (1 + mu s) exp(-d s) / (1 + tau s)^2. Between 3.7 and 24 Hz
  # Im H < 0: a negative damping of up to 34.1 ms x rho c (at 9.7 Hz) that stays at threshold,
  # where the force-velocity damping (proportional to the force) vanishes. The tongue's own
  # FE modes (7-36 Hz), the jaw's and the hyoid-larynx' (9-19 Hz) lie in that band, and the
  # fitted postures hold fibres at threshold (eq. 3 pulls lambda onto l), so without this
  # term every posture self-excites: `vocaltract stability --posture standard` (73 postures:
  # rest - 1/2/5 mm, the neutral posture and each command at +-2, +-3 SD, at 0 and 25 %
  # cocontraction, 20 fitted frames) finds +6 to +72 /s at 12-23 Hz, and so it stays with the
  # mean-dilatation (B-bar) element (faster growth at 47 of the 52 postures it solves), a
  # lumped mass, a 10 x hyoid inertia, rho = 25 % f_max (faster at 62 of 71), c / 2 or c / 4
  # (worst still +46, +23 /s) or a tongue tissue damping rayleigh_beta_s up to 0.4 s (+58 /s:
  # the jaw and hyoid modes have no tissue to damp); the same at dt / 4 (within 0.5 /s), so
  # none of it is the integrator's damping.
  # Value: eta = 35 ms, just above max_w(-Im H(iw) / w) = 34.1 ms: the smallest eta with which
  # a fibre at threshold is passive (its reflex and damper absorb energy at every frequency).
  # Measured (`vocaltract stability --posture standard --posture corpus:all
  # --viscosity-time-s S`): with 35 ms all 485 postures (the 73 and all 432 fitted frames)
  # are stable, the least stable at -1.45 /s (frame 456: a slow non-oscillating tongue mode
  # that the viscosity does not change, -1.44 /s at 50 ms), the least stable oscillation at
  # -1.96 /s, 9.8 Hz (frame 14, hyoid); at dt / 4 likewise (-1.44 /s, -1.91 /s). 30 ms leaves
  # 20 fitted frames unstable (up to +0.73 /s, frame 14), 25 ms 12 of the 73 (+3.2 /s). The
  # former 50 ms (J. Neurosci. 29(40):12606, 2009: B = 0.05 K) overdamps: no least stable
  # mode oscillates. What it adds to the Sec. II D lags: docs/results/lags_vs_damping.png
  # (`vocaltract experiments dynamics --damping-sweep`). tests/core/test_stability.py.
  viscosity_time_s: 0.035
  # Passive tension K_p [l - l_rest]^+ (Sec. I C: "passive muscle stiffness"; the paper gives
  # K_p, not the form): the [.]^+ is rounded over this length, w log(1 + exp(x / w)) [m], a
  # choice of this project. Why: with the kink, the static equilibrium F(Q) has a jump of
  # K_p (up to 192 N/m) in its derivative where a fibre passes its rest length, and the
  # fitter's Newton steps (IPOPT) 2-cycle across it: corpus frame 72 (cocontraction cost)
  # ended after 3000 iterations alternating between two points 0.46 scaled units apart,
  # with MH1 0.003 mm short of its rest length. 50 um changes a passive tension by at most
  # K_p w ln 2 = 6.7 mN (CL; 4.5 mN for an MH segment) and only within ~0.2 mm of the
  # rest length.
  passive_rounding_m: 5.0e-5
  # Force-velocity factor F/M = f1 + f2*atan(f3 + f4*v) + f5*v, v = ldot / l_rest [1/s],
  # clipped at 0 (pure shortening cannot push). "fast": the tongue muscles, values of the
  # public Payan-Perrier implementation (MODEL.md). "slow" (jaw, hyoid, larynx muscles):
  # derived as the paper describes (Sec. I C: fast ~ tibialis, slow ~ soleus, Wells 1965):
  # the same curve with its velocity axis compressed by the ratio of maximal shortening
  # velocities, slow/fast ~ 1/2 (Wells 1965: soleus Vmax about half that of fast muscle),
  # i.e. f4 and f5 doubled, so that the slow curve reaches a given force at half the speed.
  force_velocity:
    fast: {f1: 0.80, f2: 0.5, f3: 0.43, f4: 0.5333333333333333, f5: 0.032857142857142856}
    slow: {f1: 0.80, f2: 0.5, f3: 0.43, f4: 1.0666666666666667, f5: 0.06571428571428571}

integrator:
  dt_s: 0.001                     # fixed step; the reflex delay must be a whole number of steps
  # BDF2 (Gear's 2nd-order backward differentiation formula, A-stable, as the paper's Gear
  # method) with a modified Newton iteration; tolerances on the Newton update:
  newton_tol_position_m: 1.0e-8
  newton_tol_angle_rad: 1.0e-7
  newton_tol_force_n: 1.0e-6
  newton_max_iterations: 8
  # Newton matrix kept as a dense inverse below this many unknowns, as the envelope LDL^T
  # factor of the matrix from there on (vocaltract.physics.envelope; both in numba loops, no
  # BLAS/LAPACK threads). Measured with `vocaltract bench sim --json` (us per step, dense /
  # envelope, 2026-12-21, 2-core machine under load, the scaling table): 6x8 (90 DOF)
  # 31.7 / 23.2; 12x16 (370) 168 / 88; 24x32 (1502) 11483 / 504. Since the envelope is
  # assembled in its own numbering (mesh columns first) and its loops vectorise, it wins at
  # every size: 0 (the dense form stays for the delay-free reference variant, whose
  # finite-difference matrix is not symmetric)
  newton_envelope_min_dof: 0
  # Broyden corrections kept with an envelope factor (each costs 4 ndof per solve); once
  # full, the factor is used as it is until the iteration stops contracting and rebuilds it
  newton_max_broyden_updates: 30
