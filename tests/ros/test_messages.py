"""The simulator's serialised templates: their bytes decode (rclpy's own deserialiser) to the
message built field by field, and their numbers are the model's accessors'."""

import numpy as np
import pytest
from geometry_msgs.msg import Point
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray
from vocaltract.physics.model import Model
from vocaltract_msgs.msg import ArticulatorState, MeshState
from vocaltract_msgs.msg import MuscleState
from vocaltract_ros.simulator.messages import (MarkerBuilder, MessageLayoutError,
                                               MUSCLE_ARRAYS, Serialised, StateMessages,
                                               StatePublisher)

from ros_helpers import wait_for, wait_for_subscribers


@pytest.fixture(scope='module')
def moved():
    """(model, a state 50 ms after a lambda step away from rest, its lambda)."""
    model = Model.from_config()
    lam = model.rest_lengths() - 0.003
    state, _ = model.advance(model.rest_state(), np.tile(lam, (50, 1)))
    return model, state, lam


def test_fill_is_the_reference_serialisation():
    rng = np.random.default_rng(3)
    template = Serialised(MeshState(header=Header(frame_id='f'), rows=2, cols=3),
                          ['header.stamp'], arrays=[('x', 6), ('vy', 6)])
    x, vy = rng.normal(size=6), rng.normal(size=6)
    expected = MeshState(header=Header(frame_id='f'), rows=2, cols=3, x=x.tolist(),
                         vy=vy.tolist())
    expected.header.stamp.sec, expected.header.stamp.nanosec = 7, 123
    assert deserialize_message(template.fill(7, 123, (), (x, vy)), MeshState) == expected

    # sequences of messages (float64 Points, float32 colours), indexed paths, two stamps
    def markers():
        return MarkerArray(markers=[
            Marker(header=Header(frame_id='f'), ns='a', points=[Point() for _ in range(3)]),
            Marker(header=Header(frame_id='f'), ns='b',
                   colors=[ColorRGBA() for _ in range(2)])])

    template = Serialised(markers(), ['markers[0].header.stamp', 'markers[1].header.stamp'],
                          scalars=['markers[1].pose.position.y'],
                          arrays=[('markers[0].points', 3), ('markers[1].colors', 2)])
    points = rng.normal(size=(3, 3))
    colours = rng.uniform(size=(2, 4)).astype(np.float32)
    expected = markers()
    for marker in expected.markers:
        marker.header.stamp.sec, marker.header.stamp.nanosec = 2, 5
    expected.markers[0].points = [Point(x=a, y=b, z=c) for a, b, c in points.tolist()]
    expected.markers[1].colors = [ColorRGBA(r=r, g=g, b=b, a=a)
                                  for r, g, b, a in colours.tolist()]
    expected.markers[1].pose.position.y = 0.25
    filled = template.fill(2, 5, [0.25], (points, colours))
    assert deserialize_message(filled, MarkerArray) == expected


def test_a_field_that_does_not_change_alone_is_refused():
    with pytest.raises(MessageLayoutError, match='not 2 messages'):
        Serialised(MarkerArray(markers=[Marker(points=[Point()])]),
                   ['markers[0].header.stamp'], arrays=[('markers[0].points', 2)])


def test_state_messages_carry_the_model_state(moved):
    """Every number of the published bytes (written by compiled code) is the model's
    accessor's, bit for bit, and every stamp the given time."""
    model, state, lam = moved
    messages = StateMessages(model, state)
    raw_clock = messages.serialise(state, lam, 1_500_000_000)[0]
    clock = deserialize_message(raw_clock, Clock).clock
    assert (clock.sec, clock.nanosec) == (1, 500_000_000)
    articulators, mesh, muscles = messages.decoded(state, lam, 1_500_000_000)
    for msg in (articulators, mesh, muscles):
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 500_000_000)
    for name, value in model.bones(state).items():
        assert getattr(articulators, name) == value, name
    landmarks = model.landmarks(state)
    for name in ('MN', 'TT', 'TB', 'TD'):
        point = getattr(articulators, name.lower())
        assert [point.x, point.y] == list(landmarks[name]), name
    nodes, velocities = model.node_positions(state), model.node_velocities(state)
    np.testing.assert_array_equal(np.column_stack((mesh.x, mesh.y)), nodes)
    np.testing.assert_array_equal(np.column_stack((mesh.vx, mesh.vy)), velocities)
    np.testing.assert_array_equal(mesh.contact_force,
                                  np.hypot(*model.contact_forces(state).T))
    expected = model.muscle_state(state, lam)
    for field, name in zip(MUSCLE_ARRAYS, ('lambda', 'length', 'rate', 'activation',
                                           'force')):
        np.testing.assert_array_equal(getattr(muscles, field), expected[name], field)
    assert isinstance(articulators, ArticulatorState)
    # a second state into the same buffers: nothing of the first one stays (compared
    # decoded: the templates' padding bytes are the serialiser's garbage)
    later, _ = model.advance(state, np.tile(lam * 0.99, (20, 1)))
    fresh = StateMessages(model, state)
    assert messages.decoded(later, lam * 0.99, 7) == fresh.decoded(later, lam * 0.99, 7)


