"""A flood of Commands on the composed nodes (simulator paced at 1.0, recorder as a child
process, as bringup composes them): everything the flood sends is validated, counted and
recorded, the states keep their grid, the node keeps answering. No speed is checked (that is
``bench_flood``'s output); the waits only have time limits.

Also the simulator's reading of serialised Commands (``CommandsDecoder``) and its
vectorised validation against their per-message references, and a reduced bench_flood run.
"""

import os
from pathlib import Path

from builtin_interfaces.msg import Time
import numpy as np
import pytest
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from ros_helpers import run_json, wait_for
from std_msgs.msg import Header
from std_srvs.srv import Trigger
from test_simulator import make_test_basis
from vocaltract.control.commands import ALL_COMMANDS
from vocaltract.io.bag import bag_is_complete
from vocaltract.physics.model import Model
from vocaltract_msgs.msg import Commands
from vocaltract_ros import bringup
from vocaltract_ros.simulator.inputs import commands_accepted, commands_problem, \
    CommandsDecoder

PERIOD_NS = 5_000_000  # 200 Hz
#: Commands of the flood, published at once (thousands of times the simulator's 200 Hz),
#: and every how many of them one is malformed.
FLOOD = 4000
BAD_EVERY = 97
#: Malformed amplitudes, in turn: (command index, value).
BAD_VALUES = ((0, float('nan')), (1, 6.5), (6, 1.5), (3, float('-inf')), (6, -0.1))
#: Longest waits [s] (a loaded 2-core machine; nothing here is a speed target).
WAIT_S = 120.0


@pytest.fixture(scope='module')
def model():
    return Model.from_config()


