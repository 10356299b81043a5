"""What every process of the suite does before it starts rclpy, in one place.

DDS must not leave the machine unless the user asks: :func:`localhost_default` sets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` where the environment chose no range (a user
who exported ``SUBNET`` or ``SYSTEM_DEFAULT`` keeps it). :func:`spin_node` is the shared
``main`` of the suite's nodes. This module imports rclpy only inside :func:`spin_node`.
"""
from __future__ import annotations

import os

__all__ = ["localhost_default", "spin_node"]


def localhost_default() -> str:
    """Keep DDS discovery on this machine unless the caller chose a range; returns it."""
    return os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def spin_node(make_node, args=None, *, threads: int = 0) -> None:
    """``rclpy.init``, build the node, spin until Ctrl-C or shutdown, clean up.

    ``threads`` > 0 spins a MultiThreadedExecutor with that many threads (for nodes whose
    callbacks wait on other services), else a SingleThreadedExecutor.
    """
    localhost_default()
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor

    rclpy.init(args=args)
    node = make_node()
    executor = MultiThreadedExecutor(num_threads=threads) if threads > 0 else SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
