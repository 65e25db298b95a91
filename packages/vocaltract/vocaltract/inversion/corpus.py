"""A seeded PB-like corpus standing in for the Strasbourg x-ray data.

The paper fits its model to the Strasbourg data base (Sanguineti et al. 1998, Sec. II A):
519 midsagittal frames at 50 Hz of speaker PB producing ten short French sentences at a
normal-to-fast rate. The traced films are not available, but Maeda's (1990) linear model of
the same films is (:mod:`vocaltract.physics.maeda`). This module generates, deterministically from
a
seed, trajectories of Maeda's five parameters (jaw, tongue body, dorsum, tip, larynx; SD
units) with the statistics and time structure of such a corpus, plus a jaw-protrusion
trajectory (m) that Maeda's model lacks.

Trajectory model
----------------
The 519/50 = 10.38 s are split into ten sentences separated by pauses of 120-250 ms
(:data:`PAUSE_S`) with neutral targets. Within a sentence, phoneme-like targets follow each
other every 70-110 ms (:data:`PHONEME_S`), organised in CV(C) syllables, hence a syllable rate
of about 5.5 Hz (normal-to-fast French). Vowels drive the jaw open (positive ``jaw``: Maeda's
JW is the vertical incisor opening) and set new tongue-body and dorsum targets; consonants
close the jaw, set a new tongue-tip target half of the time (coronals) and a new dorsum
target 30 % of the time (dorsals), the other articulators coarticulating (keeping their
target plus a small perturbation). Each articulator follows its piecewise-constant target
through a critically damped second-order system, with the exact step response

    s(t) = 1 - (1 + t / tau) exp(-t / tau),     x(t) = x0 + sum_k (g_k - g_{k-1}) s(t - t_k),

and its own time constant :data:`TIME_CONSTANTS_S` (jaw and larynx slowest, tongue tip
fastest: bony versus soft structures, cf. the paper's Sec. II D).

Correlation and scale
---------------------
Maeda's parameters are factor scores: the jaw factor is JW standardised, and the tongue
factors are principal components of what remains after the jaw's linear contribution is
removed. Over PB's frames they therefore have zero mean, unit SD and zero mutual correlation
*by construction*; the speech-typical jaw-tongue covariation lives in the loadings (every
tongue variable loads on JW), not in the parameters. The generator reproduces this exactly:
the raw trajectories are centred and jointly whitened with the symmetric inverse square root
of their sample covariance (a near-identity mixing, since they are generated nearly
independent), so before clipping the sample covariance of the Maeda parameters equals
``correlation`` (identity by default; pass another matrix to study a correlated corpus) and
protrusion is uncorrelated with all of them. A soft clip (identity within +-2.5 SD,
tanh-saturated to +-3 SD beyond) then keeps every value inside Maeda's usual range. Before
clipping, each column is scaled by the factor (1.00-1.11 over 40 seeds) that brings its SD
after the clip back to exactly 1. The clip touches 1-4 % of the values. It leaves the means
within 0.03 SD of 0 and the correlations within 0.04 of ``correlation`` (40 seeds).

Jaw protrusion
--------------
Horizontal jaw translation (protrusion/retraction along the articular eminence) is the
paper's sixth command and is controlled independently of jaw rotation in speech
(Ostry & Munhall 1994, J. Neurophysiol. 71:1528; Vatikiotis-Bateson & Ostry 1995; Flanagan,
Ostry & Feldman 1990). Maeda's model has no such parameter, so it is generated here as an
independent smooth trajectory (syllable-rate targets, jaw time constant) with SD
:data:`PROTRUSION_SD_M` = 1.0 mm, soft-clipped to within +-3 mm. The value is a choice, not
a measurement of PB. The studies above show that speech translations are smaller than
those of mastication and of the order of millimetres, but the abstracts we could consult
give no corpus SD. The one figure found is a token-to-token SD of horizontal jaw position
of about 0.2 mm within a single phonetic context (Shiller et al. 1999, J. Neurosci.,
Table 2); variation across a phonetically varied corpus must be several times larger.
1 mm (a +-3 mm range) is therefore an order-of-magnitude setting; pass ``protrusion_sd_m``
to change it. It is made uncorrelated with ``jaw`` so that the protrusion command can be
identified in the regression step of the paper's factor analysis (Sec. II A). Real
speakers translate the jaw forward as they open it (Edwards & Harris 1990), and that
coupling is deliberately left out.
The frames apply it to the lower incisor MN as a horizontal (anterior) shift.

Determinism: everything derives from one :class:`numpy.random.Generator` seeded by ``seed``;
:data:`GENERATOR_VERSION` changes whenever the same seed would give other numbers. The
default corpus (:data:`DEFAULT_SEED`) ships as ``data/corpus/pb_like_corpus.npz`` with a JSON
sidecar; :func:`default_corpus` loads it, or regenerates it if it is missing or stale.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from scipy.optimize import brentq

from vocaltract.physics import maeda
from vocaltract.errors import ConfigError
from vocaltract.paths import DATA_DIR

GENERATOR_VERSION = 1
"""Version of the generating algorithm; bump it whenever a seed would give other numbers."""

DEFAULT_SEED = 19980301
"""Seed of the shipped corpus (JASA 103(3), March 1998)."""

N_FRAMES = 519
"""Frames of the Strasbourg data base (Sec. II A)."""

RATE_HZ = 50.0
"""X-ray frame rate (Sec. II A), Hz."""

N_SENTENCES = 10
"""Sentences of the Strasbourg data base (Sec. II A)."""

PARAMETER_NAMES = ("jaw", "tongue_body", "dorsum", "tip", "larynx")
"""Maeda's parameters, in the order of :attr:`Corpus.parameters` columns (SD units)."""

