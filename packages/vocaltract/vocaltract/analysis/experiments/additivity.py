"""Fig. 7 (Sec. II C): additivity of commands, i.e. the same command from many postures.

"When a given command was applied at different initial vocal tract configurations, similar
changes in configuration were produced." Initial configurations: ``n_initial`` command
vectors ``a0`` with the six commands drawn independently and uniformly in
``[-initial_range_sd, +initial_range_sd]`` (numpy ``default_rng(seed)``), cocontraction
``cocontraction`` (0: none; the paper does not say how its "wide range of initial vocal
tract configurations" was chosen). For each ``a0`` and command ``c`` the static equilibria
of ``a0`` and of ``a0 + step_sd e_c`` are solved (the second warm-started from the first)
and the displacements ``d = x(a0 + step e_c) - x(a0)`` (m) of MN, TT, TB, TD recorded.

Direction spread: the direction of the associated node's displacement ``theta_i =
atan2(d_y, d_x)`` (MN for the jaw commands, TD dorsum, TT tip, TB body; larynx excluded as in
the paper) has the circular mean ``theta_bar = atan2(sum sin theta_i, sum cos theta_i)`` and
the standard deviation ``sqrt(mean(wrap(theta_i - theta_bar)^2))`` (deg; "computed about
their respective population means"). A system whose displacement does not depend on the
start (linear statics) gives 0. Paper: protrusion 3, rotation 0.8, dorsum 6.5, tip 1.9,
body 3.8 deg.
"""

from __future__ import annotations

import numpy as np

from vocaltract.control.commands import ALL_COMMANDS, COMMANDS
from vocaltract.errors import DivergenceError
from vocaltract.analysis.experiments.common import (LANDMARKS, Context, comparison, progress, q_of,
                                                    save_figure)

#: Panel order of Fig. 7 (as Fig. 5).
FIG7_ORDER = ("jaw_protrusion", "jaw_rotation", "larynx_height", "tongue_dorsum",
              "tongue_tip", "tongue_body")


def direction_sd_deg(displacements: np.ndarray) -> tuple[float, float]:
    """Circular mean direction and SD about it (deg) of displacement vectors (n, 2)."""
    d = np.asarray(displacements, float)
    theta = np.arctan2(d[:, 1], d[:, 0])
    mean = np.arctan2(np.sin(theta).sum(), np.cos(theta).sum())
    dev = np.angle(np.exp(1j * (theta - mean)))
    return float(np.degrees(mean)), float(np.degrees(np.sqrt(np.mean(dev ** 2))))


def initial_commands(n: int, range_sd: float, seed: int,
                     cocontraction: float = 0.0) -> np.ndarray:
    """``n`` initial amplitude vectors (n, 7): six commands uniform in +-range, the
    cocontraction level ``cocontraction`` (fraction, 0 = none)."""
    rng = np.random.default_rng(seed)
    a = np.zeros((n, len(ALL_COMMANDS)))
    a[:, :len(COMMANDS)] = rng.uniform(-range_sd, range_sd, size=(n, len(COMMANDS)))
    a[:, -1] = cocontraction
    return a


def trials(solve, starts: np.ndarray, step_sd: float, commands=FIG7_ORDER, bar=None):
    """Displacements of the landmarks for each command from each start.

    ``solve(amplitudes (7,), q0 or None) -> (landmarks {name: (2,)}, q)`` is the static
    model (any callable; a linear one gives identical displacements). Returns
    ``{command: {"initial": {name: (n, 2)}, "final": {name: (n, 2)}}}`` (m); starts whose
    equilibrium is not found are dropped (counted in ``"failed"``).
    """
    out = {c: {"initial": {n: [] for n in LANDMARKS}, "final": {n: [] for n in LANDMARKS},
               "failed": 0} for c in commands}
    it = starts if bar is None else bar(starts)
    for a0 in it:
        try:
            lm0, q0 = solve(a0, None)
        except DivergenceError:
            for c in commands:
                out[c]["failed"] += 1
            continue
        for c in commands:
            a1 = np.array(a0, float)
            a1[COMMANDS.index(c)] += step_sd
            try:
                lm1, _ = solve(a1, q0)
            except DivergenceError:
                out[c]["failed"] += 1
                continue
            for n in LANDMARKS:
                out[c]["initial"][n].append(lm0[n])
                out[c]["final"][n].append(lm1[n])
    for c in commands:
        for key in ("initial", "final"):
            out[c][key] = {n: np.array(v, float).reshape(-1, 2) for n, v in out[c][key].items()}
    return out


