"""ROS 2 shell of the vocaltract model: nodes that turn messages into numpy and back.

The physics lives in the pure-Python package ``vocaltract``; nothing here computes it.
"""
