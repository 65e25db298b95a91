"""The report is generated from results.json (vocaltract.analysis.experiments.report) and the
ablations attribute a failing claim to the variant in which it holds (.ablations).

The fixture is a small results.json written here with made-up "ours" values; the paper's
numbers in it are the ones the paper publishes (Sec. II A-D), so the test also checks that
each of them appears in the report with its difference.
"""

import json
import re

import pytest

from vocaltract.analysis.experiments import ablations, report
from vocaltract.analysis.experiments.common import comparison

#: The paper's published numbers (Sec. II A-C) and made-up ours.
VARIANCE = {"jaw and larynx commands (regression)": (15.8, 23.9),
            "tongue commands (3 principal components)": (40.5, 47.4),
            "the six commands together": (57.0, 71.3)}
COMPONENTS = {"GG": (2, 2), "SG": (1, 1), "HG": (1, 1), "MH": (2, 1), "VE": (2, 2),
              "IL": (2, 1), "SL": (3, 3), "OP": (1, 1)}
ADDITIVITY = {"jaw_protrusion": (3.0, 11.7), "jaw_rotation": (0.8, 1.2),
              "tongue_dorsum": (6.5, 7.6), "tongue_tip": (1.9, 6.1), "tongue_body": (3.8, 4.5)}
COSTS = {"min": (14.0, 3.9), "max": (42.0, 25.6), "mean": (29.5, 13.1)}
CHECKS = {"jaw rotation: MN vertical lag exceeds the tongue nodes' vertical lags (Fig. 9 top)":
          False, "tongue_body: horizontal tongue motion lags less than vertical (Fig. 9 "
          "bottom)": True}


def _done(rows, results=None, figures=()):
    return {"status": "done", "run_time_s": 1.0, "quick": False, "figures": list(figures),
            "results": results or {}, "comparisons": rows,
            "provenance": {"git_commit": "abc123", "date": "2026-12-20T00:00:00Z",
                           "command": "vocaltract experiments all"}}


def _claims_of(add, checks):
    out = {f"Fig. 7 {c}: direction SD within 2 x the paper's":
           {"paper": p, "ours": o, "holds": p / 2 <= o <= 2 * p, "unit": "deg", "numbers": ""}
           for c, (p, o) in add.items()}
    out.update({k: {"paper": "holds", "ours": None, "holds": v, "unit": "", "numbers": ""}
                for k, v in checks.items()})
    return out


@pytest.fixture
def doc():
    fixed_tip = dict(ADDITIVITY, tongue_tip=(1.9, 2.5))
    variants = [{"name": "baseline", "kind": "model", "what": "as configured", "changes": {},
                 "run": ["additivity", "dynamics"], "claims": _claims_of(ADDITIVITY, CHECKS)},
                {"name": "no palate contact", "kind": "model", "what": "contact off",
                 "changes": {}, "run": ["additivity"], "claims": _claims_of(fixed_tip, {})}]
    abl = {"additivity_factor": 2.0, "variants": variants,
           "attribution": ablations.attribution(variants)}
    exps = {
        "commands": _done([comparison(f"variance of the corpus lambdas explained by {k}", p, o,
                                      "%") for k, (p, o) in VARIANCE.items()]),
        "fibres": _done([comparison(f"{m}: components to 75 % of the variance", p, o)
                         for m, (p, o) in COMPONENTS.items()]),
        "additivity": _done([comparison(f"{c}: SD of the node displacement direction", p, o,
                                        "deg") for c, (p, o) in ADDITIVITY.items()],
                            figures=["fig7_additivity.png"]),
        "costs": _done([comparison(f"angle between corresponding commands, {k}", p, o, "deg")
                        for k, (p, o) in COSTS.items()] +
                       [comparison("angle between TT/TB/TD motion directions, mean", 18.0,
                                   7.3, "deg")]),
        "dynamics": _done([comparison(k, "holds", "holds" if v else "fails")
                           for k, v in CHECKS.items()]),
        "ablations": _done(ablations.attribution_rows(abl["attribution"]), results=abl),
    }
    return {"experiments": exps, "meta": {"written": "2026-12-20T00:00:00Z",
                                          "basis": "b.yaml", "quick": False}}


def _summary_rows(text):
    part = text.split("## Summary", 1)[1].split("\n## ", 1)[0]
    return [ln for ln in part.splitlines() if ln.startswith("| ") and "---" not in ln][1:]


def test_every_published_number_is_in_the_summary_with_its_difference(doc, tmp_path):
    (tmp_path / "results.json").write_text(json.dumps(doc))
    text = report.markdown(json.loads((tmp_path / "results.json").read_text()), tmp_path)
    rows = _summary_rows(text)
    published = list(VARIANCE.values()) + list(COMPONENTS.values()) + \
        list(ADDITIVITY.values()) + list(COSTS.values()) + [(18.0, 7.3)]
    assert len(rows) == len(published) + len(CHECKS)
    for (paper, ours), row in zip(published, rows):
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[2] == report._fmt(paper) and cells[3] == report._fmt(ours), row
        assert float(cells[4]) == pytest.approx(ours - paper, abs=5e-3 * max(1, abs(paper)))
    # the checks of Figs. 8-10 as pass/fail
    assert "**fails**" in rows[-2] and rows[-1].split("|")[6].strip() == "holds"


