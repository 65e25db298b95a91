"""The simulator node: state topics and /clock, pacing, lambda input, services, refusals.

One model is built for the module and handed to every simulator (the ``model`` argument).
Tests of loop logic that must not depend on how fast this (possibly busy) machine
integrates (free run, injected divergence) use ``_InstantModel``: the real model with an
``advance`` that costs nothing. Pacing is tested with the real model.
"""

import sys
import threading
import time

import numpy as np
import pytest
from dev_basis import development_basis
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from ros_helpers import Collector, TIMEOUT, wait_for, wait_for_subscribers
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray
from vocaltract.control.commands import load_basis
from vocaltract.errors import DivergenceError
from vocaltract.physics.model import Model
from vocaltract_msgs.msg import ArticulatorState, Commands, Lambda, MeshState, MuscleState
from vocaltract_msgs.srv import ResetToState
from vocaltract_ros.simulator import Simulator, SimulatorError
from vocaltract_ros.simulator.inputs import Inputs
from vocaltract_ros.simulator.loop import History, SimulationLoop

PERIOD_NS = 5_000_000  # default publish period, 200 Hz [ns]


@pytest.fixture(scope='module')
def model():
    return Model.from_config()


class _InstantModel:
    """The real model, but ``advance`` returns the state unchanged at no cost."""

    def __init__(self, model):
        self._model = model
        self.fail_once = False

    def __getattr__(self, name):
        return getattr(self._model, name)

    def advance(self, state, lambdas, record_every=0):
        if self.fail_once:
            self.fail_once = False
            raise DivergenceError('non-finite state (test)')
        return state, np.empty((0, state.y.size))


def _ns(msg_stamp):
    return msg_stamp.sec * 1_000_000_000 + msg_stamp.nanosec


def _simulator(make_node, namespace, model, **parameters):
    """A simulator at real time unless told otherwise: free-running, the real model publishes
    faster than an in-process subscriber of this busy executor takes the messages, and its
    reader (keep-last) drops some of them."""
    parameters.setdefault('real_time_factor', 1.0)
    overrides = [Parameter(name, value=value) for name, value in parameters.items()]
    return make_node(Simulator, model=model, namespace=namespace,
                     parameter_overrides=overrides)


def _call(node, name):
    client = node.create_client(Trigger, name)
    assert client.wait_for_service(timeout_sec=10), f'no service {name}'
    future = client.call_async(Trigger.Request())
    wait_for(future.done, what=f'the answer of {name}')
    assert future.result().success, future.result().message
    return future.result()


def _lambda_msg(names, values):
    return Lambda(fibre_names=list(names), lambda_m=[float(v) for v in values])


def _assert_one_state_per_period(sim):
    """The node published one state per publish period from t = 0 to its simulation time
    (the first at t = 0; the time is set just before the count is raised)."""
    stats = sim.statistics()                    # one instant
    sim_ns, published = stats['simulation_time_ns'], stats['publishes']
    assert sim_ns % PERIOD_NS == 0 and published - 1 <= sim_ns // PERIOD_NS <= published, \
        (sim_ns, published)


def _settled_time_ns(sim, quiet_s=0.3):
    """The node's simulation time once it has not changed for ``quiet_s`` of wall time."""
    deadline = time.monotonic() + TIMEOUT
    last, since = sim.simulation_time_ns, time.monotonic()
    while time.monotonic() - since < quiet_s:
        assert time.monotonic() < deadline, 'the simulation time did not stand still'
        time.sleep(0.01)
        if sim.simulation_time_ns != last:
            last, since = sim.simulation_time_ns, time.monotonic()
    return last


