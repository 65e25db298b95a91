"""bag_play: a bag's lambda stream replayed into the simulator, which applies each lambda in
the bag's order (muscle_state echoes the lambda applied during each chunk)."""

import numpy as np
import pytest
from rclpy.parameter import Parameter

from vocaltract.io.bag import BagWriter, qos_dict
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
