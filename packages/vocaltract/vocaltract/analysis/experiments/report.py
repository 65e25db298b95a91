"""``results.json`` and ``report.md``: every published number next to ours, with the difference.

Both files live in the output folder and accumulate: running one experiment replaces its
entry and keeps the others, so ``vocaltract experiments commands --out D`` followed by
``... fibres --out D`` gives one report of both.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from vocaltract.analysis.experiments.ablations import claim_name, within_factor
from vocaltract.analysis.experiments.common import to_jsonable

TITLES = {
    "commands": "Fig. 5 — effect of each command (Sec. II A)",
    "fibres": "Fig. 6 — PCA of the macro-fibre lambdas of each muscle (Sec. II B)",
    "additivity": "Fig. 7 — additivity of commands (Sec. II C)",
    "dynamics": "Figs. 8–10 — dynamics under cyclic commands (Sec. II D)",
    "costs": "Sec. II A — commands derived with the second cost function",
    "damping_sweep": "Fig. 9's lags against the fibre viscosity (not in the paper)",
    "ablations": "Ablations — which element breaks a claim that fails",
    "bootstrap": "Bootstrap over sentences — how sure each model-side number is",
}

#: What each experiment's numbers are computed from, hence where a difference from the
#: paper's can come from.
SOURCES = {
    "commands": "corpus: the variance split is a statistic of the fitted corpus lambdas "
                "(data/commands/)",
    "fibres": "corpus: a statistic of the fitted corpus lambdas",
    "costs": "corpus: the two bases are the same corpus fitted with two criteria",
    "additivity": "model: static equilibria of the forward model on the corpus's basis",
    "dynamics": "model: simulations of the forward model on the corpus's basis",
    "bootstrap": "corpus: bases derived from resampled sentences of the fitted corpus",
}

#: Why our numbers may differ from the paper's, per experiment (known causes only).
NOTES = {
    "_all": "Our corpus is not the Strasbourg x-ray data base (519 hand-traced frames of "
            "speaker PB): it is a synthetic stand-in generated with Maeda's articulatory "
            "model (data/corpus/README.md), fitted frame by frame to our implementation of "
            "the model (config/model.yaml, data/pb_geometry.yaml). The command basis, hence "
            "every number below, inherits the variety and the biases of that corpus and of "
            "the fit; agreement in kind matters more than agreement in value.",
    "commands": "The paper gives Fig. 5 only as tracings; the rows list our displacements "
                "and the cosine between the -A and +A displacements (-1 = exactly opposite).",
    "fibres": "The PCA depends on how much each fibre's lambda is constrained by the fit: "
              "fibres of a muscle that the cost (eq. 3) drives together look like one "
              "component. With a stand-in corpus whose tongue shapes come from Maeda's "
              "linear model (few degrees of freedom), fewer components are expected.",
    "additivity": "The paper does not state how its initial configurations were sampled "
                  "nor the size of the applied command; ours are in results.json "
                  "(sampling, step_sd). Larger steps and wider ranges raise the SDs.",
    "dynamics": "The paper reports the dynamics qualitatively (Figs. 8–10 have no tabulated "
                "values); the rows are its findings as pass/fail checks with our lags. Lags "
                "are measured against the command the model received (its zero-order hold "
                "accounted for) and with the sign of each coordinate's static response, so a "
                "coordinate moving opposite to the command is not 180 deg late; coordinates "
                "whose fundamental is below dynamics.min_amplitude_m are left out (nan). "
                "Each series (command, amplitude, cocontraction, coordinate) is unwrapped "
                "by continuity over frequency before it is averaged (a lag is known modulo "
                "360 deg at one frequency; averaging wrapped lags near +-180 deg gave "
                "numbers near 0), and a series is left out of the comparisons, with its "
                "gains in the row that lists it, when its static effect is within "
                "dynamics.min_amplitude_m or its response at 1 Hz is reversed (|lag| > "
                "90 deg: it goes against its static effect, so its phase is no delay). "
                "The paper does not say how it handled any of these.\n\n"
                "Fig. 10's split (the 'Fig. 10 split' rows): along the path command -> "
                "activation (eq. 1) -> drive (eq. 2) -> filtered force -> tension -> jaw "
                "angle, each part is the lag of a signal behind the one before it (forces "
                "as their torque on the jaw's rotation). The filter's part is exactly the "
                "analytic 2 atan(omega tau) at every level, so it cannot carry the effect; "
                "the reflex loop's is a lead (lambda enters eq. 1 undelayed, the length "
                "feedback follows) that cocontraction enlarges a little, and the mechanics' "
                "grows with cocontraction at 3 and 5 Hz: the jaw's damping over stiffness "
                "B / K rises instead of falling. Why: eq. 2's reflex stiffness c (F + rho) "
                "and damping mu c (F + rho) keep their ratio, while the force-velocity "
                "damping is proportional to F, so for every fibre the muscle's own B / K "
                "= mu + fv'(0) F / (c (F + rho) l_rest) rises with its force. Only "
                "elements that cocontraction leaves fixed (inertia, tissue or fibre "
                "viscosity) can make the lag fall, and only when the stiffness rises "
                "enough to outweigh the force-velocity damping; at our 25 % the jaw's "
                "reflex stiffness rises by a tenth (the basis's cocontraction direction, "
                "whose 100 % is the first fibre at f_max, loads the jaw's muscles little). "
                "The same holds without the fibre viscosity (the row's 'without' figure), "
                "so the damper we add is not what hides the effect.",
    "bootstrap": "Each row: our figure on the whole corpus and, in brackets, its 95 % "
                 "percentile interval over bases derived from resamples of the corpus's "
                 "sentences (drawn with replacement; frames within a sentence are "
                 "correlated, so the sentence is the unit); 'paper inside' when the "
                 "paper's value lies in the interval. The interval is that of our "
                 "procedure on this corpus: it says how much of a difference from the "
                 "paper one corpus of this size can give, not how far the stand-in "
                 "corpus is from PB's x-ray frames. A resample of n sentences holds "
                 "n (1 - (1 - 1/n)^n) distinct ones on average (about 65 %), so its "
                 "lambdas vary less than the corpus's: with few sentences the intervals "
                 "are wide and need not contain the whole corpus's figure. A resample "
                 "whose derivation fails (e.g. no cocontraction direction passes its "
                 "check) is counted out (results.json: bases_failed). The Sec. II D "
                 "checks that the trials of bootstrap.dynamics_commands decide (the rows "
                 "'Sec. II D check') are bootstrapped as the fraction of their comparisons "
                 "that hold (the paper: 1).",
    "costs": "The force cost is implemented as the mean squared muscle force normalised by "
             "the cross-sectional area (Sec. II A); the paper gives no further detail.",
    "damping_sweep": "The fibre viscosity muscle.viscosity_time_s (config/model.yaml) is "
                     "the one damping term the paper does not have: it keeps the delayed "
                     "reflex loop passive. Each row is the lag it adds, against the smallest "
                     "value at which every trial posture is stable; filled markers in the "
                     "figure are stable values, hollow ones self-excite.",
    "ablations": "Each variant changes one element (config/experiments.yaml, ablations) and "
                 "re-runs Fig. 7 and/or Figs. 8-10 with everything else as configured; a "
                 "claim that fails as configured and holds in a variant is caused by the "
                 "element that variant removes. The corpus itself cannot be switched off: "
                 "the force-cost basis (the same corpus fitted with the other criterion) is "
                 "the one corpus-side variant. The hyoid, which the corpus does not observe, "
                 "is tested by holding it (hyoid held: a stiff spring to its rest pose, not "
                 "in the paper). The Maeda stand-in corpus itself, which no configuration "
                 "switches, is not tested here.",
}

#: Why the corpus-side numbers differ (the stand-in corpus; data/corpus/README.md).
CORPUS_CAUSE = ("The corpus is a Maeda-model stand-in: its tongue shapes come from Maeda's "
                "linear model (3 tongue parameters and the jaw, larynx and protrusion), it "
                "has no hyoid (the fit bounds it) and no x-ray frames of speaker PB, so the "
                "fitted lambdas vary along fewer, more regular directions than the paper's "
                "519 x-ray frames.")


def _fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1e4 else f"{v:.4g}"
    return str(v).replace("|", "/")


def _provenance(prov) -> str:
    """A short summary of a basis provenance dict."""
    if not isinstance(prov, dict) or not prov:
        return ""
    keys = ("note", "fits_file", "frames_used", "cost", "date", "git_commit")
    parts = [f"{k} {prov[k]}" for k in keys if prov.get(k) not in (None, "")]
    return f" ({'; '.join(parts)})" if parts else ""


def load(out: Path) -> dict:
    path = Path(out) / "results.json"
    if path.exists():
        try:
            return json.loads(path.read_text())
        except json.JSONDecodeError:
            pass
    return {"experiments": {}}


def figure_path(fig: str, out: Path) -> str:
    """A figure's path relative to the results folder ``out`` when it is in it (by its
    place, or by its name for an entry written in another checkout), else as given: the
    report's links and results.json do not depend on where the checkout is."""
    fig, out = Path(fig), Path(out)
    try:
        return fig.resolve().relative_to(out.resolve()).as_posix()
    except ValueError:
        return fig.name if (out / fig.name).exists() else fig.as_posix()