def _amplitudes(k):
    """The amplitudes of flood message ``k``: valid, alternating, or malformed."""
    a = np.zeros(len(ALL_COMMANDS))
    a[0] = 0.5 if k % 2 else -0.5
    a[6] = 0.1
    if k % BAD_EVERY == BAD_EVERY - 1:
        index, value = BAD_VALUES[(k // BAD_EVERY) % len(BAD_VALUES)]
        a[index] = value
    return a


def _message(k):
    return Commands(**{name: float(v) for name, v in zip(ALL_COMMANDS, _amplitudes(k))},
                    header=Header(frame_id=f'flood {k}'))


def _read(bag):
    """{topic: [message, ...]} decoded by rosbags from the bag's own schemas."""
    out = {}
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection, _, raw in reader.messages():
            out.setdefault(connection.topic, []).append(
                reader.deserialize(raw, connection.msgtype))
    return out


def _ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _call(node, service):
    client = node.create_client(Trigger, service)
    assert client.wait_for_service(timeout_sec=WAIT_S), service
    future = client.call_async(Trigger.Request())
    wait_for(future.done, timeout=WAIT_S, what=f'{service} to answer')
    return future.result()


def test_a_flood_of_commands_is_taken_counted_and_recorded(ros_context, make_node, model,
                                                           tmp_path):
    basis, basis_file = make_test_basis(model, tmp_path / 'basis.yaml')
    bag = tmp_path / 'bag'
    options = bringup.options(no_commander=True, no_fitter=True, no_acoustics=True,
                              output=str(bag), basis_file=basis_file, real_time_factor=1.0)
    composed = bringup.Bringup(options, context=ros_context, model=model)
    node = make_node()
    # keep last FLOOD: nothing leaves the writer's history before every reader has it
    flood = node.create_publisher(Commands, '/commands', QoSProfile(
        depth=FLOOD, reliability=ReliabilityPolicy.RELIABLE))
    sim = composed.simulator
    try:
        composed.start()
        wait_for(lambda: flood.get_subscription_count() >= 2, timeout=WAIT_S,
                 what='the simulator and the recorder on /commands')
        for k in range(FLOOD):
            flood.publish(_message(k))
        assert flood.wait_for_all_acked(Duration(seconds=WAIT_S))
        bad = sum(1 for k in range(FLOOD) if k % BAD_EVERY == BAD_EVERY - 1)
        wait_for(lambda: sim.statistics()['commands_accepted'] +
                 sim.statistics()['commands_rejected'] >= FLOOD, timeout=WAIT_S,
                 what='the simulator to take every flood message')
        stats = sim.statistics()
        assert stats['commands_rejected'] == bad
        assert stats['commands_accepted'] == FLOOD - bad
        # still running and answering: its services, and the simulation goes on
        assert _call(node, '/simulator/pause').success
        assert _call(node, '/simulator/resume').success
        after = sim.simulation_time_ns
        wait_for(lambda: sim.simulation_time_ns >= after + 20 * PERIOD_NS, timeout=WAIT_S,
                 what='the simulation to go on after the flood')
        assert sim.input_source == 'commands'
        summary = composed.finish()
    finally:
        composed.destroy()
    assert summary['bag_complete'] and bag_is_complete(bag)
    data = _read(bag)
    # every flood message recorded, in order (the malformed ones too: they were published)
    recorded = [m.header.frame_id for m in data['/commands']]
    assert recorded == [f'flood {k}' for k in range(FLOOD)]
    # every state, on the grid from t = 0, the same stamps on each state topic
    clock = np.array([_ns(m.clock) for m in data['/clock']])
    assert clock.size == summary['simulator']['publishes']
    assert clock[0] == 0 and np.all(np.diff(clock) == PERIOD_NS)
    for topic in ('/articulator_state', '/mesh_state', '/muscle_state'):
        np.testing.assert_array_equal([_ns(m.header.stamp) for m in data[topic]], clock,
                                      err_msg=topic)
    # the last valid message of the flood is the input in force at the end
    last = max(k for k in range(FLOOD) if commands_accepted(_amplitudes(k)[None])[0])
    np.testing.assert_allclose(data['/muscle_state'][-1].lambda_m,
                               basis.to_lambda(_amplitudes(last), model.lambda_range()),
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize('frame_id', ['', 'x', 'flood 1', 'vocaltract', 'é' * 9])
def test_the_decoder_reads_what_rclpy_deserialises(frame_id):
    decoder = CommandsDecoder()
    assert decoder.fast
    msg = Commands(**{name: 0.1 * (i + 1) for i, name in enumerate(ALL_COMMANDS)},
                   header=Header(frame_id=frame_id, stamp=Time(sec=12, nanosec=345)))
    stamps, values, decoded = decoder.decode([serialize_message(msg), b'\x00\x01\x00\x00'])
    assert decoded.tolist() == [True, False]
    assert stamps[0] == 12_000_000_345
    np.testing.assert_array_equal(values[0], [getattr(msg, n) for n in ALL_COMMANDS])
    assert np.isnan(values[1]).all()


def test_vectorised_validation_agrees_with_the_per_message_rule():
    rng = np.random.default_rng(25)
    values = rng.uniform(-8.0, 8.0, (2000, len(ALL_COMMANDS)))
    values[:, 6] = rng.uniform(-0.5, 1.5, 2000)
    values[rng.integers(0, 2000, 50), rng.integers(0, 7, 50)] = np.nan
    values[rng.integers(0, 2000, 50), rng.integers(0, 7, 50)] = np.inf
    values[:5] = [[6, -6, 0, 0, 0, 0, 1], [0] * 7, [6.0001, 0, 0, 0, 0, 0, 0],
                  [0, 0, 0, 0, 0, 0, -1e-12], [0, 0, 0, 0, 0, 0, 1 + 1e-12]]
    expected = [commands_problem(row) == '' for row in values]
    assert commands_accepted(values).tolist() == expected
    assert expected[:5] == [True, True, False, False, False]


def test_reduced_bench_flood_reports_what_it_measured(executable, tmp_path):
    """bench_flood as a user runs it, reduced (1000 Commands at 2 kHz): its report means what
    it says; no speed is checked (that is the benchmark's own output)."""
    result = run_json([executable('bench_flood'), '--rates-hz', '2000', '--flood-s', '0.5',
                       '--before-s', '0.2', '--after-s', '0.2', '--json'], tmp_path)
    assert result['ros_domain_id'] == int(os.environ['ROS_DOMAIN_ID'])
    (r,) = result['runs']
    assert r['rate_hz'] == 2000.0 and r['bag_complete']
    assert r['flood']['published'] == 1000 and r['flood']['acknowledged']
    assert r['flood']['achieved_hz'] > 0
    # keep last 1000 holds the whole flood: every message reaches both readers
    commands = r['messages']['/commands']
    assert commands['recorded'] == 1000 and commands['lost'] == 0 and commands['in_order']
    assert r['commands_accepted'] == 1000 and r['commands_rejected'] == 0
    for topic in ('/clock', '/articulator_state', '/mesh_state', '/muscle_state'):
        assert r['messages'][topic]['grid_holes'] == 0, topic
        assert r['messages'][topic]['recorded'] == round(r['simulation_time_s'] * 200) + 1
        assert r['messages'][topic]['lag_max_s'] >= 0.0, topic
    assert r['flood_chunks'] > 0 and r['lateness_ms']['max'] >= r['lateness_ms']['p50']
    assert r['messages_lost_total'] == 0
    assert set(result['targets_met']) == {'2000_hz'}
