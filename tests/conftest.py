"""Shared test set-up: every pytest session runs in a ROS 2 domain of its own, on localhost.

The variables are set before any test initialises rclpy and are inherited by the processes
that tests start, so that concurrent test runs, or a simulator left running in domain 0,
never see each other's topics. Tests without ROS are unaffected.
"""

import os
import random


def pytest_configure(config):
    os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(1, 101))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def pytest_report_header(config):
    return (f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]} '
            f'ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]}')
