"""fit_to_lambda node: the fitted lambdas drive the simulator (issue 16).

Subscribes to ``fitted_frame`` (vocaltract_msgs/FittedFrame, the fitter's live inversion of
an ``observed_frame`` stream) and publishes each usable fit's lambdas on ``lambda``
(vocaltract_msgs/Lambda), the simulator's raw-lambda input, so that a recorded or streamed
contour sequence moves the model. A fit is used when its status is one of ``statuses``
(default: optimal, feasible and approximate: an approximate answer is still a static
equilibrium with bounded forces, the nearest to the observation); refused (malformed) and
failed fits are dropped. The lambdas are clipped into the simulator's accepted range
(:meth:`vocaltract.physics.model.Model.lambda_range`, as the simulator clips the lambdas of its
commands; at rest the forces are the same), and stamped with this node's clock (the
time they apply from). Counters: :meth:`FitToLambda.statistics`.

Run::

    fit_to_lambda [--ros-args -p statuses:="[optimal, feasible]"]
"""

import sys
import threading

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header
from vocaltract.errors import VocalTractError
from vocaltract.physics.model import Model
from vocaltract_msgs.msg import FittedFrame, Lambda

from . import topics
from .spin import spin_node

#: Fit statuses forwarded by default.
DEFAULT_STATUSES = ('optimal', 'feasible', 'approximate')


class BridgeError(VocalTractError):
    """The node cannot start (bad parameters)."""


class FitToLambda(Node):
    """fitted_frame -> lambda (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('fit_to_lambda', **kwargs)
        self.declare_parameter('statuses', list(DEFAULT_STATUSES), ParameterDescriptor(
            description='Fit statuses whose lambdas are forwarded', read_only=True))
        self._statuses = set(self.get_parameter('statuses').value)
        try:
            model = Model.from_config()
        except VocalTractError as exc:
            self.get_logger().error(f'cannot build the model: {exc}')
            raise BridgeError(str(exc)) from exc
        self._names = list(model.fibre_names)
        self._lo, self._hi = model.lambda_range()
        self._lock = threading.Lock()
        self._stats = dict(forwarded=0, dropped=0, clipped=0)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self._pub = self.create_publisher(Lambda, topics.LAMBDA, qos)
        self._sub = self.create_subscription(FittedFrame, topics.FITTED_FRAME, self._on_fit,
                                             qos)
        self.get_logger().info(
            f'{self.resolve_topic_name(topics.FITTED_FRAME)} -> '
            f'{self.resolve_topic_name(topics.LAMBDA)} (statuses {sorted(self._statuses)})')

    def statistics(self) -> dict:
        """Fits forwarded, dropped (status not forwarded or no lambdas) and clipped."""
        with self._lock:
            return dict(self._stats)

    def _on_fit(self, msg):
        lam = np.asarray(msg.lambda_m, float)
        names = list(msg.fibre_names)
        if msg.status not in self._statuses or lam.size != len(names) or \
                sorted(names) != sorted(self._names) or not np.all(np.isfinite(lam)):
            with self._lock:
                self._stats['dropped'] += 1
            return
        order = [names.index(n) for n in self._names]
        lam = lam[order]
        clipped = np.clip(lam, self._lo, self._hi)
        with self._lock:
            self._stats['forwarded'] += 1
            self._stats['clipped'] += int(np.any(clipped != lam))
        self._pub.publish(Lambda(header=Header(stamp=self.get_clock().now().to_msg()),
                                 fibre_names=self._names,
                                 lambda_m=[float(v) for v in clipped]))


def main(args=None):
    """Run the bridge until SIGINT/SIGTERM; returns the exit status (1: cannot start)."""
    return spin_node(FitToLambda, args)


if __name__ == '__main__':
    sys.exit(main())
