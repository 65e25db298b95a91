"""How sure each model-side number is: a bootstrap over the corpus's sentences.

Each of our figures comes from one command basis, derived from one fitted corpus. To give
them an uncertainty, the Sec. II A derivation
(:func:`vocaltract.inversion.command_basis.derive_basis`) is repeated on resamples of the
corpus: ``n_bases`` times, the corpus's sentences are drawn with replacement (as many as it
has; frames within a sentence are correlated, so the sentence is the unit, Efron &
Tibshirani 1993, ch. 8 on dependent data), and the successful frames of the drawn sentences
of both fits (cocontraction cost, eq. 3, and force cost) make the resample. On each
resample's two bases:

- the variance split of Fig. 5 (jaw and larynx by regression, the tongue's three PCs,
  together; %);
- Fig. 6: components per muscle to ``fibres.variance_threshold`` (:mod:`.fibres`, on the
  resample's cocontraction-cost lambdas);
- Fig. 7: the direction SD of each command's node (:mod:`.additivity`, its configured
  starts and step);
- Sec. II A's second cost: the lambda-space angles between corresponding commands (min, max,
  mean) and the mean angle between the TT/TB/TD motion directions (:mod:`.costs`);
- Fig. 10's mechanism: the jaw's damping over stiffness B / K at each cocontraction level of
  ``dynamics.lag_split`` (:func:`.lagsplit.jaw_impedance`, at the settled neutral posture);
- the Sec. II D checks that the trials of ``bootstrap.dynamics_commands`` decide (jaw
  rotation: Fig. 9 top and Fig. 10), as the fraction of each check's comparisons that hold.

The interval of each figure is the percentile interval (2.5 and 97.5 %) of its values over
the resamples whose derivation succeeded; "ours" is the same figure on the whole corpus
(derived in the same run), the paper's value is compared with the interval. The resamples
are tasks of :func:`vocaltract.cluster.run_tasks` (Dask: ``--jobs`` local workers or
``--scheduler``). Left out: the Sec. II D checks of the tongue commands (Fig. 9 bottom and
the other commands' horizontal-vertical comparison: 48 more trials per basis, ~100 s each
basis on this machine).
"""

from __future__ import annotations

import functools
import json
import tempfile
from pathlib import Path

import numpy as np

from vocaltract.analysis.experiments.common import Context, comparison

#: Figures whose interval is reported, with the paper's value key (None: not published).
FIGURE_ORDER = ("variance", "fig6", "fig7", "costs", "jaw_bk")


@functools.lru_cache(maxsize=1)
def _inputs():
    """Model and both fits tables' successful frames (lambda, q, sentence), per worker."""
    from vocaltract.inversion.fit_corpus import DEFAULT_FITS, FitsTable
    from vocaltract.physics.model import Model
    model = Model.from_config()
    fits = {}
    for cost in ("cocontraction", "force"):
        a = FitsTable.load(DEFAULT_FITS[cost]).a
        names = [str(n) for n in a["fibre_names"]]
        order = [names.index(n) for n in model.fibre_names]
        ok = a["done"] & a["success"] & np.all(np.isfinite(a["lam"]), axis=1)
        fits[cost] = {"lam": np.asarray(a["lam"], float)[ok][:, order],
                      "q": np.asarray(a["q"], float)[ok],
                      "sentence": np.asarray(a["sentence"])[ok]}
    return model, fits


def resample_frames(sentences: np.ndarray, drawn: np.ndarray) -> np.ndarray:
    """Indices of the frames of the ``drawn`` sentences (with repeats, in draw order)."""
    return np.concatenate([np.flatnonzero(sentences == s) for s in drawn])


