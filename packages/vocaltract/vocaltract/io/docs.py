"""Generated documentation: the figures of README.md and the data READMEs come from the files
they describe.

A figure that a data or results file holds (a mesh area, a success rate, a variance
fraction, a benchmark) is not typed into a README: it sits in a section between markers,

    <!-- generated: NAME (vocaltract docs) -->
    ...
    <!-- end generated: NAME -->

that ``vocaltract docs`` rewrites from the file, with the function of :data:`SECTIONS`
that computes it. ``vocaltract docs --check`` rewrites nothing and fails when a section is
out of date (``tests/core/test_docs.py`` runs it): a README can no longer drift from its
data. The sections are found in the Markdown files of the checkout (:data:`DOC_FILES`); whole
generated files (:data:`FILES`: ``docs/results/report.md``, the report of
``docs/results/results.json``) are rewritten and checked the same way. This is a tool of the
repository, not of an installed package.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Callable

from vocaltract.errors import ConfigError
from vocaltract.paths import checkout_root

#: Markdown files (relative to the checkout) whose generated sections are kept up to date.
DOC_FILES = ("README.md", "data/README.md", "data/corpus/README.md",
             "data/corpus_full/README.md", "data/commands/README.md", "data/fits/README.md")

_SECTION = re.compile(r"(<!-- generated: (?P<name>[\w.-]+) \(vocaltract docs\) -->\n)"
                      r"(?P<body>.*?)"
                      r"(<!-- end generated: (?P=name) -->)", re.S)


def _geometry_table() -> str:
    """Mesh area, plane-strain width and attached nodes at three resolutions."""
    from vocaltract.physics.geometry import load_geometry

    import numpy as np

    rows = ["| mesh | area | effective width (0.1 kg / (1040 kg/m^3 area)) | jaw-attached "
            "nodes | hyoid-attached nodes |", "|---|---|---|---|---|"]
    lengths = []
    for r, c in ((6, 8), (12, 16), (24, 32)):
        g = load_geometry(r, c)
        lengths.append(g.fibre_rest_length)
        rows.append(f"| {r} x {c} | {g.area * 1e4:.1f} cm^2 | {g.width * 1e2:.2f} cm | "
                    f"{len(g.jaw_nodes)} | {len(g.hyoid_nodes)} |")
    spread = np.ptp(np.array(lengths), axis=0).max()
    rows += ["", f"Fibre rest lengths agree within {spread * 1e3:.1f} mm across the three "
                 "resolutions."]
    return "\n".join(rows)


def _corpus_table(c=None) -> str:
    """Frame count, rate, sentences and the parameters' spread of the default corpus (or of
    the corpus ``c``)."""
    import numpy as np

    from vocaltract.inversion.corpus import default_corpus

    c = default_corpus() if c is None else c
    p = np.asarray(c.parameters)
    names = ("jaw", "tongue body", "dorsum", "tip", "larynx") if p.shape[1] == 5 else \
        tuple(n.replace("_", " ") for n in c.parameter_names)
    rows = [f"{c.n_frames} frames at {c.rate_hz:g} Hz in {len(np.unique(c.sentence))} "
            f"sentences (seed {c.seed}, generator version {c.generator_version}).", "",
            "| Maeda parameter | sample SD | min | max |", "|---|---|---|---|"]
    rows += [f"| {n} | {p[:, k].std(ddof=1):.3f} | {p[:, k].min():+.2f} | {p[:, k].max():+.2f} |"
             for k, n in enumerate(names)]
    rows.append(f"| protrusion | {1e3 * np.std(c.protrusion, ddof=1):.3f} mm | "
                f"{1e3 * np.min(c.protrusion):+.2f} mm | {1e3 * np.max(c.protrusion):+.2f} mm |")
    return "\n".join(rows)


COSTS = ("cocontraction", "force")
#: Where the full-factor corpus's fits and bases are (issue 28; data/corpus_full/README.md).
FULL_FITS = {c: f"data/fits/corpus_full/corpus_{c}.npz" for c in COSTS}
FULL_BASES = {c: f"data/commands/corpus_full/command_basis_{c}.yaml" for c in COSTS}


def _corpus_full_table() -> str:
    """The full-factor corpus (data/corpus_full), its fits and its bases."""
    from vocaltract.inversion.corpus_full import default_full_corpus

    import numpy as np

    from vocaltract.physics import maeda

    root = _root()
    c, table = default_full_corpus(), maeda.load_table()
    sub = c.model_parameters()
    d = [np.linalg.norm(c.frame(i, table).contour - maeda.frame_from_parameters(
        *sub[i], table=table).contour, axis=1) for i in range(c.n_frames)]
    rms = np.percentile([np.sqrt(np.mean(x ** 2)) for x in d], [50, 95, 100])
    far = np.percentile([x.max() for x in d], [50, 95, 100])
    return "\n".join([
        _corpus_table(c), "",
        "The residual factors (TNG P4-P6) move the contour away from Maeda's model at the "
        "same jaw, body, dorsum and tip scores by an RMS of " + " / ".join(
            f"{1e3 * v:.2f}" for v in rms) + " mm (median / p95 / max over the frames), "
        "its farthest point by " + " / ".join(f"{1e3 * v:.2f}" for v in far) + " mm.", "",
        "Fits (`data/fits/corpus_full/`):", "",
        _fits_table({c: root / p for c, p in FULL_FITS.items()}), "",
        "Command bases (`data/commands/corpus_full/`):", "",
        _basis_table({c: root / p for c, p in FULL_BASES.items()})])
#: The committed results of `vocaltract experiments` (relative to the checkout).
RESULTS_DIR = "docs/results"


def _dist(d, scale=1e3, fmt=".2f", keys=("median", "p95", "max")) -> str:
    """'a / b / c' of a distribution dict (of ``distribution_stats``), scaled."""
    return "-" if not d else " / ".join(f"{scale * d[k]:{fmt}}" for k in keys if k in d)


def _statuses(counts: dict) -> str:
    from vocaltract.inversion.observation import STATUSES
    return " / ".join(str(counts.get(s, 0)) for s in STATUSES)


def _fits_table(paths: dict | None = None) -> str:
    """The corpus fits of both costs (data/fits/corpus_{cost}.npz): success, statuses, node
    distances, shape figures, residuals, solve and wall times, provenance."""
    from vocaltract.inversion.observation import STATUSES
    from vocaltract.inversion.fit_corpus import DEFAULT_FITS, FitsTable

    tables = {c: FitsTable.load((paths or DEFAULT_FITS)[c]) for c in COSTS}
    sums = {c: t.summary() for c, t in tables.items()}

    def wall(prov):
        passes = [prov[k]["wall_time_s"] for k in prov if (k == "last_run" or
                  k.startswith("retry_failed_")) and "wall_time_s" in prov[k]]
        return f"{sum(passes):.1f} s ({len(passes)} pass{'es' * (len(passes) != 1)})"

    rows = [
        ("successful frames", lambda s, p: f"**{s['success']} / {s['frames']} "
                                           f"({100 * s['success_rate']:.1f} %)**"),
        (f"status {' / '.join(STATUSES)}", lambda s, p: _statuses(s["status"])),
        ("largest node distance (successful), median / p95 / max [mm]",
         lambda s, p: _dist(s["node_distance_max"], fmt=".3f")),
        ("contour RMS (shape, with the chord sag), median / p95 / max [mm]",
         lambda s, p: _dist(s["contour_rms_m"])),
        ("max contour distance (shape), median / p95 / max [mm]",
         lambda s, p: _dist(s["max_contour_dist_m"])),
        ("relative equilibrium residual, max", lambda s, p:
         f"{s['relative_residual']['max']:.1e}"),
        ("solve time per frame, median / p95 [s]",
         lambda s, p: _dist(s["solve_time_s"], scale=1.0, fmt=".3f",
                            keys=("median", "p95"))),
        ("wall time, all passes", lambda s, p: wall(p)),
        ("fitted at (commit, date)", lambda s, p: f"{str(p.get('git_commit'))[:10]}, "
                                                  f"{p.get('date', '')[:10]}"),
    ]
    out = ["| | " + " | ".join(COSTS) + " |", "|---|" + "---|" * len(COSTS)]
    for label, f in rows:
        out.append(f"| {label} | " + " | ".join(f(sums[c], tables[c].provenance)
                                               for c in COSTS) + " |")
    return "\n".join(out)


def _heldout_table() -> str:
    """The held-out check of both costs (data/fits/heldout_{cost}.json)."""
    import json

    from vocaltract.inversion.observation import STATUSES
    from vocaltract.paths import DATA_DIR

    docs = {c: json.loads((DATA_DIR / "fits" / f"heldout_{c}.json").read_text())
            for c in COSTS}
    cols = [(c, sample) for c in COSTS for sample in ("heldout", "corpus")]

    def success(s):
        lo, hi = s["success_rate_95ci"]
        return f"{s['success']}/{s['frames']} ({100 * lo:.0f}-{100 * hi:.0f} %)"

    rows = [
        ("success (Wilson 95 % CI)", success),
        (f"status {' / '.join(STATUSES)}", lambda s: _statuses(s.get("status", {}))),
        ("largest node distance (successful), median / max [mm]",
         lambda s: _dist(s.get("node_distance_max_m"), fmt=".3f", keys=("median", "max"))),
        ("contour RMS, median / p95 / max [mm]", lambda s: _dist(s["contour_rms_m"])),
        ("max contour distance, median / p95 / max [mm]",
         lambda s: _dist(s["max_contour_dist_m"])),
        ("solve time, median [s]", lambda s: f"{s['solve_time_s']['median']:.2f}"),
    ]
    out = ["| | " + " | ".join(f"{'held out' if s == 'heldout' else 'corpus'}, {c}"
                               for c, s in cols) + " |", "|---|" + "---|" * len(cols)]
    for label, f in rows:
        out.append(f"| {label} | " + " | ".join(f(docs[c][s]) for c, s in cols) + " |")
    out.append("| equal success rates, Fisher's exact p | " + " | ".join(
        f"{docs[c]['fisher_exact_p']:.2f}" if s == "heldout" else "" for c, s in cols) + " |")
    out.append("| equal RMS / max-distance distributions, Mann-Whitney p | " + " | ".join(
        (f"{docs[c]['mann_whitney_p']['contour_rms_m']:.2f} / "
         f"{docs[c]['mann_whitney_p']['max_contour_dist_m']:.2f}") if s == "heldout" else ""
        for c, s in cols) + " |")
    out += ["", "Made by " + "; ".join(
        f"`vocaltract fit-heldout --n {docs[c]['n']} --seed {docs[c]['seed']} --cost {c}` at "
        f"{str(docs[c]['git_commit'])[:10]} ({docs[c]['date'][:10]}, "
        f"{docs[c]['wall_time_s'] / 60:.1f} min)" for c in COSTS) + "."]
    return "\n".join(out)


def _basis_table(paths: dict | None = None) -> str:
    """Both command bases (data/commands/command_basis_{cost}.yaml): variance fractions
    against the paper's, command SDs, the cocontraction check."""
    from vocaltract.control.commands import COMMANDS, DEFAULT_BASIS_PATHS
    from vocaltract.paths import read_yaml

    docs = {c: read_yaml((paths or DEFAULT_BASIS_PATHS)[c], "command basis") for c in COSTS}
    paper = docs["cocontraction"]["provenance"]["paper_variance_fraction"]
    out = ["| | paper | " + " | ".join(f"{c} basis" for c in COSTS) + " |",
           "|---|---|" + "---|" * len(COSTS)]
    for key, label in (("jaw_larynx", "variance: jaw + larynx (regression)"),
                       ("tongue", "variance: tongue (3 PCs)"), ("together", "variance: together")):
        out.append(f"| {label} | {100 * paper[key]:.1f} % | " + " | ".join(
            f"{100 * docs[c]['variance_fraction'][key]:.1f} %" for c in COSTS) + " |")
    for name in COMMANDS:
        out.append(f"| {name}: score SD, variance | | " + " | ".join(
            f"{1e3 * docs[c]['sd_m'][name]:.2f} mm, "
            f"{100 * docs[c]['variance_fraction'][name]:.1f} %" for c in COSTS) + " |")
    checks = {c: docs[c]["provenance"]["cocontraction_check"] for c in COSTS}
    out.append("| cocontraction: fibres whose static force rises at " + "/".join(
        f"{100 * v:g}" for v in checks["cocontraction"]["levels"]) + " % | every muscle | " +
        " | ".join(f"{checks[c]['fibres_force_rises']} of {checks[c]['fibres']}"
                   for c in COSTS) + " |")
    out.append("| cocontraction: largest cosine with a command | (residual space) | " +
               " | ".join(f"{checks[c]['max_cos_with_a_command']:.1g}" for c in COSTS) + " |")
    out.append("| cocontraction: 100 % (m of lambda), largest landmark motion | | " +
               " | ".join(f"{1e3 * docs[c]['full_cocontraction_m']:.1f} mm, "
                          f"{1e3 * checks[c]['max_landmark_motion_m']:.1f} mm" for c in COSTS) +
               " |")
    out.append("| frames used, derived at | | " + " | ".join(
        f"{docs[c]['provenance']['n_frames']}, {str(docs[c]['provenance']['git_commit'])[:10]}"
        for c in COSTS) + " |")
    return "\n".join(out)


