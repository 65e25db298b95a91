"""The command basis from the corpus fits: ``vocaltract derive-commands`` runs the two-step
factor analysis of Sec. II A (:func:`vocaltract.inversion.command_basis.derive_basis`) on the
successful frames of a fits file and writes ``data/commands/command_basis_{cost}.yaml``."""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from vocaltract.errors import ConfigError, VocalTractError
from vocaltract.inversion.fit_corpus import COSTS, DEFAULT_FITS, FitsTable, _refuse
from vocaltract.inversion.provenance import (config_hash, fits_config_hash, git_commit,
                                             utc_now)
from vocaltract.paths import display_path


def derive_commands(cost: str = "cocontraction", fits: str | Path | None = None,
                    out: str | Path | None = None, verbose: bool = True):
    """Factor analysis of a fits file -> the command basis file; returns (DerivedBasis,
    report dict)."""
    from vocaltract.control.commands import COMMANDS, DEFAULT_BASIS_PATHS
    from vocaltract.inversion.command_basis import derive_basis
    from vocaltract.inversion.factors import PAPER_VARIANCE
    from vocaltract.physics.model import BONE_DOFS, Model

    if cost not in COSTS:
        raise ConfigError(f"unknown cost {cost!r}; expected one of {COSTS}")
    fits = Path(fits) if fits else DEFAULT_FITS[cost]
    out = Path(out) if out else DEFAULT_BASIS_PATHS[cost]
    table = FitsTable.load(fits)
    if table.provenance.get("cost") != cost:
        raise ConfigError(f"{fits} holds fits with cost {table.provenance.get('cost')!r}, "
                          f"not {cost!r}")
    model = Model.from_config()
    a = table.a
    if list(a["fibre_names"]) != model.fibre_names or list(a["bone_dofs"]) != list(BONE_DOFS) \
            or a["q"].shape[1] != model.ndof:
        raise ConfigError(f"{fits} was fitted with another model layout (fibres, bones or "
                          f"mesh); refit with `vocaltract fit-corpus --restart`")
    ok = a["done"] & a["success"] & np.all(np.isfinite(a["lam"]), axis=1)
    if ok.sum() < 20:
        raise ConfigError(f"{fits}: only {int(ok.sum())} successful frames; at least 20 are "
                          f"needed for the factor analysis")
    same_config = fits_config_hash(table.provenance) == config_hash()
    say = (lambda m: print(f"derive-commands: {m}", file=sys.stderr)) if verbose else None
    frames_used = np.flatnonzero(ok)
    prov = {"fits_file": display_path(fits),
            "fits_sha256": hashlib.sha256(fits.read_bytes()).hexdigest(),
            "fits_provenance": {k: table.provenance.get(k) for k in
                                ("cost", "corpus_seed", "corpus_generator_version",
                                 "config_sha256", "git_commit", "date", "frame_ranges")},
            "frames_used": f"{int(ok.sum())} successful of {int(a['done'].sum())} fitted "
                           f"(of {a['done'].size} corpus frames); indices "
                           f"{int(frames_used[0])}..{int(frames_used[-1])}",
            "subset": bool(a["done"].sum() < a["done"].size),
            "cost": cost, "date": utc_now(), "git_commit": git_commit(),
            "model_config_matches_fits": bool(same_config)}
    derived = derive_basis(model, a["lam"][ok], a["q"][ok], provenance=prov, progress=say)
    from vocaltract.inversion.cocontraction import COCONTRACTION_CHECK_LEVELS
    basis = derived.basis
    coco = derived.cocontraction
    steps = np.diff(derived.level_forces, axis=0)           # neutral -> 25 -> 50 -> 100 %
    names = model.fibre_names
    check = {"levels": list(COCONTRACTION_CHECK_LEVELS), "fibres": len(names),
             "fibres_force_rises": int(np.sum(np.all(steps > 0, axis=0))),
             "not_rising": {f"{lv:g}": [names[i] for i in np.flatnonzero(row <= 0)]
                            for lv, row in zip(COCONTRACTION_CHECK_LEVELS, steps)},
             "min_force_rise_n": float(steps.min()),
             "in_residual_space": bool(coco.in_residual_space),
             "max_cos_with_a_command": coco.max_overlap,
             "binding_fibres": [names[i] for i in coco.binding],
             "activation_margin_m": coco.margin_m,
             "best_residual_margin_m": coco.best_margin_m,
             "linearised_landmark_motion_m": coco.motion_m,
             "max_landmark_motion_m": float(derived.cocontraction_motion.max()),
             "samples": int(len(derived.cocontraction_distances))}
    basis.provenance["cocontraction_check"] = check
    basis.save(out)
    frac = basis.variance_fraction
    report = {"out": str(out), "fits": str(fits), "frames_used": int(ok.sum()),
              "variance_fraction": {k: frac[k] for k in ("jaw_larynx", "tongue", "together")},
              "paper_variance_fraction": PAPER_VARIANCE,
              "command_variance_fraction": {c: frac[c] for c in COMMANDS},
              "sd_m": {c: float(s) for c, s in zip(COMMANDS, basis.sd)},
              "tongue_pc_of_command": basis.provenance["tongue_pc_of_command"],
              "tongue_effects_m": derived.tongue_effects.tolist(),
              "cocontraction_method": coco.method,
              "full_cocontraction_m": basis.full_cocontraction_m,
              "cocontraction_check": check, "model_config_matches_fits": same_config}
    return derived, report


