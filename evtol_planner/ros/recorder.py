"""``recorder`` node: every project topic, as received (raw CDR bytes), into an MCAP file with
the ros2 profile, ros2msg schemas and zstd chunks, laid out as a rosbag2 folder.

While recording, the file is ``<name>_0.mcap.part`` and there is no metadata.yaml, so an
interrupted recording never looks complete; a clean stop (SIGINT/SIGTERM) writes the summary
and index, renames it to ``<name>_0.mcap`` and writes rosbag2's metadata.yaml. Chunks are
flushed every FLUSH_PERIOD_S, so after a SIGKILL ``evtol-planner recover`` (bag.recover) gets
back everything but the last fraction of a second. When the file cannot grow (a full disk) the
recorder says once what is kept, stops writing and leaves the .part file recoverable up to the
last flush; it warns at start when less than LOW_SPACE_BYTES are free."""
from __future__ import annotations

import datetime as dt
import os
import re
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

from evtol_planner.ros import names
from evtol_planner.telemetry.bag_writer import McapBagWriter

# relative names (names.py): recorded as resolved in the recorder's namespace
TOPICS = [
    (names.LATEST_PLAN, "evtol_msgs/msg/TransitionPlan"),
    (names.ROTOR_SETPOINTS, "evtol_msgs/msg/RotorSpeedSetpoint"),
    (names.SIM_STATE, "evtol_msgs/msg/AircraftState"),
    (names.SIM_ROTORS, "evtol_msgs/msg/RotorTelemetry"),
    (names.SIM_ODOM, "nav_msgs/msg/Odometry"),
    (names.DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray"),
    (names.SIM_DISTURBANCE, "std_msgs/msg/String"),
    (names.PLAN_FEEDBACK, "evtol_msgs/action/PlanTransition_FeedbackMessage"),
]
LATCHED_TOPICS = (names.LATEST_PLAN, names.SIM_DISTURBANCE)   # transient local: a late subscriber gets the last
ACTION_PARTS = {"Goal": 0, "Result": 1, "Feedback": 2}
FLUSH_PERIOD_S = 0.5     # at most this much data is lost when the recorder is SIGKILLed
LOW_SPACE_BYTES = 100e6  # a warning at start below this much free space
DRAIN_MAX = 1000         # messages of one topic written per executor turn (ros/spin.py take_queued)
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
              "int64", "uint64", "string", "wstring"}


def new_recording_dir(root, name) -> Path:
    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    path = Path(root) / f"{stamp}_{name}"
    path.mkdir(parents=True, exist_ok=False)
    return path


def _share_file(pkg: str, kind: str, filename: str) -> Path:
    for base in (Path(sys.prefix) / "share", *[Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(":") if p]):
        f = base / pkg / kind / filename
        if f.exists():
            return f
    raise FileNotFoundError(f"no definition for {pkg}/{kind}/{filename}")


def _is_action_part(pkg: str, name: str) -> bool:
    try:
        _share_file(pkg, "msg", f"{name}.msg")
        return False
    except FileNotFoundError:
        return name.rpartition("_")[2] in (*ACTION_PARTS, "FeedbackMessage")


def _definition(pkg: str, name: str) -> str:
    """The .msg text of pkg/name: a message, or a part of an action (X_Goal, X_Result,
    X_Feedback: the sections of X.action; X_FeedbackMessage: goal id + feedback, as rosidl
    generates it for the action's feedback topic)."""
    try:
        return _share_file(pkg, "msg", f"{name}.msg").read_text()
    except FileNotFoundError:
        action, _, part = name.rpartition("_")
        if part == "FeedbackMessage":
            return f"unique_identifier_msgs/UUID goal_id\n{action}_Feedback feedback\n"
        if part not in ACTION_PARTS:
            raise
        sections = re.split(r"^---\s*$", _share_file(pkg, "action", f"{action}.action").read_text(), flags=re.M)
        return sections[ACTION_PARTS[part]].strip("\n") + "\n"


def _dependencies(type_name: str, text: str):
    pkg = type_name.split("/")[0]
    deps = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        if "=" in line.split()[1] if len(line.split()) > 1 else False:
            continue   # a constant
        base = re.sub(r"(\[.*\]|<=\d+)$", "", field_type)
        base = re.sub(r"<=\d+", "", base)
        if base in PRIMITIVES:
            continue
        if base == "Header":
            base = "std_msgs/Header"
        if "/" not in base:
            base = f"{pkg}/{base}"
        deps.append(base.replace("/msg/", "/").replace("/action/", "/"))
    return deps


def ros2msg_schema(type_name: str) -> str:
    """The type's .msg text followed by every dependency (depth first), as rosbag2 writes it."""
    pkg, _, name = type_name.split("/")
    main = _definition(pkg, name)
    out, seen = [main.rstrip("\n")], set()
    stack = _dependencies(type_name, main)
    while stack:
        dep = stack.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        pkg, name = dep.split("/")
        text = _definition(pkg, name)
        # rosbag2 names message dependencies pkg/Name, action parts pkg/action/Name
        header = f"{pkg}/action/{name}" if _is_action_part(pkg, name) else f"{pkg}/{name}"
        out.append("=" * 80 + f"\nMSG: {header}\n" + text.rstrip("\n"))
        stack.extend(_dependencies(f"{pkg}/msg/{name}", text))
    return "\n".join(out) + "\n"