TIME_CONSTANTS_S = {"jaw": 0.030, "tongue_body": 0.025, "dorsum": 0.022, "tip": 0.015,
                    "larynx": 0.035, "protrusion": 0.030}
"""Critically damped time constants tau (s); 10-90 % rise time is 3.36 tau (50-120 ms)."""

PHONEME_S = (0.070, 0.110)
"""Range of phoneme-like target durations (s); CV syllables at about 5.5 Hz."""

PAUSE_S = (0.120, 0.250)
"""Range of the pauses before, between and after sentences (s)."""

CODA_PROBABILITY = 0.25
"""Probability that a syllable is closed (CVC)."""

CORONAL_PROBABILITY = 0.5
"""Probability that a consonant sets a new tongue-tip target."""

DORSAL_PROBABILITY = 0.3
"""Probability that a consonant sets a new dorsum target."""

PROTRUSION_SD_M = 1.0e-3
"""SD of the jaw protrusion (m); see the module docstring for the choice."""

CLIP_KNEE_SD = 2.5
"""Soft clipping is the identity within +-CLIP_KNEE_SD (SD units)."""

CLIP_LIMIT_SD = 3.0
"""Soft clipping saturates towards +-CLIP_LIMIT_SD (SD units), Maeda's usual range."""

HELDOUT_LIMIT_SD = 2.5
"""Held-out parameter vectors lie within +-HELDOUT_LIMIT_SD."""

DEFAULT_PATH = DATA_DIR / "corpus" / "pb_like_corpus.npz"
"""The shipped default corpus, ``<repo>/data/corpus/pb_like_corpus.npz`` (+ ``.json``)."""

_ARRAYS = ("times", "parameters", "protrusion", "sentence", "pause")


