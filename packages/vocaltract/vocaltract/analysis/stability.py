"""Linear stability of a posture: eigenvalues of the linearised fixed-step map.

With the reflex delay ``d = D dt`` (eq. 1), the integrator's state is ``z = [y, y_prev,
l(t - k dt), ldot(t - k dt) for k = 0..D]`` (BDF2 history and the delay ring buffer). Over
``D + 1`` steps the ring buffer comes back to the same slots, so at a static equilibrium
``z*`` of a held lambda the map ``z -> Phi(z)`` of ``D + 1`` steps has a Jacobian ``J``
whose eigenvalues ``mu`` give the continuous growth rates ``sigma = ln|mu| / T`` (1/s) and
frequencies ``f = |arg mu| / (2 pi T)`` (Hz, known modulo ``1 / T``: 62.5 Hz at dt = 1 ms),
``T = (D + 1) dt``. ``J`` is applied by finite differences of
:meth:`vocaltract.physics.model.Model.advance` (each from a Newton matrix built at its own state,
so
that the map is a function of ``z`` alone) and its largest eigenvalues found with ARPACK
(scipy). The posture is stable when every ``sigma < 0``.

A fibre exactly at its threshold (``l = lambda``, as many are in the fitted corpus, whose
cost eq. (3) pulls lambda onto l) makes eq. (1) non-differentiable there: the reflex acts on
stretch and not on shortening. Such a posture is analysed on its engaged side: every fibre
within ``engage_m`` of its threshold gets ``lambda = l - engage_m`` (the reflex gain
``rho c`` of eq. 2 at threshold with next to no force, hence no force-velocity damping: the
least damped case).

    vocaltract stability [--posture SPEC ...] [--set SECTION.KEY=VALUE ...] [--dt-s DT]
                         [--viscosity-time-s S] [--modes N] [--json]

Posture specs: ``rest-2`` (lambda = rest lengths - 2 mm), ``neutral`` (the command basis'
mean lambda), ``tongue_body+3`` (one command at +3 SD), either with ``@25`` for 25 %
cocontraction, ``frame:121`` (a fitted frame of ``data/fits/corpus_cocontraction.npz``, from
its fitted configuration), ``corpus:20`` (20 fitted frames evenly spread over the successful
ones; ``corpus:all`` every one), ``commands:3`` (every command at -3 and +3 SD; ``commands:3@25``
with 25 % cocontraction) and ``standard`` (:data:`STANDARD_POSTURES`).
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
from scipy.sparse.linalg import LinearOperator, eigs

from vocaltract.physics import inertia, kinematics
from vocaltract.physics.model import Model

#: Newton tolerances tight enough for finite differences of the step map.
TIGHT_NEWTON = {"newton_tol_position_m": 1e-14, "newton_tol_angle_rad": 1e-13,
                "newton_tol_force_n": 1e-12, "newton_max_iterations": 30}
#: Relative finite-difference step (of each component's scale |z| + 1e-3). The growth
#: rates agree within 0.01 /s for steps of 1e-7 to 1e-5 (rest - 2 mm).
FD_STEP = 1e-6
#: Fibres closer than this to their threshold are engaged (module docstring), m: 1 um, ~20 x
#: the finite-difference change of a fibre length (FD_STEP x ~5 cm), and a force of only
#: ~1e-4 rho, so the posture does not move (50 um made hybr stall on 4 corpus frames).
ENGAGE_M = 1e-6
#: Kinetic-energy groups of a mode: the free tongue nodes, the jaw (x0 and rotation, which
#: are coupled by the inertia matrix A1), the hyoid (3 DOF) and the larynx.
ENERGY_GROUPS = ("tongue", "jaw", "hyoid", "larynx")
#: The postures of ``--posture standard``: lambda offsets from rest, the neutral posture and
#: every command at +-2 and +-3 SD (Sec. II D's amplitudes), each without and with 25 %
#: cocontraction (Sec. II D's levels), and 20 fitted corpus frames.
STANDARD_POSTURES = ("rest-1", "rest-2", "rest-5", "neutral", "neutral@25", "commands:2",
                     "commands:3", "commands:2@25", "commands:3@25", "corpus:20")


def engaged(model: Model, lambdas: np.ndarray, q: np.ndarray,
            engage_m: float = ENGAGE_M) -> np.ndarray:
    """``lambdas`` (n_fibres,) m with each fibre within ``engage_m`` of its threshold at the
    configuration ``q`` moved to ``l(q) - engage_m`` (see the module docstring)."""
    length, _ = kinematics.fibre_kinematics(model.kernel, np.asarray(q, float),
                                            np.zeros(model.ndof))
    lam = np.array(lambdas, float)
    near = np.abs(length - lam) < engage_m
    lam[near] = length[near] - engage_m
    return lam


def step_map_modes(model: Model, lambdas: np.ndarray, count: int = 6,
                   q0: np.ndarray | None = None, engage_m: float = ENGAGE_M) -> dict:
    """The ``count`` least stable modes at the equilibrium of ``lambdas`` (n_fibres,) m.

    The equilibrium is solved from ``q0`` (ndof,) (default: rest); fibres within
    ``engage_m`` of their threshold there are engaged (:func:`engaged`, then solved again).
    Returns ``growth_rate_per_s`` (count,), ``frequency_hz`` (count,), sorted from the least
    stable, ``energy_share`` (count, 4): the share of the mode's kinetic energy
    ``Re(v^H M v) / 2`` (``v`` its generalised velocity, ``M(Q)`` of eq. A5) held by each
    group of :data:`ENERGY_GROUPS` (diagonal blocks of ``M``: the shares add up to 1 up to
    the inertia that couples the free tongue nodes to the attached ones), ``lambdas`` (the
    engaged ones) and ``engaged`` (names of the fibres moved). Build ``model`` with
    :data:`TIGHT_NEWTON`.
    """
    lam0 = np.asarray(lambdas, float)
    eq = model.equilibrium(lam0, q0=q0)
    lam = engaged(model, lam0, eq.y[:model.ndof], engage_m)
    moved = [model.fibre_names[i] for i in np.flatnonzero(lam != lam0)]
    if moved:
        eq = model.equilibrium(lam, q0=eq.y[:model.ndof])
    steps = model.delay_steps + 1
    held = np.tile(lam, (steps, 1))
    model.forget_newton_matrix()
    start = model.advance(eq, held)[0]                     # BDF2 history settled
    ny, nh = start.y.size, start.hist_l.size

    def pack(s):
        return np.concatenate([s.y, s.y_prev, s.hist_l.ravel(), s.hist_ld.ravel()])

    def unpack(z):
        return replace(start, y=z[:ny].copy(), y_prev=z[ny:2 * ny].copy(),
                       hist_l=z[2 * ny:2 * ny + nh].reshape(start.hist_l.shape).copy(),
                       hist_ld=z[2 * ny + nh:].reshape(start.hist_ld.shape).copy())

    def advance(z):   # the same map every time: a fresh Newton matrix at z (not a kept one)
        model.forget_newton_matrix()
        return pack(model.advance(unpack(z), held)[0])

    z0 = pack(start)
    f0 = advance(z0)
    scale = np.abs(z0) + 1e-3

    def apply(x):     # J in the scaled coordinates z / scale
        x = np.real(x)
        h = FD_STEP / max(np.abs(x).max(), 1e-300)
        return (advance(z0 + h * x * scale) - f0) / (h * scale)

    op = LinearOperator((z0.size, z0.size), matvec=apply, dtype=float)
    mu, vectors = eigs(op, k=count, which="LM", tol=1e-6, maxiter=3000)
    period = steps * model.dt
    rate = np.log(np.abs(mu)) / period
    order = np.argsort(-rate)
    n, k = model.ndof, model.kernel
    velocity = (vectors[:, order].T * scale)[:, n:2 * n]
    mass = inertia.mass_matrix(k, start.y[:n])
    blocks = [np.arange(k.ij), np.arange(k.ij, k.ih), np.arange(k.ih, k.il),
              np.array([k.il])]
    energy = np.array([[np.real(np.conj(v[b]) @ mass[np.ix_(b, b)] @ v[b]) for b in blocks]
                       for v in velocity])
    total = np.real(np.einsum("ki,ij,kj->k", np.conj(velocity), mass, velocity))
    return {"growth_rate_per_s": rate[order],
            "frequency_hz": np.abs(np.angle(mu[order])) / (2 * np.pi * period),
            "energy_share": energy / total[:, None], "lambdas": lam, "engaged": moved}


# ----------------------------------------------------------------------------- postures

_COMMAND_SPEC = re.compile(r"^(?P<name>[a-z_]+?)(?P<amp>[+-]\d+(\.\d*)?)?(@(?P<cc>\d+(\.\d*)?))?$")


def postures(model: Model, specs, basis=None, fits=None) -> list[dict]:
    """Expand posture specs (module docstring) into ``{name, lambdas (n_fibres,) m, q0}``.

    ``basis`` (:class:`~vocaltract.control.commands.CommandBasis`) and ``fits`` (the arrays of a
    fitted corpus file) are loaded when a spec needs them and not given. Raises ValueError
    for an unknown spec.
    """
    from vocaltract.control.commands import COMMANDS, load_basis
    from vocaltract.analysis.experiments.common import amplitudes

    out = []

    def need_basis():
        nonlocal basis
        if basis is None:
            basis = load_basis().in_order(model.fibre_names)
        return basis

    def need_fits():
        nonlocal fits
        if fits is None:
            from vocaltract.inversion.fit_corpus import DEFAULT_FITS, FitsTable
            fits = FitsTable.load(DEFAULT_FITS["cocontraction"]).a
            order = [list(fits["fibre_names"]).index(n) for n in model.fibre_names]
            fits = {**fits, "lam": fits["lam"][:, order]}
        return fits

    def frame(i):
        a = need_fits()
        if not (0 <= i < len(a["success"])) or not a["success"][i]:
            raise ValueError(f"frame {i}: not a successfully fitted frame")
        return {"name": f"frame:{i}", "lambdas": np.asarray(a["lam"][i], float),
                "q0": np.asarray(a["q"][i], float)}

    for spec in specs:
        if spec == "standard":
            out += postures(model, STANDARD_POSTURES, need_basis(), None)
            continue
        if spec.startswith("rest-"):
            try:
                offset = float(spec[5:])
            except ValueError:
                raise ValueError(f"posture {spec!r}: expected rest-MM") from None
            out.append({"name": spec, "lambdas": model.rest_lengths() - 1e-3 * offset,
                        "q0": None})
        elif spec.startswith("commands:"):
            sd, at, cc = spec.split(":", 1)[1].partition("@")
            out += postures(model, [f"{c}{s}{float(sd):g}{at}{cc}" for c in COMMANDS
                                    for s in "-+"], need_basis(), fits)
        elif spec.startswith("frame:"):
            out.append(frame(int(spec.split(":", 1)[1])))
        elif spec.startswith("corpus:"):
            a = need_fits()
            ok = np.flatnonzero(a["success"])
            count = spec.split(":", 1)[1]
            pick = ok if count == "all" else ok[np.unique(np.linspace(
                0, len(ok) - 1, int(count)).round().astype(int))]
            out += [frame(int(i)) for i in pick]
        else:
            m = _COMMAND_SPEC.match(spec)
            name = m.group("name") if m else None
            if name != "neutral" and name not in COMMANDS or (name == "neutral") == bool(
                    m.group("amp")):
                raise ValueError(f"unknown posture {spec!r}: expected rest-MM, neutral, "
                                 f"COMMAND+SD (commands {', '.join(COMMANDS)}), with an "
                                 f"optional @PERCENT of cocontraction, frame:N, corpus:K, "
                                 f"commands:SD or standard")
            amps = amplitudes(None if name == "neutral" else name,
                              float(m.group("amp") or 0.0), float(m.group("cc") or 0.0) / 100)
            out.append({"name": spec, "lambdas": need_basis().to_lambda(
                amps, model.lambda_range()), "q0": None})
    return out


def survey(model: Model, specs, count: int = 4, log=None, basis=None) -> list[dict]:
    """:func:`step_map_modes` at each posture of ``specs``: rows ``{posture, growth_rate_per_s,
    frequency_hz, dominant, energy_share {group: share}, engaged}`` of the least stable mode,
    or ``{posture, error}`` when its equilibrium or a step of the map fails. ``basis``: the
    command basis of the command postures (default: the cocontraction cost's)."""
    from vocaltract.errors import DivergenceError
    rows = []
    for p in postures(model, specs, basis):
        try:
            modes = step_map_modes(model, p["lambdas"], count, q0=p["q0"])
        except DivergenceError as exc:
            rows.append({"posture": p["name"], "error": str(exc)})
            continue
        share = modes["energy_share"][0]
        rows.append({"posture": p["name"],
                     "growth_rate_per_s": float(modes["growth_rate_per_s"][0]),
                     "frequency_hz": float(modes["frequency_hz"][0]),
                     "dominant": ENERGY_GROUPS[int(np.argmax(share))],
                     "energy_share": dict(zip(ENERGY_GROUPS, map(float, share))),
                     "engaged": modes["engaged"]})
        if log is not None:
            r = rows[-1]
            print(f"{r['posture']:>22s} {r['growth_rate_per_s']:9.2f} {r['frequency_hz']:7.2f}"
                  f"  {r['dominant']} {share.max():.2f}", file=log, flush=True)
    return rows


# ----------------------------------------------------------------------------- CLI

def _parse_set(items) -> dict:
    """``["muscle.viscosity_time_s=0.03", ...]`` -> nested overrides (YAML-typed values)."""
    import yaml
    out: dict = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        section, dot, name = key.partition(".")
        if not (sep and dot and section and name):
            raise SystemExit(f"--set {item!r}: expected SECTION.KEY=VALUE")
        parsed = yaml.safe_load(value)
        if isinstance(parsed, str):           # YAML 1.1 reads 1e-3 (no dot) as a string
            try:
                parsed = float(parsed)
            except ValueError:
                pass
        out.setdefault(section, {})[name] = parsed
    return out


def register(subparsers) -> None:
    p = subparsers.add_parser("stability", help="linear stability of held-lambda postures")
    p.add_argument("--posture", action="append", metavar="SPEC",
                   help="posture(s) to analyse (see the module docstring; repeatable; "
                        "default rest-2)")
    p.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help="override a parameter of config/model.yaml (repeatable)")
    p.add_argument("--dt-s", type=float, help="override integrator.dt_s [s]")
    p.add_argument("--viscosity-time-s", type=float,
                   help="override muscle.viscosity_time_s of config/model.yaml [s]")
    p.add_argument("--modes", type=int, default=4, help="modes computed (default 4)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_main)


def _main(args) -> int:
    import json
    import sys

    from vocaltract.physics.model import load_parameters

    overrides = _parse_set(args.set)
    known = load_parameters()
    unknown = [f"{sec}.{key}" for sec, values in overrides.items() for key in values
               if not isinstance(known.get(sec), dict) or key not in known[sec]]
    if unknown:
        raise SystemExit(f"vocaltract stability: --set {', '.join(unknown)}: not a parameter of "
                         f"config/model.yaml")
    overrides["integrator"] = {**TIGHT_NEWTON, **overrides.get("integrator", {})}
    if args.dt_s is not None:
        overrides["integrator"]["dt_s"] = args.dt_s
    if args.viscosity_time_s is not None:
        overrides.setdefault("muscle", {})["viscosity_time_s"] = args.viscosity_time_s
    model = Model.from_config(overrides=overrides)
    specs = args.posture or ["rest-2"]
    try:
        postures(model, specs)
    except ValueError as exc:
        raise SystemExit(f"vocaltract stability: {exc}") from None
    print("computing equilibria and step-map eigenvalues (numba compiles first)",
          file=sys.stderr)
    if not args.json:
        print(f"{'posture':>22s} {'growth/s':>9s} {'f (Hz)':>7s}  dominant (kinetic energy "
              f"share)", file=sys.stderr)
    rows = survey(model, specs, args.modes,
                  log=None if args.json else sys.stdout)
    done = [r for r in rows if "error" not in r]
    worst = max(done, key=lambda r: r["growth_rate_per_s"]) if done else None
    result = {"parameters": {k: v for k, v in overrides.items() if k != "integrator"},
              "dt_s": model.dt, "delay_steps": model.delay_steps,
              "viscosity_time_s": float(model.params["muscle"]["viscosity_time_s"]),
              "stable": bool(done and len(done) == len(rows)
                             and worst["growth_rate_per_s"] < 0),
              "worst": worst, "postures": rows}
    if args.json:
        json.dump(result, sys.stdout)
        sys.stdout.write("\n")
        return 0
    for r in rows:
        if "error" in r:
            print(f"{r['posture']:>22s}  failed: {r['error']}")
    verdict = "stable" if result["stable"] else "UNSTABLE"
    if worst is not None:
        print(f"{len(done)} of {len(rows)} postures analysed, dt = {model.dt:g} s, fibre "
              f"viscosity {result['viscosity_time_s']:g} s: {verdict}; least stable "
              f"{worst['posture']} ({worst['growth_rate_per_s']:.2f} /s at "
              f"{worst['frequency_hz']:.2f} Hz, {worst['dominant']})")
    return 0
