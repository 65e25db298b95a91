"""Where a Sec. II D lag comes from: the reflex loop, the force filter, the mechanics.

Fig. 10 of the paper: more cocontraction, smaller lags of the jaw (MN) and the tongue tip
(TT) under cyclic jaw rotation. Along the path from the command to the articulator each
stage adds its part of the lag, and the parts add up (phases of fundamentals add along a
chain):

- **reflex**: the activation ``A = [l(t - d) - lambda + mu ldot(t - d)]^+`` (eq. 1) behind
  the command. ``lambda`` enters undelayed; the fibre's own length and rate, one reflex
  delay old, make the loop. Measured on the activation's component along the command's
  direction in lambda space, ``A_c = e . A / e . e`` (``e`` the lambda of 1 SD of the
  command), against ``-a`` (``A`` falls as ``lambda`` rises);
- **drive -> filtered force**: the critically damped 2nd-order filter of the force
  development, ``F = M / (1 + tau s)^2`` (Sec. I C), linear in every fibre: exactly
  ``2 atan(omega tau)`` (11 / 31 / 50 deg at 1 / 3 / 5 Hz for tau = 15 ms);
- **force-velocity and passive tension**: the tension ``T = F^+ fv(v) + K_p [l - l_r]^+``
  behind ``F``;
- **mechanics**: the jaw's rotation behind the muscles' torque on it.

Each force is taken as its generalised force on the jaw's rotation, ``Q = -sum_i r_i X_i``
(``r_i = dl_i / d theta`` the moment arm at the settled start, N m); the stages' lags are
those of the fundamentals (:func:`vocaltract.analysis.spectral.fundamental`) against the
applied command (its zero-order hold accounted for, as in :mod:`.dynamics`), each with the
sign of its static effect (equilibria at +-A), unwrapped over frequency. Beside them, the
jaw's linearised muscle stiffness and damping at each level: reflex stiffness
``K = sum_active r_i^2 c (M_i + rho_i)`` (eq. 2's slope), reflex damping ``mu K``, the
fibre viscosity ``sum r_i^2 b_i`` (``b = eta c rho``, not in the paper), force-velocity
damping ``sum r_i^2 F_i fv'(0) / l_rest,i``.
"""

from __future__ import annotations

import numpy as np

from vocaltract.analysis.experiments.common import amplitudes, q_of, static_posture
from vocaltract.analysis.spectral import fundamental, wrap_phase
from vocaltract.control.commands import COMMANDS
from vocaltract.control.trajectory import load_trajectory
from vocaltract.physics import kinematics, muscles

STAGES = ("activation", "drive", "filtered", "tension", "jaw_angle")
"""The signals along the path, in order (see the module docstring)."""
PARTS = {"reflex": ("command", "drive"), "filter": ("drive", "filtered"),
         "force-velocity and passive": ("filtered", "tension"),
         "mechanics": ("tension", "jaw_angle")}
"""Each part of the lag: the lag of the second signal minus that of the first."""


def moment_arms(model, q: np.ndarray, dof: int, step: float = 1e-5) -> np.ndarray:
    """``dl_i / dq_dof`` (n_fibres,) by central differences (m per unit of the DOF)."""
    k = model.kernel
    qp, qm = np.array(q, float), np.array(q, float)
    qp[dof] += step
    qm[dof] -= step
    zero = np.zeros(k.ndof)
    lp, _ = kinematics.fibre_kinematics(k, qp, zero)
    lm, _ = kinematics.fibre_kinematics(k, qm, zero)
    return (lp - lm) / (2 * step)


