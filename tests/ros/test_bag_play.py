"""bag_play: a bag's lambda stream replayed into the simulator, which applies each lambda in
the bag's order (muscle_state echoes the lambda applied during each chunk)."""

import numpy as np
import pytest
from rclpy.parameter import Parameter

from vocaltract.io.bag import BagWriter, qos_dict, read_bag
from vocaltract.io.bag.messages import lambda_message, msgtype, typestore
from vocaltract.physics.model import Model
from vocaltract_msgs.msg import MuscleState
from vocaltract_ros.bag_play import BagPlayer, PlayError
from vocaltract_ros.simulator import Simulator

from ros_helpers import Collector, wait_for

#: Lambdas in the bag: rest lengths minus these offsets [m], one message every PERIOD_S.
OFFSETS_M = (0.002, 0.004, 0.001, 0.003)
PERIOD_S = 0.25


@pytest.fixture(scope='module')
def lambdas():
    model = Model.from_config()
    lo, hi = model.lambda_range()
    return model.fibre_names, [np.clip(model.rest_lengths() - d, lo, hi) for d in OFFSETS_M]


def _bag(path, names, lams):
    store = typestore()
    t = msgtype('Lambda')
    with BagWriter(path) as writer:
        ch = writer.add_topic('/lambda', t, store.generate_msgdef(t)[0], [qos_dict()])
        for i, lam in enumerate(lams):
            s = 1.0 + i * PERIOD_S
            writer.write(ch, int(s * 1e9), store.serialize_cdr(lambda_message(names, lam, s), t))
    return path


def test_the_simulator_applies_the_bags_lambdas_in_order(make_node, namespace, tmp_path,
                                                         lambdas):
    names, lams = lambdas
    bag = _bag(tmp_path / 'bag', names, lams)
    make_node(Simulator, namespace=namespace, parameter_overrides=[
        Parameter('real_time_factor', value=1.0), Parameter('lambda_timeout_s', value=0.0)])
    probe = make_node(namespace=namespace)
    muscles = Collector(probe, MuscleState, 'muscle_state', qos=5000)
    wait_for(lambda: muscles.messages, timeout=60, what='the simulator running')
    player = make_node(BagPlayer, namespace=namespace, parameter_overrides=[
        Parameter('bag', value=str(bag)), Parameter('wait_subscribers', value=1)])
    wait_for(player.done.is_set, timeout=30, what='the bag played')
    assert player.statistics() == {'published': len(lams), 'loops': 1}

    def applied():
        seen = []
        for m in muscles.messages:
            hit = [i for i, lam in enumerate(lams) if np.allclose(m.lambda_m, lam, atol=1e-12)]
            if hit and (not seen or seen[-1] != hit[0]):
                seen.append(hit[0])
        return seen
    wait_for(lambda: applied() == list(range(len(lams))), timeout=30,
             what='every lambda of the bag applied, in order')


def test_a_bag_without_the_topics_is_refused(make_node, tmp_path, lambdas):
    names, lams = lambdas
    bag = _bag(tmp_path / 'bag', names, lams)
    with pytest.raises(PlayError, match='no messages'):
        make_node(BagPlayer, parameter_overrides=[Parameter('bag', value=str(bag)),
                                                  Parameter('topics', value=['/commands'])])
    with pytest.raises(PlayError, match='no .mcap'):
        make_node(BagPlayer, parameter_overrides=[Parameter('bag', value=str(tmp_path))])


def test_an_imported_recording_is_fitted_live(make_node, namespace, tmp_path):
    """vocaltract import's observed_bag played into a running fitter: every frame of a
    synthetic XRMB session (pellets on a simulated tongue) is answered (fitted or, while the
    first, cold fit finds the coils, skipped: the fitter fits the newest frame) by
    successful fits whose coils are within 0.5 mm of their observed positions, the last
    frame among them."""
    from vocaltract.cli import main
    from vocaltract.io.recordings import synthetic
    from vocaltract_msgs.msg import FittedFrame
    from vocaltract_ros.fitter import Fitter

    frames = 10
    synthetic.synth_recording(tmp_path, frames=frames, noise_m=5e-5, seed=2)
    assert main(['import', 'xrmb', str(tmp_path / 'session.txy'), '--palate',
                 str(tmp_path / 'session_pal.dat'), '--out', str(tmp_path / 'import')]) == 0
    make_node(Fitter, namespace=namespace)
    probe = make_node(namespace=namespace)
    fitted = Collector(probe, FittedFrame, 'fitted_frame', qos=1000)
    player = make_node(BagPlayer, namespace=namespace, parameter_overrides=[
        Parameter('bag', value=str(tmp_path / 'import' / 'observed_bag')),
        Parameter('topics', value=['/observed_frame']), Parameter('rate', value=0.05),
        Parameter('wait_subscribers', value=1)])
    wait_for(player.done.is_set, timeout=60, what='the bag played')
    wait_for(lambda: len(fitted.messages) + sum(m.skipped for m in fitted.messages) >= frames,
             timeout=240, what='every frame answered')
    msgs = fitted.messages
    assert len(msgs) + sum(m.skipped for m in msgs) == frames
    last = read_bag(tmp_path / 'import' / 'observed_bag')['/observed_frame'].t[-1]
    assert len(msgs) >= frames // 2
    assert abs(msgs[-1].header.stamp.sec + 1e-9 * msgs[-1].header.stamp.nanosec - last) < 1e-6
    assert all(m.success for m in msgs), [m.message for m in msgs if not m.success]
    assert max(m.node_distance_max for m in msgs) <= 5e-4


def test_bag_play_executable_plays_and_exits(executable, make_node, namespace, processes,
                                             tmp_path, lambdas):
    """The installed ``bag_play`` as a user starts it: it publishes every lambda of the bag
    (in order) on its namespace's ``lambda`` and exits 0 at the end."""
    from vocaltract_msgs.msg import Lambda

    names, lams = lambdas
    bag = _bag(tmp_path / 'bag', names, lams)
    probe = make_node(namespace=namespace)
    got = Collector(probe, Lambda, 'lambda', qos=100)
    process = processes([executable('bag_play'), '--ros-args', '-r', f'__ns:={namespace}',
                         '-p', f'bag:={bag}', '-p', 'rate:=4.0'])
    assert process.wait(timeout=60) == 0, process.stderr.read()
    wait_for(lambda: len(got.messages) == len(lams), timeout=10, what='every lambda')
    for m, lam in zip(got.messages, lams):
        assert np.allclose(m.lambda_m, lam)
