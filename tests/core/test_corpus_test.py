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