def jaw_impedance(model, state, lam: np.ndarray, arms: np.ndarray) -> dict:
    """Linearised muscle stiffness (N m/rad) and damping (N m s/rad) on the jaw rotation
    at ``state`` under ``lam`` (see the module docstring)."""
    k = model.kernel
    obs = model.observables(state, lam)
    act, drive = obs["activation"], muscles.active_force(obs["activation"], k.rho, k.c,
                                                         k.f_max)
    force = np.maximum(state.y[2 * k.ndof:2 * k.ndof + k.n_fibres], 0.0)
    fv = k.fv
    dfv = fv[:, 1] * fv[:, 3] / (1.0 + fv[:, 2] ** 2) + fv[:, 4]
    r2 = arms ** 2
    stiff = float(np.sum(r2 * np.where(act > 0, k.c * (drive + k.rho), 0.0)))
    return {"active_fibres": int(np.count_nonzero(act > 0)),
            "reflex_stiffness_n_m_per_rad": stiff,
            "reflex_damping_n_m_s_per_rad": float(k.mu) * stiff,
            "fibre_viscosity_n_m_s_per_rad": float(np.sum(r2 * k.b_visc)),
            "force_velocity_damping_n_m_s_per_rad": float(np.sum(r2 * force * dfv
                                                                 / k.l_rest))}


