"""The recorder's peer for test_recording.py and test_replay.py: an rclpy node, the recorder as
a process, and a reliable stream of AircraftState it must record in full."""
import subprocess
import sys
import time
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent


@pytest.fixture()
def node():
    import rclpy
    rclpy.init()
    n = rclpy.create_node("recording_test")
    yield n
    n.destroy_node()
    rclpy.shutdown()


def start_recorder(folder):
    proc = subprocess.Popen([str(BIN / "evtol-recorder"), str(folder)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return proc


# DDS can match on the recorder's side later than on this one (20 of 2000 states lost once)
SETTLE_S = 1.0    # s after the publisher sees the recorder's subscription, before it publishes


def publish_states(node, count, rate_hz, during=None):
    """Publishes AircraftState with time_s = index at rate_hz (reliable, depth 1000) once the
    recorder has subscribed, and waits until the recorder has acknowledged every message.
    ``during(i)`` runs before message i is published; a true return stops the stream there (then
    nothing is awaited). The publisher stays alive (on the node) so that reliable delivery of the
    last messages completes."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from evtol_msgs.msg import AircraftState
    pub = node.create_publisher(AircraftState, "/sim/state", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    end = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    assert pub.get_subscription_count() >= 1, "recorder did not subscribe"
    time.sleep(SETTLE_S)
    t0 = time.monotonic()
    for i in range(count):
        target = t0 + i / rate_hz
        while time.monotonic() < target:
            time.sleep(max(0.0, target - time.monotonic()) * 0.9)
        if during is not None and during(i):
            return pub, i
        pub.publish(AircraftState(time_s=float(i), h_m=100.0 + i))
    from rclpy.duration import Duration
    assert pub.wait_for_all_acked(Duration(seconds=20)), "the recorder did not acknowledge every message"
    return pub, count
