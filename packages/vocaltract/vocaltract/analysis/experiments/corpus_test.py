"""The corpus explanation tested (issue 28, Sec. 1): the claims on a second corpus.

Issue 17 attributed the paper's findings that fail in every ablation to the corpus: the
shipped stand-in (``data/corpus/``) drives Maeda's three-factor tongue model, so its fitted
lambdas vary along fewer, more regular directions than PB's x-ray frames. The full-factor
corpus (``data/corpus_full/``, :mod:`vocaltract.inversion.corpus_full`: every TNG and LRX
factor) is the nearest to real frames that Maeda's table allows. The experiments are rerun
on the basis derived from it (``docs/results/corpus_full/``), and each claim's figure is
compared with the shipped corpus's.

A claim's *distance from the paper*: for a Fig. 7 direction SD, ``|ln(ours / paper)|`` (0
when equal; the claim holds within ``ablations.additivity_factor`` f, i.e. distance
<= ln f); for a Sec. II D check, ``1 - k / n``, the fraction of its comparisons that fail
(the paper: 0). The explanation is *supported* for a claim when the claim holds on the
full-factor corpus, or when its figure moves toward the paper by more than a corpus of this
size gives by chance: beyond the 95 % interval of the shipped corpus's bootstrap over
sentences (:mod:`.bootstrap`), on the paper's side. It is *refuted* for a claim when the
figure does not move toward the paper, or moves within that interval (a change that
resampling the shipped corpus's own sentences gives as well).
"""

from __future__ import annotations

import math
from pathlib import Path

#: The subfolder of the results folder with the full-factor corpus's results.
SUBDIR = "corpus_full"

#: The claims of the brief (issue 28: the three that fail in every ablation) first.
TESTED = ("Fig. 7 tongue_tip: direction SD within {f:g} x the paper's",
          "tongue_dorsum: horizontal tongue motion lags less than vertical",
          "jaw rotation: more cocontraction gives smaller MN and TT vertical lags (Fig. 10)")


def claim_figures(doc: dict, factor: float = 2.0) -> dict:
    """``{claim: {ours, paper, distance, holds, text, bootstrap_key}}`` of a results doc:
    the Fig. 7 direction SDs (``additivity``) and the Sec. II D checks (``dynamics``)."""
    exps = doc.get("experiments", {})
    out = {}
    add = exps.get("additivity", {})
    for row in add.get("comparisons", []) if add.get("status") == "done" else []:
        command = row["quantity"].split(":")[0]
        paper, ours = float(row["paper"]), row["ours"]
        if ours is None:
            continue
        dist = abs(math.log(float(ours) / paper))
        out[f"Fig. 7 {command}: direction SD within {factor:g} x the paper's"] = {
            "ours": float(ours), "paper": paper, "distance": dist,
            "holds": dist <= math.log(factor) + 1e-12, "text": f"{float(ours):.2f} deg",
            "bootstrap_key": f"fig7 {command}", "kind": "sd"}
    dyn = exps.get("dynamics", {})
    for c in dyn.get("results", {}).get("checks", []) if dyn.get("status") == "done" else []:
        score = str(c.get("score", ""))
        if "/" not in score:
            continue
        k, n = (int(x) for x in score.split()[0].split("/"))
        if n == 0:
            continue
        out[c["check"]] = {"ours": k / n, "paper": 1.0, "distance": 1.0 - k / n,
                           "holds": bool(c["passed"]), "text": score.split()[0],
                           "bootstrap_key": f"checks {c['check']}", "kind": "check"}
    return out


def verdict(main: dict, full: dict, interval: tuple[float, float] | None) -> tuple[str, str]:
    """(``supported`` | ``refuted``, why) for one claim (module docstring): ``main`` and
    ``full`` entries of :func:`claim_figures`, ``interval`` the shipped corpus's bootstrap
    95 % interval of the figure (None: not bootstrapped)."""
    toward = full["distance"] < main["distance"] - 1e-12
    if full["holds"]:
        return "supported", "holds on the full-factor corpus"
    if not toward:
        return "refuted", ("no closer to the paper" if full["distance"] <= main["distance"]
                           + 1e-12 else "further from the paper")
    if interval is None:
        return "refuted", "closer to the paper, but no bootstrap interval to judge it by"
    low, high = interval
    paper, value = main["paper"], full["ours"]
    beyond = value < low if paper < main["ours"] else value > high
    if beyond:
        return "supported", "closer to the paper, beyond the shipped corpus's 95 % interval"
    return "refuted", ("closer to the paper, but within the shipped corpus's 95 % interval "
                       "(resampling its sentences moves it as far)")


