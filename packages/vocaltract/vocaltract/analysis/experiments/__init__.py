"""The paper's analyses, reproduced: ``vocaltract experiments {commands,fibres,additivity,
dynamics,costs,ablations,bootstrap,all} [--out DIR] [--quick] [--bag BAG]``.

One module per experiment of Sanguineti, Laboissiere & Ostry (1998), Sec. II:
:mod:`.commands` (Fig. 5), :mod:`.fibres` (Fig. 6), :mod:`.additivity` (Fig. 7),
:mod:`.dynamics` (Figs. 8-10), :mod:`.costs` (Sec. II A, second cost function), and
:mod:`.ablations` (which element breaks a claim of Figs. 7-10) and :mod:`.bootstrap`
(intervals of the model-side figures over resampled sentences); each has
``run(ctx) -> {"figures", "results", "comparisons"}`` (:mod:`.common`). :mod:`.report` writes
``DIR/results.json`` and ``DIR/report.md``, each experiment's entry with the commit, date and
command that made it. ``DIR`` defaults to ``docs/results/`` of the checkout (the committed
results; ``runs/experiments_quick`` with ``--quick``). Parameters: ``config/experiments.yaml``.

Inputs: the command basis ``data/commands/command_basis_cocontraction.yaml`` (every
experiment), the fitted corpus ``data/fits/corpus_cocontraction.npz`` (fibres) and the basis
of the force cost ``data/commands/command_basis_force.yaml`` (costs; derived into ``DIR``
from ``data/fits/corpus_force.npz`` when the file is missing). With ``--json`` exactly one
JSON object is printed on stdout; progress bars go to stderr.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

EXPERIMENTS = ("commands", "fibres", "additivity", "dynamics", "costs", "ablations",
               "bootstrap")


def default_out(quick: bool) -> Path:
    """``docs/results`` of the checkout (``runs/experiments`` outside one), or
    ``runs/experiments_quick`` for the reduced variant, which must not replace the
    committed results."""
    from vocaltract.paths import checkout_root
    root = checkout_root()
    if quick:
        return Path("runs/experiments_quick")
    return root / "docs" / "results" if root is not None else Path("runs/experiments")


class MissingInput(Exception):
    """An input of an experiment does not exist (the message says how to make it)."""


def _basis(path, cost):
    from vocaltract.control.commands import load_basis
    from vocaltract.errors import ConfigError
    try:
        return load_basis(path, cost=cost)
    except ConfigError as exc:
        raise MissingInput(str(exc)) from exc


def corpus_lambdas(path=None, cost: str = "cocontraction"):
    """lambda (F, 36) m of the successfully fitted frames of ``data/fits/corpus_{cost}.npz``
    and the fibre names of the file."""
    import numpy as np
    from vocaltract.inversion.fit_corpus import DEFAULT_FITS, FitsTable
    path = Path(path) if path else DEFAULT_FITS[cost]
    if not path.exists():
        raise MissingInput(f"no fitted corpus {path} (run `vocaltract fit-corpus --cost "
                           f"{cost}`)")
    from vocaltract.errors import ConfigError
    try:
        a = FitsTable.load(path).a
    except ConfigError as exc:
        raise MissingInput(str(exc)) from exc
    ok = a["done"] & a["success"] & np.all(np.isfinite(a["lam"]), axis=1)
    return np.asarray(a["lam"][ok], float), [str(n) for n in a["fibre_names"]]


def _inputs(name, args, ctx, cfg):
    """Fill ``ctx.extra`` with what experiment ``name`` needs; raise MissingInput."""
    inputs = cfg["inputs"]
    if name == "fibres":
        lam, names = corpus_lambdas(args.corpus or inputs.get("corpus_cocontraction"))
        order = [names.index(n) for n in ctx.model.fibre_names]
        ctx.extra["corpus_lambdas"] = lam[:, order]
    elif name == "costs":
        path = args.basis_force or inputs.get("basis_force")
        try:
            ctx.extra["basis_force"] = _basis(path, "force")
        except MissingInput:
            if path:
                raise
            from vocaltract.inversion.derive import derive_commands
            from vocaltract.inversion.fit_corpus import DEFAULT_FITS
            if not DEFAULT_FITS["force"].exists():
                raise MissingInput(f"neither data/commands/command_basis_force.yaml nor "
                                   f"{DEFAULT_FITS['force']} exist (run `vocaltract "
                                   f"fit-corpus --cost force` and `vocaltract "
                                   f"derive-commands --cost force`)") from None
            derived, _ = derive_commands("force", out=ctx.out / "command_basis_force.yaml",
                                         verbose=ctx.progress)
            ctx.extra["basis_force"] = derived.basis
    elif name == "ablations":
        path = args.basis_force or inputs.get("basis_force")
        ctx.extra["bases"] = {"force": _basis(path, "force")}
    elif name == "dynamics":
        if args.damping_sweep and args.bag:
            raise SystemExit("--damping-sweep runs in core only; drop --bag")
        if args.bag:
            ctx.extra["bag"] = Path(args.bag)
        ctx.extra["damping_sweep"] = bool(args.damping_sweep)


def cmd_experiments(args) -> int:
    from vocaltract.errors import DivergenceError
    from vocaltract.physics.model import Model
    from vocaltract.analysis.experiments import (ablations, additivity, bootstrap, commands,
                                                 costs, dynamics, fibres, report)
    from vocaltract.inversion.provenance import git_commit, utc_now
    from vocaltract.analysis.experiments.common import Context, load_config

    modules = {"commands": commands, "fibres": fibres, "additivity": additivity,
               "dynamics": dynamics, "costs": costs, "ablations": ablations,
               "bootstrap": bootstrap}
    which = EXPERIMENTS if args.which == "all" else (args.which,)
    cfg = load_config(args.config, quick=args.quick)
    out = Path(args.out) if args.out else default_out(args.quick)
    out.mkdir(parents=True, exist_ok=True)
    command = " ".join(["vocaltract", "experiments"] + sys.argv[2:]) \
        if len(sys.argv) > 1 else "vocaltract experiments"
    commit = git_commit()           # of the code that runs, before any edits
    start = time.monotonic()
    model = Model.from_config()
    basis_path = args.basis or cfg["inputs"].get("basis_cocontraction")
    entries, status = {}, 0
    try:
        basis = _basis(basis_path, "cocontraction").in_order(model.fibre_names)
    except MissingInput as exc:
        basis = None
        for name in which:
            entries[name] = {"status": "skipped", "reason": str(exc)}
        status = 2
    for name in (which if basis is not None else ()):
        ctx = Context(model=model, basis=basis, config=cfg, out=out, quick=args.quick,
                      progress=not args.no_progress, jobs=args.jobs, scheduler=args.scheduler)
        t0 = time.monotonic()
        print(f"experiments: {name} ...", file=sys.stderr)
        try:
            _inputs(name, args, ctx, cfg)
            entry = modules[name].run(ctx)
        except MissingInput as exc:
            entries[name] = {"status": "skipped", "reason": str(exc)}
            print(f"experiments: {name} skipped: {exc}", file=sys.stderr)
            status = 2
            continue
        except (DivergenceError, ValueError) as exc:   # a posture or a record that fails
            entries[name] = {"status": "failed", "reason": f"{type(exc).__name__}: {exc}"}
            print(f"experiments: {name} failed: {exc}", file=sys.stderr)
            status = 1
            continue
        entry.update(status="done", run_time_s=time.monotonic() - t0, quick=args.quick,
                     provenance={"git_commit": commit, "date": utc_now(), "command": command})
        entries[name] = entry
        print(f"experiments: {name} done in {entry['run_time_s']:.0f} s", file=sys.stderr)
    if args.damping_sweep and "dynamics" in entries:   # its own entry: Figs. 8-10 stay
        entries["damping_sweep"] = entries.pop("dynamics")
    total = time.monotonic() - start
    meta = {"quick": bool(args.quick), "total_run_time_s": total,
            "basis": str(basis_path or "data/commands/command_basis_cocontraction.yaml"),
            "basis_provenance": basis.provenance if basis is not None else None,
            "command": command, "git_commit": commit}
    results_path, report_path = report.write(out, entries, meta)
    summary = {"out": str(out), "results": str(results_path), "report": str(report_path),
               "run_time_s": total, "quick": bool(args.quick),
               "experiments": {n: {"status": e.get("status"), "reason": e.get("reason"),
                                   "figures": e.get("figures", []),
                                   "run_time_s": e.get("run_time_s"),
                                   "comparisons": e.get("comparisons", [])}
                               for n, e in entries.items()}}
    if args.json:
        from vocaltract.analysis.experiments.common import to_jsonable
        json.dump(to_jsonable(summary), sys.stdout)
        sys.stdout.write("\n")
    else:
        for n, e in entries.items():
            if e.get("status") in ("skipped", "failed"):
                print(f"{n}: {e['status']} ({e['reason']})")
                continue
            print(f"{n}: {e['run_time_s']:.0f} s, figures {', '.join(e['figures'])}")
            for r in e["comparisons"]:
                diff = "" if r["difference"] is None else f" (diff {r['difference']:+.3g})"
                ours = f"{r['ours']:.3g}" if isinstance(r["ours"], float) else r["ours"]
                print(f"  {r['quantity']}: paper {r['paper']}, ours {ours} {r['unit']}{diff}"
                      + (f" [{r['note']}]" if r.get("note") and r["difference"] is None
                         else ""))
        print(f"total {total:.0f} s; wrote {results_path} and {report_path}")
    return status


def register(sub) -> None:
    """Add ``experiments`` to the ``vocaltract`` CLI."""
    from vocaltract.inversion.fit_corpus import add_cluster_arguments

    p = sub.add_parser("experiments", help="the paper's analyses (Figs. 5-10, Sec. II A "
                                           "costs) with a report")
    p.add_argument("which", choices=EXPERIMENTS + ("all",))
    p.add_argument("--out", help="output folder (default docs/results of the checkout, "
                                 "runs/experiments_quick with --quick)")
    p.add_argument("--quick", action="store_true", help="reduced variant (tests)")
    p.add_argument("--bag", help="dynamics: also analyse this bag set of "
                                 "run_dynamics_experiment (folder with trials.yaml)")
    p.add_argument("--damping-sweep", action="store_true",
                   help="dynamics: instead of Figs. 8-10, Fig. 9's lags against the fibre "
                        "viscosity (dynamics.damping_sweep of config/experiments.yaml; "
                        "lags_vs_damping.png)")
    p.add_argument("--basis", help="command basis file (default: the cocontraction cost's)")
    p.add_argument("--basis-force", help="costs, ablations: command basis of the force "
                                         "cost")
    p.add_argument("--corpus", help="fibres: fitted corpus .npz (default "
                                    "data/fits/corpus_cocontraction.npz)")
    p.add_argument("--config", help="experiment parameters (default config/experiments.yaml)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    add_cluster_arguments(p)      # where the Sec. II D trials run
    p.set_defaults(func=cmd_experiments)
