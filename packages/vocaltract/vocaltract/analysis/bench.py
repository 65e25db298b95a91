"""Speed benchmark of the fixed-step integrator against scipy's BDF (``vocaltract bench sim``).

Input (fixed, documented): every fibre gets a tonic threshold ``lambda = l_rest - 3 mm``;
the jaw opener (OP) and closer (CL) fibres are modulated in antiphase by 4 mm sinusoids at
3 Hz, ``lambda_OP = l_rest - 3 mm - 4 mm sin(2 pi 3 t)``, ``lambda_CL = l_rest - 3 mm +
4 mm sin(2 pi 3 t)`` — a cyclic antagonist jaw movement with the tongue co-activated.
The reference is scipy's variable-step BDF (``solve_ivp``) on the same equations with the
15 ms reflex delay handled by the method of steps (:mod:`vocaltract.analysis.reference`).

``vocaltract bench acoustics`` (:func:`bench_acoustics`) times the acoustics instead: the
formants of an area function per state, and the synthesis per second of audio.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from numba import njit

from vocaltract.analysis import reference
from vocaltract.physics import integrate, kinematics, motion, muscles
from vocaltract.physics.compiled import compiled
from vocaltract.physics.model import Model

TONIC_M = 0.003
SWING_M = 0.004
FREQUENCY_HZ = 3.0


def cyclic_input(model: Model):
    """The benchmark's lambda(t) (callable, m) for ``model``."""
    base = model.rest_lengths() - TONIC_M
    sign = np.zeros(model.kernel.n_fibres)
    muscles = np.array(model.fibre_muscles)
    sign[muscles == "OP"] = -1.0
    sign[muscles == "CL"] = 1.0

    def lam(t):
        return base + sign * SWING_M * np.sin(2.0 * np.pi * FREQUENCY_HZ * t)
    return lam


def time_fixed_step(model: Model, duration: float):
    """Run ``duration`` s from rest; returns (seconds per step, times, trajectory, work).

    ``work`` holds the integrator's work per step of the timed run: residual evaluations,
    Newton matrix builds, Newton iterations, Newton attempts that failed with a kept
    matrix, and the process
    CPU time per step (s; less sensitive than the wall clock to other load on the machine).
    """
    lam = cyclic_input(model)
    steps = int(round(duration / model.dt))
    times = model.dt * np.arange(1, steps + 1)
    lambdas = np.array([lam(t) for t in times])
    model.advance(model.rest_state(), lambdas[:5])          # compile and warm up
    before = np.array([model.nfev, model.njev, model.nfail, model.nnewton])
    start, cpu = time.perf_counter(), time.process_time()
    final, out = model.advance(model.rest_state(), lambdas, record_every=1)
    elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
    nfev, njev, nfail, nnewton = (np.array([model.nfev, model.njev, model.nfail,
                                            model.nnewton]) - before) / steps
    work = {"residuals_per_step": float(nfev), "matrix_builds_per_step": float(njev),
            "iterations_per_step": float(nnewton),
            "failed_attempts_per_step": float(nfail), "cpu_s_per_step": cpu / steps}
    return elapsed / steps, times, out, work, final


def node_error(model: Model, y_a: np.ndarray, y_b: np.ndarray) -> float:
    """Largest distance (m) between corresponding nodes of two state series."""
    err = 0.0
    for ya, yb in zip(y_a, y_b):
        xa = model.node_positions_q(ya[:model.ndof])
        xb = model.node_positions_q(yb[:model.ndof])
        err = max(err, float(np.max(np.linalg.norm(xa - xb, axis=1))))
    return err