def compare(main_doc: dict, full_doc: dict) -> list[dict]:
    """One row per claim that fails on the shipped corpus (the brief's three first):
    ``{claim, paper, main, full, interval, verdict, why}``."""
    factor = float(main_doc.get("experiments", {}).get("ablations", {}).get(
        "results", {}).get("additivity_factor", 2.0))
    a, b = claim_figures(main_doc, factor), claim_figures(full_doc, factor)
    boot = main_doc.get("experiments", {}).get("bootstrap", {}).get("results", {}).get(
        "figures", {})
    tested = [t.format(f=factor) for t in TESTED]
    order = [c for c in tested if c in a] + [c for c in a if c not in tested
                                             and not a[c]["holds"]]
    rows = []
    for claim in order:
        if claim not in b:
            continue
        f = boot.get(a[claim]["bootstrap_key"])
        interval = (f["low"], f["high"]) if f and math.isfinite(f.get("low", math.nan)) \
            else None
        v, why = verdict(a[claim], b[claim], interval)
        rows.append({"claim": claim, "paper": a[claim]["paper"], "kind": a[claim]["kind"],
                     "main": a[claim], "full": b[claim], "interval": interval,
                     "verdict": v, "why": why, "brief": claim in tested})
    return rows


def _fmt_interval(row: dict) -> str:
    if row["interval"] is None:
        return "—"
    lo, hi = row["interval"]
    return (f"[{lo:.2f}, {hi:.2f}] deg" if row["kind"] == "sd"
            else f"[{lo:.2f}, {hi:.2f}]")


def verdict_table(rows: list[dict]) -> list[str]:
    """Markdown rows of :func:`compare`'s verdicts and the count over the brief's claims."""
    lines = ["| claim | paper | shipped corpus | full-factor corpus | shipped corpus's 95 % "
             "interval | corpus explanation |", "|---|---|---|---|---|---|"]
    for r in rows:
        paper = f"{r['paper']:g} deg" if r["kind"] == "sd" else "all hold"
        lines.append(f"| {r['claim']}{'' if r['brief'] else ' (also failing)'} | {paper} | "
                     f"{r['main']['text']} | {r['full']['text']} | {_fmt_interval(r)} | "
                     f"**{r['verdict']}**: {r['why']} |")
    brief = [r for r in rows if r["brief"]]
    n_sup = sum(r["verdict"] == "supported" for r in brief)
    return lines + ["", f"Of the {len(brief)} claims that fail in every ablation, the corpus "
                        f"explanation is supported for {n_sup} and refuted for "
                        f"{len(brief) - n_sup}."]