def offered_qos_profiles(endpoints) -> list:
    """The QoS its publishers offer on a topic, as rosbag2 Jazzy stores them (metadata version
    9: policies by name, durations as sec/nsec), from ``Node.get_publishers_info_by_topic``."""
    def duration(d):
        return {"sec": d.nanoseconds // 1_000_000_000, "nsec": d.nanoseconds % 1_000_000_000}
    return [{"history": q.history.short_key, "depth": q.depth, "reliability": q.reliability.short_key,
             "durability": q.durability.short_key, "deadline": duration(q.deadline), "lifespan": duration(q.lifespan),
             "liveliness": q.liveliness.short_key, "liveliness_lease_duration": duration(q.liveliness_lease_duration),
             "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)}
            for q in (e.qos_profile for e in endpoints)]


def _times_ns(info) -> tuple[int, int]:
    """(log time, publish time) of a message from its DDS message info: received and source
    timestamps in ns (rmw's, the system clock); the current time where one is missing."""
    now = time.time_ns()
    received = int(info.get("received_timestamp") or 0) if isinstance(info, dict) else 0
    source = int(info.get("source_timestamp") or 0) if isinstance(info, dict) else 0
    return (received or now), (source or received or now)


def message_class(type_name: str):
    """The rclpy message class of a recorded type name (``pkg/msg/T``, or an action's feedback
    topic type ``pkg/action/X_FeedbackMessage``: rosidl's X.Impl.FeedbackMessage)."""
    import importlib

    pkg, kind, name = type_name.split("/")
    if kind == "action":
        return getattr(importlib.import_module(f"{pkg}.action"), name.split("_")[0]).Impl.FeedbackMessage
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def main(argv=None):
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from evtol_planner.ros.spin import take_queued

    from rclpy.utilities import remove_ros_args

    full = sys.argv if argv is None else ["evtol-recorder", *argv]
    argv = remove_ros_args(full)[1:]   # evtol-recorder [FOLDER [NAME]] [--max-bag-size-mb MB] [--ros-args …]
    usage = "usage: evtol-recorder [FOLDER [NAME]] [--max-bag-size-mb MB] [--ros-args ...]"
    max_bytes = None
    if "--max-bag-size-mb" in argv:
        at = argv.index("--max-bag-size-mb")
        value = argv[at + 1] if at + 1 < len(argv) else ""
        try:
            megabytes = float(value)
        except ValueError:
            megabytes = float("nan")
        if not 0.01 <= megabytes <= 1e6:
            print(f"evtol-recorder: error: field 'max_bag_size_mb' = {value!r} is outside the allowed range "
                  "[0.01, 1e6] MB", file=sys.stderr)
            return 2
        max_bytes = int(megabytes * 1e6)
        argv = argv[:at] + argv[at + 2:]
    if len(argv) > 2 or any(a.startswith("-") for a in argv):
        print(f"evtol-recorder: error: {usage}, got {argv}", file=sys.stderr)
        return 2
    folder = Path(argv[0]) if argv else new_recording_dir("recordings", "recording")
    folder.mkdir(parents=True, exist_ok=True)
    free = shutil.disk_usage(folder).free
    if free < LOW_SPACE_BYTES:
        print(f"[recorder] warning: only {free / 1e6:.0f} MB free in {folder}", file=sys.stderr, flush=True)
    node_ref = {}

    def describe(topic):
        """Its publishers' QoS and type hash, from the ROS graph."""
        endpoints = node_ref["node"].get_publishers_info_by_topic(topic)
        return offered_qos_profiles(endpoints), (str(endpoints[0].topic_type_hash) if endpoints else "")

    bag = McapBagWriter(folder, argv[1] if len(argv) > 1 else None, describe=describe, max_bytes=max_bytes)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    rclpy.init(args=full, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = Node(names.RECORDER_NODE)
    node_ref["node"] = node
    subscriptions = {}
    for name, type_name in TOPICS:
        msg_type = message_class(type_name)
        topic = node.resolve_topic_name(name)          # /NS/sim/state under a namespace
        bag.add_topic(topic, type_name, ros2msg_schema(type_name))
        latched = name in LATCHED_TOPICS
        # KEEP_ALL: a burst faster than this process drains it is queued, not overwritten
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST if latched else HistoryPolicy.KEEP_ALL,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)

        def callback(data, info, topic=topic):
            # this message and the ones queued behind it, in one executor turn (take_queued);
            # each logged at its receive time and published at its source time (the message
            # info, as rosbag2 does), not when this process drained the queue
            bag.write(topic, data, *_times_ns(info))
            for queued, queued_info in take_queued(subscriptions[topic], DRAIN_MAX, with_info=True):
                bag.write(topic, queued, *_times_ns(queued_info))

        subscriptions[topic] = node.create_subscription(msg_type, topic, callback, qos, raw=True)
    try:
        next_flush = time.monotonic() + FLUSH_PERIOD_S
        while not stop.is_set() and rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.1)
            if time.monotonic() >= next_flush:
                bag.flush()
                next_flush = time.monotonic() + FLUSH_PERIOD_S
    except ExternalShutdownException:
        pass
    finally:
        try:
            bag.close()
        except OSError as exc:          # the footer or metadata.yaml did not fit either
            bag.failed = bag.failed or exc.strerror or str(exc)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        if bag.failed:
            print(f"[recorder] stopped writing ({bag.failed}): at least {bag.flushed} messages recoverable in {bag.part_path} "
                  f"(`evtol-planner recover {bag.folder}`), {bag.dropped} received after that not written", flush=True)
        else:
            files = ", ".join(f["path"] for f in bag.files)
            print(f"[recorder] {sum(bag.counts.values())} messages → {bag.folder}: {files}", flush=True)
    return 1 if bag.failed else 0


if __name__ == "__main__":
    main()