def run_sim_bench(duration: float = 2.0, scaling_duration: float = 0.2,
                  meshes=((6, 8), (12, 16), (24, 32)), rtol: float = 1e-7,
                  atol: float = 1e-10, profile: bool = False, log=sys.stderr) -> dict:
    """Measure our step, the scipy reference, their agreement, and scaling with DOF.

    The scaling table times each mesh with both Newton matrix forms (dense inverse and
    envelope factor, ``integrator.newton_envelope_min_dof``); ``exponent`` is the
    least-squares slope of log(CPU time per step) against log(DOF) with the configured
    form. ``profile`` adds :func:`profile_step` per mesh (configured form)."""
    model = Model.from_config()
    print(f"[bench] fixed-step BDF2, {duration} s of the 6x8 model...", file=log)
    per_step, times, ours, work, _ = time_fixed_step(model, duration)
    print(f"[bench] {1e6 * per_step:.1f} us/step; scipy BDF reference "
          f"(rtol={rtol}, atol={atol}, method of steps)...", file=log)
    start = time.perf_counter()
    _, ref, nfev = reference.solve(model, cyclic_input(model), duration, rtol=rtol,
                                   atol=atol, t_eval=times)
    ref_time = time.perf_counter() - start
    ref_per_step = ref_time / len(times)
    error = node_error(model, ours, ref)
    print(f"[bench] reference {ref_time:.1f} s ({nfev} rhs evaluations); "
          f"max node error {1e3 * error:.4f} mm", file=log)
    scaling = []
    for rows, cols in meshes:
        configured = Model.from_config(rows, cols)
        for form in ("dense", "envelope"):
            threshold = 0 if form == "envelope" else 10 ** 9
            m = Model.from_config(rows, cols, overrides={
                "integrator": {"newton_envelope_min_dof": threshold}})
            us, _, _, mwork, final = time_fixed_step(m, scaling_duration)
            row = {"rows": rows, "cols": cols, "dof": m.ndof, "unknowns": int(m.tol.size),
                   "newton": form, "configured": m.envelope == configured.envelope,
                   "us_per_step": 1e6 * us, "cpu_us_per_step": 1e6 * mwork["cpu_s_per_step"],
                   "residuals_per_step": mwork["residuals_per_step"],
                   "iterations_per_step": mwork["iterations_per_step"],
                   "matrix_builds_per_step": mwork["matrix_builds_per_step"]}
            if profile and row["configured"]:
                lam = cyclic_input(m)(final.t)
                row["profile_us"] = profile_step(m, final, lam, mwork)
                row["advance_call_us"] = advance_call_cost(m, final, lam)
            scaling.append(row)
            print(f"[bench] {rows}x{cols}: {m.ndof} DOF, {form}: {1e6 * us:.1f} us/step "
                  f"(CPU {row['cpu_us_per_step']:.1f})", file=log)
    chosen = [r for r in scaling if r["configured"]]
    exponent = float(np.polyfit(np.log([r["dof"] for r in chosen]),
                                np.log([r["cpu_us_per_step"] for r in chosen]), 1)[0])
    return {
        "duration_s": duration, "dt_s": model.dt, "dof": model.ndof,
        "us_per_step": 1e6 * per_step, "real_time_factor": model.dt / per_step,
        "cpu_us_per_step": 1e6 * work["cpu_s_per_step"],
        "residuals_per_step": work["residuals_per_step"],
        "iterations_per_step": work["iterations_per_step"],
        "matrix_builds_per_step": work["matrix_builds_per_step"],
        "failed_attempts_per_step": work["failed_attempts_per_step"],
        "reference": {"method": "scipy.integrate.solve_ivp BDF, method of steps for the "
                                f"15 ms delay, rtol={rtol}, atol={atol}",
                      "us_per_step": 1e6 * ref_per_step, "nfev": int(nfev)},
        "speedup_vs_reference": ref_per_step / per_step,
        "max_node_error_m": error,
        "scaling": scaling,
        "scaling_exponent": exponent,
    }