def test_state_topics_and_clock(make_node, namespace, model):
    probe = make_node(namespace=namespace)
    collectors = {t: Collector(probe, c, t) for t, c in [
        ('articulator_state', ArticulatorState), ('mesh_state', MeshState),
        ('muscle_state', MuscleState), ('/clock', Clock), ('markers', MarkerArray)]}
    # Paced (200 Hz): stamps are simulation time on the publish grid. An in-process
    # subscriber may miss messages when the test process is starved (seen in CI), so the
    # received gaps must be whole, positive numbers of publish periods; that one state is
    # published per period is the node's own count.
    sim = _simulator(make_node, namespace, model, real_time_factor=1.0)
    for topic in ('articulator_state', 'mesh_state', 'muscle_state', '/clock'):
        messages = collectors[topic].wait(20)
        stamps = np.array([_ns(m.clock if topic == '/clock' else m.header.stamp)
                           for m in messages])
        gaps = np.diff(stamps)
        assert np.all(gaps > 0) and np.all(gaps % PERIOD_NS == 0), (topic, gaps)
        if topic != '/clock':
            assert all(m.header.frame_id == 'vocaltract' for m in messages)
    _assert_one_state_per_period(sim)
    mesh = collectors['mesh_state'].messages[-1]
    n = mesh.rows * mesh.cols
    assert (mesh.rows, mesh.cols) == (model.geometry.rows, model.geometry.cols)
    assert all(len(getattr(mesh, f)) == n for f in ('x', 'y', 'vx', 'vy', 'contact_force'))
    muscles = collectors['muscle_state'].messages[-1]
    assert list(muscles.fibre_names) == model.fibre_names
    assert len(muscles.force) == len(model.fibre_names)
    markers = collectors['markers'].wait(2)
    marker_gap = (_ns(markers[1].markers[0].header.stamp)
                  - _ns(markers[0].markers[0].header.stamp))
    assert marker_gap > 0 and marker_gap % (10 * PERIOD_NS) == 0  # 20 Hz grid
    assert {m.ns for m in markers[0].markers} == {'tongue', 'palate', 'jaw', 'hyoid',
                                                  'larynx', 'fibres'}
    assert all(m.header.frame_id == 'vocaltract' for m in markers[0].markers)


def _node_rate(sim, sim_s):
    """Simulation seconds per wall second while the node simulates ``sim_s`` seconds, read
    on the node itself (an in-process /clock subscriber can fall behind while the simulation
    thread holds the GIL). Waits on the simulation time, however slow the machine is."""
    wait_for(lambda: sim.simulation_time_ns > 0, what='the simulation to start')
    t0, w0 = sim.simulation_time_ns, time.monotonic()
    wait_for(lambda: sim.simulation_time_ns - t0 >= sim_s * 1e9, timeout=300,
             what=f'{sim_s:g} s of simulation time')
    return (sim.simulation_time_ns - t0) * 1e-9 / (time.monotonic() - w0)


# Pacing: the simulation must not run ahead of the target (the pacing clock's property);
# how far a starved machine lets it fall behind is a speed, measured by bench_pipeline, not
# here.


def test_paced_at_real_time(make_node, namespace, model):
    """The real model, paced at 1.0: simulation time never runs ahead of wall time."""
    sim = _simulator(make_node, namespace, model, real_time_factor=1.0)
    rate = _node_rate(sim, 2.0)
    assert rate < 1.05, rate
    assert sim.statistics()['paced_chunks'] > 0


def test_paced_real_model_at_quarter_speed(make_node, namespace, model):
    sim = _simulator(make_node, namespace, model, real_time_factor=0.25)
    rate = _node_rate(sim, 0.4)
    assert rate < 0.275, rate
    assert sim.statistics()['paced_chunks'] > 0


def test_free_run_is_not_paced(make_node, namespace, model):
    """The loop's free-run logic, with the physics made free: no chunk waits on the pacing
    clock (none is counted as paced, none has a lateness)."""
    sim = _simulator(make_node, namespace, _InstantModel(model), real_time_factor=0.0)
    _node_rate(sim, 1.0)
    stats = sim.statistics()
    assert stats['paced_chunks'] == 0 and stats['deadline_misses'] == 0, stats
    assert sim.lateness_s().size == 0


def test_switch_interval_is_the_parameter(make_node, namespace, model):
    before = sys.getswitchinterval()
    try:
        _simulator(make_node, namespace, model, switch_interval_s=0.0013)
        assert sys.getswitchinterval() == pytest.approx(0.0013)
    finally:
        sys.setswitchinterval(before)


def test_lambda_message_sets_muscle_lambda(make_node, namespace, model):
    probe = make_node(namespace=namespace)
    muscles = Collector(probe, MuscleState, 'muscle_state')
    publisher = probe.create_publisher(Lambda, 'lambda', 10)
    sim = _simulator(make_node, namespace, model)
    rest = model.rest_lengths()
    np.testing.assert_allclose(muscles.wait(1)[0].lambda_m, rest - 0.002)
    wait_for_subscribers([publisher])
    target = rest * 0.95
    # Reversed order: the names, not the order, say which value is whose.
    publisher.publish(_lambda_msg(model.fibre_names[::-1], target[::-1]))
    wait_for(lambda: np.allclose(muscles.messages[-1].lambda_m, target), what='new lambda')
    assert sim.statistics()['lambda_accepted'] == 1
    # Its delay inside the node: one per held input, from its arrival to a later publish.
    wait_for(lambda: sim.input_delays_s().size == 1, what='the input delay')
    publisher.publish(_lambda_msg(model.fibre_names, rest * 0.96))
    wait_for(lambda: sim.input_delays_s().size == 2, what='the second input delay')
    assert sim.statistics()['lambda_accepted'] == 2
    assert np.all(sim.input_delays_s() > 0.0)


