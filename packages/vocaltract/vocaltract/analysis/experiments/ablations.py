"""Ablations: which element of the model, the protocol or the corpus breaks a claim.

The claims are the paper's findings that :mod:`.additivity` (Fig. 7) and :mod:`.dynamics`
(Figs. 9-10) test. A claim *holds*: for an additivity SD (deg), when ours is within a factor
``additivity_factor`` of the paper's (``paper / f <= ours <= f paper``); for a qualitative
finding of Sec. II D, when its check passes (:func:`.dynamics.checks`).

Each variant of ``ablations.variants`` (``config/experiments.yaml``) changes one element and
re-runs the experiments it names (``experiments``): ``model`` nested overrides of
``config/model.yaml`` (merged at every depth: e.g. ``{contact: {stiffness_n_per_m: 0}}``,
palate contact off), ``config`` overrides of the experiments' own parameters (e.g.
``{additivity: {step_sd: 0.5}}``, a smaller command step), ``basis: force`` the command basis
of the force cost (the same corpus fitted with the other criterion). The variant without
changes (``baseline``) is the model as configured. A claim that fails in the baseline and
holds in a variant is *restored* by removing that element: the element causes the failure
(measured); one that holds in no variant is not explained by any switchable element.
Figures of the variants are not kept (a temporary folder); their numbers are. ``only``
(names) restricts the run to some variants (the reduced variant runs two).
"""

from __future__ import annotations

import copy
import tempfile
from pathlib import Path

from vocaltract.analysis.experiments.common import Context, progress

#: The experiments whose claims the ablations test, in run order.
CLAIM_EXPERIMENTS = ("additivity", "dynamics")


def merge(base: dict, changes: dict) -> dict:
    """``base`` with ``changes`` merged at every depth (a copy; ``base`` is unchanged)."""
    out = copy.deepcopy(base)
    for key, value in (changes or {}).items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def within_factor(paper: float, ours: float, factor: float) -> bool:
    """An additivity SD holds: ``paper / factor <= ours <= factor * paper``."""
    return paper / factor <= ours <= factor * paper


def claim_name(name: str, row: dict, factor: float) -> str | None:
    """The claim that a comparison row of experiment ``name`` tests (None: it tests none):
    an additivity SD within ``factor`` x the paper's, or a check of Sec. II D by its name."""
    if name == "additivity":
        return (f"Fig. 7 {row['quantity'].split(':')[0]}: direction SD within {factor:g} x "
                "the paper's")
    if name == "dynamics":
        return row["quantity"]
    return None


def claims(name: str, entry: dict, factor: float) -> dict:
    """``{claim: {paper, ours, holds, numbers}}`` of one experiment's run() result."""
    out = {}
    if name == "additivity":
        for row in entry["comparisons"]:
            paper, ours = float(row["paper"]), row["ours"]
            ok = ours is not None and within_factor(paper, ours, factor)
            out[claim_name(name, row, factor)] = {
                "paper": paper, "ours": ours, "holds": bool(ok), "unit": "deg",
                "numbers": row["note"]}
    elif name == "dynamics":
        for c in entry["results"]["checks"]:
            out[c["check"]] = {"paper": "holds", "ours": c.get("score"), "holds": c["passed"],
                               "unit": "", "numbers": c["numbers"]}
    return out


def run_variant(ctx: Context, variant: dict, modules: dict, factor: float) -> dict:
    """Re-run the experiments of ``variant`` on its model, configuration and basis."""
    from vocaltract.physics.model import Model
    model = ctx.model
    if variant.get("model"):
        model = Model(ctx.model.geometry, merge(ctx.model.params, variant["model"]))
    basis = ctx.basis
    if variant.get("basis"):
        basis = ctx.extra["bases"][variant["basis"]]
    basis = basis.in_order(model.fibre_names)
    cfg = merge(ctx.config, variant.get("config") or {})
    out = {"claims": {}, "run": []}
    with tempfile.TemporaryDirectory() as tmp:
        sub = Context(model=model, basis=basis, config=cfg, out=Path(tmp), quick=ctx.quick,
                      progress=False, jobs=ctx.jobs, scheduler=ctx.scheduler)
        for name in CLAIM_EXPERIMENTS:
            if name not in variant["experiments"]:
                continue
            out["claims"].update(claims(name, modules[name].run(sub), factor))
            out["run"].append(name)
    return out


def attribution(variants: list[dict]) -> dict:
    """Per claim that fails in the baseline: the variants in which it holds."""
    base = next(v for v in variants if v["name"] == "baseline")
    out = {}
    for claim, c in base["claims"].items():
        if c["holds"]:
            continue
        out[claim] = [v["name"] for v in variants if v["name"] != "baseline"
                      and v["claims"].get(claim, {}).get("holds")]
    return out


def run(ctx: Context) -> dict:
    """Every variant of ``ablations.variants``; ``results``: the variants with their claims
    and the attribution of each baseline failure (module docstring)."""
    from vocaltract.analysis.experiments import additivity, dynamics
    cfg = ctx.config["ablations"]
    factor = float(cfg["additivity_factor"])
    modules = {"additivity": additivity, "dynamics": dynamics}
    chosen = [v for v in cfg["variants"] if cfg.get("only") is None
              or v["name"] in cfg["only"]]
    if not any(v["name"] == "baseline" for v in chosen):
        raise ValueError("ablations: the variants must include 'baseline'")
    variants = []
    for v in progress(chosen, ctx, "ablations"):
        res = run_variant(ctx, v, modules, factor)
        variants.append({"name": v["name"], "kind": v["kind"], "what": v["what"],
                         "changes": {k: v[k] for k in ("model", "config", "basis") if k in v},
                         **res})
    causes = attribution(variants)
    return {"figures": [], "results": {"additivity_factor": factor, "variants": variants,
                                       "attribution": causes},
            "comparisons": attribution_rows(causes)}


def attribution_rows(causes: dict) -> list[dict]:
    """Report rows of :func:`attribution`: each failing claim and the variants restoring it."""
    return [{"quantity": claim, "paper": "holds", "ours": "fails", "difference": None,
             "unit": "", "note": ("holds with: " + ", ".join(fixed)) if fixed else
             "holds in no variant"} for claim, fixed in causes.items()]
