"""The simulator node: parameters, subscriptions, services and publishers around the
simulation loop (:mod:`.loop`), its inputs (:mod:`.inputs`) and its messages
(:mod:`.messages`); the package docstring describes its behaviour."""

import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Header
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray
from vocaltract.control.commands import DEFAULT_BASIS_PATHS, load_basis
from vocaltract.errors import ConfigError, DivergenceError, VocalTractError
from vocaltract.physics.model import BONE_DOFS, Model
from vocaltract_msgs.msg import ArticulatorState, Commands, Lambda, MeshState, MuscleState
from vocaltract_msgs.srv import ResetToState
from vocaltract_ros import topics
from vocaltract_ros.simulator.inputs import (commands_accepted, commands_problem,
                                             CommandsDecoder, Inputs, outside_bounds,
                                             Rejected)
from vocaltract_ros.simulator.loop import SimulationLoop
from vocaltract_ros.simulator.messages import (MarkerBuilder, MessageLayoutError,
                                               StateMessages, StatePublisher,
                                               diagnostic_status)

#: State at start and after a reset (``start_configuration``).
START_CONFIGURATIONS = ('rest', 'neutral')
#: When a Commands message applies (``command_timing``).
COMMAND_TIMINGS = ('arrival', 'stamp')
#: Longest ``command_wait_s`` [s].
MAX_COMMAND_WAIT_S = 60.0
#: QoS of the commands subscription: reliable, keep all. A commander publishing ahead sends
#: up to lead x rate samples at once, and a flood is taken whole: every message that
#: reaches the node is validated and counted (with keep last 1000, 11,136 of the 50,000
#: messages of a 10 kHz flood reached the callback, bench_flood).
COMMANDS_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                          reliability=ReliabilityPolicy.RELIABLE)
#: The commands callback takes at most this many waiting messages at once [messages].
COMMANDS_BATCH_MAX = 10_000
#: After a commands callback that found more than one message waiting (a burst or a
#: flood), the node's executor thread sleeps until this long after the callback started
#: [s, wall]: a flood then costs one executor wake-up (a wait set rebuilt in Python, under
#: the interpreter lock that the simulation thread needs) per hold-off, not one per message.
COMMANDS_HOLD_OFF_S = 0.002
#: Default raw-lambda override time-out [s of wall time] and its largest value.
DEFAULT_LAMBDA_TIMEOUT_S = 0.5
MAX_LAMBDA_TIMEOUT_S = 3600.0
#: Default rates [Hz, simulation time].
DEFAULT_PUBLISH_RATE_HZ = 200.0
DEFAULT_MARKER_RATE_HZ = 10.0
#: Default and largest start offset of lambda from the rest lengths [m].
DEFAULT_LAMBDA_OFFSET_M = -0.002
MAX_LAMBDA_OFFSET_M = 0.05
MAX_REAL_TIME_FACTOR = 100.0
#: Default and largest thread switch interval [s] (Python's default is 5 ms: a thread back
#: from the integration, which releases the GIL, waited up to that long for it).
DEFAULT_SWITCH_INTERVAL_S = 0.0002
MAX_SWITCH_INTERVAL_S = 0.1
#: Relative tolerance of "a whole number of steps / publish periods".
WHOLE_TOLERANCE = 1e-9
#: Diagnostics period [s, wall] and a log line every LOG_EVERY of them.
DIAGNOSTICS_PERIOD_S = 1.0
LOG_EVERY = 5
#: Steps integrated once at start to compile the kernels.
WARMUP_STEPS = 2
#: Throttle of the rejection warnings [s].
WARN_THROTTLE_S = 2.0
#: Publisher history depth [messages]: a reliable writer keeps this many samples for a
#: subscriber that lags (a free run publishes thousands per second; at 100 an in-process
#: subscriber of a busy executor lost samples).
QOS_DEPTH = 1000


def _percentile_text(values, q):
    """The ``q``-th percentile of ``values`` for the diagnostics ('%.3f'; '' when empty)."""
    return f'{np.percentile(values, q):.3f}' if values.size else ''


class SimulatorError(VocalTractError):
    """The simulator cannot start (invalid parameters)."""