def test_invalid_lambda_is_rejected(make_node, namespace, model):
    probe = make_node(namespace=namespace)
    muscles = Collector(probe, MuscleState, 'muscle_state')
    publisher = probe.create_publisher(Lambda, 'lambda', 10)
    sim = _simulator(make_node, namespace, model)
    wait_for_subscribers([publisher])
    names, rest = model.fibre_names, model.rest_lengths()
    good = rest * 0.97
    publisher.publish(_lambda_msg(names, good))
    wait_for(lambda: muscles.messages and np.allclose(muscles.messages[-1].lambda_m, good),
             what='the good lambda')
    with_nan = good.copy()
    with_nan[3] = np.nan
    bad = [_lambda_msg(names, with_nan), _lambda_msg(names[:-1], good[:-1]),
           _lambda_msg(names, np.where(np.arange(len(names)) == 0, np.inf, good)),
           _lambda_msg(['XX'] + names[1:], good), _lambda_msg(names, rest * 3.0)]
    for msg in bad:
        publisher.publish(msg)
    wait_for(lambda: sim.statistics()['lambda_rejected'] == len(bad), what='rejections')
    count = len(muscles.messages)
    wait_for(lambda: len(muscles.messages) >= count + 5, what='more muscle states')
    np.testing.assert_allclose(muscles.messages[-1].lambda_m, good)


def test_pause_resume(make_node, namespace, model):
    probe = make_node(namespace=namespace)
    clock = Collector(probe, Clock, '/clock', qos=1000)
    sim = _simulator(make_node, namespace, model)
    clock.wait(3)
    _call(probe, f'{namespace}/simulator/pause')
    paused_at = _settled_time_ns(sim)   # a chunk in flight may still finish
    time.sleep(0.4)
    assert sim.simulation_time_ns == paused_at
    assert max(_ns(m.clock) for m in clock.messages) <= paused_at
    _call(probe, f'{namespace}/simulator/resume')
    wait_for(lambda: _ns(clock.messages[-1].clock) > paused_at, what='the clock to go on')
    # It went on from where it stood: one state per publish period since the start.
    _assert_one_state_per_period(sim)


def test_reset_returns_mesh_to_rest(make_node, namespace, model):
    probe = make_node(namespace=namespace)
    mesh = Collector(probe, MeshState, 'mesh_state', qos=1000)
    sim = _simulator(make_node, namespace, model)
    rest = model.node_positions(model.rest_state())
    wait_for(lambda: len(mesh.messages) > 20, what='20 mesh states')
    moved = mesh.messages[-1]
    assert np.max(np.abs(np.asarray(moved.y) - rest[:, 1])) > 1e-5  # it sagged
    count = len(mesh.messages)
    response = _call(probe, f'{namespace}/simulator/reset')
    assert 'continues' in response.message

    def at_rest():
        return [m for m in mesh.messages[count:] if np.allclose(m.x, rest[:, 0], atol=1e-12)
                and np.allclose(m.y, rest[:, 1], atol=1e-12)]

    wait_for(lambda: at_rest(), what='the rest mesh after the reset')
    at_rest = at_rest()
    # The simulation time continued.
    assert _ns(at_rest[0].header.stamp) >= _ns(moved.header.stamp)
    assert sim.simulation_time_ns >= _ns(at_rest[0].header.stamp)


def _reset_to(probe, namespace, state, mesh):
    client = probe.create_client(ResetToState, f'{namespace}/simulator/reset_to_state')
    assert client.wait_for_service(timeout_sec=10)
    future = client.call_async(ResetToState.Request(state=state, mesh=mesh))
    wait_for(future.done, what='the answer of reset_to_state')
    return future.result()


