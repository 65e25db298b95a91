"""Inversion and the data it works on (paper Sec. II A): the PB-like corpus (``corpus``); the
per-frame static fit (``fit``, the fitter; ``observation``, an observed frame and its fit's
result; ``fit_nlp``, its nonlinear program, on ``equilibrium``, the compiled static
equilibrium, and ``contour_curve``, the observed contour as a smooth curve; ``nlp_solver``,
the program's casadi solver; ``fit_parameters``, ``config/fit.yaml``; the
``fit-frame``/``bench fit`` commands ``fit_cli``); corpus fitting (``fit_corpus``, with the
data's ``provenance``) and its audit (``audit``); the held-out check (``heldout``); the
two-step factor analysis (``factors``), the cocontraction direction (``cocontraction``),
the command basis they make (``command_basis``) and ``derive-commands`` (``derive``).

Imports: ``vocaltract.physics``, ``vocaltract.control`` and the infrastructure (``errors``,
``paths``, ``cluster``, ``figures``); never ``analysis`` or ``io``.
"""
