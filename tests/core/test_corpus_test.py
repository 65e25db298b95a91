"""The corpus explanation's verdicts (vocaltract.analysis.experiments.corpus_test)."""

import math

from vocaltract.analysis.experiments import corpus_test as ct


def _doc(tip_sd, dorsum_score, boot=None):
    doc = {"experiments": {
        "additivity": {"status": "done", "comparisons": [
            {"quantity": "tongue_tip: SD of the TT displacement direction", "paper": 1.9,
             "ours": tip_sd}]},
        "dynamics": {"status": "done", "results": {"checks": [
            {"check": ct.TESTED[1], "passed": dorsum_score.startswith("9/"),
             "score": dorsum_score}]}}}}
    if boot:
        doc["experiments"]["bootstrap"] = {"results": {"figures": boot}}
    return doc


def test_distances_follow_the_definitions():
    figs = ct.claim_figures(_doc(3.8, "6/9"))
    tip = figs["Fig. 7 tongue_tip: direction SD within 2 x the paper's"]
    assert tip["distance"] == math.log(2.0) and tip["holds"]      # exactly 2 x: holds
    assert figs[ct.TESTED[1]]["distance"] == 1 - 6 / 9
    assert not ct.claim_figures(_doc(3.81, "6/9"))[
        "Fig. 7 tongue_tip: direction SD within 2 x the paper's"]["holds"]


def test_verdicts():
    boot = {"fig7 tongue_tip": {"low": 5.0, "high": 20.0},
            f"checks {ct.TESTED[1]}": {"low": 0.4, "high": 0.8}}
    main = _doc(6.1, "5/9", boot)
    claim = "Fig. 7 tongue_tip: direction SD within 2 x the paper's"
    cases = {3.0: "supported",          # within 2 x: holds
             4.5: "supported",          # closer, below the interval's low end
             5.5: "refuted",            # closer, inside the interval
             7.0: "refuted"}            # further away
    for sd, expected in cases.items():
        rows = {r["claim"]: r for r in ct.compare(main, _doc(sd, "5/9"))}
        assert rows[claim]["verdict"] == expected, (sd, rows[claim])
    rows = {r["claim"]: r for r in ct.compare(main, _doc(6.1, "8/9"))}
    assert rows[ct.TESTED[1]]["verdict"] == "supported"      # 8/9 > the interval's 0.8
    rows = {r["claim"]: r for r in ct.compare(main, _doc(6.1, "9/9"))}
    assert rows[ct.TESTED[1]]["verdict"] == "supported"
    assert rows[ct.TESTED[1]]["why"] == "holds on the full-factor corpus"
    rows = {r["claim"]: r for r in ct.compare(main, _doc(6.1, "5/9"))}
    assert rows[ct.TESTED[1]]["verdict"] == "refuted"


def test_varimax_recovers_a_simple_structure_from_a_rotated_one():
    import numpy as np
    from vocaltract.analysis.experiments.suspects import varimax
    simple = np.zeros((9, 3))
    simple[0:3, 0], simple[3:6, 1], simple[6:9, 2] = 1.0, 2.0, 0.5   # one factor per fibre
    a = 0.7
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    mixed = simple @ rot
    back = mixed @ varimax(mixed)
    # the rotation is orthogonal and undoes the mixing up to the factors' order and signs
    r = varimax(mixed)
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.sum(np.abs(back) > 1e-8) == 9                 # one loading per fibre again
    np.testing.assert_allclose(np.sort(np.abs(back).max(axis=0)), [0.5, 1.0, 2.0], atol=1e-9)


def test_rotated_basis_spans_the_same_tongue_subspace_and_variance(tmp_path):
    import numpy as np
    from vocaltract.analysis.experiments.suspects import rotated_basis
    from vocaltract.control.commands import DEFAULT_BASIS_PATHS, load_basis
    b = load_basis(DEFAULT_BASIS_PATHS["cocontraction"], cost="cocontraction")
    r = rotated_basis(b)
    t = slice(3, 6)                                         # the tongue rows (COMMANDS order)
    var = lambda x: np.sum((x.directions[t].T * x.sd[t]) ** 2)
    assert var(r) == np.float64(var(b)) or abs(var(r) - var(b)) < 1e-15
    proj = b.directions[t].T @ b.directions[t]              # projector on the subspace
    np.testing.assert_allclose(r.directions[t] @ proj, r.directions[t], atol=1e-12)
    np.testing.assert_array_equal(r.directions[:3], b.directions[:3])
    np.testing.assert_array_equal(r.directions[6], b.directions[6])
