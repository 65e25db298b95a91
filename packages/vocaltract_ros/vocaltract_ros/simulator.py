"""Simulator node: integrates the tongue-jaw-hyoid-larynx model and publishes its state.

A dedicated thread (not a ROS timer per step) advances :class:`vocaltract.model.Model` in
chunks of one publish period (``model.advance`` with the held lambda: a zero-order hold on
the integrator's step grid), waits until the chunk's end is due on the wall clock
(``real_time_factor``; 0 = as fast as possible) and then publishes, stamped with the
simulation time at the end of the chunk:

- ``/clock`` (rosgraph_msgs/Clock), once per publish period;
- ``articulator_state``, ``mesh_state``, ``muscle_state`` (vocaltract_msgs) every publish
  period;
- ``markers`` (visualization_msgs/MarkerArray, frame ``vocaltract``) every marker period;
- ``diagnostics`` (diagnostic_msgs/DiagnosticArray) about every second of wall time, and a
  log line every 5 s.

Input: ``lambda`` (vocaltract_msgs/Lambda), one threshold length per macro-fibre. The last
valid message stays in force until the next one (or a reset); it takes effect at the start
of the next chunk (at most one publish period later; the message stamp is not used). Until
the first one arrives lambda = rest lengths + ``initial_lambda_offset_m``. A message is
rejected (throttled warning, the previous input stays in force) if its fibre names are not
the model's fibres, each once (any order), if the lengths differ, if a value is not finite
or if a value lies outside [LAMBDA_MIN_RATIO, LAMBDA_MAX_RATIO] x the fibre's rest length.
The ``commands`` input (six commands + cocontraction) is not handled yet: it needs the
command basis, which does not exist yet.

Time: simulation time starts at 0 when the node starts and never jumps back. ``~/reset``
(std_srvs/Trigger) puts the model back in the rest state with the initial lambda, and the
simulation time continues from where it was (so use_sim_time nodes see no clock jump); the
rest state is published at once with the current stamp. ``~/pause`` and ``~/resume``
(std_srvs/Trigger) stop and restart the integration (and ``/clock``).

Divergence: if a chunk raises :class:`vocaltract.errors.DivergenceError`, the node logs an
error with a summary of the last good state, resets to rest as ``~/reset`` does, keeps
running and counts it in the diagnostics.

Run::

    simulator --ros-args --params-file config/simulator.yaml
"""

import array
import sys
import threading
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Vector3
import numpy as np
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import ColorRGBA, Header
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray
from vocaltract.errors import DivergenceError, VocalTractError
from vocaltract.model import Model
from vocaltract_msgs.msg import ArticulatorState, Lambda, MeshState, MuscleState
from vocaltract_ros import topics
from vocaltract_ros.spin import spin_node

#: Frame of every published state and marker (the model frame: x anterior, y superior).
FRAME_ID = 'vocaltract'
#: Start configurations known to the node.
START_CONFIGURATIONS = ('rest',)
#: Accepted lambda range, as multiples of each fibre's rest length [1].
LAMBDA_MIN_RATIO, LAMBDA_MAX_RATIO = 0.2, 2.0
#: Default publish rate of the state topics [Hz] and of the markers [Hz].
DEFAULT_PUBLISH_RATE_HZ = 200.0
DEFAULT_MARKER_RATE_HZ = 20.0
#: Default lambda offset from the rest lengths before the first Lambda message [m]
#: (-2 mm: every fibre slightly active, as in the core's examples).
DEFAULT_LAMBDA_OFFSET_M = -0.002
#: Largest accepted |initial_lambda_offset_m| [m] and real_time_factor [1].
MAX_LAMBDA_OFFSET_M = 0.05
MAX_REAL_TIME_FACTOR = 100.0
#: Relative tolerance of "a whole number of steps" [1].
WHOLE_TOLERANCE = 1e-9
#: When the paced loop lags the wall clock by more than this, it stops trying to catch up
#: (the lag is dropped, so the simulation does not run in a burst) [s of wall time].
MAX_LAG_S = 0.25
#: Diagnostics period [s, wall] and log period [diagnostics periods].
DIAGNOSTICS_PERIOD_S = 1.0
LOG_EVERY = 5
#: Warm-up steps in the constructor (compiles the numba kernels on a cold cache) [1].
WARMUP_STEPS = 2
#: Throttle of the warnings about rejected Lambda messages [s].
WARN_THROTTLE_S = 2.0
#: History depth of the publishers and of the lambda subscription [messages].
QOS_DEPTH = 10
#: Marker line width [m] and sphere diameter [m].
LINE_WIDTH_M = 0.0005
SPHERE_DIAMETER_M = 0.004


