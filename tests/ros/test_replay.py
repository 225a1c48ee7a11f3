"""Replay of a recording (`evtol-planner replay`): the sequence and its timing at a rate, a
start offset (against rosbags, an independent reader) and a loop."""
import signal
import subprocess
import time

import numpy as np
import pytest

from helpers import BIN, stop
from helpers import publish_states as _publish_states, start_recorder as _start_recorder

from evtol_planner.telemetry.bag import recording_info

pytestmark = pytest.mark.ros      # starts ROS nodes (the Makefile runs these alone)


def test_replay_reproduces_sequence_and_timing(node, tmp_path):
    import rclpy
    from evtol_msgs.msg import AircraftState
    folder = tmp_path / "source"
    proc = _start_recorder(folder)
    _publish_states(node, 200, 100.0)       # 2 s of messages, 10 ms apart
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=30)
    assert {t.topic: t.count for t in recording_info(folder).topics}["/sim/state"] == 200
    received = []
    node.create_subscription(AircraftState, "/sim/state", lambda m: received.append((m.time_s, time.monotonic())), 1000)
    player = subprocess.Popen([str(BIN / "evtol-planner"), "replay", str(folder), "--rate", "2", "--topics", "/sim/state"],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    end = time.monotonic() + 30
    while player.poll() is None and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    for _ in range(50):
        rclpy.spin_once(node, timeout_sec=0.01)
    out = player.communicate(timeout=10)[0]
    assert player.returncode == 0, out
    assert [r[0] for r in received] == [float(i) for i in range(200)]
    # at rate 2 the recorded 10 ms spacing is replayed at 5 ms: the slope of arrival time over
    # message index (a fit, so that one stall of this receiving process does not decide it),
    # and each gap within 20 ms of 5 ms
    t = np.array([r[1] for r in received])
    slope = np.polyfit(np.arange(len(t)), t, 1)[0]
    assert abs(slope - 0.005) < 0.0008, slope
    assert np.percentile(np.abs(np.diff(t) - 0.005), 95) < 0.02


def test_replay_start_offset_and_loop(node, tmp_path):
    """--start-offset 1 skips the first second of the recording: exactly the messages logged
    from then on (counted with rosbags) are published, none earlier; --loop starts over at the
    end, until stopped."""
    import rclpy
    from evtol_msgs.msg import AircraftState
    folder = tmp_path / "source"
    proc = _start_recorder(folder)
    _publish_states(node, 200, 100.0)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=30)
    received = []
    node.create_subscription(AircraftState, "/sim/state", lambda m: received.append(m.time_s), 1000)

    def play(*args, until=None, timeout=30):
        player = subprocess.Popen([str(BIN / "evtol-planner"), "replay", str(folder), "--topics", "/sim/state", *args],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        end = time.monotonic() + timeout
        while player.poll() is None and time.monotonic() < end and not (until and until()):
            rclpy.spin_once(node, timeout_sec=0.01)
        for _ in range(50):
            rclpy.spin_once(node, timeout_sec=0.01)
        stop(player, signal.SIGINT)
        return player

    # the messages logged from 1 s after the recording's start on, read with rosbags
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        start = reader.start_time
        late = [reader.deserialize(raw, c.msgtype).time_s for c, t, raw in reader.messages() if t >= start + 1_000_000_000]
    offset = play("--start-offset", "1.0", "--rate", "4")
    # exactly those were published (the first few may be lost to a subscriber that has not
    # matched yet: a volatile topic), and none before them
    assert f"replayed {len(late)} messages" in offset.stdout.read() and 0 < len(late) < 200 and late[0] > 0
    assert received and min(received) >= late[0] and received[-1] == 199.0
    assert received == sorted(received) and len(received) >= 50
    received.clear()
    looping = play("--loop", "--rate", "8", until=lambda: received.count(0.0) >= 2)
    assert received.count(0.0) >= 2 and received.index(199.0) < len(received) - 1   # started over
    assert looping.returncode is not None
