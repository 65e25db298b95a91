"""The benchmark baseline: the project's first fitter, a reduced-space augmented Lagrangian.

**Not used by any production path** (fit-frame, fit-corpus, fit-audit, fit-heldout, the
fitter node): they all use :class:`vocaltract.inversion.fit.Fitter` (IPOPT on the full-space
program of
:mod:`vocaltract.inversion.fit_nlp`). This module keeps the fitter that it replaced (issue 4's,
until
issue 16) runnable so that ``vocaltract bench fit`` can time it against the new solver in the
same run and on the same frames; its settings are the ``baseline`` section of
``config/fit.yaml`` (the values it was measured with).

Formulation (reduced space, :class:`_Problem`): the upper nodes' coordinates follow from
their arc lengths ``s`` on the contour spline and every bony DOF is an outer quantity, fixed
where observed and a bounded variable where not. For given outer variables (forces ``a``,
``s``, free bones) the interior tongue nodes are solved from their own equilibrium rows by
Newton's method (continuation in steps of <= 2 mm from the last converged configuration).
The cost is minimised subject to the outer DOF's equilibrium rows and the ordering/gap
constraints by an augmented Lagrangian whose subproblems are bounded nonlinear least squares
(scipy ``least_squares``, trust region), with derivatives by the implicit-function theorem;
a few Newton steps on the equalities finish. The tip node is pinned to the contour's front
end, the root node to the first quarter of the contour, and neighbouring nodes keep 0.4 of
the rest spacing (``baseline.contour``). When the augmented Lagrangian fails, a
feasibility-only search in the full configuration space (:class:`_FullSpace`) looks for an
equilibrium from the same start, and the augmented Lagrangian restarts from it with a large
penalty. Its results are assessed by the same criterion as the new fitter's
(:meth:`vocaltract.inversion.fit.Fitter.assess`) so that ``bench fit`` compares like with like.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from scipy import linalg, optimize
from scipy.interpolate import CubicSpline

from vocaltract.physics import kinematics
from vocaltract.inversion.fit import (COSTS, FitInputError, FitResult, Fitter, Observation,
                                      _equilibrium, _equilibrium_and_jacobian, polyline_distances)
from vocaltract.inversion.fit_nlp import (ANGLE_UNIT as _ANGLE_UNIT, MM as _MM,
                                          TORQUE_ARM_M as _TORQUE_ARM_M)
from vocaltract.physics.model import BONE_DOFS
from vocaltract.physics.muscles import passive_force, passive_stiffness

#: Fractions of each node interval at which the chord sag of the contour is constrained.
SAG_SAMPLES = (0.25, 0.5, 0.75)
#: Evaluations of the reduced problem kept by point.
_CACHE_SIZE = 16


class _DegenerateConfiguration(ArithmeticError):
    """The prescribed nodes and bones put two points of a fibre on each other: the model's
    forces are undefined there (a segment of zero length)."""


class _InnerFailure(Exception):
    """The inner equilibrium solve found no equilibrium at a trial point of the optimiser."""


class _Problem:
    """The reduced program of one frame.

    Prescribed DOF ``P``: the upper nodes' coordinates (on the contour spline at arc
    lengths ``s``) and every bony DOF, observed (fixed) or not (an optimisation variable
    bounded to its plausible range). Inner DOF ``I``: the other tongue nodes, solved from
    their equilibrium rows ``F_I(Q) = 0`` by Newton's method for given outer variables
    ``theta = [a / f_max (36), s (8, mm), free bones (mm or 10 mrad)]``; with the surface
    and the bones in place they are held by the tongue's elasticity, so this solve is well
    posed for any forces (with a bone among the inner DOF it is not: a hyoid whose muscles
    are slack has no equilibrium near the observed one). The remaining equality
    constraints are the equilibrium rows ``F_P = 0`` (the muscles must hold the surface and
    the bones where they are). Derivatives by the implicit-function theorem on the full
    ``K = dF/dQ`` (:func:`_equilibrium_and_jacobian`): ``dQ_I/dtheta = -K_II^-1 (K_IP
    dQ_P/dtheta + dF_I/dtheta)``, ``dF_P/dtheta = K_PP dQ_P/dtheta + K_PI dQ_I/dtheta +
    dF_P/dtheta``.
    """

    def __init__(self, fitter: "BaselineFitter", obs: Observation, cost: str):
        m, k = fitter.model, fitter.model.kernel
        self.f, self.m, self.k, self.cost_name = fitter, m, k, cost
        p = fitter.bp
        c = np.asarray(obs.contour, float)
        sig = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))])
        self.contour, self.sigma, self.length = c, sig, float(sig[-1])
        self.spline = CubicSpline(sig, c)
        self.dspline = self.spline.derivative()
        q_fixed = fitter.observed_bones(obs)
        self.fixed_idx = np.array(sorted(q_fixed), np.int64)
        self.fixed_val = np.array([q_fixed[i] for i in sorted(q_fixed)])
        # unobserved bones: variables within the plausible ranges (unit mm or 10 mrad)
        self.free_bones = []
        for n, (lo, hi) in fitter.bone_bounds.items():
            idx = k.ij + BONE_DOFS.index(n)
            if idx not in q_fixed:
                unit = _ANGLE_UNIT if idx in fitter.angle_dofs else _MM
                self.free_bones.append((idx, lo, hi, unit))
        self.b_idx = np.array([fb[0] for fb in self.free_bones], np.int64)
        self.b_unit = np.array([fb[3] for fb in self.free_bones])
        self.up_dofs = np.array([[k.node_dof[n], k.node_dof[n] + 1] for n in fitter.upper],
                                np.int64)
        bone_dofs = set(range(k.ij, k.ij + len(BONE_DOFS)))
        prescribed = set(self.up_dofs.ravel().tolist()) | bone_dofs
        self.P = np.array(sorted(prescribed), np.int64)
        self.I = np.array([i for i in range(k.ndof) if i not in prescribed], np.int64)
        self.nf, self.nu, self.nb = k.n_fibres, fitter.upper.size, len(self.free_bones)
        self.sl_a = slice(0, self.nf)
        self.sl_s = slice(self.nf, self.nf + self.nu)
        self.sl_b = slice(self.nf + self.nu, self.nf + self.nu + self.nb)
        self.nz = self.sl_b.stop
        # equality rows in N: rotation rows (N m) as the force at _TORQUE_ARM_M
        self.row_scale = np.where(np.isin(np.arange(k.ndof), fitter.angle_dofs),
                                  1.0 / _TORQUE_ARM_M, 1.0)
        self.fscale = self.row_scale[self.P]
        self.gap = fitter.rest_gap * p["contour"]["min_gap_fraction_of_rest"] * \
            self.length / fitter.rest_length
        sag = p["contour"].get("max_sag_m")
        self.sag2 = None if sag is None else (sag / _MM) ** 2
        # start of the inner solves; the prescribed DOF are reached by continuation
        self.q = fitter.q_rest.copy()
        self.p_unit = np.where(np.isin(self.P, fitter.angle_dofs), 0.02, 2e-3)
        self.inner_tol = float(p["inner"]["tolerance_n"])
        self.inner_iter = int(p["inner"]["max_iterations"])
        self.last_ok = True            # the inner solve of the last evaluation converged
        self.strict = False            # raise _InnerFailure instead of going on
        self._lu = None
        # the last evaluations by point: re-evaluating an accepted point must not start
        # the inner solve from another trial's configuration (it could land on another
        # equilibrium branch)
        self._cache = OrderedDict()

    # ---- variables
    def unpack(self, z):
        """``a`` (36,) N, ``s`` (8,) m, free bony DOF (nb,) m or rad."""
        return z[self.sl_a] * self.k.f_max, z[self.sl_s] * _MM, z[self.sl_b] * self.b_unit

    def pack(self, a, s, q):
        """Optimiser variables from forces, arc lengths and the free bones of ``q``."""
        return np.concatenate([a / self.k.f_max, s / _MM, q[self.b_idx] / self.b_unit])

    def bounds(self):
        p = self.f.bp["contour"]
        lo = np.zeros(self.nz)
        hi = np.ones_like(lo)
        su_lo, su_hi = np.zeros(self.nu), np.full(self.nu, self.length / _MM)
        first, last = p["first_node_fraction"], p["last_node_fraction"]
        su_lo[0], su_hi[0] = first[0] * self.length / _MM, first[1] * self.length / _MM
        su_lo[-1], su_hi[-1] = last[0] * self.length / _MM, last[1] * self.length / _MM
        lo[self.sl_s], hi[self.sl_s] = su_lo, su_hi
        lo[self.sl_b] = [fb[1] / fb[3] for fb in self.free_bones]
        hi[self.sl_b] = [fb[2] / fb[3] for fb in self.free_bones]
        return lo, hi

    # ---- inner solve and derivatives
    def _prescribe(self, q, s, b):
        """Put the prescribed DOF of ``q`` in place: upper nodes at ``s`` (m), bones."""
        x = self.spline(s)
        q[self.up_dofs[:, 0]] = x[:, 0]
        q[self.up_dofs[:, 1]] = x[:, 1]
        q[self.fixed_idx] = self.fixed_val
        q[self.b_idx] = b

    def _jacobian(self, q, a):
        g, kq = _equilibrium_and_jacobian(self.k, q, a, self.f.fd_steps)
        try:
            self._lu = linalg.lu_factor(kq[np.ix_(self.I, self.I)], check_finite=False)
        except (ValueError, linalg.LinAlgError):
            self._lu = None
        return g, kq

    def _eval(self, z):
        key = z.tobytes()
        if key in self._cache:
            self._cache.move_to_end(key)
            self.last_ok = True
            return self._cache[key]
        a, s, b = self.unpack(z)
        I, P = self.I, self.P
        q = self.q.copy()
        target = q.copy()
        self._prescribe(target, s, b)
        # continuation: move the prescribed DOF in steps of <= 2 mm / 0.02 rad from where
        # the last converged solve had them (a cold start begins at rest, centimetres away)
        jump = np.max(np.abs(target[P] - q[P]) / self.p_unit)
        n_sub = max(1, int(np.ceil(jump)))
        start_p = q[P].copy()
        ok = True
        for sub in range(1, n_sub + 1):
            q[P] = start_p + (target[P] - start_p) * sub / n_sub
            ok = self._inner(q, a)
            if not ok:
                break
        self.last_ok = ok
        if not ok:
            if self.strict:
                raise _InnerFailure
        else:
            self.q = q.copy()                               # next inner solve starts here
        g, kq = self._jacobian(q, a)
        jl = kinematics.fibre_jacobian(self.k, q)
        length, _ = kinematics.fibre_kinematics(self.k, q, np.zeros(self.k.ndof))
        ntheta = self.nz
        dq_p = self.prescribed_dq(s, ntheta)
        df_a = np.zeros((self.k.ndof, ntheta))
        df_a[:, self.sl_a] = self.force_jacobian(jl)
        rhs = kq[I] @ dq_p + df_a[I]
        if self._lu is None:
            dqi = np.zeros((I.size, ntheta))
            ok = self.last_ok = False
        else:
            dqi = -linalg.lu_solve(self._lu, rhs, check_finite=False)
        dq = dq_p.copy()
        dq[I] = dqi
        dfp = kq[P] @ dq + df_a[P]
        out = (q, a, s, g, dq, dfp, jl, length)
        if ok:
            self._cache[key] = out
            if len(self._cache) > _CACHE_SIZE:
                self._cache.popitem(last=False)
        return out

    def prescribed_dq(self, s, ncols):
        """``dQ_P/dz`` (ndof, ncols): the upper nodes' coordinates along the spline's
        tangents at arc lengths ``s`` (m) in the ``s`` columns, the free bones (their units)
        in the bone columns; zero elsewhere."""
        dq = np.zeros((self.k.ndof, ncols))
        ds = self.dspline(s) * _MM
        cols = np.arange(self.sl_s.start, self.sl_s.stop)
        dq[self.up_dofs[:, 0], cols] = ds[:, 0]
        dq[self.up_dofs[:, 1], cols] = ds[:, 1]
        dq[self.b_idx, np.arange(self.sl_b.start, self.sl_b.stop)] = self.b_unit
        return dq

    def force_jacobian(self, jl):
        """``dF/d(a / f_max)`` (ndof, 36) of eq. (A7) at rest: ``-J_l^T fv(0) f_max``."""
        return -(jl.T * (self.f.fv0 * self.k.f_max))

    def _inner(self, q, a) -> bool:
        """Newton on the inner rows ``F_I(Q) = 0`` in place, with the factored ``K_II`` of
        the last Jacobian while it keeps halving the residual; True when converged.

        A step that puts two points of a fibre on each other (a segment of zero length,
        whose direction eq. (A7) divides by: the model raises ZeroDivisionError) is not
        taken: ``q`` goes back to the iterate before it and the solve has failed."""
        I = self.I
        last = np.inf
        before = None
        for _ in range(self.inner_iter):
            try:
                g = _equilibrium(self.k, q, a)
            except ZeroDivisionError:
                if before is None:
                    raise _DegenerateConfiguration from None
                q[I] = before
                return False
            res = np.max(np.abs(g[I]))
            if res < self.inner_tol:
                return True
            if not np.isfinite(res):
                return False
            if self._lu is None or res > 0.5 * last:
                g = self._jacobian(q, a)[0]
                if self._lu is None:
                    return False
            last = res
            dq = -linalg.lu_solve(self._lu, g[I], check_finite=False)
            # a step of at most 5 mm keeps Newton inside the contact's smooth part
            before = q[I].copy()
            q[I] += min(1.0, 5e-3 / max(np.max(np.abs(dq)), 1e-300)) * dq
        return False

    # ---- cost
    def cost_residuals(self, a, length):
        """Residual vector whose squared sum is the cost in the optimiser's unit."""
        k = self.k
        unit = np.sqrt(self.f.cost_unit[self.cost_name])
        if self.cost_name == "cocontraction":
            return np.log1p(a / k.rho) / k.c / unit
        tension = self.f.fv0 * a + passive_force(length, k.l_rest, k.k_p, k.passive_width)
        return tension / (self.f.force_weight * unit)

    def cost_terms(self, q, a, length):
        """Physical cost: m^2 (cocontraction) or N^2/m^4 (force)."""
        r = self.cost_residuals(a, length)
        return float(r @ r) * self.f.cost_unit[self.cost_name]

    def cost_vector(self, z):
        """The cost residuals at ``z`` (their squared sum is the cost in optimiser units)."""
        _, a, _, _, _, _, _, length = self._eval(z)
        return self.cost_residuals(a, length)

    def cost_jac(self, z):
        """``d cost_vector / dz`` (36, nz)."""
        _, a, _, _, dq, _, jl, length = self._eval(z)
        k = self.k
        unit = np.sqrt(self.f.cost_unit[self.cost_name])
        jac = np.zeros((self.nf, z.size))
        if self.cost_name == "cocontraction":
            jac[:, self.sl_a] = np.diag(k.f_max / (k.c * (k.rho + a)) / unit)
        else:
            w = self.f.force_weight * unit
            jac[:, self.sl_a] = np.diag(self.f.fv0 * k.f_max / w)
            dl = passive_stiffness(length, k.l_rest, k.k_p, k.passive_width) / w
            if np.any(dl):
                jac += dl[:, None] * (jl @ dq)
        return jac

    # ---- constraints
    def eq(self, z):
        g = self._eval(z)[3]
        return g[self.P] * self.fscale

    def eq_jac(self, z):
        return self._eval(z)[5] * self.fscale[:, None]

    def _sag(self, z):
        """Squared chord sag (mm^2) of the contour spline under each element edge, sampled
        at ``SAG_SAMPLES`` of every node interval, and its gradient in z.

        For nodes ``A = C(s_i)``, ``B = C(s_i+1)`` and the spline point ``X = C(s_i + t
        (s_i+1 - s_i))`` the sag is the distance of ``X`` from the line AB,
        ``d^2 = ((B - A) x (X - A))^2 / |B - A|^2``; smooth in ``s``, unlike the distance of
        the discrete contour points (whose assignment to edges jumps as nodes slide)."""
        s = z[self.sl_s]
        nt = len(SAG_SAMPLES)
        d2 = np.zeros((self.nu - 1) * nt)
        grad = np.zeros((d2.size, z.size))
        x = self.spline(s * _MM) / _MM
        dx = self.dspline(s * _MM)
        for i in range(self.nu - 1):
            a_, b_ = x[i], x[i + 1]
            e = b_ - a_
            n2 = max(e @ e, 1e-12)               # the optimiser may probe coincident nodes
            for m, t in enumerate(SAG_SAMPLES):
                sig = s[i] + t * (s[i + 1] - s[i])
                xp = self.spline(sig * _MM) / _MM
                dxp = self.dspline(sig * _MM)
                r = xp - a_
                cr = e[0] * r[1] - e[1] * r[0]
                row = i * nt + m
                d2[row] = cr * cr / n2
                for col, de, dr in ((self.nf + i, -dx[i], (1.0 - t) * dxp - dx[i]),
                                    (self.nf + i + 1, dx[i + 1], t * dxp)):
                    dcr = de[0] * r[1] + e[0] * dr[1] - de[1] * r[0] - e[1] * dr[0]
                    grad[row, col] = 2.0 * cr * dcr / n2 - cr * cr * 2.0 * (e @ de) / n2 ** 2
        return d2, grad

    def ineq(self, z):
        """Gap (mm) and sag (mm^2) margins; >= 0 when met."""
        sag = [] if self.sag2 is None else self.sag2 - self._sag(z)[0]
        return np.concatenate([np.diff(z[self.sl_s]) - self.gap / _MM, sag])

    def ineq_jac(self, z):
        jac_gap = np.zeros((self.nu - 1, z.size))
        for i in range(self.nu - 1):
            jac_gap[i, self.nf + i] = -1.0
            jac_gap[i, self.nf + i + 1] = 1.0
        return jac_gap if self.sag2 is None else np.vstack([jac_gap, -self._sag(z)[1]])


