"""Republishes a recording's messages on their topics with their original timing (like
``ros2 bag play``): the raw CDR bytes as recorded, paced by log time."""
from __future__ import annotations

import time

from evtol_planner.telemetry.bag import RecordingError, iter_messages, recording_info
from evtol_planner.ros.names import base_name
from evtol_planner.ros.recorder import LATCHED_TOPICS, message_class


def replay_qos(offered: list, topic: str = ""):
    """The QoS to republish a topic with: what its recorded publishers offered (as rosbag2 play
    does: reliable and transient-local only if every publisher offered it; a transient-local
    topic keeps the largest depth offered, at least 1). A recording without QoS records:
    reliable, and transient-local for the latched topics (the plan, the disturbance) under any
    namespace."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    offered = offered or []
    reliable = all(q.get("reliability") == "reliable" for q in offered)
    latched = (all(q.get("durability") == "transient_local" for q in offered) if offered
               else base_name(topic) in LATCHED_TOPICS)
    depth = max([int(q.get("depth") or 0) for q in offered] + [1]) if latched else 1000
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def replay(path, rate=1.0, topics=None, loop=False, start_offset_s=0.0, on_message=None,
           wait_for_subscribers_s=3.0) -> int:
    """Publishes until the end (or forever with ``loop``); returns the number of messages sent.
    Starts once some subscriber has matched (at most ``wait_for_subscribers_s``): DDS discovery
    takes a moment, and messages sent before it would be lost for a volatile subscriber."""
    import rclpy

    if not rate > 0:
        raise RecordingError(f"field 'rate' = {rate!r} is outside the allowed range (0, inf)")
    if start_offset_s < 0:
        raise RecordingError(f"field 'start_offset' = {start_offset_s!r} is outside the allowed range [0, inf)")
    info = recording_info(path)
    wanted = [t for t in info.topics if topics is None or t.topic in topics]
    missing = set(topics or []) - {t.topic for t in info.topics}
    if missing:
        raise RecordingError(f"topics not in the recording: {sorted(missing)}; it has {[t.topic for t in info.topics]}")
    rclpy.init()
    node = rclpy.create_node("replay")
    sent = 0
    try:
        publishers = {}
        for t in wanted:
            publishers[t.topic] = node.create_publisher(message_class(t.type_name), t.topic, replay_qos(t.offered_qos, t.topic))
        end = time.monotonic() + wait_for_subscribers_s
        while time.monotonic() < end and not any(p.get_subscription_count() for p in publishers.values()):
            time.sleep(0.05)
        time.sleep(0.2)     # the other subscribers of the same participant match alongside
        first_ns = info.start_ns + int(start_offset_s * 1e9)
        while True:
            wall0 = time.monotonic()
            for topic, _, log_ns, data in iter_messages(path, topics=[t.topic for t in wanted], decode=False):
                if log_ns < first_ns:
                    continue
                delay = (log_ns - first_ns) / 1e9 / rate - (time.monotonic() - wall0)
                if delay > 0:
                    time.sleep(delay)
                publishers[topic].publish(data)    # serialized bytes go out as recorded
                sent += 1
                if on_message is not None:
                    on_message(topic, log_ns)
            if not loop:
                break
        # reliable delivery of the tail: do not tear the node down under the last messages
        from rclpy.duration import Duration
        for pub in publishers.values():
            pub.wait_for_all_acked(Duration(seconds=2.0))
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return sent