def _results_report(sub: str = "") -> str:
    """docs/results/report.md, the whole file: the report of docs/results/results.json
    (:func:`vocaltract.analysis.experiments.report.markdown`), so that it cannot drift from
    the results nor from the fit files whose figures it shows."""
    from vocaltract.analysis.experiments import report

    out = _root() / RESULTS_DIR / sub
    return report.markdown(report.load(out), out)


def _results_table() -> str:
    """The paper's numbers beside ours (docs/results/results.json, written by `vocaltract
    experiments all`): the summary table of docs/results/report.md."""
    from vocaltract.analysis.experiments import report

    doc = report.load(_root() / RESULTS_DIR)
    prov = {p.get("git_commit") for e in doc["experiments"].values()
            if (p := e.get("provenance"))}
    commands = {e["provenance"]["command"] for e in doc["experiments"].values()
                if e.get("provenance")}
    return "\n".join(report.summary_table(doc) + [
        "", f"From `{RESULTS_DIR}/results.json`, made by "
            + ", ".join(f"`{c}`" for c in sorted(commands)) + " at "
            + ", ".join(str(c)[:10] for c in sorted(prov, key=str))
            + f"; the full report with every figure is `{RESULTS_DIR}/report.md`."])


#: Whole files (relative to the checkout) that a function writes: ``vocaltract docs``
#: rewrites them, ``--check`` compares them.
FILES: dict[str, Callable[[], str]] = {
    f"{RESULTS_DIR}/report.md": _results_report,
    f"{RESULTS_DIR}/corpus_full/report.md": lambda: _results_report("corpus_full"),
    f"{RESULTS_DIR}/suspect_mesh_12x16/report.md":
        lambda: _results_report("suspect_mesh_12x16"),
    f"{RESULTS_DIR}/suspect_varimax/report.md": lambda: _results_report("suspect_varimax"),
}

