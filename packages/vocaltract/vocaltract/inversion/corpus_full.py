"""A second PB-like stand-in: every factor of Maeda's TNG and LRX blocks (issue 28, Sec. 1).

The shipped corpus (:mod:`vocaltract.inversion.corpus`) drives Maeda's (1990) *model*: the jaw,
three tongue factors and the larynx height. Maeda's *table* for PB holds more: the TNG block
has six tongue factors beside the jaw (P1..P6; the model keeps P1-P3, body, dorsum and tip)
and the LRX block four of its own beside the jaw (Y1, the larynx height, and P1..P3). The
factors the model drops carry the residual variation of PB's tongue and larynx shapes: over
PB's frames the jaw and three tongue factors account on average for 90.6 % of each contour
variable's variance and the seven factors for 97.3 %; the jaw and larynx height account for
11 % of the variance of the larynx edges' x and 88 % of the rear edge's y, the five LRX
factors for all of it (row sums of squared loadings of ``data/maeda_pb/pb1_spec.json``;
``tests/core/test_corpus_full.py`` recomputes them). This corpus generates all
eleven scores, so that the shapes hold that residual variation, and is otherwise built as
the shipped one.

Scores. Maeda's factor scores have zero mean, unit SD and zero mutual correlation over the
frames, each factor's share of the variance being carried by its loadings (squared column
sums 11.9, 5.3, 2.4, 0.98, 0.44, 0.26 for P1..P6 over the 25 contour variables). So every
score here has a sample SD (ddof=1) of exactly 1, and before the soft clip the twelve
columns (eleven scores and the protrusion) have identity sample correlation exactly: the
raw trajectories are centred, jointly whitened and soft-clipped to unit SD as in
:func:`vocaltract.inversion.corpus.generate_corpus` (the clip, identity within +-2.5 SD, keeps
every value within +-3 SD).

Trajectories. The five model parameters and the protrusion follow the shipped corpus's
trajectory model (sentences, pauses, CV(C) syllables, critically damped responses to
piecewise-constant targets; :func:`vocaltract.inversion.corpus._trajectory_targets`). The six
extra factors switch at the same phoneme boundaries: at each phoneme a residual tongue
factor's target is ``g_k = 0.5 g_{k-1} + N(0, 1)`` (each phoneme reshapes the tongue, with
coarticulation), a residual larynx factor's ``g_k = 0.7 g_{k-1} + N(0, 0.5)`` (as the
larynx height's, which also keeps part of its previous target), and at each pause
``N(0, 0.2)`` (near neutral); their time constants are the dorsum's (22 ms) and the
larynx's (35 ms). These are choices: the table says how much each factor varies, not how
fast. The extra targets are drawn after all the shipped model's draws, from the same
:class:`numpy.random.Generator`.

Frames. :meth:`FullCorpus.frame` evaluates Maeda's table with every factor
(:func:`vocaltract.physics.maeda.frame_from_factors`): tongue distances
``mean + sd * A[:, :7] @ (JW, P1..P6)`` clipped at the wall, larynx edges
``mean + sd * A_lrx @ (JW, Y1, P1..P3)``, MN from JW and the protrusion. The default corpus
(:data:`DEFAULT_SEED`) ships as ``data/corpus_full/pb_full_corpus.npz`` with a JSON sidecar.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vocaltract.inversion import corpus as base
from vocaltract.physics import maeda
from vocaltract.errors import ConfigError
from vocaltract.paths import DATA_DIR

GENERATOR_VERSION = 1
"""Version of the generating algorithm; bump it whenever a seed would give other numbers."""

DEFAULT_SEED = 19980328
"""Seed of the shipped full-factor corpus (its own; the shipped corpus's is 19980301)."""

TONGUE_FACTORS = ("tongue_body", "dorsum", "tip", "tongue_p4", "tongue_p5", "tongue_p6")
"""TNG's factors P1..P6 beside the jaw (P1-P3: Maeda's body, dorsum, tip)."""

LARYNX_FACTORS = ("larynx", "larynx_p1", "larynx_p2", "larynx_p3")
"""LRX's factors Y1 (Maeda's larynx height), P1..P3 beside the jaw."""

PARAMETER_NAMES = ("jaw",) + TONGUE_FACTORS + LARYNX_FACTORS
"""Columns of :attr:`FullCorpus.parameters` (SD units): JW, TNG P1..P6, LRX Y1, P1..P3."""

EXTRA_FACTORS = ("tongue_p4", "tongue_p5", "tongue_p6", "larynx_p1", "larynx_p2", "larynx_p3")
"""The factors the shipped corpus leaves out, in the order their targets are drawn."""

TIME_CONSTANTS_S = {"tongue_p4": base.TIME_CONSTANTS_S["dorsum"],
                    "tongue_p5": base.TIME_CONSTANTS_S["dorsum"],
                    "tongue_p6": base.TIME_CONSTANTS_S["dorsum"],
                    "larynx_p1": base.TIME_CONSTANTS_S["larynx"],
                    "larynx_p2": base.TIME_CONSTANTS_S["larynx"],
                    "larynx_p3": base.TIME_CONSTANTS_S["larynx"]}
"""Critically damped time constants of the extra factors (s): the dorsum's and larynx's."""

TARGET_MODEL = {"tongue": {"keep": 0.5, "sd": 1.0}, "larynx": {"keep": 0.7, "sd": 0.5},
                "pause_sd": 0.2}
"""Extra factors' targets: ``keep * previous + N(0, sd)`` per phoneme, ``N(0, pause_sd)`` at
a pause (raw units; the whitening sets the scale)."""

DEFAULT_PATH = DATA_DIR / "corpus_full" / "pb_full_corpus.npz"
"""The shipped full-factor corpus (+ ``.json`` sidecar)."""


@dataclass(frozen=True, eq=False)
class FullCorpus(base.Corpus):
    """A PB-like corpus of all of Maeda's TNG and LRX factor scores and jaw protrusion.

    As :class:`vocaltract.inversion.corpus.Corpus`, with ``parameters`` of shape (n, 11),
    columns :data:`PARAMETER_NAMES` (SD units, within +-3); frames through
    :func:`vocaltract.physics.maeda.frame_from_factors`.
    """

    parameter_names = PARAMETER_NAMES
    generator = "vocaltract.inversion.corpus_full.generate_full_corpus"
    description = ("PB-like stand-in for the Strasbourg x-ray corpus with every factor of "
                   "Maeda's TNG (JW, P1-P6) and LRX (Y1, P1-P3) blocks (SD units) and jaw "
                   "protrusion (m); issue 28")

    def frame(self, i: int, table: maeda.MaedaTable | None = None) -> base.CorpusFrame:
        """Frame ``i`` evaluated through Maeda's table with every factor."""
        p = self.parameters[i]
        return base.CorpusFrame(index=int(i), time=float(self.times[i]),
                                sentence=int(self.sentence[i]), parameters=p.copy(),
                                protrusion=float(self.protrusion[i]),
                                maeda=maeda.frame_from_factors(p[0], p[1:7], p[7:11],
                                                               table=table))

    def model_parameters(self) -> np.ndarray:
        """The five columns of Maeda's model (jaw, body, dorsum, tip, larynx), shape (n, 5)."""
        return self.parameters[:, [PARAMETER_NAMES.index(n) for n in base.PARAMETER_NAMES]]


def _extra_targets(rng: np.random.Generator, switch_t: np.ndarray,
                   offsets: np.ndarray) -> np.ndarray:
    """Targets (k, 6) of :data:`EXTRA_FACTORS` at the switch times ``switch_t`` (k,); a
    switch at a sentence offset starts a pause (:data:`TARGET_MODEL`)."""
    pause = np.isin(switch_t, offsets)
    out = np.empty((switch_t.size, len(EXTRA_FACTORS)))
    g = np.zeros(len(EXTRA_FACTORS))
    keep = np.array([TARGET_MODEL["tongue" if n.startswith("tongue") else "larynx"]["keep"]
                     for n in EXTRA_FACTORS])
    sd = np.array([TARGET_MODEL["tongue" if n.startswith("tongue") else "larynx"]["sd"]
                   for n in EXTRA_FACTORS])
    for k, is_pause in enumerate(pause):
        g = (rng.normal(0.0, TARGET_MODEL["pause_sd"], size=g.size) if is_pause
             else keep * g + rng.normal(0.0, sd))
        out[k] = g
    return out


def generate_full_corpus(n_frames: int = base.N_FRAMES, rate_hz: float = base.RATE_HZ,
                         seed: int | None = DEFAULT_SEED,
                         n_sentences: int = base.N_SENTENCES,
                         protrusion_sd_m: float = base.PROTRUSION_SD_M,
                         rng: np.random.Generator | None = None) -> FullCorpus:
    """Generate the full-factor corpus (module docstring).

    Parameters
    ----------
    n_frames, rate_hz, n_sentences, protrusion_sd_m
        As :func:`vocaltract.inversion.corpus.generate_corpus` (519 frames at 50 Hz in ten
        sentences, protrusion SD 1 mm).
    seed : int or None
        Seed of ``numpy.random.default_rng``; ignored when ``rng`` is given.
    rng : numpy.random.Generator, optional
        Injected generator.

    Returns
    -------
    FullCorpus
        ``parameters`` (n, 11), columns :data:`PARAMETER_NAMES`, each of sample SD (ddof=1)
        exactly 1 and strictly within +-3, mutual correlations ~0; protrusion of SD exactly
        ``protrusion_sd_m`` (m).
    """
    if n_frames < 2 or rate_hz <= 0.0 or n_sentences < 1:
        raise ValueError(f"generate_full_corpus: need n_frames >= 2, rate_hz > 0, "
                         f"n_sentences >= 1; got {n_frames}, {rate_hz}, {n_sentences}")
    if rng is None:
        rng = np.random.default_rng(seed)
    times, switch_t, targets, onsets, offsets = base._trajectory_targets(
        rng, n_frames, rate_hz, n_sentences)
    extra = _extra_targets(rng, switch_t, offsets)
    model_names = base.PARAMETER_NAMES + ("protrusion",)
    columns = PARAMETER_NAMES + ("protrusion",)
    all_targets = np.column_stack(
        [targets[:, model_names.index(n)] if n in model_names
         else extra[:, EXTRA_FACTORS.index(n)] for n in columns])
    tau = np.array([base.TIME_CONSTANTS_S.get(n, TIME_CONSTANTS_S.get(n)) for n in columns])
    raw = base._critically_damped(times, switch_t, all_targets, tau)
    m = len(PARAMETER_NAMES)
    clipped = base._whiten_and_clip(raw, np.eye(m))
    parameters, protrusion = clipped[:, :m], protrusion_sd_m * clipped[:, m]
    sentence = np.clip(np.searchsorted(offsets, times, side="right"), 0, n_sentences - 1)
    pause = ~np.any((times[:, None] >= onsets) & (times[:, None] < offsets), axis=1)
    settings = {"n_frames": int(n_frames), "rate_hz": float(rate_hz),
                "n_sentences": int(n_sentences), "correlation": "identity (11 x 11)",
                "protrusion_sd_m": float(protrusion_sd_m),
                "time_constants_s": {**base.TIME_CONSTANTS_S, **TIME_CONSTANTS_S},
                "extra_factor_targets": TARGET_MODEL, "phoneme_s": list(base.PHONEME_S),
                "pause_s": list(base.PAUSE_S),
                "clip_sd": [base.CLIP_KNEE_SD, base.CLIP_LIMIT_SD],
                "sentence_onsets_s": onsets.tolist(), "sentence_offsets_s": offsets.tolist()}
    return FullCorpus(times=times, parameters=parameters, protrusion=protrusion,
                      sentence=sentence.astype(np.int64), pause=pause, rate_hz=float(rate_hz),
                      seed=None if seed is None else int(seed),
                      generator_version=GENERATOR_VERSION, settings=settings)


def default_full_corpus(path=DEFAULT_PATH) -> FullCorpus:
    """The shipped full-factor corpus if it is current (:data:`GENERATOR_VERSION`,
    :data:`DEFAULT_SEED`), else the same corpus regenerated."""
    try:
        corpus = base.load_corpus(path)
    except ConfigError:
        return generate_full_corpus()
    if (not isinstance(corpus, FullCorpus) or corpus.generator_version != GENERATOR_VERSION
            or corpus.seed != DEFAULT_SEED):
        return generate_full_corpus()
    return corpus