def test_reset_to_a_published_state(make_node, namespace, model):
    """A state the node published, sent back later, is where the node continues from."""
    probe = make_node(namespace=namespace)
    mesh = Collector(probe, MeshState, 'mesh_state', qos=1000)
    bones = Collector(probe, ArticulatorState, 'articulator_state', qos=1000)
    _simulator(make_node, namespace, model)
    wait_for(lambda: len(mesh.messages) > 20 and len(bones.messages) > 20, what='20 states')
    stamps = {_ns(m.header.stamp): m for m in bones.messages}
    saved_mesh = next(m for m in mesh.messages[10:] if _ns(m.header.stamp) in stamps)
    saved_bones = stamps[_ns(saved_mesh.header.stamp)]
    wait_for(lambda: len(mesh.messages) > 40, what='the state to move on')
    assert np.max(np.abs(np.subtract(mesh.messages[-1].y, saved_mesh.y))) > 1e-7
    count = len(mesh.messages)
    response = _reset_to(probe, namespace, saved_bones, saved_mesh)
    assert response.success, response.message

    def back():
        return [m for m in mesh.messages[count:]
                if np.allclose(m.x, saved_mesh.x, rtol=0, atol=1e-12)
                and np.allclose(m.y, saved_mesh.y, rtol=0, atol=1e-12)]

    wait_for(back, what='the saved mesh after reset_to_state')
    assert _ns(back()[0].header.stamp) > _ns(saved_mesh.header.stamp)  # time went on


def test_reset_to_a_malformed_state_is_refused(make_node, namespace, model):
    probe = make_node(namespace=namespace)
    mesh = Collector(probe, MeshState, 'mesh_state', qos=1000)
    bones = Collector(probe, ArticulatorState, 'articulator_state', qos=1000)
    _simulator(make_node, namespace, model)
    wait_for(lambda: mesh.messages and bones.messages, what='a state')
    good_mesh, good_bones = mesh.messages[-1], bones.messages[-1]
    cases = {
        'wrong size': (good_bones, MeshState(rows=3, cols=4, x=[0.0] * 12, y=[0.0] * 12)),
        'not finite': (good_bones, MeshState(rows=good_mesh.rows, cols=good_mesh.cols,
                                             x=[float('nan')] * len(good_mesh.x),
                                             y=list(good_mesh.y))),
        'bones far from their nodes': (ArticulatorState(
            jaw_x0=good_bones.jaw_x0, jaw_rotation=good_bones.jaw_rotation + 0.2,
            hyoid_x=good_bones.hyoid_x, hyoid_y=good_bones.hyoid_y,
            hyoid_angle=good_bones.hyoid_angle, larynx_height=good_bones.larynx_height),
            good_mesh),
    }
    words = {'wrong size': '3 x 4', 'not finite': 'finite', 'bones far from their nodes': 'mm'}
    for name, (state, mesh_msg) in cases.items():
        response = _reset_to(probe, namespace, state, mesh_msg)
        assert not response.success, name
        assert words[name] in response.message, (name, response.message)
    count = len(mesh.messages)
    wait_for(lambda: len(mesh.messages) > count + 5, what='states after the refusals')


def test_divergence_resets_and_is_counted(make_node, namespace, model):
    probe = make_node(namespace=namespace)
    diagnostics = Collector(probe, DiagnosticArray, 'diagnostics')
    clock = Collector(probe, Clock, '/clock', qos=1000)
    instant = _InstantModel(model)
    _simulator(make_node, namespace, instant)
    instant.fail_once = True
    wait_for(lambda: not instant.fail_once, what='the divergence')
    count = len(clock.messages)
    wait_for(lambda: len(clock.messages) > count + 10, what='the clock after the divergence')
    wait_for(lambda: diagnostics.messages and
             {kv.key: kv.value for kv in diagnostics.messages[-1].status[0].values}
             ['divergences'] == '1', what='the divergence in the diagnostics')
    values = {kv.key: kv.value for kv in diagnostics.messages[-1].status[0].values}
    for key in ('real_time_factor_achieved', 'step_time_mean_us', 'step_time_max_us',
                'deadline_misses', 'nfev', 'njev', 'nnewton', 'nfail'):
        assert key in values


@pytest.mark.parametrize('parameters, words', [
    ({'publish_rate_hz': 300.0}, ['publish_rate_hz = 300 Hz', '0.00333333 s', '0.001 s']),
    ({'marker_rate_hz': 30.0}, ['marker_rate_hz = 30 Hz', '200 Hz']),
    ({'dt_s': 0.002}, ['dt_s = 0.002 s', '0.001 s']),
    ({'start_configuration': 'sitting'}, ['start_configuration', 'sitting']),
])
def test_invalid_parameters_are_refused(make_node, namespace, model, parameters, words):
    with pytest.raises(SimulatorError) as err:
        _simulator(make_node, namespace, model, **parameters)
    for word in words:
        assert word in str(err.value)


# -- commands input, raw-lambda override, start configurations ----------------------------

def make_test_basis(model, path):
    """The development basis of ``tests/dev_basis.py`` (NOT a fitted basis), saved to
    ``path`` (a temporary folder); returns (basis, path)."""
    path = development_basis(model, path)
    return load_basis(path), str(path)