def write(out: Path, entries: dict, meta: dict) -> tuple[Path, Path]:
    """Merge ``entries`` ({name: run() result or {"status": "skipped", "reason"}}) into
    ``out/results.json`` and rewrite ``out/report.md``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    doc = load(out)
    doc.setdefault("experiments", {})
    for name, entry in entries.items():
        doc["experiments"][name] = to_jsonable(entry)
    for entry in doc["experiments"].values():
        entry["figures"] = [figure_path(f, out) for f in entry.get("figures", [])]
    doc["meta"] = to_jsonable({**doc.get("meta", {}), **meta,
                               "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
    results = out / "results.json"
    results.write_text(json.dumps(doc, indent=1))
    report = out / "report.md"
    report.write_text(markdown(doc, out))
    return results, report


def _verdict(name: str, row: dict, factor: float) -> str:
    """``holds`` / ``fails`` (a check, or an additivity SD within ``factor`` x), ``equal`` /
    ``differs`` (a count), else the relative difference."""
    paper, ours = row.get("paper"), row.get("ours")
    if paper == "holds":
        return {"holds": "holds", "fails": "**fails**"}.get(ours, str(ours))
    if not isinstance(paper, (int, float)) or not isinstance(ours, (int, float)):
        return "—"
    if name == "additivity":
        return (f"within {factor:g} x" if within_factor(paper, ours, factor)
                else f"**{ours / paper:.1f} x**")
    if isinstance(paper, int) and isinstance(ours, int):
        return "equal" if paper == ours else "**differs**"
    return f"{100 * (ours - paper) / paper:+.0f} %" if paper else "—"


def _cause(name: str, row: dict, factor: float, attribution: dict | None) -> str:
    """Where the difference of a row comes from: the corpus, or the model and, for a claim
    that fails, what the ablations measured."""
    source = SOURCES.get(name, "")
    key = claim_name(name, row, factor)
    if attribution is None or key is None or key not in attribution:
        return source.split(":")[0]
    fixed = attribution[key]
    return ("model; holds in ablation: " + ", ".join(fixed)) if fixed else \
        "model or basis; holds in no ablation"


def _attribution(doc: dict) -> tuple[dict | None, float]:
    """The ablations' attribution (None when they have not run) and their factor."""
    abl = doc["experiments"].get("ablations", {})
    res = abl.get("results", {})
    return (res.get("attribution") if abl.get("status") == "done" else None,
            float(res.get("additivity_factor", 2.0)))