def plot(data: dict, path) -> None:
    """Fig. 7 layout: per command, arrows initial -> final of MN, TT, TB, TD."""
    from vocaltract.figures import plt
    fig, axes = plt.subplots(3, 2, figsize=(10, 10), sharex=True, sharey=True)
    colours = dict(zip(LANDMARKS, ("tab:brown", "tab:red", "tab:green", "tab:blue")))
    for ax, command in zip(axes.ravel(), FIG7_ORDER):
        for n in LANDMARKS:
            p0, p1 = 100 * data[command]["initial"][n], 100 * data[command]["final"][n]
            for a, b in zip(p0, p1):
                ax.annotate("", xy=b, xytext=a, arrowprops=dict(arrowstyle="->", lw=0.8,
                                                                color=colours[n]))
            if len(p0):
                ax.plot(*p0.T, ".", color=colours[n], ms=3, label=n)
        ax.set_title(command.replace("_", " "))
        ax.set_aspect("equal")
        ax.grid(True, lw=0.3)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("x (cm)")
    for ax in axes[:, 0]:
        ax.set_ylabel("y (cm)")
    save_figure(fig, path, "Fig. 7: each command from different initial configurations")


def run(ctx: Context) -> dict:
    """Fig. 7 and the direction SDs (module docstring)."""
    cfg = ctx.config["additivity"]
    model, basis = ctx.model, ctx.basis
    kappa = float(cfg["cocontraction"])
    starts = initial_commands(int(cfg["n_initial"]), float(cfg["initial_range_sd"]),
                              int(cfg["seed"]), kappa)
    from vocaltract.analysis.experiments.common import amplitudes, static_posture
    neutral_q = q_of(model, static_posture(model, basis, amplitudes(cocontraction=kappa)))

    def solve(a, q0):
        state = static_posture(model, basis, a, q0=neutral_q if q0 is None else q0)
        return model.landmarks(state), q_of(model, state)

    data = trials(solve, starts, float(cfg["step_sd"]),
                  bar=lambda s: progress(s, ctx, "Fig. 7 initial configurations"))
    fig = ctx.out / "fig7_additivity.png"
    plot(data, fig)
    published = cfg["published_direction_sd_deg"]
    per_command, rows = {}, []
    for command in FIG7_ORDER:
        entry = {"failed": data[command]["failed"], "nodes": {}}
        for n in LANDMARKS:
            d = data[command]["final"][n] - data[command]["initial"][n]
            if len(d) == 0:
                continue
            mean, sd = direction_sd_deg(d)
            entry["nodes"][n] = {"mean_direction_deg": mean, "direction_sd_deg": sd,
                                 "mean_length_m": float(np.mean(np.hypot(*d.T))),
                                 "length_sd_m": float(np.std(np.hypot(*d.T)))}
        node = cfg["associated_node"].get(command)
        if node is not None and node in entry["nodes"]:
            entry["associated_node"] = node
            rows.append(comparison(
                f"{command}: SD of the {node} displacement direction", float(published[command]),
                entry["nodes"][node]["direction_sd_deg"], "deg",
                f"{len(data[command]['final'][node])} starts, step +{cfg['step_sd']:g} SD, "
                f"mean |d| {1e3 * entry['nodes'][node]['mean_length_m']:.2f} mm"))
        per_command[command] = entry
    return {"figures": [str(fig)],
            "results": {"n_initial": int(cfg["n_initial"]), "step_sd": float(cfg["step_sd"]),
                        "initial_range_sd": float(cfg["initial_range_sd"]),
                        "seed": int(cfg["seed"]), "cocontraction": kappa,
                        "sampling": "six commands i.i.d. uniform in +-initial_range_sd, "
                                    "cocontraction fixed; static equilibria",
                        "initial_commands_sd": starts[:, :len(COMMANDS)],
                        "per_command": per_command},
            "comparisons": rows}