def _expected_lambda(basis, amplitudes):
    """lambda = mean + sum_k a_k SD_k v_k + kappa full v_c, written out (not to_lambda)."""
    lam = basis.mean.copy()
    for k in range(6):
        lam += amplitudes[k] * basis.sd[k] * basis.directions[k]
    return lam + amplitudes[6] * basis.full_cocontraction_m * basis.directions[6]


def _commands_msg(a):
    from vocaltract_msgs.msg import Commands
    names = ('jaw_rotation', 'jaw_protrusion', 'larynx_height', 'tongue_dorsum', 'tongue_tip',
             'tongue_body', 'cocontraction')
    return Commands(**{n: float(v) for n, v in zip(names, a)})


def _input_node(make_node, namespace, model, basis_file, **parameters):
    """A simulator over the instant model, paced (cheap), with the test basis."""
    parameters.setdefault('real_time_factor', 1.0)
    return _simulator(make_node, namespace, _InstantModel(model), basis_file=basis_file,
                      **parameters)


def test_commands_map_through_the_basis(make_node, namespace, model, tmp_path):
    from vocaltract_msgs.msg import Commands
    basis, path = make_test_basis(model, tmp_path / 'basis.yaml')
    probe = make_node(namespace=namespace)
    muscles = Collector(probe, MuscleState, 'muscle_state', qos=1000)
    publisher = probe.create_publisher(Commands, 'commands', 10)
    sim = _input_node(make_node, namespace, model, path)
    wait_for_subscribers([publisher])
    a = np.array([1.5, -2.0, 0.5, 3.0, -1.0, 0.25, 0.4])
    publisher.publish(_commands_msg(a))
    target = _expected_lambda(basis, a)
    wait_for(lambda: muscles.messages and np.allclose(muscles.messages[-1].lambda_m, target,
                                                      rtol=0, atol=1e-12),
             what='the lambda of the commands')
    assert sim.input_source == 'commands'
    # Zero-order hold: later states keep that lambda.
    count = len(muscles.messages)
    wait_for(lambda: len(muscles.messages) > count + 5, what='more muscle states')
    assert all(np.allclose(m.lambda_m, target, rtol=0, atol=1e-12)
               for m in muscles.messages[count:])


class _RecordingModel(_InstantModel):
    """The instant model that keeps the per-step lambdas (steps, 36) of every call: the
    simulator's warm-up, then chunk k (simulation time 5k to 5k + 5 ms) at index k + 1."""

    def __init__(self, model):
        super().__init__(model)
        self.chunks = []

    def advance(self, state, lambdas, record_every=0):
        self.chunks.append(np.array(lambdas))
        return super().advance(state, lambdas, record_every)