def _record(model, basis, command: str, frequency_hz: float, amplitude_sd: float,
            kappa: float, cfg: dict, start, arms: np.ndarray) -> dict:
    """Integrate one trial in chunks of ``record_every`` steps and record every stage."""
    from vocaltract.analysis.experiments.dynamics import trajectory_name
    k, n = model.kernel, model.ndof
    traj = load_trajectory(trajectory_name(command, frequency_hz, amplitude_sd))
    duration = float(cfg.get("duration_s") or traj.duration_s)
    every = int(cfg["record_every"])
    steps = every * (int(round(duration / model.dt)) // every)
    times = model.dt * np.arange(1, steps + 1)
    samples = traj.sample_array(times)
    samples[:, -1] = kappa
    lam = basis.to_lambda(samples, model.lambda_range())
    e = basis.to_lambda(amplitudes(command, 1.0, kappa)) - basis.to_lambda(
        amplitudes(cocontraction=kappa))
    rec = {s: [] for s in STAGES + ("MN_Y", "TT_Y")}
    state = start
    for c in range(steps // every):
        chunk = lam[c * every:(c + 1) * every]
        state, _ = model.advance(state, chunk)
        obs = model.observables(state, chunk[-1])
        act = obs["activation"]
        rec["activation"].append(e @ act / (e @ e))
        rec["drive"].append(-arms @ muscles.active_force(act, k.rho, k.c, k.f_max))
        rec["filtered"].append(-arms @ state.y[2 * n:2 * n + k.n_fibres])
        rec["tension"].append(-arms @ obs["force"])
        rec["jaw_angle"].append(state.y[k.ij + 1])
        lm = model.landmarks(state)
        rec["MN_Y"].append(lm["MN"][1])
        rec["TT_Y"].append(lm["TT"][1])
    out = {key: np.asarray(v, float) for key, v in rec.items()}
    out["t"] = times[every - 1::every]      # trajectory time (s)
    out["command"] = basis.from_lambda(lam[every - 1::every])[:, COMMANDS.index(command)]
    return out


def _static_signs(model, basis, command: str, amp: float, kappa: float, q0,
                  arms: np.ndarray) -> dict:
    """Sign of the static effect (+A vs -A equilibria) of the command on each stage."""
    k, n = model.kernel, model.ndof
    sp = static_posture(model, basis, amplitudes(command, amp, kappa), q0=q0)
    sm = static_posture(model, basis, amplitudes(command, -amp, kappa), q0=q0)
    out = {"activation": -1.0}         # A falls as lambda rises (eq. 1)
    for key in ("drive", "filtered", "tension"):
        # at an equilibrium the filtered force is the drive (zero rate): one static torque
        qp = -arms @ sp.y[2 * n:2 * n + k.n_fibres]
        qm = -arms @ sm.y[2 * n:2 * n + k.n_fibres]
        out[key] = 1.0 if qp >= qm else -1.0
    out["jaw_angle"] = 1.0 if sp.y[k.ij + 1] >= sm.y[k.ij + 1] else -1.0
    lp, lm = model.landmarks(sp), model.landmarks(sm)
    out["MN_Y"] = 1.0 if lp["MN"][1] >= lm["MN"][1] else -1.0
    out["TT_Y"] = 1.0 if lp["TT"][1] >= lm["TT"][1] else -1.0
    return out


def lags(rec: dict, frequency_hz: float, cfg: dict, signs: dict, hold_s: float) -> dict:
    """Lag (deg, wrapped) and amplitude of each recorded signal behind the command."""
    t = rec["t"]
    w0, w1 = cfg["window_s"]
    sel = (t > w0 + 1e-9) & (t <= w1 + 1e-9)
    kw = dict(trend=bool(cfg["trend"]), n_harmonics=int(cfg["n_harmonics"]))
    ref = fundamental(t[sel], rec["command"][sel], frequency_hz, **kw)
    shift = np.pi * frequency_hz * hold_s
    out = {}
    for key in STAGES + ("MN_Y", "TT_Y"):
        fit = fundamental(t[sel], rec[key][sel], frequency_hz, **kw)
        flip = np.pi if signs[key] < 0 else 0.0
        out[key] = {"lag_deg": float(np.degrees(wrap_phase(fit.phase - ref.phase - flip
                                                           + shift))),
                    "amplitude": float(fit.amplitude)}
    return out


def run_split(model, basis, cfg: dict, split: dict) -> dict:
    """The split of ``split``'s trials (``command``, ``amplitude_sd``, ``cocontractions``;
    the frequencies of ``cfg``): per level the jaw's impedance at the settled start and,
    per frequency, every stage's unwrapped lag and the parts (:data:`PARTS`).

    Returns ``{levels: {kappa: {impedance, lags_deg {stage: {f: lag}}, parts_deg {part: {f:
    lag}}}}, filter_analytic_deg {f: 2 atan(omega tau)}}``.
    """
    from vocaltract.analysis.experiments.dynamics import unwrap_over_frequency
    command, amp = split["command"], float(split["amplitude_sd"])
    freqs = sorted(float(f) for f in cfg["frequencies_hz"])
    neutral = static_posture(model, basis, amplitudes())
    settle = float(cfg["ros"]["settle_s"])
    n_settle = int(round(settle / model.dt))
    tau = float(model.params["muscle"]["force_filter_tau_s"])
    out = {"command": command, "amplitude_sd": amp, "frequencies_hz": freqs, "levels": {},
           "filter_analytic_deg": {f"{f:g}": float(np.degrees(2 * np.arctan(
               2 * np.pi * f * tau))) for f in freqs}}
    for kappa in map(float, split["cocontractions"]):
        lam0 = basis.to_lambda(amplitudes(cocontraction=kappa), model.lambda_range())
        start = model.simulate(np.tile(lam0, (n_settle, 1)), settle, state=neutral,
                               record_every=n_settle).final
        arms = moment_arms(model, q_of(model, start), model.kernel.ij + 1)
        # signs from the equilibria at the smallest amplitude, as :mod:`.dynamics`
        signs = _static_signs(model, basis, command, float(min(cfg["amplitudes_sd"])),
                              kappa, q_of(model, start), arms)
        per_f = {}
        for f in freqs:
            rec = _record(model, basis, command, f, amp, kappa, cfg, start, arms)
            per_f[f] = lags(rec, f, cfg, signs, model.dt)
        stage_lags = {}
        for key in STAGES + ("MN_Y", "TT_Y"):
            un = unwrap_over_frequency(freqs, [per_f[f][key]["lag_deg"] for f in freqs])
            stage_lags[key] = {f"{f:g}": float(v) for f, v in zip(freqs, un)}
        stage_lags["command"] = {f"{f:g}": 0.0 for f in freqs}
        parts = {name: {fk: stage_lags[b][fk] - stage_lags[a][fk] for fk in stage_lags[b]}
                 for name, (a, b) in PARTS.items()}
        out["levels"][f"{kappa:g}"] = {
            "impedance": jaw_impedance(model, start, lam0, arms), "static_signs": signs,
            "lags_deg": stage_lags, "parts_deg": parts,
            "amplitudes": {key: {f"{f:g}": per_f[f][key]["amplitude"] for f in freqs}
                           for key in STAGES + ("MN_Y", "TT_Y")}}
    return out


def comparisons(split: dict) -> list[dict]:
    """Report rows of :func:`run_split`: per frequency the MN lag and each part at every
    cocontraction level (``a / b / c`` deg), then the jaw's impedance per level."""
    from vocaltract.analysis.experiments.common import comparison
    levels = sorted(split["levels"], key=float)
    names = " / ".join(f"{100 * float(k):.0f}" for k in levels)
    head = f"Fig. 10 split, {split['command']} {split['amplitude_sd']:g} SD"
    rows = []

    def series(get, fk):
        return " / ".join(f"{get(split['levels'][k], fk):.1f}" for k in levels)

    for fk in (f"{f:g}" for f in split["frequencies_hz"]):
        rows.append(comparison(
            f"{head}, {fk} Hz: MN vertical lag at {names} % cocontraction", "smaller with "
            "more cocontraction", series(lambda lv, f: lv["lags_deg"]["MN_Y"][f], fk), "deg",
            "jaw rotation angle: " + series(lambda lv, f: lv["lags_deg"]["jaw_angle"][f], fk)
            + "; TT vertical: " + series(lambda lv, f: lv["lags_deg"]["TT_Y"][f], fk)))
        for part, (a, b) in PARTS.items():
            note = (f"analytic 2 atan(omega tau) = {split['filter_analytic_deg'][fk]:.1f}"
                    if part == "filter" else f"{b} behind {a}")
            if part == "reflex":   # eq. 1's activation along the command, behind -a
                note += "; the activation along the command: " + series(
                    lambda lv, f: lv["lags_deg"]["activation"][f], fk)
            rows.append(comparison(f"{head}, {fk} Hz: part of the lag from the {part}",
                                   "(not given)", series(
                                       lambda lv, f, part=part: lv["parts_deg"][part][f], fk),
                                   "deg", note))
    for key, label in (("reflex_stiffness_n_m_per_rad", "reflex stiffness K (N m/rad)"),
                       ("reflex_damping_n_m_s_per_rad", "reflex damping mu K (N m s/rad)"),
                       ("force_velocity_damping_n_m_s_per_rad",
                        "force-velocity damping (N m s/rad)"),
                       ("fibre_viscosity_n_m_s_per_rad",
                        "fibre viscosity, not in the paper (N m s/rad)")):
        rows.append(comparison(f"{head}: jaw's {label} at {names} %", "(not given)",
                               " / ".join(f"{split['levels'][k]['impedance'][key]:.3g}"
                                          for k in levels), "", "at the settled start"))

    def ratio(lv, paper_only):
        imp = lv["impedance"]
        b = (imp["reflex_damping_n_m_s_per_rad"] + imp["force_velocity_damping_n_m_s_per_rad"]
             + (0.0 if paper_only else imp["fibre_viscosity_n_m_s_per_rad"]))
        return 1e3 * b / imp["reflex_stiffness_n_m_per_rad"]

    rows.append(comparison(
        f"{head}: jaw's damping / stiffness B / K at {names} %", "smaller with more "
        "cocontraction (the paper's reading: 'a decrease in the apparent damping')",
        " / ".join(f"{ratio(split['levels'][k], False):.0f}" for k in levels), "ms",
        "without the fibre viscosity (the paper's muscle): " + " / ".join(
            f"{ratio(split['levels'][k], True):.0f}" for k in levels) + " ms; a first-order "
        "mechanics lags by atan(omega B / K)"))
    return rows