@dataclass(frozen=True, eq=False)
class CorpusFrame:
    """One corpus frame as articulator positions (model frame, m).

    Attributes
    ----------
    index : int
        Frame number.
    time : float
        Frame time (s).
    sentence : int
        Sentence (0-based) the frame belongs to, its preceding pause included.
    parameters : ndarray, shape (5,)
        Maeda's parameters, :data:`PARAMETER_NAMES` order (SD units).
    protrusion : float
        Jaw protrusion, anterior positive (m).
    maeda : MaedaFrame
        Maeda's tongue contour (25, 2), larynx point and unprotruded lower incisor.
    """

    index: int
    time: float
    sentence: int
    parameters: np.ndarray
    protrusion: float
    maeda: maeda.MaedaFrame

    @property
    def contour(self) -> np.ndarray:
        """Upper tongue contour on grid lines 6..30, back to front (m), shape (25, 2)."""
        return self.maeda.contour

    @property
    def larynx(self) -> np.ndarray:
        """Larynx point (m), shape (2,)."""
        return self.maeda.larynx

    @property
    def mn(self) -> np.ndarray:
        """Lower incisor tip MN with the protrusion applied horizontally (m), shape (2,)."""
        return self.maeda.mn + np.array([self.protrusion, 0.0])


@dataclass(frozen=True, eq=False)
class Corpus:
    """A PB-like corpus of Maeda parameters and jaw protrusion.

    Attributes
    ----------
    times : ndarray, shape (n,)
        Frame times, ``arange(n) / rate_hz`` (s).
    parameters : ndarray, shape (n, 5)
        Maeda's parameters, columns :data:`PARAMETER_NAMES` (SD units, within +-3).
    protrusion : ndarray, shape (n,)
        Jaw protrusion, anterior positive (m).
    sentence : ndarray of int, shape (n,)
        Sentence of each frame (0-based; a pause belongs to the sentence it precedes, the
        final pause to the last sentence).
    pause : ndarray of bool, shape (n,)
        Frames inside a pause (neutral targets).
    rate_hz : float
        Frame rate (Hz).
    seed : int or None
        Seed it was generated from.
    generator_version : int
        :data:`GENERATOR_VERSION` of the generator.
    settings : dict
        The generator's settings (JSON-serialisable), saved in the sidecar.
    """

    times: np.ndarray
    parameters: np.ndarray
    protrusion: np.ndarray
    sentence: np.ndarray
    pause: np.ndarray
    rate_hz: float
    seed: int | None
    generator_version: int
    settings: dict[str, Any] = field(default_factory=dict)

    parameter_names: ClassVar[tuple[str, ...]] = PARAMETER_NAMES
    """Names of the :attr:`parameters` columns."""
    generator: ClassVar[str] = "vocaltract.inversion.corpus.generate_corpus"
    """The function that generates this kind of corpus (recorded in the sidecar)."""
    description: ClassVar[str] = (
        "PB-like stand-in for the Strasbourg x-ray corpus (Sanguineti et al. 1998, Sec. II "
        "A): Maeda parameters (SD units) and jaw protrusion (m)")

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.times.size)

    def parameter(self, name: str) -> np.ndarray:
        """One Maeda parameter's trajectory (SD units), shape (n,)."""
        return self.parameters[:, self.parameter_names.index(name)]

    def frame(self, i: int, table: maeda.MaedaTable | None = None) -> CorpusFrame:
        """Frame ``i`` evaluated through Maeda's model (``table``: default PB table)."""
        p = self.parameters[i]
        return CorpusFrame(index=int(i), time=float(self.times[i]),
                           sentence=int(self.sentence[i]), parameters=p.copy(),
                           protrusion=float(self.protrusion[i]),
                           maeda=maeda.frame_from_parameters(*p, table=table))

    def frames(self, table: maeda.MaedaTable | None = None) -> list[CorpusFrame]:
        """All frames evaluated through Maeda's model, in time order."""
        t = maeda.load_table() if table is None else table
        return [self.frame(i, t) for i in range(self.n_frames)]


