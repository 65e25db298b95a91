"""The whole procedure of paper Sec. II A from the corpus fits to the command basis
(:class:`vocaltract.control.commands.CommandBasis`): the two-step factor analysis of the
fitted lambdas (:mod:`vocaltract.inversion.factors`: regression on the bony DOF, PCA of the
residual, the tongue PCs named by their effects) and the cocontraction direction checked on
the nonlinear model (:mod:`vocaltract.inversion.cocontraction`); :func:`derive_basis`
returns the basis with the diagnostics that ``derive-commands``
(:mod:`vocaltract.inversion.derive`) reports.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vocaltract.control.commands import ALL_COMMANDS, COMMANDS, CommandBasis
from vocaltract.inversion.cocontraction import CocontractionDirection, checked_cocontraction
from vocaltract.inversion.factors import (IDENTIFY_AMPLITUDE_SD, PAPER_VARIANCE,
                                          TONGUE_COMMANDS, FactorAnalysis, bony_predictors,
                                          identify_tongue_commands, static_posture,
                                          tongue_effects, two_step_factor_analysis)


@dataclass
class DerivedBasis:
    """The basis plus the diagnostics ``derive-commands`` reports: the cocontraction
    direction's derivation (:class:`CocontractionDirection`), the walk to its 100 % level
    (:func:`vocaltract.inversion.cocontraction.cocontraction_path`) and the tensions at
    neutral and at :data:`vocaltract.inversion.cocontraction.COCONTRACTION_CHECK_LEVELS`
    (:func:`vocaltract.inversion.cocontraction.cocontraction_levels`)."""

    basis: CommandBasis
    analysis: FactorAnalysis
    pc_of_command: tuple[int, ...]
    tongue_effects: np.ndarray
    cocontraction: CocontractionDirection
    cocontraction_forces: np.ndarray
    cocontraction_distances: np.ndarray
    cocontraction_motion: np.ndarray
    level_forces: np.ndarray


def derive_basis(model, lambdas: np.ndarray, q: np.ndarray, q_guess: np.ndarray | None = None,
                 provenance: dict | None = None, progress=None) -> DerivedBasis:
    """Run the whole Sec. II A procedure on fitted ``lambdas`` (n, 36) m and configurations
    ``q`` (n, ndof) (successful frames only) and return the command basis.

    ``q_guess`` (ndof,) starts the mean-posture equilibrium (default: mean of ``q``);
    ``progress`` is an optional callable(str) for status lines.
    """
    say = progress or (lambda _msg: None)
    fa = two_step_factor_analysis(lambdas, bony_predictors(model, q))
    q0 = np.mean(q, axis=0) if q_guess is None else q_guess
    say("mean posture (static equilibrium at the mean lambda)")
    q_mean, _, _ = static_posture(model, fa.mean, q0)
    say(f"naming the tongue principal components (+-{IDENTIFY_AMPLITUDE_SD:g} SD equilibria)")
    eff = tongue_effects(model, fa.mean, fa.pc_directions, fa.pc_sd, q_mean)
    pc_of, signs = identify_tongue_commands(eff)
    tongue_dirs = np.array([signs[c] * fa.pc_directions[pc_of[c]] for c in range(3)])
    tongue_sd = np.array([fa.pc_sd[pc_of[c]] for c in range(3)])
    six = np.vstack([fa.regression_directions, tongue_dirs])
    sd = np.concatenate([fa.regression_sd, tongue_sd])
    say("cocontraction direction (linearised at the mean posture) and its 100 % level")
    coco, full, dists, forces, motion, level_forces = checked_cocontraction(
        model, fa.mean, q_mean, six, say)
    v_c = coco.direction
    frac = dict(fa.variance_fraction)
    for name, s in zip(COMMANDS, sd):
        frac[name] = float(s ** 2 / fa.total_variance)
    prov = dict(provenance or {})
    prov.update({
        "method": "two-step factor analysis (Sanguineti et al. 1998, Sec. II A), "
                  "vocaltract.inversion.factors: regression of lambda on jaw opening "
                  "(-alpha_j, rad), "
                  "jaw protrusion (x0, m) and larynx height (m) -> direction = normalised "
                  "coefficient vector, score = |B_k| (x_k - mean), SD = |B_k| std(x_k); PCA of "
                  "the residual -> first 3 PCs named by their +-1 SD effect on TD y, TT y, "
                  "TB x; cocontraction: a direction raising every fibre's static force from "
                  "the mean posture (activations linearised there), " + coco.method +
                  "; full_cocontraction_m = distance at which the first fibre's static force "
                  "reaches f_max",
        "signs": "jaw_rotation + = opening; jaw_protrusion + = forward; larynx_height + = up;"
                 " tongue_dorsum + = TD up; tongue_tip + = TT up; tongue_body + = TB forward",
        "n_frames": int(fa.n_samples),
        "tongue_pc_of_command": {c: int(pc_of[i]) for i, c in enumerate(TONGUE_COMMANDS)},
        "paper_variance_fraction": dict(PAPER_VARIANCE),
    })
    directions = np.vstack([six, v_c])
    assert directions.shape[0] == len(ALL_COMMANDS)
    basis = CommandBasis(tuple(model.fibre_names), fa.mean, directions, sd, float(full),
                         frac, prov)
    return DerivedBasis(basis, fa, pc_of, eff, coco, forces, dists, motion, level_forces)