def _vowels_table() -> str:
    """The demo's vowel postures: formants of their static equilibria beside the published
    vowels (vocaltract acoustics vowels), and with Maeda's size and area corrections off."""
    from vocaltract.acoustics.tract import Tract, load_tract_config
    from vocaltract.acoustics.vowels import (VowelAcoustics, compare, load_reference,
                                             trajectory_postures)
    from vocaltract.control.commands import load_basis
    from vocaltract.control.trajectory import load_trajectory
    from vocaltract.physics.model import Model

    model = Model.from_config()
    postures = trajectory_postures(load_trajectory("vowels"))
    reference = load_reference()
    config = load_tract_config()
    plain = {**config, "size_correction": 1.0, "area_correction": 1.0}
    rows_maeda, rows_plain = (
        compare(VowelAcoustics(model, load_basis(), Tract.from_config(model.geometry, cfg)),
                postures, reference) for cfg in (config, plain))

    def band(lo, hi):
        if hi is None:
            return f"> {lo:.0f}"
        return f"< {hi:.0f}" if lo == 0 else f"{lo:.0f}-{hi:.0f}"

    lines = ["| vowel | F1, F2, F3 (Hz) | published band F1; F2 (Hz) | in both | tract length "
             "| F1, F2 without Maeda's corrections |", "|---|---|---|---|---|---|"]
    for row, bare in zip(rows_maeda, rows_plain):
        f = row["formants_hz"]
        bands = "; ".join(band(*b) for b in row["band_hz"])
        lines.append(f"| /{row['name']}/ | {f[0]:.0f}, {f[1]:.0f}, {f[2]:.0f} | {bands} | "
                     f"{'yes' if row['within'] else 'no'} | {100 * row['length_m']:.1f} cm | "
                     f"{bare['formants_hz'][0]:.0f}, {bare['formants_hz'][1]:.0f} |")
    return "\n".join(lines)