def figures_of(model, cfg: dict, lam_c, q_c, lam_f, q_f) -> dict:
    """Every figure of the module docstring on one (re)sample: ``{key: value}``."""
    from vocaltract.analysis.experiments import additivity, costs, fibres, lagsplit
    from vocaltract.analysis.experiments.common import amplitudes, q_of, static_posture
    from vocaltract.control.commands import COMMANDS
    from vocaltract.inversion.command_basis import derive_basis

    basis = derive_basis(model, lam_c, q_c).basis
    force = derive_basis(model, lam_f, q_f).basis
    out = {f"variance {k}": 100 * float(basis.variance_fraction[k])
           for k in ("jaw_larynx", "tongue", "together")}
    fcfg = cfg["fibres"]
    per = fibres.analyse(lam_c, model.fibre_muscles, list(fcfg["published_components"]),
                         float(fcfg["variance_threshold"]))
    out.update({f"fig6 {m}": float(v["components"]) for m, v in per.items()})
    with tempfile.TemporaryDirectory() as tmp:
        ctx = Context(model=model, basis=basis, config=cfg, out=Path(tmp), progress=False)
        add = additivity.run(ctx)["results"]["per_command"]
    for command, entry in add.items():
        node = entry.get("associated_node")
        if node:
            out[f"fig7 {command}"] = float(entry["nodes"][node]["direction_sd_deg"])
    angles = list(costs.lambda_angles(basis, force).values())
    out.update({"costs min": float(min(angles)), "costs max": float(max(angles)),
                "costs mean": float(np.mean(angles))})
    ccfg = cfg["costs"]
    amp, nodes = float(ccfg["amplitude_sd"]), list(ccfg["nodes"])
    ma = costs.motion_vectors(model, basis, amp, nodes)
    mb = costs.motion_vectors(model, force, amp, nodes)
    from vocaltract.analysis.experiments.common import angle_between
    motion = [angle_between(ma[c][n], mb[c][n]) for c in COMMANDS
              if ma[c] is not None and mb[c] is not None for n in nodes]
    out["costs motion mean"] = float(np.mean(motion)) if motion else float("nan")
    dcfg = cfg["dynamics"]
    neutral = static_posture(model, basis, amplitudes())
    settle = float(dcfg["ros"]["settle_s"])
    n_settle = int(round(settle / model.dt))
    for kappa in map(float, dcfg["lag_split"]["cocontractions"]):
        lam0 = basis.to_lambda(amplitudes(cocontraction=kappa), model.lambda_range())
        start = model.simulate(np.tile(lam0, (n_settle, 1)), settle, state=neutral,
                               record_every=n_settle).final
        arms = lagsplit.moment_arms(model, q_of(model, start), model.kernel.ij + 1)
        imp = lagsplit.jaw_impedance(model, start, lam0, arms)
        b = (imp["reflex_damping_n_m_s_per_rad"] + imp["force_velocity_damping_n_m_s_per_rad"]
             + imp["fibre_viscosity_n_m_s_per_rad"])
        out[f"jaw_bk {100 * kappa:.0f}"] = 1e3 * b / imp["reflex_stiffness_n_m_per_rad"]
    # the Sec. II D checks of the commands of bootstrap.dynamics_commands: the fraction of
    # each check's comparisons that hold (the paper: all of them)
    from vocaltract.analysis.experiments import dynamics
    commands = list(cfg["bootstrap"].get("dynamics_commands") or [])
    if commands:
        trial_cfg = {**dcfg, "commands": commands}
        with tempfile.TemporaryDirectory() as tmp:
            ctx = Context(model=model, basis=basis, config=cfg, out=Path(tmp),
                          progress=False, jobs=1)
            core = dynamics.in_core_trials(model, basis, dynamics.trial_list(trial_cfg),
                                           trial_cfg, ctx)
        for row in dynamics.checks(core["results"], dynamics.summary_table(core["results"]),
                                   trial_cfg):
            ok, n = (int(x) for x in row["score"].split()[0].split("/"))
            if n:
                out[f"checks {row['check']}"] = ok / n
    return out


def _task(task) -> dict:
    """One resample (a task of :func:`vocaltract.cluster.run_tasks`): ``{"figures"}`` or
    ``{"error"}``. ``task`` = (config JSON, drawn sentences or None for the whole corpus)."""
    from vocaltract.errors import VocalTractError
    cfg_json, drawn = task
    cfg = json.loads(cfg_json)
    model, fits = _inputs()
    sel = {}
    for cost, f in fits.items():
        sel[cost] = (np.arange(f["sentence"].size) if drawn is None
                     else resample_frames(f["sentence"], np.asarray(drawn)))
    c, f = fits["cocontraction"], fits["force"]
    try:
        return {"figures": figures_of(model, cfg, c["lam"][sel["cocontraction"]],
                                      c["q"][sel["cocontraction"]], f["lam"][sel["force"]],
                                      f["q"][sel["force"]]),
                "frames": int(sel["cocontraction"].size)}
    except (VocalTractError, ValueError, np.linalg.LinAlgError) as exc:
        return {"error": f"{type(exc).__name__}: {exc}"}


