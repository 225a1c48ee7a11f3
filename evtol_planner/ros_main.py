"""The one ``main`` of every node process: init, spin, clean shutdown, config errors as a
message (exit 2) rather than a traceback."""
from __future__ import annotations

import os

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

from .config import ConfigError


def run_node(make_node, program: str, threads: int = 1, args=None):
    try:
        rclpy.init(args=args)
    except _rclpy.RCLError as exc:
        print(f"{program}: bad ROS arguments: {exc}")
        raise SystemExit(2)
    node = None
    try:
        node = make_node()
        # who can reach this node: anyone in its domain within the discovery range (docs/ros.md)
        node.get_logger().info(
            f"ROS domain {os.environ.get('ROS_DOMAIN_ID') or '0 (default)'}, discovery range "
            f"{os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') or 'SUBNET (default)'}")
        executor = MultiThreadedExecutor(num_threads=threads) if threads > 1 else rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        # SIGTERM shuts the context down under a running callback (e.g. a publish in a timer):
        # that is a shutdown, not a failure
        if node is not None and node.context.ok():
            raise
    except ConfigError as exc:
        print(f"{program}: {exc}")
        raise SystemExit(2)
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


def take_queued(subscription, limit: int, with_info: bool = False):
    """Up to ``limit`` messages already queued on ``subscription``, taken now, in order.

    Called from the subscription's own callback, this drains a burst in one executor turn:
    rclpy's executor rebuilds its wait set from every entity of the node for each callback
    (~1 ms per message in these nodes), which would cap a node's intake at ~500–1000
    messages/s, while a take costs tens of µs. (This is how Executor._take_subscription
    takes a message; raw subscriptions give bytes.) With ``with_info``: (message, message info)
    pairs, the info a dict with the DDS ``source_timestamp`` and ``received_timestamp`` in ns."""
    taken = []
    with subscription.handle:
        for _ in range(limit):
            message = subscription.handle.take_message(subscription.msg_type, subscription.raw)
            if message is None:
                break
            taken.append(message if with_info else message[0])
    return taken
