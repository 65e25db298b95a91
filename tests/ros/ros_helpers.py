"""Helpers of the ROS tests: waiting on conditions, filling and comparing messages."""

import importlib
import itertools
import threading
import time

import numpy as np
from rosidl_parser.definition import (AbstractGenericString, AbstractNestedType, Array,
                                      BasicType, BoundedSequence, NamespacedType)

#: Default time limit of a wait [s].
TIMEOUT = 15.0


def run_json(command, cwd, timeout=600):
    """Run an executable that prints one JSON object (``--json``); assert it exited 0 and
    printed exactly one non-empty line; return the object."""
    import json
    import subprocess
    run = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert run.returncode == 0, run.stderr[-3000:]
    lines = [line for line in run.stdout.splitlines() if line.strip()]
    assert len(lines) == 1, run.stdout
    return json.loads(lines[0])


def wait_for(predicate, timeout=TIMEOUT, what='condition', interval=0.005):
    """Poll ``predicate`` until it is true; fail the test after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout} s waiting for {what}')
        time.sleep(interval)


def wait_for_subscribers(publishers, count=1, timeout=TIMEOUT):
    """Wait until every publisher has matched ``count`` subscriptions."""
    wait_for(lambda: all(p.get_subscription_count() >= count for p in publishers), timeout,
             f'subscribers on {", ".join(p.topic_name for p in publishers)}')


class Collector:
    """Subscription that stores every message it receives, for tests to wait on."""

    def __init__(self, node, msg_type, topic, qos=100):
        self.messages = []
        self._lock = threading.Lock()
        self.subscription = node.create_subscription(msg_type, topic, self._on_message, qos)

    def _on_message(self, msg):
        with self._lock:
            self.messages.append(msg)

    def wait(self, count=1, timeout=TIMEOUT):
        """Wait for ``count`` messages; returns the first ``count``."""
        wait_for(lambda: len(self.messages) >= count, timeout,
                 f'{count} messages on {self.subscription.topic_name}')
        with self._lock:
            return list(self.messages[:count])


def _message_class(namespaced_type):
    module = importlib.import_module('.'.join(namespaced_type.namespaces))
    return getattr(module, namespaced_type.name)


def _basic_value(typename, counter):
    k = next(counter)
    if typename in ('float', 'double'):
        return k + 0.5  # exact in float32 too
    if typename == 'boolean':
        return k % 2 == 1
    if typename == 'octet':
        return bytes([k % 256])
    if typename == 'char':
        return chr(ord('a') + k % 26)
    if typename == 'uint8' or typename == 'int8':
        return k % 100
    return k  # the other integer types


def _value(slot, counter):
    if isinstance(slot, NamespacedType):
        return fill_message(_message_class(slot)(), counter)
    if isinstance(slot, AbstractGenericString):
        return f's{next(counter)}'
    if isinstance(slot, BasicType):
        return _basic_value(slot.typename, counter)
    if isinstance(slot, AbstractNestedType):
        if isinstance(slot, Array):
            size = slot.size
        elif isinstance(slot, BoundedSequence):
            size = min(3, slot.maximum_size)
        else:
            size = 3
        return [_value(slot.value_type, counter) for _ in range(size)]
    raise TypeError(f'no sample value for {slot!r}')


def fill_message(msg, counter=None):
    """Set every field of ``msg`` (recursively) to a distinct, non-default value.

    Parameters
    ----------
    msg : rclpy message
        Message to fill in place; returned.
    counter : iterator of int or int, optional
        Source of the values (an int starts a new counter there); different starts give
        different messages.
    """
    if counter is None or isinstance(counter, int):
        counter = itertools.count(1 if counter is None else counter)
    for name, slot in zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES):
        setattr(msg, name, _value(slot, counter))
    return msg


def _plain(value):
    """Normalise a field value of rclpy or rosbags for comparison."""
    if isinstance(value, bytes):
        return list(value)
    if isinstance(value, (list, tuple)) and value and isinstance(value[0], bytes):
        return [b[0] for b in value]
    return value


def assert_same_fields(ros_msg, decoded, path=''):
    """Assert that a decoded message (rosbags) has every field of an rclpy message."""
    for name, slot in zip(ros_msg.get_fields_and_field_types(), ros_msg.SLOT_TYPES):
        where = f'{path}{name}'
        expected, actual = getattr(ros_msg, name), getattr(decoded, name)
        if isinstance(slot, NamespacedType):
            assert_same_fields(expected, actual, where + '.')
        elif isinstance(slot, AbstractNestedType) and \
                isinstance(slot.value_type, NamespacedType):
            assert len(expected) == len(actual), where
            for i, (a, b) in enumerate(zip(expected, actual)):
                assert_same_fields(a, b, f'{where}[{i}].')
        elif isinstance(slot, AbstractNestedType) and \
                not isinstance(slot.value_type, AbstractGenericString):
            np.testing.assert_array_equal(np.asarray(_plain(actual)),
                                          np.asarray(_plain(expected)), err_msg=where)
        else:
            expected, actual = _plain(expected), _plain(actual)
            if isinstance(actual, bytes):
                actual = actual[0]
            if isinstance(expected, list) and len(expected) == 1 and \
                    isinstance(slot, BasicType):
                expected = expected[0]
            assert actual == expected, f'{where}: {actual!r} != {expected!r}'