def _format_derive(r: dict) -> str:
    f, p = r["variance_fraction"], r["paper_variance_fraction"]
    lines = [f"factor analysis of {r['frames_used']} successful frames of {r['fits']}",
             f"{'variance accounted for':26s} {'here':>8s} {'paper':>8s}"]
    for k, label in (("jaw_larynx", "jaw + larynx (regression)"), ("tongue", "tongue (3 PCs)"),
                     ("together", "together")):
        lines.append(f"{label:26s} {100 * f[k]:7.1f}% {100 * p[k]:7.1f}%")
    lines.append("command score SDs (m of lambda) and variance fractions:")
    for c, s in r["sd_m"].items():
        share = 100 * r["command_variance_fraction"][c]
        lines.append(f"  {c:15s} SD {1e3 * s:7.3f} mm   {share:5.1f} %")
    lines.append(f"tongue PCs -> commands: {r['tongue_pc_of_command']}")
    ch = r["cocontraction_check"]
    levels = "/".join(f"{100 * lv:g}" for lv in ch["levels"])
    lines.append(f"cocontraction: {r['cocontraction_method']}; 100 % at "
                 f"{1e3 * r['full_cocontraction_m']:.2f} mm; the static force rises at every "
                 f"level ({levels} %) in {ch['fibres_force_rises']}/{ch['fibres']} fibres; "
                 f"largest |cos| with a command {ch['max_cos_with_a_command']:.3f}; max "
                 f"landmark motion {1e3 * ch['max_landmark_motion_m']:.2f} mm")
    for lv, bad in ch["not_rising"].items():
        if bad:
            lines.append(f"  force does not rise up to {100 * float(lv):g} %: {', '.join(bad)}")
    if ch["binding_fibres"]:
        lines.append(f"  binding in the residual space: {', '.join(ch['binding_fibres'])}")
    if not r["model_config_matches_fits"]:
        lines.append("warning: the model configuration changed since the fits were made")
    lines.append(f"wrote {r['out']}")
    return "\n".join(lines)


def cmd_derive_commands(args) -> int:
    try:
        _, report = derive_commands(args.cost, args.fits, args.out, verbose=not args.json)
    except VocalTractError as exc:
        return _refuse(exc)
    if args.json:
        json.dump(report, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(_format_derive(report))
    return 0


def register(sub) -> None:
    """Add ``derive-commands`` to the ``vocaltract`` CLI."""
    p = sub.add_parser("derive-commands",
                       help="two-step factor analysis of the corpus fits -> command basis")
    p.add_argument("--cost", choices=COSTS, default="cocontraction")
    p.add_argument("--fits", help="fits file (default data/fits/corpus_{cost}.npz)")
    p.add_argument("--out", help="basis YAML (default data/commands/command_basis_{cost}.yaml)")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.set_defaults(func=cmd_derive_commands)
