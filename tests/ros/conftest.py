"""Fixtures of the ROS tests: an rclpy context, a spinning executor and node factories.

Nodes run in-process in a MultiThreadedExecutor that spins in a background thread for the
duration of one test; helpers in ros_helpers wait on conditions with time limits.
"""

import itertools
import signal
import subprocess
from pathlib import Path

from ament_index_python.packages import get_package_prefix
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from vocaltract_ros.spin import SpinThread

_names = itertools.count()


@pytest.fixture(scope='session')
def ros_context():
    """An initialised rclpy context for the whole session (in the session's domain)."""
    context = Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


class _SpinningExecutor:
    """A MultiThreadedExecutor spinning in a background thread, and the nodes it owns."""

    def __init__(self, context):
        self.spin = SpinThread(MultiThreadedExecutor(num_threads=4, context=context),
                               name='test_executor')
        self.nodes = []
        self.spin.start()

    def add_node(self, node):
        self.nodes.append(node)
        self.spin.executor.add_node(node)

    def close(self):
        """Stop spinning (SpinThread), then destroy the nodes."""
        self.spin.stop()
        for node in reversed(self.nodes):
            node.destroy_node()
        self.nodes = []


@pytest.fixture
def executor(ros_context):
    """A MultiThreadedExecutor spinning in a background thread during the test; nodes added
    through it (``make_node``) are destroyed after it has stopped."""
    spinning = _SpinningExecutor(ros_context)
    yield spinning
    spinning.close()


@pytest.fixture
def make_node(ros_context, executor):
    """Factory: ``make_node()`` (plain node) or ``make_node(NodeClass, **kwargs)``.

    The node is added to the executor and destroyed after the test (after the executor has
    stopped spinning).
    """

    def factory(node_class=None, **kwargs):
        if node_class is None:
            node = rclpy.create_node(f'test_node_{next(_names)}', context=ros_context,
                                     **kwargs)
        else:
            node = node_class(context=ros_context, **kwargs)
        executor.add_node(node)
        return node

    return factory


@pytest.fixture
def namespace():
    """A namespace of its own for each test, so that topics never mix between tests."""
    return f'/test_{next(_names)}'


@pytest.fixture(scope='session')
def executable():
    """Path of an installed executable of vocaltract_ros (``lib/vocaltract_ros/<name>``)."""
    lib = Path(get_package_prefix('vocaltract_ros')) / 'lib' / 'vocaltract_ros'

    def path(name):
        exe = lib / name
        assert exe.is_file(), f'{exe} is not installed'
        return str(exe)

    return path


@pytest.fixture
def processes():
    """Start processes that are stopped (if still running) after the test: SIGINT, which
    every executable of the package answers with a clean shutdown, then SIGKILL after 10 s.
    (With SIGKILL straight away, a test session once crashed with a segmentation fault in
    the teardown that destroyed a node that had been reading from the killed one's
    topics; a clean exit leaves its DDS peers no half-gone participant.)

    ``processes(args, **popen_kwargs)`` returns the Popen; stdout and stderr are captured.
    """
    started = []

    def start(args, **kwargs):
        kwargs.setdefault('stdout', subprocess.PIPE)
        kwargs.setdefault('stderr', subprocess.PIPE)
        kwargs.setdefault('text', True)
        process = subprocess.Popen(args, stdin=subprocess.DEVNULL, **kwargs)
        started.append(process)
        return process

    yield start
    for process in started:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
    for process in started:
        try:
            process.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.communicate(timeout=10)


def pytest_configure(config):
    # rosidl_parser's lark imports modules that Python 3.11 deprecates; not ours to fix.
    config.addinivalue_line('filterwarnings', 'ignore::DeprecationWarning:lark.utils')
