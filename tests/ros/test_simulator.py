"""The simulator node: state topics and /clock, pacing, lambda input, services, refusals.

One model is built for the module and handed to every simulator (the ``model`` argument).
Tests of loop logic that must not depend on how fast this (possibly busy) machine
integrates (free run, injected divergence) use ``_InstantModel``: the real model with an
``advance`` that costs nothing. Pacing is tested with the real model.
"""

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from ros_helpers import Collector, wait_for, wait_for_subscribers
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray
from vocaltract.errors import DivergenceError
from vocaltract.model import Model
from vocaltract_msgs.msg import ArticulatorState, Lambda, MeshState, MuscleState
from vocaltract_ros.simulator import Simulator, SimulatorError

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
    parameters.setdefault('real_time_factor', 0.0)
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


def test_state_topics_and_clock(make_node, namespace, model):
    probe = make_node(namespace=namespace)
    collectors = {t: Collector(probe, c, t) for t, c in [
        ('articulator_state', ArticulatorState), ('mesh_state', MeshState),
        ('muscle_state', MuscleState), ('/clock', Clock), ('markers', MarkerArray)]}
    # Paced (200 Hz): stamps are simulation time on the publish grid. An in-process
    # subscriber may still miss messages when the test process is starved (seen in CI),
    # so gaps must be whole, positive numbers of publish periods, and mostly one.
    _simulator(make_node, namespace, model, real_time_factor=1.0)
    for topic in ('articulator_state', 'mesh_state', 'muscle_state', '/clock'):
        messages = collectors[topic].wait(20)
        stamps = np.array([_ns(m.clock if topic == '/clock' else m.header.stamp)
                           for m in messages])
        gaps = np.diff(stamps)
        assert np.all(gaps > 0) and np.all(gaps % PERIOD_NS == 0), (topic, gaps)
        assert np.mean(gaps == PERIOD_NS) > 0.5, (topic, gaps)
        if topic != '/clock':
            assert all(m.header.frame_id == 'vocaltract' for m in messages)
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


def _node_rate(sim, wall_s):
    """Simulation seconds per wall second, read on the node itself (an in-process /clock
    subscriber can fall behind while the simulation thread holds the GIL)."""
    wait_for(lambda: sim.simulation_time_ns > 0, what='the simulation to start')
    t0, w0 = sim.simulation_time_ns, time.monotonic()
    time.sleep(wall_s)
    return (sim.simulation_time_ns - t0) * 1e-9 / (time.monotonic() - w0)


def test_paced_at_real_time(make_node, namespace, model):
    """The real model, paced at 1.0: simulation time follows wall time."""
    sim = _simulator(make_node, namespace, model, real_time_factor=1.0)
    rate = _node_rate(sim, 2.0)
    assert 0.9 < rate < 1.1, rate


def test_paced_real_model_at_quarter_speed(make_node, namespace, model):
    sim = _simulator(make_node, namespace, model, real_time_factor=0.25)
    rate = _node_rate(sim, 1.5)
    assert 0.225 < rate < 0.275, rate


def test_free_run_is_faster_than_wall_time(make_node, namespace, model):
    # The loop's free-run logic, with the physics made free: it must not pace.
    sim = _simulator(make_node, namespace, _InstantModel(model), real_time_factor=0.0)
    rate = _node_rate(sim, 0.5)
    assert rate > 2.0, rate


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
    assert sim._stats['lambda_accepted'] == 1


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
    wait_for(lambda: sim._stats['lambda_rejected'] == len(bad), what='rejections')
    count = len(muscles.messages)
    wait_for(lambda: len(muscles.messages) >= count + 5, what='more muscle states')
    np.testing.assert_allclose(muscles.messages[-1].lambda_m, good)


def test_pause_resume(make_node, namespace, model):
    probe = make_node(namespace=namespace)
    clock = Collector(probe, Clock, '/clock', qos=1000)
    _simulator(make_node, namespace, model)
    clock.wait(3)
    _call(probe, f'{namespace}/simulator/pause')
    time.sleep(0.1)  # a chunk in flight may still finish
    paused_at = _ns(clock.messages[-1].clock)
    time.sleep(0.4)
    assert _ns(clock.messages[-1].clock) == paused_at
    _call(probe, f'{namespace}/simulator/resume')
    wait_for(lambda: _ns(clock.messages[-1].clock) > paused_at, what='the clock to go on')
    assert _ns(clock.messages[-1].clock) - paused_at < 200 * PERIOD_NS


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
