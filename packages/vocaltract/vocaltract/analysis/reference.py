"""Reference solutions with scipy's variable-step BDF (``solve_ivp``), for verification.

The reflex delay (eq. 1) makes (A7) a delay differential equation. With ``d > 0`` the
reference uses the method of steps: on each interval ``[k d, (k + 1) d]`` the delayed
fibre lengths and rates come from the dense output of the previous interval (constant
history before ``t0``), so the ODE solved on each interval is delay-free. With the
delay-free model variant it is a single ``solve_ivp`` call. The Jacobian that BDF needs is
a compiled forward difference (:func:`vocaltract.physics.first_order.rhs_jacobian`) instead of
scipy's column-by-column one through Python.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from vocaltract.physics import first_order, kinematics


def solve(model, lambda_of_t, duration: float, state=None, rtol: float = 1e-8,
          atol: float = 1e-10, t_eval: np.ndarray | None = None):
    """Integrate ``model`` from ``state`` (default rest) with scipy's BDF.

    Parameters
    ----------
    model : vocaltract.physics.model.Model
    lambda_of_t : callable ``t -> (n_fibres,)`` m, continuous in t.
    duration : float, s
    rtol, atol : float
        solve_ivp tolerances (atol in SI units of y).
    t_eval : (T,) float, optional
        Output times (s, absolute); default the model's step grid.

    Returns
    -------
    t : (T,) s, y : (T, len(y)), and the total number of right-hand side evaluations.
    """
    kern = model.kernel
    state = model.rest_state() if state is None else state
    t0 = state.t
    t_end = t0 + duration
    if t_eval is None:
        t_eval = t0 + model.dt * np.arange(1, int(round(duration / model.dt)) + 1)
    n = kern.ndof
    delay = model.delay_steps * model.dt
    zeros = np.zeros(kern.n_fibres)
    # typical magnitudes for the difference steps: 1 mm (or mrad), the Newton velocity
    # scales, 1 N, 1 N / tau
    scale = np.concatenate([np.full(n, 1e-3), model.typical[:n], np.ones(kern.n_fibres),
                            np.full(kern.n_fibres, 1.0 / kern.tau)])
    nfev = 0
    if delay == 0.0:
        def fun(t, y):
            return first_order.rhs(kern, y, lambda_of_t(t), zeros, zeros, False)

        def jac(t, y):
            return first_order.rhs_jacobian(kern, y, lambda_of_t(t), zeros, zeros, False, scale)
        sol = solve_ivp(fun, (t0, t_end), state.y, method="BDF", rtol=rtol, atol=atol,
                        t_eval=t_eval, jac=jac)
        if not sol.success:
            raise RuntimeError(f"reference BDF failed: {sol.message}")
        return sol.t, sol.y.T, sol.nfev

    l0, ld0 = state.hist_l[0], state.hist_ld[0]
    segments = []   # (t_start, t_stop, dense solution)

    def delayed(t):
        td = t - delay
        if td <= t0:
            return l0, ld0
        for a, b, dense in reversed(segments):
            if a <= td <= b + 1e-15:
                yd = dense(td)
                return kinematics.fibre_kinematics(kern, yd[:n], yd[n:2 * n])
        raise RuntimeError(f"no history at t = {td}")

    y = state.y.copy()
    t_a = t0
    while t_a < t_end - 1e-12:
        t_b = min(t_a + delay, t_end)

        def fun(t, yy):
            l_d, ld_d = delayed(t)
            return first_order.rhs(kern, yy, lambda_of_t(t), l_d, ld_d, True)

        def jac(t, yy):
            l_d, ld_d = delayed(t)
            return first_order.rhs_jacobian(kern, yy, lambda_of_t(t), l_d, ld_d, True, scale)
        sol = solve_ivp(fun, (t_a, t_b), y, method="BDF", rtol=rtol, atol=atol,
                        dense_output=True, jac=jac)
        if not sol.success:
            raise RuntimeError(f"reference BDF failed on [{t_a}, {t_b}]: {sol.message}")
        nfev += sol.nfev
        segments.append((t_a, t_b, sol.sol))
        y = sol.y[:, -1]
        t_a = t_b
    out = np.empty((len(t_eval), y.size))
    for i, t in enumerate(t_eval):
        for a, b, dense in segments:
            if a - 1e-12 <= t <= b + 1e-12:
                out[i] = dense(t)
                break
    return t_eval, out, nfev
