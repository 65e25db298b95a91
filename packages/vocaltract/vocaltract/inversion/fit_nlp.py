"""The full-space nonlinear program of one frame's static inversion (paper Sec. II A) and its
exact first and second derivatives (:class:`FrameNLP`), for a standard NLP solver (IPOPT
through casadi: :mod:`vocaltract.inversion.nlp_solver`).

Variables (scaled so that every entry is of order one), ``x = [Q / u_Q, a / f_max, s / mm]``:

- ``Q`` (ndof,): the configuration (m, rad; ``u_Q`` = 1 mm for lengths, 10 mrad for angles);
  observed bony DOF have equal lower and upper bounds, unobserved ones the plausible ranges;
- ``a`` (36,): the static active fibre forces (N), bounded to ``[0, f_max]``;
- ``s`` (8,): the positions (m, arc length along the contour polyline) of the upper-surface
  nodes on the observed contour curve ``C(s)``
  (:class:`vocaltract.inversion.contour_curve.ContourCurve`: the contour polyline with its
  corners rounded, so that it is smooth and within a small fraction of a millimetre of the
  polyline that the success criterion measures), bounded to the windows of
  ``config/fit.yaml``.

Constraints ``g``:

- ``F(Q, a) * row_scale = 0`` (ndof rows, N; rotation rows N m divided by a 20 mm arm): the
  static equilibrium of eq. (A7) at rest, ``F = G(Q) + J^T f_c(Q) - J_l(Q)^T (fv(0) a +
  K_p [l(Q) - l_rest]^+)``, evaluated by the simulator's own compiled forces
  (:func:`vocaltract.inversion.equilibrium.equilibrium`: the model's equations are written
  once);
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

First derivatives: ``dF/dQ`` of
:func:`vocaltract.inversion.equilibrium.equilibrium_and_jacobian` (analytic on the tongue
nodes' columns, forward differences on the bones' and in the palate contact);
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

Observed points (``FrameNLP(fitter, points=m)``, issue 27): ``s`` is replaced by the points'
material coordinates ``u`` (m,) on the upper surface (node index units, root 0; held fixed by
equal bounds once a session has found them), ``X(u) = (1 - w) X_k + w X_(k+1)`` with ``k =
floor(u)``, ``w = u - k``; the contour rows by ``(X(u_j) - P_j) / mm`` (2 m) and no order
rows. Their Jacobian is ``1 - w``, ``w`` on the edge's nodes and ``X_(k+1) - X_k`` on ``u``;
their Hessian the bilinear ``d2 X / du dX = -1, +1`` (and the nearest mode's ``J^T J``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vocaltract.inversion.contour_curve import ContourCurve
from vocaltract.inversion.equilibrium import equilibrium, equilibrium_and_jacobian
from vocaltract.inversion.observation import material_points
from vocaltract.physics import bones, kinematics
from vocaltract.physics.muscles import passive_force, passive_stiffness

#: Scales of the variables and equilibrium rows: mm, 10 mrad, the arm (m) of a torque row.
MM = 1e-3
ANGLE_UNIT = 1e-2
TORQUE_ARM_M = 0.02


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
def _jacobian_values(K, jl, eq_scale, fa_scale, sp_val, sp_rows, sp_cols, jac0, loc, dv,
                     loc_dof, seg_row0, flat):
    """The nonzeros (``flat`` order) of ``dg/dx`` from ``dF/dQ`` (nq, nq), ``J_l``
    (na, nq), the observation rows' variable entries ``sp_val`` at (``sp_rows``,
    ``sp_cols``) and the segments' terms."""
    jac = jac0.copy()
    nq, na = K.shape[0], jl.shape[0]
    for i in range(nq):
        for j in range(nq):
            jac[i, j] = K[i, j] * eq_scale[i, j]
        for m in range(na):
            jac[i, nq + m] = jl[m, i] * fa_scale[i, m]
    for t in range(sp_rows.size):
        jac[sp_rows[t], sp_cols[t]] = sp_val[t]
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
    frame's contour and cost (:meth:`set_points` observed points, in the points layout).

    Parameters
    ----------
    fitter : vocaltract.inversion.fit.Fitter
        Supplies the model, the fibres' ``fv(0)`` and force-cost weights, the difference
        steps, the plausible bone ranges and the optimiser units of the costs.
    points : int
        0: the contour program. ``m`` > 0: the points program (module docstring, "Observed
        points") for ``m`` observed tongue-surface points: the variables ``s`` are then
        their material coordinates ``u`` (m,) and there are no order rows.
    """

    def __init__(self, fitter, points: int = 0):
        self.fitter = fitter
        k = self.k = fitter.model.kernel
        self.n_points = int(points)
        self.nq, self.na = k.ndof, k.n_fibres
        self.ns = self.n_points or fitter.upper.size
        self.nx = self.nq + self.na + self.ns
        self.n_eq, self.n_sp = self.nq, 2 * self.ns
        self.n_ord = 0 if self.n_points else self.ns - 1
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
        self.unit = np.concatenate([self.q_unit, k.f_max,
                                    np.full(self.ns, 1.0 if self.n_points else MM)])
        self.up = np.array([[k.node_dof[i], k.node_dof[i] + 1] for i in fitter.upper]).ravel()
        self.hessian_step = float(fitter.params["equilibrium"]["hessian_step_m"])
        self.corner_radius = float(fitter.params["contour"]["corner_radius_m"])
        kpat, lpat = structure(k)
        jac = np.zeros((self.ng, self.nx), bool)
        jac[self.sq, self.sq] = kpat
        jac[self.sq, self.sa] = lpat.T
        node_col = self.nq + self.na + np.repeat(np.arange(self.ns), 2)
        self.sp_rows = self.n_eq + np.arange(self.n_sp)
        if self.n_points:        # a point may lie on any edge of the upper surface
            for c in range(2):
                jac[np.ix_(self.sp_rows[c::2], self.up[c::2])] = True
        else:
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
        if self.n_points:         # X(u): d2 / du dX, and the nearest mode's J^T J
            s_cols = np.arange(self.ss.start, self.nx)
            hes[np.ix_(self.up, self.up)] = True
            hes[np.ix_(self.up, s_cols)] = hes[np.ix_(s_cols, self.up)] = True
        else:
            hes[self.up, node_col] = hes[node_col, self.up] = True   # nearest mode
        self.hess_sparse = Sparse(np.triu(hes))
        # constant parts of the Jacobian (row-major dense template)
        self._jac0 = np.zeros((self.ng, self.nx))
        if not self.n_points:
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

    def set_points(self, points: np.ndarray, cost: str) -> None:
        """Load the observed points (m, 2) m (points layout) and the cost name."""
        self.observed = np.asarray(points, float).reshape(self.n_points, 2)
        self.cost_name = cost
        self._cost_unit = float(self.fitter.cost_unit[cost])
        self._cache = None

    def pack(self, q: np.ndarray, a: np.ndarray, s: np.ndarray) -> np.ndarray:
        return np.concatenate([q, a, s]) / self.unit

    def unpack(self, x: np.ndarray):
        """``Q`` (ndof,) m/rad, ``a`` (36,) N and ``s`` (8,) m (points layout: ``u``
        (m,), node index units) of the scaled ``x``."""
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
            d["F"] = equilibrium(self.k, d["q"], d["a"])
        return d

    def _jacobians(self, d: dict) -> dict:
        if "K" not in d:
            d["F"], d["K"] = equilibrium_and_jacobian(self.k, d["q"], d["a"],
                                                      self.fitter.fd_steps)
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

    def point_positions(self, q: np.ndarray, u: np.ndarray):
        """The material points ``X(u)`` (m, 2) m of the upper surface of ``q`` (points
        layout), with ``k``, ``w`` and ``dX/du``
        (:func:`vocaltract.inversion.observation.material_points`)."""
        return material_points(q[self.up].reshape(-1, 2), u)

    def _node_residual(self, d: dict) -> np.ndarray:
        """``(X_k - C(s_k)) / mm`` (16,); points layout: ``(X(u_j) - P_j) / mm`` (2 m,)."""
        if self.n_points:
            return (self.point_positions(d["q"], d["s"])[0] - self.observed).ravel() / MM
        return (d["q"][self.up] - self.curve.evaluate(d["s"]).ravel()) / MM

    def _observation_entries(self, d: dict):
        """The observation rows' variable Jacobian entries: values, rows, columns (the
        contour rows' ``-C'(s)``; the points' ``1 - w``, ``w`` on the edge's two nodes and
        ``dX/du`` on ``u``, per scaled variable)."""
        if not self.n_points:
            return -self.curve.evaluate(d["s"], 1).ravel(), self.sp_rows, self.sp_node_col
        _, k, w, edge = self.point_positions(d["q"], d["s"])
        j = np.repeat(np.arange(self.ns), 2)
        c = np.tile([0, 1], self.ns)
        d0, d1 = self.up[2 * k[j] + c], self.up[2 * (k[j] + 1) + c]
        rows = np.repeat(self.sp_rows, 3)
        cols = np.stack([d0, d1, self.sp_node_col], 1).ravel()
        vals = np.stack([(1.0 - w[j]) * self.q_unit[d0] / MM, w[j] * self.q_unit[d1] / MM,
                         edge.ravel() / MM], 1).ravel()
        return vals, rows, cols

    def constraints(self, x: np.ndarray) -> np.ndarray:
        """``g(x)`` (ng,)."""
        d = self._forces(self._at(x))
        return np.concatenate([d["F"] * self.row_scale, self._node_residual(d),
                               np.diff(x[self.ss])[:self.n_ord], self._segments(d)])

    def constraint_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``g(x)`` and the nonzeros of ``dg/dx`` (in :attr:`jac_sparse` order)."""
        d = self._jacobians(self._at(x))
        loc, dv = self._segment_local(d)
        values = _jacobian_values(d["K"], d["jl"], self._eq_scale, self._fa_scale,
                                  *self._observation_entries(d), self._jac0, loc, dv,
                                  self._loc_dof, self.r_seg.start, self.jac_sparse.flat)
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
        if p[1] != 0.0 and self.n_points:
            vals, rows, cols = self._observation_entries(d)
            np.add.at(g, cols, 2.0 * p[1] * self._node_residual(d)[rows - self.n_eq] * vals)
        elif p[1] != 0.0:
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
            _, kq = equilibrium_and_jacobian(k, q + t * mu, a, fit.fd_steps)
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
                    _, kx = equilibrium_and_jacobian(k, q, a + 2.0 * c * r * dr_l / fit.fv0,
                                                     fit.fd_steps)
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
        if self.n_points:
            self._hessian_points(h, d, p, lam_f, lam_g)
            return h.ravel()[self.hess_sparse.flat]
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

    def _hessian_points(self, h, d, p, lam_f, lam_g) -> None:
        """The point rows' Hessian into ``h`` (per scaled variable): ``X(u)`` is bilinear in
        ``u`` and the edge's nodes, ``d2 X / du dX_k = -1``, ``d2 X / du dX_(k+1) = +1``,
        weighted by the rows' multipliers; the nearest mode adds ``2 p_1 (J^T J + e . d2X)``
        of the squared distances."""
        vals, rows, cols = self._observation_entries(d)
        m = lam_g[self.r_sp].copy()
        if p[1] != 0.0:
            w = 2.0 * lam_f * p[1]
            jp = np.zeros((self.n_sp, self.nx))
            jp[rows - self.n_eq, cols] = vals
            h += w * (jp.T @ jp)
            m += w * self._node_residual(d)
        _, k, _, _ = self.point_positions(d["q"], d["s"])
        for j in range(self.ns):
            u = self.ss.start + j
            for c in range(2):
                for node, sign in ((k[j], -1.0), (k[j] + 1, 1.0)):
                    dof = self.up[2 * node + c]
                    v = sign * m[2 * j + c] * self.q_unit[dof] / MM
                    h[u, dof] += v
                    h[dof, u] += v
