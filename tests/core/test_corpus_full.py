"""The full-factor PB-like corpus (vocaltract.inversion.corpus_full, issue 28 Sec. 1)."""

import hashlib
import json

import numpy as np
import pytest

from vocaltract.inversion import corpus, corpus_full
from vocaltract.physics import maeda


@pytest.fixture(scope="module")
def table():
    return maeda.load_table()


@pytest.fixture(scope="module")
def full():
    return corpus_full.generate_full_corpus()


def test_every_factor_of_tng_and_lrx(full, table):
    # the columns are exactly the TNG block's factors and the LRX block's own factors
    assert table.tng.factor_labels == ("JW", "P1", "P2", "P3", "P4", "P5", "P6")
    assert table.lrx.factor_labels == ("JW", "Y1", "P1", "P2", "P3")
    assert len(corpus_full.TONGUE_FACTORS) == len(table.tng.factor_labels) - 1
    assert len(corpus_full.LARYNX_FACTORS) == len(table.lrx.factor_labels) - 1
    assert full.parameters.shape == (519, 11) and full.protrusion.shape == (519,)
    assert full.seed == corpus_full.DEFAULT_SEED != corpus.DEFAULT_SEED
    # the same sentence/frame structure as the shipped corpus
    assert full.n_frames == 519 and full.rate_hz == 50.0
    assert np.array_equal(np.unique(full.sentence), np.arange(10))
    assert full.pause[0] and full.pause[-1]


@pytest.mark.parametrize("seed", [corpus_full.DEFAULT_SEED, 0, 1])
def test_unit_variance_uncorrelated_scores(seed):
    c = corpus_full.generate_full_corpus(seed=seed)
    p = c.parameters
    # Maeda's factor scores: unit SD (exact by construction), zero mean and correlation
    np.testing.assert_allclose(p.std(axis=0, ddof=1), 1.0, atol=1e-9)
    assert np.all(np.abs(p) < 3.0)
    assert np.all(np.abs(p.mean(axis=0)) < 0.05)
    r = np.corrcoef(np.column_stack([p, c.protrusion]), rowvar=False)
    assert np.abs(r - np.eye(12)).max() < 0.06
    assert c.protrusion.std(ddof=1) == pytest.approx(corpus.PROTRUSION_SD_M, rel=1e-9)


def test_frames_reproduce_maedas_tables(full, table):
    # independent evaluation of the tables' linear model in TEK units for one frame
    i = 123
    p = full.parameters[i]
    tng, lrx = table.tng, table.lrx
    d = tng.mean[1:] + tng.sd[1:] * sum(tng.loadings[1:, j] * p[j] for j in range(7))
    d = np.minimum(d, table.wal.mean)
    pts = table.line_origin_tek[6:31] + d[:, None] * table.line_direction_tek[6:31]
    contour = np.stack([-(pts[:, 0] - table.origin_tek[0]), pts[:, 1] - table.origin_tek[1]],
                       axis=1) / table.scale / 100.0
    fr = full.frame(i, table)
    np.testing.assert_allclose(fr.contour, contour, atol=1e-12)
    v = lrx.mean + lrx.sd * sum(lrx.loadings[:, j] * s for j, s in
                                enumerate([p[0], *p[7:11]]))
    y = ((v[2] + v[4]) / 2) / table.scale / 100.0       # mean of the two edges' y
    assert fr.larynx[1] == pytest.approx(y, abs=1e-12)
    np.testing.assert_allclose(fr.mn, fr.maeda.mn + [full.protrusion[i], 0.0])


def test_reduces_to_maedas_model_without_the_extra_factors(table):
    rng = np.random.default_rng(5)
    for jaw, body, dorsum, tip, lx in rng.uniform(-2.5, 2.5, size=(5, 5)):
        a = maeda.frame_from_parameters(jaw, body, dorsum, tip, lx, table=table)
        b = maeda.frame_from_factors(jaw, [body, dorsum, tip, 0, 0, 0], [lx, 0, 0, 0], table)
        np.testing.assert_allclose(b.contour, a.contour, atol=1e-14)
        np.testing.assert_allclose(b.larynx, a.larynx, atol=1e-14)
        np.testing.assert_allclose(b.mn, a.mn, atol=1e-14)
    with pytest.raises(ValueError, match="at most"):
        maeda.frame_from_factors(0.0, np.zeros(7), [0.0], table)


def test_extra_factors_hold_residual_variation(full, table):
    # the seven tongue factors explain more of the contour variables than the four of
    # Maeda's model (row sums of squared loadings, per variable)
    a = table.tng.loadings[1:]
    share4, share7 = (a[:, :4] ** 2).sum(axis=1), (a ** 2).sum(axis=1)
    assert np.all(share7 >= share4) and share4.mean() == pytest.approx(0.906, abs=5e-4)
    assert share7.mean() == pytest.approx(0.973, abs=5e-4)
    # so the corpus's contours differ from the model's at the same five scores
    sub = full.model_parameters()
    diff = [np.abs(full.frame(i, table).contour
                   - maeda.frame_from_parameters(*sub[i], table=table).contour).max()
            for i in range(0, full.n_frames, 13)]
    assert np.median(diff) > 1e-3                        # m: millimetres of residual shape


def test_seed_reproduces_the_shipped_files(full):
    assert corpus_full.DEFAULT_PATH.exists()
    shipped = corpus.load_corpus(corpus_full.DEFAULT_PATH)
    assert isinstance(shipped, corpus_full.FullCorpus)
    assert shipped.generator_version == corpus_full.GENERATOR_VERSION, \
        "generator changed: rewrite data/corpus_full (see data/corpus_full/README.md)"
    np.testing.assert_allclose(shipped.parameters, full.parameters, rtol=0, atol=1e-12)
    np.testing.assert_allclose(shipped.protrusion, full.protrusion, rtol=0, atol=1e-15)
    assert np.array_equal(shipped.sentence, full.sentence)
    meta = json.loads(corpus_full.DEFAULT_PATH.with_suffix(".json").read_text())
    assert meta["generator"] == corpus_full.FullCorpus.generator
    assert meta["parameter_names"] == list(corpus_full.PARAMETER_NAMES)
    assert meta["sha256"]["sentence"] == hashlib.sha256(
        np.ascontiguousarray(full.sentence).tobytes()).hexdigest()
    assert corpus_full.default_full_corpus().seed == corpus_full.DEFAULT_SEED


def test_determinism_and_round_trip(tmp_path):
    a = corpus_full.generate_full_corpus(seed=4)
    b = corpus_full.generate_full_corpus(rng=np.random.default_rng(4))
    c = corpus_full.generate_full_corpus(seed=5)
    assert np.array_equal(a.parameters, b.parameters)
    assert not np.allclose(a.parameters, c.parameters)
    back = corpus.load_corpus(corpus.save_corpus(a, tmp_path / "f.npz"))
    assert isinstance(back, corpus_full.FullCorpus)
    assert np.array_equal(back.parameters, a.parameters)
    assert back.parameter("tongue_p6").shape == (a.n_frames,)