def test_verdicts_and_sources(doc, tmp_path):
    rows = _summary_rows(report.markdown(doc, tmp_path))
    by_quantity = {r.split("|")[2].strip(): r for r in rows}
    # Fig. 6 counts: equal or not
    assert "| equal |" in by_quantity["GG: components to 75 % of the variance"]
    assert "**differs**" in by_quantity["MH: components to 75 % of the variance"]
    # additivity: within 2x, or the ratio; corpus statistics are attributed to the corpus
    assert "within 2 x" in by_quantity["tongue_body: SD of the node displacement direction"]
    assert "**3.9 x**" in by_quantity["jaw_protrusion: SD of the node displacement direction"]
    assert by_quantity["SG: components to 75 % of the variance"].rstrip(" |").endswith(
        "corpus")
    # a failing claim restored by an ablation names it; one restored by none says so
    assert "holds in ablation: no palate contact" in by_quantity[
        "tongue_tip: SD of the node displacement direction"]
    assert "holds in no ablation" in by_quantity[
        "jaw_protrusion: SD of the node displacement direction"]


def test_report_has_provenance_and_the_ablation_table(doc, tmp_path):
    text = report.markdown(doc, tmp_path)
    assert re.search(r"\| additivity \| abc123 \| 2026-12-20T00:00:00Z \| "
                     r"`vocaltract experiments all` \|", text)
    assert "![fig7_additivity](fig7_additivity.png)" in text
    assert "- Fig. 7 tongue_tip: direction SD within 2 x the paper's: fails as configured; " \
           "holds in the ablation(s) no palate contact (model)" in text
    table = text.split("## Ablations", 1)[1]
    assert "| claim | paper | baseline | no palate contact |" in table
    assert "| Fig. 7 tongue_tip: direction SD within 2 x the paper's | 1.9 | 6.1 (**fails**) " \
           "| 2.5 (holds) |" in table


def test_write_accumulates_entries_and_is_reproducible(doc, tmp_path):
    first = {k: v for k, v in doc["experiments"].items() if k != "dynamics"}
    report.write(tmp_path, first, {"quick": False})
    report.write(tmp_path, {"dynamics": doc["experiments"]["dynamics"]}, {"quick": False})
    saved = json.loads((tmp_path / "results.json").read_text())
    assert set(saved["experiments"]) == set(doc["experiments"])
    assert (tmp_path / "report.md").read_text() == report.markdown(saved, tmp_path)


def test_merge_is_deep_and_leaves_the_base_alone():
    base = {"muscle": {"c_per_m": 112.0, "force_velocity": {"fast": {"f1": 0.8, "f2": 0.5}}},
            "gravity_m_per_s2": 9.81}
    out = ablations.merge(base, {"muscle": {"force_velocity": {"fast": {"f2": 0.0}}},
                                 "gravity_m_per_s2": 0.0})
    assert out == {"muscle": {"c_per_m": 112.0, "force_velocity": {"fast": {"f1": 0.8,
                                                                            "f2": 0.0}}},
                   "gravity_m_per_s2": 0.0}
    assert base["muscle"]["force_velocity"]["fast"]["f2"] == 0.5


def test_additivity_claims_hold_within_the_factor_both_ways():
    rows = [comparison("a: SD", 2.0, 3.9), comparison("b: SD", 2.0, 4.1),
            comparison("c: SD", 2.0, 0.9), comparison("d: SD", 2.0, None)]
    got = ablations.claims("additivity", {"comparisons": rows}, 2.0)
    assert [c["holds"] for c in got.values()] == [True, False, False, False]


def test_figures_are_kept_relative_to_the_results_folder(doc, tmp_path):
    """A results folder written in another checkout (absolute figure paths there) renders
    and stores the same links here: the report does not depend on the checkout's place."""
    (tmp_path / "fig7_additivity.png").write_bytes(b"png")
    elsewhere = "/elsewhere/checkout/docs/results/fig7_additivity.png"
    entry = dict(doc["experiments"]["additivity"], figures=[elsewhere, str(tmp_path / "x.png"),
                                                             "/not/here/fig_missing.png"])
    report.write(tmp_path, {"additivity": entry}, {"quick": False})
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["experiments"]["additivity"]["figures"] == [
        "fig7_additivity.png", "x.png", "/not/here/fig_missing.png"]
    assert "![fig7_additivity](fig7_additivity.png)" in (tmp_path / "report.md").read_text()
