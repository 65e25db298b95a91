"""Fixed-step stiff integration: BDF2 (Gear) with a quasi-Newton iteration.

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
(BDF1). ``Q_{n+1} = h_Q + gamma V_{n+1}`` is eliminated, leaving

    M(Q)(V - h_V) - gamma (G + forces) = 0
    F - h_F - gamma F' = 0
    F' - h_F' - gamma (M_act - F - 2 tau F') / tau^2 = 0.

The reflex delay ``d`` is a whole number ``D`` of steps: eq. (1) reads the fibre lengths and
rates of step ``n + 1 - D`` from a ring buffer, exactly on the grid, so the muscle drive
``M_act`` is a known input of the step, the two filter equations are linear and solved in
closed form first, and Newton's unknown is ``V`` alone. With ``D = 0`` (the delay-free
variant used for the reference comparison) the drive uses the current lengths and Newton
solves for ``u = [V, F, F']``.

Predictor (the iteration's start): ``V`` from a cubic extrapolation of ``Q``,
``Q^p = 4 Q_n - 6 Q_{n-1} + 4 Q_{n-2} - Q_{n-3}``, where ``Q_{n-2}`` and ``Q_{n-3}`` follow
from the BDF2 relations of steps n and n - 1, turned into a velocity by the BDF2 formula of
step n + 1: ``V^p = (Q^p - h_Q) / gamma = 4 (Q_n - Q_{n-1}) / dt - 3 V_{n-1}``. It needs
only ``y_n`` and ``y_{n-1}``, is exact for cubic ``Q`` and errs by O(dt^3) in ``V`` (linear
extrapolation of ``V``: O(dt^2)), so on smooth motion the first Newton update is often
already within tolerance (the second step after a restart, whose step n - 1 was backward
Euler, merely starts from a poorer guess). ``F, F'`` (delay-free unknowns) are
extrapolated linearly.

Newton matrix: with the delay, the analytic ``M + gamma D + gamma^2 K``
(:func:`linearisation.newton_matrix`); delay-free, a finite-difference Jacobian. It is kept
across steps, as a dense inverse below ``integrator.newton_envelope_min_dof`` unknowns or
as its envelope LDL^T factor (:mod:`vocaltract.physics.envelope`, assembled in the
numbering of the smaller envelope, cost ~ linear in the DOF for a fixed mesh aspect), and
refined by Broyden's second ("bad") rank-one update, ``H += (du - H dR) dR^T / |dR|^2``,
which needs no product with ``H^T`` (one solve per iteration instead of two; stored as
vectors with the factor). Everything is numba loops: no BLAS or LAPACK call (whose thread
pool would spin on the cores the nodes need), but LAPACK's inverse of the delay-free
variant's unsymmetric matrix. When the iteration
stops contracting it is rebuilt at the predictor, and as a last resort a full Newton
iteration rebuilds it at every iterate. Iteration stops by Hairer & Wanner's rule on the
estimated remaining error, ``theta / (1 - theta) |du| <= tol``, with the contraction rate
``theta`` of the earlier steps on a step's first update (as RADAU5's FACCON, Hairer &
Wanner 1996, IV.8): on smooth motion one residual evaluation per step then suffices.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from vocaltract.physics import envelope, kinematics, linearisation, motion, muscles
from vocaltract.physics.compiled import Record, compiled
from vocaltract.physics.envelope import REDUCTIONS, dot

#: Status codes of :func:`bdf_step`.
OK, NOT_CONVERGED, NON_FINITE = 0, 1, 2
#: Newton stops early (asks for a new matrix) if the update shrinks slower than this.
_MIN_CONTRACTION = 0.9
#: Relative finite-difference step of the Newton matrix (~ sqrt of machine epsilon).
_FD_STEP = 1.5e-8


@njit(cache=True)
def filter_step(h_f, h_fd, gamma, drive, tau):
    """BDF step of the linear force filter for a known drive: ``(F, F')`` in closed form.

    Solves ``F - h_F = gamma F'`` and ``F' - h_F' = gamma (M - F - 2 tau F') / tau^2``.
    """
    fd = (h_fd + gamma * (drive - h_f) / (tau * tau)) / (1.0 + gamma / tau) ** 2
    return h_f + gamma * fd, fd


@njit(cache=True)
def residual(kern, u, h, gamma, lam, l_del, ld_del, use_delay, f_known):
    """BDF residual (see module docstring).

    With the reflex delay the unknown is ``u = V`` and ``f_known = [F, F']`` of the step
    (already solved by :func:`filter_step`); delay-free, ``u = [V, F, F']``.
    """
    n, m = kern.ndof, kern.n_fibres
    v = u[:n]
    if use_delay:
        f = f_known[:m]
    else:
        f = u[n:n + m]
    q = h[:n] + gamma * v
    res_v, length, rate, _ = motion.dynamics(kern, q, v, f, v - h[n:2 * n], 1.0, -gamma,
                                             True, True)
    res = np.empty(u.size)
    res[:n] = res_v
    if not use_delay:
        fd = u[n + m:]
        drive = motion.muscle_drive(kern, lam, length, rate)
        res[n:n + m] = f - h[2 * n:2 * n + m] - gamma * fd
        res[n + m:] = (fd - h[2 * n + m:]
                       - gamma * muscles.force_filter_rhs(f, fd, drive, kern.tau))
    return res


#: The Newton matrix kept across steps (arrays, updated in place). Dense: its inverse
#: ``jinv`` (size, size). Envelope (``jinv`` (0, 0)): the LDL^T factor of the matrix ``S``
#: renumbered by ``order`` (:mod:`vocaltract.physics.envelope`: ``order``, ``first``,
#: ``ptr``, ``low``, ``diag``) and
#: ``count[0]`` Broyden corrections of its inverse, ``H = S^-1 + sum_i a_i b_i^T`` (rows of
#: ``upd_a``, ``upd_b``). ``eta[0]`` is the contraction factor ``theta / (1 - theta)`` of
#: the stopping rule, carried from step to step.
Newton = namedtuple("Newton", ["jinv", "order", "first", "ptr", "low", "diag", "upd_a",
                               "upd_b", "count", "eta"])


def newton_state(size: int, envelope_pattern=None, max_updates: int = 0,
                 orders=()) -> Record:
    """A :data:`Newton` of ``size`` unknowns, as one compiled object
    (:func:`~vocaltract.physics.compiled.compiled`): dense, or on the envelope of
    ``envelope_pattern`` (cliques of coupled unknowns, :func:`envelope.envelope`) in the
    order of smallest envelope among the natural one and ``orders``
    (:func:`envelope.smallest`), with room for ``max_updates`` Broyden corrections."""
    none = np.zeros(0, np.int64)
    if envelope_pattern is None:
        return compiled(Newton(
            np.zeros((size, size)), none, none, none, np.zeros(0), np.zeros(0),
            np.zeros((0, size)), np.zeros((0, size)), np.zeros(1, np.int64), np.ones(1)))
    envelope_pattern = list(envelope_pattern)
    order = envelope.smallest(envelope_pattern, size, [np.arange(size), *orders])
    first, ptr = envelope.envelope(envelope_pattern, size, order)
    return compiled(Newton(np.zeros((0, 0)), np.asarray(order, np.int64), first, ptr,
                           np.zeros(ptr[-1]), np.zeros(size), np.zeros((max_updates, size)),
                           np.zeros((max_updates, size)), np.zeros(1, np.int64), np.ones(1)))


@njit(cache=True)
def fd_jacobian(kern, u, h, gamma, lam, l_del, ld_del, use_delay, f_known, scale):
    """Finite-difference Jacobian ``dR/du`` (len(u), len(u)) at ``u``.

    ``scale`` (len(u),) holds typical magnitudes of ``u``: the difference step of component
    k is ``_FD_STEP * max(|u_k|, scale_k)``.
    """
    size = u.size
    r0 = residual(kern, u, h, gamma, lam, l_del, ld_del, use_delay, f_known)
    jac = np.empty((size, size))
    up = u.copy()
    for k in range(size):
        step = _FD_STEP * max(abs(u[k]), scale[k])
        up[k] = u[k] + step
        jac[:, k] = (residual(kern, up, h, gamma, lam, l_del, ld_del, use_delay, f_known)
                     - r0) / step
        up[k] = u[k]
    return jac


@njit(cache=True)
def rebuild(kern, nw, u, h, gamma, lam, l_del, ld_del, use_delay, f_known, typical):
    """Build the Newton matrix at ``u`` into ``nw`` (dropping its Broyden corrections):
    analytic (:func:`linearisation.newton_matrix`) when the unknown is ``V`` alone, finite
    differences for the delay-free variant (always dense: it is not symmetric). The
    symmetric matrix is inverted or factored by :mod:`envelope` (numba loops: LAPACK's
    threads would spin on the cores the nodes need), the unsymmetric one by LAPACK. A
    non-finite or indefinite (symmetric) matrix leaves NaN, which the step reports."""
    nw.count[0] = 0
    if use_delay:
        n = kern.ndof
        pos = np.arange(n)
        if nw.order.size:                         # assembled in the envelope's numbering
            pos[nw.order] = np.arange(n)
        s = linearisation.newton_matrix(kern, h[:n] + gamma * u, u, f_known[:kern.n_fibres],
                                        gamma, pos)
    else:
        s = fd_jacobian(kern, u, h, gamma, lam, l_del, ld_del, use_delay, f_known, typical)
    dense = nw.jinv.shape[0] > 0
    if not np.all(np.isfinite(s)):
        if dense:
            nw.jinv[:, :] = np.nan
        else:
            nw.diag[:] = np.nan
    elif dense and use_delay:
        if not envelope.inverse(s, nw.jinv):
            nw.jinv[:, :] = np.nan
    elif dense:
        nw.jinv[:, :] = np.linalg.inv(s)
    else:
        envelope.factor(s, nw.first, nw.ptr, nw.low, nw.diag)


@njit(cache=True, fastmath=REDUCTIONS)
def apply_inverse(nw, r, transpose):
    """``H r`` (or ``H^T r``) with the kept inverse Newton matrix ``H`` of ``nw``."""
    size = r.size
    if nw.jinv.shape[0] > 0:
        x = np.zeros(size)
        for i in range(size):
            row = nw.jinv[i]
            if transpose:
                ri = r[i]
                for k in range(size):
                    x[k] += ri * row[k]
            else:
                x[i] = dot(row, r)
        return x
    x = envelope.solve(nw.order, nw.first, nw.ptr, nw.low, nw.diag, r)   # S is symmetric
    for i in range(nw.count[0]):
        a, b = (nw.upd_b[i], nw.upd_a[i]) if transpose else (nw.upd_a[i], nw.upd_b[i])
        c = dot(b, r)
        for k in range(size):
            x[k] += a[k] * c
    return x


@njit(cache=True)
def broyden_update(nw, du, z, res, dres):
    """"Bad" (second) Broyden rank-one update of the inverse Newton matrix ``H``, in place.

    After a step ``du = -H res_prev`` that changed the residual by ``dres = res -
    res_prev``, with ``z = H res``: makes ``H dres = du`` with the least change of ``H``
    in the Frobenius norm (``H += (du - H dres) dres^T / (dres^T dres)``), so a kept
    matrix follows slow changes of the Jacobian; unlike the "good" update it needs no
    product with ``H^T`` (one solve fewer per iteration). Returns the updated ``H res``.
    Dense: row-wise loops, no (size, size) temporaries; envelope: the correction is stored
    (none once ``upd_a`` is full).
    """
    size = du.size
    denom = dot(dres, dres)
    dense = nw.jinv.shape[0] > 0
    if denom <= 1e-300 or (not dense and nw.count[0] >= nw.upd_a.shape[0]):
        return z
    a = -z / denom                  # (du - H dres) / denom, H dres = z + du (H res_prev = -du)
    if dense:
        for i in range(size):
            row, ai = nw.jinv[i], a[i]
            for k in range(size):
                row[k] += ai * dres[k]
    else:
        nw.upd_a[nw.count[0]] = a
        nw.upd_b[nw.count[0]] = dres
        nw.count[0] += 1
    return z + a * dot(dres, res)


@njit(cache=True)
def bdf_step(kern, y_n, y_nm1, order, dt, lam, l_del, ld_del, use_delay, nw, tol, typical,
             max_iter, counters):
    """One BDF step. Returns ``(y_{n+1}, status)``; the Newton matrix ``nw``
    (:data:`Newton`) is updated in place.

    ``tol`` and ``typical`` (len(u),) are absolute tolerances on the Newton update of the
    unknown ``u`` (``V``, or ``[V, F, F']`` delay-free) and its typical magnitudes;
    ``counters`` (4,) int accumulates [residual evaluations, Jacobian evaluations, Newton
    iterations, failed Newton attempts].
    """
    n, m = kern.ndof, kern.n_fibres
    size = n if use_delay else n + 2 * m
    h = np.empty(y_n.size)
    pred = np.empty(size)
    if order == 2:
        gamma = 2.0 * dt / 3.0
        for i in range(y_n.size):
            h[i] = (4.0 * y_n[i] - y_nm1[i]) / 3.0
        for i in range(size):
            pred[i] = 2.0 * y_n[n + i] - y_nm1[n + i]
        for i in range(n):
            pred[i] = 4.0 * (y_n[i] - y_nm1[i]) / dt - 3.0 * y_nm1[n + i]
    else:
        gamma = dt
        h[:] = y_n
        pred[:] = y_n[n:n + size]
    f_known = np.zeros(2 * m)
    if use_delay:
        # eq. (1)-(2) from the delayed lengths: the filter step is linear and known
        drive = motion.muscle_drive(kern, lam, l_del, ld_del)
        f_new, fd_new = filter_step(h[2 * n:2 * n + m], h[2 * n + m:], gamma, drive, kern.tau)
        f_known[:m] = f_new
        f_known[m:] = fd_new
    # Hairer & Wanner's contraction factor of the last step, relaxed towards 1 (RADAU5's
    # FACCON = max(FACCON, eps)^0.8): it lets the first update of a step stop the iteration
    eta = max(nw.eta[0], 2.2e-16) ** 0.8
    # Attempt 0 keeps the matrix of earlier steps (modified Newton); attempt 1 rebuilds it at
    # the predictor and restarts from there (a stale matrix can lead far astray); attempt 2
    # is a full Newton iteration, rebuilding the matrix at every iterate, for steps where the
    # solution is far from the predictor in a strongly nonlinear region.
    u = pred.copy()
    du = np.zeros(size)
    res_prev = np.zeros(size)
    converged = False
    for attempt in range(3):
        last = 1e300
        for it in range(max_iter * (attempt + 1)):
            if attempt == 2 and it > 0:
                rebuild(kern, nw, u, h, gamma, lam, l_del, ld_del, use_delay, f_known, typical)
                counters[1] += 1
            res = residual(kern, u, h, gamma, lam, l_del, ld_del, use_delay, f_known)
            counters[0] += 1
            counters[2] += 1
            z = apply_inverse(nw, res, False)
            if it > 0 and attempt < 2:
                z = broyden_update(nw, du, z, res, res - res_prev)
            res_prev = res
            err = 0.0
            for i in range(size):
                du[i] = -z[i]
                e = abs(z[i]) / tol[i]
                if e > err or e != e:             # a NaN stays
                    err = e
            if not np.isfinite(err) or (attempt < 2 and err > _MIN_CONTRACTION * last):
                break
            for i in range(size):
                u[i] += du[i]
            # Hairer & Wanner's stopping rule: with the observed contraction rate theta the
            # remaining error is about theta / (1 - theta) times the last update (on the
            # first iteration, with theta of the earlier steps)
            if it > 0:
                theta = err / last
                eta = theta / (1.0 - theta) if theta < 1.0 else 1e300
            if min(eta, 1.0) * err <= 1.0:
                converged = True
                break
            last = err
        if converged:
            break
        counters[3] += 1
        if attempt == 0 or not np.all(np.isfinite(u)):
            u = pred.copy()
        rebuild(kern, nw, u, h, gamma, lam, l_del, ld_del, use_delay, f_known, typical)
        counters[1] += 1
    nw.eta[0] = eta
    y = np.empty_like(y_n)
    for i in range(n):
        y[i] = h[i] + gamma * u[i]
    y[n:n + size] = u
    if use_delay:
        y[2 * n:] = f_known
    for i in range(y.size):
        if not np.isfinite(y[i]):
            return y, NON_FINITE
    return y, OK if converged else NOT_CONVERGED


@njit(cache=True, nogil=True)  # the simulator node integrates in its own thread
def run(kern, y_n, y_nm1, order, dt, lambdas, hist_l, hist_ld, step0, delay_steps, nw, tol,
        typical, max_iter, counters, record_every, out):
    """Integrate ``len(lambdas)`` steps with lambda held on the grid; record every k-th.

    ``lambdas`` (S, n_fibres) is lambda at the end of each step; ``hist_l``/``hist_ld``
    (D + 1, n_fibres) is the ring buffer of past lengths/rates, step k in slot k mod (D + 1);
    ``out`` (S // record_every, len(y)) receives the recorded states. Returns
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
                             use_delay, nw, tol, typical, max_iter, counters)
        if status != OK:
            return y_n, y_nm1, order, s, status
        if use_delay:
            length, rate = kinematics.fibre_kinematics(kern, y[:n], y[n:2 * n])
            hist_l[step % (delay_steps + 1)] = length
            hist_ld[step % (delay_steps + 1)] = rate
        y_nm1 = y_n
        y_n = y
        order = 2
        if (s + 1) % record_every == 0:
            out[(s + 1) // record_every - 1] = y
    return y_n, y_nm1, order, lambdas.shape[0], OK