def paper_values(cfg: dict) -> dict:
    """The paper's value of each figure key (those it publishes)."""
    from vocaltract.inversion.factors import PAPER_VARIANCE
    out = {f"variance {k}": round(100 * v, 6) for k, v in PAPER_VARIANCE.items()}
    out.update({f"fig6 {m}": float(v)
                for m, v in cfg["fibres"]["published_components"].items()})
    out.update({f"fig7 {c}": float(v)
                for c, v in cfg["additivity"]["published_direction_sd_deg"].items()})
    pub = cfg["costs"]["published_lambda_angle_deg"]
    out.update({"costs min": float(pub["min"]), "costs max": float(pub["max"]),
                "costs mean": float(pub["mean"]),
                "costs motion mean": float(cfg["costs"]["published_motion_angle_mean_deg"])})
    out.update({f"checks {c}": 1.0 for c in CHECKS})
    return out


#: The Sec. II D checks of the jaw commands (dynamics.checks' names), which the paper states
#: hold (fraction 1).
CHECKS = ("jaw rotation: MN vertical lag exceeds the tongue nodes' vertical lags (Fig. 9 top)",
          "jaw rotation: more cocontraction gives smaller MN and TT vertical lags (Fig. 10)")


LABELS = {"variance": "Fig. 5 variance of the corpus lambdas explained by the {} (%)",
          "fig6": "Fig. 6 {}: components to 75 % of the variance",
          "fig7": "Fig. 7 {}: SD of the associated node's displacement direction (deg)",
          "costs": "Sec. II A angle between the two costs' commands, {} (deg)",
          "jaw_bk": "Fig. 10 mechanism: jaw's damping / stiffness B / K at {} % "
                    "cocontraction (ms)",
          "checks": "Sec. II D check, fraction of its comparisons that hold: {}"}


def run(ctx: Context) -> dict:
    """The bootstrap (module docstring): ``results`` ``{n_bases, seed, failed, sentences,
    figures {key: {ours, low, high, values, paper}}}`` and one row per figure."""
    from vocaltract.cluster import run_tasks
    cfg = ctx.config
    bcfg = cfg["bootstrap"]
    n, seed = int(bcfg["n_bases"]), int(bcfg["seed"])
    _, fits = _inputs()
    sentences = np.unique(fits["cocontraction"]["sentence"])
    rng = np.random.default_rng(seed)
    draws = [rng.choice(sentences, size=sentences.size, replace=True) for _ in range(n)]
    cfg_json = json.dumps(cfg, default=float)
    tasks = [(cfg_json, None)] + [(cfg_json, [int(s) for s in d]) for d in draws]
    done = run_tasks(_task, tasks, jobs=ctx.jobs, scheduler=ctx.scheduler,
                     desc="bootstrap bases", unit="basis", progress=ctx.progress)
    if "error" in done[0]:
        raise ValueError(f"the whole corpus's derivation failed: {done[0]['error']}")
    ours = done[0]["figures"]
    good = [d["figures"] for d in done[1:] if "error" not in d]
    failed = [d["error"] for d in done[1:] if "error" in d]
    paper = paper_values(cfg)
    figures, rows = {}, []
    for key in ours:
        vals = np.array([g[key] for g in good if key in g], float)
        vals = vals[np.isfinite(vals)]
        low, high = (np.percentile(vals, [2.5, 97.5]) if vals.size else (np.nan, np.nan))
        pub = paper.get(key)
        figures[key] = {"ours": ours[key], "low": float(low), "high": float(high),
                        "values": vals.tolist(), "paper": pub}
        group, what = key.split(" ", 1)
        label = LABELS[group].format(what if group == "checks" else what.replace("_", " ")
                                     if group != "variance" else {
            "jaw_larynx": "jaw and larynx commands", "tongue": "tongue commands",
            "together": "six commands together"}[what])
        inside = "" if pub is None else (
            "paper inside" if low <= pub <= high else "paper outside")
        rows.append(comparison(label, "(not given)" if pub is None else pub,
                               f"{ours[key]:.3g} [{low:.3g}, {high:.3g}]", "",
                               f"{vals.size} bases; {inside}".rstrip("; ")))
    return {"figures": [],
            "results": {"n_bases": n, "seed": seed, "sentences": int(sentences.size),
                        "bases_failed": failed, "whole_corpus_frames": done[0]["frames"],
                        "figures": figures},
            "comparisons": rows}