def print_sim_bench(result: dict) -> None:
    """The human-readable form of :func:`run_sim_bench`'s result."""
    print(f"fixed-step BDF2 (6x8, {result['dof']} DOF): {result['us_per_step']:.1f} us/step "
          f"(CPU {result['cpu_us_per_step']:.1f}), real-time factor "
          f"{result['real_time_factor']:.1f}, {result['residuals_per_step']:.2f} residual "
          f"evaluations per step")
    ref = result["reference"]
    print(f"reference {ref['method']}: {ref['us_per_step']:.1f} us/step")
    print(f"speed-up vs reference: {result['speedup_vs_reference']:.1f}x; "
          f"max node error {1e3 * result['max_node_error_m']:.4f} mm")
    print(f"{'mesh':>8s} {'DOF':>6s} {'Newton':>9s} {'us/step':>10s} {'CPU us':>10s} "
          f"{'res/step':>9s}")
    for row in result["scaling"]:
        mark = "*" if row["configured"] else " "
        print(f"{row['rows']:>3d}x{row['cols']:<4d} {row['dof']:>6d} {row['newton']:>8s}{mark} "
              f"{row['us_per_step']:>10.1f} {row['cpu_us_per_step']:>10.1f} "
              f"{row['residuals_per_step']:>9.2f}")
    print(f"(* configured form) CPU time per step ~ DOF^{result['scaling_exponent']:.2f}")
    rows = [r for r in result["scaling"] if "profile_us" in r]
    if rows:
        print("profile, us per step: " + " ".join(f"{p:>13s}" for p in PROFILE_PARTS))
        for row in rows:
            mesh = f"{row['rows']}x{row['cols']}"
            print(f"{mesh:>21s} " + " ".join(f"{row['profile_us'][p]:>13.1f}"
                                             for p in PROFILE_PARTS))
        for row in rows:
            call = row["advance_call_us"]
            print(f"{row['rows']}x{row['cols']}: Model.advance costs {call['fixed_us']:.1f} us "
                  f"per call besides {call['per_step_us']:.1f} us per step (the Python around "
                  f"the compiled loop, with the kernel's dispatch {call['dispatch_us']:.1f} us; "
                  f"held interpreter lock)")


#: Parts of :func:`profile_step`, in the order printed.
PROFILE_PARTS = ("kinematics", "fibres", "FE", "contact", "residual", "Newton solve",
                 "Newton matrix")


