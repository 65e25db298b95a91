"""The observed contour as a smooth curve ``C(s)`` of its arc length (paper Sec. II A: the
upper-surface nodes of the tongue mesh lie on the observed contour): the contour polyline
with its corners rounded (:class:`ContourCurve`), C1 and within a small fraction of a
millimetre of the polyline that the success criterion measures, so that the frame program
(:mod:`vocaltract.inversion.fit_nlp`) has continuous first derivatives in the nodes' arc
positions.
"""

from __future__ import annotations

import numpy as np
from numba import njit


class ContourCurve:
    """The observed contour polyline (P, 2) m with every interior corner replaced by a
    quadratic Bezier arc tangent to both segments, as a C1 curve ``C(s)`` of the polyline's
    arc length ``s`` (m).

    At vertex ``i`` the arc runs from the point at distance ``r_i`` before the vertex to the
    point at ``r_i`` after it, with the vertex as control point; ``r_i`` is ``radius`` or
    0.4 of the shorter adjacent segment, whichever is smaller. Along the arc the parameter
    maps linearly to the Bezier parameter, so ``|C'(s)| = 1`` at both ends of the arc (a
    C1 junction) and ``cos(theta/2)`` at its middle for a corner turning by ``theta``.
    Elsewhere ``C`` is the polyline itself. The arc passes ``0.5 r sin(theta / 2)`` from the
    vertex and at most ``0.25 r sin(theta)`` from the polyline.
    """

    def __init__(self, points: np.ndarray, radius: float):
        p = np.asarray(points, float)
        d = np.diff(p, axis=0)
        seg = np.linalg.norm(d, axis=1)
        self.points, self.unit = p, d / seg[:, None]
        self.sigma = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.sigma[-1])
        self.r = np.minimum(radius, 0.4 * np.minimum(seg[:-1], seg[1:]))   # (P - 2,)
        # breakpoints: [..., sigma_i - r_i, sigma_i + r_i, ...] of the interior vertices
        self.lo = self.sigma[1:-1] - self.r
        self.hi = self.sigma[1:-1] + self.r

    def evaluate(self, s, order: int = 0) -> np.ndarray:
        """``C(s)`` (order 0), ``C'(s)`` (1) or ``C''(s)`` (2) for ``s`` (n,): (n, 2)."""
        return _curve(self.points, self.unit, self.sigma, self.r, self.lo, self.hi,
                      np.asarray(s, float), order)


@njit(cache=True)
def _curve(points, unit, sigma, r, lo, hi, s, order):
    """:meth:`ContourCurve.evaluate` on the curve's arrays (n, 2)."""
    n = s.size
    out = np.zeros((n, 2))
    length = sigma[-1]
    nseg = unit.shape[0]
    for i in range(n):
        si = min(max(s[i], 0.0), length)
        j = np.searchsorted(lo, si, side="right") - 1          # last corner starting <= s
        if j >= 0 and si < hi[j]:
            rr = r[j]
            t = (si - lo[j]) / (2.0 * rr)
            dt = 1.0 / (2.0 * rr)
            for c in range(2):
                v = points[j + 1, c]
                a = v - rr * unit[j, c]
                b = v + rr * unit[j + 1, c]
                if order == 0:
                    out[i, c] = (1 - t) ** 2 * a + 2 * t * (1 - t) * v + t ** 2 * b
                elif order == 1:
                    out[i, c] = 2.0 * ((1 - t) * (v - a) + t * (b - v)) * dt
                else:
                    out[i, c] = 2.0 * (a - 2.0 * v + b) * dt * dt
        else:
            k = min(max(np.searchsorted(sigma, si, side="right") - 1, 0), nseg - 1)
            for c in range(2):
                if order == 0:
                    out[i, c] = points[k, c] + (si - sigma[k]) * unit[k, c]
                elif order == 1:
                    out[i, c] = unit[k, c]
    return out
