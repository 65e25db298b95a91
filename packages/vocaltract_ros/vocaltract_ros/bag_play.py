"""bag_play node: publishes a bag's messages with their recorded timing.

``ros2 bag play`` is not available from PyPI (ROS_ENV.md), so this node replays what the
project's bags hold: e.g. the ``/lambda`` stream of ``vocaltract fit-sequence`` (a fitted
recording) into the simulator's raw-lambda input, or a recorded run's commands. The messages
of the chosen topics (parameter ``topics``, default ``[/lambda]``) are read from the bag's
MCAP file (``bag``: the bag folder or the .mcap file) and published, as the serialised bytes
the bag holds, on the same topic names made relative (``/lambda`` -> ``lambda``, so a
namespace applies), each at ``start + (log_time - first log_time) / rate`` of wall time
(``rate``: playback speed, 1 = as recorded). Playback starts once every topic has at least
``wait_subscribers`` subscribers or after ``wait_s`` seconds; ``loop`` plays again from the
start. Publishers are reliable with depth ``depth``. The node logs what it played
(:meth:`BagPlayer.statistics`) and, run as an executable without ``loop``, exits 0 at the
end (1 if the bag cannot be read or has none of the topics).

Run::

    bag_play --ros-args -p bag:=runs/recording/fit/bag -p topics:="[/lambda]" -p rate:=1.0
"""

import sys
import threading
import time
from pathlib import Path

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from vocaltract.errors import VocalTractError

from .msg_definitions import message_class
from .spin import init, report_failure


class PlayError(VocalTractError):
    """The bag cannot be played (unreadable, or none of the topics)."""


def read_messages(bag: str, topics) -> list[tuple[int, str, str, bytes]]:
    """``(log_time_ns, topic, msgtype, cdr bytes)`` of ``topics`` in the bag, in log-time
    order."""
    from mcap.reader import make_reader

    path = Path(bag)
    files = sorted(path.glob('*.mcap')) if path.is_dir() else [path]
    if not files or not all(f.is_file() for f in files):
        raise PlayError(f'no .mcap file in {bag}')
    out = []
    try:
        for f in files:
            with open(f, 'rb') as stream:
                for schema, channel, message in make_reader(stream).iter_messages(
                        topics=list(topics)):
                    out.append((message.log_time, channel.topic, schema.name, message.data))
    except Exception as exc:                  # noqa: BLE001 -- any decoding failure
        raise PlayError(f'cannot read {bag}: {exc}') from exc
    if not out:
        raise PlayError(f'{bag} has no messages on {list(topics)}')
    out.sort(key=lambda m: m[0])
    return out


class BagPlayer(Node):
    """Plays a bag (see the module docstring); :attr:`done` is set at the end."""

    def __init__(self, **kwargs):
        super().__init__('bag_play', **kwargs)

        def declare(name, value, description):
            self.declare_parameter(name, value, ParameterDescriptor(description=description,
                                                                    read_only=True))
            return self.get_parameter(name).value
        bag = declare('bag', '', 'bag folder (or .mcap file) to play')
        topics = declare('topics', ['/lambda'], 'topics to play (names as in the bag)')
        self._rate = float(declare('rate', 1.0, 'playback speed [-], 1 = as recorded'))
        self._wait_subscribers = int(declare('wait_subscribers', 1, 'subscribers each topic '
                                             'needs before playback starts'))
        self._wait_s = float(declare('wait_s', 10.0, 'longest wait for them [s]'))
        self._loop = bool(declare('loop', False, 'play again from the start at the end'))
        depth = int(declare('depth', 100, 'publisher queue depth'))
        if not self._rate > 0:
            raise PlayError(f'rate must be > 0, got {self._rate}')
        self._messages = read_messages(bag, topics)
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        types = {topic: msgtype for _, topic, msgtype, _ in self._messages}
        self._pubs = {topic: self.create_publisher(message_class(msgtype), topic.lstrip('/'),
                                                   qos) for topic, msgtype in types.items()}
        self._stats = {'published': 0, 'loops': 0}
        self._lock = threading.Lock()
        self.done = threading.Event()
        span = (self._messages[-1][0] - self._messages[0][0]) * 1e-9
        self.get_logger().info(f'{len(self._messages)} messages on {sorted(types)} over '
                               f'{span:.2f} s from {bag}, rate {self._rate}')
        self._thread = threading.Thread(target=self._play, name='bag_play', daemon=True)
        self._thread.start()

    def statistics(self) -> dict:
        """Messages published and loops completed."""
        with self._lock:
            return dict(self._stats)

    def _play(self):
        deadline = time.monotonic() + self._wait_s
        while time.monotonic() < deadline and self.context.ok() and any(
                p.get_subscription_count() < self._wait_subscribers
                for p in self._pubs.values()):
            time.sleep(0.05)
        first = self._messages[0][0]
        while self.context.ok():
            start = time.monotonic()
            for log_ns, topic, _, data in self._messages:
                delay = start + (log_ns - first) * 1e-9 / self._rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                if not self.context.ok():
                    break
                self._pubs[topic].publish(data)
                with self._lock:
                    self._stats['published'] += 1
            with self._lock:
                self._stats['loops'] += 1
            if not self._loop:
                break
        self.get_logger().info(f'played {self.statistics()}')
        self.done.set()


def main(args=None):
    """Play the bag; exit 0 at its end (1: cannot start)."""
    node = None
    try:
        init(args=args)
        node = BagPlayer()
        while rclpy.ok() and not node.done.is_set():
            rclpy.spin_once(node, timeout_sec=0.1)
        return 0
    except KeyboardInterrupt:
        return 0
    except VocalTractError as err:
        return report_failure(err)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
