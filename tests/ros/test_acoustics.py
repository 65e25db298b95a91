"""The acoustics node: formants of simulated states, flagged degenerate states, audio chunks on
the simulation-time sample grid, the tract markers, its parameter file and executable; the
recorder records the new topics by default.

The states are the model's own, integrated from rest and turned into messages by the
simulator's message builder (the bytes the simulator publishes), 5 ms apart as at its 200 Hz.
"""

import signal
from pathlib import Path

import numpy as np
import pytest
from rclpy.parameter import Parameter
from ros_helpers import Collector, wait_for, wait_for_subscribers
from visualization_msgs.msg import Marker, MarkerArray
from vocaltract.physics.model import Model
from vocaltract_msgs.msg import ArticulatorState, Audio, Formants, MeshState, Voice
from vocaltract_ros import topics
from vocaltract_ros.acoustics import Acoustics, AcousticsError
from vocaltract_ros.simulator.messages import StateMessages
import yaml

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config' / 'acoustics.yaml'
PERIOD_NS = 5_000_000           # the simulator's 200 Hz
N_STATES = 40
AHEAD = 20        # states published ahead of the formants received


@pytest.fixture(scope='module')
def model():
    return Model.from_config()


@pytest.fixture(scope='module')
def simulated(model):
    """(ArticulatorState, MeshState) of N_STATES simulated states 5 ms apart from rest (stamps
    to be set), as the simulator publishes them."""
    state = model.rest_state()
    lam = model.rest_lengths() - 0.002
    chunk = np.tile(lam, (round(PERIOD_NS * 1e-9 / model.dt), 1))
    builder = StateMessages(model, state)
    out = []
    for _ in range(N_STATES):
        state, _ = model.advance(state, chunk)
        articulators, mesh, _ = builder.decoded(state, lam, 0)
        out.append((articulators, mesh))
    return out