def section(out: Path, main_doc: dict) -> list[str]:
    """The report's section on the second corpus (empty when ``out/corpus_full`` has no
    results)."""
    from vocaltract.analysis.experiments import report
    full_doc = report.load(Path(out) / SUBDIR)
    if not full_doc.get("experiments"):
        return []
    rows = compare(main_doc, full_doc)
    meta = full_doc.get("meta", {})
    lines = ["## The corpus explanation tested (issue 28)", "",
             "The experiments were rerun on the basis derived from the full-factor corpus "
             "(`data/corpus_full/`: every factor of Maeda's TNG and LRX blocks, each score of "
             f"unit variance; basis `{meta.get('basis', '?')}`; full report: "
             f"[{SUBDIR}/report.md]({SUBDIR}/report.md)). For each claim that fails on the "
             "shipped corpus, its figure on each corpus (Fig. 7: the direction SD; Sec. II D: "
             "the comparisons that hold) and the shipped corpus's bootstrap interval of it "
             "(95 %, resampled sentences). Supported: the claim holds on the full-factor "
             "corpus, or its figure moves toward the paper beyond that interval; refuted "
             "otherwise (`vocaltract.analysis.experiments.corpus_test`).", ""]
    lines += verdict_table(rows) + [""]
    a, b = claim_figures(main_doc), claim_figures(full_doc)
    lost = [f"{c} ({a[c]['text']} -> {b[c]['text']})" for c in a
            if a[c]["holds"] and c in b and not b[c]["holds"]]
    if lost:
        lines += ["Claims that hold on the shipped corpus and fail on the full-factor one: "
                  + "; ".join(lost) + ".", ""]
    others = full_doc.get("experiments", {})
    boot = main_doc.get("experiments", {}).get("bootstrap", {}).get("results", {}).get(
        "figures", {})
    extra = []
    for name in ("commands", "costs", "fibres"):
        e = others.get(name, {})
        m = main_doc.get("experiments", {}).get(name, {})
        if e.get("status") != "done" or m.get("status") != "done":
            continue
        mine = {r["quantity"]: r for r in m.get("comparisons", [])}
        for r in e.get("comparisons", []):
            if r["quantity"] not in mine or not isinstance(r.get("paper"), (int, float)):
                continue
            f = boot.get(bootstrap_key(r["quantity"]) or "")
            a, b, paper = mine[r["quantity"]]["ours"], r["ours"], float(r["paper"])
            move = "—"
            if isinstance(a, (int, float)) and isinstance(b, (int, float)):
                move = ("equal" if abs(b - paper) == abs(a - paper) else
                        "toward the paper" if abs(b - paper) < abs(a - paper) else "away")
                if f and move == "toward the paper":
                    outside = b < f["low"] if paper < a else b > f["high"]
                    move += ", beyond the interval" if outside else ", within the interval"
            span = f"[{f['low']:.3g}, {f['high']:.3g}]" if f else "—"
            extra.append(f"| {report._fmt(r['quantity'])} | {report._fmt(r['paper'])} | "
                         f"{report._fmt(a)} | {span} | {report._fmt(b)} | {move} |")
    if extra:
        lines += ["The corpus-side figures on each corpus, with the shipped corpus's "
                  "bootstrap interval:", "",
                  "| quantity | paper | shipped corpus | its 95 % interval | full-factor "
                  "corpus | change |", "|---|---|---|---|---|---|"] + extra + [""]
    return lines


def bootstrap_key(quantity: str) -> str | None:
    """The :mod:`.bootstrap` figure key of a corpus-side comparison row's quantity."""
    for words, key in (("jaw and larynx commands", "variance jaw_larynx"),
                       ("tongue commands", "variance tongue"),
                       ("six commands together", "variance together"),
                       ("corresponding commands, min", "costs min"),
                       ("corresponding commands, max", "costs max"),
                       ("corresponding commands, mean", "costs mean"),
                       ("motion directions", "costs motion mean")):
        if words in quantity:
            return key
    if "components to 75 %" in quantity:
        return "fig6 " + quantity.split(":")[0]
    return None


#: Next suspects measured on the shipped corpus's basis (issue 28: "the model or the basis
#: derivation"): results subfolder -> what it changes.
SUSPECTS = {"suspect_mesh_12x16": "the tongue mesh at 12 x 16 elements instead of the "
                                  "paper's 6 x 8 (the tip region's resolution; the same "
                                  "basis in lambda)",
            "suspect_varimax": "the three tongue commands varimax-rotated within their "
                               "subspace (the derivation's rotation; data/commands/"
                               "suspect_varimax/, vocaltract.analysis.experiments.suspects)"}


def suspect_rows(out: Path, main_doc: dict) -> list[dict]:
    """Per suspect folder of :data:`SUSPECTS` with results: each failing claim it evaluates,
    with :func:`verdict` of the change (``supported`` there means: the suspect explains it)."""
    from vocaltract.analysis.experiments import report
    a = claim_figures(main_doc)
    boot = main_doc.get("experiments", {}).get("bootstrap", {}).get("results", {}).get(
        "figures", {})
    rows = []
    for sub, what in SUSPECTS.items():
        b = claim_figures(report.load(Path(out) / sub))
        for claim, fa in a.items():
            if fa["holds"] or claim not in b:
                continue
            f = boot.get(fa["bootstrap_key"])
            interval = (f["low"], f["high"]) if f else None
            v, why = verdict(fa, b[claim], interval)
            rows.append({"suspect": sub, "what": what, "claim": claim, "main": fa,
                         "changed": b[claim], "verdict": v, "why": why})
    return rows


