"""fit-corpus bookkeeping: frame ranges, sentence chains, warm starts on resume, the file.

No fitting here (that is the CLI's heavy job); these check the resumability logic on a
hand-made table whose expected chains follow from its sentence layout and done mask.
"""

import json

import numpy as np
import pytest

from vocaltract.errors import ConfigError
from vocaltract.inversion.audit import _successful_neighbour
from vocaltract.inversion.fit_corpus import FitsTable, parse_frames, plan_chains, plan_retries


def _table(sentence, done=(), success=()):
    n = len(sentence)
    t = FitsTable.empty(n, 5, [f"F{i}" for i in range(3)], ["a", "b"], 3, 4,
                        np.array(sentence), np.arange(n) / 50.0, {"cost": "cocontraction"})
    for i in done:
        t.store(i, {"success": i in success, "message": "x", "lam": np.full(3, 0.01 * i),
                    "q": np.zeros(5), "force": np.ones(3), "arc_fraction": np.linspace(0, 1, 4)})
    return t


def test_parse_frames():
    assert parse_frames(None, 10) == range(10)
    assert parse_frames("2:5", 10) == range(2, 5)
    assert parse_frames(":3", 10) == range(0, 3)
    assert parse_frames("7:", 10) == range(7, 10)
    with pytest.raises(ConfigError, match="A:B"):
        parse_frames("3", 10)
    with pytest.raises(ConfigError, match="no frame"):
        parse_frames("12:15", 10)


def test_chains_follow_sentences_and_skip_done_frames():
    sentence = [0, 0, 0, 0, 1, 1, 1, 2, 2]
    t = _table(sentence, done=(1, 5), success=(1,))
    chains = plan_chains(t, range(9))
    got = sorted((c, w is not None) for c, w, _ in chains)
    # frame 1 done and successful: frames 2-3 resume warm from it; frame 5 done but failed:
    # frame 6 starts cold; chains never cross a sentence boundary (3|4, 6|7)
    assert got == [([0], False), ([2, 3], True), ([4], False), ([6], False), ([7, 8], False)]
    warm = [w for c, w, _ in chains if c == [2, 3]][0]
    np.testing.assert_allclose(warm["lam"], 0.01)
    assert [len(c) for c, _, _ in chains] == sorted((len(c) for c, _, _ in chains),
                                                     reverse=True)
    assert not any(retry for _, _, retry in chains)
    assert plan_chains(t, range(2, 4)) and all(
        c[0] >= 2 and c[-1] < 4 for c, _, _ in plan_chains(t, range(2, 4)))
    t2 = _table(sentence, done=range(9), success=range(9))
    assert plan_chains(t2, range(9)) == []


def test_retries_run_backwards_from_the_next_success_of_the_sentence():
    sentence = [0, 0, 0, 0, 0, 1, 1, 1, 1]
    ok = (0, 3, 8)
    t = _table(sentence, done=range(9), success=ok)
    got = sorted((c, float(w["lam"][0])) for c, w, _ in plan_retries(t, range(9)))
    # 1-2 back from 3; 4 has no success after it in sentence 0 (5 starts sentence 1);
    # 5-7 back from 8
    assert got == [([2, 1], 0.03), ([7, 6, 5], 0.08)]
    assert [c for c, _, _ in plan_retries(t, range(0, 3))] == [[2, 1]]
    assert plan_retries(_table(sentence, done=range(9), success=range(9)), range(9)) == []
    # forwards: 1-2 and 4 from 3's predecessor 0 and from 3; 5-7 have no success before
    # them in sentence 1
    fwd = sorted((c, float(w["lam"][0])) for c, w, _ in plan_retries(t, range(9), "forward"))
    assert fwd == [([1, 2], 0.0), ([4], 0.03)]
    assert all(flag for _, _, flag in plan_retries(t, range(9), "forward"))
    # cold: every failed frame alone, from rest
    assert sorted(plan_retries(t, range(9), "cold")) == [([i], None, True)
                                                        for i in (1, 2, 4, 5, 6, 7)]
    with pytest.raises(ConfigError, match="retry pass"):
        plan_retries(t, range(9), "sideways")


def test_audit_starts_are_the_nearest_successes_of_the_sentence():
    t = _table([0, 0, 0, 0, 0, 1, 1, 1, 1], done=range(9), success=(0, 3, 8))
    assert [_successful_neighbour(t.a, 2, s) for s in (-1, 1)] == [0, 3]
    assert [_successful_neighbour(t.a, 4, s) for s in (-1, 1)] == [3, None]
    assert [_successful_neighbour(t.a, 5, s) for s in (-1, 1)] == [None, 8]


def test_table_file_round_trip(tmp_path):
    t = _table([0, 0, 1], done=(0, 2), success=(0,))
    path = t.save(tmp_path / "fits.npz")
    back = FitsTable.load(path)
    np.testing.assert_array_equal(back.a["done"], [True, False, True])
    np.testing.assert_array_equal(back.a["success"], [True, False, False])
    assert back.provenance == {"cost": "cocontraction"}
    s = back.summary()
    assert (s["done"], s["success"]) == (2, 1)
    assert s["failure_messages"] == {"x": 1}
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ConfigError, match="cannot read"):
        FitsTable.load(tmp_path / "junk.npz")
    np.savez(tmp_path / "partial.npz", provenance=np.array(json.dumps({})),
             done=np.zeros(2, bool))
    with pytest.raises(ConfigError, match="lacks"):
        FitsTable.load(tmp_path / "partial.npz")