def profile_step(model: Model, state, lam, work: dict, reps: int = 2000) -> dict:
    """Cost of each part of a step (us per step) at ``state``: the part's time per call
    (best of 5 compiled loops of ``reps`` calls) times its calls per step from ``work``
    (:func:`time_fixed_step`). Parts: ``kinematics`` (node and fibre point states),
    ``fibres`` (lengths, tensions, ``J_l^T f``), ``FE`` (tongue elastic, damping, gravity
    and inertia forces projected on Q), ``contact``; each once per residual evaluation;
    ``residual`` the whole residual evaluation (the four parts and the bones' terms);
    ``Newton solve`` one application of the kept inverse (dense product or envelope solve
    plus its Broyden corrections) per Newton iteration and a Broyden update per iteration
    after the first; ``Newton matrix`` building and inverting/factoring the matrix, times
    the builds per step."""
    k = model.kernel
    n = k.ndof
    q, qd = state.y[:n].copy(), state.y[n:2 * n].copy()
    force = state.y[2 * n:2 * n + k.n_fibres].copy()
    gamma = 2.0 * model.dt / 3.0
    h = state.y.copy()
    u = qd.copy()
    f_known = state.y[2 * n:].copy()
    nw = model._newton
    res = integrate.residual(k, u, h, gamma, lam, lam, lam, True, f_known)
    du = -integrate.apply_inverse(nw, res, False)
    calls = {
        "kinematics": (_kinematics, (k, q, qd)),
        "fibres": (_fibres, (k, q, qd, force)),
        "FE": (_fe, (k, q, qd)),
        "contact": (_contact, (k, q, qd)),
        "residual": (_residual, (k, u, h, gamma, lam, f_known)),
        "Newton solve": (_solve, (nw, res, du)),
        "Newton matrix": (_matrix, (k, compiled(integrate.Newton(*[a.copy() for a in nw])), u, h,
                                    gamma, lam, f_known, model.typical)),
    }
    per_call = {}
    for name, (fn, args) in calls.items():
        r = reps if name != "Newton matrix" else max(1, reps // 200)
        fn(*args, 1)
        best = np.inf
        for _ in range(5):
            start = time.process_time()
            fn(*args, r)
            best = min(best, (time.process_time() - start) / r)
        per_call[name] = best
    nres = work["residuals_per_step"]
    niter = work["iterations_per_step"]
    solve = per_call["Newton solve"]
    out = {name: 1e6 * per_call[name] * nres for name in PROFILE_PARTS[:5]}
    # one application per iteration; a Broyden update (a second solve) on all but the first
    out["Newton solve"] = 1e6 * solve * (niter + max(niter - 1.0, 0.0))
    out["Newton matrix"] = 1e6 * per_call["Newton matrix"] * work["matrix_builds_per_step"]
    return out


def advance_call_cost(model: Model, state, lam, steps=(5, 200), reps: int = 200) -> dict:
    """The fixed cost of one :meth:`Model.advance` call (us): the intercept of its time
    against the steps per call (best of 5 runs of ``reps`` calls at each of ``steps``), i.e.
    the Python around the compiled step loop, which holds the interpreter lock (the loop
    itself releases it); ``per_step_us`` the slope; ``dispatch_us`` the part of the fixed
    cost that is numba's unboxing of the kernel argument (a compiled call that only reads
    one of its fields)."""
    times = []
    for n in steps:
        lams = np.tile(lam, (n, 1))
        model.advance(state, lams)
        best = np.inf
        for _ in range(5):
            start = time.process_time()
            for _ in range(reps):
                model.advance(state, lams)
            best = min(best, (time.process_time() - start) / reps)
        times.append(best)
    slope = (times[1] - times[0]) / (steps[1] - steps[0])
    _kernel_dispatch(model.kernel)
    best = np.inf
    for _ in range(5):
        start = time.process_time()
        for _ in range(20 * reps):
            _kernel_dispatch(model.kernel)
        best = min(best, (time.process_time() - start) / (20 * reps))
    return {"fixed_us": 1e6 * (times[0] - slope * steps[0]), "per_step_us": 1e6 * slope,
            "dispatch_us": 1e6 * best}


@njit(cache=True)
def _kernel_dispatch(kern):
    return kern.ndof


@njit(cache=True)
def _kinematics(kern, q, qd, reps):
    acc = 0.0
    for _ in range(reps):
        x, _, _, _, _, _ = kinematics.node_points(kern, q, qd)
        pp, _, _, _, _, _ = kinematics.fibre_points(kern, q, qd)
        acc += x[0, 0] + pp[0, 0]
    return acc


@njit(cache=True)
def _fibres(kern, q, qd, force, reps):
    pp, pv, _, pj, pd, pn = kinematics.fibre_points(kern, q, qd)
    acc = 0.0
    for _ in range(reps):
        gen = np.zeros(kern.ndof)
        length, rate = kinematics.segment_sums(kern, pp, pv)
        tension = muscles.fibre_tension(force, length, rate, kern.l_rest, kern.fv,
                                        kern.k_p, kern.passive_width) + kern.b_visc * rate
        motion.apply_tensions(kern, pp, pj, pd, pn, tension, gen)
        acc += gen[0]
    return acc


@njit(cache=True)
def _fe(kern, q, qd, reps):
    x, v, b, jac, dofs, nd = kinematics.node_points(kern, q, qd)
    accel = qd.copy()
    acc = 0.0
    for _ in range(reps):
        fn = motion.tongue_forces(kern, x.ravel(), v.ravel(), b.ravel(),
                                  motion.nodal_accelerations(kern, jac, dofs, nd, accel),
                                  1.0, -1e-3)
        out = np.zeros(kern.ndof)
        for i in range(kern.n_nodes):
            kinematics.add_jt(out, jac, dofs, nd, i, fn[i, 0], fn[i, 1])
        acc += out[0]
    return acc


@njit(cache=True)
def _contact(kern, q, qd, reps):
    x, _, _, _, _, _ = kinematics.node_points(kern, q, qd)
    acc = 0.0
    for _ in range(reps):
        fc = np.zeros((kern.n_nodes, 2))
        motion.contact_nodal(kern, x, fc)
        acc += fc[0, 0]
    return acc


@njit(cache=True)
def _residual(kern, u, h, gamma, lam, f_known, reps):
    acc = 0.0
    for _ in range(reps):
        acc += integrate.residual(kern, u, h, gamma, lam, lam, lam, True, f_known)[0]
    return acc


@njit(cache=True)
def _solve(nw, res, du, reps):
    acc = 0.0
    for _ in range(reps):
        acc += integrate.apply_inverse(nw, res, False)[0]
    return acc


@njit(cache=True)
def _matrix(kern, nw, u, h, gamma, lam, f_known, typical, reps):
    for _ in range(reps):
        integrate.rebuild(kern, nw, u, h, gamma, lam, lam, lam, True, f_known, typical)
    return nw.eta[0]


#: Chunk of the streaming synthesis benchmark (s): the acoustics node's state period.
ACOUSTICS_CHUNK_S = 0.01


def demo_vowel_tracts(trajectory: str = "vowels") -> dict:
    """The demo's vowels as the acoustics node meets them: name -> (area function, the
    tract's inputs (nodes, MN, larynx height, lips) of that posture's static equilibrium,
    the Tract)."""
    from vocaltract.acoustics.tract import Tract
    from vocaltract.acoustics.vowels import VowelAcoustics, trajectory_postures
    from vocaltract.control.commands import load_basis
    from vocaltract.control.trajectory import load_trajectory
    from vocaltract.physics.model import Model

    model = Model.from_config()
    tract = Tract.from_config(model.geometry)
    vowels = VowelAcoustics(model, load_basis(), tract)
    out = {}
    for posture in trajectory_postures(load_trajectory(trajectory)):
        sound = vowels.sound(posture.inputs)
        state = sound.state
        inputs = (model.node_positions(state), model.landmarks(state)["MN"],
                  model.bones(state)["larynx_height"], *posture.inputs[-2:])
        out[posture.name] = (sound.area, inputs, tract)
    return out


def bench_acoustics(calls: int = 1000, audio_s: float = 2.0, log=sys.stderr) -> dict:
    """Cost of the acoustics: per state (the tract's area function and its formants) and
    synthesis per second of audio, on the demo's vowels (:func:`demo_vowel_tracts`).

    Parameters
    ----------
    calls : int
        Timed calls per vowel and part (wall clock of each call; median and 90th
        percentile, ms).
    audio_s : float
        Seconds of audio synthesised in chunks of :data:`ACOUSTICS_CHUNK_S`, the area
        function gliding from vowel to vowel and f0 from 180 to 240 Hz.

    Returns
    -------
    dict
        ``per_state``: per vowel, per part (``tract``: state -> area function;
        ``formants``) {median_ms, p90_ms} and ``total_median_ms``; ``synthesis``: CPU seconds
        per second of audio (``core_fraction``), the real-time factor (audio seconds per
        wall-clock second), sample and internal rates.
    """
    from vocaltract.acoustics import synth, tube

    print("[bench] the demo's vowel postures (static equilibria) ...", file=log)
    vowels = demo_vowel_tracts()
    parts = {"tract": lambda area, inputs, tract: tract.area_function(*inputs),
             "formants": lambda area, inputs, tract: tube.formants(area.lengths_m,
                                                                   area.areas_m2)}
    table = {}
    for name, case in vowels.items():
        row = {}
        for part, fn in parts.items():
            fn(*case)                                             # compile, warm up
            times = np.empty(calls)
            for i in range(calls):
                start = time.perf_counter()
                fn(*case)
                times[i] = time.perf_counter() - start
            row[part] = {"median_ms": 1e3 * float(np.median(times)),
                         "p90_ms": 1e3 * float(np.percentile(times, 90))}
        row["total_median_ms"] = sum(row[p]["median_ms"] for p in parts)
        table[name] = row
        print(f"[bench] /{name}/: " + ", ".join(f"{p} {row[p]['median_ms']:.3f} ms"
                                                for p in parts), file=log)
    synthesiser = synth.Synthesiser()
    rate = synthesiser.sample_rate_hz
    chunk = int(round(ACOUSTICS_CHUNK_S * rate))
    n_chunks = max(1, int(round(audio_s / ACOUSTICS_CHUNK_S)))
    shapes = [(area.lengths_m, area.areas_m2) for area, _, _ in vowels.values()]
    frames = []
    for k in range(n_chunks + 1):                 # 0.25 s per tube-to-tube glide
        w = (k * ACOUSTICS_CHUNK_S / 0.25) % len(shapes)
        i = int(w)
        a, b = shapes[i], shapes[(i + 1) % len(shapes)]
        frames.append((a[0] + (w - i) * (b[0] - a[0]), a[1] + (w - i) * (b[1] - a[1]),
                       210.0 + 30.0 * math.sin(2 * math.pi * k * ACOUSTICS_CHUNK_S)))
    synthesiser.render(frames[0][0], frames[0][1], chunk, frames[0][2], 1.0)  # compile
    wall, cpu = time.perf_counter(), time.process_time()
    for lengths, areas, f0 in frames[1:]:
        synthesiser.render(lengths, areas, chunk, f0, 1.0)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    seconds = n_chunks * chunk / rate
    internal = synthesiser.n * synthesiser.c / np.array([t[0].sum() for t in shapes])
    print(f"[bench] synthesis: {seconds:.2f} s of audio in {cpu:.3f} s CPU", file=log)
    return {
        "per_state": table,
        "per_state_parts": list(parts),
        "synthesis": {"audio_s": seconds, "cpu_s": cpu, "wall_s": wall,
                      "core_fraction": cpu / seconds, "real_time_factor": seconds / wall,
                      "chunk_s": ACOUSTICS_CHUNK_S, "sample_rate_hz": rate,
                      "sections": synthesiser.n,
                      "internal_rate_hz": [float(internal.min()), float(internal.max())]},
    }


def print_acoustics_bench(result: dict) -> None:
    """The human-readable form of :func:`bench_acoustics`'s result."""
    parts = result["per_state_parts"]
    print("per state of the demo's vowels (wall clock per call, ms):")
    print(f"{'vowel':>8s} " + " ".join(f"{p + ' median':>16s} {p + ' p90':>13s}" for p in parts)
          + f" {'total median':>13s}")
    for name, row in result["per_state"].items():
        print(f"{name:>8s} " + " ".join(f"{row[p]['median_ms']:>16.3f} {row[p]['p90_ms']:>13.3f}"
                                        for p in parts)
              + f" {row['total_median_ms']:>13.3f}")
    s = result["synthesis"]
    print(f"synthesis: {100 * s['core_fraction']:.1f} % of one core per second of audio "
          f"(real-time factor {s['real_time_factor']:.1f}; {s['sample_rate_hz']} Hz out, "
          f"{s['sections']} sections, internal {s['internal_rate_hz'][0] / 1e3:.0f}-"
          f"{s['internal_rate_hz'][1] / 1e3:.0f} kHz, chunks of {1e3 * s['chunk_s']:.0f} ms)")