def soft_clip(x: np.ndarray, knee: float = CLIP_KNEE_SD,
              limit: float = CLIP_LIMIT_SD) -> np.ndarray:
    """Identity within ``+-knee``, ``knee + (limit - knee) tanh((|x| - knee) / (limit - knee))``
    beyond (sign kept): continuous with its first derivative, strictly inside ``+-limit``."""
    x = np.asarray(x, dtype=float)
    a = np.abs(x)
    width = limit - knee
    return np.where(a <= knee, x, np.sign(x) * (knee + width * np.tanh((a - knee) / width)))


def _segments(rng: np.random.Generator, duration: float,
              n_sentences: int) -> tuple[np.ndarray, np.ndarray]:
    """Sentence onsets and offsets (s): pauses before, between and after the sentences."""
    pauses = rng.uniform(*PAUSE_S, size=n_sentences + 1)
    speech = duration - pauses.sum()
    if speech < n_sentences * 4 * PHONEME_S[1]:
        raise ValueError(f"generate_corpus: {duration:.3f} s is too short for {n_sentences} "
                         f"sentences (need at least {n_sentences * 4 * PHONEME_S[1]:.2f} s "
                         f"of speech after {pauses.sum():.2f} s of pauses)")
    weights = rng.uniform(0.8, 1.2, size=n_sentences)
    lengths = speech * weights / weights.sum()
    onsets = pauses[0] + np.concatenate([[0.0], np.cumsum(lengths[:-1] + pauses[1:-1])])
    return onsets, onsets + lengths


def _sentence_targets(rng: np.random.Generator, onset: float, offset: float,
                      last: np.ndarray) -> tuple[list[float], list[np.ndarray]]:
    """Switch times and 6-vectors of targets (5 Maeda + protrusion, raw units) of a sentence.

    ``last`` holds the current targets; the phonemes fill ``[onset, offset)``.
    """
    jaw, body, dorsum, tip, larynx, protrusion = range(6)
    switch_t: list[float] = []
    targets: list[np.ndarray] = []
    t = onset
    larynx_offset = rng.normal(0.0, 0.5)  # prosodic register of the sentence
    g = last.copy()
    while t < offset - 0.5 * PHONEME_S[0]:
        closed = rng.random() < CODA_PROBABILITY
        for kind in ("C", "V", "C") if closed else ("C", "V"):
            if t >= offset - 0.5 * PHONEME_S[0]:
                break
            g = g.copy()
            if kind == "V":  # vowels open the jaw and place the tongue body
                g[jaw] = rng.normal(0.7, 0.6)
                g[body] = rng.normal(0.0, 1.0)
                g[dorsum] = rng.normal(0.0, 1.0)
                g[tip] = 0.5 * g[tip] + rng.normal(0.0, 0.5)
                g[protrusion] = rng.normal(0.0, 1.0)  # one protrusion target per syllable
            else:  # consonants close the jaw; coronals move the tip, dorsals the dorsum
                g[jaw] = rng.normal(-0.7, 0.5)
                g[body] = g[body] + rng.normal(0.0, 0.3)
                g[dorsum] = (rng.normal(0.0, 1.2) if rng.random() < DORSAL_PROBABILITY
                             else g[dorsum] + rng.normal(0.0, 0.3))
                g[tip] = (rng.normal(0.0, 1.3) if rng.random() < CORONAL_PROBABILITY
                          else 0.5 * g[tip] + rng.normal(0.0, 0.4))
            g[larynx] = larynx_offset + 0.7 * (g[larynx] - larynx_offset) + rng.normal(0.0, 0.4)
            switch_t.append(t)
            targets.append(g)
            t += rng.uniform(*PHONEME_S)
    return switch_t, targets


