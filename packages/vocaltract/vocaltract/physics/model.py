"""The model's public API: one factory, one state owner, accessors by name.

>>> model = Model.from_config()                      # 6 x 8 mesh of speaker PB
>>> state = model.rest_state()
>>> lam = model.rest_lengths() - 0.002               # 2 mm of activation everywhere
>>> state = model.step(state, lam)                   # one fixed step of dt
>>> traj = model.simulate(lambda t: lam, duration=0.5)
>>> traj.landmarks["TT"].shape                       # (500, 2), metres
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import optimize

from vocaltract.physics import fem, integrate, kernel, kinematics, linearisation, motion
from vocaltract.physics.bones import HYOID, JAW, points_state, TONGUE
from vocaltract.errors import ConfigError, DivergenceError
from vocaltract.physics.geometry import DEFAULT_MODEL_PATH, load_geometry
from vocaltract.paths import read_yaml

#: Names of the bony degrees of freedom, in Q order after the free tongue nodes.
#: Simulated time (s) of the settling fallback of :meth:`Model.equilibrium`: several times
#: the slowest decay time of the posture modes (~ 0.15 s, ``vocaltract stability``).
SETTLE_S = 1.5
#: Accepted range of a fibre's lambda [1] (:meth:`Model.lambda_range`): at most
#: LAMBDA_MAX_RATIO x its rest length, at least LAMBDA_SATURATED_RATIO x its rest length
#: minus its saturating activation.
LAMBDA_SATURATED_RATIO, LAMBDA_MAX_RATIO = 0.5, 2.0
BONE_DOFS = ("jaw_x0", "jaw_rotation", "hyoid_x", "hyoid_y", "hyoid_angle", "larynx_height")
_ANGLE_DOFS = ("jaw_rotation", "hyoid_angle")
#: Typical magnitudes of the Newton unknowns (finite-difference steps of the Newton matrix).
_TYPICAL_VELOCITY = 0.01          # m/s
_TYPICAL_ANGULAR_VELOCITY = 0.1   # rad/s
_TYPICAL_FORCE = 1.0              # N


def load_parameters(path: Path | str | None = None) -> dict:
    """Parse ``config/model.yaml`` (or ``path``)."""
    return read_yaml(path if path is not None else DEFAULT_MODEL_PATH, "model parameters")


@dataclass(frozen=True)
class State:
    """Everything that determines the future of the system, at time ``t`` (s).

    ``y = [Q, V, F, F']`` (see :mod:`vocaltract.physics.integrate`), ``y_prev`` the previous step
    (BDF2 history), ``order`` 1 right after a (re)start, ``step`` the step index and
    ``hist_l``/``hist_ld`` the reflex-delay ring buffers of fibre lengths (m) and rates (m/s).
    """

    t: float
    y: np.ndarray
    y_prev: np.ndarray
    order: int
    step: int
    hist_l: np.ndarray
    hist_ld: np.ndarray


@dataclass
class Trajectory:
    """Recorded states of :meth:`Model.simulate`: ``t`` (R,) s and ``y`` (R, len(y))."""

    model: "Model"
    t: np.ndarray
    y: np.ndarray
    final: State
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def q(self) -> np.ndarray:
        """Generalised configuration (R, ndof)."""
        return self.y[:, :self.model.ndof]

    @property
    def nodes(self) -> np.ndarray:
        """Tongue node positions (R, N, 2), m."""
        if "nodes" not in self._cache:
            self._cache["nodes"] = np.stack([self.model.node_positions_q(q) for q in self.q])
        return self._cache["nodes"]

    @property
    def landmarks(self) -> dict[str, np.ndarray]:
        """MN, TT, TB, TD positions, each (R, 2), m."""
        if "landmarks" not in self._cache:
            lm = [self.model.landmarks_q(q) for q in self.q]
            self._cache["landmarks"] = {k: np.array([d[k] for d in lm]) for k in lm[0]}
        return self._cache["landmarks"]

    def bones(self) -> dict[str, np.ndarray]:
        """Bony DOF trajectories by name (R,) each (m or rad)."""
        return {name: self.q[:, self.model.kernel.ij + k] for k, name in enumerate(BONE_DOFS)}


class Model:
    """The coupled tongue-jaw-hyoid-larynx model with 36 lambda-controlled macro-fibres.

    Build it with :meth:`from_config`. Work counters of the integrator are attributes:
    ``nfev`` (residual evaluations), ``njev`` (Newton matrix builds), ``nnewton`` (Newton
    iterations) and ``nfail`` (Newton attempts that did not converge with a kept matrix).
    """

    def __init__(self, geometry, params: dict, reflex_delay: bool = True):
        self.geometry = geometry
        self.params = params
        tongue = params["tongue"]
        self.fe = fem.assemble(geometry.nodes, geometry.elements, tongue["youngs_modulus_pa"],
                               tongue["poisson_ratio"], geometry.width,
                               tongue["density_kg_per_m3"], params["gravity_m_per_s2"],
                               tongue["volumetric_integration"], tongue["mass_matrix"])
        self.kernel = kernel.build_kernel(geometry, params, self.fe)
        integ = params["integrator"]
        self.dt = float(integ["dt_s"])
        delay = float(params["muscle"]["reflex_delay_s"]) if reflex_delay else 0.0
        self.delay_steps = int(round(delay / self.dt))
        if abs(self.delay_steps * self.dt - delay) > 1e-9 * max(delay, 1.0):
            raise ConfigError(f"reflex delay {delay} s is not a whole number of steps of "
                              f"dt = {self.dt} s")
        self.max_iter = int(integ["newton_max_iterations"])
        k = self.kernel
        gamma = 2.0 * self.dt / 3.0
        tol_v = np.full(k.ndof, integ["newton_tol_position_m"] / gamma)
        for name in _ANGLE_DOFS:
            tol_v[k.ij + BONE_DOFS.index(name)] = integ["newton_tol_angle_rad"] / gamma
        tol_f = np.full(k.n_fibres, float(integ["newton_tol_force_n"]))
        self.tol = np.concatenate([tol_v, tol_f, tol_f / k.tau])
        typ_v = np.full(k.ndof, _TYPICAL_VELOCITY)
        for name in _ANGLE_DOFS:
            typ_v[k.ij + BONE_DOFS.index(name)] = _TYPICAL_ANGULAR_VELOCITY
        typ_f = np.full(k.n_fibres, _TYPICAL_FORCE)
        self.typical = np.concatenate([typ_v, typ_f, typ_f / k.tau])
        if self.delay_steps > 0:       # Newton's unknown is V alone (see integrate)
            self.tol = self.tol[:k.ndof]
            self.typical = self.typical[:k.ndof]
        # the Newton matrix: dense inverse below integ["newton_envelope_min_dof"] unknowns,
        # envelope LDL^T factor from there on (symmetric: with the reflex delay only)
        self.envelope = (self.delay_steps > 0
                         and self.tol.size >= int(integ["newton_envelope_min_dof"]))
        self._newton = integrate.newton_state(
            self.tol.size, linearisation.newton_pattern(k) if self.envelope else None,
            int(integ["newton_max_broyden_updates"]),
            [linearisation.column_order(k, geometry.cols)])
        self._newton_valid = False
        self._counters = np.zeros(4, np.int64)
        self._q_rest = kernel.rest_configuration(k, geometry)

    @classmethod
    def from_config(cls, rows: int = 6, cols: int = 8, config: Path | str | None = None,
                    geometry_path: Path | str | None = None, reflex_delay: bool = True,
                    overrides: dict | None = None) -> "Model":
        """Build the PB model at mesh resolution ``rows x cols``.

        Parameters
        ----------
        rows, cols : int
            Tongue mesh resolution (6 x 8 is the paper's).
        config : path, optional
            Model parameters (default ``config/model.yaml``).
        geometry_path : path, optional
            PB geometry (default ``data/pb_geometry.yaml``).
        reflex_delay : bool
            False builds the delay-free variant (d = 0 in eq. 1), used as a reference.
        overrides : dict, optional
            Nested dict merged into the parameters, e.g. ``{"tongue": {"rayleigh_beta_s": 0}}``.
        """
        params = load_parameters(config)
        for section, values in (overrides or {}).items():
            if isinstance(values, dict):
                params[section] = {**params[section], **values}
            else:
                params[section] = values
        geometry = load_geometry(rows, cols, geometry_path, model_path=config)
        return cls(geometry, params, reflex_delay)

    # ------------------------------------------------------------------ sizes and names
    @property
    def ndof(self) -> int:
        """Number of generalised coordinates ``Q``."""
        return self.kernel.ndof

    @property
    def fibre_names(self) -> list[str]:
        return [f.name for f in self.geometry.fibres]

    @property
    def fibre_muscles(self) -> list[str]:
        return [f.muscle for f in self.geometry.fibres]

    @property
    def nfev(self) -> int:
        return int(self._counters[0])

    @property
    def njev(self) -> int:
        return int(self._counters[1])

    @property
    def nnewton(self) -> int:
        return int(self._counters[2])

    @property
    def nfail(self) -> int:
        return int(self._counters[3])

    def rest_lengths(self) -> np.ndarray:
        """Fibre lengths (m) in the rest geometry, (n_fibres,)."""
        return self.kernel.l_rest.copy()

    # ------------------------------------------------------------------ states
    def state_from(self, q: np.ndarray, qd: np.ndarray | None = None,
                   force: np.ndarray | None = None, t: float = 0.0) -> State:
        """A state at configuration ``q`` with constant past (history = present).

        ``force`` (n_fibres,) N is the filtered active force (zero rate); default zero.
        """
        k = self.kernel
        q = np.asarray(q, float)
        if q.shape != (k.ndof,):
            raise ValueError(f"q must have shape ({k.ndof},), got {q.shape}")
        qd = np.zeros(k.ndof) if qd is None else np.asarray(qd, float)
        force = np.zeros(k.n_fibres) if force is None else np.asarray(force, float)
        y = np.concatenate([q, qd, force, np.zeros(k.n_fibres)])
        length, rate = kinematics.fibre_kinematics(k, q, qd)
        slots = self.delay_steps + 1
        return State(t=t, y=y, y_prev=y.copy(), order=1, step=0,
                     hist_l=np.tile(length, (slots, 1)), hist_ld=np.tile(rate, (slots, 1)))

    def state_from_nodes(self, nodes: np.ndarray, bones: dict, node_velocities=None,
                         bone_rates: dict | None = None, lambdas=None,
                         tolerance_m: float = 1e-4) -> State:
        """A state from tongue node positions (N, 2) m, row-major, and the bony DOF by name
        (:data:`BONE_DOFS`, m or rad), with optional node velocities (N, 2) m/s and bone
        rates (``name`` keys, m/s or rad/s). Nodes attached to the jaw or hyoid must sit where
        the given bone poses put them (within ``tolerance_m``); their velocities are those of
        the bones. With ``lambdas`` (n_fibres,) m the filtered muscle forces start at their
        static values (eq. 2 at the current lengths), otherwise at zero. Raises ValueError.
        """
        k = self.kernel
        nodes = np.asarray(nodes, float)
        if nodes.shape != (k.n_nodes, 2) or not np.all(np.isfinite(nodes)):
            raise ValueError(f"nodes must be {k.n_nodes} finite (x, y) pairs, got shape "
                             f"{nodes.shape}")
        missing = [name for name in BONE_DOFS if name not in bones]
        if missing:
            raise ValueError(f"bony DOF missing: {missing}")
        values = np.array([bones[name] for name in BONE_DOFS], float)
        rates = np.array([(bone_rates or {}).get(name, 0.0) for name in BONE_DOFS], float)
        vel = np.zeros_like(nodes) if node_velocities is None else \
            np.asarray(node_velocities, float)
        if vel.shape != nodes.shape or not (np.all(np.isfinite(values))
                                            and np.all(np.isfinite(rates))
                                            and np.all(np.isfinite(vel))):
            raise ValueError("node velocities must match the nodes and every value be finite")
        free = k.node_body == TONGUE
        q = np.zeros(k.ndof)
        qd = np.zeros(k.ndof)
        q[:k.ij], qd[:k.ij] = nodes[free].ravel(), vel[free].ravel()
        q[k.ij:], qd[k.ij:] = values, rates
        misfit = np.abs(self.node_positions_q(q) - nodes).max()
        if misfit > tolerance_m:
            raise ValueError(f"the attached nodes are {1e3 * misfit:.3f} mm from where the given "
                             f"jaw and hyoid poses put them (tolerance "
                             f"{1e3 * tolerance_m:.3f} mm)")
        force = None
        if lambdas is not None:
            length, _ = kinematics.fibre_kinematics(k, q, np.zeros(k.ndof))
            force = motion.muscle_drive(k, np.asarray(lambdas, float), length,
                                        np.zeros_like(length))
        return self.state_from(q, qd, force)

    def lambda_range(self) -> tuple[np.ndarray, np.ndarray]:
        """Accepted lambdas (36,) m, low and high: at most ``LAMBDA_MAX_RATIO`` x the rest
        length (slack up to twice the rest length), at least ``LAMBDA_SATURATED_RATIO`` x
        the rest length minus the saturating activation ``ln(1 + f_max / rho) / c`` of
        eq. (2). Below the low end a static fibre's force is ``f_max`` at every length down
        to half its rest length, so lambdas outside the range add nothing (short fibres
        need negative lambdas to reach ``f_max``)."""
        k = self.kernel
        rest = self.rest_lengths()
        saturating = np.log1p(k.f_max / k.rho) / k.c
        return LAMBDA_SATURATED_RATIO * rest - saturating, LAMBDA_MAX_RATIO * rest

    def rest_state(self) -> State:
        """The rest geometry, at rest, with no muscle force, at t = 0."""
        return self.state_from(self._q_rest)

    def rest_configuration(self) -> np.ndarray:
        """``Q`` of the rest geometry (ndof,)."""
        return self._q_rest.copy()

    # ------------------------------------------------------------------ integration
    def _check_lambdas(self, lambdas: np.ndarray) -> np.ndarray:
        lambdas = np.asarray(lambdas, float)
        if lambdas.ndim != 2 or lambdas.shape[1] != self.kernel.n_fibres:
            raise ValueError(f"lambdas must have shape (steps, {self.kernel.n_fibres}), "
                             f"got {lambdas.shape}")
        if not np.isfinite(lambdas).all():
            raise ValueError("lambdas must be finite")
        return lambdas

    def advance(self, state: State, lambdas: np.ndarray, record_every: int = 0):
        """Integrate ``len(lambdas)`` steps (lambda (steps, n_fibres) m, one per step end).

        Returns the final :class:`State` and the recorded ``y`` every ``record_every``
        steps (an empty array for 0). Raises :class:`DivergenceError` (state untouched)
        if a step goes non-finite or Newton fails with a fresh matrix.
        """
        lambdas = self._check_lambdas(lambdas)
        steps = lambdas.shape[0]
        every = record_every if record_every > 0 else steps + 1
        out = np.empty((steps // every, state.y.size))
        hist_l, hist_ld = state.hist_l.copy(), state.hist_ld.copy()
        try:
            if not self._newton_valid:
                self._rebuild_newton_matrix(state, lambdas[0])
            y, y_prev, order, done, status = integrate.run(
                self.kernel, state.y, state.y_prev, state.order, self.dt, lambdas, hist_l,
                hist_ld, state.step, self.delay_steps, self._newton, self.tol, self.typical,
                self.max_iter, self._counters, every, out)
        except np.linalg.LinAlgError as exc:      # singular Newton matrix
            self._newton_valid = False
            raise DivergenceError(f"singular Newton matrix after t = {state.t:.4f} s: "
                                  f"{exc}") from exc
        if status != integrate.OK:
            t_fail = state.t + (done + 1) * self.dt
            what = "non-finite state" if status == integrate.NON_FINITE else \
                "Newton iteration did not converge"
            self._newton_valid = False
            raise DivergenceError(f"{what} at t = {t_fail:.4f} s (step {state.step + done + 1})")
        final = State(t=state.t + steps * self.dt, y=y, y_prev=y_prev, order=order,
                      step=state.step + steps, hist_l=hist_l, hist_ld=hist_ld)
        return final, out

    def forget_newton_matrix(self) -> None:
        """Make the next :meth:`advance` start from a Newton matrix built at its state
        instead of the one kept from earlier steps (the result then depends on the state
        alone, e.g. for finite differences of the step map)."""
        self._newton_valid = False

    def _rebuild_newton_matrix(self, state: State, lam: np.ndarray) -> None:
        k = self.kernel
        n = k.ndof
        gamma = self.dt if state.order == 1 else 2.0 * self.dt / 3.0
        integrate.rebuild(
            k, self._newton, state.y[n:n + self.tol.size], state.y, gamma, lam,
            state.hist_l[0], state.hist_ld[0], self.delay_steps > 0, state.y[2 * n:],
            self.typical)
        self._newton.eta[0] = 1.0          # the stopping rule starts without memory
        self._newton_valid = True
        self._counters[1] += 1

    def step(self, state: State, lambdas: np.ndarray) -> State:
        """One step of ``dt`` with threshold lengths ``lambdas`` (n_fibres,) m."""
        final, _ = self.advance(state, np.asarray(lambdas, float)[None, :])
        return final

    def simulate(self, lambda_of_t, duration: float, state: State | None = None,
                 record_every: int = 1) -> Trajectory:
        """Integrate for ``duration`` s under ``lambda_of_t``.

        ``lambda_of_t`` is a callable ``t -> (n_fibres,)`` (evaluated at each step's end
        time, so the input is held on the step grid), or an array (steps, n_fibres).
        Records the state every ``record_every`` steps.
        """
        state = self.rest_state() if state is None else state
        steps = int(round(duration / self.dt))
        times = state.t + self.dt * np.arange(1, steps + 1)
        if callable(lambda_of_t):
            lambdas = np.array([lambda_of_t(t) for t in times], float)
        else:
            lambdas = np.asarray(lambda_of_t, float)
        final, out = self.advance(state, lambdas, record_every)
        return Trajectory(self, times[record_every - 1::record_every][:len(out)], out, final)

    # ------------------------------------------------------------------ statics
    def static_forces(self, q: np.ndarray, lambdas: np.ndarray) -> np.ndarray:
        """Generalised force (ndof,) at rest in ``q`` with static muscle forces of ``lambdas``.

        At equilibrium ``l`` is constant, so eq. (1) gives ``A = [l(q) - lambda]^+`` and the
        filtered force equals eq. (2).
        """
        k = self.kernel
        zero = np.zeros(k.ndof)
        length, _ = kinematics.fibre_kinematics(k, q, zero)
        drive = motion.muscle_drive(k, np.asarray(lambdas, float), length, np.zeros_like(length))
        gen, _, _ = motion.forces(k, q, zero, drive, True, True)
        return gen

    def equilibrium(self, lambdas: np.ndarray, q0: np.ndarray | None = None,
                    tol: float = 1e-10) -> State:
        """Static equilibrium configuration for ``lambdas`` (n_fibres,) m.

        Solves ``G(Q) - J_l^T f_m + J^T f_c = 0`` with scipy's MINPACK ``hybr`` from ``q0``
        (default: rest); if that stalls, from where the dynamics settle in ``SETTLE_S``
        with the lambdas held. Raises :class:`DivergenceError` if it does not converge.
        """
        lambdas = np.asarray(lambdas, float)
        q0 = self._q_rest if q0 is None else np.asarray(q0, float)
        sol = optimize.root(lambda q: self.static_forces(q, lambdas), q0, method="hybr",
                            tol=tol)
        resid = np.max(np.abs(self.static_forces(sol.x, lambdas)))
        if not sol.success and resid > 1e-6:
            # far from q0 (or with several equilibria) hybr can stall; the damped dynamics
            # with the lambdas held settle on a stable equilibrium, which hybr then refines
            q1 = self.simulate(lambda t: lambdas, SETTLE_S, state=self.state_from(q0),
                               record_every=int(round(SETTLE_S / self.dt))).final.y[:self.ndof]
            sol = optimize.root(lambda q: self.static_forces(q, lambdas), q1, method="hybr",
                                tol=tol)
            resid = np.max(np.abs(self.static_forces(sol.x, lambdas)))
        if not sol.success and resid > 1e-6:
            raise DivergenceError(f"static equilibrium not found: {sol.message} "
                                  f"(max residual {resid:.3e} N)")
        length, _ = kinematics.fibre_kinematics(self.kernel, sol.x, np.zeros(self.ndof))
        drive = motion.muscle_drive(self.kernel, lambdas, length, np.zeros_like(length))
        return self.state_from(sol.x, force=drive)

    # ------------------------------------------------------------------ accessors
    def node_positions_q(self, q: np.ndarray) -> np.ndarray:
        """Tongue node positions (N, 2) m, row-major (index = row * cols + col)."""
        x, _, _ = kinematics.node_states(self.kernel, q, np.zeros_like(q))
        return x

    def node_positions(self, state: State) -> np.ndarray:
        return self.node_positions_q(state.y[:self.ndof])

    def node_velocities(self, state: State) -> np.ndarray:
        """Tongue node velocities (N, 2) m/s."""
        n = self.ndof
        _, v, _ = kinematics.node_states(self.kernel, state.y[:n], state.y[n:2 * n])
        return v

    def landmarks_q(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """MN (jaw incisor tip), TT, TB, TD (upper-surface nodes) positions (2,) m."""
        k = self.kernel
        x = self.node_positions_q(q)
        out = {"MN": kinematics.jaw_point(k, q, np.asarray(self.geometry.jaw_mn, float) - k.c0)}
        for name, node in self.geometry.landmark_nodes.items():
            out[name] = x[node].copy()
        return out

    def landmarks(self, state: State) -> dict[str, np.ndarray]:
        return self.landmarks_q(state.y[:self.ndof])

    def bone_points(self, bones: dict, body: str, rest_points: np.ndarray) -> np.ndarray:
        """Where points fixed to a bone are when the bones have the given pose.

        The rigid motion is the model's own (:func:`~vocaltract.physics.bones.points_state`,
        Sec. I B): a jaw
        point with rest position ``c0 + r`` is at ``c(x0) + R(alpha_j) r`` (the condyle on
        its articular surface), a hyoid point with rest position ``G0 + r`` at
        ``x_Gh + R(alpha_h) r``.

        Parameters
        ----------
        bones : dict
            The bony DOF by name (:data:`BONE_DOFS`, m or rad), e.g. an ArticulatorState's
            fields; only the moving body's DOF are read.
        body : {"jaw", "hyoid"}
        rest_points : ndarray, shape (P, 2)
            The points' rest positions (m), e.g. ``geometry.jaw_outline``.

        Returns
        -------
        ndarray, shape (P, 2)
            Their positions (m), model frame.
        """
        k = self.kernel
        code = {"jaw": JAW, "hyoid": HYOID}[body]
        pts = np.asarray(rest_points, float).reshape(-1, 2)
        q = self._q_rest.copy()
        q[k.ij:] = [bones[name] for name in BONE_DOFS]
        origin = k.c0 if code == JAW else k.g0
        p, _, _, _, _, _ = points_state(
            k, np.full(len(pts), code, np.int64), np.zeros(len(pts), np.int64),
            pts - origin, q, np.zeros(k.ndof))
        return p

    def bones(self, state: State) -> dict[str, float]:
        """Bony DOF and their rates by name: m, rad, m/s, rad/s."""
        k, n = self.kernel, self.ndof
        out = {}
        for i, name in enumerate(BONE_DOFS):
            out[name] = float(state.y[k.ij + i])
            out[name + "_rate"] = float(state.y[n + k.ij + i])
        return out

    def fibre_paths(self, state: State) -> list[np.ndarray]:
        """Each fibre's chain of points (P_i, 2), m, in the current configuration."""
        n = self.ndof
        points = kinematics.fibre_points(self.kernel, state.y[:n], state.y[n:2 * n])[0]
        ptr = self.kernel.fib_ptr
        return [points[ptr[i]:ptr[i + 1]] for i in range(len(ptr) - 1)]

    def contact_forces(self, state: State) -> np.ndarray:
        """Palate contact force on each node (N, 2), N."""
        x = self.node_positions(state)
        fc = np.zeros_like(x)
        motion.contact_nodal(self.kernel, x, fc)
        return fc

    def delayed_kinematics(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """The fibres' lengths (m) and lengthening rates (m/s), (n_fibres,) each, one reflex
        delay before ``state`` (its history's ring buffers; eq. (1)'s ``l(t - d)``)."""
        slot = (state.step - self.delay_steps) % (self.delay_steps + 1)
        return state.hist_l[slot], state.hist_ld[slot]

    def observables(self, state: State, lambdas: np.ndarray) -> dict[str, np.ndarray]:
        """Everything a state shows, in one compiled call (:func:`motion.observables`):
        ``nodes``, ``node_velocities`` (N, 2) m, m/s; ``contact_forces`` (N, 2) N; ``MN``
        (2,) m; and per fibre ``lambda``, ``length``, ``rate``, ``activation`` (m, m/s)
        and ``force`` (N), the activation from the lengths and rates one reflex delay ago
        (the model's history)."""
        k, n = self.kernel, self.ndof
        force_state = state.y[2 * n:2 * n + k.n_fibres]
        l_del, ld_del = self.delayed_kinematics(state)
        lambdas = np.asarray(lambdas, float)
        x, v, fc, mn, length, rate, act, tension = motion.observables(
            k, state.y[:n], state.y[n:2 * n], force_state, l_del, ld_del, lambdas,
            self.delay_steps > 0,
            np.asarray(self.geometry.jaw_mn, float) - k.c0)
        return {"nodes": x, "node_velocities": v, "contact_forces": fc, "MN": mn,
                "lambda": lambdas.copy(), "length": length, "rate": rate, "activation": act,
                "force": tension}

    def muscle_state(self, state: State, lambdas: np.ndarray) -> dict[str, np.ndarray]:
        """Per-fibre lambda, length, lengthening rate, activation (m) and force (N)."""
        out = self.observables(state, lambdas)
        return {name: out[name] for name in ("lambda", "length", "rate", "activation",
                                             "force")}