def summary_table(doc: dict) -> list[str]:
    """Every number and finding the paper publishes beside ours: experiment, quantity,
    paper, ours, difference, verdict and where the difference comes from (Markdown rows)."""
    exps = doc["experiments"]
    attribution, factor = _attribution(doc)
    lines = ["| experiment | quantity | paper | ours | ours − paper | verdict | from |",
             "|---|---|---|---|---|---|---|"]
    for name in ("commands", "fibres", "additivity", "costs", "dynamics"):
        entry = exps.get(name)
        if entry is None or entry.get("status") != "done":
            continue
        for r in entry.get("comparisons", []):
            published = isinstance(r.get("paper"), (int, float)) or r.get("paper") == "holds"
            if not published or "bag" in r["quantity"]:
                continue
            lines.append("| " + " | ".join([
                TITLES[name].split(" — ")[0], _fmt(r["quantity"]), _fmt(r["paper"]),
                _fmt(r["ours"]), _fmt(r["difference"]), _verdict(name, r, factor),
                _cause(name, r, factor, attribution)]) + " |")
    return lines


def _summary(doc: dict) -> list[str]:
    """The summary section: :func:`summary_table` and where the differences come from."""
    attribution, _ = _attribution(doc)
    lines = ["## Summary: the paper's numbers and findings beside ours", ""]
    lines += summary_table(doc)
    lines += ["", "*from*: corpus = a statistic of the fitted stand-in corpus (its "
              "difference is the corpus's); model = computed by the forward model on the "
              "basis, with the ablations' finding for a claim that fails (next section).",
              "", "### Where the differences come from", "", "- Corpus. " + CORPUS_CAUSE +
              " The variance split, the components of Fig. 6 and the cost-function angles "
              "are statistics of that corpus's fitted lambdas."]
    if attribution is not None:
        kinds = {v["name"]: v.get("kind", "") for v in
                 doc["experiments"]["ablations"]["results"]["variants"]}
        for claim, fixed in attribution.items():
            lines.append(f"- {claim}: fails as configured; "
                         + ("holds in the ablation(s) " + ", ".join(
                             f"{n} ({kinds[n]})" for n in fixed) + " (measured, Ablations)."
                            if fixed else "holds in no variant of the Ablations: no "
                            "switchable element of the model explains it."))
        if not attribution:
            lines.append("- Every claim of Figs. 7-10 holds as configured.")
    lines += _measured_causes(doc)
    return lines + [""]