class SimulatorError(VocalTractError):
    """The simulator cannot start (invalid parameters)."""


def _f64(values):
    """Fast float64[] field value from an array-like."""
    return array.array('d', np.ascontiguousarray(values, dtype=np.float64).tobytes())


def _stamp(ns):
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _whole(ratio):
    """The integer nearest to ``ratio`` if ``ratio`` is one (relative tolerance), else 0."""
    n = round(ratio)
    return n if n >= 1 and abs(ratio - n) <= WHOLE_TOLERANCE * n else 0


def _colour(r, g, b, a=1.0):
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


class Simulator(Node):
    """Integrates the model at its fixed step and publishes its state (module docstring).

    Parameters (ROS)
    ----------------
    dt_s : float
        Integrator step [s] (read-only): the model's (``config/model.yaml``); another value
        is refused.
    real_time_factor : float
        Simulation seconds per wall second [1]: 1 = real time, 0.5 = half speed, 0 = as fast
        as possible. May be changed at runtime.
    publish_rate_hz : float
        Rate of ``/clock`` and the state topics, in simulation time [Hz] (read-only); its
        period must be a whole number of steps.
    marker_rate_hz : float
        Rate of ``markers`` in simulation time [Hz] (read-only); its period must be a whole
        number of publish periods.
    initial_lambda_offset_m : float
        lambda = rest lengths + this until a Lambda message arrives, and after a reset [m]
        (read-only).
    start_configuration : str
        State at start and after a reset (read-only): ``rest``.

    Parameters
    ----------
    model : vocaltract.model.Model, optional
        The model to integrate; default ``Model.from_config()``.
    **kwargs
        Passed to :class:`rclpy.node.Node`.

    Raises
    ------
    SimulatorError
        Invalid parameters.
    """

    def __init__(self, model=None, **kwargs):
        super().__init__('simulator', **kwargs)
        self._model = Model.from_config() if model is None else model
        self.add_on_set_parameters_callback(self._on_set_parameters)
        try:
            self._declare_parameters()
            self._check_parameters()
        except (InvalidParameterValueException, SimulatorError) as err:
            self.get_logger().error(str(err))
            Node.destroy_node(self)
            raise SimulatorError(str(err)) from err
        model = self._model
        self._rest_lengths = model.rest_lengths()
        self._fibre_names = list(model.fibre_names)
        self._fibre_index = {name: i for i, name in enumerate(self._fibre_names)}
        self._muscle_names = list(model.fibre_muscles)
        self._initial_lambda = self._rest_lengths + \
            self.get_parameter('initial_lambda_offset_m').value
        self._edges = self._mesh_edges(model.geometry.elements)
        self._fmax = np.asarray(model.geometry.fibre_f_max, float)
        self._warm_up()

        # Shared between the loop thread and the executor's callbacks, under _lock.
        self._lock = threading.Condition()
        self._lambda = self._initial_lambda.copy()
        self._paused = False
        self._reset_requested = 0
        self._resets_done = 0
        self._stop = False
        self._sim_ns = 0
        self._stats = dict(steps=0, compute_s=0.0, max_step_s=0.0, deadline_misses=0,
                           divergences=0, lambda_rejected=0, lambda_accepted=0)
        self._window = (time.monotonic(), 0, 0, 0.0, 0.0)  # wall, sim_ns, steps, compute, max
        self._diagnostics_count = 0
        self._rtf = self.get_parameter('real_time_factor').value

        self._pub_clock = self.create_publisher(ClockMsg, topics.CLOCK, QOS_DEPTH)
        self._pub_articulators = self.create_publisher(ArticulatorState,
                                                       topics.ARTICULATOR_STATE, QOS_DEPTH)
        self._pub_mesh = self.create_publisher(MeshState, topics.MESH_STATE, QOS_DEPTH)
        self._pub_muscles = self.create_publisher(MuscleState, topics.MUSCLE_STATE, QOS_DEPTH)
        self._pub_markers = self.create_publisher(MarkerArray, topics.MARKERS, QOS_DEPTH)
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                      QOS_DEPTH)
        self._sub_lambda = self.create_subscription(Lambda, topics.LAMBDA, self._on_lambda,
                                                    QOS_DEPTH)
        self._srv_reset = self.create_service(Trigger, '~/reset', self._on_reset)
        self._srv_pause = self.create_service(Trigger, '~/pause', self._on_pause)
        self._srv_resume = self.create_service(Trigger, '~/resume', self._on_resume)
        self._diagnostics_timer = self.create_timer(
            DIAGNOSTICS_PERIOD_S, self._publish_diagnostics,
            clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._thread = threading.Thread(target=self._run, name='simulator_loop', daemon=True)
        self._thread.start()
        self.get_logger().info(
            f'simulating at dt = {model.dt * 1e3:g} ms, real_time_factor = {self._rtf:g}, '
            f'publishing every {self._steps_per_publish} steps '
            f'({self.get_parameter("publish_rate_hz").value:g} Hz), markers every '
            f'{self._publishes_per_marker} publish periods')

    # -- parameters ---------------------------------------------------------------------

    def _declare_parameters(self):
        def descriptor(description, read_only=True, low=None, high=None):
            ranges = {}
            if low is not None:
                ranges['floating_point_range'] = [FloatingPointRange(from_value=low,
                                                                     to_value=high)]
            return ParameterDescriptor(description=description, read_only=read_only,
                                       **ranges)

        self.declare_parameter('dt_s', self._model.dt, descriptor(
            'Integrator step [s], from config/model.yaml; another value is refused'))
        self.declare_parameter('real_time_factor', 1.0, descriptor(
            'Simulation seconds per wall second [1]: 1 real time, 0 as fast as possible',
            read_only=False, low=0.0, high=MAX_REAL_TIME_FACTOR))
        self.declare_parameter('publish_rate_hz', DEFAULT_PUBLISH_RATE_HZ, descriptor(
            'Rate of /clock and the state topics in simulation time [Hz]; the period must be '
            'a whole number of steps', low=0.1, high=1e6))
        self.declare_parameter('marker_rate_hz', DEFAULT_MARKER_RATE_HZ, descriptor(
            'Rate of markers in simulation time [Hz]; the period must be a whole number of '
            'publish periods', low=0.01, high=1e6))
        self.declare_parameter('initial_lambda_offset_m', DEFAULT_LAMBDA_OFFSET_M, descriptor(
            'lambda = rest lengths + this before the first Lambda message and after a '
            'reset [m]', low=-MAX_LAMBDA_OFFSET_M, high=MAX_LAMBDA_OFFSET_M))
        self.declare_parameter('start_configuration', 'rest', descriptor(
            f'State at start and after a reset: {" | ".join(START_CONFIGURATIONS)}'))

    def _check_parameters(self):
        """Cross-checks of the read-only parameters; raises SimulatorError."""
        dt = self._model.dt
        dt_s = self.get_parameter('dt_s').value
        if abs(dt_s - dt) > WHOLE_TOLERANCE * dt:
            raise SimulatorError(f'dt_s = {dt_s:g} s differs from the model\'s step '
                                 f'{dt:g} s (config/model.yaml integrator.dt_s); change it '
                                 f'there')
        rate = self.get_parameter('publish_rate_hz').value
        self._steps_per_publish = _whole(1.0 / (rate * dt))
        if not self._steps_per_publish:
            raise SimulatorError(
                f'publish_rate_hz = {rate:g} Hz: its period {1.0 / rate:g} s is not a whole '
                f'number of steps of dt = {dt:g} s')
        marker_rate = self.get_parameter('marker_rate_hz').value
        self._publishes_per_marker = _whole(rate / marker_rate)
        if not self._publishes_per_marker:
            raise SimulatorError(
                f'marker_rate_hz = {marker_rate:g} Hz: its period {1.0 / marker_rate:g} s is '
                f'not a whole number of publish periods of {1.0 / rate:g} s '
                f'(publish_rate_hz = {rate:g} Hz)')
        start = self.get_parameter('start_configuration').value
        if start not in START_CONFIGURATIONS:
            raise SimulatorError(f'start_configuration must be one of '
                                 f'{", ".join(START_CONFIGURATIONS)}, got {start!r}')

    def _on_set_parameters(self, parameters):
        for param in parameters:
            if param.name == 'real_time_factor':
                # The range is checked by the descriptor; the loop re-anchors its pacing.
                self._rtf = float(param.value)
        return SetParametersResult(successful=True)

    # -- set-up -------------------------------------------------------------------------

    def _warm_up(self):
        """Run every compiled kernel once, so the first chunk does not stall the loop."""
        self.get_logger().info('compiling the model kernels (numba; 30-60 s on a cold '
                               'cache)...')
        start = time.monotonic()
        state = self.start_state()
        state, _ = self._model.advance(state, np.tile(self._initial_lambda,
                                                      (WARMUP_STEPS, 1)))
        self._state_messages(state, self._initial_lambda, 0)
        self._markers(state, self._initial_lambda, 0)
        self.get_logger().info(f'model ready ({time.monotonic() - start:.1f} s)')

    def start_state(self):
        """The state at start and after a reset (``start_configuration``)."""
        return self._model.rest_state()

    @staticmethod
    def _mesh_edges(elements):
        """Unique node pairs (E, 2) of the element edges."""
        edges = set()
        for element in np.asarray(elements, int):
            for a, b in zip(element, np.roll(element, -1)):
                edges.add((min(a, b), max(a, b)))
        return np.array(sorted(edges), int)

    # -- inputs (executor threads) --------------------------------------------------------

    def _reject(self, why):
        with self._lock:
            self._stats['lambda_rejected'] += 1
        self.get_logger().warning(f'lambda message rejected ({why}); the previous input '
                                  f'stays in force', throttle_duration_sec=WARN_THROTTLE_S)

    def _on_lambda(self, msg):
        names, values = list(msg.fibre_names), np.asarray(msg.lambda_m, float)
        n = len(self._fibre_names)
        if len(values) != n or len(names) != n:
            self._reject(f'{len(names)} fibre names and {len(values)} values, expected {n} '
                         f'of each')
            return
        index = [self._fibre_index.get(name, -1) for name in names]
        if -1 in index or len(set(index)) != n:
            unknown = [name for name, i in zip(names, index) if i < 0]
            self._reject(f'fibre names are not the model\'s fibres each once'
                         f'{": unknown " + ", ".join(unknown) if unknown else ""}')
            return
        lam = np.empty(n)
        lam[index] = values
        if not np.all(np.isfinite(lam)):
            self._reject('a value is not finite')
            return
        low, high = LAMBDA_MIN_RATIO * self._rest_lengths, LAMBDA_MAX_RATIO * self._rest_lengths
        outside = np.flatnonzero((lam < low) | (lam > high))
        if outside.size:
            i = outside[0]
            self._reject(f'{self._fibre_names[i]} = {lam[i]:.6g} m is outside '
                         f'[{LAMBDA_MIN_RATIO:g}, {LAMBDA_MAX_RATIO:g}] x its rest length '
                         f'{self._rest_lengths[i]:.6g} m')
            return
        with self._lock:
            self._lambda = lam
            self._stats['lambda_accepted'] += 1

    def _on_reset(self, request, response):
        with self._lock:
            self._reset_requested += 1
            target = self._reset_requested
            self._lock.notify_all()
            done = self._lock.wait_for(lambda: self._resets_done >= target or self._stop,
                                       timeout=5.0)
            sim_s = self._sim_ns * 1e-9
        response.success = bool(done) and not self._stop
        response.message = (f'reset to {self.get_parameter("start_configuration").value} at '
                            f'simulation time {sim_s:.3f} s (the time continues)'
                            if response.success else 'the simulation loop did not answer')
        self.get_logger().info(response.message)
        return response

    def _on_pause(self, request, response):
        with self._lock:
            was = self._paused
            self._paused = True
            self._lock.notify_all()
            sim_s = self._sim_ns * 1e-9
        response.success = True
        response.message = f'{"already " if was else ""}paused at {sim_s:.3f} s'
        self.get_logger().info(response.message)
        return response

    def _on_resume(self, request, response):
        with self._lock:
            was = self._paused
            self._paused = False
            self._lock.notify_all()
            sim_s = self._sim_ns * 1e-9
        response.success = True
        response.message = f'resumed at {sim_s:.3f} s' if was else \
            f'not paused (at {sim_s:.3f} s)'
        self.get_logger().info(response.message)
        return response

    # -- the simulation loop (its own thread) ---------------------------------------------

    @property
    def simulation_time_ns(self):
        """Simulation time of the last published state [ns]."""
        return self._sim_ns

    def _run(self):
        try:
            self._loop()
        except Exception as err:  # noqa: B902 - a publish after shutdown raises RCLError
            if self._stop or not self.context.ok():
                return  # SIGINT shut the context down before destroy_node() stopped us
            self.get_logger().fatal(f'the simulation loop stopped: {err!r}')
            raise

    def _loop(self):
        model = self._model
        steps = self._steps_per_publish
        dt_ns = round(model.dt * 1e9)
        state = self.start_state()
        sim_ns = 0
        publish_count = 0
        anchor = None  # (wall time [s], sim_ns, rtf) of the pacing origin
        self._publish_state(state, self._lambda, sim_ns, markers=True)
        while True:
            with self._lock:
                while self._paused and not self._stop and \
                        self._reset_requested == self._resets_done:
                    anchor = None
                    self._lock.wait()
                if self._stop:
                    return
                reset = self._reset_requested != self._resets_done
                if reset:
                    self._lambda = self._initial_lambda.copy()
                lam = self._lambda
                rtf = self._rtf
            if reset:
                state = self.start_state()
                self._publish_state(state, lam, sim_ns, markers=True)
                with self._lock:
                    self._resets_done = self._reset_requested
                    self._lock.notify_all()
                continue
            start = time.perf_counter()
            try:
                new_state, _ = model.advance(state, np.tile(lam, (steps, 1)))
            except DivergenceError as err:
                self._diverged(err, state, lam, sim_ns)
                state = self.start_state()
                with self._lock:
                    self._lambda = self._initial_lambda.copy()
                    self._stats['divergences'] += 1
                self._publish_state(state, self._initial_lambda, sim_ns, markers=True)
                anchor = None
                continue
            compute = time.perf_counter() - start
            state = new_state
            sim_ns += steps * dt_ns
            with self._lock:
                stats = self._stats
                stats['steps'] += steps
                stats['compute_s'] += compute
                stats['max_step_s'] = max(stats['max_step_s'], compute / steps)
            if rtf > 0.0:
                now = time.monotonic()
                if anchor is None or anchor[2] != rtf:
                    anchor = (now - compute, sim_ns - steps * dt_ns, rtf)
                due = anchor[0] + (sim_ns - anchor[1]) * 1e-9 / rtf
                if now > due:
                    with self._lock:
                        self._stats['deadline_misses'] += 1
                    if now - due > MAX_LAG_S:
                        anchor = (now, sim_ns, rtf)  # give up catching up
                else:
                    with self._lock:  # a sleep that a stop interrupts
                        self._lock.wait_for(lambda: self._stop, timeout=due - now)
            else:
                anchor = None
            publish_count += 1
            self._publish_state(state, lam, sim_ns,
                                markers=publish_count % self._publishes_per_marker == 0)

    def _diverged(self, err, state, lam, sim_ns):
        model = self._model
        bones = model.bones(state)
        landmarks = model.landmarks(state)
        offset = lam - self._rest_lengths
        self.get_logger().error(
            f'divergence at simulation time {sim_ns * 1e-9:.3f} s: {err}; last good state: '
            f'jaw_rotation {bones["jaw_rotation"]:.4f} rad, hyoid ({bones["hyoid_x"]:.4f}, '
            f'{bones["hyoid_y"]:.4f}) m, larynx {bones["larynx_height"]:.4f} m, TT '
            f'({landmarks["TT"][0]:.4f}, {landmarks["TT"][1]:.4f}) m, TD '
            f'({landmarks["TD"][0]:.4f}, {landmarks["TD"][1]:.4f}) m, lambda - rest in '
            f'[{offset.min() * 1e3:.2f}, {offset.max() * 1e3:.2f}] mm; resetting to '
            f'{self.get_parameter("start_configuration").value}')

    def _publish_state(self, state, lam, sim_ns, markers):
        with self._lock:
            self._sim_ns = sim_ns
        stamp = _stamp(sim_ns)
        self._pub_clock.publish(ClockMsg(clock=stamp))
        for publisher, msg in zip((self._pub_articulators, self._pub_mesh, self._pub_muscles),
                                  self._state_messages(state, lam, sim_ns)):
            publisher.publish(msg)
        if markers:
            self._pub_markers.publish(self._markers(state, lam, sim_ns))

    # -- messages -------------------------------------------------------------------------

    def _state_messages(self, state, lam, sim_ns):
        """(ArticulatorState, MeshState, MuscleState) of ``state`` at ``sim_ns``."""
        model = self._model
        header = Header(stamp=_stamp(sim_ns), frame_id=FRAME_ID)
        bones = model.bones(state)
        landmarks = model.landmarks(state)
        articulators = ArticulatorState(
            header=header, **bones,
            **{name.lower(): Point(x=float(p[0]), y=float(p[1]))
               for name, p in landmarks.items()})
        x, v = model.node_positions(state), model.node_velocities(state)
        geometry = model.geometry
        mesh = MeshState(header=header, rows=geometry.rows, cols=geometry.cols,
                         x=_f64(x[:, 0]), y=_f64(x[:, 1]), vx=_f64(v[:, 0]), vy=_f64(v[:, 1]),
                         contact_force=_f64(np.hypot(*model.contact_forces(state).T)))
        ms = model.muscle_state(state, lam)
        muscles = MuscleState(header=header, fibre_names=self._fibre_names,
                              muscle_names=self._muscle_names, lambda_m=_f64(ms['lambda']),
                              length=_f64(ms['length']), lengthening_rate=_f64(ms['rate']),
                              activation=_f64(ms['activation']), force=_f64(ms['force']))
        return articulators, mesh, muscles

    def _markers(self, state, lam, sim_ns):
        """MarkerArray: tongue mesh, palate, jaw/hyoid/larynx spheres, fibres by force."""
        model = self._model
        header = Header(stamp=_stamp(sim_ns), frame_id=FRAME_ID)

        def marker(ns, kind, points=(), colour=(1.0, 1.0, 1.0)):
            m = Marker(header=header, ns=ns, id=0, type=kind, action=Marker.ADD,
                       points=[Point(x=float(p[0]), y=float(p[1])) for p in points],
                       color=_colour(*colour))
            m.pose.orientation.w = 1.0
            m.scale = Vector3(x=LINE_WIDTH_M)
            return m

        x = model.node_positions(state)
        tongue = marker('tongue', Marker.LINE_LIST, x[self._edges.ravel()], (0.9, 0.4, 0.4))
        palate = marker('palate', Marker.LINE_STRIP, model.geometry.palate, (0.8, 0.8, 0.8))
        bones = model.bones(state)
        centres = {'jaw': model.landmarks(state)['MN'],
                   'hyoid': (bones['hyoid_x'], bones['hyoid_y']),
                   'larynx': (model.geometry.larynx[0], bones['larynx_height'])}
        spheres = []
        for ns, centre in centres.items():
            sphere = marker(ns, Marker.SPHERE, colour=(0.9, 0.9, 0.6))
            sphere.pose.position = Point(x=float(centre[0]), y=float(centre[1]))
            sphere.scale = Vector3(x=SPHERE_DIAMETER_M, y=SPHERE_DIAMETER_M,
                                   z=SPHERE_DIAMETER_M)
            spheres.append(sphere)
        level = np.clip(model.muscle_state(state, lam)['force'] / self._fmax, 0.0, 1.0)
        fibres = marker('fibres', Marker.LINE_LIST)
        segments, colours = [], []
        for i, path in enumerate(model.fibre_paths(state)):
            colour = _colour(level[i], 0.2, 1.0 - level[i])  # blue (slack) .. red (f_max)
            for a, b in zip(path[:-1], path[1:]):
                segments += [a, b]
                colours += [colour, colour]
        fibres.points = [Point(x=float(p[0]), y=float(p[1])) for p in segments]
        fibres.colors = colours
        return MarkerArray(markers=[tongue, palate, *spheres, fibres])

    # -- diagnostics (executor thread, steady clock) --------------------------------------

    def _publish_diagnostics(self):
        now = time.monotonic()
        with self._lock:
            stats = dict(self._stats)
            sim_ns, paused = self._sim_ns, self._paused
            self._stats['max_step_s'] = 0.0
        wall0, sim0, steps0, compute0, _ = self._window
        self._window = (now, sim_ns, stats['steps'], stats['compute_s'], 0.0)
        steps = stats['steps'] - steps0
        achieved = (sim_ns - sim0) * 1e-9 / max(now - wall0, 1e-9)
        mean_us = (stats['compute_s'] - compute0) / steps * 1e6 if steps else 0.0
        model = self._model
        values = {
            'simulation_time_s': f'{sim_ns * 1e-9:.3f}',
            'paused': str(paused).lower(),
            'real_time_factor_target': f'{self._rtf:g}',
            'real_time_factor_achieved': f'{achieved:.3f}',
            'step_time_mean_us': f'{mean_us:.1f}',
            'step_time_max_us': f'{stats["max_step_s"] * 1e6:.1f}',
            'steps': str(stats['steps']),
            'deadline_misses': str(stats['deadline_misses']),
            'divergences': str(stats['divergences']),
            'lambda_accepted': str(stats['lambda_accepted']),
            'lambda_rejected': str(stats['lambda_rejected']),
            'nfev': str(model.nfev), 'njev': str(model.njev),
            'nnewton': str(model.nnewton), 'nfail': str(model.nfail),
        }
        level, message = DiagnosticStatus.OK, 'running'
        if paused:
            message = 'paused'
        elif self._rtf > 0.0 and achieved < 0.9 * self._rtf:
            level, message = DiagnosticStatus.WARN, 'slower than the real_time_factor'
        if stats['divergences']:
            level = DiagnosticStatus.WARN
            message += f'; {stats["divergences"]} divergence(s) since start'
        status = DiagnosticStatus(level=level, name=f'{self.get_name()}: simulation',
                                  message=message, hardware_id=FRAME_ID,
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        self._pub_diagnostics.publish(DiagnosticArray(
            header=Header(stamp=self.get_clock().now().to_msg()), status=[status]))
        self._diagnostics_count += 1
        if self._diagnostics_count % LOG_EVERY == 0:
            self.get_logger().info(
                f't = {values["simulation_time_s"]} s, real-time factor '
                f'{values["real_time_factor_achieved"]} (target {self._rtf:g}), step '
                f'{values["step_time_mean_us"]} us mean / {values["step_time_max_us"]} us '
                f'max, {values["deadline_misses"]} deadline misses, '
                f'{values["divergences"]} divergences')

    # -- ending ---------------------------------------------------------------------------

    def stop(self):
        """Stop the simulation loop (joins the thread); safe to call twice."""
        with self._lock:
            self._stop = True
            self._lock.notify_all()
        self._thread.join()

    def destroy_node(self):
        self.stop()
        super().destroy_node()


def main(args=None):
    """Run the simulator until SIGINT/SIGTERM; returns the exit status (1: cannot start)."""
    return spin_node(Simulator, SimulatorError, args)


if __name__ == '__main__':
    sys.exit(main())
