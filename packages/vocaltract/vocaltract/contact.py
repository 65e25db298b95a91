"""Tongue-palate contact (paper Sec. I A): elastic, along the wall normal, frictionless.

The palate/pharynx wall is a polyline with unit segment normals pointing into the vocal
tract (towards the tongue). For a node ``p`` let ``c`` be the closest point of the wall and
``s`` the signed distance (m): ``|p - c|``, negative when ``p`` lies on the far side of the
wall (judged with the closest segment's normal, or at an inner vertex with the normalised
mean of its two segments' normals). A penetration ``delta = -s > 0`` is answered by the
penalty force ``phi(delta) grad s`` (N) with ``grad s = (p - c) / s``: along the wall
normal, so the tangential (friction) force is exactly zero. ``phi`` is linear,
``k (delta - w/2)``, beyond a rounding depth ``w`` and ``k delta^2 / (2 w)`` below it, so
the force is continuously differentiable (a kink at first contact makes Newton's method
cycle); its potential is ``k delta^3 / (6 w)``, resp. ``k (delta^2/2 - w delta/2 + w^2/6)``.
Nodes whose closest point is an end of the polyline (below the pharynx or in front of the
incisor, where the traced wall ends) and nodes deeper than ``cutoff`` are not in contact.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def closest_point(p, seg_a, seg_b, seg_n):
    """Closest wall point ``c`` (2,) to ``p`` and the signed distance (m, < 0 = penetrated).

    Returns ``(c, signed, inside)``; ``inside`` is False when ``c`` is an end of the wall.
    """
    best = 1e300
    best_k = 0
    best_t = 0.0
    for k in range(seg_a.shape[0]):
        d0 = seg_b[k, 0] - seg_a[k, 0]
        d1 = seg_b[k, 1] - seg_a[k, 1]
        t = ((p[0] - seg_a[k, 0]) * d0 + (p[1] - seg_a[k, 1]) * d1) / (d0 * d0 + d1 * d1)
        t = min(max(t, 0.0), 1.0)
        dx = p[0] - seg_a[k, 0] - t * d0
        dy = p[1] - seg_a[k, 1] - t * d1
        dist2 = dx * dx + dy * dy
        if dist2 < best:
            best = dist2
            best_k = k
            best_t = t
    last = seg_a.shape[0] - 1
    c = seg_a[best_k] + best_t * (seg_b[best_k] - seg_a[best_k])
    inside = not ((best_k == 0 and best_t <= 0.0) or (best_k == last and best_t >= 1.0))
    if best_t <= 0.0 and best_k > 0:
        normal = seg_n[best_k - 1] + seg_n[best_k]
    elif best_t >= 1.0 and best_k < last:
        normal = seg_n[best_k] + seg_n[best_k + 1]
    else:
        normal = seg_n[best_k].copy()
    side = (p[0] - c[0]) * normal[0] + (p[1] - c[1]) * normal[1]
    dist = np.sqrt(best)
    return c, dist if side >= 0.0 else -dist, inside


@njit(cache=True)
def penalty(delta, stiffness, width):
    """Force magnitude (N) and potential (J) of a penetration ``delta`` (m, > 0)."""
    if delta < width:
        return stiffness * delta * delta / (2.0 * width), stiffness * delta ** 3 / (6.0 * width)
    return (stiffness * (delta - 0.5 * width),
            stiffness * (0.5 * delta * delta - 0.5 * width * delta + width * width / 6.0))


@njit(cache=True)
def contact_forces(x, seg_a, seg_b, seg_n, stiffness, width, cutoff, out):
    """Penalty forces (N) on nodes ``x`` (N, 2) into ``out`` (N, 2); returns the energy (J)."""
    energy = 0.0
    for i in range(x.shape[0]):
        out[i, 0] = 0.0
        out[i, 1] = 0.0
        c, s, inside = closest_point(x[i], seg_a, seg_b, seg_n)
        if inside and s < 0.0 and s > -cutoff:
            force, pot = penalty(-s, stiffness, width)
            out[i, 0] = force * (x[i, 0] - c[0]) / s
            out[i, 1] = force * (x[i, 1] - c[1]) / s
            energy += pot
    return energy