def _measured_causes(doc: dict) -> list[str]:
    """Bullets of the causes measured outside the ablations: Fig. 10's split and the
    series left out of the Sec. II D comparisons (dynamics), from results.json."""
    dyn = doc["experiments"].get("dynamics", {})
    res = dyn.get("results", {}) if dyn.get("status") == "done" else {}
    out = []
    split = res.get("lag_split")
    if split and "error" not in split:
        levels = sorted(split["levels"], key=float)
        lv = [split["levels"][k]["impedance"] for k in levels]

        def bk(i, paper_only=False):
            d = (lv[i]["reflex_damping_n_m_s_per_rad"]
                 + lv[i]["force_velocity_damping_n_m_s_per_rad"]
                 + (0.0 if paper_only else lv[i]["fibre_viscosity_n_m_s_per_rad"]))
            return 1e3 * d / lv[i]["reflex_stiffness_n_m_per_rad"]

        pct = " / ".join(f"{100 * float(k):.0f}" for k in levels)
        out.append(
            f"- Fig. 10 (measured, the 'Fig. 10 split' rows of Figs. 8-10): from {pct} % "
            f"cocontraction the jaw's reflex stiffness is "
            + " / ".join(f"{x['reflex_stiffness_n_m_per_rad']:.3g}" for x in lv)
            + " N m/rad and its force-velocity damping "
            + " / ".join(f"{x['force_velocity_damping_n_m_s_per_rad']:.3g}" for x in lv)
            + " N m s/rad, its damping over stiffness B / K "
            + " / ".join(f"{bk(i):.0f}" for i in range(len(lv))) + " ms ("
            + " / ".join(f"{bk(i, True):.0f}" for i in range(len(lv)))
            + " ms without the fibre viscosity, the paper's muscle); the mechanics' part of "
            "the lag is " + "; ".join(
                f"{fk} Hz " + " / ".join(f"{split['levels'][k]['parts_deg']['mechanics'][fk]:.1f}"
                                         for k in levels)
                for fk in (f"{f:g}" for f in split["frequencies_hz"]))
            + " deg, the filter's its analytic value at every level. "
            "Explained by the muscle model's damping (force-velocity, proportional to the "
            "force) and by how little the basis's cocontraction stiffens the jaw; not by "
            "the fibre viscosity we add.")
    ex = res.get("excluded_series")
    if ex is not None:
        out.append(f"- Sec. II D (measured): lags are unwrapped over frequency; {len(ex)} "
                   "series whose static effect is within the noise or whose 1 Hz response "
                   "is reversed are left out of the checks (listed with their gains in "
                   "Figs. 8-10).")
    return out


def _ablation_table(entry: dict) -> list[str]:
    """Claims (rows) against the variants (columns): ours and holds / fails."""
    variants = entry["results"]["variants"]
    claims = list(dict.fromkeys(c for v in variants for c in v["claims"]))
    lines = ["| variant | kind | what it changes | experiments |", "|---|---|---|---|"]
    lines += [f"| {v['name']} | {v.get('kind', '')} | {_fmt(v['what'])} | "
              f"{', '.join(v['run'])} |" for v in variants]
    lines += ["", "| claim | paper | " + " | ".join(v["name"] for v in variants) + " |",
              "|---|---|" + "---|" * len(variants)]
    for claim in claims:
        cells = []
        paper = "holds"
        for v in variants:
            c = v["claims"].get(claim)
            if c is None:
                cells.append("")
                continue
            paper = c["paper"]
            mark = {True: "holds", False: "**fails**", None: "not evaluated"}[c["holds"]]
            cells.append(mark if c["ours"] is None else f"{_fmt(c['ours'])} ({mark})")
        lines.append(f"| {claim} | {_fmt(paper)} | " + " | ".join(cells) + " |")
    return lines


