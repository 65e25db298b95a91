"""The full-space nonlinear program of one frame's static inversion (paper Sec. II A), its
exact first and second derivatives, and its solution by a standard NLP solver (IPOPT through
casadi).

Variables (scaled so that every entry is of order one), ``x = [Q / u_Q, a / f_max, s / mm]``:

- ``Q`` (ndof,): the configuration (m, rad; ``u_Q`` = 1 mm for lengths, 10 mrad for angles);
  observed bony DOF have equal lower and upper bounds, unobserved ones the plausible ranges;
- ``a`` (36,): the static active fibre forces (N), bounded to ``[0, f_max]``;
- ``s`` (8,): the positions (m, arc length along the contour polyline) of the upper-surface
  nodes on the observed contour curve ``C(s)`` (:class:`ContourCurve`: the contour polyline
  with its corners rounded, so that it is smooth and within a small fraction of a
  millimetre of the polyline that the success criterion measures), bounded to the windows
  of ``config/fit.yaml``.

Constraints ``g``:

- ``F(Q, a) * row_scale = 0`` (ndof rows, N; rotation rows N m divided by a 20 mm arm): the
  static equilibrium of eq. (A7) at rest, ``F = G(Q) + J^T f_c(Q) - J_l(Q)^T (fv(0) a +
  K_p [l(Q) - l_rest]^+)``, evaluated by the simulator's own compiled forces
  (:func:`vocaltract.inversion.fit._equilibrium`: the model's equations are written once);
- ``(X_k(Q) - C(s_k)) / mm`` (2 per upper node): each upper node on the contour curve. In the
  *exact* mode these rows are equalities; in the *nearest* mode they are free and their
  squares are the cost (below);
- ``s_{k+1} - s_k >= gap`` (7 rows, mm): the nodes in order along the contour;
- ``|p_b - p_a|^2 / mm^2 >= L_min^2 / mm^2`` for every fibre segment with a free tongue
  node at an end (``contour.min_segment_length_m``): a fibre at a fixed force pulls a free
  node straight onto its neighbour point, where the fibre's direction, and so ``F``, is
  singular; the linear tongue FE does not stop it (see ``config/fit.yaml``).

Cost ``f(x; p) = p_0 * cost / unit + p_1 * sum_k |X_k - C(s_k)|^2 / mm^2`` with the
parameter ``p = (1, 0)`` (exact mode: eq. (3) or the force cost, see
:mod:`vocaltract.inversion.fit`)
or ``(w, 1)`` (nearest mode: the upper nodes' squared distance to the contour, with the
muscle cost at a small weight ``w`` so that the forces are unique).

First derivatives: ``dF/dQ`` of :func:`vocaltract.inversion.fit._equilibrium_and_jacobian`
(analytic on
the tongue nodes' columns, forward differences on the bones' and in the palate contact);
``dF/da = -J_l^T fv(0)`` (analytic, linear in ``a``); the contour rows ``[I, -C'(s)]``.

Second derivatives (the Hessian of the Lagrangian ``L = f + lambda^T g``): the cost's and the
contour rows' are analytic (cocontraction cost: diagonal in ``a``; force cost: Gauss-Newton
part ``2 r'^T r'`` plus ``2 sum_i r_i K_p,i / w_i * d2 l_i / dQ2`` for stretched fibres;
contour rows: ``-lambda . C''(s)``). The equilibrium rows' term ``sum_i mu_i d2 F_i`` comes from
one
directional difference: the static forces are conservative, ``F = -dE/dQ`` for the total
potential energy ``E(Q, a)`` (elastic, gravity, contact penalty, fibre tensions ``fv(0) a_i
l_i`` and the passive ``K_p`` energy), so the third derivatives of ``E`` are symmetric and

    sum_i mu_i d2 F_i / dQ_j dQ_k = d/dt (dF_j / dQ_k)(Q + t mu)|_{t=0},
    sum_i mu_i d2 F_i / dQ_j da_m = -fv(0)_m d/dt (dl_m / dQ_j)(Q + t mu)|_{t=0},

i.e. the derivative of ``dF/dQ`` (resp. ``J_l``) along the multipliers ``mu`` themselves,
taken by one forward difference of ``equilibrium.hessian_step_m`` (``config/fit.yaml``)
along ``mu / max|mu|``. The two blocks are symmetrised. A test compares this Hessian with
central differences of the Lagrangian's gradient.

The solver sees sparse derivatives: the structural pattern of ``dF/dQ`` (the tongue FE's
couplings, each fibre's DOF among themselves, the bones' rows and columns dense), of ``J_l``
and of the contour rows; the Hessian on the same pattern.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time

import numpy as np
from numba import njit
from vocaltract.physics import bones, kinematics
from vocaltract.physics.model import BONE_DOFS
from vocaltract.physics.muscles import passive_force, passive_stiffness

#: Scales of the variables and equilibrium rows: mm, 10 mrad, the arm (m) of a torque row.
MM = 1e-3
ANGLE_UNIT = 1e-2
TORQUE_ARM_M = 0.02
#: Exact and nearest modes: the cost parameter ``p`` is ``(1, 0)`` or ``(w, 1)``.
EXACT, NEAREST = "exact", "nearest"


def _point_dofs(kern, bodies, nodes, offsets) -> list[np.ndarray]:
    """The DOF each body point moves with (list of index arrays)."""
    q = np.zeros(kern.ndof)
    _, _, _, _, dofs, nd = bones.points_state(kern, bodies, nodes, offsets, q, q)
    return [dofs[i, :nd[i]] for i in range(bodies.size)]


def structure(kern) -> tuple[np.ndarray, np.ndarray]:
    """Structural patterns of ``dF/dQ`` (ndof, ndof), symmetric, and of ``J_l`` (36, ndof).

    ``dF/dQ``: every pair of DOF of two nodes coupled by the tongue FE (through their
    attachment for attached nodes), every pair of DOF that one fibre moves with (its tension
    and geometric stiffness), and the bones' rows and columns in full (their point Jacobians
    rotate; the jaw's weight). ``J_l``: the DOF of each fibre's points.
    """
    n = kern.ndof
    node = _point_dofs(kern, kern.node_pt_body, kern.node_pts, kern.node_r)
    k = np.zeros((n, n), bool)
    for r in range(2 * kern.n_nodes):
        for e in range(kern.fe_ptr[r], kern.fe_ptr[r + 1]):
            k[np.ix_(node[r // 2], node[kern.fe_col[e] // 2])] = True
    pts = _point_dofs(kern, kern.pt_body, kern.pt_node, kern.pt_r)
    jl = np.zeros((kern.n_fibres, n), bool)
    for f in range(kern.n_fibres):
        for p in range(kern.fib_ptr[f], kern.fib_ptr[f + 1]):
            jl[f, pts[p]] = True
        d = np.flatnonzero(jl[f])
        k[np.ix_(d, d)] = True
    k[:, kern.ij:] = True
    k[kern.ij:, :] = True
    return k | k.T, jl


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


@njit(cache=True)
def _segment_terms(pos, pjac, seg_a, seg_b, loc_pt, loc_c, loc_w):
    """``p_b - p_a`` (n_seg, 2) in mm and ``J_b - J_a`` per scaled local DOF (n_seg, 2, 6)
    of the guarded segments."""
    n = seg_a.size
    dv = np.empty((n, 2))
    loc = np.zeros((n, 2, 6))
    for j in range(n):
        for c in range(2):
            dv[j, c] = (pos[seg_b[j], c] - pos[seg_a[j], c]) / MM
            for u in range(6):
                loc[j, c, u] = pjac[loc_pt[j, u], c, loc_c[j, u]] * loc_w[j, u]
    return dv, loc


@njit(cache=True)
def _jacobian_values(K, jl, eq_scale, fa_scale, dc, sp_rows, sp_cols, jac0, loc, dv,
                     loc_dof, seg_row0, flat):
    """The nonzeros (``flat`` order) of ``dg/dx`` from ``dF/dQ`` (nq, nq), ``J_l``
    (na, nq), the curve's tangents ``dc`` (ns, 2) and the segments' terms."""
    jac = jac0.copy()
    nq, na = K.shape[0], jl.shape[0]
    for i in range(nq):
        for j in range(nq):
            jac[i, j] = K[i, j] * eq_scale[i, j]
        for m in range(na):
            jac[i, nq + m] = jl[m, i] * fa_scale[i, m]
    dcf = dc.ravel()
    for t in range(sp_rows.size):
        jac[sp_rows[t], sp_cols[t]] = -dcf[t]
    for j in range(dv.shape[0]):
        for u in range(6):
            jac[seg_row0 + j, loc_dof[j, u]] += 2.0 * (dv[j, 0] * loc[j, 0, u]
                                                       + dv[j, 1] * loc[j, 1, u])
    jf = jac.ravel()
    out = np.empty(flat.size)
    for t in range(flat.size):
        out[t] = jf[flat[t]]
    return out


@njit(cache=True)
def _hessian_equilibrium(h, K, Kt, t, jl, jlt, qu, fv_fmax):
    """The equilibrium rows' Hessian blocks into ``h`` (per scaled variable):
    ``sym(dF/dQ(Q + t mu) - dF/dQ(Q)) / t`` and ``-fv(0) f_max (J_l(Q + t mu) - J_l) / t``."""
    nq, na = K.shape[0], jl.shape[0]
    for i in range(nq):
        for j in range(i, nq):
            v = 0.5 * ((Kt[i, j] - K[i, j]) + (Kt[j, i] - K[j, i])) / t * qu[i] * qu[j]
            h[i, j] = v
            h[j, i] = v
    for m in range(na):
        for j in range(nq):
            v = -fv_fmax[m] * (jlt[m, j] - jl[m, j]) / t * qu[j]
            h[nq + m, j] = v
            h[j, nq + m] = v


@njit(cache=True)
def _hessian_segments(h, ls, loc, dv, loc_dof, end_body, seg_a, seg_b, pos, condyle, ddc,
                      centre, ij, ih, qu, jaw_code, hyoid_code):
    """The segment rows' Hessian into ``h``: ``2 lam ((J_b - J_a)^T (J_b - J_a) + (p_b -
    p_a) . d2(p_b - p_a))`` with the bone points' second derivatives (jaw d2p/dx0^2 =
    t_s'' n_occ, d2p/dalpha^2 = -(p - condyle); hyoid d2p/dangle^2 = -(p - centre))."""
    for j in range(ls.size):
        w = 2.0 * ls[j]
        if w == 0.0:
            continue
        for u in range(6):
            for v in range(6):
                h[loc_dof[j, u], loc_dof[j, v]] += w * (loc[j, 0, u] * loc[j, 0, v]
                                                        + loc[j, 1, u] * loc[j, 1, v])
        for end, sign in ((seg_a[j], -1.0), (seg_b[j], 1.0)):
            ws = w * sign / MM              # rows |dp|^2 / mm^2 with dv = dp / mm (mm)
            if end_body[end] == jaw_code:
                h[ij, ij] += ws * (dv[j, 0] * ddc[0] + dv[j, 1] * ddc[1]) * qu[ij] ** 2
                h[ij + 1, ij + 1] -= ws * (dv[j, 0] * (pos[end, 0] - condyle[0])
                                           + dv[j, 1] * (pos[end, 1] - condyle[1])) \
                    * qu[ij + 1] ** 2
            elif end_body[end] == hyoid_code:
                h[ih + 2, ih + 2] -= ws * (dv[j, 0] * (pos[end, 0] - centre[0])
                                           + dv[j, 1] * (pos[end, 1] - centre[1])) \
                    * qu[ih + 2] ** 2


class Sparse:
    """A sparsity pattern in compressed-column order: ``rows``/``cols`` of its nonzeros and
    ``flat``, their indices in the row-major dense matrix."""

    def __init__(self, pattern: np.ndarray):
        self.shape = pattern.shape
        cols, rows = np.nonzero(pattern.T)              # column-major order, as casadi
        self.rows, self.cols = rows, cols
        self.flat = rows * pattern.shape[1] + cols

    def casadi(self):
        import casadi
        ptr = np.searchsorted(self.cols, np.arange(self.shape[1] + 1))
        return casadi.Sparsity(self.shape[0], self.shape[1], ptr.tolist(), self.rows.tolist())


class FrameNLP:
    """The program of the module docstring for one fitter; :meth:`set_frame` loads a
    frame's contour and cost.

    Parameters
    ----------
    fitter : vocaltract.inversion.fit.Fitter
        Supplies the model, the fibres' ``fv(0)`` and force-cost weights, the difference
        steps, the plausible bone ranges and the optimiser units of the costs.
    """

    def __init__(self, fitter):
        self.fitter = fitter
        k = self.k = fitter.model.kernel
        self.nq, self.na, self.ns = k.ndof, k.n_fibres, fitter.upper.size
        self.nx = self.nq + self.na + self.ns
        self.n_eq, self.n_sp, self.n_ord = self.nq, 2 * self.ns, self.ns - 1
        # fibre segments with a free tongue node at an end: point indices (a, b)
        free = (k.pt_body == 0) & (k.node_body[np.maximum(k.pt_node, 0)] == 0) & \
            (k.pt_node >= 0)
        segs = [(i, i + 1) for f in range(k.n_fibres)
                for i in range(k.fib_ptr[f], k.fib_ptr[f + 1] - 1) if free[i] or free[i + 1]]
        self.seg_a, self.seg_b = (np.array(v, np.int64) for v in zip(*segs))
        self.n_seg = len(segs)
        self.ng = self.n_eq + self.n_sp + self.n_ord + self.n_seg
        self.sq = slice(0, self.nq)
        self.sa = slice(self.nq, self.nq + self.na)
        self.ss = slice(self.nq + self.na, self.nx)
        self.r_sp = slice(self.n_eq, self.n_eq + self.n_sp)
        self.r_ord = slice(self.n_eq + self.n_sp, self.n_eq + self.n_sp + self.n_ord)
        self.r_seg = slice(self.r_ord.stop, self.ng)
        angle = np.isin(np.arange(k.ndof), fitter.angle_dofs)
        self.q_unit = np.where(angle, ANGLE_UNIT, MM)
        self.row_scale = np.where(angle, 1.0 / TORQUE_ARM_M, 1.0)
        self.unit = np.concatenate([self.q_unit, k.f_max, np.full(self.ns, MM)])
        self.up = np.array([[k.node_dof[i], k.node_dof[i] + 1] for i in fitter.upper]).ravel()
        self.hessian_step = float(fitter.params["equilibrium"]["hessian_step_m"])
        self.corner_radius = float(fitter.params["contour"]["corner_radius_m"])
        kpat, lpat = structure(k)
        jac = np.zeros((self.ng, self.nx), bool)
        jac[self.sq, self.sq] = kpat
        jac[self.sq, self.sa] = lpat.T
        node_col = self.nq + self.na + np.repeat(np.arange(self.ns), 2)
        self.sp_rows = self.n_eq + np.arange(self.n_sp)
        jac[self.sp_rows, self.up] = True
        jac[self.sp_rows, node_col] = True
        self.sp_node_col = node_col
        o = np.arange(self.n_ord)
        jac[self.r_ord.start + o, self.ss.start + o] = True
        jac[self.r_ord.start + o, self.ss.start + o + 1] = True
        # the segments' local DOF: up to 3 per end; point, component, weight (sign and
        # scale, 0 for unused columns) and DOF of each local column
        pts = _point_dofs(k, k.pt_body, k.pt_node, k.pt_r)
        self._loc_pt = np.zeros((self.n_seg, 6), np.int64)
        self._loc_c = np.zeros((self.n_seg, 6), np.int64)
        self._loc_w = np.zeros((self.n_seg, 6))
        self._loc_dof = np.zeros((self.n_seg, 6), np.int64)
        for j, (pa, pb) in enumerate(zip(self.seg_a, self.seg_b)):
            for side, (pt, sign) in enumerate(((pa, -1.0), (pb, 1.0))):
                for c, dof in enumerate(pts[pt]):
                    col = 3 * side + c
                    self._loc_pt[j, col], self._loc_c[j, col] = pt, c
                    self._loc_dof[j, col] = dof
                    self._loc_w[j, col] = sign * self.q_unit[dof] / MM
                    jac[self.r_seg.start + j, dof] = True
        self.jac_sparse = Sparse(jac)
        # the body each fibre point moves with (an attached tongue node: its bone's)
        body = k.pt_body.copy()
        tongue = (body == bones.TONGUE) & (k.pt_node >= 0)
        body[tongue] = k.node_body[k.pt_node[tongue]]
        self._end_body = body
        hes = np.zeros((self.nx, self.nx), bool)
        hes[self.sq, self.sq] = kpat
        hes[self.sa, self.sq] = lpat
        hes[self.sq, self.sa] = lpat.T
        hes[self.sa, self.sa] = np.eye(self.na, dtype=bool)
        hes[self.ss, self.ss] = np.eye(self.ns, dtype=bool)
        hes[self.up, node_col] = hes[node_col, self.up] = True       # nearest mode
        self.hess_sparse = Sparse(np.triu(hes))
        # constant parts of the Jacobian (row-major dense template)
        self._jac0 = np.zeros((self.ng, self.nx))
        self._jac0[self.sp_rows, self.up] = self.q_unit[self.up] / MM
        self._jac0[self.r_ord.start + o, self.ss.start + o] = -1.0
        self._jac0[self.r_ord.start + o, self.ss.start + o + 1] = 1.0
        self._eq_scale = self.row_scale[:, None] * self.q_unit[None, :]
        self._fa_scale = -(fitter.fv0 * k.f_max)[None, :] * self.row_scale[:, None]
        self._fv_fmax = fitter.fv0 * k.f_max
        self.cost_name = fitter.cost
        self._cache = None

    # ------------------------------------------------------------------ frame
    def set_frame(self, contour: np.ndarray, cost: str) -> None:
        """Load the observed contour (P, 2) m and the cost name for the next solve."""
        curve = ContourCurve(contour, self.corner_radius)
        self.curve = curve
        self.contour, self.sigma, self.length = curve.points, curve.sigma, curve.length
        self.cost_name = cost
        self._cost_unit = float(self.fitter.cost_unit[cost])
        self._cache = None

    def pack(self, q: np.ndarray, a: np.ndarray, s: np.ndarray) -> np.ndarray:
        return np.concatenate([q, a, s]) / self.unit

    def unpack(self, x: np.ndarray):
        """``Q`` (ndof,) m/rad, ``a`` (36,) N and ``s`` (8,) m of the scaled ``x``."""
        v = x * self.unit
        return v[self.sq], v[self.sa], v[self.ss]

    # ------------------------------------------------------------------ evaluations
    def _at(self, x: np.ndarray) -> dict:
        """The evaluations at ``x`` so far (one point is cached: the solver asks for the
        values, the Jacobian and the Hessian at the same point)."""
        key = x.tobytes()
        if self._cache is None or self._cache[0] != key:
            q, a, s = self.unpack(np.array(x))
            self._cache = (key, {"q": q, "a": a, "s": s})
        return self._cache[1]

    def _forces(self, d: dict) -> dict:
        if "F" not in d:
            from vocaltract.inversion.fit import _equilibrium
            d["F"] = _equilibrium(self.k, d["q"], d["a"])
        return d

    def _jacobians(self, d: dict) -> dict:
        if "K" not in d:
            d["F"], d["K"] = _jacobian(self.k, d["q"], d["a"], self.fitter.fd_steps)
            d["jl"] = kinematics.fibre_jacobian(self.k, d["q"])
        return d

    def _lengths(self, d: dict) -> np.ndarray:
        if "l" not in d:
            d["l"], _ = kinematics.fibre_kinematics(self.k, d["q"], np.zeros(self.nq))
        return d["l"]

    def _points(self, d: dict):
        """Fibre points' positions (P, 2), Jacobians (P, 2, 3) and DOF (P, 3), (P,)."""
        if "p" not in d:
            pos, _, _, jac, dofs, nd = kinematics.fibre_points(self.k, d["q"], np.zeros(self.nq))
            d["p"] = (pos, jac, dofs, nd)
        return d["p"]

    def _segments(self, d: dict) -> np.ndarray:
        """Squared lengths of the guarded fibre segments / mm^2 (n_seg,)."""
        dv = self._segment_local(d)[1]
        return (dv * dv).sum(1)

    def _segment_local(self, d: dict):
        """``J_b - J_a`` of the guarded segments on their local DOF (n_seg, 2, 6), per
        scaled DOF (zero in unused columns), and ``p_b - p_a`` (n_seg, 2) in mm."""
        if "seg" not in d:
            pos, jac = self._points(d)[:2]
            dv, loc = _segment_terms(pos, jac, self.seg_a, self.seg_b, self._loc_pt,
                                     self._loc_c, self._loc_w)
            d["seg"] = (loc, dv)
        return d["seg"]

    def _node_residual(self, d: dict) -> np.ndarray:
        """``(X_k - C(s_k)) / mm`` (16,)."""
        return (d["q"][self.up] - self.curve.evaluate(d["s"]).ravel()) / MM

    def constraints(self, x: np.ndarray) -> np.ndarray:
        """``g(x)`` (ng,)."""
        d = self._forces(self._at(x))
        return np.concatenate([d["F"] * self.row_scale, self._node_residual(d),
                               np.diff(x[self.ss]), self._segments(d)])

    def constraint_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``g(x)`` and the nonzeros of ``dg/dx`` (in :attr:`jac_sparse` order)."""
        d = self._jacobians(self._at(x))
        loc, dv = self._segment_local(d)
        values = _jacobian_values(d["K"], d["jl"], self._eq_scale, self._fa_scale,
                                  self.curve.evaluate(d["s"], 1), self.sp_rows,
                                  self.sp_node_col, self._jac0, loc, dv, self._loc_dof,
                                  self.r_seg.start, self.jac_sparse.flat)
        return self.constraints(x), values

    def _cost_residuals(self, d: dict):
        """Residuals ``r`` (36,) whose squared sum is the cost in optimiser units, their
        derivative in ``a`` (diagonal, per scaled variable) and, for the force cost, the
        factor ``dr/dl`` (36,) of the stretched fibres (else None)."""
        k, f = self.k, self.fitter
        a = d["a"]
        unit = np.sqrt(self._cost_unit)
        if self.cost_name == "cocontraction":
            r = np.log1p(a / k.rho) / k.c / unit
            return r, k.f_max / (k.c * (k.rho + a)) / unit, None
        w = f.force_weight * unit
        length = self._lengths(d)
        r = (f.fv0 * a + passive_force(length, k.l_rest, k.k_p, k.passive_width)) / w
        dl = passive_stiffness(length, k.l_rest, k.k_p, k.passive_width) / w
        return r, f.fv0 * k.f_max / w, (dl if np.any(dl) else None)

    def objective_terms(self, x: np.ndarray) -> np.ndarray:
        """The muscle cost (optimiser unit) and the nodes' squared distance (mm^2): ``f``
        is their combination with ``p``."""
        d = self._at(x)
        r = self._cost_residuals(d)[0]
        e = self._node_residual(d)
        return np.array([float(r @ r), float(e @ e)])

    def objective(self, x: np.ndarray, p: np.ndarray) -> float:
        d = self._at(x)
        r = self._cost_residuals(d)[0]
        out = p[0] * float(r @ r)
        if p[1] != 0.0:
            e = self._node_residual(d)
            out += p[1] * float(e @ e)
        return out

    def gradient(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        d = self._at(x)
        r, dr_a, dr_l = self._cost_residuals(d)
        g = np.zeros(self.nx)
        g[self.sa] = 2.0 * p[0] * r * dr_a
        if dr_l is not None:
            g[self.sq] += 2.0 * p[0] * ((r * dr_l) @ self._jacobians(d)["jl"]) * self.q_unit
        if p[1] != 0.0:
            e = self._node_residual(d)
            g[self.up] += 2.0 * p[1] * e * self.q_unit[self.up] / MM
            g[self.ss] -= 2.0 * p[1] * (e.reshape(-1, 2) * self.curve.evaluate(d["s"], 1)).sum(1)
        return g

    def hessian(self, x: np.ndarray, p: np.ndarray, lam_f: float,
                lam_g: np.ndarray) -> np.ndarray:
        """Nonzeros of the upper triangle of ``d2 (lam_f f + lam_g^T g) / dx2`` (in
        :attr:`hess_sparse` order); see the module docstring."""
        k, fit = self.k, self.fitter
        d = self._jacobians(self._at(x))
        q, a, s = d["q"], d["a"], d["s"]
        qu = self.q_unit
        quq = qu[:, None] * qu[None, :]
        h = np.zeros((self.nx, self.nx))           # symmetric, per scaled variable
        # equilibrium rows: derivatives of dF/dQ and J_l along the multipliers
        mu = lam_g[:self.n_eq] * self.row_scale
        big = float(np.max(np.abs(mu)))
        if big > 0.0:
            t = self.hessian_step / big
            _, kq = _jacobian(k, q + t * mu, a, fit.fd_steps)
            _hessian_equilibrium(h, d["K"], kq, t, d["jl"],
                                 kinematics.fibre_jacobian(k, q + t * mu), qu, self._fv_fmax)
        # cost (per scaled variable)
        c = p[0] * lam_f
        if c != 0.0:
            r, dr_a, dr_l = self._cost_residuals(d)
            if self.cost_name == "cocontraction":
                d2 = -k.f_max ** 2 / (k.c * (k.rho + a) ** 2) / np.sqrt(self._cost_unit)
                h[self.sa, self.sa] += np.diag(2.0 * c * (dr_a ** 2 + r * d2))
            else:
                h[self.sa, self.sa] += np.diag(2.0 * c * dr_a ** 2)
                if dr_l is not None:
                    # Gauss-Newton 2 r'^T r' through l(Q), and 2 sum_i r_i dr_i/dl d2 l_i/dQ2
                    # = -(dF/dQ at the forces a + 2 r dr/dl / fv(0), minus dF/dQ at a): dF/dQ
                    # is linear in the forces
                    jr = d["jl"] * qu[None, :] * dr_l[:, None]
                    h[self.sq, self.sq] += 2.0 * c * (jr.T @ jr)
                    cross = 2.0 * c * dr_a[:, None] * jr
                    h[self.sa, self.sq] += cross
                    h[self.sq, self.sa] += cross.T
                    _, kx = _jacobian(k, q, a + 2.0 * c * r * dr_l / fit.fv0, fit.fd_steps)
                    dk = d["K"] - kx
                    h[self.sq, self.sq] += 0.5 * (dk + dk.T) * quq
        # segment rows: 2 lam ((J_b - J_a)^T (J_b - J_a) + (p_b - p_a) . d2(p_b - p_a)); the
        # second derivatives of a bone point's position: jaw d2p/dx0^2 = t_s'' n_occ (the
        # condyle path), d2p/dalpha^2 = -(p - condyle), hyoid d2p/dangle^2 = -(p - centre)
        ls = lam_g[self.r_seg]
        if np.any(ls):
            loc, dv = self._segment_local(d)
            x0 = q[k.ij]
            t_s = k.a1 * x0 ** 3 + k.a2 * x0 ** 2
            condyle = k.c0 + x0 * k.e_occ + t_s * k.n_occ
            ddc = (6.0 * k.a1 * x0 + 2.0 * k.a2) * k.n_occ
            _hessian_segments(h, ls, loc, dv, self._loc_dof, self._end_body, self.seg_a,
                              self.seg_b, self._points(d)[0], condyle, ddc,
                              q[k.ih:k.ih + 2].copy(), k.ij, k.ih, qu, bones.JAW, bones.HYOID)
        # contour rows (exact mode: their multipliers; nearest mode: their squares)
        d2c = self.curve.evaluate(s, 2) * MM
        ls = lam_g[self.r_sp].reshape(-1, 2)
        diag_s = -(ls * d2c).sum(1)
        if p[1] != 0.0:
            w = 2.0 * lam_f * p[1]
            e = self._node_residual(d).reshape(-1, 2)
            dc = self.curve.evaluate(s, 1)
            qi, si = self.up, self.sp_node_col
            h[qi, qi] += w * (qu[qi] / MM) ** 2
            h[qi, si] -= w * dc.ravel() * qu[qi] / MM
            h[si, qi] = h[qi, si]
            diag_s += w * ((dc ** 2).sum(1) - (e * d2c).sum(1))
        h[self.ss, self.ss] += np.diag(diag_s)
        return h.ravel()[self.hess_sparse.flat]


def _jacobian(kern, q, a, steps):
    from vocaltract.inversion.fit import _equilibrium_and_jacobian
    return _equilibrium_and_jacobian(kern, q, a, steps)


# ---------------------------------------------------------------------- casadi bindings
def _callback_class():
    import casadi

    class Callback(casadi.Callback):
        """A casadi Function evaluated by ``fn(inputs) -> outputs`` on numpy arrays (the
        raw nonzero buffers, no copies), with an optional Jacobian ``(sparsities, fn)``: one
        output per (output, input) pair, e.g. ``[d out0 / d in0, d out0 / d in1]``."""

        def __init__(self, name, sp_in, sp_out, fn, jac=None, opts=None):
            casadi.Callback.__init__(self)
            self._sp_in, self._sp_out, self._fn, self._jac = sp_in, sp_out, fn, jac
            self._keep = []
            self.construct(name, opts or {})

        def get_n_in(self):
            return len(self._sp_in)

        def get_n_out(self):
            return len(self._sp_out)

        def get_sparsity_in(self, i):
            return self._sp_in[i]

        def get_sparsity_out(self, i):
            return self._sp_out[i]

        def has_eval_buffer(self):
            return True

        def eval_buffer(self, arg, res):
            args = [None if v is None else np.frombuffer(v, dtype=np.float64) for v in arg]
            for buf, value in zip(res, self._fn(args)):
                if buf is not None:
                    np.frombuffer(buf, dtype=np.float64)[:] = value
            return 0

        def has_jacobian(self):
            return self._jac is not None

        def get_jacobian(self, name, inames, onames, opts):
            sp, fn = self._jac
            cb = Callback(name, list(self._sp_in) + list(self._sp_out), sp, fn, opts=opts)
            self._keep.append(cb)
            return cb

    return Callback


class Solver:
    """The casadi ``nlpsol`` of a :class:`FrameNLP` with the derivatives of the module
    docstring: ``name`` "ipopt" (exact Hessian or ``hessian: limited-memory``) or
    "sqpmethod" (casadi's SQP with a QP solver); ``options`` for casadi/the solver (dotted
    ``ipopt.*`` keys for IPOPT). The functions are built once; :meth:`solve` takes the
    bounds and the start point of each frame."""

    def __init__(self, nlp: FrameNLP, name: str, options: dict):
        import casadi

        self.nlp, self.name = nlp, name
        Callback = _callback_class()
        dense = casadi.Sparsity.dense
        nx, ng = nlp.nx, nlp.ng
        jac_sp = nlp.jac_sparse.casadi()
        keep = []

        def cb(*args, **kw):
            out = Callback(*args, **kw)
            keep.append(out)
            return out
        f = cb("f", [dense(nx, 1), dense(2, 1)], [dense(1, 1)],
               lambda a: [nlp.objective(a[0], a[1])],
               jac=([dense(1, nx), dense(1, 2)],
                    lambda a: [nlp.gradient(a[0], a[1]), nlp.objective_terms(a[0])]))
        g = cb("g", [dense(nx, 1)], [dense(ng, 1)], lambda a: [nlp.constraints(a[0])],
               jac=([jac_sp], lambda a: [nlp.constraint_jacobian(a[0])[1]]))
        x = casadi.MX.sym("x", nx)
        p = casadi.MX.sym("p", 2)
        opts = {"print_time": False, "calc_lam_p": False, "bound_consistency": False}
        opts.update(options)
        hess = options.get("ipopt.hessian_approximation", "exact") == "exact" and \
            options.get("hessian_approximation", "exact") == "exact"
        if name == "ipopt":
            opts["grad_f"] = cb("grad_f", [dense(nx, 1), dense(2, 1)],
                                [dense(1, 1), dense(nx, 1)],
                                lambda a: [nlp.objective(a[0], a[1]), nlp.gradient(a[0], a[1])])
            opts["jac_g"] = cb("jac_g", [dense(nx, 1), dense(2, 1)], [dense(ng, 1), jac_sp],
                               lambda a: nlp.constraint_jacobian(a[0]))
            if hess:
                opts["hess_lag"] = cb(
                    "hess_lag", [dense(nx, 1), dense(2, 1), dense(1, 1), dense(ng, 1)],
                    [nlp.hess_sparse.casadi()],
                    lambda a: [nlp.hessian(a[0], a[1], float(a[2][0]), a[3])])
        else:
            opts["jac_fg"] = cb(
                "jac_fg", [dense(nx, 1), dense(2, 1)],
                [dense(1, 1), dense(nx, 1), dense(ng, 1), jac_sp],
                lambda a: [nlp.objective(a[0], a[1]), nlp.gradient(a[0], a[1]),
                           *nlp.constraint_jacobian(a[0])])
            if hess:
                full = _full_pattern(nlp.hess_sparse)
                opts["hess_lag"] = cb(
                    "hess_lag", [dense(nx, 1), dense(2, 1), dense(1, 1), dense(ng, 1)],
                    [full.casadi()],
                    lambda a: [_unfold(nlp, full, nlp.hessian(a[0], a[1], float(a[2][0]),
                                                              a[3]))])
        self._keep = keep
        self.reset_totals()
        # qpOASES prints its banner on stdout (IPOPT's is off: option sb)
        self._quiet = _banner_to_stderr if name != "ipopt" else contextlib.nullcontext
        with self._quiet():
            self.function = casadi.nlpsol(f"fit_{name}", name,
                                          {"x": x, "p": p, "f": f(x, p), "g": g(x)}, opts)

    def reset_totals(self) -> None:
        """Zero :attr:`totals`: casadi's wall-clock timers of the model functions
        (``t_wall_nlp_*``, s), the solves' wall time (``t_wall_total``) and the iterations,
        summed over the solves since."""
        self.totals = {}

    def solve(self, x0, lbx, ubx, lbg, ubg, p, lam_x0=None, lam_g0=None) -> dict:
        """One solve; returns ``x``, ``lam_x``, ``lam_g`` (numpy), ``f``, the solver's
        ``status`` string, ``success`` and ``iterations``."""
        kw = {} if lam_x0 is None else {"lam_x0": lam_x0, "lam_g0": lam_g0}
        t0 = time.perf_counter()
        with self._quiet():
            sol = self.function(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=p, **kw)
        self.totals["t_wall_total"] = self.totals.get("t_wall_total", 0.0) + \
            time.perf_counter() - t0
        st = self.function.stats()
        for key, v in st.items():
            if key.startswith("t_wall_"):
                self.totals[key] = self.totals.get(key, 0.0) + float(v)
        self.totals["iterations"] = self.totals.get("iterations", 0.0) + \
            float(st.get("iter_count", 0))
        return {"x": np.asarray(sol["x"]).ravel(), "lam_x": np.asarray(sol["lam_x"]).ravel(),
                "lam_g": np.asarray(sol["lam_g"]).ravel(), "f": float(sol["f"]),
                "status": str(st.get("return_status", "")), "success": bool(st["success"]),
                "iterations": int(st.get("iter_count", 0))}


@contextlib.contextmanager
def _banner_to_stderr():
    """Send what the bundled C++ libraries print on the process's stdout (IPOPT's and
    qpOASES's banners) to stderr, so that a ``--json`` command's stdout stays one JSON
    object."""
    try:
        out = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):       # no real stdout (e.g. captured)
        yield
        return
    sys.stdout.flush()
    saved = os.dup(out)
    try:
        os.dup2(sys.stderr.fileno(), out)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, out)
        os.close(saved)


def _full_pattern(upper: Sparse) -> Sparse:
    pat = np.zeros(upper.shape, bool)
    pat[upper.rows, upper.cols] = True
    return Sparse(pat | pat.T)


def _unfold(nlp: FrameNLP, full: Sparse, upper_values: np.ndarray) -> np.ndarray:
    """The full symmetric Hessian's nonzeros from the upper triangle's."""
    h = np.zeros(full.shape)
    h.ravel()[nlp.hess_sparse.flat] = upper_values
    h = h + np.triu(h, 1).T
    return h.ravel()[full.flat]


def bone_index(kern, name: str) -> int:
    """Index in ``Q`` of the bony DOF ``name``."""
    return kern.ij + BONE_DOFS.index(name)