def _whole(ratio):
    """The integer nearest to ``ratio`` if ``ratio`` is one (relative tolerance), else 0."""
    n = round(ratio)
    return n if n >= 1 and abs(ratio - n) <= WHOLE_TOLERANCE * n else 0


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
        With ``start_configuration`` = ``rest``: lambda = rest lengths + this until an input
        message arrives, and after a reset [m] (read-only).
    start_configuration : str
        State at start and after a reset (read-only): ``rest`` or ``neutral`` (static
        equilibrium at the basis mean lambda; needs the command basis).
    basis_file : str
        Command basis file (read-only); empty = ``data/commands/command_basis_cocontraction
        .yaml``. Missing or unreadable: raw lambda only (warning).
    lambda_timeout_s : float
        Raw lambda overrides the commands until no Lambda message has been accepted for
        this long [s, wall]; 0 = never time out. May be changed at runtime.
    start_paused : bool
        Wait for ``~/resume`` before the first state is published (read-only).
    command_timing : str
        ``arrival`` (default): a Commands message applies from the next chunk after it
        arrives; ``stamp``: from its stamp (read-only; module doc).
    command_wait_s : float
        With ``command_timing`` = ``stamp``: longest wait for the commands of a chunk [s,
        wall] (read-only; 0 = never wait; module doc).

    Parameters
    ----------
    model : vocaltract.physics.model.Model, optional
        The model to integrate; default ``Model.from_config()``.
    **kwargs
        Passed to :class:`rclpy.node.Node`.

    Raises
    ------
    SimulatorError
        Invalid parameters (or ``neutral`` without a command basis).
    """

    def __init__(self, model=None, **kwargs):
        super().__init__('simulator', **kwargs)
        self._model = Model.from_config() if model is None else model
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._lock = threading.Condition()
        self._loop = self._inputs = self._state_publisher = None
        try:
            self._declare_parameters()
            self._check_parameters()
            model = self._model
            self._rest_lengths = model.rest_lengths()
            self._basis, self._basis_problem = self._load_basis()
            self._start_state, initial_lambda = self._start_configuration()
            self._inputs = Inputs(model, self._basis, initial_lambda, self._lock,
                                  self._stamped, self.get_parameter('lambda_timeout_s').value)
            self._messages = StateMessages(model, self._start_state)
        except (InvalidParameterValueException, SimulatorError, MessageLayoutError) as err:
            self.get_logger().error(str(err))
            Node.destroy_node(self)
            raise SimulatorError(str(err)) from err
        self._markers = MarkerBuilder(model)
        self._warm_up()
        self._window = (time.monotonic(), 0, 0, 0.0)  # wall, sim_ns, steps, compute
        self._diagnostics_count = 0

        self._pub_clock = self.create_publisher(ClockMsg, topics.CLOCK, QOS_DEPTH)
        self._pub_articulators = self.create_publisher(ArticulatorState,
                                                       topics.ARTICULATOR_STATE, QOS_DEPTH)
        self._pub_mesh = self.create_publisher(MeshState, topics.MESH_STATE, QOS_DEPTH)
        self._pub_muscles = self.create_publisher(MuscleState, topics.MUSCLE_STATE, QOS_DEPTH)
        self._pub_markers = self.create_publisher(MarkerArray, topics.MARKERS, QOS_DEPTH)
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                      QOS_DEPTH)
        self._state_publisher = StatePublisher(self._messages, (
            self._pub_clock, self._pub_articulators, self._pub_mesh, self._pub_muscles))
        self._sub_lambda = self.create_subscription(Lambda, topics.LAMBDA, self._on_lambda,
                                                    QOS_DEPTH)
        self._decoder = CommandsDecoder()
        self._sub_commands = self.create_subscription(Commands, topics.COMMANDS,
                                                      self._on_commands, COMMANDS_QOS,
                                                      raw=True)
        self._srv_reset = self.create_service(Trigger, '~/reset', self._on_reset)
        self._srv_reset_to = self.create_service(ResetToState, '~/reset_to_state',
                                                 self._on_reset_to_state)
        self._srv_pause = self.create_service(Trigger, '~/pause', self._on_pause)
        self._srv_resume = self.create_service(Trigger, '~/resume', self._on_resume)
        self._diagnostics_timer = self.create_timer(
            DIAGNOSTICS_PERIOD_S, self._publish_diagnostics,
            clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._loop = SimulationLoop(
            model, self._inputs, self._steps, self._per_marker, self._start_state,
            self._publish_states, self.get_logger(),
            self.get_parameter('real_time_factor').value,
            self.get_parameter('command_wait_s').value,
            bool(self.get_parameter('start_paused').value), self._describe, self.context.ok)
        self._loop.start()
        if self._basis is None:
            self.get_logger().warning(
                f'commands unavailable: {self._basis_problem}; the simulator runs on raw '
                f'lambda only (topic {topics.LAMBDA}) and rejects Commands messages')
        else:
            self.get_logger().info(f'command basis: {self._basis_source}')
        self.get_logger().info(
            f'simulating at dt = {model.dt * 1e3:g} ms, real_time_factor = '
            f'{self._loop.real_time_factor:g}, publishing every {self._steps} steps '
            f'({self.get_parameter("publish_rate_hz").value:g} Hz), markers every '
            f'{self._per_marker} publish periods, start configuration '
            f'{self.get_parameter("start_configuration").value}'
            f'{", paused until ~/resume" if self._loop.paused else ""}')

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
            'start_configuration rest: lambda = rest lengths + this before the first input '
            'message and after a reset [m]', low=-MAX_LAMBDA_OFFSET_M, high=MAX_LAMBDA_OFFSET_M))
        self.declare_parameter('start_configuration', 'rest', descriptor(
            f'State at start and after a reset: {" | ".join(START_CONFIGURATIONS)} (neutral: '
            f'static equilibrium at the command basis mean lambda)'))
        self.declare_parameter('basis_file', '', descriptor(
            'Command basis YAML file; empty = data/commands/command_basis_cocontraction.yaml'))
        self.declare_parameter('lambda_timeout_s', DEFAULT_LAMBDA_TIMEOUT_S, descriptor(
            'Raw lambda overrides commands until no Lambda message for this long [s, wall]; '
            '0 = never', read_only=False, low=0.0, high=MAX_LAMBDA_TIMEOUT_S))
        self.declare_parameter('start_paused', False, descriptor(
            'Wait for ~/resume before publishing the first state'))
        self.declare_parameter('command_timing', 'arrival', descriptor(
            f'When a Commands message applies: {" | ".join(COMMAND_TIMINGS)} (stamp: from '
            f'its header stamp in simulation time, queued)'))
        self.declare_parameter('command_wait_s', 0.0, descriptor(
            'command_timing stamp: longest wait for the commands of a chunk [s, wall]; '
            '0 = never wait', low=0.0, high=MAX_COMMAND_WAIT_S))
        self.declare_parameter('switch_interval_s', DEFAULT_SWITCH_INTERVAL_S, descriptor(
            'Python thread switch interval of the process (sys.setswitchinterval) [s]: the '
            'longest the simulation thread waits for the GIL that the publisher or another '
            'node\'s thread holds; 0 = leave the interpreter\'s', low=0.0,
            high=MAX_SWITCH_INTERVAL_S))

    def _check_parameters(self):
        """Cross-checks of the read-only parameters; raises SimulatorError."""
        dt = self._model.dt
        dt_s = self.get_parameter('dt_s').value
        if abs(dt_s - dt) > WHOLE_TOLERANCE * dt:
            raise SimulatorError(f'dt_s = {dt_s:g} s differs from the model\'s step '
                                 f'{dt:g} s (config/model.yaml integrator.dt_s); change it '
                                 f'there')
        rate = self.get_parameter('publish_rate_hz').value
        self._steps = _whole(1.0 / (rate * dt))
        if not self._steps:
            raise SimulatorError(
                f'publish_rate_hz = {rate:g} Hz: its period {1.0 / rate:g} s is not a whole '
                f'number of steps of dt = {dt:g} s')
        marker_rate = self.get_parameter('marker_rate_hz').value
        self._per_marker = _whole(rate / marker_rate)
        if not self._per_marker:
            raise SimulatorError(
                f'marker_rate_hz = {marker_rate:g} Hz: its period {1.0 / marker_rate:g} s is '
                f'not a whole number of publish periods of {1.0 / rate:g} s '
                f'(publish_rate_hz = {rate:g} Hz)')
        timing = self.get_parameter('command_timing').value
        if timing not in COMMAND_TIMINGS:
            raise SimulatorError(f'command_timing must be one of {", ".join(COMMAND_TIMINGS)}'
                                 f', got {timing!r}')
        self._stamped = timing == 'stamp'
        interval = self.get_parameter('switch_interval_s').value
        if interval > 0.0:
            sys.setswitchinterval(interval)
        start = self.get_parameter('start_configuration').value
        if start not in START_CONFIGURATIONS:
            raise SimulatorError(f'start_configuration must be one of '
                                 f'{", ".join(START_CONFIGURATIONS)}, got {start!r}')

    def _on_set_parameters(self, parameters):
        for param in parameters:
            # The ranges are checked by the descriptors; the loop re-anchors its pacing.
            if param.name == 'real_time_factor' and self._loop is not None:
                self._loop.real_time_factor = float(param.value)
            elif param.name == 'lambda_timeout_s' and self._inputs is not None:
                self._inputs.lambda_timeout_s = float(param.value)
        return SetParametersResult(successful=True)

    # -- set-up -------------------------------------------------------------------------

    def _load_basis(self):
        """(CommandBasis in the model's fibre order, None) or (None, why it is missing)."""
        path = self.get_parameter('basis_file').value or \
            str(DEFAULT_BASIS_PATHS['cocontraction'])
        self._basis_source = path
        try:
            basis = load_basis(path).in_order(list(self._model.fibre_names))
        except ConfigError as err:
            return None, str(err)
        model = self._model
        why = outside_bounds(basis.mean, list(model.fibre_names), self._rest_lengths,
                             model.lambda_range())
        if why:
            return None, f'command basis {path}: its mean lambda is out of range: {why}'
        return basis, ''

    def _start_configuration(self):
        """(state, lambda) of ``start_configuration``; raises SimulatorError."""
        start = self.get_parameter('start_configuration').value
        if start == 'rest':
            lam = self._rest_lengths + self.get_parameter('initial_lambda_offset_m').value
            return self._model.rest_state(), lam
        if self._basis is None:
            raise SimulatorError(f'start_configuration neutral needs the command basis: '
                                 f'{self._basis_problem}')
        lam = self._basis.mean.copy()
        try:
            state = self._model.equilibrium(lam)
        except DivergenceError as err:
            raise SimulatorError(f'start_configuration neutral: no static equilibrium at the '
                                 f'basis mean lambda ({err})') from err
        return state, lam

    def _warm_up(self):
        """Run every compiled kernel once, so the first chunk does not stall the loop."""
        self.get_logger().info('loading the model kernels (numba\'s cache, which ./run '
                               'fills; minutes of compilation on a cold cache)...')
        start = time.monotonic()
        lam = self._inputs.initial_lambda
        state, _ = self._model.advance(self._start_state, np.tile(lam, (WARMUP_STEPS, 1)))
        self._messages.decoded(state, lam, 0)
        StatePublisher.warm_up(self._messages, state, lam)
        self._markers(state, lam, 0)
        self.get_logger().info(f'model ready ({time.monotonic() - start:.1f} s)')

    def start_state(self):
        """The state at start and after a reset (``start_configuration``)."""
        return self._start_state

    @property
    def basis(self):
        """The command basis in the model's fibre order, or None (raw lambda only)."""
        return self._basis

    @property
    def basis_problem(self):
        """Why there is no command basis ('' when there is one)."""
        return self._basis_problem

    # -- inputs (executor threads) --------------------------------------------------------

    def _rejected(self, what, why, count=1):
        self._loop.count(f'{what}_rejected', count)
        self.get_logger().warning(f'{what} message rejected ({why}); the previous input '
                                  f'stays in force', throttle_duration_sec=WARN_THROTTLE_S)

    def _on_lambda(self, msg):
        try:
            lam = self._inputs.lambda_of(msg)
        except Rejected as why:
            self._rejected('lambda', why)
            return
        with self._lock:
            self._inputs.hold_lambda(lam)
        self._loop.count('lambda_accepted')

    def _on_commands(self, data):
        """Commands (raw subscription): this message and every one waiting behind it, at
        most COMMANDS_BATCH_MAX, decoded (CommandsDecoder) and validated together; with
        command_timing arrival only the last accepted one is mapped to lambda and held (the
        zero-order hold keeps only it), with stamp each accepted one is queued."""
        start = time.monotonic()
        batch = [data]
        subscription = self._sub_commands
        with subscription.handle:
            take = subscription.handle.take_message
            while len(batch) < COMMANDS_BATCH_MAX:
                taken = take(Commands, True)
                if taken is None:
                    break
                batch.append(taken[0])
        self._take_commands(batch)
        if len(batch) > 1:
            pause = start + COMMANDS_HOLD_OFF_S - time.monotonic()
            if pause > 0.0:
                time.sleep(pause)

    def _take_commands(self, batch):
        """Validate, count and hold (or queue) the serialised Commands messages ``batch``."""
        stamps, values, decoded = self._decoder.decode(batch)
        ok = decoded & commands_accepted(values) if self._basis is not None else \
            np.zeros(len(batch), bool)
        accepted = int(np.count_nonzero(ok))
        if accepted < len(batch):
            first = np.flatnonzero(~ok)[0]
            if self._basis is None:
                why = f'no command basis: {self._basis_problem}'
            elif not decoded[first]:
                why = f'cannot be decoded as {Commands.__name__} ({len(batch[first])} bytes)'
            else:
                why = commands_problem(values[first])
            count = len(batch) - accepted
            self._rejected('commands', why if len(batch) == 1 else
                           f'{why}; {count} of {len(batch)} messages taken at once',
                           count)
        if not accepted:
            return
        if self._stamped:
            lams = self._inputs.commands_lambdas(values[ok])
            with self._lock:
                for stamp_ns, lam in zip(stamps[ok].tolist(), lams):
                    self._inputs.hold_commands(lam, stamp_ns)
        else:
            last = np.flatnonzero(ok)[-1]
            lam = self._inputs.commands_lambdas(values[last])
            with self._lock:
                self._inputs.hold_commands(lam, int(stamps[last]))
        self._loop.count('commands_accepted', accepted)

    # -- services (executor threads) ------------------------------------------------------

    def _on_reset_to_state(self, request, response):
        mesh, art = request.mesh, request.state
        rows, cols = self._model.geometry.rows, self._model.geometry.cols
        try:
            if (mesh.rows, mesh.cols) != (rows, cols):
                raise ValueError(f'the mesh is {mesh.rows} x {mesh.cols}, the simulated one '
                                 f'{rows} x {cols}')
            if not (len(mesh.x) == len(mesh.y) == rows * cols):
                raise ValueError(f'x and y must have {rows * cols} values, got {len(mesh.x)} '
                                 f'and {len(mesh.y)}')
            velocities = None
            if len(mesh.vx) or len(mesh.vy):
                if not (len(mesh.vx) == len(mesh.vy) == rows * cols):
                    raise ValueError(f'vx and vy must be empty or have {rows * cols} values')
                velocities = np.column_stack([mesh.vx, mesh.vy])
            with self._lock:
                lam, _ = self._inputs.select()
            state = self._model.state_from_nodes(
                np.column_stack([mesh.x, mesh.y]),
                {name: getattr(art, name) for name in BONE_DOFS}, velocities,
                {name: getattr(art, name + '_rate') for name in BONE_DOFS}, lam)
        except ValueError as err:
            response.success = False
            response.message = f'state refused: {err}; the simulation goes on unchanged'
            self.get_logger().warning(response.message)
            return response
        return self._on_reset(request, response, state)

    def _on_reset(self, request, response, target=None):
        response.success = self._loop.reset(target)
        sim_s = self._loop.simulation_time_ns * 1e-9
        where = 'the given state' if target is not None else \
            self.get_parameter('start_configuration').value
        response.message = (f'reset to {where} at simulation time {sim_s:.3f} s (the time '
                            f'continues)' if response.success else
                            'the simulation loop did not answer')
        self.get_logger().info(response.message)
        return response

    def _on_pause(self, request, response):
        was = self._loop.pause()
        response.success = True
        response.message = (f'{"already " if was else ""}paused at '
                            f'{self._loop.simulation_time_ns * 1e-9:.3f} s')
        self.get_logger().info(response.message)
        return response

    def _on_resume(self, request, response):
        self.resume()
        response.success = True
        response.message = f'running at {self._loop.simulation_time_ns * 1e-9:.3f} s'
        self.get_logger().info(response.message)
        return response

    def resume(self):
        """Resume the integration (as ``~/resume``)."""
        self._loop.resume()

    # -- readings ---------------------------------------------------------------------------

    @property
    def simulation_time_ns(self):
        """Simulation time of the last published state [ns]."""
        return self._loop.simulation_time_ns

    @property
    def input_source(self):
        """Where the lambda of the current chunk comes from: SOURCE_* of :mod:`.inputs`
        (start_configuration, commands or lambda)."""
        return self._loop.source

    def state_subscriptions_matched(self):
        """Fewest subscriptions matched by the /clock and state publishers [1]."""
        return min(p.get_subscription_count() for p in (
            self._pub_clock, self._pub_articulators, self._pub_mesh, self._pub_muscles))

    def wait_for_all_acked(self, timeout_s):
        """Wait until every reliable subscriber has acknowledged every state published (at
        most ``timeout_s`` per publisher); True if they all have."""
        timeout = Duration(seconds=timeout_s)
        return all(p.wait_for_all_acked(timeout) for p in (
            self._pub_clock, self._pub_articulators, self._pub_mesh, self._pub_muscles,
            self._pub_markers))

    def input_delays_s(self):
        """See :meth:`SimulationLoop.input_delays_s` [s]."""
        return self._loop.input_delays_s()

    def lateness_s(self):
        """Wall time by which each recent paced chunk was ready after its due time [s];
        negative = early (it then waited)."""
        return self._loop.lateness_s()

    def statistics(self):
        """The loop's counters (steps, publishes, deadline_misses, ...) and
        ``simulation_time_ns``, read at one instant."""
        return self._loop.statistics()

    # -- publishing (the loop's publisher thread) ------------------------------------------

    def _publish_states(self, items):
        """Publish each (state, lambda, sim_ns, markers) of ``items``: the state topics in
        one compiled call, then the markers of those that have them."""
        states, lams, stamps, markers = zip(*items)
        self._state_publisher.publish(states, lams, stamps)
        for state, lam, sim_ns, marked in items:
            if marked:
                self._pub_markers.publish(self._markers(state, lam, sim_ns))

    def _describe(self, state, lam, sim_ns):
        """The last good state before a divergence, for the log."""
        model = self._model
        bones = model.bones(state)
        landmarks = model.landmarks(state)
        offset = lam - self._rest_lengths
        return (f'last good state: jaw_rotation {bones["jaw_rotation"]:.4f} rad, hyoid '
                f'({bones["hyoid_x"]:.4f}, {bones["hyoid_y"]:.4f}) m, larynx '
                f'{bones["larynx_height"]:.4f} m, TT ({landmarks["TT"][0]:.4f}, '
                f'{landmarks["TT"][1]:.4f}) m, TD ({landmarks["TD"][0]:.4f}, '
                f'{landmarks["TD"][1]:.4f}) m, lambda - rest in [{offset.min() * 1e3:.2f}, '
                f'{offset.max() * 1e3:.2f}] mm; resetting to '
                f'{self.get_parameter("start_configuration").value}')

    # -- diagnostics (executor thread, steady clock) --------------------------------------

    def _publish_diagnostics(self):
        now = time.monotonic()
        stats = self._loop.statistics(reset_max_step=True)
        sim_ns, paused, rtf = stats['simulation_time_ns'], self._loop.paused, \
            self._loop.real_time_factor
        wall0, sim0, steps0, compute0 = self._window
        self._window = (now, sim_ns, stats['steps'], stats['compute_s'])
        steps = stats['steps'] - steps0
        achieved = (sim_ns - sim0) * 1e-9 / max(now - wall0, 1e-9)
        mean_us = (stats['compute_s'] - compute0) / steps * 1e6 if steps else 0.0
        model = self._model
        publish_us = stats['publish_s'] / max(stats['publishes'], 1) * 1e6
        late_ms = self._loop.lateness_s() * 1e3
        delay_ms = self._loop.input_delays_s() * 1e3
        period_ms = self._steps * model.dt * 1e3
        values = {
            'simulation_time_s': f'{sim_ns * 1e-9:.3f}',
            'paused': str(paused).lower(),
            'real_time_factor_target': f'{rtf:g}',
            'real_time_factor_achieved': f'{achieved:.3f}',
            'step_time_mean_us': f'{mean_us:.1f}',
            'step_time_max_us': f'{stats["max_step_s"] * 1e6:.1f}',
            'steps': str(stats['steps']),
            'deadline_misses': str(stats['deadline_misses']),
            'divergences': str(stats['divergences']),
            'publishes': str(stats['publishes']),
            'markers_published': str(stats['markers']),
            'publish_time_mean_us': f'{publish_us:.1f}',
            'publish_wait_s': f'{stats["publish_wait_s"]:.3f}',
            'input_lead_ms': (f'{stats["input_lead_s"] * 1e3:.3f}'
                              if stats['input_lead_s'] is not None else ''),
            'paced_chunks': str(stats['paced_chunks']),
            # lateness of the paced chunks so far (the last LATENESS_HISTORY of them)
            'late_by_more_than_a_period': str(int(np.sum(late_ms > period_ms))),
            'lateness_p50_ms': _percentile_text(late_ms, 50),
            'lateness_p99_ms': _percentile_text(late_ms, 99),
            'lateness_max_ms': _percentile_text(late_ms, 100),
            # arrival of an input to the end of publishing the first state applying it
            'input_delay_p50_ms': _percentile_text(delay_ms, 50),
            'input_delay_p99_ms': _percentile_text(delay_ms, 99),
            'input_source': self._loop.source,
            # subscriptions matched by the writer of each state topic (the fewest): a
            # message published before a reader is matched does not reach it
            'state_subscriptions_matched': str(self.state_subscriptions_matched()),
            'command_basis': self._basis_source if self._basis is not None else 'unavailable',
            'lambda_timeout_s': f'{self._inputs.lambda_timeout_s:g}',
            'commands_accepted': str(stats['commands_accepted']),
            'commands_rejected': str(stats['commands_rejected']),
            'lambda_accepted': str(stats['lambda_accepted']),
            'lambda_rejected': str(stats['lambda_rejected']),
            'nfev': str(model.nfev), 'njev': str(model.njev),
            'nnewton': str(model.nnewton), 'nfail': str(model.nfail),
        }
        status = diagnostic_status(f'{self.get_name()}: simulation', values, paused, rtf,
                                   achieved, self._basis is None, stats['divergences'])
        self._pub_diagnostics.publish(DiagnosticArray(
            header=Header(stamp=self.get_clock().now().to_msg()), status=[status]))
        self._diagnostics_count += 1
        if self._diagnostics_count % LOG_EVERY == 0:
            self.get_logger().info(
                f't = {values["simulation_time_s"]} s, real-time factor '
                f'{values["real_time_factor_achieved"]} (target {rtf:g}), step '
                f'{values["step_time_mean_us"]} us mean / {values["step_time_max_us"]} us '
                f'max, {values["deadline_misses"]} deadline misses, '
                f'{values["divergences"]} divergences')

    # -- ending ---------------------------------------------------------------------------

    def stop(self):
        """Stop the simulation loop (joins its threads) and release the state publishers;
        safe to call twice."""
        if self._loop is not None:
            self._loop.stop()
        if self._state_publisher is not None:
            self._state_publisher.close()

    def destroy_node(self):
        self.stop()
        super().destroy_node()