def _fit_figures(out: Path) -> list[str]:
    """The fit audit and held-out figures in ``out`` with the provenance of their files."""
    import json as _json

    from vocaltract.paths import DATA_DIR
    lines = []
    for kind, title in (("heldout", "held-out frames"), ("audit", "fit audit")):
        for cost in ("cocontraction", "force"):
            fig = out / f"fit_{kind}_{cost}.png"
            src = DATA_DIR / "fits" / f"{kind}_{cost}.json"
            if not (fig.exists() and src.exists()):
                continue
            r = _json.loads(src.read_text())
            cmd = (f"vocaltract fit-heldout --n {r['n']} --seed {r['seed']} --cost {cost} "
                   f"--jobs 2 --out data/fits/heldout_{cost}.json --plot {fig.name}"
                   if kind == "heldout" else
                   f"vocaltract fit-audit --cost {cost} --jobs 2 --out "
                   f"data/fits/audit_{cost}.json --plot {fig.name}")
            lines += [f"![{title}, {cost} cost]({fig.name})", "",
                      f"{title.capitalize()}, {cost} cost: `{cmd}` (the figure written into "
                      f"this folder) at {r.get('git_commit')}, {r.get('date')}.", ""]
    return (["## The fits: held-out frames and fit audit", ""] + lines) if lines else []


def _provenance_table(doc: dict) -> list[str]:
    lines = ["| experiment | commit | date | command | run time |", "|---|---|---|---|---|"]
    for name in TITLES:
        e = doc["experiments"].get(name)
        if e is None:
            continue
        p = e.get("provenance", {})
        t = f"{e['run_time_s']:.0f} s" if "run_time_s" in e else e.get("status", "")
        lines.append(f"| {name} | {p.get('git_commit', '?')} | {p.get('date', '?')} | "
                     f"`{p.get('command', '?')}` | {t} |")
    return lines + [""]


def markdown(doc: dict, out: Path) -> str:
    """The report of ``results.json`` (``doc``): every number comes from it (and, for the
    fit figures, from data/fits/)."""
    meta = doc.get("meta", {})
    quick = " --quick (reduced variant: NOT the full analysis)" if meta.get("quick") else ""
    lines = ["# Sanguineti, Laboissière & Ostry (1998), Sec. II: the paper's numbers and ours",
             "", f"Written {meta.get('written', '?')} by `vocaltract experiments`{quick} from "
             f"`results.json` (this folder). Basis: `{meta.get('basis', '?')}`"
             f"{_provenance(meta.get('basis_provenance'))}.", "",
             "Each experiment's figures and numbers were made by the command and at the "
             "commit of its row:", ""] + _provenance_table(doc) + [NOTES["_all"], ""]
    lines += _summary(doc)
    from vocaltract.analysis.experiments import corpus_test
    lines += corpus_test.section(out, doc) + corpus_test.explanations(out, doc)
    for name in TITLES:
        entry = doc["experiments"].get(name)
        if entry is None:
            continue
        lines += [f"## {TITLES[name]}", ""]
        if entry.get("status") in ("skipped", "failed"):
            what = "Not run" if entry["status"] == "skipped" else "Failed"
            lines += [f"{what}: {entry.get('reason', '?')}", ""]
            continue
        if "run_time_s" in entry:
            p = entry.get("provenance", {})
            lines += [f"Run time {entry['run_time_s']:.0f} s"
                      f"{' (quick)' if entry.get('quick') else ''}; made by "
                      f"`{p.get('command', '?')}` at {p.get('git_commit', '?')}.", ""]
        for fig in entry.get("figures", []):
            lines.append(f"![{Path(fig).stem}]({figure_path(fig, out)})")
        if name == "ablations":
            lines += _ablation_table(entry)
        lines += ["", "| quantity | paper | ours | ours − paper | unit | note |",
                  "|---|---|---|---|---|---|"]
        for r in entry.get("comparisons", []):
            lines.append("| " + " | ".join(_fmt(r.get(k)) for k in (
                "quantity", "paper", "ours", "difference", "unit", "note")) + " |")
        lines += ["", NOTES.get(name, ""), ""]
    lines += _fit_figures(out)
    if "total_run_time_s" in meta:
        lines += [f"Total run time of the last `vocaltract experiments` call: "
                  f"{meta['total_run_time_s']:.0f} s.", ""]
    return "\n".join(lines)
