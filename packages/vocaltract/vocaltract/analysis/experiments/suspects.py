"""Next suspects of the failing claims (issue 28): a rotated command derivation.

The paper's tongue commands are the first three principal components of the lambdas left
after the jaw and larynx regression (Sec. II A). Principal components are one orthogonal
basis of that three-dimensional subspace; any rotation of it spans the same lambdas. If the
tongue tip's Fig. 7 direction SD depends on *which* basis of the subspace is taken, the
derivation's rotation is a suspect. :func:`rotated_basis` rotates the three tongue commands
by Kaiser's varimax criterion, the usual rotation of factor analysis (Kaiser 1958,
Psychometrika 23:187), applied to the loadings ``L = D^T diag(sd)`` (36 x 3, m), which
maximises

    V(R) = sum_j [ mean_i (L R)_ij^4 - (mean_i (L R)_ij^2)^2 ],    R^T R = I,

i.e. makes each rotated command load on few fibres. The rotated loadings ``L R`` give the
new directions (columns normalised) and score SDs (column norms); the variance the three
explain together is unchanged. Each rotated command takes the name of the original one its
direction is closest to (the assignment maximising the summed |cos|), with the sign that
keeps that cosine positive.
"""

from __future__ import annotations

import itertools

import numpy as np

TONGUE = ("tongue_dorsum", "tongue_tip", "tongue_body")


def varimax(loadings: np.ndarray, tol: float = 1e-12, max_iter: int = 1000) -> np.ndarray:
    """The orthogonal rotation R (k, k) maximising the varimax criterion of ``loadings`` (p, k)
    (module docstring), by the SVD iteration of Kaiser's criterion (gamma = 1), until no
    element of R changes by ``tol``."""
    L = np.asarray(loadings, float)
    p, k = L.shape
    R = np.eye(k)
    for _ in range(max_iter):
        Lr = L @ R
        u, _, vt = np.linalg.svd(L.T @ (Lr ** 3 - Lr @ np.diag((Lr ** 2).sum(axis=0)) / p))
        R, last = u @ vt, R
        if np.abs(R - last).max() < tol:       # the rotation no longer changes
            break
    return R


def rotated_basis(basis):
    """``basis`` (:class:`vocaltract.control.commands.CommandBasis`) with its three tongue
    commands varimax-rotated within their subspace (module docstring); the jaw, larynx and
    cocontraction rows and the mean are unchanged."""
    from vocaltract.control.commands import ALL_COMMANDS, COMMANDS, CommandBasis
    rows = [ALL_COMMANDS.index(c) for c in TONGUE]
    sd_rows = [COMMANDS.index(c) for c in TONGUE]
    D = basis.directions[rows]                              # (3, 36)
    L = D.T * basis.sd[sd_rows]                             # (36, 3) m
    Lr = L @ varimax(L)
    sd = np.linalg.norm(Lr, axis=0)
    new = (Lr / sd).T                                       # (3, 36) unit rows
    cos = new @ D.T                                         # (rotated, original)
    best = max(itertools.permutations(range(3)),
               key=lambda perm: sum(abs(cos[i, perm[i]]) for i in range(3)))
    directions, sds = basis.directions.copy(), basis.sd.copy()
    for i, j in enumerate(best):
        sign = np.sign(cos[i, j]) or 1.0
        directions[rows[j]] = sign * new[i]
        sds[sd_rows[j]] = sd[i]
    prov = {**basis.provenance, "rotation": "varimax of the three tongue commands' loadings "
            "(vocaltract.analysis.experiments.suspects.rotated_basis)",
            "rotation_cos_with_original": {TONGUE[j]: float(abs(cos[i, j]))
                                           for i, j in enumerate(best)}}
    return CommandBasis(basis.fibre_names, basis.mean.copy(), directions, sds,
                        basis.full_cocontraction_m, dict(basis.variance_fraction), prov)