def explanations(out: Path, main_doc: dict) -> list[str]:
    """The section that states, for each claim failing on the shipped corpus, what explains
    it: the model (an ablation restores it), the corpus (:func:`compare`), the damper's form
    (Fig. 10's lag split), a suspect of :data:`SUSPECTS`, or none found."""
    from vocaltract.analysis.experiments import report
    exps = main_doc.get("experiments", {})
    abl = exps.get("ablations", {}).get("results", {})
    attribution = abl.get("attribution") or {}
    kinds = {v["name"]: v.get("kind", "") for v in abl.get("variants", [])}
    full_doc = report.load(Path(out) / SUBDIR)
    corpus = {r["claim"]: r for r in compare(main_doc, full_doc)} \
        if full_doc.get("experiments") else {}
    full_attr = full_doc.get("experiments", {}).get("ablations", {}).get("results", {}).get(
        "attribution") or {}
    boot = exps.get("bootstrap", {}).get("results", {}).get("figures", {})
    claim_figs = claim_figures(main_doc)
    suspects: dict[str, list[dict]] = {}
    for r in suspect_rows(out, main_doc):
        suspects.setdefault(r["claim"], []).append(r)
    split = exps.get("dynamics", {}).get("results", {}).get("lag_split") or {}
    if not corpus:            # only the shipped corpus's report, beside the second corpus's
        return []
    lines = ["## What explains each failing claim", "",
             "From the measurements above: an ablation that restores the claim (the model's "
             "element it removes), the second corpus and the bootstrap over sentences (the "
             "corpus), Fig. 10's lag split (the damper's form), the next suspects measured "
             "(issue 28), or none found.", ""]
    for claim in dict.fromkeys(list(attribution) + list(corpus)):
        found, notes = [], []
        fixed = attribution.get(claim, [])
        if fixed:
            found.append("the model or protocol: it holds with " + ", ".join(
                f"{n} ({kinds.get(n, '?')})" for n in fixed))
        c = corpus.get(claim)
        f = boot.get(claim_figs.get(claim, {}).get("bootstrap_key", ""))
        if f and f["low"] <= claim_figs[claim]["paper"] <= f["high"]:
            found.append(f"the corpus's size: the paper's value lies inside the shipped "
                         f"corpus's 95 % bootstrap interval [{f['low']:.2f}, "
                         f"{f['high']:.2f}] (resamples of its ten sentences make the claim "
                         f"hold), so its failure is within the sampling spread")
        if c is not None:
            change = (f"{c['main']['text']} -> {c['full']['text']} on the full-factor "
                      f"corpus: {c['why']}")
            restore = full_attr.get(claim)
            if restore:
                change += "; on that corpus's basis the ablation(s) " + ", ".join(restore) \
                    + " restore it"
            does = "explains it" if c["verdict"] == "supported" else "does not"
            (found if c["verdict"] == "supported" else notes).append(
                f"the corpus's regularity {does} ({change})")
        if "Fig. 10" in claim and split and "error" not in split:
            levels = sorted(split["levels"], key=float)
            imp = [split["levels"][k]["impedance"] for k in levels]
            bk = [1e3 * (x["reflex_damping_n_m_s_per_rad"]
                         + x["force_velocity_damping_n_m_s_per_rad"]
                         + x["fibre_viscosity_n_m_s_per_rad"])
                  / x["reflex_stiffness_n_m_per_rad"] for x in imp]
            found.append("the damper's form: the jaw's damping grows with its stiffness "
                         "(the force-velocity damping is proportional to the force), so "
                         "B / K is " + " / ".join(f"{v:.0f}" for v in bk) + " ms at "
                         + " / ".join(f"{100 * float(k):.0f}" for k in levels)
                         + " % cocontraction (with the fibre viscosity) and the mechanical "
                         "part of the lag does not fall (Fig. 10 split rows)")
        for s in suspects.get(claim, []):
            text = (f"{s['what']}: {s['main']['text']} -> {s['changed']['text']} "
                    f"({s['why']})")
            (found if s["verdict"] == "supported" else notes).append(
                ("explained by " if s["verdict"] == "supported" else "not ") + text)
        head = ("Explained by " + "; and ".join(found) if found else "None found")
        lines.append(f"- **{claim}**: {head}." + (" Ruled out: " + "; ".join(notes) + "."
                                                   if notes else ""))
    return lines + [""]