def test_stamped_commands_apply_from_their_stamp(make_node, namespace, model, tmp_path):
    """command_timing stamp: a command applies to the steps that start at or after its stamp,
    within a chunk too, in stamp order whatever the arrival order; one already due when it
    arrives applies from the next chunk and is counted late."""
    basis, path = make_test_basis(model, tmp_path / 'basis.yaml')
    probe = make_node(namespace=namespace)
    publisher = probe.create_publisher(Commands, 'commands', 10)
    recording = _RecordingModel(model)
    sim = _simulator(make_node, namespace, recording, basis_file=path, real_time_factor=1.0,
                     command_timing='stamp')
    wait_for_subscribers([publisher])
    wait_for(lambda: len(recording.chunks) > 2, what='the first chunks')
    amplitudes = {'late': [1.0, 0, 0, 0, 0, 0, 0.0], 'mid': [0, 2.0, 0, 0, 0, 0, 0.1],
                  'edge': [0, 0, -1.5, 0, 0, 0, 0.2]}
    stamps_ns = {'late': 0, 'mid': 1_003_000_000, 'edge': 1_100_000_000}
    for name in ('late', 'edge', 'mid'):          # 'edge' before 'mid': out of order
        msg = _commands_msg(amplitudes[name])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamps_ns[name],
                                                                1_000_000_000)
        publisher.publish(msg)
    wait_for(lambda: len(recording.chunks) > 230, what='1.15 s of simulation')
    lam = {n: _expected_lambda(basis, np.array(a)) for n, a in amplitudes.items()}
    steps = PERIOD_NS // 1_000_000
    chunk = {ms: recording.chunks[1 + ms // steps] for ms in (995, 1000, 1095, 1100)}
    np.testing.assert_allclose(chunk[995], np.tile(lam['late'], (steps, 1)), atol=1e-12)
    np.testing.assert_allclose(chunk[1000][:3], np.tile(lam['late'], (3, 1)), atol=1e-12)
    np.testing.assert_allclose(chunk[1000][3:], np.tile(lam['mid'], (2, 1)), atol=1e-12)
    np.testing.assert_allclose(chunk[1095], np.tile(lam['mid'], (steps, 1)), atol=1e-12)
    np.testing.assert_allclose(chunk[1100], np.tile(lam['edge'], (steps, 1)), atol=1e-12)
    assert sim.statistics()['commands_late'] == 1
    assert sim.input_source == 'commands'


def test_stamped_commands_hold_the_simulation_until_they_arrive(make_node, namespace,
                                                                model, tmp_path):
    """command_wait_s: once stamped commands come, simulation time (paced at real time) stops
    at the last chunk they cover and goes on when a later one arrives."""
    basis, path = make_test_basis(model, tmp_path / 'basis.yaml')
    probe = make_node(namespace=namespace)
    publisher = probe.create_publisher(Commands, 'commands', 10)
    sim = _input_node(make_node, namespace, model, path, command_timing='stamp',
                      command_wait_s=30.0)
    wait_for_subscribers([publisher])

    def send(stamp_ns):
        msg = _commands_msg([0.5, 0, 0, 0, 0, 0, 0.0])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        publisher.publish(msg)
    wait_for(lambda: sim.simulation_time_ns > 100_000_000, what='a run without commands')
    target = sim.simulation_time_ns + 300_000_000
    send(target)
    wait_for(lambda: sim.statistics()['commands_accepted'] == 1, what='the command')
    wait_for(lambda: sim.simulation_time_ns >= target, what='the command\'s time')
    time.sleep(0.5)                       # unheld, the simulation would go on 0.5 s
    held = sim.simulation_time_ns
    assert target <= held <= target + 2 * PERIOD_NS
    send(target + 100_000_000)
    wait_for(lambda: sim.simulation_time_ns >= target + 100_000_000, what='the next chunks')
    time.sleep(0.3)
    assert sim.simulation_time_ns <= target + 100_000_000 + 2 * PERIOD_NS
    assert sim.statistics()['command_wait_timeouts'] == 0


def test_raw_lambda_overrides_commands_then_times_out(make_node, namespace, model,
                                                      tmp_path):
    from vocaltract_msgs.msg import Commands
    basis, path = make_test_basis(model, tmp_path / 'basis.yaml')
    probe = make_node(namespace=namespace)
    muscles = Collector(probe, MuscleState, 'muscle_state', qos=1000)
    commands = probe.create_publisher(Commands, 'commands', 10)
    lambdas = probe.create_publisher(Lambda, 'lambda', 10)
    sim = _input_node(make_node, namespace, model, path, lambda_timeout_s=0.3)
    wait_for_subscribers([commands, lambdas])
    a = np.array([2.0, 0, 0, 0, 0, 0, 0.0])
    from_commands = _expected_lambda(basis, a)

    def last_is(lam):
        return muscles.messages and np.allclose(muscles.messages[-1].lambda_m, lam, rtol=0,
                                                atol=1e-12)

    def first_since(n0, lam):
        """Index of the first muscle_state from message n0 on with lambda ``lam``, or None
        (the probe may take a burst of messages at once, so the last one can skip past the
        override)."""
        for i, m in enumerate(muscles.messages[n0:]):
            if np.allclose(m.lambda_m, lam, rtol=0, atol=1e-12):
                return n0 + i
        return None

    # Commands keep coming (as from a commander) during the whole test.
    probe.create_timer(0.02, lambda: commands.publish(_commands_msg(a)))
    wait_for(lambda: last_is(from_commands), what='the commands lambda')
    raw = model.rest_lengths() * 0.96
    n0 = len(muscles.messages)
    start = time.monotonic()
    lambdas.publish(_lambda_msg(model.fibre_names, raw))
    wait_for(lambda: first_since(n0, raw) is not None, what='the raw lambda override')
    # No more Lambda messages: back to the commands after lambda_timeout_s (wall time from
    # the message's arrival, which is after `start`).
    wait_for(lambda: first_since(first_since(n0, raw), from_commands) is not None,
             what='the commands again')
    assert time.monotonic() - start >= 0.3  # not before the time-out
    assert sim.input_source == 'commands'
    assert sim.statistics()['lambda_accepted'] == 1
    # lambda_timeout_s = 0: raw lambda stays in force while commands keep coming.
    sim.set_parameters([Parameter('lambda_timeout_s', value=0.0)])
    lambdas.publish(_lambda_msg(model.fibre_names, raw))
    wait_for(lambda: last_is(raw), what='the raw lambda again')
    time.sleep(0.6)
    assert last_is(raw)


def test_invalid_commands_are_rejected(make_node, namespace, model, tmp_path):
    from vocaltract_msgs.msg import Commands
    basis, path = make_test_basis(model, tmp_path / 'basis.yaml')
    probe = make_node(namespace=namespace)
    muscles = Collector(probe, MuscleState, 'muscle_state', qos=1000)
    publisher = probe.create_publisher(Commands, 'commands', 10)
    sim = _input_node(make_node, namespace, model, path)
    wait_for_subscribers([publisher])
    good = np.array([1.0, 0, 0, -1.0, 0, 0, 0.2])
    publisher.publish(_commands_msg(good))
    target = _expected_lambda(basis, good)
    wait_for(lambda: muscles.messages and np.allclose(muscles.messages[-1].lambda_m, target,
                                                      rtol=0, atol=1e-12), what='good')
    bad = []
    for index, value in [(0, np.nan), (3, np.inf), (1, 6.5), (5, -7.0), (6, 1.5),
                         (6, -0.1), (6, np.nan)]:
        a = good.copy()
        a[index] = value
        bad.append(a)
    for a in bad:
        publisher.publish(_commands_msg(a))
    wait_for(lambda: sim.statistics()['commands_rejected'] == len(bad), what='rejections')
    assert sim.statistics()['commands_accepted'] == 1
    count = len(muscles.messages)
    wait_for(lambda: len(muscles.messages) >= count + 5, what='more muscle states')
    np.testing.assert_allclose(muscles.messages[-1].lambda_m, target, rtol=0, atol=1e-12)
    # The bound itself is accepted.
    edge = np.array([6.0, -6.0, 0, 0, 0, 0, 1.0])
    publisher.publish(_commands_msg(edge))
    wait_for(lambda: sim.statistics()['commands_accepted'] == 2, what='6 SD accepted')


def test_without_basis_the_node_runs_on_raw_lambda(make_node, namespace, model, tmp_path):
    from vocaltract_msgs.msg import Commands
    probe = make_node(namespace=namespace)
    muscles = Collector(probe, MuscleState, 'muscle_state', qos=1000)
    diagnostics = Collector(probe, DiagnosticArray, 'diagnostics')
    commands = probe.create_publisher(Commands, 'commands', 10)
    lambdas = probe.create_publisher(Lambda, 'lambda', 10)
    sim = _input_node(make_node, namespace, model, str(tmp_path / 'missing.yaml'))
    assert sim.basis is None
    wait_for_subscribers([commands, lambdas])
    commands.publish(_commands_msg(np.zeros(7)))
    wait_for(lambda: sim.statistics()['commands_rejected'] == 1, what='the rejection')
    raw = model.rest_lengths() * 0.97
    lambdas.publish(_lambda_msg(model.fibre_names, raw))
    wait_for(lambda: muscles.messages and np.allclose(muscles.messages[-1].lambda_m, raw),
             what='the raw lambda')
    values = {kv.key: kv.value for kv in diagnostics.wait(1)[0].status[0].values}
    assert values['command_basis'] == 'unavailable'
    assert 'no command basis' in diagnostics.messages[0].status[0].message


def test_neutral_start_configuration(make_node, namespace, model, tmp_path):
    basis, path = make_test_basis(model, tmp_path / 'basis.yaml')
    probe = make_node(namespace=namespace)
    muscles = Collector(probe, MuscleState, 'muscle_state', qos=1000)
    mesh = Collector(probe, MeshState, 'mesh_state', qos=1000)
    _simulator(make_node, namespace, model, basis_file=path, real_time_factor=1.0,
               start_configuration='neutral')
    first_muscles, first_mesh = muscles.wait(1)[0], mesh.wait(1)[0]
    np.testing.assert_allclose(first_muscles.lambda_m, basis.mean, rtol=0, atol=1e-12)
    # The first state is the static equilibrium at the mean lambda: residual force ~ 0.
    equilibrium = model.equilibrium(basis.mean)
    x = model.node_positions(equilibrium)
    np.testing.assert_allclose(first_mesh.x, x[:, 0], atol=1e-9)
    np.testing.assert_allclose(first_mesh.y, x[:, 1], atol=1e-9)
    q = equilibrium.y[:model.ndof]
    assert np.max(np.abs(model.static_forces(q, basis.mean))) < 1e-6


def test_neutral_needs_the_basis(make_node, namespace, model, tmp_path):
    with pytest.raises(SimulatorError) as err:
        _simulator(make_node, namespace, model, basis_file=str(tmp_path / 'none.yaml'),
                   start_configuration='neutral')
    assert 'neutral needs the command basis' in str(err.value)
    assert 'none.yaml' in str(err.value)


def test_start_paused_waits_for_resume(make_node, namespace, model):
    probe = make_node(namespace=namespace)
    clock = Collector(probe, Clock, '/clock', qos=1000)
    sim = _simulator(make_node, namespace, _InstantModel(model), real_time_factor=1.0,
                     start_paused=True)
    time.sleep(0.5)
    assert not clock.messages and sim.simulation_time_ns == 0
    _call(probe, f'{namespace}/simulator/resume')
    first = clock.wait(5)
    assert _ns(first[0].clock) == 0


def test_published_states_are_the_model_state(make_node, namespace, model):
    """The state topics (serialised templates filled in place) carry the model's numbers:
    with the instant model the state stays the rest state, so every field is known."""
    probe = make_node(namespace=namespace)
    art = Collector(probe, ArticulatorState, 'articulator_state')
    mesh = Collector(probe, MeshState, 'mesh_state')
    muscles = Collector(probe, MuscleState, 'muscle_state')
    _simulator(make_node, namespace, _InstantModel(model), real_time_factor=1.0)
    rest = model.rest_state()
    lam = model.rest_lengths() - 0.002
    a, m, u = art.wait(3)[-1], mesh.wait(3)[-1], muscles.wait(3)[-1]
    for name, value in model.bones(rest).items():
        assert getattr(a, name) == value, name
    for name, point in model.landmarks(rest).items():
        p = getattr(a, name.lower())
        assert (p.x, p.y, p.z) == (point[0], point[1], 0.0), name
    x, v = model.node_positions(rest), model.node_velocities(rest)
    np.testing.assert_array_equal(m.x, x[:, 0])
    np.testing.assert_array_equal(m.y, x[:, 1])
    np.testing.assert_array_equal(m.vx, v[:, 0])
    np.testing.assert_array_equal(m.vy, v[:, 1])
    np.testing.assert_array_equal(m.contact_force,
                                  np.hypot(*model.contact_forces(rest).T))
    ms = model.muscle_state(rest, lam)
    for field, key in [('lambda_m', 'lambda'), ('length', 'length'),
                       ('lengthening_rate', 'rate'), ('activation', 'activation'),
                       ('force', 'force')]:
        np.testing.assert_array_equal(getattr(u, field), ms[key], err_msg=field)
    assert list(u.fibre_names) == model.fibre_names
    assert list(u.muscle_names) == list(model.fibre_muscles)
    assert (m.rows, m.cols) == (model.geometry.rows, model.geometry.cols)
    assert a.header.frame_id == m.header.frame_id == u.header.frame_id == 'vocaltract'
    assert _ns(a.header.stamp) % PERIOD_NS == 0 and _ns(a.header.stamp) > 0


def test_history_keeps_the_last_values_in_order():
    """The loop's lateness and input-delay history: the last ``size`` values appended,
    oldest first, like a bounded list."""
    history, kept = History(5), []
    for value in np.arange(13.0):
        history.append(value)
        kept = (kept + [value])[-5:]
        np.testing.assert_array_equal(history.values(), kept)


def test_free_run_publishes_every_state_in_order_in_batches(model):
    """The loop's hand-off to its publisher thread in a free run (the physics made free, so
    the publisher falls behind): every state reaches ``publish`` once, in order on the
    stamp grid from t = 0, in calls of several states, and the counters say as much."""
    lock = threading.Condition()
    lam = model.rest_lengths()
    inputs = Inputs(model, None, lam, lock, False, 0.0)
    calls = []

    def publish(items):
        calls.append([sim_ns for _, _, sim_ns, _ in items])
        time.sleep(0.001)   # slower than the chunks: states queue up

    class Log:
        def __getattr__(self, name):
            return lambda *args, **kwargs: None

    loop = SimulationLoop(_InstantModel(model), inputs, 5, 20, model.rest_state(), publish,
                          Log(), 0.0, 0.0, False, lambda *args: '', lambda: True)
    loop.start()
    wait_for(lambda: sum(map(len, calls)) > 500, what='500 states published')
    loop.stop()
    stamps = [ns for call in calls for ns in call]
    assert stamps == list(range(0, len(stamps) * PERIOD_NS, PERIOD_NS))
    assert max(map(len, calls)) > 1
    stats = loop.statistics()
    assert stats['publishes'] == len(stamps)
    assert stats['simulation_time_ns'] == stamps[-1]
    assert stats['steps'] == 5 * (len(stamps) - 1)   # the first is the start state