def _stamped(msg, ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    return msg


def _ns(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


class _Probe:
    """Publishes state pairs into the namespace and collects what the node publishes."""

    def __init__(self, make_node, namespace):
        node = make_node(namespace=namespace)
        self.articulators = node.create_publisher(ArticulatorState, topics.ARTICULATOR_STATE,
                                                  100)
        self.mesh = node.create_publisher(MeshState, topics.MESH_STATE, 100)
        self.voice = node.create_publisher(Voice, topics.VOICE, 10)
        self.formants = Collector(node, Formants, topics.FORMANTS, qos=1000)
        self.audio = Collector(node, Audio, topics.AUDIO, qos=1000)
        self.markers = Collector(node, MarkerArray, topics.TRACT_MARKERS, qos=1000)

    def ready(self):
        wait_for_subscribers([self.articulators, self.mesh, self.voice])
        wait_for(lambda: all(c.subscription.get_publisher_count() for c in (
            self.formants, self.audio, self.markers)), what='the acoustics publishers')

    def publish(self, articulators, mesh, ns):
        # the mesh first: the pairing does not depend on the order
        self.mesh.publish(_stamped(mesh, ns))
        self.articulators.publish(_stamped(articulators, ns))

    def publish_all(self, pairs, stamps):
        """Publish the pairs at the stamps, never more than AHEAD states ahead of the
        formants received (the subscriptions keep the last 100 of a burst)."""
        for k, ((articulators, mesh), ns) in enumerate(zip(pairs, stamps)):
            wait_for(lambda: len(self.formants.messages) >= k - AHEAD,
                     what='the node to follow the states')
            self.publish(articulators, mesh, ns)


def _node(make_node, namespace, model, **parameters):
    return make_node(Acoustics, namespace=namespace, geometry=model.geometry,
                     parameter_overrides=[Parameter(k, value=v) for k, v in parameters.items()])


def test_formants_of_simulated_states_at_their_stamps(make_node, namespace, model, simulated):
    node = _node(make_node, namespace, model)
    probe = _Probe(make_node, namespace)
    probe.ready()
    start_ns = 3_000_000_000
    stamps = [start_ns + k * PERIOD_NS for k in range(N_STATES)]
    probe.publish_all(simulated, stamps)
    messages = probe.formants.wait(N_STATES)
    assert [_ns(m.header) for m in messages] == stamps     # one per state, its stamp, in order
    for m in messages:
        assert m.valid and not m.closure and m.message == ''
        f, b = np.asarray(m.frequencies_hz), np.asarray(m.bandwidths_hz)
        assert f.shape == b.shape == (5,)
        # a near-neutral vowel of an adult female tract (Peterson & Barney 1952 range the
        # vowels' F1 over about 300-1000 Hz, F2 over 800-2800 Hz; a neutral tract of ~15 cm
        # resonates near 580, 1750 Hz)
        assert 200.0 < f[0] < 1000.0 and 800.0 < f[1] < 2800.0, f
        assert np.all(np.diff(f[np.isfinite(f)]) > 0) and np.all(b[np.isfinite(f)] > 0)
        lengths, areas = np.asarray(m.section_lengths_m), np.asarray(m.areas_m2)
        assert lengths.shape == areas.shape and lengths.size > 10
        assert np.all(lengths > 0) and np.all(areas > 0)
        assert 0.12 < lengths.sum() < 0.20      # an adult vocal tract, glottis to lips [m]
        assert np.all(areas < 10e-4)            # below 10 cm^2
    assert (node.statistics()['invalid'], node.statistics()['states_missed']) == (0, 0)
    # the outline: two LINE_STRIPs in the model frame, at 10 Hz of simulation time (0.2 s of
    # states: the marker periods starting at 3.0, 3.1 s)
    wait_for(lambda: len(probe.markers.messages) >= 2, what='two tract marker arrays')
    array = probe.markers.messages[0]
    assert [mk.type for mk in array.markers] == [Marker.LINE_STRIP] * 2
    assert {mk.header.frame_id for mk in array.markers} == {'vocaltract'}
    assert [_ns(mk.header) for mk in array.markers] == [start_ns] * 2
    assert all(len(mk.points) >= 10 for mk in array.markers)
    assert [_ns(a.markers[0].header) for a in probe.markers.messages] == \
        [start_ns, start_ns + 100_000_000]


def test_degenerate_states_are_flagged_and_the_node_keeps_running(make_node, namespace, model,
                                                                  simulated):
    node = _node(make_node, namespace, model)
    probe = _Probe(make_node, namespace)
    probe.ready()
    articulators, mesh = simulated[-1]
    x = np.array(mesh.x)
    nan = MeshState(header=mesh.header, rows=mesh.rows, cols=mesh.cols, x=x.tolist(),
                    y=list(mesh.y), vx=list(mesh.vx), vy=list(mesh.vy),
                    contact_force=list(mesh.contact_force))
    nan.x[5] = float('nan')
    small = MeshState(header=mesh.header, rows=mesh.rows - 1, cols=mesh.cols,
                      x=x[:-mesh.cols].tolist(), y=list(mesh.y)[:-mesh.cols])
    # the upper tongue surface pushed 3 cm up: through the palate
    y = np.array(mesh.y)
    y[model.geometry.upper_surface] += 0.03
    crossed = MeshState(header=mesh.header, rows=mesh.rows, cols=mesh.cols, x=x.tolist(),
                        y=y.tolist())
    sequence = [mesh, nan, small, crossed, mesh]
    for k, m in enumerate(sequence):
        if k == 2:     # a malformed voice on the way: refused, the node goes on
            probe.voice.publish(Voice(f0_hz=float('nan'), voicing=1.0))
        probe.publish(articulators, m, 1_000_000_000 + k * PERIOD_NS)
    out = probe.formants.wait(len(sequence))
    assert [m.valid for m in out] == [True, False, False, True, True]
    assert 'non-finite' in out[1].message
    assert 'mesh' in out[2].message and f'{mesh.rows - 1} x {mesh.cols}' in out[2].message
    for m in out[1:3]:
        assert not (m.frequencies_hz or m.bandwidths_hz or m.section_lengths_m or m.areas_m2)
    assert out[3].closure and not out[0].closure and not out[4].closure    # flagged
    np.testing.assert_array_equal(out[4].frequencies_hz, out[0].frequencies_hz)
    wait_for(lambda: node.statistics()['voice_refused'] == 1, what='the refused voice')
    stats = node.statistics()
    assert (stats['states'], stats['invalid'], stats['closures']) == (5, 2, 1)


@pytest.mark.parametrize('chunk_s', [0.05, 0.03])
def test_audio_chunks_cover_the_simulated_time_at_the_sample_rate(make_node, namespace, model,
                                                                  simulated, chunk_s):
    node = _node(make_node, namespace, model, audio_chunk_s=chunk_s)
    probe = _Probe(make_node, namespace)
    probe.ready()
    start_ns = 2_000_000_000
    n = 101                       # 100 periods: 0.5 s of simulation
    lost = (50, 51)               # two states that never come: the sound glides over them
    kept = [k for k in range(n) if k not in lost]
    probe.publish_all([simulated[k % len(simulated)] for k in kept],
                      [start_ns + k * PERIOD_NS for k in kept])
    probe.formants.wait(len(kept))
    doc = yaml.safe_load((ROOT / 'config' / 'acoustics_model.yaml').read_text())
    rate = doc['synthesis']['sample_rate_hz']
    assert node.sample_rate_hz == rate >= 16000
    chunk = round(chunk_s * rate)
    expected = int(0.5 * rate) // chunk        # whole chunks of the 0.5 s simulated
    chunks = probe.audio.wait(expected)
    wait_for(lambda: node.statistics()['states'] == len(kept), what='every state')
    assert node.statistics()['states_missed'] == len(lost)
    assert len(probe.audio.messages) == expected   # no more: the rest waits for the next
    for k, m in enumerate(chunks):
        assert m.sample_rate_hz == rate and len(m.samples) == chunk
        first = round(2.0 * rate) + k * chunk                    # its first sample's index
        assert _ns(m.header) == first * 1_000_000_000 // rate   # the time of that sample
    audio = np.concatenate([np.asarray(m.samples) for m in chunks])
    assert np.all(np.isfinite(audio)) and np.abs(audio).max() <= 1.0
    assert np.abs(audio).max() > 1e-3      # voiced by default: not silence


def test_states_back_in_time_start_a_new_audio_stream(make_node, namespace, model,
                                                      simulated):
    """A new simulation (states from t = 1 s after states up to 5.2 s): the audio starts over
    on the new times, the unpublished rest of the old stream dropped; a silent voice
    (voicing 0, aspiration only) is quieter than the voiced default."""
    node = _node(make_node, namespace, model, audio_chunk_s=0.1)
    probe = _Probe(make_node, namespace)
    probe.ready()
    rate = node.sample_rate_hz
    chunk = round(0.1 * rate)
    first = [5_000_000_000 + k * PERIOD_NS for k in range(41)]      # 5.0 .. 5.2 s
    probe.publish_all(simulated + simulated[:1], first)
    voiced = probe.audio.wait(2)
    probe.voice.publish(Voice(f0_hz=150.0, voicing=0.0))
    wait_for(lambda: node.statistics()['voice_accepted'] == 1, what='the voice')
    second = [1_000_000_000 + k * PERIOD_NS for k in range(41)]     # 1.0 .. 1.2 s
    formants_before = len(probe.formants.messages)
    probe.formants.messages.clear()
    probe.publish_all(simulated + simulated[:1], second)
    probe.formants.wait(41)
    chunks = probe.audio.wait(4)
    assert formants_before == 41 and node.statistics()['streams'] == 2
    assert node.statistics()['states_missed'] == 0
    assert [_ns(m.header) for m in chunks] == [
        5_000_000_000, 5_000_000_000 + chunk * 1_000_000_000 // rate,
        1_000_000_000, 1_000_000_000 + chunk * 1_000_000_000 // rate]
    loud = np.concatenate([m.samples for m in voiced])
    quiet = np.concatenate([m.samples for m in chunks[2:]])
    assert np.sqrt(np.mean(quiet ** 2)) < 0.5 * np.sqrt(np.mean(loud ** 2))


def test_parameter_file_is_the_declared_parameters(make_node, namespace, model):
    node = _node(make_node, namespace, model)
    shipped = yaml.safe_load(CONFIG.read_text())['acoustics']['ros__parameters']
    declared = {name: node.get_parameter(name).value for name in node._parameters
                if name not in ('use_sim_time', 'start_type_description_service')}  # rclpy's
    assert shipped == declared
    for name in shipped:
        descriptor = node.describe_parameter(name)
        assert '[' in descriptor.description and descriptor.read_only, name
    with pytest.raises(AcousticsError, match='audio_chunk_s'):
        _node(make_node, namespace, model, audio_chunk_s=5.0)


def test_executable_publishes_formants_and_exits_cleanly(executable, make_node, namespace,
                                                         processes, simulated):
    probe = _Probe(make_node, namespace)
    process = processes([executable('acoustics'), '--ros-args', '--params-file', str(CONFIG),
                         '-r', f'__ns:={namespace}'])
    articulators, mesh = simulated[0]
    k = 0

    def answered():
        nonlocal k
        assert process.poll() is None, process.communicate()
        probe.publish(articulators, mesh, 1_000_000_000 + k * PERIOD_NS)
        k += 1
        return probe.formants.messages
    wait_for(answered, timeout=300, interval=0.05, what='formants from the executable')
    assert probe.formants.messages[0].valid
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=30) == 0, process.stderr.read()[-3000:]

    bad = processes([executable('acoustics'), '--ros-args', '-r', f'__ns:={namespace}',
                     '-p', 'audio_chunk_s:=5.0'])
    _, stderr = bad.communicate(timeout=300)
    assert bad.returncode == 1
    assert stderr.strip().splitlines()[-1].startswith('acoustics: error: ')
    assert 'audio_chunk_s' in stderr


def test_the_recorder_records_the_sound_topics_by_default():
    shipped = yaml.safe_load((ROOT / 'config' / 'recorder.yaml').read_text())
    assert shipped['recorder']['ros__parameters']['topics'] == list(topics.ALL_TOPICS)
    for topic in ('voice', 'formants', 'audio', 'tract_markers'):
        assert topic in topics.ALL_TOPICS


def test_the_voice_applies_from_its_stamp_however_late_the_states_come(make_node, namespace,
                                                                       model, simulated):
    """A voice stamped at the 20th state's time, published before any state: the states
    before it keep the default lips, those from it on take its closed lips (a closure of the
    lip sections, Maeda's lip height blocked at zero), whatever the order of arrival."""
    node = _node(make_node, namespace, model)
    probe = _Probe(make_node, namespace)
    probe.ready()
    start_ns = 1_000_000_000
    stamps = [start_ns + k * PERIOD_NS for k in range(N_STATES)]
    closed = Voice(f0_hz=200.0, voicing=1.0, lip_aperture=-6.0, lip_protrusion=0.0)
    probe.voice.publish(_stamped(closed, stamps[20]))
    wait_for(lambda: node.statistics()['voice_accepted'] == 1, what='the voice')
    probe.publish_all(simulated, stamps)
    messages = probe.formants.wait(N_STATES)
    assert [m.closure for m in messages] == [False] * 20 + [True] * 20
    default_lip, closed_lip = messages[19].areas_m2[-1], messages[20].areas_m2[-1]
    assert closed_lip < 1e-6 < default_lip