def _recording_table() -> str:
    """The synthetic XRMB session imported, fitted and compared with its truth
    (``docs/results/recording_check.json`` of ``vocaltract synth-recording --check``)."""
    path = _root() / RESULTS_DIR / "recording_check.json"
    r = json.loads(path.read_text())
    c = r["check"]
    reg = c["registration"]
    coils = ", ".join(f"{n} {v['found']:.2f} ({v['true']:.1f})" for n, v in c["coil_u"].items())
    rows = [("frames (100 Hz), fitted by the criterion", f"{c['frames']}, "
             f"{100 * c['success_rate']:.1f} %"),
            ("registration error: rotation, scale, translation",
             f"{1e3 * reg['rotation_error_rad']:.2f} mrad, {100 * reg['scale_error']:.3f} %, "
             f"{1e3 * reg['translation_error_m']:.3f} mm"),
            ("pellets from the noiseless truth (median, p95, max)",
             _dist(c["pellet_error_m"]) + " mm"),
            ("coils' material coordinates found (true)", coils),
            ("fitted lambda from the simulated one (median, p95, max)",
             _dist(c["lambda_error_m"]) + " mm"),
            ("time per frame (median, p95, max)",
             _dist(c["time_per_frame_s"], 1e3, ".0f") + " ms"),
            ("fit-sequence wall time", f"{c['wall_time_s']:.0f} s")]
    return "\n".join([f"`{r['command']}`:", "", "| | |", "|---|---|",
                      *(f"| {a} | {b} |" for a, b in rows)])


