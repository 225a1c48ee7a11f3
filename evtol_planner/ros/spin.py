"""The one ``main`` of every node process: init, spin, clean shutdown, config errors as a
message (exit 2) rather than a traceback."""
from __future__ import annotations

import os
import time

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.callback_groups import CallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

from evtol_planner.config import ConfigError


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
    except RuntimeError:
        # SIGINT or SIGTERM shuts the context down under a running callback or take (an
        # RCLError from a publish in a timer; rclpy's "Unable to convert call argument" from a
        # take of a message arriving then, seen once in CI): a shutdown, not a failure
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


def run_paced(node, name: str, period_s: float, tick, stopping) -> None:
    """``tick()`` every ``period_s`` of the steady clock until ``stopping`` is set: the body of
    a node's own paced thread (the sim's steps, the planner's stream), not an executor timer. A
    late tick is not made up by a burst of ticks (each tick does what is due). An exception is
    logged on ``node`` as "``name``: …" and the loop goes on; one raised by the shutdown (the
    context gone under a publish) ends it."""
    next_tick = time.monotonic()
    while not stopping.is_set():
        try:
            tick()
        except Exception as exc:
            if stopping.is_set() or not node.context.ok():
                return
            node.get_logger().error(f"{name}: {type(exc).__name__}: {exc}")
        next_tick += period_s
        delay = next_tick - time.monotonic()
        if delay > 0:
            stopping.wait(delay)
        else:
            next_tick = time.monotonic()


def run_intake(node, name: str, subscription, on_message, stopping) -> None:
    """``on_message`` for each message of ``subscription`` as it arrives, until ``stopping`` is
    set: the body of a node's own intake thread, on an rcl wait set of its own with the GIL
    released while it waits (SubscriptionWaiter; give the subscription an OutsideExecutor
    group). Errors as in run_paced."""
    waiter = SubscriptionWaiter([subscription], node.context)
    while not stopping.is_set():
        try:
            if waiter.wait(0.1):
                for message in take_queued(subscription, 100):
                    on_message(message)
        except Exception as exc:
            if stopping.is_set() or not node.context.ok():
                return
            node.get_logger().error(f"{name}: {type(exc).__name__}: {exc}")
            stopping.wait(0.1)


def wait_for_subscribers(node, topics, node_name: str, timeout_s: float, while_waiting=None, poll_s: float = 0.1) -> bool:
    """Whether ``node``'s own graph shows ``node_name`` in ``node``'s namespace subscribed to
    every topic of ``topics`` (names relative to that namespace) within ``timeout_s``;
    ``while_waiting()`` between the looks."""
    deadline = time.monotonic() + timeout_s
    namespace = node.get_namespace()
    while True:
        if all(any(info.node_name == node_name and info.node_namespace == namespace
                   for info in node.get_subscriptions_info_by_topic(node.resolve_topic_name(topic)))
               for topic in topics):
            return True
        if time.monotonic() >= deadline:
            return False
        if while_waiting is not None:
            while_waiting()
        time.sleep(poll_s)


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


class SubscriptionWaiter:
    """Blocks a thread of its own until messages arrive on ``subscriptions`` (an rcl wait set
    over them alone, the GIL released while it waits): a node's hot input, taken without an
    executor turn. Give the subscriptions an ``OutsideExecutor`` callback group, so that the
    executor leaves them to this thread."""

    def __init__(self, subscriptions, context):
        self.subscriptions, self.context = list(subscriptions), context

    def wait(self, timeout_s: float) -> list:
        """The subscriptions with messages ready, after at most ``timeout_s``."""
        from contextlib import ExitStack

        with ExitStack() as stack:
            stack.enter_context(self.context.handle)
            for sub in self.subscriptions:
                stack.enter_context(sub.handle)
            wait_set = _rclpy.WaitSet(len(self.subscriptions), 0, 0, 0, 0, 0, self.context.handle)
            wait_set.clear_entities()
            for sub in self.subscriptions:
                wait_set.add_subscription(sub.handle)
            wait_set.wait(max(0, int(timeout_s * 1e9)))
            ready = set(wait_set.get_ready_entities("subscription"))
            return [sub for sub in self.subscriptions if sub.handle.pointer in ready]


class OutsideExecutor(CallbackGroup):
    """A callback group the executor never runs: its entities are served by a thread of their
    own (SubscriptionWaiter)."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass

