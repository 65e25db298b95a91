"""Every ``vocaltract`` subcommand, run as a user runs it (the console script, in a temporary
folder), each on a reduced input (the paper's 6 x 8 mesh, few steps or frames, ``--quick``
where there is one), its output checked for what it means, not only for its exit status.
Benchmarks run in a reduced form so that a benchmark that breaks fails the suite; their
speeds are not checked here.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from vocaltract.paths import CONFIG_DIR

#: The console script of the environment running the tests.
VOCALTRACT = Path(sys.executable).parent / "vocaltract"
ROOT = Path(__file__).resolve().parents[2]
#: Fibres per muscle in the paper's model (Sanguineti et al. 1998, Table I).
COUNTS = {"GG": 5, "HG": 3, "SG": 2, "MH": 4, "SL": 6, "IL": 2, "VE": 3, "OP": 2, "RE": 1,
          "CL": 1, "AT": 1, "PT": 1, "SP": 1, "IP": 1, "TH": 1, "SH": 1, "ST": 1}


def vocaltract(*args, cwd, env=None, timeout=900, check=True):
    """Run ``vocaltract ARGS`` in ``cwd``; the CompletedProcess (exit status 0 unless
    ``check`` is False)."""
    run = subprocess.run([str(VOCALTRACT), *map(str, args)], cwd=cwd, capture_output=True,
                         text=True, timeout=timeout, env=env)
    if check:
        assert run.returncode == 0, f"vocaltract {' '.join(map(str, args))}:\n{run.stderr}"
    return run


def _json(run):
    """The one JSON object a ``--json`` command prints on stdout."""
    lines = [line for line in run.stdout.splitlines() if line.strip()]
    assert len(lines) == 1, run.stdout
    return json.loads(lines[0])


def _png(path):
    data = Path(path).read_bytes()
    return data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 1000


# ------------------------------------------------------------------------------ geometry
def test_geometry_prints_the_paper_mesh_and_plots_it(tmp_path):
    doc = _json(vocaltract("geometry", "--json", "--plot", tmp_path / "g.png", cwd=tmp_path))
    model = yaml.safe_load((CONFIG_DIR / "model.yaml").read_text())
    assert (doc["rows"], doc["cols"]) == (6, 8) and len(doc["nodes"]) == 48
    assert doc["tongue_mass"] == model["tongue"]["mass_kg"]
    muscles = [f["muscle"] for f in doc["fibres"]]
    assert {m: muscles.count(m) for m in COUNTS} == COUNTS and len(muscles) == 36
    assert all(f["rest_length"] > 0 for f in doc["fibres"])
    assert set(doc["landmarks"]) == {"MN", "TT", "TB", "TD"}
    # the tongue tip lies in front of the dorsum, the incisor in front of both (x forward)
    lm = doc["landmarks"]
    assert lm["MN"][0] > lm["TT"][0] > lm["TD"][0]
    assert _png(tmp_path / "g.png")
    text = vocaltract("geometry", cwd=tmp_path).stdout
    assert "mesh 6 x 8" in text and "36 fibres" in text


# ------------------------------------------------------------------------------ simulate
def test_simulate_takes_rest_minus_n_and_the_same_input_as_npy(tmp_path):
    """``--lambda rest-2`` (rest lengths minus 2 mm, held) and a .npy file holding those
    lambdas step by step are the same input: the same trajectory; it moves the tongue."""
    from vocaltract.physics.model import Model

    model = Model.from_config()
    steps = 50
    duration = steps * model.dt
    held = np.tile(model.rest_lengths() - 0.002, (steps, 1))
    np.save(tmp_path / "lam.npy", held)
    runs = {}
    for name, spec in (("rest", "rest-2"), ("npy", tmp_path / "lam.npy")):
        doc = _json(vocaltract("simulate", "--duration", duration, "--lambda", spec,
                               "--out", tmp_path / name, "--json", cwd=tmp_path))
        assert doc["steps"] == steps
        assert _png(doc["plot"])
        runs[name] = np.load(doc["arrays"])
        final = {k: v[-1] for k, v in runs[name].items() if k.startswith("landmark_")}
        for k, xy in doc["final_landmarks_m"].items():
            np.testing.assert_array_equal(final[f"landmark_{k}"], xy)
    rest, npy = runs["rest"], runs["npy"]
    assert rest["t"][-1] == pytest.approx(duration)
    np.testing.assert_allclose(npy["nodes"], rest["nodes"], rtol=0, atol=1e-12)
    assert np.ptp(rest["nodes"], axis=0).max() > 1e-5           # activation moved it
    bad = vocaltract("simulate", "--lambda", "nonsense", "--out", tmp_path / "x",
                     cwd=tmp_path, check=False)
    assert bad.returncode != 0 and "expected 'rest-2'" in bad.stderr


# ---------------------------------------------------------------------------------- docs
def test_docs_rewrites_a_stale_section(tmp_path):
    """``vocaltract docs`` (write mode) on a copy of the checkout whose README has a stale
    generated section: it rewrites that section, to what the checkout has (which
    test_docs checks is up to date), and a --check afterwards finds nothing."""
    from vocaltract.io import docs

    clone = tmp_path / "clone"
    (clone / ".git").mkdir(parents=True)               # what checkout_root() looks for
    shutil.copytree(ROOT / "data", clone / "data")
    shutil.copytree(ROOT / "docs", clone / "docs")
    shutil.copy(ROOT / "README.md", clone / "README.md")
    readme = clone / "README.md"
    text = readme.read_text()
    name = "fits"                                       # the table of data/fits
    stale = docs._SECTION.sub(lambda m: m.group(1) + "stale\n" + m.group(4)
                              if m.group("name") == name else m.group(0), text)
    assert stale != text
    readme.write_text(stale)
    env = {**os.environ, "VOCALTRACT_DATA_DIR": str(clone / "data")}
    check = vocaltract("docs", "--check", cwd=tmp_path, env=env, check=False)
    assert check.returncode == 1 and f"out of date: README.md: {name}" in check.stderr
    run = vocaltract("docs", cwd=tmp_path, env=env)
    assert f"rewritten: README.md: {name}" in run.stderr
    assert readme.read_text() == text
    assert vocaltract("docs", "--check", cwd=tmp_path, env=env).returncode == 0


# ----------------------------------------------------------------------------- bench sim
def test_bench_sim_in_a_reduced_form(tmp_path):
    """50 ms against the scipy reference and a two-mesh scaling table of 20 ms each: the
    fixed-step BDF2 agrees with the reference to 0.05 mm (as over 1 s in test_dynamics),
    each mesh is timed in both Newton forms, one of them the configured."""
    from vocaltract.physics.model import Model

    doc = _json(vocaltract("bench", "sim", "--duration", 0.05, "--meshes", "6x8,12x16",
                           "--scaling-duration", 0.02, "--json", cwd=tmp_path))
    assert doc["duration_s"] == 0.05 and doc["dof"] == Model.from_config().ndof
    assert 0 <= doc["max_node_error_m"] < 5e-5
    assert doc["residuals_per_step"] >= 1.0 and doc["reference"]["nfev"] > 0
    meshes = [(r["rows"], r["cols"], r["newton"]) for r in doc["scaling"]]
    assert meshes == [(6, 8, "dense"), (6, 8, "envelope"), (12, 16, "dense"),
                      (12, 16, "envelope")]
    for rows, cols in ((6, 8), (12, 16)):
        forms = [r for r in doc["scaling"] if (r["rows"], r["cols"]) == (rows, cols)]
        assert sum(r["configured"] for r in forms) == 1
        assert all(r["dof"] == Model.from_config(rows, cols).ndof for r in forms)
    assert np.isfinite(doc["scaling_exponent"])
    bad = vocaltract("bench", "sim", "--meshes", "6x8", cwd=tmp_path, check=False)
    assert bad.returncode == 2 and "at least two meshes" in bad.stderr
    bad = vocaltract("bench", "sim", "--baseline", "no-such-ref", cwd=tmp_path, check=False)
    assert bad.returncode == 1 and bad.stderr.strip().splitlines() == [
        "vocaltract: error: --baseline no-such-ref: not a commit of this checkout"]


def test_bench_sim_saves_what_it_prints(tmp_path):
    """``--save FILE`` writes the printed result with the command line that made it (the
    README's speed table is such a file)."""
    out = tmp_path / "bench.json"
    args = ("bench", "sim", "--duration", 0.01, "--meshes", "6x8,8x10",
            "--scaling-duration", 0.01, "--json", "--save", out)
    doc = _json(vocaltract(*args, cwd=tmp_path))
    assert json.loads(out.read_text()) == doc
    assert doc["command"] == "vocaltract " + " ".join(str(a) for a in args)


# ----------------------------------------------------------------------------- stability
def test_stability_reports_a_stable_rest_posture(tmp_path):
    """rest-2 with the configured fibre viscosity: the least stable mode decays (the
    finding of tests/core/test_stability.py, here through the command); the report is
    consistent with itself and with config/model.yaml."""
    model = yaml.safe_load((CONFIG_DIR / "model.yaml").read_text())
    doc = _json(vocaltract("stability", "--posture", "rest-2", "--modes", 2, "--json",
                           cwd=tmp_path))
    assert doc["viscosity_time_s"] == model["muscle"]["viscosity_time_s"]
    assert doc["dt_s"] == model["integrator"]["dt_s"]
    assert doc["delay_steps"] == round(model["muscle"]["reflex_delay_s"] / doc["dt_s"])
    row, = doc["postures"]
    assert row["posture"] == "rest-2" and doc["worst"] == row
    assert row["growth_rate_per_s"] < 0 and doc["stable"] is True
    assert all(0.0 <= v <= 1.0 for v in row["energy_share"].values())
    assert row["dominant"] == max(row["energy_share"], key=row["energy_share"].get)
    # frequencies are known modulo 1 / T, T = (D + 1) dt (the step map's period)
    assert 0 <= row["frequency_hz"] <= 0.5 / ((doc["delay_steps"] + 1) * doc["dt_s"])


# ----------------------------------------------------------------------- derive-commands
def test_derive_commands_makes_the_committed_basis_of_the_committed_fits(tmp_path):
    """derive-commands on data/fits/corpus_cocontraction.npz: every successful frame used,
    the file's provenance names the fits by their SHA-256 and finds the current parameters
    those of the fits; cocontraction raises every fibre's force (Sec. II A); and the basis
    is the committed data/commands one (derived from the same fits)."""
    import hashlib
    from vocaltract.control.commands import DEFAULT_BASIS_PATHS, load_basis
    from vocaltract.inversion.fit_corpus import DEFAULT_FITS

    fits = DEFAULT_FITS["cocontraction"]
    with np.load(fits) as z:
        successful = int(np.sum(z["done"] & z["success"]))
    out = tmp_path / "basis.yaml"
    doc = _json(vocaltract("derive-commands", "--out", out, "--json", cwd=tmp_path))
    assert doc["frames_used"] == successful
    check = doc["cocontraction_check"]
    assert check["fibres_force_rises"] == check["fibres"] == 36, check
    basis = load_basis(out)
    prov = basis.provenance
    assert prov["fits_sha256"] == hashlib.sha256(fits.read_bytes()).hexdigest()
    assert prov["model_config_matches_fits"] is True
    committed = load_basis(DEFAULT_BASIS_PATHS["cocontraction"])
    assert basis.fibre_names == committed.fibre_names
    np.testing.assert_allclose(basis.directions, committed.directions, atol=1e-6)
    np.testing.assert_allclose(basis.sd, committed.sd, rtol=1e-6)


# ----------------------------------------------------------------------------- bench fit
def test_bench_fit_in_a_reduced_form_reports_every_variant(tmp_path):
    """One corpus frame (141), the production solver and a variant that fails (one that
    config/fit.yaml does not have), two frames of the sentence run. The failing variant is
    reported as failed and the benchmark goes on (a variant that raised, the previous
    fitter's ZeroDivisionError at frame 141, once killed the whole benchmark after 7.6
    minutes). The top level has the production solver's warm and cold times and success
    rate. The production solver's verdict agrees with the committed corpus fit of that
    frame."""
    from vocaltract.inversion.corpus import default_corpus
    from vocaltract.inversion.fit_corpus import DEFAULT_FITS, FitsTable
    from vocaltract.inversion.fit_parameters import load_fit_parameters

    frame, sentence = 141, 5
    production = load_fit_parameters()["solver"]["default"]
    doc = _json(vocaltract("bench", "fit", "--start", frame, "--frames", 1, "--solvers",
                           f"{production},no_such_variant", "--sentence", sentence,
                           "--sentence-frames", 2, "--json", cwd=tmp_path, timeout=1200))
    assert doc["production"] == production and doc["n_frames"] == 1
    assert set(doc["solvers"]) == {production, "no_such_variant"}
    assert "no_such_variant" in doc["solvers"]["no_such_variant"]["failed"]
    entry = doc["solvers"][production]
    for kind in ("cold", "warm"):
        assert sum(entry[kind]["status"].values()) == 1, kind
        assert 0.0 <= entry[kind]["success_rate"] <= 1.0
        assert doc[kind] == {"median_s": entry[kind]["wall_s"]["median"],
                             "p90_s": entry[kind]["wall_s"]["p90"]}
    assert doc["success_rate"] == entry["warm"]["success_rate"]
    table = FitsTable.load(DEFAULT_FITS["cocontraction"])
    fitted = bool(table.a["success"][frame])
    assert (doc["solvers"][production]["cold"]["success_rate"] == 1.0) == fitted
    assert [f["frame"] for f in doc["failures"]] == ([] if fitted else [frame])
    idx = np.flatnonzero(default_corpus().sentence == sentence)[:2]
    assert doc["sentence"]["sentence"] == sentence
    assert doc["sentence"]["frames"] == f"{idx[0]}..{idx[-1]}"
    assert sum(doc["sentence"]["status"].values()) == 2


# ----------------------------------------------------------------------------- fit-audit
def test_fit_audit_finds_a_configuration_for_a_frame_known_to_have_one(tmp_path):
    """A copy of the committed fits with one successful frame marked unsuccessful: the
    audit searches that frame alone (from its neighbours' fits and cold) and finds a
    configuration meeting the node tolerance, which the frame is known to have."""
    from vocaltract.inversion.fit_corpus import DEFAULT_FITS, FitsTable

    table = FitsTable.load(DEFAULT_FITS["cocontraction"])
    ok = np.flatnonzero(table.a["done"] & table.a["success"])
    frame = int(ok[ok.size // 2])
    table.a["success"][frame] = False
    table.a["status"][frame] = "approximate"
    fits = table.save(tmp_path / "fits.npz")
    run = vocaltract("fit-audit", "--fits", fits, "--jobs", 1, "--no-progress", "--json",
                     "--out", tmp_path / "audit.json", "--plot", tmp_path / "audit.png",
                     cwd=tmp_path)
    doc = _json(run)
    assert doc == json.loads((tmp_path / "audit.json").read_text())
    assert _png(tmp_path / "audit.png")
    assert (doc["frames"], doc["failed"]) == (table.a["done"].size,
                                             int(np.sum(~table.a["success"])))
    row = next(r for r in doc["per_frame"] if r["frame"] == frame)
    assert row["min_node_distance_m"] is not None
    assert row["min_node_distance_m"] <= doc["node_tolerance_m"]
    assert frame not in [r["frame"] for r in doc["per_frame"]
                         if r["min_node_distance_m"] is None
                         or r["min_node_distance_m"] > doc["node_tolerance_m"]]


# --------------------------------------------------------------------------- fit-heldout
def _exact_mann_whitney_p(x, y):
    """Two-sided exact Mann-Whitney p-value by enumerating every split of the pooled
    values (no ties): the share of splits whose U is as far from its mean as the
    observed one."""
    import itertools

    pooled = list(x) + list(y)
    n = len(x)

    def u(first):
        return sum(a > b for a in first for b in (v for v in pooled if v not in first))
    mean = n * len(y) / 2
    observed = abs(u(list(x)) - mean)
    splits = [abs(u(list(c)) - mean) for c in itertools.combinations(pooled, n)]
    return sum(s >= observed - 1e-12 for s in splits) / len(splits)


def _fisher_two_sided_p(table):
    """Fisher's exact test, two-sided: the probability (hypergeometric, margins fixed) of
    every table no more likely than the observed one."""
    from math import comb

    (a, b), (c, d) = table
    rows, col, n = a + b, a + c, a + b + c + d

    def p(k):
        return comb(col, k) * comb(n - col, rows - k) / comb(n, rows)
    ks = range(max(0, rows + col - n), min(rows, col) + 1)
    return sum(p(k) for k in ks if p(k) <= p(a) * (1 + 1e-9))


def test_fit_heldout_summary_and_tests_follow_from_its_frames(tmp_path):
    """Three held-out and three corpus frames, fitted cold: the report's counts, Wilson
    interval, Fisher and Mann-Whitney p-values are those of its own per-frame rows,
    recomputed here from their definitions (exact enumeration, hypergeometric, the
    Wilson formula); the corpus frames are the seed's draw."""
    from vocaltract.inversion.heldout import DEFAULT_SEED, draw_samples

    n = 3
    doc = _json(vocaltract("fit-heldout", "--n", n, "--jobs", 1, "--no-progress", "--json",
                           "--out", tmp_path / "h.json", cwd=tmp_path))
    assert doc["seed"] == DEFAULT_SEED and doc["n"] == n
    rows = {s: [r for r in doc["per_frame"] if r["sample"] == s] for s in ("heldout", "corpus")}
    assert [len(v) for v in rows.values()] == [n, n]
    assert sorted(r["key"] for r in rows["corpus"]) == sorted(draw_samples(n)[1])
    z = 1.959963984540054
    for sample, got in rows.items():
        k = sum(r["success"] for r in got)
        summary = doc[sample]
        assert (summary["frames"], summary["success"]) == (n, k)
        p = k / n
        centre, half = p + z * z / (2 * n), z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        lo, hi = (centre - half) / (1 + z * z / n), (centre + half) / (1 + z * z / n)
        assert summary["success_rate_95ci"] == pytest.approx([lo, hi], abs=1e-9)
    table = [[doc[s]["success"], n - doc[s]["success"]] for s in ("heldout", "corpus")]
    assert doc["fisher_exact_p"] == pytest.approx(_fisher_two_sided_p(table))
    for key in ("contour_rms_m", "max_contour_dist_m"):
        x, y = ([r[key] for r in rows[s] if r["success"]] for s in ("heldout", "corpus"))
        if x and y:
            assert doc["mann_whitney_p"][key] == pytest.approx(_exact_mann_whitney_p(x, y))
        else:
            assert doc["mann_whitney_p"][key] is None
    assert json.loads((tmp_path / "h.json").read_text())["per_frame"] == doc["per_frame"]


# --------------------------------------------------------------------------- experiments
@pytest.fixture(scope="module")
def experiments_all(tmp_path_factory):
    """``vocaltract experiments all --quick`` on the committed bases (one worker)."""
    from vocaltract.analysis.experiments import EXPERIMENTS

    tmp = tmp_path_factory.mktemp("experiments_all")
    doc = _json(vocaltract("experiments", "all", "--quick", "--out", tmp / "out", "--json",
                           "--no-progress", "--jobs", 1, cwd=tmp))
    results = json.loads((tmp / "out" / "results.json").read_text())
    return EXPERIMENTS, doc, results, tmp / "out"


def test_experiments_all_runs_every_experiment(experiments_all):
    names, doc, results, out = experiments_all
    assert set(doc["experiments"]) == set(names) == set(results["experiments"])
    assert results["meta"]["quick"] is True
    report = (out / "report.md").read_text()
    for name, entry in doc["experiments"].items():
        assert entry["status"] == "done", (name, entry["reason"])
        for figure in entry["figures"]:
            assert _png(figure), figure
            assert Path(figure).name in report, figure


def test_experiments_additivity_reports_its_own_numbers(experiments_all):
    """Fig. 7: each comparison is the direction SD of its command's point in the per-command
    results, against the paper's value, with their difference."""
    _, doc, results, _ = experiments_all
    per = results["experiments"]["additivity"]["results"]["per_command"]
    comparisons = doc["experiments"]["additivity"]["comparisons"]
    assert comparisons
    for c in comparisons:
        command, rest = c["quantity"].split(": SD of the ")
        point = rest.split()[0]
        assert c["ours"] == per[command]["nodes"][point]["direction_sd_deg"]
        assert 0.0 <= c["ours"] < 180.0
        assert c["difference"] == pytest.approx(c["ours"] - c["paper"])


def test_experiments_ablations_verdicts_follow_from_their_numbers(experiments_all):
    """Each variant's Fig. 7 verdict is 'within additivity_factor x the paper's SD' of its
    own numbers; the baseline variant is the additivity experiment's protocol (the same
    numbers); a claim failing in the baseline is attributed to the variants where it holds,
    and reported as failing ('holds in no variant' when none)."""
    _, doc, results, _ = experiments_all
    abl = results["experiments"]["ablations"]["results"]
    factor = abl["additivity_factor"]
    variants = {v["name"]: v for v in abl["variants"]}
    for v in variants.values():
        for quantity, claim in v["claims"].items():
            if quantity.startswith("Fig. 7 "):
                assert claim["holds"] == (claim["ours"] <= factor * claim["paper"]), quantity
    additivity = {c["quantity"].split(":")[0]: c["ours"]
                  for c in doc["experiments"]["additivity"]["comparisons"]}
    for quantity, claim in variants["baseline"]["claims"].items():
        if quantity.startswith("Fig. 7 "):
            command = quantity[len("Fig. 7 "):].split(":")[0]
            assert claim["ours"] == pytest.approx(additivity[command]), quantity
    failing = {q for q, c in variants["baseline"]["claims"].items() if not c["holds"]}
    assert set(abl["attribution"]) == failing
    for quantity, where in abl["attribution"].items():
        assert where == [n for n, v in variants.items()
                         if n != "baseline" and v["claims"][quantity]["holds"]]
    reported = {c["quantity"]: c for c in doc["experiments"]["ablations"]["comparisons"]}
    assert set(reported) == failing
    for quantity, c in reported.items():
        assert c["ours"] == "fails"
        assert (c["note"] == "holds in no variant") == (not abl["attribution"][quantity])


# ------------------------------------------------------------------------------ compile
def test_compile_fills_the_cache_and_says_where(tmp_path):
    """``vocaltract compile`` (warm in the test environment: the bootstrap compiled) exits
    0 and names the cache it filled."""
    run = vocaltract("compile", cwd=tmp_path)
    assert "cached in" in run.stderr


# ------------------------------------------------------------------------------ recordings
def test_synth_recording_check_in_a_reduced_form(tmp_path):
    """``vocaltract synth-recording OUT --check`` as a user runs it, on 8 frames: the files
    of an XRMB session, then import + fit-sequence + the comparison with the truth; every
    frame meets the criterion and the pellets are found within noise (0.1 mm) of the
    truth plus the criterion's 0.5 mm."""
    out = _json(vocaltract("synth-recording", tmp_path / "s", "--frames", 8, "--check",
                           "--jobs", 1, "--save", tmp_path / "check.json", cwd=tmp_path))
    assert {p.name for p in (tmp_path / "s").iterdir()} >= {"session.txy", "session_pal.dat",
                                                           "truth.npz", "import"}
    check = out["check"]
    assert check["frames"] == 8 and check["success_rate"] == 1.0
    assert check["pellet_error_m"]["max"] < 5e-4 + 5e-4
    assert json.loads((tmp_path / "check.json").read_text())["check"] == check
