"""Recorder: nothing lost at 200 Hz, clean stop and SIGKILL recovery; independent read-back
(rosbags), Rerun conversion verified by `rerun rrd verify`; bad paths give clear errors. (Replay:
test_replay.py.)"""
import re
import signal
import subprocess
import time

import numpy as np
import pytest

from helpers import BIN, stop
from helpers import publish_states as _publish_states, start_recorder as _start_recorder

from evtol_planner.telemetry.bag import RecordingError, find_mcap, iter_messages, recording_info, recover
from evtol_planner.ros.recorder import TOPICS, ros2msg_schema

pytestmark = pytest.mark.ros      # starts ROS nodes (the Makefile runs these alone)


def test_every_recorded_type_has_a_full_schema():
    for _, type_name in TOPICS:
        text = ros2msg_schema(type_name)
        assert text.strip()
        for line in text.splitlines():
            if line.startswith("MSG: "):   # pkg/Name (messages) or pkg/action/Name, as rosbag2 writes them
                assert line.count("/") == 1 or "/action/" in line


def test_nothing_lost_at_200_hz_and_clean_stop(node, tmp_path):
    folder = tmp_path / "rec"
    proc = _start_recorder(folder)
    sent = 1000
    _publish_states(node, sent, 200.0)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    info = recording_info(folder)
    counts = {t.topic: t.count for t in info.topics}
    assert counts["/sim/state"] == sent
    assert (folder / "metadata.yaml").exists() and not list(folder.glob("*.part"))
    assert {p.name: oct(p.stat().st_mode & 0o777) for p in folder.iterdir()} == {
        "rec_0.mcap": "0o644", "metadata.yaml": "0o644"}
    # independent reader: rosbags deserializes every message, the sequence is intact
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    seen = []
    with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/sim/state":
                seen.append(msg.time_s)
    assert seen == [float(i) for i in range(sent)]
    # `rerun mcap check` and the .rrd conversion
    check = subprocess.run([str(BIN / "rerun"), "mcap", "check", str(find_mcap(folder))], capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    rrd = tmp_path / "rec.rrd"
    conv = subprocess.run([str(BIN / "evtol-planner"), "rerun", str(folder), "-o", str(rrd)], capture_output=True, text=True)
    assert conv.returncode == 0, conv.stderr
    verify = subprocess.run([str(BIN / "rerun"), "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert verify.returncode == 0, verify.stdout + verify.stderr


def test_sigkill_mid_run_is_recoverable(node, tmp_path):
    folder = tmp_path / "killed"
    proc = _start_recorder(folder)
    sent = 600
    _publish_states(node, sent, 200.0)
    time.sleep(1.5)                        # > FLUSH_PERIOD_S: everything sent is flushed
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    with pytest.raises(RecordingError, match="interrupted"):
        recording_info(folder)
    info = recover(folder)
    counts = {t.topic: t.count for t in info.topics}
    assert counts["/sim/state"] == sent
    states = [m.time_s for topic, _, _, m in iter_messages(folder, topics=["/sim/state"])]
    assert states == [float(i) for i in range(sent)]
    assert (folder / "metadata.yaml").exists() and list(folder.glob("*.interrupted"))


def _rosbags_states(folder):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        return [reader.deserialize(raw, conn.msgtype).time_s for conn, _, raw in reader.messages()
                if conn.topic == "/sim/state"]


def test_sigkill_while_publishing_loses_at_most_the_last_flush_period(node, tmp_path):
    """Killed 2 s into a 200 Hz stream: while it runs the file is NAME_0.mcap.part with no
    metadata.yaml; recovered, the messages are an in-order prefix of what was sent (read by
    rosbags, an independent reader), missing at most the README's 0.5 s × 200 Hz plus what was
    still in flight on loopback (10 messages, 50 ms)."""
    folder = tmp_path / "live"
    proc = _start_recorder(folder)
    seen = {}

    def kill_at_400(i):
        if i == 400:
            seen["part"] = sorted(p.name for p in folder.iterdir())
            proc.send_signal(signal.SIGKILL)
            return True
        return False

    _, sent = _publish_states(node, 1000, 200.0, during=kill_at_400)
    proc.communicate(timeout=30)
    assert sent == 400
    assert any(name.endswith(".mcap.part") for name in seen["part"]) and "metadata.yaml" not in seen["part"]
    recover(folder)
    states = _rosbags_states(folder)
    print(f"sent {sent}, recovered {len(states)}")
    assert states == [float(i) for i in range(len(states))]
    assert sent - len(states) <= 0.5 * 200 + 10


@pytest.mark.parametrize("kind", ["missing", "not_mcap", "truncated"])
def test_bad_recordings_give_clear_errors(tmp_path, kind):
    path = tmp_path / "bad.mcap"
    if kind == "not_mcap":
        path.write_text("hello, not an mcap\n")
    elif kind == "truncated":
        path.write_bytes(b"\x89MCAP0\r\n" + np.random.default_rng(7).bytes(200))
    cli = subprocess.run([str(BIN / "evtol-planner"), "info", str(path)], capture_output=True, text=True)
    assert cli.returncode == 2
    assert "error" in cli.stderr and str(path) in cli.stderr and "Traceback" not in cli.stderr


def test_recorder_takes_ros_arguments_and_refuses_bad_ones(tmp_path):
    """`evtol-recorder FOLDER --ros-args …`: the ROS arguments go to ROS, FOLDER is the folder
    (no folder named '--ros-args'); a stray option or a third argument is a one-line usage
    error, exit 2, nothing created."""
    folder = tmp_path / "with_ros_args"
    proc = subprocess.Popen([str(BIN / "evtol-recorder"), str(folder), "--ros-args", "--log-level", "warn"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path)
    end = time.monotonic() + 30
    while time.monotonic() < end and not list(folder.glob("*.mcap.part")):
        time.sleep(0.05)
    assert list(folder.glob("*.mcap.part")), "the recorder did not start in FOLDER"
    stop(proc, signal.SIGINT)
    assert proc.returncode == 0
    assert (folder / "metadata.yaml").exists() and not (tmp_path / "--ros-args").exists()
    for bad in (["--bogus"], ["a", "b", "c"]):
        out = subprocess.run([str(BIN / "evtol-recorder"), *bad], capture_output=True, text=True, cwd=tmp_path, timeout=60)
        assert out.returncode == 2 and "usage: evtol-recorder" in out.stderr and "Traceback" not in out.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["with_ros_args"]


def _file_size_limit(limit_bytes):
    """preexec_fn: the child's files may not grow past ``limit_bytes`` (writes then fail with
    EFBIG, as on a full disk with ENOSPC; SIGXFSZ ignored so the write returns the error)."""
    import resource

    def apply():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    return apply


def test_a_file_that_cannot_grow_keeps_what_was_flushed_without_a_traceback(node, tmp_path):
    """The recorder's file stops growing mid-stream (a 64 kB file-size limit: writes fail like on
    a full disk): one error line naming the folder and what is kept, no traceback, the recorder
    keeps running until stopped, and `evtol-planner recover` restores an in-order prefix."""
    folder = tmp_path / "full"
    proc = subprocess.Popen([str(BIN / "evtol-recorder"), str(folder)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, preexec_fn=_file_size_limit(64 * 1024))
    _publish_states(node, 4000, 1000.0, during=lambda i: i == 3999)
    stop(proc, signal.SIGINT)
    out = proc.stdout.read()
    print(out)
    assert "Traceback" not in out
    error_lines = [line for line in out.splitlines() if "error: writing" in line]
    assert len(error_lines) == 1 and str(folder) in error_lines[0] and "evtol-planner recover" in error_lines[0]
    assert proc.returncode == 1
    assert list(folder.glob("*.mcap.part")) and not (folder / "metadata.yaml").exists()
    info = recover(folder)
    kept = [m.time_s for topic, _, _, m in iter_messages(folder, topics=["/sim/state"])]
    flushed = int(re.search(r"at least the (\d+) messages", error_lines[0]).group(1))
    print(f"kept {len(kept)} of 3999 (flushed {flushed})")
    assert 0 < flushed <= len(kept) < 3999 and kept == [float(i) for i in range(len(kept))]
    assert {t.topic: t.count for t in info.topics}["/sim/state"] == len(kept)


def test_bags_keep_their_qos_and_type_hashes_and_replay_with_them(node, tmp_path):
    """The recorder stores each topic's offered QoS and type hash as rosbag2 Jazzy does (channel
    metadata and metadata.yaml version 9, read back by rosbags, an independent reader) and the
    rosbag2 metadata record; replay republishes with the recorded QoS, so a subscriber that
    joins late still gets the transient-local plan."""
    import rclpy
    import yaml
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2.metadata import QosDurability, QosReliability
    from rosbags.typesys import Stores, get_typestore
    from evtol_msgs.msg import TransitionPlan

    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    plan_pub = node.create_publisher(TransitionPlan, "/planner/latest_plan", latched)
    folder = tmp_path / "qos"
    proc = _start_recorder(folder)
    end = time.monotonic() + 30
    while plan_pub.get_subscription_count() < 1 and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    plan_pub.publish(TransitionPlan(status="Solve_Succeeded", energy_j=1.4e7))
    _publish_states(node, 300, 100.0)
    stop(proc, signal.SIGINT)
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    entries = {e["topic_metadata"]["name"]: e["topic_metadata"] for e in meta["topics_with_message_count"]}
    assert entries["/planner/latest_plan"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert entries["/planner/latest_plan"]["type_description_hash"].startswith("RIHS01_")
    with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections if c.ext.offered_qos_profiles}
    assert qos["/planner/latest_plan"].durability == QosDurability.TRANSIENT_LOCAL
    assert qos["/sim/state"].durability == QosDurability.VOLATILE
    assert qos["/sim/state"].reliability == QosReliability.RELIABLE
    from mcap.reader import make_reader
    with open(find_mcap(folder), "rb") as fh:
        records = list(make_reader(fh).iter_metadata())
    assert [r.name for r in records] == ["rosbag2"] and "topics_with_message_count" in records[0].metadata["serialized_metadata"]
    # replay; a transient-local subscriber created after the plan went out still gets it
    node.destroy_publisher(plan_pub)
    player = subprocess.Popen([str(BIN / "evtol-planner"), "replay", str(folder), "--rate", "0.5"],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        end = time.monotonic() + 30
        while time.monotonic() < end and not node.get_publishers_info_by_topic("/planner/latest_plan"):
            rclpy.spin_once(node, timeout_sec=0.05)
        offered = node.get_publishers_info_by_topic("/planner/latest_plan")
        assert offered and offered[0].qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        for _ in range(40):                                  # 2 s: the plan has long been published
            rclpy.spin_once(node, timeout_sec=0.05)
        got = []
        node.create_subscription(TransitionPlan, "/planner/latest_plan", got.append, latched)
        end = time.monotonic() + 10
        while time.monotonic() < end and not got:
            rclpy.spin_once(node, timeout_sec=0.05)
        assert got and got[0].energy_j == 1.4e7
    finally:
        stop(player, signal.SIGINT)


def test_timestamps_come_from_the_message_info_not_from_when_the_queue_was_drained(node, tmp_path):
    """The recorder is stopped (SIGSTOP) for 1 s while states go out at 50 Hz; it receives
    them after SIGCONT. Each message is published at its source time and logged at its
    receive time (the DDS message info, as rosbag2 does): read back with the mcap reader, the
    publish times keep the 20 ms spacing through the stop (drain times would show a 1 s gap and
    then a burst), and the log times are the receive times, a few ms after publishing outside
    the stop and after it inside."""
    from mcap.reader import make_reader
    folder = tmp_path / "rec"
    proc = _start_recorder(folder)

    def during(i):
        if i == 50:
            proc.send_signal(signal.SIGSTOP)
        elif i == 100:
            proc.send_signal(signal.SIGCONT)
        return False
    try:
        _publish_states(node, 150, 50.0, during)
    finally:
        proc.send_signal(signal.SIGCONT)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    with open(find_mcap(folder), "rb") as f:
        records = [(m.log_time, m.publish_time) for _, c, m in make_reader(f).iter_messages() if c.topic == "/sim/state"]
    assert len(records) == 150
    log = np.array([r[0] for r in records], dtype=np.int64)
    published = np.array([r[1] for r in records], dtype=np.int64)
    gaps = np.diff(published) / 1e9
    print(f"publish-time gaps: median {np.median(gaps) * 1e3:.1f} ms, max {gaps.max() * 1e3:.1f} ms; "
          f"log-time gap max {np.diff(log).max() / 1e6:.0f} ms")
    assert gaps.max() < 0.1 and np.median(gaps) == pytest.approx(0.02, abs=0.005)
    lag = (log - published) / 1e9
    # outside the stop, received within milliseconds (the first few after matching may come by
    # reliable retransmission, measured up to 0.15 s late in a CI run)
    assert np.all(lag >= 0) and np.median(lag[:45]) < 0.01 and np.median(lag[105:]) < 0.01
    assert lag[60] > 0.5                                    # received after the stop: logged then


@pytest.mark.parametrize("stop_with", [signal.SIGINT, signal.SIGKILL])
def test_max_bag_size_splits_the_bag_like_rosbag2(node, tmp_path, stop_with):
    """`evtol-recorder FOLDER NAME --max-bag-size-mb 0.02`: 2000 states go into NAME_0.mcap,
    NAME_1.mcap, … (each finished and complete when the next starts), all listed in
    metadata.yaml; rosbags (an independent reader) reads the folder's files as one bag, every
    message in order. Killed (SIGKILL), the complete files stay and `recover` rebuilds the last
    one and a metadata.yaml listing them all, an in-order prefix of what was sent."""
    import yaml
    folder = tmp_path / "rec"
    proc = subprocess.Popen([str(BIN / "evtol-recorder"), str(folder), "split", "--max-bag-size-mb", "0.02"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    _publish_states(node, 2000, 400.0)
    time.sleep(0.7)                      # one flush period: all of it is in the files
    proc.send_signal(stop_with)
    out, _ = proc.communicate(timeout=30)
    if stop_with == signal.SIGKILL:
        assert list(folder.glob("split_*.mcap.part")) and not (folder / "metadata.yaml").exists()
        recover(folder)
    else:
        assert proc.returncode == 0, out
    files = sorted(folder.glob("split_*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    print([f"{p.name} {p.stat().st_size} B" for p in files])
    assert len(files) >= 3 and [p.name for p in files] == [f"split_{k}.mcap" for k in range(len(files))]
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == [p.name for p in files]
    assert sum(f["message_count"] for f in meta["files"]) == meta["message_count"]
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    seen = []
    with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic == "/sim/state":
                seen.append(reader.deserialize(raw, conn.msgtype).time_s)
    expected = 2000 if stop_with == signal.SIGINT else len(seen)
    assert seen == [float(i) for i in range(expected)] and len(seen) > 1500
    assert meta["message_count"] == len(seen)
    assert {t.topic: t.count for t in recording_info(folder).topics}["/sim/state"] == len(seen)
    assert [m[3].time_s for m in iter_messages(folder, topics=["/sim/state"])] == seen


@pytest.mark.parametrize("value", ["-1", "0", "abc", "nan"])
def test_a_bad_max_bag_size_is_refused_naming_the_field_and_range(tmp_path, value):
    proc = subprocess.run([str(BIN / "evtol-recorder"), str(tmp_path / "r"), "--max-bag-size-mb", value],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "field 'max_bag_size_mb'" in proc.stderr and "[0.01, 1e6] MB" in proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