def _critically_damped(times: np.ndarray, switch_t: np.ndarray, targets: np.ndarray,
                       tau: np.ndarray) -> np.ndarray:
    """Responses at ``times`` (n,) of critically damped systems at rest at 0, driven by
    piecewise-constant targets ``targets`` (k, c) switched on at ``switch_t`` (k,), time
    constants ``tau`` (c,): ``sum_k (g_k - g_{k-1}) s(t - t_k)`` with the exact step response."""
    steps = np.diff(targets, axis=0, prepend=np.zeros((1, targets.shape[1])))
    lag = np.maximum(times[:, None] - switch_t[None, :], 0.0)[:, :, None] / tau  # (n, k, c)
    response = 1.0 - (1.0 + lag) * np.exp(-lag)
    return np.einsum("nkc,kc->nc", response, steps)


def _symmetric_power(c: np.ndarray, power: float) -> np.ndarray:
    w, v = np.linalg.eigh(c)
    return (v * w ** power) @ v.T


def _clip_to_unit_sd(z: np.ndarray) -> np.ndarray:
    """Soft-clip each column of ``z`` (n, c) after scaling it by the factor >= 1 that brings
    its sample SD (ddof=1) back to exactly 1."""
    out = np.empty_like(z)
    for j, column in enumerate(z.T):
        def excess(scale: float, column: np.ndarray = column) -> float:
            return float(np.std(soft_clip(scale * column), ddof=1)) - 1.0
        scale = 1.0 if excess(1.0) >= 0.0 else brentq(excess, 1.0, CLIP_LIMIT_SD, xtol=1e-15)
        out[:, j] = soft_clip(scale * column)
    return out


def _trajectory_targets(rng: np.random.Generator, n_frames: int, rate_hz: float,
                        n_sentences: int) -> tuple[np.ndarray, ...]:
    """Frame times (n,) s, target switch times (k,) s, targets (k, 6) (5 Maeda parameters
    and protrusion, raw units), sentence onsets and offsets (s) of the trajectory model."""
    times = np.arange(n_frames) / rate_hz
    duration = n_frames / rate_hz
    onsets, offsets = _segments(rng, duration, n_sentences)
    switch_t, targets = [], []
    g = np.zeros(6)
    for on, off in zip(onsets, offsets):
        s_t, s_g = _sentence_targets(rng, on, off, g)
        switch_t += s_t + [off]  # the pause after the sentence: back near neutral
        g = rng.normal(0.0, 0.2, size=6)
        targets += s_g + [g]
    return times, np.array(switch_t), np.array(targets), onsets, offsets


def _whiten_and_clip(raw: np.ndarray, correlation: np.ndarray) -> np.ndarray:
    """Centre ``raw`` (n, c), whiten it jointly with the symmetric inverse square root of its
    sample covariance, colour its first ``m`` columns with ``correlation`` (m, m)^(1/2), then
    soft-clip every column to a sample SD of exactly 1 (:func:`_clip_to_unit_sd`)."""
    m = correlation.shape[0]
    centred = raw - raw.mean(axis=0)
    mixing = _symmetric_power(np.cov(centred, rowvar=False, bias=False), -0.5)
    mixing[:, :m] = mixing[:, :m] @ _symmetric_power(correlation, 0.5)
    return _clip_to_unit_sd(centred @ mixing)


