"""The common ``main`` of the nodes: init, spin until SIGINT/SIGTERM, clean shutdown."""

import rclpy
from rclpy.executors import ExternalShutdownException


def spin_node(factory, startup_error, args=None) -> int:
    """Build the node with ``factory()`` and spin it; returns the process exit status.

    ``startup_error`` is the node's exception for a configuration it refuses at start
    (already logged by the node): the status is then 1, otherwise 0.
    """
    rclpy.init(args=args)
    status = 0
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except startup_error:
        status = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
