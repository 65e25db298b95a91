"""Fixed-step stiff integration: BDF2 (Gear) with a modified Newton iteration.

Why BDF2: the paper integrated (A7) with Gear's method for stiff systems (Appendix). The
system is stiff (tongue FE modes near 1000 rad/s with nu = 0.49, penalty contact, the
force-velocity damping of light tongue nodes), so explicit schemes would need dt << 1 ms.
BDF2 is the A-stable member of Gear's family of highest order (Dahlquist barrier), damps
the unresolved stiff modes, and with a fixed step its coefficients are constants, so the
Newton matrix can be kept (and its inverse reused) for many steps. The first step after a
(re)start is backward Euler (BDF1).

State ``y = [Q, V, F, F']`` (ndof + ndof + 2 n_fibres): configuration, generalised
velocity, filtered active force and its rate. BDF: ``y_{n+1} - h = gamma f(y_{n+1})`` with
``h = 4/3 y_n - 1/3 y_{n-1}``, ``gamma = 2/3 dt`` (BDF2) or ``h = y_n``, ``gamma = dt``
(BDF1). ``Q_{n+1} = h_Q + gamma V_{n+1}`` is eliminated, leaving ``u = [V, F, F']`` and

    M(Q)(V - h_V) - gamma (G + forces) = 0
    F - h_F - gamma F' = 0
    F' - h_F' - gamma (M_act - F - 2 tau F') / tau^2 = 0.

The reflex delay ``d`` is a whole number ``D`` of steps: eq. (1) reads the fibre lengths and
rates of step ``n + 1 - D`` from a ring buffer, exactly on the grid, so the muscle drive is
a known input of the step. With ``D = 0`` (the delay-free variant used for the reference
comparison) the drive uses the current lengths and is solved inside the Newton iteration.
The Newton matrix is a finite-difference Jacobian of the residual, inverted and kept until
the iteration fails to contract, then rebuilt at the current point.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import muscles, system

#: Status codes of :func:`bdf_step`.
OK, NOT_CONVERGED, NON_FINITE = 0, 1, 2
#: Newton stops early (asks for a new matrix) if the update shrinks slower than this.
_MIN_CONTRACTION = 0.9
#: Relative finite-difference step of the Newton matrix (~ sqrt of machine epsilon).
_FD_STEP = 1.5e-8


@njit(cache=True)
def residual(kern, u, h, gamma, lam, l_del, ld_del, use_delay):
    """BDF residual of the reduced unknown ``u = [V, F, F']`` (see module docstring)."""
    n, m = kern.ndof, kern.n_fibres
    v = u[:n]
    f = u[n:n + m]
    fd = u[n + m:]
    q = h[:n] + gamma * v
    gen, length, rate = system.forces(kern, q, v, f, True, True)
    if use_delay:
        drive = system.muscle_drive(kern, lam, l_del, ld_del)
    else:
        drive = system.muscle_drive(kern, lam, length, rate)
    res = np.empty(n + 2 * m)
    res[:n] = system.mass_times(kern, q, v - h[n:2 * n]) - gamma * gen
    res[n:n + m] = f - h[2 * n:2 * n + m] - gamma * fd
    res[n + m:] = fd - h[2 * n + m:] - gamma * muscles.force_filter_rhs(f, fd, drive, kern.tau)
    return res


@njit(cache=True)
def newton_matrix_inverse(kern, u, h, gamma, lam, l_del, ld_del, use_delay, scale):
    """Inverse of the finite-difference Jacobian ``dR/du`` at ``u``.

    ``scale`` (len(u),) holds typical magnitudes of ``u``: the difference step of component
    k is ``_FD_STEP * max(|u_k|, scale_k)``.
    """
    size = u.size
    r0 = residual(kern, u, h, gamma, lam, l_del, ld_del, use_delay)
    jac = np.empty((size, size))
    up = u.copy()
    for k in range(size):
        step = _FD_STEP * max(abs(u[k]), scale[k])
        up[k] = u[k] + step
        jac[:, k] = (residual(kern, up, h, gamma, lam, l_del, ld_del, use_delay) - r0) / step
        up[k] = u[k]
    return np.linalg.inv(jac)


@njit(cache=True)
def bdf_step(kern, y_n, y_nm1, order, dt, lam, l_del, ld_del, use_delay, jinv, tol, typical,
             max_iter, counters):
    """One BDF step. Returns ``(y_{n+1}, status)``; ``jinv`` is updated in place.

    ``tol`` (ndof + 2 n_fibres,) are absolute tolerances on the Newton update of
    ``u = [V, F, F']`` and ``typical`` their typical magnitudes; ``counters`` (4,) int accumulates [residual evaluations, Jacobian
    evaluations, Newton iterations, failed iterations].
    """
    n, m = kern.ndof, kern.n_fibres
    if order == 2:
        h = (4.0 * y_n - y_nm1) / 3.0
        gamma = 2.0 * dt / 3.0
        pred = 2.0 * y_n[n:] - y_nm1[n:]
    else:
        h = y_n.copy()
        gamma = dt
        pred = y_n[n:].copy()
    # Attempt 0 keeps the matrix of earlier steps (modified Newton); attempt 1 rebuilds it at
    # the predictor and restarts from there (a stale matrix can lead far astray); attempt 2
    # is a full Newton iteration, rebuilding the matrix at every iterate, for steps where the
    # solution is far from the predictor in a strongly nonlinear region.
    u = pred.copy()
    for attempt in range(3):
        last = 1e300
        for it in range(max_iter * (attempt + 1)):
            if attempt == 2 and it > 0:
                jinv[:, :] = newton_matrix_inverse(kern, u, h, gamma, lam, l_del, ld_del,
                                                   use_delay, typical)
                counters[1] += 1
            res = residual(kern, u, h, gamma, lam, l_del, ld_del, use_delay)
            counters[0] += 1
            counters[2] += 1
            du = -(jinv @ res)
            err = np.max(np.abs(du) / tol)
            if not np.isfinite(err) or (attempt < 2 and err > _MIN_CONTRACTION * last):
                break
            u += du
            if err <= 1.0:
                y = np.empty_like(y_n)
                y[:n] = h[:n] + gamma * u[:n]
                y[n:] = u
                return y, OK
            last = err
        counters[3] += 1
        if attempt == 0 or not np.all(np.isfinite(u)):
            u = pred.copy()
        jinv[:, :] = newton_matrix_inverse(kern, u, h, gamma, lam, l_del, ld_del, use_delay,
                                           typical)
        counters[1] += 1
    y = np.empty_like(y_n)
    y[:n] = h[:n] + gamma * u[:n]
    y[n:] = u
    if not np.all(np.isfinite(y)):
        return y, NON_FINITE
    return y, NOT_CONVERGED


@njit(cache=True)
def run(kern, y_n, y_nm1, order, dt, lambdas, hist_l, hist_ld, step0, delay_steps, jinv, tol,
        typical, max_iter, counters, record_every, out):
    """Integrate ``len(lambdas)`` steps with lambda held on the grid; record every k-th.

    ``lambdas`` (S, n_fibres) is lambda at the end of each step; ``hist_l``/``hist_ld``
    (D + 1, n_fibres) is the ring buffer of past lengths/rates, step k in slot k mod (D + 1); ``out`` (S // record_every, len(y)) receives the recorded states. Returns
    ``(y_n, y_nm1, order, steps_done, status)``.
    """
    n = kern.ndof
    use_delay = delay_steps > 0
    for s in range(lambdas.shape[0]):
        step = step0 + s + 1
        if use_delay:
            l_del = hist_l[(step - delay_steps) % (delay_steps + 1)].copy()
            ld_del = hist_ld[(step - delay_steps) % (delay_steps + 1)].copy()
        else:
            l_del = hist_l[0]
            ld_del = hist_ld[0]
        y, status = bdf_step(kern, y_n, y_nm1, order, dt, lambdas[s], l_del, ld_del,
                             use_delay, jinv, tol, typical, max_iter, counters)
        if status != OK:
            return y_n, y_nm1, order, s, status
        if use_delay:
            length, rate = system.fibre_kinematics(kern, y[:n], y[n:2 * n])
            hist_l[step % (delay_steps + 1)] = length
            hist_ld[step % (delay_steps + 1)] = rate
        y_nm1 = y_n
        y_n = y
        order = 2
        if (s + 1) % record_every == 0:
            out[(s + 1) // record_every - 1] = y
    return y_n, y_nm1, order, lambdas.shape[0], OK
