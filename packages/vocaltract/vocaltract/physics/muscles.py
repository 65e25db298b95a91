"""The lambda-model muscle (paper Sec. I C, Fig. 2), per macro-fibre.

For each macro-fibre with threshold length ``lambda`` (m), length ``l`` and lengthening rate
``ldot`` (sums over its segments, Sec. I D):

- activation, eq. (1): ``A(t) = [l(t - d) - lambda(t) + mu ldot(t - d)]^+`` (m), with the
  reflex delay ``d`` (s) and velocity sensitivity ``mu`` (s);
- active force, eq. (2): ``M = rho (exp(c A) - 1)`` (N), saturated at ``f_max``;
- graded force development (Sec. I C): a critically damped 2nd-order low pass with time
  constant ``tau``: ``tau^2 F'' + 2 tau F' + F = M``;
- force-velocity (Sec. I C): ``fv(v) = [f1 + f2 atan(f3 + f4 v) + f5 v]^+`` with
  ``v = ldot / l_rest`` (1/s), ~1 when isometric, -> 0 in fast shortening, > 1 lengthening;
- passive stiffness ``K_p`` (N/m) beyond the rest length: ``K_p [l - l_rest]^+``, the
  ``[.]^+`` rounded over ``muscle.passive_rounding_m`` (``config/model.yaml``, where the
  choice is measured): at most ``K_p w ln 2`` from the kinked form, and continuously
  differentiable in ``l``, which the static inversion's Newton steps need.

Total fibre tension ``f = F^+ fv(v) + K_p [l - l_rest]^+ >= 0``: fibres only pull.

In parallel with each fibre the tissue adds a viscous force ``b ldot`` with ``b = eta c rho``
(N s/m; ``muscle.viscosity_time_s`` in ``config/model.yaml``, eta = 35 ms, where the choice is
measured). It is not part of the paper's muscle. Why it is there: linearised at threshold,
eqs. (1)-(2) and the filter answer a length change ``dl`` with ``rho c H(s) dl``,
``H(s) = (1 + mu s) exp(-d s) / (1 + tau s)^2``, whose ``-Im H(iw) / w`` is a negative
damping of up to 34.1 ms x ``rho c`` (3.7-24 Hz, peak at 9.7 Hz), while the force-velocity
damping is proportional to the force and vanishes there; eta >= 34.1 ms makes a fibre at
threshold passive. It is applied by :func:`vocaltract.physics.motion.dynamics` and is not part of
the reported fibre force.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Guard on c*A so that exp() stays finite; rho*exp(50) is far above any f_max.
_MAX_EXPONENT = 50.0
#: Rounding width of the force-velocity factor's clip at zero (dimensionless).
FV_ROUNDING = 0.01


@njit(cache=True)
def activation(l_delayed, ldot_delayed, lam, mu):
    """Eq. (1): ``[l(t-d) - lambda + mu ldot(t-d)]^+`` (m), element-wise over fibres."""
    return np.maximum(l_delayed - lam + mu * ldot_delayed, 0.0)


@njit(cache=True)
def active_force(act, rho, c, f_max):
    """Eq. (2) ``rho (exp(c A) - 1)`` (N) saturated at ``f_max``."""
    return np.minimum(rho * (np.exp(np.minimum(c * act, _MAX_EXPONENT)) - 1.0), f_max)


#: Beyond this |x / width| the rounding term of :func:`softplus` is below half an ulp of the
#: result: ``log1p(exp(-36)) = 2.3e-16 < ulp(36) / 2``, and ``log1p(e) = e`` for smaller ``e``.
_EXACT_Z = 36.0


@njit(cache=True)
def softplus(x, width):
    """``[x]^+`` rounded over ``width`` for one number: ``width log(1 + exp(x / width))``,
    overflow-safe: ``width (max(z, 0) + log1p(exp(-|z|)))``, ``z = x / width``, with one
    transcendental call, or none, where ``|z| > 36`` (the same to within an ulp).

    Differs from ``max(x, 0)`` by at most ``width log 2`` (at x = 0). Used where a kink
    would stall the Newton iteration of the implicit step (force-velocity clip at zero).
    """
    z = x / width
    if z > _EXACT_Z:
        return width * z
    if z < -_EXACT_Z:
        return width * np.exp(z)              # log1p(e) == e for e < 2.3e-16
    return width * (max(z, 0.0) + np.log1p(np.exp(-abs(z))))


@njit(cache=True)
def smooth_plus(x, width):
    """:func:`softplus` element-wise over an array ``x``."""
    out = np.empty_like(x)
    for i in range(x.size):
        out.flat[i] = softplus(x.flat[i], width)
    return out


@njit(cache=True)
def force_velocity(ldot, l_rest, fv):
    """Force-velocity factor (dimensionless), ``fv`` (m, 5) rows ``f1..f5`` per fibre.

    The clip at zero (fast shortening cannot push) is rounded over ``FV_ROUNDING``.
    """
    v = ldot / l_rest
    return smooth_plus(fv[:, 0] + fv[:, 1] * np.arctan(fv[:, 2] + fv[:, 3] * v)
                       + fv[:, 4] * v, FV_ROUNDING)


@njit(cache=True)
def passive_force(l, l_rest, k_p, width):
    """Passive tension ``K_p [l - l_rest]^+`` (N), the ``[.]^+`` rounded over ``width`` (m)."""
    return k_p * smooth_plus(l - l_rest, width)


@njit(cache=True)
def passive_stiffness(l, l_rest, k_p, width):
    """``d passive_force / dl`` (N/m): ``K_p`` times the logistic of ``(l - l_rest) / width``."""
    return k_p / (1.0 + np.exp(-(l - l_rest) / width))


@njit(cache=True)
def fibre_tension(force_state, l, ldot, l_rest, fv, k_p, width):
    """Total tension (N): filtered active force times fv (:func:`force_velocity`), plus the
    passive tension (:func:`passive_force`, rounded over ``width`` m); one pass, no
    temporaries (the same arithmetic as those functions, element by element)."""
    out = np.empty(l.size)
    for i in range(l.size):
        v = ldot[i] / l_rest[i]
        factor = softplus(fv[i, 0] + fv[i, 1] * np.arctan(fv[i, 2] + fv[i, 3] * v)
                          + fv[i, 4] * v, FV_ROUNDING)
        out[i] = (np.maximum(force_state[i], 0.0) * factor
                  + k_p[i] * softplus(l[i] - l_rest[i], width))
    return out


@njit(cache=True)
def force_filter_rhs(force_state, force_rate, drive, tau):
    """Critically damped 2nd-order filter: returns ``F''`` (N/s^2) for input ``M`` (N)."""
    return (drive - force_state - 2.0 * tau * force_rate) / (tau * tau)