class _FullSpace:
    """The equilibrium of one frame in the full configuration space, for the feasibility
    search of :meth:`Fitter._feasible_point`.

    Variables ``[z, Q_I / mm]``: those of the reduced problem ``prob`` (forces, node arc
    lengths, free bones) and the interior tongue nodes' coordinates, which the reduced
    problem solves for. Equalities: every row of ``F(Q, a)`` (eq. A7 at rest), so no trial
    point lacks a residual: where a fibre at a fixed force would drag a node onto its
    attachment the reduced problem's inner solve has no solution, here the interior rows
    are just not yet zero. ``dF/d[z, Q_I] = K dQ/d[z, Q_I] + dF/da`` with ``K = dF/dQ`` of
    :func:`_equilibrium_and_jacobian` and ``dF/da = -J_l^T fv(0) f_max``.
    """

    def __init__(self, prob: _Problem):
        self.p = prob
        self.sl_q = slice(prob.nz, prob.nz + prob.I.size)
        self.nz = self.sl_q.stop

    def lift(self, z, q):
        return np.concatenate([z, q[self.p.I] / _MM])

    def bounds(self, lo, hi):
        n = self.p.I.size
        inf = np.full(n, np.inf)
        return np.concatenate([lo, -inf]), np.concatenate([hi, inf])

    def configuration(self, zf):
        """``Q`` (ndof,) and ``a`` (36,) N at ``zf``."""
        p = self.p
        a, s, b = p.unpack(zf)
        q = p.f.q_rest.copy()
        q[p.I] = zf[self.sl_q] * _MM
        p._prescribe(q, s, b)
        return q, a

    def eq(self, zf):
        q, a = self.configuration(zf)
        return _equilibrium(self.p.k, q, a) * self.p.row_scale

    def eq_jac(self, zf):
        p, k = self.p, self.p.k
        q, a = self.configuration(zf)
        _, kq = _equilibrium_and_jacobian(k, q, a, p.f.fd_steps)
        dq = p.prescribed_dq(zf[p.sl_s] * _MM, self.nz)
        dq[p.I, np.arange(self.sl_q.start, self.sl_q.stop)] = _MM
        jac = kq @ dq
        jac[:, p.sl_a] += p.force_jacobian(kinematics.fibre_jacobian(k, q))
        return jac * p.row_scale[:, None]