def test_status_and_node_distance_in_the_table(tmp_path):
    """Rows carry the fit's status and largest node distance; the summary counts the
    statuses and gives the node distance of the successful and of the approximate frames."""
    t = _table([0, 0, 0], done=(0, 1, 2), success=(0,))
    t.store(1, {"status": "approximate", "node_distance_max": 8e-4})
    t.store(0, {"status": "optimal", "node_distance_max": 1e-5})
    t.store(2, {"status": "failed"})
    s = FitsTable.load(t.save(tmp_path / "fits.npz")).summary()
    assert s["status"] == {"approximate": 1, "failed": 1, "optimal": 1}
    assert s["node_distance_max"]["max"] == pytest.approx(1e-5)
    assert s["approximate_node_distance_max"]["median"] == pytest.approx(8e-4)


def test_files_of_before_issue_16_are_read(tmp_path):
    """A fits file without ``status`` and with the node distance under its old name
    (``node_contour_max_m``) loads with the status derived from success."""
    t = _table([0, 0, 1], done=(0, 2), success=(0,))
    a = dict(t.a)
    del a["status"]
    a["node_contour_max_m"] = a.pop("node_distance_max")
    a["node_contour_max_m"][0] = 2e-4
    np.savez(tmp_path / "old.npz", provenance=np.array(json.dumps({"cost": "force"})), **a)
    back = FitsTable.load(tmp_path / "old.npz")
    assert list(back.a["status"]) == ["optimal", "", "failed"]
    assert back.a["node_distance_max"][0] == pytest.approx(2e-4)
    assert "node_contour_max_m" not in back.a


# ---------------------------------------------------------------- the configuration hash
def _texts():
    from vocaltract.inversion.provenance import CONFIG_FILES
    return {rel: path.read_text() for rel, path in CONFIG_FILES.items() if path.exists()}


def test_config_hash_is_of_the_parameters_the_fit_reads():
    """Comments and layout leave the hash alone, and so do the sections a static fit never
    reads (the integrator, bench fit's settings); a parameter it reads changes it."""
    import yaml
    from vocaltract.inversion.provenance import config_hash

    texts = _texts()
    base = config_hash(texts)
    assert base == config_hash()
    commented = {rel: "# a comment added later\n" + text.replace(":", ":  ", 1)
                 for rel, text in texts.items()}
    assert config_hash(commented) == base

    def changed(rel, section, edit):
        doc = yaml.safe_load(texts[rel])
        edit(doc[section])
        return config_hash({**texts, rel: yaml.safe_dump(doc)})

    assert changed("config/model.yaml", "integrator",
                   lambda d: d.update(newton_max_iterations=99)) == base
    assert changed("config/fit.yaml", "benchmark", lambda d: d.update(frames=3)) == base
    assert changed("config/model.yaml", "tongue",
                   lambda d: d.update(mass_kg=d["mass_kg"] * 1.01)) != base
    assert changed("config/fit.yaml", "contour", lambda d: d.update(extra=1)) != base


def test_the_byte_hash_of_the_committed_fits_maps_to_their_parameters():
    """BYTE_HASHES, recomputed from git: the configuration files of the commit the committed
    fits name hash (bytes) to their stored config_sha256, and their parameters to the
    value it maps to."""
    import hashlib
    import subprocess
    from vocaltract.inversion.fit_corpus import DEFAULT_FITS, FitsTable
    from vocaltract.inversion.provenance import BYTE_HASHES, CONFIG_FILES, config_hash
    from vocaltract.paths import checkout_root

    root = checkout_root()
    if root is None:
        pytest.skip("not a git checkout: the commit of the fits cannot be read")
    prov = FitsTable.load(DEFAULT_FITS["cocontraction"]).provenance
    commit = prov["git_commit"].removesuffix("+dirty")
    texts = {}
    for rel in CONFIG_FILES:
        shown = subprocess.run(["git", "-C", str(root), "show", f"{commit}:{rel}"],
                               capture_output=True, text=True)
        if shown.returncode != 0:
            pytest.skip(f"commit {commit} is not in this clone ({shown.stderr.strip()})")
        texts[rel] = shown.stdout
    h = hashlib.sha256()
    for rel, text in texts.items():
        h.update(rel.encode() + b"\0" + text.encode() + b"\0")
    assert h.hexdigest() == prov["config_sha256"]
    assert BYTE_HASHES[prov["config_sha256"]] == config_hash(texts)


@pytest.mark.parametrize("cost", ["cocontraction", "force"])
def test_fit_corpus_resumes_the_committed_fits(tmp_path, cost):
    """As a user resumes on a fresh clone: `vocaltract fit-corpus` on (a copy of) the
    committed fits is not refused, refits nothing (every frame is done) and keeps every
    row."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path
    from vocaltract.inversion.fit_corpus import DEFAULT_FITS

    out = tmp_path / f"corpus_{cost}.npz"
    shutil.copy(DEFAULT_FITS[cost], out)
    before = FitsTable.load(out)
    vocaltract = Path(sys.executable).parent / "vocaltract"        # the console script
    run = subprocess.run([str(vocaltract), "fit-corpus", "--cost",
                          cost, "--out", str(out), "--frames", "0:10", "--jobs", "1",
                          "--no-progress", "--json"], capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["done"] == summary["frames"] == before.a["done"].size
    assert summary["success"] == int(before.a["success"].sum())
    after = FitsTable.load(out)
    np.testing.assert_array_equal(after.a["lam"], before.a["lam"])