def generate_corpus(n_frames: int = N_FRAMES, rate_hz: float = RATE_HZ,
                    seed: int | None = DEFAULT_SEED, n_sentences: int = N_SENTENCES,
                    correlation: np.ndarray | None = None,
                    protrusion_sd_m: float = PROTRUSION_SD_M,
                    rng: np.random.Generator | None = None) -> Corpus:
    """Generate a PB-like corpus (see the module docstring for the model).

    Parameters
    ----------
    n_frames : int
        Number of frames (519 in the Strasbourg data).
    rate_hz : float
        Frame rate (Hz).
    seed : int or None
        Seed of ``numpy.random.default_rng``; ignored when ``rng`` is given.
    n_sentences : int
        Number of sentences.
    correlation : ndarray, shape (5, 5), optional
        Sample correlation of the Maeda parameters (exact before the soft clip; symmetric
        positive definite, unit diagonal); default identity, as Maeda's factor scores are.
    protrusion_sd_m : float
        Sample SD of the jaw protrusion (m), exact.
    rng : numpy.random.Generator, optional
        Injected generator; the corpus then records ``seed=None`` unless ``seed`` is given.

    Returns
    -------
    Corpus
        ``n_frames`` frames at ``rate_hz``; Maeda parameters of sample SD (ddof=1) exactly 1,
        strictly within +-3, mean ~0 and correlation ~``correlation``; protrusion of SD
        exactly ``protrusion_sd_m``, ~uncorrelated with them.
    """
    if n_frames < 2 or rate_hz <= 0.0 or n_sentences < 1:
        raise ValueError(f"generate_corpus: need n_frames >= 2, rate_hz > 0, n_sentences >= 1;"
                         f" got {n_frames}, {rate_hz}, {n_sentences}")
    target = np.eye(5) if correlation is None else np.asarray(correlation, dtype=float)
    if (target.shape != (5, 5) or not np.allclose(target, target.T)
            or not np.allclose(np.diag(target), 1.0) or np.linalg.eigvalsh(target).min() <= 0):
        raise ValueError(f"generate_corpus: correlation must be a 5 x 5 symmetric positive "
                         f"definite matrix with unit diagonal, got {target!r}")
    if rng is None:
        rng = np.random.default_rng(seed)
    times, switch_t, targets, onsets, offsets = _trajectory_targets(rng, n_frames, rate_hz,
                                                                    n_sentences)
    tau = np.array([TIME_CONSTANTS_S[n] for n in PARAMETER_NAMES + ("protrusion",)])
    raw = _critically_damped(times, switch_t, targets, tau)

    # Exact moments: zero mean, covariance blockdiag(correlation, 1) (module docstring).
    clipped = _whiten_and_clip(raw, target)
    parameters, protrusion = clipped[:, :5], protrusion_sd_m * clipped[:, 5]

    sentence = np.clip(np.searchsorted(offsets, times, side="right"), 0, n_sentences - 1)
    pause = ~np.any((times[:, None] >= onsets) & (times[:, None] < offsets), axis=1)
    settings = {"n_frames": int(n_frames), "rate_hz": float(rate_hz),
                "n_sentences": int(n_sentences), "correlation": target.tolist(),
                "protrusion_sd_m": float(protrusion_sd_m),
                "time_constants_s": dict(TIME_CONSTANTS_S), "phoneme_s": list(PHONEME_S),
                "pause_s": list(PAUSE_S), "clip_sd": [CLIP_KNEE_SD, CLIP_LIMIT_SD],
                "sentence_onsets_s": onsets.tolist(), "sentence_offsets_s": offsets.tolist()}
    return Corpus(times=times, parameters=parameters, protrusion=protrusion,
                  sentence=sentence.astype(np.int64), pause=pause, rate_hz=float(rate_hz),
                  seed=None if seed is None else int(seed),
                  generator_version=GENERATOR_VERSION, settings=settings)


def heldout_parameters(n: int, seed: int | None = None, distribution: str = "uniform",
                       limit: float = HELDOUT_LIMIT_SD,
                       rng: np.random.Generator | None = None) -> np.ndarray:
    """Random Maeda parameter vectors for held-out tests.

    Parameters
    ----------
    n : int
        Number of vectors.
    seed : int, optional
        Seed of ``numpy.random.default_rng``; ignored when ``rng`` is given.
    distribution : {"uniform", "gaussian"}
        Uniform in ``[-limit, limit]`` per parameter, or standard normal (Maeda's own
        distribution) truncated to ``+-limit`` by resampling.
    limit : float
        Bound (SD units).
    rng : numpy.random.Generator, optional
        Injected generator.

    Returns
    -------
    ndarray, shape (n, 5)
        Columns :data:`PARAMETER_NAMES` (SD units).
    """
    if rng is None:
        rng = np.random.default_rng(seed)
    if distribution == "uniform":
        return rng.uniform(-limit, limit, size=(n, 5))
    if distribution != "gaussian":
        raise ValueError(f"heldout_parameters: distribution must be 'uniform' or 'gaussian', "
                         f"got {distribution!r}")
    out = rng.standard_normal((n, 5))
    bad = np.abs(out) > limit
    while bad.any():
        out[bad] = rng.standard_normal(int(bad.sum()))
        bad = np.abs(out) > limit
    return out