def _embedding(base: np.ndarray, free: np.ndarray):
    """``x -> base`` with its ``free`` entries replaced by ``x``: the optimiser's variables
    (a variable with equal bounds stays fixed at its value in ``base``)."""
    def full(x):
        out = base.copy()
        out[free] = x
        return out
    return full


@dataclass
class _Summary:
    """How the optimiser ended (the fields of scipy's result that :meth:`Fitter._result`
    reads)."""

    status: int
    message: str
    nit: int
    multipliers: tuple



class BaselineFitter(Fitter):
    """The augmented-Lagrangian fitter of issue 4 (see the module docstring); for
    ``vocaltract bench fit`` only. Same constructor as :class:`vocaltract.inversion.fit.Fitter`;
    the
    settings are ``params["baseline"]``."""

    def __init__(self, model, cost: str = "cocontraction", params: dict | None = None):
        super().__init__(model, cost=cost, params=params)
        self.bp = self.params["baseline"]

    def fit(self, obs: Observation, warm: FitResult | None = None,
            cost: str | None = None, feasibility_first: bool = False) -> FitResult:
        """Fit one frame; never raises for an optimisation failure (``success=False``).

        Raises :class:`FitInputError` for a malformed observation or an unknown cost.
        ``warm``: the previous frame's result (configuration, forces, node fractions).

        When the augmented Lagrangian fails, the fit is restarted once from a feasible
        point: :meth:`_feasible_point` searches for an equilibrium from the same start in
        the full configuration space, and if it finds one (violation below
        ``feasibility_tolerance_n``) the augmented Lagrangian minimises the cost again from
        there, with the penalty ``rescue_penalty`` so that it stays near the feasible set.
        ``feasibility_first`` skips the first attempt (for frames known to fail from this
        start, e.g. ``fit-corpus --retry-failed``).
        """
        cost = self.cost if cost is None else cost
        if cost not in COSTS:
            raise FitInputError(f"unknown cost {cost!r}; expected one of {COSTS}")
        obs.validate(self.model, self.params)
        start = time.perf_counter()
        prob = _Problem(self, obs, cost)
        z0, lo, hi, multipliers = self._start(prob, warm)
        q0 = prob.q.copy()
        try:
            res = None
            if not feasibility_first:
                z, sol = self._optimise(prob, z0, lo, hi, multipliers)
                z = self._polish(prob, z, lo, hi)
                res = self._result(prob, z, sol, time.perf_counter() - start)
                if res.success:
                    return res
            sp = self.bp["solver"]
            prob.q = q0
            zf, q, viol = self._feasible_point(prob, z0, lo, hi)
            if viol < float(sp["feasibility_tolerance_n"]):
                prob.q = q                       # the inner solves start at the equilibrium
                z = zf[:prob.nz]
                mu, nu = np.zeros(prob.P.size), np.zeros(prob.ineq(z).size)
                z, sol = self._optimise(prob, z, lo, hi, (mu, nu, float(sp["rescue_penalty"])))
                z = self._polish(prob, z, lo, hi)
                rescued = self._result(prob, z, sol, time.perf_counter() - start)
                if rescued.success or res is None:
                    rescued.message += " after a feasibility restart"
                    return rescued
                res.message += "; the fit from a feasible point failed too"
            else:
                note = f"no equilibrium found from the start (violation {viol:.2e} N)"
                if res is None:             # the best point is the feasibility search's
                    prob.q = q
                    res = self._result(prob, zf[:prob.nz], _Summary(9, note, 0, None), 0.0)
                else:
                    res.message += f"; {note}"
            res.solve_time_s = time.perf_counter() - start
            return res
        except (_DegenerateConfiguration, ZeroDivisionError):
            # a trial point of the optimiser (node positions along the contour, bones) put
            # two points of a fibre on each other: no equilibrium can be computed there (the
            # model's only division by zero is a fibre segment's direction)
            a0, s0, _ = prob.unpack(z0)
            nan = float("nan")
            return FitResult(
                success=False, message="a trial point of the augmented Lagrangian put two "
                "points of a fibre on each other (a segment of zero length: the model's "
                "forces are undefined there)", lam=np.full(a0.size, nan), q=q0,
                contour_rms_m=nan, max_contour_dist_m=nan, equilibrium_residual_n=nan,
                relative_residual=nan, cost_name=cost, cost=nan, iterations=0,
                solve_time_s=time.perf_counter() - start, force=a0,
                arc_fraction=s0 / prob.length, status="failed")

    def _start(self, prob: _Problem, warm: FitResult | None):
        """Start point ``z``, bounds and multipliers: the previous frame's configuration,
        forces, node fractions and multipliers (``warm``), else the rest configuration with
        every force at 2 % of f_max and the rest node fractions."""
        k = self.model.kernel
        if warm is not None and warm.success and warm.q.shape == (k.ndof,) and \
                len(warm.arc_fraction) == prob.nu:
            a0 = warm.force.copy() if warm.force.size == k.n_fibres else \
                self.forces_from_lambda(warm.q, warm.lam)
            frac = warm.arc_fraction.copy()
            prob.q = warm.q.copy()
            multipliers = warm.solver_state if isinstance(warm.solver_state, tuple) else None
        else:
            a0, frac, multipliers = 0.02 * k.f_max, self.rest_fraction.copy(), None
        lo, hi = prob.bounds()
        z = np.clip(prob.pack(a0, frac * prob.length, prob.q), lo, hi)
        prob.eq(z)
        if not prob.last_ok:
            # the start forces leave the interior nodes without an equilibrium (a fibre
            # pulling a node onto its attachment); with slack fibres the interior is a
            # linear elastic problem, which always has one
            z[prob.sl_a] = 0.0
            multipliers = None
        return z, lo, hi, multipliers

    def _feasible_point(self, prob: _Problem, z: np.ndarray, lo, hi):
        """Feasibility-only search from ``z``: minimise ``|F|^2 + |min(0, c)|^2`` (every
        equilibrium row and the gap/sag inequalities, no cost) over the reduced variables
        and the interior nodes (:class:`_FullSpace`) within the bounds, with scipy's
        ``least_squares`` (trf, at most ``feasibility_max_evaluations`` evaluations).
        Returns the reduced variables and interior ``zf``, the configuration ``Q`` and the
        violation (N, largest |F| row or gap shortfall) at the end."""
        fs = _FullSpace(prob)
        prob.strict = False
        q = prob._eval(z)[0]
        zf0 = fs.lift(z, q)
        flo, fhi = fs.bounds(lo, hi)
        free = fhi > flo
        full = _embedding(zf0, free)

        def fun(x):
            x = full(x)
            return np.concatenate([fs.eq(x), np.minimum(prob.ineq(x), 0.0)])

        def jac(x):
            x = full(x)
            act = prob.ineq(x) < 0.0
            return np.vstack([fs.eq_jac(x), prob.ineq_jac(x) * act[:, None]])[:, free]

        sol = optimize.least_squares(
            fun, zf0[free], jac=jac, bounds=(flo[free], fhi[free]), method="trf",
            x_scale=1.0, ftol=1e-15, xtol=1e-15, gtol=1e-15,
            max_nfev=int(self.bp["solver"]["feasibility_max_evaluations"]))
        zf = np.clip(full(sol.x), flo, fhi)
        viol = max(float(np.max(np.abs(fs.eq(zf)))),
                   float(np.max(-prob.ineq(zf), initial=0.0)))
        return zf, fs.configuration(zf)[0], viol

    def minimum_violation(self, obs: Observation, warm: FitResult | None = None) -> dict:
        """The smallest equilibrium violation of ``obs`` that :meth:`_feasible_point` finds
        from ``warm`` (a :class:`FitResult`) or the cold start.

        A violation that stays well above the tolerance from several starts is evidence
        that the frame has no static equilibrium under its constraints with the muscles'
        force ranges (not a proof: the search is local). Returns ``max_violation_n`` (N;
        rotation rows as N at ``_TORQUE_ARM_M``), the DOF where the equilibrium rows are
        farthest from zero (``worst_dof``: "node N x|y" or a bony DOF) and ``at_f_max``,
        the fibres at their maximal force.
        """
        obs.validate(self.model, self.params)
        prob = _Problem(self, obs, self.cost)
        z, lo, hi, _ = self._start(prob, warm)
        zf, _, viol = self._feasible_point(prob, z, lo, hi)
        k = self.model.kernel
        e = np.abs(_FullSpace(prob).eq(zf))
        dof = int(np.argmax(e))
        if dof >= k.ij:
            where = BONE_DOFS[dof - k.ij]
        else:
            node = int(np.flatnonzero(k.node_dof == dof - dof % 2)[0])
            where = f"node {node} {'xy'[dof % 2]}"
        return {"max_violation_n": viol, "worst_dof": where,
                "at_f_max": [n for n, v in zip(self.model.fibre_names, zf[prob.sl_a])
                             if v > 1 - 1e-6]}

    def _optimise(self, prob: _Problem, z: np.ndarray, lo, hi, start=None):
        """Augmented-Lagrangian minimisation of the cost subject to ``F_P = 0`` and the
        gap/sag inequalities ``c >= 0``, within the bounds. ``start``: the multipliers and
        penalty ``(mu, nu, rho)`` of the previous frame's fit (warm start), or None.

        Each subproblem minimises ``|r_cost|^2 + rho |F_P + mu / rho|^2 +
        rho |max(0, nu / rho - c)|^2`` (Powell-Hestenes-Rockafellar), a sum of squares, with
        scipy's bounded trust-region least squares (``trf``); the multipliers are updated
        ``mu += rho F_P``, ``nu = max(0, nu - rho c)``, and ``rho`` grows tenfold when the
        equality violation did not fall fourfold. The trust region rejects trial points at
        which the inner DOF have no equilibrium (a fibre at ``f_max`` pulling a node onto its
        attachment): they get a large residual. Returns the final point and a summary with
        ``status`` (0: the violation is below the tolerance; 1: the multiplier updates ran
        out with the last subproblem converged and the violation below ``polish_from_n``;
        9: neither), ``message`` and ``nit``
        (residual evaluations over all subproblems).
        """
        sp = self.bp["solver"]
        rho = float(sp["penalty"])
        tol = float(sp["feasibility_tolerance_n"])
        mu = np.zeros(prob.P.size)
        nu = np.zeros(prob.ineq(z).size)
        if start is not None and start[0].shape == mu.shape and start[1].shape == nu.shape:
            mu, nu, rho = start[0].copy(), start[1].copy(), float(start[2])
        nc = prob.nf
        status, message, nit = 9, "iteration limit of the augmented Lagrangian", 0
        last = np.inf
        free = hi > lo                       # a variable with equal bounds stays fixed
        z = z.copy()
        full = _embedding(z, free)

        def fun(x):
            x = full(x)
            try:
                e = prob.eq(x)
                r = prob.cost_vector(x)
            except _InnerFailure:
                return np.full(nc + mu.size + nu.size, 1e3)
            c = prob.ineq(x)
            return np.concatenate([r, np.sqrt(rho) * (e + mu / rho),
                                   np.sqrt(rho) * np.maximum(0.0, nu / rho - c)])

        def jac(x):
            x = full(x)
            prob.strict = False       # the start may have no inner equilibrium (cold fits)
            c = prob.ineq(x)
            act = (nu / rho - c) > 0.0
            out = np.vstack([prob.cost_jac(x), np.sqrt(rho) * prob.eq_jac(x),
                              -np.sqrt(rho) * prob.ineq_jac(x) * act[:, None]])[:, free]
            prob.strict = True
            return out

        prob.strict = True
        for _ in range(int(sp["max_outer_iterations"])):
            sol = optimize.least_squares(fun, z[free], jac=jac, bounds=(lo[free], hi[free]),
                                         method="trf",
                                         x_scale=1.0, ftol=float(sp["ftol"]),
                                         xtol=float(sp["xtol"]), gtol=float(sp["gtol"]),
                                         max_nfev=int(sp["max_evaluations"]))
            nit += int(sol.nfev)
            z = np.clip(full(sol.x), lo, hi)
            prob.strict = False
            e = prob.eq(z)
            c = prob.ineq(z)
            prob.strict = True
            viol = max(float(np.max(np.abs(e))), float(np.max(-c, initial=0.0)))
            mu = mu + rho * e
            nu = np.maximum(0.0, nu - rho * c)
            if viol < tol:
                status, message = 0, "converged"
                break
            if viol > 0.25 * last:
                rho *= 10.0
            last = viol
        else:
            if sol.status > 0 and viol < float(sp["polish_from_n"]):
                # the subproblem is stationary and nearly feasible: the Newton polish
                # finishes the equalities (success is then judged on the final residual)
                status, message = 1, f"stopped at a violation of {viol:.1e} N"
        prob.strict = False
        return z, _Summary(status, message, nit, (mu, nu, rho))

    def _polish(self, prob: _Problem, z: np.ndarray, lo, hi) -> np.ndarray:
        """Minimum-norm Newton steps on the reduced equalities ``F_P = 0`` over the outer
        variables not at a bound (the inner rows are solved exactly each time)."""
        margin = 1e-9
        movable = (z > lo + margin) & (z < hi - margin)
        best = z
        best_norm = np.max(np.abs(prob.eq(z)))
        if not prob.last_ok:
            return z
        prob.strict = True
        try:
            for _ in range(int(self.bp["solver"]["polish_iterations"])):
                if best_norm < 1e-13:
                    break
                jac, res = prob.eq_jac(best), prob.eq(best)
                free, target = movable.copy(), best.copy()
                for _ in range(5):   # a variable the step pushes through a bound stays on it
                    trial = target.copy()
                    rhs = -res - jac[:, ~free] @ (target[~free] - best[~free])
                    trial[free] = best[free] + np.linalg.lstsq(jac[:, free], rhs,
                                                               rcond=None)[0]
                    out = free & ((trial < lo) | (trial > hi))
                    if not out.any():
                        break
                    target[out] = np.clip(trial[out], lo[out], hi[out])
                    free &= ~out
                trial = np.clip(trial, lo, hi)
                norm = np.max(np.abs(prob.eq(trial)))
                if not norm < best_norm:
                    break
                best, best_norm = trial, norm
        except _InnerFailure:
            pass
        finally:
            prob.strict = False
        prob._eval(best)
        return best

    def _result(self, prob: _Problem, z: np.ndarray, sol, elapsed: float) -> FitResult:
        q, a, s = prob._eval(z)[:3]
        lam = self.lambda_from_forces(q, a)
        res, rel = self.residual_terms(q, lam)
        length, _ = kinematics.fibre_kinematics(self.model.kernel, q, np.zeros(self.model.ndof))
        cost = prob.cost_terms(q, a, length)
        x_up = self.model.node_positions_q(q)[self.upper]
        covered = (prob.sigma >= s[0] - 1e-12) & (prob.sigma <= s[-1] + 1e-12)
        dist = polyline_distances(prob.contour[covered], x_up)
        node_dist = float(np.max(polyline_distances(x_up, prob.contour)))
        bones, bad = self.check_plausible(q)
        ineq = prob.ineq(z)
        tol = self.params["equilibrium"]["relative_tolerance"]
        problems = []
        if sol.status not in (0, 1):
            problems.append(f"optimiser: {sol.message}")
        if not prob.last_ok:
            problems.append("inner equilibrium solve did not converge")
        if not rel <= tol:
            problems.append(f"relative equilibrium residual {rel:.2e} > {tol:.0e}")
        if np.min(ineq) < -1e-6:
            problems.append("node ordering/sag constraint violated by "
                            f"{-np.min(ineq):.2e} (mm or mm^2)")
        if bad:
            problems.append(f"implausible bony pose: {', '.join(bad)}")
        success = not problems
        return FitResult(
            success=success, message="converged" if success else "; ".join(problems),
            lam=lam, q=q, contour_rms_m=float(np.sqrt(np.mean(dist ** 2))),
            max_contour_dist_m=float(np.max(dist)), equilibrium_residual_n=res,
            relative_residual=rel, cost_name=prob.cost_name, cost=cost,
            iterations=int(sol.nit), solve_time_s=elapsed, force=a,
            arc_fraction=s / prob.length, node_distance_max=node_dist, bones=bones,
            plausible=not bad, implausible=bad, solver_state=sol.multipliers,
            status="optimal" if success else "failed")