def _speed_table() -> str:
    """The step's speed and accuracy and its same-run baseline
    (``docs/results/bench_sim.json`` of ``vocaltract bench sim --profile --baseline REF
    --save``)."""
    r = json.loads((_root() / RESULTS_DIR / "bench_sim.json").read_text())
    lines = [f"`{r['command']}` (2-core machine; its speed drifts 2x within an hour, so the "
             "ratios to the baseline, measured in the same run, are the figures that "
             "compare):", "",
             f"- 6 x 8, {r['duration_s']:g} s: {r['us_per_step']:.1f} us per step, "
             f"real-time factor {r['real_time_factor']:.0f}, {r['residuals_per_step']:.2f} "
             f"residual evaluations per step, {r['speedup_vs_reference']:.0f} x scipy's BDF, "
             f"max node error {1e3 * r['max_node_error_m']:.4f} mm against it."]
    base = r.get("baseline")
    if base:
        lines += ["", f"| mesh | {base['ref']} us/step (CPU) | this (CPU) | ratio |",
                  "|---|---|---|---|"]
        for mesh, row in base["meshes"].items():
            lines.append(f"| {mesh} | {row['baseline_us_per_step']:.1f} "
                         f"({row['baseline_cpu_us_per_step']:.1f}) | "
                         f"{row['this_us_per_step']:.1f} ({row['this_cpu_us_per_step']:.1f}) "
                         f"| {row['ratio_wall']:.2f} ({row['ratio_cpu']:.2f}) |")
    profiled = [row for row in r["scaling"] if "profile_us" in row]
    if profiled:
        from vocaltract.analysis.bench import PROFILE_PARTS
        lines += ["", "Cost of each part per step (`--profile`; the residual holds the four parts "
                  "before it and the bones' terms) and of a compiled call's dispatch of the "
                  "kernel, us:", "",
                  "| mesh | " + " | ".join(PROFILE_PARTS) + " | kernel dispatch |",
                  "|---" * (len(PROFILE_PARTS) + 2) + "|"]
        for row in profiled:
            lines.append(f"| {row['rows']} x {row['cols']} ({row['newton']}) | "
                         + " | ".join(f"{row['profile_us'][p]:.1f}" for p in PROFILE_PARTS)
                         + f" | {row['advance_call_us']['dispatch_us']:.2f} |")
    return "\n".join(lines)


