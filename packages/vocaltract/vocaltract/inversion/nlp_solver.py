"""The casadi bindings of the frame program (:class:`vocaltract.inversion.fit_nlp.FrameNLP`):
:class:`Solver`, a casadi ``nlpsol`` (IPOPT, or casadi's SQP with a QP solver) whose model
functions are the program's numpy/numba evaluations wrapped as casadi callbacks, with its
sparse exact first derivatives and the exact Hessian of the Lagrangian.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time

import numpy as np

from vocaltract.inversion.fit_nlp import FrameNLP, Sparse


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
    """The casadi ``nlpsol`` of a :class:`FrameNLP` with the derivatives of its module
    docstring (:mod:`vocaltract.inversion.fit_nlp`): ``name`` "ipopt" (exact Hessian or
    ``hessian: limited-memory``) or "sqpmethod" (casadi's SQP with a QP solver);
    ``options`` for casadi/the solver (dotted ``ipopt.*`` keys for IPOPT). The functions are
    built once; :meth:`solve` takes the bounds and the start point of each frame."""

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