def _sidecar(path: Path) -> Path:
    return path.with_suffix(".json")


def save_corpus(corpus: Corpus, path: str | Path) -> Path:
    """Write ``corpus`` to ``path`` (``.npz``, compressed) and a JSON sidecar next to it.

    The sidecar (same name, ``.json``) holds the seed, generator version, settings, SHA-256
    of each array and provenance. Returns the ``.npz`` path.
    """
    path = Path(path).with_suffix(".npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {name: getattr(corpus, name) for name in _ARRAYS}
    np.savez_compressed(path, **arrays)
    meta = {
        "description": corpus.description,
        "generator": corpus.generator,
        "generator_version": corpus.generator_version,
        "seed": corpus.seed,
        "rate_hz": corpus.rate_hz,
        "parameter_names": list(corpus.parameter_names),
        "units": {"times": "s", "parameters": "SD of PB's data (Maeda 1990)",
                  "protrusion": "m, anterior positive", "sentence": "index", "pause": "bool"},
        "settings": corpus.settings,
        "numpy_version": np.__version__,
        "sha256": {name: hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()
                   for name, a in arrays.items()},
        "provenance": "synthetic; no data of the Strasbourg films is contained. Regenerate "
                      f"with {corpus.generator.rsplit('.', 1)[-1]}(seed=<seed>) at the same "
                      "generator_version.",
    }
    _sidecar(path).write_text(json.dumps(meta, indent=1) + "\n")
    return path


def load_corpus(path: str | Path) -> Corpus:
    """Read a corpus written by :func:`save_corpus` (the ``.npz`` and its JSON sidecar): a
    :class:`Corpus`, or a :class:`vocaltract.inversion.corpus_full.FullCorpus` when the
    sidecar names that generator."""
    path = Path(path).with_suffix(".npz")
    try:
        meta = json.loads(_sidecar(path).read_text())
        with np.load(path) as z:
            arrays = {name: z[name] for name in _ARRAYS}
    except (OSError, KeyError, ValueError) as exc:
        raise ConfigError(f"cannot read corpus {path} (+ .json): {exc}") from exc
    cls = Corpus          # older sidecars name the generator vocaltract.corpus.generate_corpus
    if str(meta.get("generator", "")).endswith(".generate_full_corpus"):
        from vocaltract.inversion.corpus_full import FullCorpus
        cls = FullCorpus
    n = arrays["times"].size
    if arrays["parameters"].shape != (n, len(cls.parameter_names)) or any(
            arrays[k].shape != (n,) for k in ("protrusion", "sentence", "pause")):
        raise ConfigError(f"corpus {path}: inconsistent array shapes "
                          f"{ {k: v.shape for k, v in arrays.items()} }")
    return cls(**arrays, rate_hz=float(meta["rate_hz"]), seed=meta["seed"],
                  generator_version=int(meta["generator_version"]),
                  settings=meta.get("settings", {}))


def default_corpus(path: str | Path = DEFAULT_PATH) -> Corpus:
    """The shipped corpus if it is current (:data:`GENERATOR_VERSION`, :data:`DEFAULT_SEED`),
    else the same corpus regenerated."""
    try:
        corpus = load_corpus(path)
    except ConfigError:
        return generate_corpus()
    if corpus.generator_version != GENERATOR_VERSION or corpus.seed != DEFAULT_SEED:
        return generate_corpus()
    return corpus