def _corpus_test_table() -> str:
    """The corpus explanation tested (issue 28): each failing claim on the shipped and the
    full-factor corpus (docs/results/ and docs/results/corpus_full/)."""
    from vocaltract.analysis.experiments import corpus_test, report

    out = _root() / RESULTS_DIR
    rows = corpus_test.compare(report.load(out), report.load(out / corpus_test.SUBDIR))
    return "\n".join(corpus_test.verdict_table(rows) + [
        "", f"From `{RESULTS_DIR}/results.json` and `{RESULTS_DIR}/corpus_full/results.json`; "
            f"what explains each failing claim: `{RESULTS_DIR}/report.md`."])


#: Generated sections by name: each function returns the section's Markdown.
SECTIONS: dict[str, Callable[[], str]] = {
    "geometry": _geometry_table,
    "corpus": lambda: _corpus_table(),
    "corpus_full": _corpus_full_table,
    "fits": _fits_table,
    "heldout": _heldout_table,
    "basis": _basis_table,
    "results": _results_table,
    "corpus_test": _corpus_test_table,
    "vowels": _vowels_table,
    "recording": _recording_table,
    "speed": _speed_table,
}


def _root() -> Path:
    root = checkout_root()
    if root is None:
        raise ConfigError("vocaltract docs works on a checkout of the repository (README.md "
                          "and data/*/README.md); this installation has none")
    return root


def update(check: bool = False) -> list[str]:
    """Rewrite every generated section of :data:`DOC_FILES` and every file of :data:`FILES`
    (``check``: only compare).

    Returns
    -------
    list of str
        ``file: section`` of the sections and ``file`` of the files that were (``check``:
        would be) changed.

    Raises
    ------
    ConfigError
        A section names no function of :data:`SECTIONS`, or a function of it has no
        section in any file.
    """
    root = _root()
    changed, seen, cache = [], set(), {}
    for rel in DOC_FILES:
        path = root / rel
        text = path.read_text()

        def fill(m, rel=rel):
            name = m.group("name")
            if name not in SECTIONS:
                raise ConfigError(f"{rel}: generated section {name!r} has no generator; "
                                  f"known: {sorted(SECTIONS)}")
            seen.add(name)
            if name not in cache:
                cache[name] = SECTIONS[name]().rstrip("\n") + "\n"
            if m.group("body") != cache[name]:
                changed.append(f"{rel}: {name}")
            return m.group(1) + cache[name] + m.group(4)

        new = _SECTION.sub(fill, text)
        if new != text and not check:
            path.write_text(new)
    missing = sorted(set(SECTIONS) - seen)
    if missing:
        raise ConfigError(f"generated sections {missing} appear in none of {DOC_FILES}")
    for rel, make in FILES.items():
        path = root / rel
        text = make()
        if not path.exists() or path.read_text() != text:
            changed.append(rel)
            if not check:
                path.write_text(text)
    return changed


def cmd_docs(args) -> int:
    try:
        changed = update(check=args.check)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    verb = "out of date" if args.check else "rewritten"
    for item in changed:
        print(f"{verb}: {item}", file=sys.stderr)
    if args.check and changed:
        print("run `./run exec vocaltract docs` to regenerate them", file=sys.stderr)
        return 1
    return 0


def register(sub) -> None:
    p = sub.add_parser("docs", help="regenerate the figures of README.md and the data "
                                    "READMEs from the files they describe")
    p.add_argument("--check", action="store_true",
                   help="change nothing; exit 1 if a generated section is out of date")
    p.set_defaults(func=cmd_docs)