def test_markers_carry_the_model_state(moved):
    model, state, lam = moved
    array = deserialize_message(MarkerBuilder(model)(state, lam, 2_000_000_007), MarkerArray)
    tongue, palate, jaw, hyoid, larynx, fibres = array.markers
    assert [m.ns for m in array.markers] == list(MarkerBuilder.NAMESPACES)
    assert all((m.header.stamp.sec, m.header.stamp.nanosec) == (2, 7) for m in array.markers)

    def xy(points):
        return np.array([[p.x, p.y] for p in points])

    # every element edge of the tongue mesh, as pairs of current node positions
    nodes = model.node_positions(state)
    edges = {tuple(sorted(map(tuple, pair))) for pair in xy(tongue.points).reshape(-1, 2, 2)}
    expected = set()
    for element in model.geometry.elements:
        for a, b in zip(element, np.roll(element, -1)):
            expected.add(tuple(sorted((tuple(nodes[a]), tuple(nodes[b])))))
    assert edges == expected
    np.testing.assert_array_equal(xy(palate.points), model.geometry.palate)
    bones = model.bones(state)
    np.testing.assert_array_equal([jaw.pose.position.x, jaw.pose.position.y],
                                  model.landmarks(state)['MN'])
    assert (hyoid.pose.position.x, hyoid.pose.position.y) == (bones['hyoid_x'],
                                                              bones['hyoid_y'])
    assert larynx.pose.position.y == bones['larynx_height']
    # each fibre's path as consecutive segments, coloured by its force / f_max
    paths = model.fibre_paths(state)
    np.testing.assert_array_equal(xy(fibres.points), np.concatenate(
        [np.repeat(p, 2, axis=0)[1:-1] for p in paths]))
    level = np.clip(model.muscle_state(state, lam)['force'] / model.geometry.fibre_f_max, 0, 1)
    reds = np.repeat(level, [2 * (len(p) - 1) for p in paths])
    np.testing.assert_allclose([c.r for c in fibres.colors], reds, atol=1e-7)
    np.testing.assert_allclose([c.b for c in fibres.colors], 1.0 - reds, atol=1e-7)


def test_state_publisher_delivers_each_state_in_order(moved, make_node, namespace):
    """A batch published by rcl from compiled code (StatePublisher) reaches a subscriber
    as rclpy's deserialiser decodes the same state's bytes (StateMessages.decoded), every
    state of the batch, in order, on every topic; after close() it refuses to publish."""
    model, state, lam = moved
    states, lams = [state], [lam]
    for k in range(3):
        nxt, _ = model.advance(states[-1], np.tile(lam * (0.99 - 0.01 * k), (7, 1)))
        states.append(nxt)
        lams.append(lam * (0.99 - 0.01 * k))
    stamps = [1_000_000_000 + 5_000_000 * k for k in range(len(states))]
    node = make_node()
    types = (Clock, ArticulatorState, MeshState, MuscleState)
    names = ('clock', 'articulator_state', 'mesh_state', 'muscle_state')
    publishers = [node.create_publisher(t, f'{namespace}/{n}', 100)
                  for t, n in zip(types, names)]
    received = {n: [] for n in names}
    for t, n in zip(types, names):
        node.create_subscription(t, f'{namespace}/{n}', received[n].append, 100)
    wait_for_subscribers(publishers)
    messages = StateMessages(model, state)
    publisher = StatePublisher(messages, publishers)
    publisher.publish(states[:1], lams[:1], stamps[:1])
    publisher.publish(states[1:], lams[1:], stamps[1:])
    wait_for(lambda: all(len(r) == len(states) for r in received.values()),
             what='every state on every topic')
    reference = StateMessages(model, state)
    for k, (s, lam_k, ns) in enumerate(zip(states, lams, stamps)):
        expected = reference.decoded(s, lam_k, ns)
        got = tuple(received[n][k] for n in names[1:])
        assert got == expected, k
        clock = received['clock'][k].clock
        assert clock.sec * 1_000_000_000 + clock.nanosec == ns
    publisher.close()
    publisher.close()
    with pytest.raises(RuntimeError, match='after close'):
        publisher.publish(states[:1], lams[:1], stamps[:1])
